//! Builds the shake test's inputs from a grasp pair: the object's hulls and mass, and the
//! colliders of the links near the object at the grasp pose and squeezed a little further.

use super::shake::{BodyDrive, Coupling, ShakeBody, ShakeJoint, ShakeObject, WristBody};
use crate::hand::kinematics::resolve_mimic;
use crate::hand::model::{Joint, JointKind};
use crate::hand::{Hand, HandPair, HandPose};
use crate::math::{Pose, Quat, Vec3};
use crate::object::PreparedObject;
use crate::physics::params::{Grip, ObjectShape, ShakeTestParams};
use glam::Mat3;
use parry3d::mass_properties::MassProperties;

/// The physics object, built once per object: the hulls the schedule asks for, with the
/// object's mass, in the frame the shake test simulates in ([`shake_from_object`]).
pub fn shake_object(object: &PreparedObject, shape: ObjectShape) -> Result<ShakeObject, super::ShakeError> {
    ShakeObject::new(&shake_hulls(object, shape), object.mass_kg)
}

/// [`physics_hulls`] in the shake test's frame ([`shake_from_object`]).
pub fn shake_hulls(object: &PreparedObject, shape: ObjectShape) -> Vec<Vec<Vec3>> {
    let mut hulls = physics_hulls(object, shape);
    if object.centre_of_mass != Vec3::ZERO {
        let shift = shake_from_object(object);
        hulls.iter_mut().flatten().for_each(|v| *v = shift * *v);
    }
    hulls
}

/// The shake test's frame from the object frame: the object frame moved so its origin is the
/// centre of mass, as the shake test takes it (the hands' motions turn about it and the slip is
/// measured there); the identity when the object frame's origin is the centre of mass already.
pub fn shake_from_object(object: &PreparedObject) -> Pose {
    Pose::from_translation(-object.centre_of_mass)
}

/// `pose` (object frame) in the shake test's frame ([`shake_from_object`]); untouched, bit
/// for bit, when the two frames are one.
pub fn in_shake_frame(object: &PreparedObject, pose: Pose) -> Pose {
    if object.centre_of_mass == Vec3::ZERO {
        pose
    } else {
        shake_from_object(object) * pose
    }
}

/// `bodies` moved from the object frame into the shake test's; their joints are relative to
/// the bodies and stay as they are.
fn into_shake_frame(object: &PreparedObject, bodies: &mut [ShakeBody]) {
    for b in bodies {
        b.world_from_body_grasp = in_shake_frame(object, b.world_from_body_grasp);
        b.world_from_body_squeezed = in_shake_frame(object, b.world_from_body_squeezed);
    }
}

/// The convex pieces (point sets, object frame) the shake test simulates for `shape`.
pub fn physics_hulls(object: &PreparedObject, shape: ObjectShape) -> Vec<Vec<Vec3>> {
    match shape {
        ObjectShape::Hulls => object.hulls.clone(),
        ObjectShape::ConvexHull => vec![object.mesh.vertices.clone()],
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
                .any_within(centre, collider.bounding_radius + margin_m, |_| true)
            {
                near.push((l, c));
            }
        }
    }
    near
}

/// The shake bodies of a pair: the right hand's at `right`, then the left hand's at `left`
/// (object frame), as [`push_shake_bodies`] makes them.
pub fn pair_shake_bodies(
    hands: &HandPair,
    right: &HandPose,
    left: &HandPose,
    object: &PreparedObject,
    params: &ShakeTestParams,
) -> Vec<ShakeBody> {
    let mut bodies = Vec::new();
    push_shake_bodies(&hands.right, right, object, params, &mut bodies);
    push_shake_bodies(&hands.left, left, object, params, &mut bodies);
    bodies
}

