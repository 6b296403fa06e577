//! Stage 3: the approach normal, smoothed over the neighbourhood of the point.

use super::record;
use crate::object::prepare::smoothed_normal;
use crate::pipeline::components::{ApproachNormal, SurfacePoint};
use crate::pipeline::resources::{ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Gives every sampled point its smoothed outward normal.
pub fn orient(
    mut commands: Commands,
    q: Query<(Entity, &SurfacePoint), Without<ApproachNormal>>,
    object: Option<Res<ObjectModel>>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let cloud = &object.0.cloud;
    let radius = params.0.orient.normal_radius_m;
    let items: Vec<(Entity, SurfacePoint)> = q.iter().map(|(e, p)| (e, *p)).collect();
    let normals: Vec<_> = items
        .par_iter()
        .map(|(_, p)| {
            smoothed_normal(
                cloud,
                p.position_object_frame,
                radius,
                cloud.normals[p.point_index as usize],
            )
        })
        .collect();
    for ((e, _), n) in items.iter().zip(&normals) {
        commands.entity(*e).insert(ApproachNormal(*n));
    }
    record(&mut stats, Stage::Orient, started, items.len(), items.len());
}
