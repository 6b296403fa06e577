//! Stage 4: per rotation, the most closed C-shape configuration that does not collide with
//! the side's points; the first such rotation, or every one, becomes a candidate.

use super::record;
use crate::grasp::c_shape::{self, CShape};
use crate::grasp::sampling::on_side;
use crate::pipeline::components::{CShapeFit, HandSide, Rejected, SampleIndex, SurfaceFrame, SurfacePoint};
use crate::pipeline::resources::{Hands, ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Fits the C-shape at every oriented point; a point with no fit is rejected, and a point with
/// several (every_rotation) gets one candidate entity per fit.
pub fn fit_c_shape(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &SampleIndex, &SurfacePoint, &SurfaceFrame), (Without<CShapeFit>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let p = &params.0.fit_c_shape;
    let shapes = CShape::all(&hands.0.c_shapes, p.model);
    let rotations: Vec<f32> = p.rotations_deg.iter().map(|d| d.to_radians()).collect();
    let axis = params.0.sample_points.split_axis.index();
    let cloud = &object.0.cloud;
    let items: Vec<_> = q.iter().map(|(e, side, i, s, f)| (e, side.0, *i, *s, *f)).collect();
    let fits: Vec<_> = items
        .par_iter()
        .map(|(_, side, _, s, f)| {
            let keep = |i: usize| on_side(cloud.points[i], axis, *side);
            c_shape::fit(
                &shapes,
                &rotations,
                s.position_object_frame,
                &f.0,
                cloud,
                keep,
                p.candidates,
            )
        })
        .collect();
    let mut kept = 0;
    for ((e, side, index, s, f), fits) in items.iter().zip(fits) {
        if fits.is_empty() {
            commands.entity(*e).insert(Rejected::CShapeCollision);
            continue;
        }
        let several = p.candidates == c_shape::FitCandidates::EveryRotation;
        for (k, fit) in fits.iter().enumerate() {
            kept += 1;
            let component = CShapeFit {
                config: fit.config,
                rotation_index: fit.rotation_index,
                rotation_rad: rotations[fit.rotation_index],
            };
            let key = SampleIndex {
                sample: index.sample,
                rotation: several.then_some(fit.rotation_index as u8),
            };
            if k == 0 {
                commands.entity(*e).insert((component, key));
            } else {
                commands.spawn((HandSide(*side), key, *s, *f, component));
            }
        }
    }
    record(&mut stats, Stage::FitCShape, started, items.len(), kept);
}
