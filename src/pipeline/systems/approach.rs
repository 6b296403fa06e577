//! Stage 5: slide the fitted C-shape in until it touches; count the side's enclosed points.

use super::StageCtx;
use crate::pipeline::components::{
    ApproachTravel, CShapeFit, EnclosedPoints, FitApproach, HandSide, Rejected, SurfaceFrame, SurfacePoint,
    WorldFromCandidate,
};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(approach.in_set(Stage::Approach));
}

/// The fitted candidates not yet approached, with the approach stage 4 carried where it ran one.
type Unapproached<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        &'static HandSide,
        &'static SurfacePoint,
        &'static SurfaceFrame,
        &'static CShapeFit,
        Option<&'static FitApproach>,
    ),
    (Without<WorldFromCandidate>, Without<Rejected>),
>;

/// Approaches every fitted candidate on the full cloud, or takes the approach stage 4 ran to
/// fit it ([`FitApproach`], the same result); too few enclosed points of its side (the
/// published code counts the sampling side's cloud) rejects it.
pub fn approach(mut commands: Commands, q: Unapproached, mut ctx: StageCtx) {
    let shapes = ctx.data.inputs().c_shapes();
    let items: Vec<_> = q
        .iter()
        .map(|(e, side, s, f, fit, carried)| (e, side.0, *s, *f, *fit, carried))
        .collect();
    let results = ctx.par_map(Stage::Approach, &items, |s, (_, side, p, f, fit, carried)| {
        let approached = match carried {
            Some(carried) => carried.0.clone(),
            None => s.approach(
                &shapes[fit.config],
                *side,
                p.position_object_frame,
                &f.0,
                fit.rotation_rad,
            ),
        };
        let rejected = s.approach_rejection(&approached);
        (approached, rejected)
    });
    let mut kept = 0;
    for ((e, .., carried), (a, rejected)) in items.iter().zip(results) {
        let mut entity = commands.entity(*e);
        if carried.is_some() {
            entity.remove::<FitApproach>();
        }
        match rejected {
            Some(reason) => {
                entity.insert(Rejected(reason));
            }
            None => kept += 1,
        }
        entity.insert((
            WorldFromCandidate(a.approach.world_from_candidate),
            ApproachTravel(a.approach.travel_m),
            EnclosedPoints(a.enclosed),
        ));
    }
    ctx.count(Stage::Approach, items.len(), kept);
}
