//! Stage 8: every right grasp with every left grasp; keep pairs in reach that do not collide.

use super::record;
use crate::grasp::pairing::{first_collision, palm_distance};
use crate::hand::Side;
use crate::pipeline::components::*;
use crate::pipeline::resources::{Hands, RejectionKey, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Spawns one entity per kept pair and counts the rejections by reason.
pub fn pair_hands(
    mut commands: Commands,
    grasps: Query<
        (Entity, &HandSide, &SampleIndex, &CurrentHandPose, &FinalLinkPoses),
        (With<Contacts>, Without<Rejected>),
    >,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let started = Instant::now();
    let p = &params.0.pair_hands;
    let by_side = |side: Side| {
        let mut v: Vec<_> = grasps.iter().filter(|g| g.1 .0 == side).collect();
        v.sort_by_key(|g| *g.2);
        v
    };
    let (rights, lefts) = (by_side(Side::Right), by_side(Side::Left));
    let candidates: Vec<_> = rights.iter().flat_map(|r| lefts.iter().map(move |l| (r, l))).collect();
    let verdicts: Vec<Result<f32, (&'static str, String)>> = candidates
        .par_iter()
        .map(|(r, l)| {
            let d = palm_distance(&r.3 .0.world_from_palm, &l.3 .0.world_from_palm);
            if !(p.d_min_m..=p.d_max_m).contains(&d) {
                Err(("pair_distance", String::new()))
            } else if let Some((rl, ll)) = first_collision(&hands.0.right, &r.4 .0, &hands.0.left, &l.4 .0) {
                let names = (&hands.0.right.model.links[rl].name, &hands.0.left.model.links[ll].name);
                Err(("pair_hand_collision", format!("{}+{}", names.0, names.1)))
            } else {
                Ok(d)
            }
        })
        .collect();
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
                *stats.rejected.entry(reason).or_default() += 1;
                let key = RejectionKey {
                    side: "pair",
                    stage: Stage::PairHands.name(),
                    reason,
                    link,
                };
                *stats.rejections.entry(key).or_default() += 1;
            }
        }
    }
    record(&mut stats, Stage::PairHands, started, candidates.len(), kept);
}
