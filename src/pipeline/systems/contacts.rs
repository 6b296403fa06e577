//! Stage 7: the object points touching the hand at its final pose.

use super::StageCtx;
use crate::pipeline::components::{
    Contacts, CurrentHandPose, FinalLinkPoses, HandSide, Refinement, Rejected, TouchingHandPose,
};
use crate::pipeline::sets::Stage;
use crate::rejection::RejectionReason;
use bevy_ecs::prelude::*;

/// Adds the stage's system, in its set, to `schedule`.
pub fn register(schedule: &mut Schedule, _world: &mut World) {
    schedule.add_systems(find_grasp_contacts.in_set(Stage::Contacts));
}

/// Finds every refined grasp's contacts (where closing touched, if it recorded that); a grasp
/// with none is rejected.
pub fn find_grasp_contacts(
    mut commands: Commands,
    q: Query<
        (Entity, &HandSide, &CurrentHandPose, Option<&TouchingHandPose>),
        (With<Refinement>, Without<Contacts>, Without<Rejected>),
    >,
    mut ctx: StageCtx,
) {
    let items: Vec<_> = q.iter().map(|(e, s, p, t)| (e, s.0, &p.0, t.map(|t| &t.0))).collect();
    let found = ctx.par_map(Stage::Contacts, &items, |s, (_, side, pose, touching)| {
        s.contacts(*side, pose, *touching)
    });
    let mut kept = 0;
    for ((e, ..), (contacts, links)) in items.iter().zip(found) {
        if contacts.is_empty() {
            commands.entity(*e).insert(Rejected(RejectionReason::NoContacts));
        } else {
            kept += 1;
            commands.entity(*e).insert((Contacts(contacts), FinalLinkPoses(links)));
        }
    }
    ctx.count(Stage::Contacts, items.len(), kept);
}
