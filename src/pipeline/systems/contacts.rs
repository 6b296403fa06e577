//! Stage 7: the object points touching the hand at its final pose.

use super::record;
use crate::grasp::hand_object::{find_contacts, matched_contacts};
use crate::pipeline::components::{Contacts, CurrentHandPose, FinalLinkPoses, HandSide, Refinement, Rejected};
use crate::pipeline::resources::{Hands, ObjectModel, RunParams, StageStats};
use crate::pipeline::sets::Stage;
use crate::schedule::ContactMethod;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Finds every refined grasp's contacts; a grasp with none is rejected.
pub fn find_grasp_contacts(
    mut commands: Commands,
    q: Query<(Entity, &HandSide, &CurrentHandPose), (With<Refinement>, Without<Contacts>, Without<Rejected>)>,
    object: Option<Res<ObjectModel>>,
    hands: Res<Hands>,
    params: Res<RunParams>,
    mut stats: ResMut<StageStats>,
) {
    let Some(object) = object else { return };
    let started = Instant::now();
    let p = &params.0.contacts;
    let items: Vec<_> = q.iter().map(|(e, s, p)| (e, s.0, &p.0)).collect();
    let found: Vec<_> = items
        .par_iter()
        .map(|(_, side, pose)| {
            let hand = hands.0.hand(*side);
            let mut links = Vec::new();
            hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
            let cloud = &object.0.cloud;
            let contacts = match p.method {
                ContactMethod::LinkGeometry => find_contacts(hand, &links, cloud, p.tolerance_m),
                ContactMethod::MatchedSurfacePoints => matched_contacts(hand, &links, cloud, p.match_radius_m),
            };
            (contacts, links)
        })
        .collect();
    let mut kept = 0;
    for ((e, ..), (contacts, links)) in items.iter().zip(found) {
        if contacts.is_empty() {
            commands.entity(*e).insert(Rejected::NoContacts);
        } else {
            kept += 1;
            commands.entity(*e).insert((Contacts(contacts), FinalLinkPoses(links)));
        }
    }
    record(&mut stats, Stage::Contacts, started, items.len(), kept);
}