/// Appends `hand`'s shake bodies at `pose` (object frame) to `out`, as the schedule's grip asks
/// ([`motor_grip_bodies`] or [`kinematic_grip_bodies`]), in the shake test's frame.
pub fn push_shake_bodies(
    hand: &Hand,
    pose: &HandPose,
    object: &PreparedObject,
    params: &ShakeTestParams,
    out: &mut Vec<ShakeBody>,
) {
    let squeezed = squeezed_pose(hand, pose, params.squeeze_rad, params.palm_squeeze_m);
    let (mut at_grasp, mut at_squeeze) = (Vec::new(), Vec::new());
    hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut at_grasp);
    hand.world_from_links(&squeezed.world_from_palm, &squeezed.joints, &mut at_squeeze);
    let near = colliders_near_object(hand, &at_grasp, object, params.link_margin_m);
    let poses = LinkPoses {
        grasp: &at_grasp,
        squeezed: &at_squeeze,
        joints_grasp: &pose.joints,
        joints_squeezed: &squeezed.joints,
    };
    let first = out.len();
    match params.grip {
        Grip::Kinematic => kinematic_grip_bodies(hand, &poses, &near, out),
        Grip::Motor => motor_grip_bodies(hand, &poses, &near, params, out),
    }
    into_shake_frame(object, &mut out[first..]);
}

/// Every link's pose and every joint's value, at the grasp and squeezed.
pub struct LinkPoses<'a> {
    pub grasp: &'a [Pose],
    pub squeezed: &'a [Pose],
    pub joints_grasp: &'a [f32],
    pub joints_squeezed: &'a [f32],
}

/// The design card's grip: one kinematic body per link with colliders near the object.
pub fn kinematic_grip_bodies(hand: &Hand, poses: &LinkPoses, near: &[(usize, usize)], out: &mut Vec<ShakeBody>) {
    for (l, link) in hand.model.links.iter().enumerate() {
        let colliders: Vec<_> = near
            .iter()
            .filter(|(nl, _)| *nl == l)
            .map(|&(_, c)| (link.colliders[c].link_from_shape, link.colliders[c].shape.clone()))
            .collect();
        if !colliders.is_empty() {
            out.push(ShakeBody {
                colliders,
                world_from_body_grasp: poses.grasp[l],
                world_from_body_squeezed: poses.squeezed[l],
                drive: BodyDrive::Kinematic,
            });
        }
    }
}

/// A hand's rigid bodies in the motor grip. The links from the URDF root down to the palm
/// link form one body, kinematic or on a compliant wrist (an arm or wrist above the palm is held
/// as the grasp placed it);
/// below the palm a link hangs on its parent's body through a fixed joint and starts a body of
/// its own through a moving one. A body is kept when it, or a body below it, has a collider
/// near the object: the others cannot touch it and do not move the palm.
pub struct GripBodies {
    /// Per link, its body's first link (the body's frame; the palm link for the kinematic body).
    pub body_of: Vec<usize>,
    /// The links that start bodies, palm first, then in joint order.
    pub starts: Vec<usize>,
    /// Per body-starting link, whether the body is kept.
    pub keep: Vec<bool>,
    /// Per link, whether it is the palm or above it (in the kinematic body).
    pub above_palm: Vec<bool>,
}

impl GripBodies {
    /// The bodies of `hand` with the colliders `near` (link, collider) near the object.
    pub fn of(hand: &Hand, near: &[(usize, usize)]) -> Self {
        let model = &hand.model;
        let mut above_palm = vec![false; model.links.len()];
        above_palm[hand.palm_link] = true;
        for joint in model.joints.iter().rev() {
            if above_palm[joint.child] {
                above_palm[joint.parent] = true;
            }
        }
        let mut body_of = vec![hand.palm_link; model.links.len()];
        let mut starts = vec![hand.palm_link];
        let mut parent_body = vec![usize::MAX; model.links.len()];
        for joint in &model.joints {
            if above_palm[joint.child] || joint.kind == JointKind::Fixed {
                body_of[joint.child] = body_of[joint.parent];
            } else {
                body_of[joint.child] = joint.child;
                parent_body[joint.child] = body_of[joint.parent];
                starts.push(joint.child);
            }
        }
        let mut keep = vec![false; model.links.len()];
        for &(l, _) in near {
            keep[body_of[l]] = true;
        }
        for &start in starts.iter().skip(1).rev() {
            if keep[start] {
                keep[parent_body[start]] = true;
            }
        }
        keep[hand.palm_link] = true;
        GripBodies {
            body_of,
            starts,
            keep,
            above_palm,
        }
    }

