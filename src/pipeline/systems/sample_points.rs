//! Stage 2: split the cloud by the split axis and draw random surface points per side.

use super::record;
use crate::hand::Side;
use crate::pipeline::components::{HandSide, SampleIndex, SurfacePoint};
use crate::pipeline::resources::{ObjectModel, RunParams, RunSeed, StageStats};
use crate::pipeline::sets::Stage;
use crate::seed::derive_seed;
use bevy_ecs::prelude::*;
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// The cloud indices of one side: positive split coordinate for the right hand, negative left.
pub fn side_indices(points: &[crate::math::Vec3], axis: usize, side: Side) -> Vec<u32> {
    (0..points.len() as u32)
        .filter(|&i| {
            let c = points[i as usize][axis];
            match side {
                Side::Right => c > 0.0,
                Side::Left => c < 0.0,
            }
        })
        .collect()
}

/// Spawns one grasp candidate per drawn point; each draw has its own seed (side, index).
pub fn sample_points(
    mut commands: Commands,
    object: Option<Res<ObjectModel>>,
    params: Res<RunParams>,
    seed: Res<RunSeed>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let cloud = &object.0.cloud;
    let p = &params.0.sample_points;
    let mut spawned = 0;
    for side in Side::BOTH {
        let candidates = side_indices(&cloud.points, p.split_axis.index(), side);
        if candidates.is_empty() {
            continue;
        }
        for k in 0..p.points_per_side {
            let key = (side as u64) << 32 | k as u64;
            let mut rng =
                rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(seed.seed, &seed.object_id, "sample_points", key));
            let i = candidates[rng.random_range(0..candidates.len())];
            commands.spawn((
                HandSide(side),
                SampleIndex(k),
                SurfacePoint {
                    point_index: i,
                    position_object_frame: cloud.points[i as usize],
                },
            ));
            spawned += 1;
        }
    }
    record(&mut stats, Stage::SamplePoints, started, 1, spawned);
}
