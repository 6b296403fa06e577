//! Stage 10: the shake test of every kept pair in its own small rapier world.

use super::record;
use crate::physics::setup::{pair_shake_bodies, shake_object};
use crate::physics::shake_test;
use crate::pipeline::clock::StageClock;
use crate::pipeline::components::*;
use crate::pipeline::resources::{Hands, ObjectFailure, ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;

/// Adds the stage's system, in its set and only when the schedule enables it, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(run_shake_tests.run_if(shake_enabled).in_set(Stage::ShakeTest));
}

/// True when the schedule enables the shake test.
pub fn shake_enabled(params: Res<RunParams>) -> bool {
    params.0.shake_test.enabled
}

/// Shakes every pair (in parallel: each world is independent, so verdicts do not depend on
/// the batch or the thread count).
pub fn run_shake_tests(
    mut commands: Commands,
    pairs: Query<(Entity, &GraspPairOf), (With<PairMetrics>, Without<CappedOut>, Without<ShakeOutcome>)>,
    poses: Query<&CurrentHandPose>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let clock = StageClock::start();
    let p = &params.0.shake_test;
    let items: Vec<_> = pairs
        .iter()
        .filter_map(|(e, of)| Some((e, &poses.get(of.right).ok()?.0, &poses.get(of.left).ok()?.0)))
        .collect();
    let fail = |err: crate::physics::ShakeError| {
        ObjectFailure(crate::Error::Object {
            object: object.0.id.clone(),
            message: format!(
                "shake test cannot run: {err}; check the object's collision hulls or set `shake_test.object_shape = \"convex_hull\"`"
            ),
        })
    };
    if items.is_empty() {
        record(&mut stats, Stage::ShakeTest, clock, 0, 0);
        return;
    }
    let body = match shake_object(&object.0, p.object_shape) {
        Ok(body) => body,
        Err(err) => {
            commands.insert_resource(fail(err));
            return;
        }
    };
    let results: Vec<_> = items
        .par_iter()
        .map(|(_, r, l)| {
            clock.item(|| {
                let bodies = pair_shake_bodies(&hands.0, r, l, &object.0, p);
                shake_test(&body, &bodies, &p.physics)
            })
        })
        .collect();
    let mut passed = 0;
    for ((e, ..), r) in items.iter().zip(results) {
        match r {
            Ok(outcome) => {
                passed += outcome.passed as usize;
                commands.entity(*e).insert(ShakeOutcome(outcome));
            }
            Err(err) => {
                commands.insert_resource(fail(err));
                break;
            }
        }
    }
    record(&mut stats, Stage::ShakeTest, clock, items.len(), passed);
}
