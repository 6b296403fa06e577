//! Stage 5: slide the fitted C-shape in until it touches; count the side's enclosed points.

use super::StageCtx;
use crate::pipeline::components::{
    ApproachTravel, CShapeFit, EnclosedPoints, HandSide, Rejected, SurfaceFrame, SurfacePoint, WorldFromCandidate,
};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(approach.in_set(Stage::Approach));
}

/// Approaches every fitted candidate on the full cloud; too few enclosed points of its side
/// (the published code counts the sampling side's cloud) rejects it.
pub fn approach(
    mut commands: Commands,
    q: Query<
        (Entity, &HandSide, &SurfacePoint, &SurfaceFrame, &CShapeFit),
        (Without<WorldFromCandidate>, Without<Rejected>),
    >,
    mut ctx: StageCtx,
) {
    let shapes = ctx.data.inputs().c_shapes();
    let items: Vec<_> = q.iter().map(|(e, side, s, f, fit)| (e, side.0, *s, *f, *fit)).collect();
    let results = ctx.par_map(Stage::Approach, &items, |s, (_, side, p, f, fit)| {
        let approached = s.approach(
            &shapes[fit.config],
            *side,
            p.position_object_frame,
            &f.0,
            fit.rotation_rad,
        );
        let rejected = s.approach_rejection(&approached);
        (approached, rejected)
    });
    let mut kept = 0;
    for ((e, ..), (a, rejected)) in items.iter().zip(results) {
        let mut entity = commands.entity(*e);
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
