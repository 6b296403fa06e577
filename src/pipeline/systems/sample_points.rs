//! Stage 2: split the cloud by the split axis and draw random surface points per side, again
//! until enough of them fit a C-shape.

use super::fit_c_shape::fit_c_shape;
use super::orient::orient;
use super::StageCtx;
use crate::grasp::sampling::side_indices;
use crate::hand::Side;
use crate::pipeline::clock::StageClock;
use crate::pipeline::components::{CShapeFit, HandSide, SampleIndex, SurfacePoint};
use crate::pipeline::resources::{Draws, ObjectModel, RunParams};
use crate::pipeline::sets::DrawRound;
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::SingleThreadedExecutor;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(sample_points.in_set(Stage::SamplePoints));
}

/// The [`DrawRound`] sub-schedule that [`redraw_until_fitted`] runs: stages 2 to 4 once more.
pub(super) fn draw_round_schedule() -> Schedule {
    let mut s = Schedule::new(DrawRound);
    s.set_executor(SingleThreadedExecutor::new());
    s.add_systems((sample_points, orient, fit_c_shape).chain());
    s
}

/// Spawns the next draws of each side, one candidate per drawn point, each with its own seed
/// (side, draw index): enough to make up the side's missing fitted samples, within the draw
/// budget of `points_per_side * max_draws_per_point`.
pub fn sample_points(mut commands: Commands, mut ctx: StageCtx, mut draws: ResMut<Draws>) {
    let clock = StageClock::start();
    let data = &ctx.data;
    let s = data.inputs();
    let p = &s.params.sample_points;
    let mut spawned = 0;
    for side in Side::BOTH {
        let side_points = side_indices(&s.object.cloud.points, p.split_axis.index(), side);
        let Some(range) = draws.next_range(side, p) else {
            continue;
        };
        draws.drawn(side, &range);
        if side_points.is_empty() {
            continue;
        }
        for k in range {
            let seed = data.seed_of("sample_points", (side as u64) << 32 | k as u64);
            let (point_index, position_object_frame) = s.draw_point(&side_points, seed);
            commands.spawn((
                HandSide(side),
                SampleIndex::new(k),
                SurfacePoint {
                    point_index,
                    position_object_frame,
                },
            ));
            spawned += 1;
        }
    }
    ctx.record_since(Stage::SamplePoints, clock, 1, spawned);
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
