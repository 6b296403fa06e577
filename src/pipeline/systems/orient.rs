//! Stage 3: the local frame at every sampled point, from the normals around it.

use super::StageCtx;
use crate::pipeline::components::{SurfaceFrame, SurfacePoint};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(orient.in_set(Stage::Orient));
}

/// Gives every sampled point its local frame.
pub fn orient(mut commands: Commands, q: Query<(Entity, &SurfacePoint), Without<SurfaceFrame>>, mut ctx: StageCtx) {
    let items: Vec<(Entity, SurfacePoint)> = q.iter().map(|(e, s)| (e, *s)).collect();
    let frames = ctx.par_map(Stage::Orient, &items, |s, (_, p)| {
        s.orient(p.point_index, p.position_object_frame)
    });
    for ((e, _), f) in items.iter().zip(frames) {
        commands.entity(*e).insert(SurfaceFrame(f));
    }
    ctx.count(Stage::Orient, items.len(), items.len());
}
