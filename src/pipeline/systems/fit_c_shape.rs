//! Stage 4: the first C-shape configuration and rotation that does not collide.

use super::record;
use crate::grasp::c_shape;
use crate::pipeline::components::{ApproachNormal, CShapeFit, Rejected, SurfacePoint};
use crate::pipeline::resources::{Hands, ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Fits the C-shape at every oriented point, or rejects the point.
pub fn fit_c_shape(
    mut commands: Commands,
    q: Query<(Entity, &SurfacePoint, &ApproachNormal), (Without<CShapeFit>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let rotations: Vec<f32> = params
        .0
        .fit_c_shape
        .rotations_deg
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let items: Vec<(Entity, SurfacePoint, ApproachNormal)> = q.iter().map(|(e, p, n)| (e, *p, *n)).collect();
    let fits: Vec<_> = items
        .par_iter()
        .map(|(_, p, n)| {
            c_shape::fit(
                &hands.0.c_shapes,
                &rotations,
                p.position_object_frame,
                n.0,
                &object.0.cloud,
            )
        })
        .collect();
    let mut kept = 0;
    for ((e, _, _), fit) in items.iter().zip(fits) {
        match fit {
            Some((config, rotation_rad)) => {
                kept += 1;
                commands.entity(*e).insert(CShapeFit { config, rotation_rad });
            }
            None => {
                commands.entity(*e).insert(Rejected::CShapeCollision);
            }
        }
    }
    record(&mut stats, Stage::FitCShape, started, items.len(), kept);
}
