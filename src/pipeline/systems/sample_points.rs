//! Stage 2: split the cloud by the split axis and draw random surface points per side, again
//! until enough of them fit a C-shape.

use super::record;
use crate::grasp::sampling::side_indices;
use crate::hand::Side;
use crate::pipeline::components::{CShapeFit, HandSide, SampleIndex, SurfacePoint};
use crate::pipeline::resources::{Draws, ObjectModel, RunParams, RunSeed, StageStats};
use crate::pipeline::sets::DrawRound;
use crate::pipeline::sets::Stage;
use crate::seed::derive_seed;
use bevy_ecs::prelude::*;
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// Spawns the next draws of each side, one candidate per drawn point, each with its own seed
/// (side, draw index): enough to make up the side's missing fitted samples, within the draw
/// budget of `points_per_side * max_draws_per_point`.
pub fn sample_points(
    mut commands: Commands,
    object: Option<Res<ObjectModel>>,
    params: Res<RunParams>,
    seed: Res<RunSeed>,
    mut draws: ResMut<Draws>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let cloud = &object.0.cloud;
    let p = &params.0.sample_points;
    let mut spawned = 0;
    for side in Side::BOTH {
        let candidates = side_indices(&cloud.points, p.split_axis.index(), side);
        let Some(range) = draws.next_range(side, p) else {
            continue;
        };
        draws.drawn(side, &range);
        if candidates.is_empty() {
            continue;
        }
        for k in range {
            let key = (side as u64) << 32 | k as u64;
            let mut rng =
                rand_pcg::Pcg64Mcg::seed_from_u64(derive_seed(seed.seed, &seed.object_id, "sample_points", key));
            let i = candidates[rng.random_range(0..candidates.len())];
            commands.spawn((
                HandSide(side),
                SampleIndex::new(k),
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

/// Redraws (stages 2 to 4 again) until each side has `points_per_side` samples whose C-shape
/// fits, or its draw budget is spent, as the published sampler draws until a candidate fits.
pub fn redraw_until_fitted(world: &mut World) {
    if !world.contains_resource::<ObjectModel>() {
        return;
    }
    let params = world.resource::<RunParams>().0.clone();
    let p = &params.sample_points;
    loop {
        let mut fitted = [std::collections::BTreeSet::new(), std::collections::BTreeSet::new()];
        let mut q = world.query_filtered::<(&HandSide, &SampleIndex), With<CShapeFit>>();
        for (side, key) in q.iter(world) {
            fitted[side.0 as usize].insert(key.sample);
        }
        let mut draws = world.resource_mut::<Draws>();
        draws.fitted = [fitted[0].len() as u32, fitted[1].len() as u32];
        if Side::BOTH.iter().all(|&s| draws.next_range(s, p).is_none()) {
            return;
        }
        let before = draws.next;
        world.run_schedule(DrawRound);
        if world.resource::<Draws>().next == before {
            return;
        }
    }
}
