//! Builds the shake test's inputs from a grasp pair: the object's hulls and mass, and the
//! colliders of the links near the object at the grasp pose and squeezed a little further.

use super::shake::{ShakeLink, ShakeObject};
use crate::grasp::refine::HandPose;
use crate::hand::kinematics::resolve_mimic;
use crate::hand::Hand;
use crate::math::{Pose, Vec3};
use crate::object::PreparedObject;
use crate::schedule::{ObjectShape, ShakeTestParams};

/// The physics object, built once per object: the hulls the schedule asks for, with the
/// object's mass.
pub fn shake_object(object: &PreparedObject, shape: ObjectShape) -> Result<ShakeObject, super::ShakeError> {
    match shape {
        ObjectShape::Hulls => ShakeObject::new(&object.hulls, object.mass_kg),
        ObjectShape::ConvexHull => ShakeObject::new(std::slice::from_ref(&object.mesh.vertices), object.mass_kg),
    }
}

/// The grasp pose squeezed past contact: finger joints further closed by `squeeze_rad`, the
/// palm moved `palm_squeeze_m` along its approach axis.
pub fn squeezed_pose(hand: &Hand, pose: &HandPose, squeeze_rad: f32, palm_squeeze_m: f32) -> HandPose {
    let mut joints = pose.joints.clone();
    for f in &hand.fingers {
        for (&j, &s) in f.joints.iter().zip(&f.closing_sign) {
            joints[j] = hand.model.joints[j].clamp(joints[j] + s * squeeze_rad);
        }
    }
    resolve_mimic(&hand.model, &mut joints);
    HandPose {
        world_from_palm: pose.world_from_palm * Pose::from_translation(Vec3::new(palm_squeeze_m, 0.0, 0.0)),
        joints,
    }
}

/// The colliders, as (link index, collider index), whose bounding sphere comes within
/// `margin_m` of the object with the links at `world_from_links`: only those can touch it, so
/// only those get colliders in the shake test and in exported scenes.
pub fn colliders_near_object(
    hand: &Hand,
    world_from_links: &[Pose],
    object: &PreparedObject,
    margin_m: f32,
) -> Vec<(usize, usize)> {
    let mut near = Vec::new();
    for (l, link) in hand.model.links.iter().enumerate() {
        for (c, collider) in link.colliders.iter().enumerate() {
            let centre = world_from_links[l] * collider.bounding_centre_link_frame;
            if object
                .cloud
                .nearest_within(centre, collider.bounding_radius + margin_m)
                .is_some()
            {
                near.push((l, c));
            }
        }
    }
    near
}

/// One `ShakeLink` per collider near the object at the grasp pose
/// ([`colliders_near_object`]), at the grasp and squeezed.
pub fn shake_links(
    hand: &Hand,
    hand_index: u8,
    pose: &HandPose,
    object: &PreparedObject,
    params: &ShakeTestParams,
) -> Vec<ShakeLink> {
    let squeezed = squeezed_pose(hand, pose, params.squeeze_rad, params.palm_squeeze_m);
    let (mut at_grasp, mut at_squeeze) = (Vec::new(), Vec::new());
    hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut at_grasp);
    hand.world_from_links(&squeezed.world_from_palm, &squeezed.joints, &mut at_squeeze);
    colliders_near_object(hand, &at_grasp, object, params.link_margin_m)
        .into_iter()
        .map(|(l, c)| {
            let collider = &hand.model.links[l].colliders[c];
            ShakeLink {
                hand: hand_index,
                shape: collider.shape.clone(),
                world_from_link_grasp: at_grasp[l] * collider.link_from_shape,
                world_from_link_squeezed: at_squeeze[l] * collider.link_from_shape,
            }
        })
        .collect()
}

/// The phase names a shake test reports, in order: what the pairs table's per-phase lists hold.
pub fn phase_names(params: &super::ShakeParams) -> Vec<String> {
    let mut names = vec!["settle".to_string()];
    match params.mode {
        super::ShakeMode::Shake => names.extend(params.phases.iter().map(|p| p.name.clone())),
        super::ShakeMode::GravitySixDirections => {
            names.extend(["+x", "-x", "+y", "-y", "+z", "-z"].map(|d| format!("gravity_{d}")));
        }
    }
    names
}