    /// Whether `link` belongs to a kept body.
    pub fn kept(&self, link: usize) -> bool {
        self.keep[self.body_of[link]]
    }

    /// Whether the grip holds `joint` at its grasp value: a moving joint whose child is the palm
    /// or above it.
    pub fn held(&self, joint: &Joint) -> bool {
        joint.kind != JointKind::Fixed && self.above_palm[joint.child]
    }

    /// Whether `link` starts a body of its own (the palm, or a link below it on a moving joint).
    pub fn starts_body(&self, link: usize) -> bool {
        self.body_of[link] == link
    }
}

/// Radius of the solid sphere whose inertia a body without any `<inertial>` gets (m).
pub const DEFAULT_LINK_RADIUS_M: f32 = 0.01;

/// A servo's torque (or force) limit: `effort_scale` times the URDF effort, or times
/// `default_effort` where the URDF gives 0.
pub fn servo_force_limit(urdf_effort: f32, effort_scale: f32, default_effort: f32) -> f32 {
    effort_scale * if urdf_effort > 0.0 { urdf_effort } else { default_effort }
}

/// A physical grip: the palm (with everything above it) is kinematic, or held by a compliant
/// wrist (`params.wrist`); every link below it that starts a body hangs from its parent body on
/// a servo-driven joint. Bodies with no near collider in themselves or below them are left out:
/// they cannot touch the object and do not move the palm.
pub fn motor_grip_bodies(
    hand: &Hand,
    poses: &LinkPoses,
    near: &[(usize, usize)],
    params: &ShakeTestParams,
    out: &mut Vec<ShakeBody>,
) {
    let model = &hand.model;
    let GripBodies {
        body_of, starts, keep, ..
    } = GripBodies::of(hand, near);
    let mut joint_of_child = vec![None; model.links.len()];
    for (i, joint) in model.joints.iter().enumerate() {
        joint_of_child[joint.child] = Some(i);
    }
    let palm = hand.palm_link;
    let mut index_of = vec![usize::MAX; model.links.len()];
    for &start in starts.iter().filter(|&&s| keep[s]) {
        let body_from_world = poses.grasp[start].inverse();
        let colliders = near
            .iter()
            .filter(|(l, _)| body_of[*l] == start)
            .map(|&(l, c)| {
                let collider = &model.links[l].colliders[c];
                (
                    body_from_world * poses.grasp[l] * collider.link_from_shape,
                    collider.shape.clone(),
                )
            })
            .collect();
        let drive = match joint_of_child[start] {
            Some(j) if start != palm => BodyDrive::Joint(servo(hand, j, start, &body_of, &index_of, poses, params)),
            _ if params.wrist.compliant => BodyDrive::Wrist(WristBody {
                mass: body_mass(hand, start, &body_of, poses, params.default_link_mass_kg),
                wrist: params.wrist,
            }),
            _ => BodyDrive::Kinematic,
        };
        index_of[start] = out.len();
        out.push(ShakeBody {
            colliders,
            world_from_body_grasp: poses.grasp[start],
            world_from_body_squeezed: poses.squeezed[start],
            drive,
        });
    }
}

/// The servo joint of model joint `j`, whose child link `start` starts a body.
fn servo(
    hand: &Hand,
    j: usize,
    start: usize,
    body_of: &[usize],
    index_of: &[usize],
    poses: &LinkPoses,
    params: &ShakeTestParams,
) -> ShakeJoint {
    let model = &hand.model;
    let joint = &model.joints[j];
    let parent_body = body_of[joint.parent];
    let x_to_axis = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, joint.axis));
    let parent_body_from_joint =
        poses.grasp[parent_body].inverse() * poses.grasp[joint.parent] * joint.parent_from_joint * x_to_axis;
    let coupling = joint.mimic.and_then(|m| {
        let master = index_of[model.joints[m.master].child];
        (master != usize::MAX).then_some(Coupling {
            master,
            multiplier: m.multiplier,
            offset: m.offset,
        })
    });
    ShakeJoint {
        parent: index_of[parent_body],
        parent_body_from_joint,
        body_from_joint: x_to_axis,
        prismatic: joint.kind == JointKind::Prismatic,
        limits: (joint.kind != JointKind::Continuous).then_some([joint.lower, joint.upper]),
        target_grasp: poses.joints_grasp[j],
        target_squeezed: poses.joints_squeezed[j],
        stiffness: params.servo_stiffness,
        damping: params.servo_damping,
        max_force: servo_force_limit(joint.effort, params.effort_scale, params.default_effort),
        mass: body_mass(hand, start, body_of, poses, params.default_link_mass_kg),
        armature: params.servo_armature_kg_m2,
        coupling,
    }
}

