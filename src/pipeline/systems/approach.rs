//! Stage 5: slide the fitted C-shape in until it touches; count the side's enclosed points.

use super::record;
use crate::grasp::approach::approach as slide;
use crate::grasp::c_shape::{world_from_candidate, CShape};
use crate::grasp::sampling::on_side;
use crate::pipeline::components::{
    ApproachTravel, CShapeFit, EnclosedPoints, HandSide, Rejected, SurfaceFrame, SurfacePoint, WorldFromCandidate,
};
use crate::pipeline::resources::{Hands, ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Approaches every fitted candidate on the full cloud; too few enclosed points of its side
/// (the published code counts the sampling side's cloud) rejects it.
pub fn approach(
    mut commands: Commands,
    q: Query<
        (Entity, &HandSide, &SurfacePoint, &SurfaceFrame, &CShapeFit),
        (Without<WorldFromCandidate>, Without<Rejected>),
    >,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let p = &params.0.approach;
    let max_steps = params.0.run.max_approach_steps;
    let shapes = CShape::all(&hands.0.c_shapes, params.0.fit_c_shape.model);
    let axis = params.0.sample_points.split_axis.index();
    let cloud = &object.0.cloud;
    let items: Vec<_> = q.iter().map(|(e, side, s, f, fit)| (e, side.0, *s, *f, *fit)).collect();
    let results: Vec<_> = items
        .par_iter()
        .map(|(_, side, s, f, fit)| {
            let shape = &shapes[fit.config];
            let start = world_from_candidate(s.position_object_frame, &f.0, fit.rotation_rad);
            let a = slide(shape, &start, cloud, p.step_m, p.max_travel_m, max_steps);
            let enclosed = shape.enclosed_points(&a.world_from_candidate, cloud, |i| {
                on_side(cloud.points[i], axis, *side)
            });
            (a, enclosed)
        })
        .collect();
    let mut kept = 0;
    for ((e, ..), (a, enclosed)) in items.iter().zip(results) {
        let mut entity = commands.entity(*e);
        if enclosed.len() < p.min_enclosed as usize {
            entity.insert(Rejected::TooFewEnclosed);
        } else {
            kept += 1;
        }
        entity.insert((
            WorldFromCandidate(a.world_from_candidate),
            ApproachTravel(a.travel_m),
            EnclosedPoints(enclosed),
        ));
    }
    record(&mut stats, Stage::Approach, started, items.len(), kept);
}
