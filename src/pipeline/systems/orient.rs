//! Stage 3: the local frame at every sampled point, from the normals around it.

use super::record;
use crate::grasp::local_frame::local_frame;
use crate::pipeline::components::{SurfaceFrame, SurfacePoint};
use crate::pipeline::resources::{ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Gives every sampled point its local frame.
pub fn orient(
    mut commands: Commands,
    q: Query<(Entity, &SurfacePoint), Without<SurfaceFrame>>,
    object: Option<Res<ObjectModel>>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let cloud = &object.0.cloud;
    let p = &params.0.orient;
    let items: Vec<(Entity, SurfacePoint)> = q.iter().map(|(e, s)| (e, *s)).collect();
    let frames: Vec<_> = items
        .par_iter()
        .map(|(_, s)| {
            let fallback = cloud.normals[s.point_index as usize];
            local_frame(
                cloud,
                s.position_object_frame,
                p.normal_radius_m,
                p.max_neighbours as usize,
                fallback,
            )
        })
        .collect();
    for ((e, _), f) in items.iter().zip(frames) {
        commands.entity(*e).insert(SurfaceFrame(f));
    }
    record(&mut stats, Stage::Orient, started, items.len(), items.len());
}