/// Mass properties of the body starting at link `start`, in its frame: the URDF inertials of
/// its links, or `default_mass_kg` as a 1 cm solid sphere at the origin when they give none.
fn body_mass(hand: &Hand, start: usize, body_of: &[usize], poses: &LinkPoses, default_mass_kg: f32) -> MassProperties {
    let body_from_world = poses.grasp[start].inverse();
    let mut total = MassProperties::default();
    for (l, link) in hand.model.links.iter().enumerate() {
        let Some(inertial) = link.inertial.filter(|_| body_of[l] == start) else {
            continue;
        };
        let [ixx, iyy, izz, ixy, ixz, iyz] = inertial.inertia_kg_m2;
        let tensor = Mat3::from_cols(
            Vec3::new(ixx, ixy, ixz),
            Vec3::new(ixy, iyy, iyz),
            Vec3::new(ixz, iyz, izz),
        );
        let body_from_inertial = body_from_world * poses.grasp[l] * inertial.link_from_inertial;
        total +=
            MassProperties::with_inertia_matrix(Vec3::ZERO, inertial.mass_kg, tensor).transform_by(&body_from_inertial);
    }
    if total.mass() > 0.0 {
        total
    } else {
        let r = DEFAULT_LINK_RADIUS_M;
        MassProperties::new(Vec3::ZERO, default_mass_kg, Vec3::splat(0.4 * default_mass_kg * r * r))
    }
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

/// Every (link, collider) of `hand`: tests give the grip and the scene all of them.
#[cfg(test)]
pub(crate) fn every_collider(hand: &Hand) -> Vec<(usize, usize)> {
    let links = hand.model.links.iter().enumerate();
    links
        .flat_map(|(l, link)| (0..link.colliders.len()).map(move |c| (l, c)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rh8d_right() -> Hand {
        crate::test_support::rh8d().right
    }

    /// The motor grip's bodies of `hand` at its preshape 0.3, unsqueezed, at the origin.
    fn preshape_bodies(hand: &Hand, near: &[(usize, usize)], params: &ShakeTestParams) -> Vec<ShakeBody> {
        let q = hand.preshape_joints(0.3);
        let (mut poses, mut out) = (Vec::new(), Vec::new());
        hand.world_from_links(&Pose::IDENTITY, &q, &mut poses);
        let link_poses = LinkPoses {
            grasp: &poses,
            squeezed: &poses,
            joints_grasp: &q,
            joints_squeezed: &q,
        };
        motor_grip_bodies(hand, &link_poses, near, params, &mut out);
        out
    }

    /// A 0.1 m cube centred at (0.2, 0, 0) in its file, prepared about the file's origin: its
    /// centre of mass is at (0.2, 0, 0) in the object frame, and the shake test's hulls and hand
    /// bodies are moved by (-0.2, 0, 0) so it simulates about the centre of mass. About the
    /// centre of mass nothing moves.
    #[test]
    fn the_shake_frame_has_its_origin_at_the_centre_of_mass() {
        use crate::object::mesh::tests::unit_cube;
        use crate::object::params::{ObjectOrigin, ObjectParams};
        let prepare = |origin| {
            let mut mesh = unit_cube(Vec3::new(0.2, 0.0, 0.0));
            mesh.vertices
                .iter_mut()
                .for_each(|v| *v = Vec3::new(0.2, 0.0, 0.0) + (*v - Vec3::new(0.2, 0.0, 0.0)) * 0.1);
            let loaded = crate::object::load::LoadedObject {
                id: "cube".into(),
                path: "cube.obj".into(),
                mesh,
                hulls: vec![],
                mass_kg: Some(0.5),
            };
            let params = ObjectParams {
                origin,
                ..ObjectParams::default()
            };
            crate::object::prepare::prepare_object(loaded, &params, 1).unwrap()
        };
        let hand = rh8d_right();
        let params = ShakeTestParams::default();
        let pose = HandPose {
            world_from_palm: Pose::from_translation(Vec3::new(0.0, 0.0, 0.3)),
            joints: hand.preshape_joints(0.3),
        };
        for (origin, shift) in [
            (ObjectOrigin::FileOrigin, Vec3::new(-0.2, 0.0, 0.0)),
            (ObjectOrigin::CentreOfMass, Vec3::ZERO),
        ] {
            let object = prepare(origin);
            let hulls = shake_hulls(&object, ObjectShape::Hulls);
            let centre = hulls.iter().flatten().fold(Vec3::ZERO, |a, v| a + *v) / hulls.iter().flatten().count() as f32;
            assert!(centre.length() < 1e-5, "{origin:?}: hull vertices' mean {centre:?}");
            let (mut at, mut bodies) = (Vec::new(), Vec::new());
            hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut at);
            push_shake_bodies(&hand, &pose, &object, &params, &mut bodies);
            let palm = &bodies[0];
            let moved = palm.world_from_body_grasp.translation - at[hand.palm_link].translation;
            assert!(
                (moved - shift).length() < 1e-6,
                "{origin:?}: palm body moved by {moved:?}"
            );
        }
    }

    /// With a compliant wrist the palm body is the one body held by it, with the mass of the
    /// palm body's links; nothing is kinematic.
    #[test]
    fn a_compliant_wrist_holds_the_palm_body_with_its_mass() {
        let hand = rh8d_right();
        let near = every_collider(&hand);
        let mut params = ShakeTestParams::default();
        params.wrist.compliant = true;
        let out = preshape_bodies(&hand, &near, &params);
        let wrists: Vec<_> = out
            .iter()
            .filter_map(|b| match &b.drive {
                BodyDrive::Wrist(w) => Some(w),
                _ => None,
            })
            .collect();
        assert_eq!(wrists.len(), 1, "one body on the wrist");
        assert!(!out.iter().any(|b| matches!(b.drive, BodyDrive::Kinematic)));
        let bodies = GripBodies::of(&hand, &near);
        let palm_body_mass: f32 = hand
            .model
            .links
            .iter()
            .enumerate()
            .filter(|(l, _)| bodies.body_of[*l] == hand.palm_link)
            .filter_map(|(_, link)| link.inertial.map(|i| i.mass_kg))
            .sum();
        assert!(palm_body_mass > 0.0, "the RH8D's palm body has inertials");
        let mass = wrists[0].mass.mass();
        assert!(
            (mass - palm_body_mass).abs() < 1e-4,
            "{mass} kg against {palm_body_mass} kg"
        );
    }

    /// Regression: the wrist joints above the RH8D's palm were servos, and the whole hand sagged
    /// on them under the squeeze. The palm and everything above it is one kinematic body.
    #[test]
    fn motor_grip_holds_the_links_above_the_palm_with_it() {
        let hand = rh8d_right();
        let near = every_collider(&hand);
        let bodies = GripBodies::of(&hand, &near);
        let mut link = hand.palm_link;
        let mut held = 0;
        while let Some(joint) = hand.model.joints.iter().find(|j| j.child == link) {
            assert_eq!(
                bodies.body_of[joint.parent], hand.palm_link,
                "link above the palm in the palm body"
            );
            held += (joint.kind != JointKind::Fixed) as usize;
            link = joint.parent;
        }
        assert!(held > 0, "the RH8D has moving joints above its palm");
        assert_eq!(bodies.starts[0], hand.palm_link, "the kinematic body is the palm's");
        let out = preshape_bodies(&hand, &near, &ShakeTestParams::default());
        let kinematic = out.iter().filter(|b| matches!(b.drive, BodyDrive::Kinematic)).count();
        let moving_below = hand
            .model
            .joints
            .iter()
            .filter(|j| j.kind != JointKind::Fixed && !bodies.above_palm[j.child])
            .count();
        assert_eq!(kinematic, 1, "one kinematic body");
        assert_eq!(
            out.len(),
            1 + moving_below,
            "one jointed body per moving joint below the palm"
        );
    }
}
