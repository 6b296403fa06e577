//! Stage 4: per rotation, the most closed C-shape configuration that does not collide with
//! the side's points; the first such rotation, or every one, becomes a candidate.

use super::sample_points::{draw_round_schedule, redraw_until_fitted};
use super::StageCtx;
use crate::grasp::c_shape::FitCandidates;
use crate::pipeline::components::{
    CShapeFit, FitApproach, HandSide, Rejected, SampleIndex, SurfaceFrame, SurfacePoint,
};
use crate::pipeline::sets::Stage;
use crate::rejection::RejectionReason;
use bevy_ecs::prelude::*;

/// Adds the stage's systems (the fit, then the redraw loop), in its set, to `schedule`, and
/// the loop's [`DrawRound`](crate::pipeline::sets::DrawRound) sub-schedule to `world`.
pub fn register(schedule: &mut Schedule, world: &mut World) {
    schedule.add_systems((fit_c_shape, redraw_until_fitted).chain().in_set(Stage::FitCShape));
    world.add_schedule(draw_round_schedule());
}

/// Fits the C-shape at every oriented point; a point with no fit is rejected, and a point with
/// several (every_rotation) gets one candidate entity per fit, each with the approach the fit
/// ran ([`FitApproach`]) where it ran one.
pub fn fit_c_shape(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &SampleIndex, &SurfacePoint, &SurfaceFrame), (Without<CShapeFit>, Without<Rejected>)>,
    mut ctx: StageCtx,
) {
    let s = ctx.data.inputs();
    let (shapes, rotations) = (s.c_shapes(), s.rotations_rad());
    let several = s.params.fit_c_shape.candidates == FitCandidates::EveryRotation;
    let items: Vec<_> = q.iter().map(|(e, side, i, s, f)| (e, side.0, *i, *s, *f)).collect();
    let fits = ctx.par_map(Stage::FitCShape, &items, |s, (_, side, _, p, f)| {
        s.fit(&shapes, &rotations, *side, p.position_object_frame, &f.0)
    });
    let mut kept = 0;
    for ((e, side, index, s, f), fits) in items.iter().zip(fits) {
        if fits.is_empty() {
            commands.entity(*e).insert(Rejected(RejectionReason::CShapeCollision));
            continue;
        }
        for (k, (fit, approached)) in fits.into_iter().enumerate() {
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
            let mut entity = if k == 0 {
                let mut entity = commands.entity(*e);
                entity.insert((component, key));
                entity
            } else {
                commands.spawn((HandSide(*side), key, *s, *f, component))
            };
            if let Some(approached) = approached {
                entity.insert(FitApproach(approached));
            }
        }
    }
    ctx.count(Stage::FitCShape, items.len(), kept);
}
