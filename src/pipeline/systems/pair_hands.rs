//! Stage 8: every right grasp with every left grasp; keep pairs in reach that do not collide.

use super::StageCtx;
use crate::hand::Side;
use crate::pipeline::components::*;
use crate::pipeline::resources::RejectionKey;
use crate::pipeline::sets::Stage;
use crate::stage::PairSide;
use bevy_ecs::prelude::*;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(pair_hands.in_set(Stage::PairHands));
}

/// Spawns one entity per kept pair and counts the rejections by reason.
pub fn pair_hands(
    mut commands: Commands,
    grasps: Query<
        (Entity, &HandSide, &SampleIndex, &CurrentHandPose, &FinalLinkPoses),
        (With<Contacts>, Without<Rejected>),
    >,
    mut ctx: StageCtx,
) {
    let by_side = |side: Side| {
        let mut v: Vec<_> = grasps.iter().filter(|g| g.1 .0 == side).collect();
        v.sort_by_key(|g| *g.2);
        v
    };
    let (rights, lefts) = (by_side(Side::Right), by_side(Side::Left));
    let candidates: Vec<_> = rights.iter().flat_map(|r| lefts.iter().map(move |l| (r, l))).collect();
    let verdicts = ctx.par_map(Stage::PairHands, &candidates, |s, (r, l)| s.pair(side(r), side(l)));
    let mut kept = 0;
    for ((r, l), verdict) in candidates.iter().zip(verdicts) {
        match verdict {
            Ok(d) => {
                kept += 1;
                commands.spawn((
                    GraspPairOf { right: r.0, left: l.0 },
                    PairKey {
                        right: *r.2,
                        left: *l.2,
                    },
                    PalmDistance(d),
                ));
            }
            Err((reason, link)) => {
                *ctx.stats.rejected.entry(reason).or_default() += 1;
                let key = RejectionKey {
                    side: "pair",
                    reason,
                    link,
                };
                *ctx.stats.rejections.entry(key).or_default() += 1;
            }
        }
    }
    ctx.count(Stage::PairHands, candidates.len(), kept);
}

/// A grasp of the query as [`crate::stage::StageInputs::pair`] reads it.
fn side<'a>(g: &(Entity, &HandSide, &SampleIndex, &'a CurrentHandPose, &'a FinalLinkPoses)) -> PairSide<'a> {
    PairSide {
        world_from_palm: &g.3 .0.world_from_palm,
        world_from_links: &g.4 .0,
    }
}
