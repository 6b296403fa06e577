//! The hands' joints in rapier: joint values from body poses, the finger servos, the compliant
//! wrist, and the chain groups whose multibodies share one driven root.

use super::model::{BodyDrive, ShakeBody, ShakeJoint};
use crate::math::Pose;
use crate::physics::params::Wrist;
use rapier3d::dynamics::{
    GenericJoint, GenericJointBuilder, JointAxesMask, JointAxis, MotorModel, MultibodyDofCoupling, RigidBodyHandle,
};
use rapier3d::pipeline::PhysicsWorld;
use std::f32::consts::TAU;

/// Joint value of `joint` (angle about, or offset along, the joint frames' x axis) for the
/// bodies at `world_from_parent` and `world_from_child`.
pub(super) fn joint_value(joint: &ShakeJoint, world_from_parent: &Pose, world_from_child: &Pose) -> f32 {
    let relative =
        (*world_from_parent * joint.parent_body_from_joint).inverse() * (*world_from_child * joint.body_from_joint);
    if joint.prismatic {
        relative.translation.x
    } else {
        let q = relative.rotation;
        let half = q.x.atan2(q.w);
        let angle = 2.0 * half;
        (angle + std::f32::consts::PI).rem_euclid(TAU) - std::f32::consts::PI
    }
}

/// Per body, the driven root group of a finger chain's first jointed body (its parent is
/// kinematic), numbered in body order; chains whose joints are mimic-coupled share a group.
/// The bodies are checked ([`check_body`](super::model::check_body)): parents and coupling masters come earlier.
pub(super) fn chain_groups(bodies: &[ShakeBody]) -> Vec<Option<usize>> {
    // Each jointed body's chain: the index of its first jointed ancestor (or itself).
    let mut chain = vec![usize::MAX; bodies.len()];
    for (i, body) in bodies.iter().enumerate() {
        if let BodyDrive::Joint(j) = &body.drive {
            chain[i] = match bodies[j.parent].drive {
                BodyDrive::Joint(_) => chain[j.parent],
                BodyDrive::Kinematic | BodyDrive::Wrist(_) => i,
            };
        }
    }
    // Chains joined by a coupling share the smaller chain's id (a union over body order).
    let find = |chain: &[usize], mut c: usize| {
        while chain[c] != c {
            c = chain[c];
        }
        c
    };
    for (i, body) in bodies.iter().enumerate() {
        if let BodyDrive::Joint(ShakeJoint { coupling: Some(c), .. }) = &body.drive {
            if chain[c.master] != usize::MAX {
                let (a, b) = (find(&chain, chain[i]), find(&chain, chain[c.master]));
                let (low, high) = (a.min(b), a.max(b));
                chain[high] = low;
            }
        }
    }
    // (chain root, kinematic parent, group): chains on different parents never share a root.
    let mut groups: Vec<(usize, usize, usize)> = Vec::new();
    let mut out = vec![None; bodies.len()];
    for (i, body) in bodies.iter().enumerate() {
        let BodyDrive::Joint(j) = &body.drive else { continue };
        if !matches!(bodies[j.parent].drive, BodyDrive::Kinematic) {
            continue;
        }
        let root = find(&chain, chain[i]);
        let group = match groups.iter().find(|(r, p, _)| (*r, *p) == (root, j.parent)) {
            Some(&(_, _, g)) => g,
            None => {
                groups.push((root, j.parent, groups.len()));
                groups.len() - 1
            }
        };
        out[i] = Some(group);
    }
    out
}

/// Armature and the servo's damping on every servo's degree of freedom, and the mimic
/// couplings, once every joint is in its multibody (the link ids are final then).
pub(super) fn add_armature_and_couplings(world: &mut PhysicsWorld, bodies: &[ShakeBody], handles: &[RigidBodyHandle]) {
    for (i, body) in bodies.iter().enumerate() {
        let BodyDrive::Joint(j) = &body.drive else { continue };
        let Some(&link) = world.multibody_joints.rigid_body_link(handles[i]) else {
            continue;
        };
        let master = j
            .coupling
            .and_then(|c| Some((c, *world.multibody_joints.rigid_body_link(handles[c.master])?)));
        let Some(multibody) = world.multibody_joints.get_multibody_mut(link.multibody) else {
            continue;
        };
        if let Some(dof) = multibody.link(link.id).map(|l| l.assembly_id()) {
            if let Some(a) = multibody.armature_mut().get_mut(dof) {
                *a = j.armature;
            }
            // The servo's damping is implicit in the mass matrix, as MuJoCo's `implicitfast`
            // takes an actuator's `kv`; its motor carries the stiffness only. A mimic joint
            // has no servo, so no servo damping.
            if let Some(d) = multibody.damping_mut().get_mut(dof).filter(|_| j.coupling.is_none()) {
                *d += j.damping;
            }
        }
        if let Some((c, master)) = master.filter(|(_, m)| m.multibody == link.multibody) {
            let axis = if j.prismatic { 0 } else { 3 };
            multibody.add_dof_coupling(MultibodyDofCoupling {
                link1: master.id,
                dof1: 0,
                axis1: axis,
                link2: link.id,
                dof2: 0,
                axis2: axis,
                coeff: c.multiplier,
                offset: c.multiplier * grasp_value(bodies, c.master) + c.offset - grasp_value(bodies, i),
            });
        }
    }
}

