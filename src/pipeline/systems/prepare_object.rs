//! Stage 1: turn the loaded object into the prepared object resource.

use super::record;
use crate::grasp::hand_object::clearance_reach;
use crate::object::prepare::prepare_object_within as prepare;
use crate::physics::params::ObjectShape;
use crate::physics::setup::physics_hulls;
use crate::pipeline::clock::StageClock;
use crate::pipeline::resources::{Hands, ObjectFailure, ObjectModel, ObjectSource, RunParams, RunSeed, StageStats};
use crate::pipeline::sets::Stage;
use crate::seed::derive_seed;
use bevy_ecs::prelude::*;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(prepare_object.in_set(Stage::PrepareObject));
}

/// Scales, centres and samples the object (exclusive: later stages need the resource at once).
pub fn prepare_object(world: &mut World) {
    let clock = StageClock::start();
    let Some(loaded) = world.resource_mut::<ObjectSource>().0.take() else {
        return;
    };
    let params = world.resource::<RunParams>().0.clone();
    let seed = world.resource::<RunSeed>().clone();
    match prepare(
        loaded,
        &params.object,
        &params.run,
        derive_seed(seed.seed, &seed.object_id, "prepare_object", 0),
    ) {
        Ok(mut object) => {
            // Shape complementarity's radius, and a clearance that reaches it from any
            // surface-point group's centre, so that a group far from the object is skipped.
            let r = params.shape_complementarity.radius_m;
            let hands = &world.resource::<Hands>().0;
            let group_radius = hands
                .right
                .max_surface_group_radius()
                .max(hands.left.max_surface_group_radius());
            object.cloud.build_lookups(r, clearance_reach(r, group_radius));
            if params.shake_test.object_shape != ObjectShape::Hulls {
                let hulls = physics_hulls(&object, params.shake_test.object_shape);
                object.set_physics_shapes(&hulls, &params.object);
            }
            world.insert_resource(ObjectModel(object));
            record(
                &mut world.resource_mut::<StageStats>(),
                Stage::PrepareObject,
                clock,
                1,
                1,
            );
        }
        Err(e) => world.insert_resource(ObjectFailure(e)),
    }
}
