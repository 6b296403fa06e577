//! Stage 5: slide the fitted C-shape in until it touches; count the enclosed points.

use super::record;
use crate::grasp::{approach::approach as slide, c_shape};
use crate::pipeline::components::{
    ApproachNormal, ApproachTravel, CShapeFit, EnclosedPoints, Rejected, SurfacePoint, WorldFromCShape,
};
use crate::pipeline::resources::{Hands, ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Approaches every fitted candidate; too few enclosed points rejects it.
pub fn approach(
    mut commands: Commands,
    q: Query<(Entity, &SurfacePoint, &ApproachNormal, &CShapeFit), (Without<WorldFromCShape>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let p = &params.0.approach;
    let cloud = &object.0.cloud;
    let items: Vec<_> = q.iter().map(|(e, s, n, f)| (e, *s, *n, *f)).collect();
    let results: Vec<_> = items
        .par_iter()
        .map(|(_, s, n, f)| {
            let config = &hands.0.c_shapes[f.config];
            let start = c_shape::world_from_c_shape(s.position_object_frame, n.0, f.rotation_rad);
            let a = slide(config, &start, cloud, p.step_m, p.max_travel_m);
            let enclosed = c_shape::enclosed_points(config, &a.world_from_c, cloud);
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
            WorldFromCShape(a.world_from_c),
            ApproachTravel(a.travel_m),
            EnclosedPoints(enclosed),
        ));
    }
    record(&mut stats, Stage::Approach, started, items.len(), kept);
}