/// The servo's free axis: x, turned about or slid along.
pub(super) fn servo_axis(joint: &ShakeJoint) -> JointAxis {
    if joint.prismatic {
        JointAxis::LinX
    } else {
        JointAxis::AngX
    }
}

/// The joint's value at the grasp poses of its bodies. A multibody starts every joint at
/// coordinate 0, so the rapier joint is defined relative to it: its frames coincide at the grasp
/// and its coordinate is `q - grasp_value`.
pub(super) fn grasp_value(bodies: &[ShakeBody], index: usize) -> f32 {
    match &bodies[index].drive {
        BodyDrive::Kinematic | BodyDrive::Wrist(_) => 0.0,
        BodyDrive::Joint(j) => joint_value(
            j,
            &bodies[j.parent].world_from_body_grasp,
            &bodies[index].world_from_body_grasp,
        ),
    }
}

/// The rapier joint of a servo whose value at the grasp is `q_grasp`: every axis locked but the
/// free one, which carries a force-based position motor (stiffness only: the damping is the
/// multibody's, [`add_armature_and_couplings`]) bounded by the effort limit unless the joint is
/// a mimic joint, and the limits where there are any, all relative to the grasp.
pub(super) fn servo_joint(
    joint: &ShakeJoint,
    world_from_parent: &Pose,
    world_from_child: &Pose,
    q_grasp: f32,
) -> GenericJoint {
    let locked = if joint.prismatic {
        JointAxesMask::LOCKED_PRISMATIC_AXES
    } else {
        JointAxesMask::LOCKED_REVOLUTE_AXES
    };
    let axis = servo_axis(joint);
    let mut builder = GenericJointBuilder::new(locked)
        .local_frame1(joint.parent_body_from_joint)
        .local_frame2(world_from_child.inverse() * *world_from_parent * joint.parent_body_from_joint)
        .contacts_enabled(false);
    // A mimic joint has no servo of its own (MuJoCo's scene gives it none): its coupling alone
    // moves it.
    if joint.coupling.is_none() {
        builder = builder
            .motor_model(axis, MotorModel::ForceBased)
            .motor_position(axis, joint.target_grasp - q_grasp, joint.stiffness, 0.0)
            .motor_max_force(axis, joint.max_force);
    }
    if let Some([lower, upper]) = joint.limits {
        builder = builder.limits(axis, [lower - q_grasp, upper - q_grasp]);
    }
    builder.build()
}

/// The rapier joint of a compliant wrist, from its driven root to the hand root: all six axes
/// free, each with a force-based position motor at the path (the frames coincide there),
/// bounded by the wrist's force or torque limit. rapier measures the three rotations as the
/// integrated relative angular velocity about the root's axes, MuJoCo's replay as three hinges
/// in series: the same for the small deflections a wrist spring allows.
pub(super) fn wrist_joint(wrist: &Wrist) -> GenericJoint {
    let mut builder = GenericJointBuilder::new(JointAxesMask::empty()).contacts_enabled(false);
    let axes = [
        JointAxis::LinX,
        JointAxis::LinY,
        JointAxis::LinZ,
        JointAxis::AngX,
        JointAxis::AngY,
        JointAxis::AngZ,
    ];
    for (a, axis) in axes.into_iter().enumerate() {
        let (stiffness, damping, max_force) = wrist.axis(a);
        builder = builder
            .motor_model(axis, MotorModel::ForceBased)
            .motor_position(axis, 0.0, stiffness, damping)
            .motor_max_force(axis, max_force);
    }
    builder.build()
}
