//! The shake test's tests: grips that hold or drop a box, servo and wrist forces, joints,
//! couplings, the protocol's phases and stop rule, and determinism.

use super::joints::joint_value;
use super::sim::Sim;
use super::*;
use crate::math::{Pose, Quat, Vec3};
use crate::physics::params::{
    FrictionModelName, Motion, MotionProfile, ObjectColliders, ShakeMode, ShakeParams, SimFrame, Wrist,
};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::SharedShape;
use std::f32::consts::TAU;

const HALF: f32 = 0.05;

fn box_object() -> ShakeObject {
    ShakeObject::new(&[box_corners(Vec3::splat(-HALF), Vec3::splat(HALF))], 0.5).unwrap()
}

/// The eight corners of the axis-aligned box from `min` to `max`.
fn box_corners(min: Vec3, max: Vec3) -> Vec<Vec3> {
    let mut corners = Vec::with_capacity(8);
    for x in [min.x, max.x] {
        for y in [min.y, max.y] {
            for z in [min.z, max.z] {
                corners.push(Vec3::new(x, y, z));
            }
        }
    }
    corners
}

/// A 0.5 kg tetrahedron 5 m away, for tests of links that must not touch the object.
fn distant_object() -> ShakeObject {
    let far: Vec<Vec3> = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z]
        .iter()
        .map(|v| *v * 0.1 + Vec3::new(5.0, 0.0, 0.0))
        .collect();
    ShakeObject::new(&[far], 0.5).unwrap()
}

/// A kinematic cuboid touching the object at `contact` (centre of the link) and pushed
/// `squeeze` metres further along `inward`.
fn cuboid_link(half: Vec3, contact: Vec3, inward: Vec3, squeeze: f32) -> ShakeBody {
    ShakeBody::kinematic(
        SharedShape::cuboid(half.x, half.y, half.z),
        Pose::from_translation(contact),
        Pose::from_translation(contact + inward * squeeze),
    )
}

/// Two flat plates on the +x (right hand) and -x (left hand) faces, squeezed 3 mm in.
fn two_plate_grasp() -> Vec<ShakeBody> {
    let half = Vec3::new(0.005, 0.04, 0.04);
    vec![
        cuboid_link(half, Vec3::X * (HALF + 0.005), -Vec3::X, 0.003),
        cuboid_link(half, -Vec3::X * (HALF + 0.005), Vec3::X, 0.003),
    ]
}

/// A kinematic palm below the box with two prismatic fingers (plates on the +x and -x
/// faces) whose servos squeeze 3 mm past contact with at most `max_force` newtons each.
fn servo_gripper(max_force: f32) -> Vec<ShakeBody> {
    servo_gripper_inside(max_force, 0.0)
}

/// [`servo_gripper`] with both plates starting `inside` metres inside the box.
fn servo_gripper_inside(max_force: f32, inside: f32) -> Vec<ShakeBody> {
    servo_gripper_on(BodyDrive::Kinematic, max_force, inside)
}

/// [`servo_gripper_inside`] with the palm driven by `palm`.
fn servo_gripper_on(palm_drive: BodyDrive, max_force: f32, inside: f32) -> Vec<ShakeBody> {
    let palm = Pose::from_translation(Vec3::new(0.0, 0.0, -HALF - 0.03));
    let plate = SharedShape::cuboid(0.005, 0.04, 0.04);
    let mut bodies = vec![ShakeBody {
        colliders: Vec::new(),
        world_from_body_grasp: palm,
        world_from_body_squeezed: palm,
        drive: palm_drive,
    }];
    for inward in [-Vec3::X, Vec3::X] {
        // The finger's joint x axis points inward; its body sits at the contact.
        let contact = -inward * (HALF + 0.005 - inside);
        let body_pose = Pose::from_translation(contact);
        let joint_frame = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, inward));
        bodies.push(ShakeBody {
            colliders: vec![(Pose::IDENTITY, plate.clone())],
            world_from_body_grasp: body_pose,
            world_from_body_squeezed: body_pose,
            drive: BodyDrive::Joint(ShakeJoint {
                parent: 0,
                parent_body_from_joint: palm.inverse() * body_pose * joint_frame,
                body_from_joint: joint_frame,
                prismatic: true,
                limits: Some([-0.05, 0.05]),
                target_grasp: 0.0,
                target_squeezed: 0.003,
                stiffness: 2.0e4,
                damping: 50.0,
                max_force,
                // A 50 g plate of 1 x 8 x 8 cm: I = m (b^2 + c^2) / 12.
                mass: MassProperties::new(Vec3::ZERO, 0.05, Vec3::new(5.3e-5, 2.7e-5, 2.7e-5)),
                armature: 0.0,
                coupling: None,
            }),
        });
    }
    bodies
}

/// Two 50 g plates on the +x and -x faces, each a hand root on its own `wrist`, whose path
/// goes `squeeze` metres past contact.
fn wrist_plates(wrist: Wrist, squeeze: f32) -> Vec<ShakeBody> {
    let plate = SharedShape::cuboid(0.005, 0.04, 0.04);
    let mass = MassProperties::new(Vec3::ZERO, 0.05, Vec3::new(5.3e-5, 2.7e-5, 2.7e-5));
    [-Vec3::X, Vec3::X]
        .map(|inward| {
            let contact = -inward * (HALF + 0.005);
            ShakeBody {
                colliders: vec![(Pose::IDENTITY, plate.clone())],
                world_from_body_grasp: Pose::from_translation(contact),
                world_from_body_squeezed: Pose::from_translation(contact + inward * squeeze),
                drive: BodyDrive::Wrist(WristBody { mass, wrist }),
            }
        })
        .to_vec()
}

fn compliant(stiffness_n_m: f32, max_force_n: f32) -> Wrist {
    Wrist {
        compliant: true,
        stiffness_n_m,
        max_force_n,
        ..Wrist::default()
    }
}

/// The settled grip force of two wrist plates squeezed 3 mm, and the test's result.
fn settled_wrist_grip(wrist: Wrist) -> (f32, ShakeResult) {
    let mut params = motor_grip_params();
    params.phases.clear();
    let (result, steps) = shake_test_traced(&box_object(), &wrist_plates(wrist, 0.003), &params).unwrap();
    (steps.last().expect("traced steps").normal_force_n, result)
}

/// A compliant wrist presses with its spring: at most stiffness x squeeze per plate, more
/// for a stiffer spring, and a limited one less than the same spring unlimited. rapier's soft
/// contacts sit in series with the spring (a plate sinks into the box), so doubling the
/// spring raises the force by less than twice: 1.47 times at the default solver.
#[test]
fn compliant_wrists_press_with_their_spring_force() {
    let weight = 0.5 * ShakeParams::default().gravity_m_s2;
    let (soft, result) = settled_wrist_grip(compliant(2000.0, 100.0));
    assert!(result.passed, "2000 N/m: {result:?}");
    assert!(
        soft >= weight && soft <= 1.1 * 2.0 * 2000.0 * 0.003,
        "2000 N/m x 3 mm on each plate: {soft:.2} N in all"
    );
    let (stiff, _) = settled_wrist_grip(compliant(4000.0, 100.0));
    assert!(
        stiff > 1.3 * soft,
        "4000 N/m presses harder: {stiff:.2} against {soft:.2} N"
    );
    // The contacts' push-out adds to what the limited springs press with, so the bound is
    // loose; the unlimited spring of the same stiffness (whose force rapier's soft contacts
    // bound near 18 N at 4 substeps, 31 N at 2) shows that the limit is what holds.
    let (limited, _) = settled_wrist_grip(compliant(1e5, 8.0));
    let (unlimited, _) = settled_wrist_grip(compliant(1e5, 1e4));
    assert!(
        limited <= 1.5 * 2.0 * 8.0 && unlimited > 1.1 * limited,
        "1e5 N/m springs limited to 8 N per axis: {limited:.2} N in all, unlimited {unlimited:.2} N"
    );
}

/// The control for the wrist's limit: 1 N per axis cannot carry a 4.9 N box.
#[test]
fn a_wrist_too_weak_for_the_weight_drops_the_box() {
    let (_, result) = settled_wrist_grip(compliant(2000.0, 1.0));
    assert!(!result.passed, "{result:?}");
}

/// The wrists carry the box through every shake motion: the hands' path moves the plates,
/// and their friction the box.
#[test]
fn compliant_wrists_carry_the_box_through_every_shake_motion() {
    let result = shake_test(
        &box_object(),
        &wrist_plates(compliant(2.0e4, 50.0), 0.003),
        &motor_grip_params(),
    )
    .unwrap();
    assert!(result.passed, "{result:?}");
    assert_eq!(result.phases.len(), 7, "settle and six phases ran");
}

/// A 300 g palm on a stiff, 50 N wrist, for [`servo_gripper_on`].
fn wrist_palm() -> BodyDrive {
    BodyDrive::Wrist(WristBody {
        mass: MassProperties::new(Vec3::ZERO, 0.3, Vec3::splat(3e-4)),
        wrist: compliant(2.0e4, 50.0),
    })
}

/// The shipped configuration: servo fingers in one multibody under a palm on a compliant
/// wrist. With ample effort they carry the box through every shake motion; with 1 N each
/// they drop it, whatever the wrist.
#[test]
fn servo_fingers_on_a_compliant_wrist_hold_the_box_and_drop_it_when_weak() {
    let strong = shake_test(
        &box_object(),
        &servo_gripper_on(wrist_palm(), 40.0, 0.0),
        &motor_grip_params(),
    )
    .unwrap();
    assert!(strong.passed, "40 N servos on a wrist: {strong:?}");
    assert_eq!(strong.phases.len(), 7, "settle and six phases ran");
    let weak = shake_test(
        &box_object(),
        &servo_gripper_on(wrist_palm(), 1.0, 0.0),
        &motor_grip_params(),
    )
    .unwrap();
    assert!(!weak.passed, "1 N servos on a wrist: {weak:?}");
}

/// The settings the motor grip is tested with: the defaults.
fn motor_grip_params() -> ShakeParams {
    ShakeParams::default()
}

#[test]
fn servo_fingers_with_ample_effort_hold_the_box() {
    let result = shake_test(&box_object(), &servo_gripper(40.0), &motor_grip_params()).unwrap();
    assert!(result.passed, "servo gripper, 40 N per finger, friction 1: {result:?}");
}

/// Seating holds the object still while the servos give way to the contacts: plates
/// starting 3 mm inside the box end the seat shallower, the box has not moved, and the grip
/// still holds it.
#[test]
fn seating_pushes_fingers_out_of_a_held_object() {
    let params = ShakeParams {
        seat_s: 0.1,
        ..motor_grip_params()
    };
    let seat_steps = params.steps_in(params.seat_s);
    let (result, steps) = shake_test_traced(&box_object(), &servo_gripper_inside(40.0, 0.003), &params).unwrap();
    let seat = &steps[..seat_steps];
    for (k, step) in seat.iter().enumerate() {
        let moved = Vec3::from(step.object_position_m).length();
        assert!(moved < 2e-4, "seat step {k}: the held box moved {:.3} mm", moved * 1e3);
    }
    let depth = |k: usize| seat[k].deepest_penetration_m;
    let (first, last) = (depth(0), depth(seat_steps - 1));
    assert!(first > 0.0025, "the plates start inside the box: {:.2} mm", first * 1e3);
    assert!(
        last < first - 3e-4,
        "seating left the plates {:.2} mm deep (first step {:.2} mm)",
        last * 1e3,
        first * 1e3
    );
    assert!(result.passed, "seated servo gripper: {result:?}");
}

/// Held through the squeeze, the object stays where it started while the servos close on it
/// and is released into a grip already made. Without the hold the box falls until the squeeze
/// catches it, and slips further while settling. The servos are soft (2000 N/m, 6 N at the
/// squeezed target) so that the grip takes about 40 ms of the squeeze to carry the weight.
#[test]
fn a_hold_through_the_squeeze_releases_the_object_into_a_made_grip() {
    let mut gripper = servo_gripper(40.0);
    for body in &mut gripper {
        if let BodyDrive::Joint(joint) = &mut body.drive {
            joint.stiffness = 2.0e3;
        }
    }
    let held = ShakeParams {
        hold_through_squeeze: true,
        ..motor_grip_params()
    };
    let squeeze_steps = held.steps_in(held.squeeze_s);
    let (held_result, steps) = shake_test_traced(&box_object(), &gripper, &held).unwrap();
    for (k, step) in steps[..squeeze_steps].iter().enumerate() {
        let moved = Vec3::from(step.object_position_m).length();
        assert!(
            moved < 2e-4,
            "squeeze step {k}: the held box moved {:.3} mm",
            moved * 1e3
        );
        assert_eq!((step.slip_m, step.slip_rad), (0.0, 0.0), "squeeze step {k}");
    }
    let weight_n = 0.5 * held.gravity_m_s2;
    let grip_n = steps[squeeze_steps - 1].normal_force_n;
    assert!(grip_n > 2.0 * weight_n, "grip at release {grip_n} N");
    let falling = ShakeParams {
        hold_through_squeeze: false,
        ..held.clone()
    };
    let fell = shake_test(&box_object(), &gripper, &falling).unwrap();
    let (held_slip, fell_slip) = (
        held_result.phases[0].max_translation_m,
        fell.phases[0].max_translation_m,
    );
    assert!(
        held_slip < 0.5 * fell_slip,
        "settle slip held {:.2} mm, falling {:.2} mm",
        held_slip * 1e3,
        fell_slip * 1e3
    );
    assert!(held_result.passed, "{held_result:?}");
}

#[test]
fn servo_fingers_too_weak_for_the_weight_drop_the_box() {
    // 0.5 kg needs 4.9 N of friction; two fingers of 1 N each give at most 2 N.
    let result = shake_test(&box_object(), &servo_gripper(1.0), &motor_grip_params()).unwrap();
    assert!(!result.passed, "servo gripper, 1 N per finger: {result:?}");
}

#[test]
fn servo_fingers_without_friction_drop_the_box() {
    let params = ShakeParams {
        friction: 0.0,
        ..motor_grip_params()
    };
    let result = shake_test(&box_object(), &servo_gripper(40.0), &params).unwrap();
    assert!(!result.passed, "servo gripper, friction 0: {result:?}");
}

/// Regression: rapier gives the links of a multibody with a kinematic root no velocity, so
/// a servo grip that was teleported along the shake left the object behind (its slip was
/// the full 2 cm amplitude in every phase). The root is now a driven dynamic body.
#[test]
fn servo_grip_carries_the_box_through_every_shake_motion() {
    let result = shake_test(&box_object(), &servo_gripper(40.0), &motor_grip_params()).unwrap();
    for phase in &result.phases[1..] {
        assert!(
            phase.max_translation_m < 0.01,
            "servo gripper, phase {}: the box slipped {:.1} mm of the 20 mm shake",
            phase.name,
            phase.max_translation_m * 1e3
        );
    }
    assert_eq!(result.phases.len(), 1 + ShakeParams::default().phases.len());
}

/// The servo grip's force is bounded by the servos: once settled, the plates press the 0.5 kg
/// box with at least its weight over the friction coefficient in all (it is held) and at
/// most the two plates' 2 x 40 N effort (plus what friction carries of the weight).
#[test]
fn servo_grip_force_is_bounded_by_the_effort_and_holds_the_weight() {
    let mut params = motor_grip_params();
    params.phases.clear();
    let (result, steps) = shake_test_traced(&box_object(), &servo_gripper(40.0), &params).unwrap();
    assert!(result.passed, "{result:?}");
    let settled = steps.last().expect("traced steps");
    let weight = 0.5 * params.gravity_m_s2;
    assert!(
        settled.normal_force_n >= weight / params.friction && settled.normal_force_n <= 2.0 * 40.0 + weight,
        "settled grip force {:.1} N, weight {weight:.1} N, effort 2 x 40 N: {settled:?}",
        settled.normal_force_n
    );
    let simulated = params.steps_in(params.squeeze_s) + params.steps_in(params.settle_s);
    assert_eq!(steps.len(), simulated, "one record per simulated step");
    assert_eq!(settled.servo_errors.len(), 2, "one error per servo");
}

/// The box as two hulls, its -y and +y halves: each plate touches both. As a compound, rapier
/// merges the two manifolds, whose normals agree, into one solver cluster that holds the
/// impulses; as a collider per part, each plate has a contact pair with each half.
fn two_hull_box_object() -> ShakeObject {
    let half = |y0: f32, y1: f32| box_corners(Vec3::new(-HALF, y0, -HALF), Vec3::new(HALF, y1, HALF));
    ShakeObject::new(&[half(-HALF, 0.0), half(0.0, HALF)], 0.5).unwrap()
}

/// Regression: the traced grip force of a compound object counts the impulses of the solver's
/// clusters (it read only the plain manifolds', 0 N for merged ones), and only the points
/// solved at the step (a cluster keeps older points' impulses). With either kind of object
/// collider, the settled force equals what the two servos push with, stiffness times how far
/// each stays from its target; as a compound, the two-hull box is gripped within 15% as hard
/// as the one-hull box. As one collider per part each plate gets a manifold from both halves,
/// twice the contact points, stiffer together: it stays further from its target and presses
/// harder (67 N against 44 N), as a link across a seam of a decomposition does.
#[test]
fn traced_grip_force_counts_the_clusters_of_a_compound_object() {
    let gripper = servo_gripper(40.0);
    let BodyDrive::Joint(servo) = &gripper[1].drive else {
        panic!("finger 1 is jointed")
    };
    let servo_stiffness = servo.stiffness;
    let mut forces = Vec::new();
    for colliders in [ObjectColliders::Compound, ObjectColliders::PerPart] {
        let mut params = motor_grip_params();
        params.phases.clear();
        params.object_colliders = colliders;
        for (name, object) in [("one hull", box_object()), ("two hulls", two_hull_box_object())] {
            let (result, steps) = shake_test_traced(&object, &gripper, &params).unwrap();
            assert!(result.passed, "{colliders:?}, {name}: {result:?}");
            let settled = steps.last().expect("traced steps");
            let pushed: f32 = settled.servo_errors.iter().map(|e| servo_stiffness * e.abs()).sum();
            assert!(
                (settled.normal_force_n - pushed).abs() <= 0.05 * pushed,
                "{colliders:?}, {name}: traced {:.1} N, servos push {pushed:.1} N",
                settled.normal_force_n
            );
            forces.push(settled.normal_force_n);
        }
    }
    let [one, two, one_per_part, two_per_part] = forces[..] else {
        unreachable!()
    };
    assert!(
        one > 10.0 && (two - one).abs() <= 0.15 * one && one_per_part == one,
        "settled grip force: one hull {one:.1} N, two hulls {two:.1} N (compound), one hull {one_per_part:.1} N (per part)"
    );
    assert!(
        two_per_part > 1.3 * one,
        "two hulls per part {two_per_part:.1} N, one hull {one:.1} N"
    );
}

#[test]
fn joint_value_reads_the_servo_axis() {
    let bodies = servo_gripper(40.0);
    let BodyDrive::Joint(j) = &bodies[1].drive else {
        panic!("finger 1 is jointed")
    };
    let parent = bodies[0].world_from_body_grasp;
    let inward = j.body_from_joint.rotation * Vec3::X;
    let moved = Pose::from_translation(inward * 0.004) * bodies[1].world_from_body_grasp;
    let q = joint_value(j, &parent, &moved);
    assert!((q - 0.004).abs() < 1e-6, "prismatic value after 4 mm inward: {q}");
    let mut hinge = j.clone();
    hinge.prismatic = false;
    let turned = bodies[1].world_from_body_grasp
        * j.body_from_joint
        * Pose::from_rotation(Quat::from_rotation_x(0.3))
        * j.body_from_joint.inverse();
    let q = joint_value(&hinge, &parent, &turned);
    assert!((q - 0.3).abs() < 1e-5, "revolute value after 0.3 rad: {q}");
}

/// Regressions: a multibody starts every joint at coordinate 0, so a finger grasped at
/// 0.5 rad snapped open; and without armature rapier's implicit servo on a 40 g link sagged
/// 0.2 rad under its own weight (0.0006 rad at its stiffness). A hinged link at 0.5 rad,
/// far from the object, must stay there within 0.005 rad.
#[test]
fn servo_link_stays_at_its_grasp_angle_under_gravity() {
    let axis = Vec3::Y;
    let x_to_axis = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, axis));
    let hinge = Pose::from_translation(Vec3::new(0.0, 0.0, 0.05));
    let at = |q: f32| hinge * Pose::from_rotation(Quat::from_axis_angle(axis, q));
    let palm = ShakeBody {
        colliders: Vec::new(),
        world_from_body_grasp: Pose::IDENTITY,
        world_from_body_squeezed: Pose::IDENTITY,
        drive: BodyDrive::Kinematic,
    };
    let finger = ShakeBody {
        colliders: Vec::new(),
        world_from_body_grasp: at(0.5),
        world_from_body_squeezed: at(0.5),
        drive: BodyDrive::Joint(ShakeJoint {
            parent: 0,
            parent_body_from_joint: hinge * x_to_axis,
            body_from_joint: x_to_axis,
            prismatic: false,
            limits: Some([-1.0, 1.0]),
            target_grasp: 0.5,
            target_squeezed: 0.5,
            stiffness: 20.0,
            damping: 0.05,
            max_force: 10.0,
            mass: MassProperties::new(Vec3::new(0.03, 0.0, 0.0), 0.04, Vec3::splat(1e-6)),
            armature: 1e-3,
            coupling: None,
        }),
    };
    let bodies = [palm, finger];
    let object = distant_object();
    let params = ShakeParams::default();
    let mut sim = Sim::build(&object, &bodies, &params).unwrap();
    let BodyDrive::Joint(joint) = &bodies[1].drive else {
        unreachable!()
    };
    for step in 1..=60 {
        sim.step(&bodies, Pose::IDENTITY, 1.0);
        let q = joint_value(
            joint,
            sim.world.bodies[sim.bodies[0]].position(),
            sim.world.bodies[sim.bodies[1]].position(),
        );
        assert!(
            (q - 0.5).abs() < 0.005,
            "step {step}: the finger is at {q} rad, grasped at 0.5"
        );
    }
}

/// Regression: a mimic joint carried a servo of its own, holding it at its grasp angle with
/// the servo's stiffness and damping, which MuJoCo's scene (an equality, no actuator) does
/// not have; squeezed by 0.2 rad, a master with one such follower reached only 0.1 rad. The
/// master must reach its target, the follower follow it, and the follower's degree of
/// freedom carry rapier's damping only.
#[test]
fn a_mimic_joint_follows_its_master_with_no_servo_of_its_own() {
    let axis = Vec3::Y;
    let x_to_axis = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, axis));
    let hinge = Pose::from_translation(Vec3::new(0.0, 0.0, 0.05));
    let link = Pose::from_translation(Vec3::new(0.03, 0.0, 0.0));
    let servo = |parent: usize, parent_body_from_joint: Pose, squeezed: f32, coupling: Option<Coupling>| {
        BodyDrive::Joint(ShakeJoint {
            parent,
            parent_body_from_joint,
            body_from_joint: x_to_axis,
            prismatic: false,
            limits: Some([-1.0, 1.0]),
            target_grasp: 0.0,
            target_squeezed: squeezed,
            stiffness: 20.0,
            damping: 0.2,
            max_force: 10.0,
            mass: MassProperties::new(Vec3::new(0.015, 0.0, 0.0), 0.02, Vec3::splat(1e-6)),
            armature: 1e-3,
            coupling,
        })
    };
    let body = |at: Pose, drive: BodyDrive| ShakeBody {
        colliders: Vec::new(),
        world_from_body_grasp: at,
        world_from_body_squeezed: at,
        drive,
    };
    let follower = Coupling {
        master: 1,
        multiplier: 1.0,
        offset: 0.0,
    };
    let bodies = [
        body(Pose::IDENTITY, BodyDrive::Kinematic),
        body(hinge, servo(0, hinge * x_to_axis, 0.2, None)),
        body(hinge * link, servo(1, link * x_to_axis, 0.0, Some(follower))),
    ];
    let object = distant_object();
    let mut sim = Sim::build(&object, &bodies, &ShakeParams::default()).unwrap();
    sim.gravity_world = Vec3::ZERO;
    for _ in 0..120 {
        sim.step(&bodies, Pose::IDENTITY, 1.0);
    }
    let value = |i: usize| {
        let BodyDrive::Joint(joint) = &bodies[i].drive else {
            unreachable!()
        };
        let at = |b: usize| *sim.world.bodies[sim.bodies[b]].position();
        joint_value(joint, &at(joint.parent), &at(i))
    };
    let (master, mimic) = (value(1), value(2));
    assert!((master - 0.2).abs() < 0.01, "the master reached {master} rad of 0.2");
    assert!(
        (mimic - master).abs() < 0.005,
        "the mimic joint is at {mimic} rad, its master at {master}"
    );
    let link = *sim.world.multibody_joints.rigid_body_link(sim.bodies[2]).unwrap();
    let multibody = sim.world.multibody_joints.get_multibody(link.multibody).unwrap();
    let dof = multibody.link(link.id).unwrap().assembly_id();
    assert_eq!(
        multibody.damping()[dof],
        MULTIBODY_ANGULAR_DAMPING,
        "the mimic joint's damping"
    );
}

/// [`MULTIBODY_ANGULAR_DAMPING`] is what rapier puts on a servo hinge's and a wrist's
/// angular degrees of freedom, and nothing on linear ones (MuJoCo's scenes copy it); a
/// servo's own damping is added to its degree of freedom.
#[test]
fn rapier_damps_free_angular_dofs_by_the_exported_constant() {
    let mut bodies = servo_gripper_on(wrist_palm(), 40.0, 0.0);
    // One revolute finger on the wrist palm, beside the two prismatic ones.
    let mut hinge = bodies[1].clone();
    if let BodyDrive::Joint(j) = &mut hinge.drive {
        j.prismatic = false;
    }
    bodies.push(hinge);
    let sim = Sim::build(&box_object(), &bodies, &ShakeParams::default()).unwrap();
    let link = *sim.world.multibody_joints.rigid_body_link(sim.bodies[0]).unwrap();
    let multibody = sim.world.multibody_joints.get_multibody(link.multibody).unwrap();
    let damping: Vec<f32> = multibody.damping().iter().copied().collect();
    let a = MULTIBODY_ANGULAR_DAMPING;
    // The driven root's free joint, the wrist's six, two slides and the hinge; each servo's
    // own damping (50 here) is implicit too.
    let expected = [0.0, 0.0, 0.0, a, a, a, 0.0, 0.0, 0.0, a, a, a, 50.0, 50.0, a + 50.0];
    assert_eq!(damping, expected);
}

#[test]
fn joint_parent_must_come_first() {
    let mut bodies = servo_gripper(40.0);
    bodies.swap(0, 1);
    let err = shake_test(&box_object(), &bodies, &ShakeParams::default()).unwrap_err();
    assert!(matches!(err, ShakeError::InvalidBody { index: 0, .. }), "{err:?}");
}

#[test]
fn object_without_links_falls() {
    let result = shake_test(&box_object(), &[], &ShakeParams::default()).unwrap();
    assert!(
        !result.passed && result.max_translation_m > 0.02,
        "free box: {result:?}"
    );
}

#[test]
fn stop_at_verdict_keeps_every_verdict_and_stops_failures_sooner() {
    let full = ShakeParams {
        stop_at_verdict: false,
        ..ShakeParams::default()
    };
    let slippery = |base: &ShakeParams| ShakeParams {
        friction: 0.0,
        ..base.clone()
    };
    let cases: [(&str, Vec<ShakeBody>, ShakeParams, ShakeParams); 3] = [
        ("two plates", two_plate_grasp(), ShakeParams::default(), full.clone()),
        (
            "two plates, friction 0",
            two_plate_grasp(),
            slippery(&ShakeParams::default()),
            slippery(&full),
        ),
        ("no hands", Vec::new(), ShakeParams::default(), full.clone()),
    ];
    for (name, bodies, stopping, running) in cases {
        let early = shake_test(&box_object(), &bodies, &stopping).unwrap();
        let late = shake_test(&box_object(), &bodies, &running).unwrap();
        assert_eq!(early.passed, late.passed, "{name}: {early:?} against {late:?}");
        if late.passed {
            assert_eq!(early, late, "{name}: a pass runs every phase either way");
        } else {
            assert!(early.aborted, "{name}: a failure stops at the verdict: {early:?}");
            assert!(
                early.max_translation_m > stopping.max_translation_m
                    || early.max_rotation_rad > stopping.max_rotation_rad,
                "{name}: it stops only past a threshold: {early:?}"
            );
            assert!(early.max_translation_m <= late.max_translation_m, "{name}");
        }
    }
}

#[test]
fn box_mass_matches_requested_mass() {
    let sim = Sim::build(&box_object(), &[], &ShakeParams::default()).unwrap();
    let mass = sim.world.bodies[sim.object].mass();
    assert!((mass - 0.5).abs() < 1e-4, "box mass {mass}");
}

#[test]
fn two_plates_with_friction_hold_the_box() {
    let result = shake_test(&box_object(), &two_plate_grasp(), &ShakeParams::default()).unwrap();
    assert_eq!(result.phases.len(), 7, "settle + six phases: {result:?}");
    assert!(result.passed, "two plates, friction 1: {result:?}");
}

#[test]
fn two_plates_without_friction_drop_the_box() {
    let params = ShakeParams {
        friction: 0.0,
        ..ShakeParams::default()
    };
    let result = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
    assert!(!result.passed, "two plates, friction 0: {result:?}");
}

#[test]
fn single_fingertip_does_not_hold() {
    let tip = Vec3::splat(0.005);
    let cases = [
        ("top", Vec3::Z * (HALF + 0.005), -Vec3::Z),
        ("side", Vec3::X * (HALF + 0.005), -Vec3::X),
    ];
    for (name, contact, inward) in cases {
        let links = [cuboid_link(tip, contact, inward, 0.003)];
        let result = shake_test(&box_object(), &links, &ShakeParams::default()).unwrap();
        assert!(!result.passed, "single fingertip on {name}: {result:?}");
    }
}

#[test]
fn same_inputs_give_bitwise_equal_results() {
    let params = ShakeParams::default();
    let a = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
    let b = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
    assert_eq!(a.phases.len(), b.phases.len(), "phase counts differ");
    for (pa, pb) in a.phases.iter().zip(&b.phases) {
        assert_eq!(
            (pa.max_translation_m.to_bits(), pa.max_rotation_rad.to_bits()),
            (pb.max_translation_m.to_bits(), pb.max_rotation_rad.to_bits()),
            "phase {} differs: {pa:?} vs {pb:?}",
            pa.name
        );
    }
    assert_eq!(a, b, "results differ");
}

#[test]
fn gravity_six_directions_holds_squeezed_box() {
    let params = ShakeParams {
        mode: ShakeMode::GravitySixDirections,
        ..ShakeParams::default()
    };
    let result = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
    let names: Vec<&str> = result.phases.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "settle",
            "gravity_+x",
            "gravity_-x",
            "gravity_+y",
            "gravity_-y",
            "gravity_+z",
            "gravity_-z"
        ],
        "six gravity phases after settle"
    );
    assert!(result.passed, "gravity six directions, friction 1: {result:?}");
}

#[test]
fn degenerate_hull_is_an_error() {
    let flat = [vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)]];
    let err = ShakeObject::new(&flat, 1.0).unwrap_err();
    assert_eq!(err, ShakeError::DegenerateHull { index: 0 }, "flat hull");
}

/// The step budget counts exactly the steps a held grasp's full test simulates, settle and
/// every phase included.
#[test]
fn total_substeps_is_the_number_of_simulated_steps() {
    let params = ShakeParams {
        stop_at_verdict: false,
        seat_s: 0.05,
        ..ShakeParams::default()
    };
    let (result, steps) = shake_test_traced(&box_object(), &two_plate_grasp(), &params).unwrap();
    assert!(result.passed && !result.aborted, "the plates hold the box: {result:?}");
    assert_eq!(steps.len() as u64 * params.substeps as u64, params.total_substeps());
}

/// The driven roots follow their paths: a servo grip squeezing and shaking the box leaves them
/// within 0.01 mm and 1e-4 rad of where they were driven after every step (at 100 kg and
/// 1 kg m^2 the squeeze turned them by up to 5e-4 rad a step).
#[test]
fn driven_roots_stay_on_their_paths_under_the_squeeze() {
    let params = motor_grip_params();
    let (result, steps) = shake_test_traced(&box_object(), &servo_gripper(40.0), &params).unwrap();
    assert!(result.passed, "{result:?}");
    let worst_m = steps.iter().map(|s| s.driven_lag_m).fold(0.0, f32::max);
    let worst_rad = steps.iter().map(|s| s.driven_lag_rad).fold(0.0, f32::max);
    assert!(worst_m < 1e-5 && worst_rad < 1e-4, "lag {worst_m} m, {worst_rad} rad");
}

/// Headroom is 1 minus the larger share of a threshold used: positive for a pass, 0 at a
/// threshold, negative past it.
#[test]
fn headroom_is_the_unused_share_of_the_nearer_threshold() {
    let params = ShakeParams::default();
    let (t, r) = (params.max_translation_m, params.max_rotation_rad);
    assert!((headroom(0.25 * t, 0.5 * r, &params) - 0.5).abs() < 1e-6);
    assert!((headroom(0.0, 0.0, &params) - 1.0).abs() < 1e-6);
    assert!(headroom(t, 0.1 * r, &params).abs() < 1e-6);
    assert!((headroom(0.1 * t, 1.5 * r, &params) + 0.5).abs() < 1e-6);
    let (result, _) = shake_test_traced(&box_object(), &servo_gripper(40.0), &motor_grip_params()).unwrap();
    assert!(
        result.passed && result.headroom > 0.0 && result.headroom <= 1.0,
        "{result:?}"
    );
}

/// How far a flat 0.5 kg block on a plane slides in 2 s (after 0.5 s of settling) under
/// gravity tilted by `tilt_deg`, with the shake test's solver settings, its friction model
/// `model` and friction `mu` on both the block and the plane.
fn block_slide_on_ramp_m(tilt_deg: f32, mu: f32, model: FrictionModelName) -> f32 {
    use rapier3d::prelude::{ColliderBuilder, RigidBodyBuilder, Vector};
    let params = ShakeParams {
        friction_model: model,
        ..ShakeParams::default()
    };
    let mut w = rapier3d::pipeline::PhysicsWorld::new();
    w.integration_parameters = super::sim::integration_parameters(&params);
    let t = tilt_deg.to_radians();
    w.gravity = Vector::new(9.81 * t.sin(), 0.0, -9.81 * t.cos());
    let ground = w.bodies.insert(RigidBodyBuilder::fixed());
    let plane = ColliderBuilder::cuboid(5.0, 5.0, 0.1)
        .translation(Vector::new(0.0, 0.0, -0.1))
        .friction(mu);
    w.colliders.insert_with_parent(plane, ground, &mut w.bodies);
    let block = w
        .bodies
        .insert(RigidBodyBuilder::dynamic().translation(Vector::new(0.0, 0.0, 0.02)));
    // Both at mu: rapier averages the two coefficients.
    let shape = ColliderBuilder::cuboid(0.05, 0.05, 0.02).mass(0.5).friction(mu);
    w.colliders.insert_with_parent(shape, block, &mut w.bodies);
    let steps = |s: f32| (s / w.integration_parameters.dt).round() as usize;
    let (settle, run) = (steps(0.5), steps(2.0));
    for _ in 0..settle {
        w.step();
    }
    let start = w.bodies[block].translation();
    for _ in 0..run {
        w.step();
    }
    (w.bodies[block].translation() - start).length()
}

/// The block's effective sliding friction, from its slide in 2 s at `tilt_deg`: sliding from
/// the start under kinetic friction mu_k, it accelerates at a = g (sin - mu_k cos) and covers
/// a (2.5^2 - 0.5^2) / 2 = 3a in the 2 s measured.
fn effective_sliding_friction(tilt_deg: f32, slid_m: f32) -> f32 {
    let t = tilt_deg.to_radians();
    (t.sin() - slid_m / (3.0 * 9.81)) / t.cos()
}

/// Static friction as Coulomb's law has it at the schedule's coefficient, with the shake test's
/// solver and either friction model: a block holds below the friction angle atan(mu) and
/// slides above it. rapier's simplified model (one cone per manifold) also slides as the law
/// has it, within 3%; its per-point cone model slides with about 0.89 mu (rapier 0.36), which
/// `--nocapture` prints (docs/mujoco-crosscheck.md).
#[test]
fn a_block_holds_below_the_friction_angle_and_slides_above_it() {
    for mu in [ShakeParams::default().friction, 0.5] {
        let angle = mu.atan().to_degrees();
        for model in [FrictionModelName::Coulomb, FrictionModelName::Simplified] {
            let held = block_slide_on_ramp_m(angle - 3.0, mu, model);
            assert!(
                held < 1e-3,
                "{model:?}, friction {mu}, 3 deg below the friction angle: slid {held} m"
            );
            let tilt = angle + 5.0;
            let slid = block_slide_on_ramp_m(tilt, mu, model);
            assert!(
                slid > 0.1,
                "{model:?}, friction {mu}, 5 deg above the friction angle: slid only {slid} m"
            );
            let mu_k = effective_sliding_friction(tilt, slid);
            let t = tilt.to_radians();
            println!(
                "{model:?}, friction {mu}: {tilt:.1} deg slid {slid:.3} m in 2 s, Coulomb {:.3} m: effective sliding friction {mu_k:.3}",
                3.0 * 9.81 * (t.sin() - mu * t.cos())
            );
            if model == FrictionModelName::Simplified {
                assert!(
                    (mu_k / mu - 1.0).abs() < 0.03,
                    "simplified, friction {mu}: slides with {mu_k}"
                );
            }
        }
    }
}

/// One collider per part shares the object's mass by the parts' volumes (the two halves of
/// the box, one of them doubled in x, take a third and two thirds); a compound, or a single
/// part either way, is one collider with all of it, exactly.
#[test]
fn object_colliders_share_the_mass_by_volume() {
    let cuboid = |x0: f32, x1: f32| box_corners(Vec3::new(x0, -HALF, -HALF), Vec3::new(x1, HALF, HALF));
    let object = ShakeObject::new(&[cuboid(-HALF, 0.0), cuboid(0.0, 2.0 * HALF)], 0.9).unwrap();
    let per_part: Vec<f32> = object
        .colliders(ObjectColliders::PerPart)
        .iter()
        .map(|(_, m)| *m)
        .collect();
    assert_eq!(per_part.len(), 2);
    assert!(
        (per_part[0] - 0.3).abs() < 1e-5 && (per_part[1] - 0.6).abs() < 1e-5,
        "{per_part:?}"
    );
    let compound = object.colliders(ObjectColliders::Compound);
    assert_eq!(compound.len(), 1);
    assert!(compound[0].0.as_compound().is_some_and(|c| c.shapes().len() == 2));
    assert_eq!(compound[0].1, 0.9);
    // Regression: a single part took mass * volume / volume, which in f32 is not always the
    // mass; the old code gave one part all of it.
    for mass in (1..=60).map(|k| 0.07 * k as f32) {
        let one = ShakeObject::new(&[cuboid(-HALF, 0.0376)], mass).unwrap();
        for colliders in [ObjectColliders::PerPart, ObjectColliders::Compound] {
            let only = one.colliders(colliders);
            assert!(
                only.len() == 1 && only[0].1 == mass && only[0].0.as_compound().is_none(),
                "{colliders:?}, {mass} kg: {:?}",
                only.iter().map(|(_, m)| m).collect::<Vec<_>>()
            );
        }
    }
}

/// The hands' frame simulates the motion the world does, discretised differently: on the
/// servo-gripped box the two frames' slips agree phase by phase within 0.6 mm at 120 Hz (the
/// world frame's turning roots slip the box 0.48 mm in `rotate_z`, the hands' frame 0.002 mm,
/// and both converge to 0.16 mm), and their difference shrinks with the step as two
/// discretisations of one motion do: at a quarter of the step it is under 0.15 mm and under
/// half of what it was, at a sixteenth under 0.01 mm. The translation phases agree within
/// 0.05 mm at every step; the hands' frame drives its roots exactly (no lag).
#[test]
fn the_hands_frame_and_the_world_simulate_one_motion() {
    let slips = |frame: SimFrame, timestep_s: f32| {
        let params = ShakeParams {
            frame,
            timestep_s,
            ..motor_grip_params()
        };
        shake_test_traced(&box_object(), &servo_gripper(40.0), &params).unwrap()
    };
    let mut worst = Vec::new();
    for timestep_s in [1.0 / 120.0, 1.0 / 480.0, 1.0 / 1920.0] {
        let ((world, _), (hands, steps)) = (slips(SimFrame::World, timestep_s), slips(SimFrame::Hands, timestep_s));
        assert_eq!(
            world.passed, hands.passed,
            "dt {timestep_s}: {world:?} against {hands:?}"
        );
        assert!(steps.iter().all(|s| s.driven_lag_m == 0.0 && s.driven_lag_rad == 0.0));
        let mut largest = 0.0f32;
        for (w, h) in world.phases.iter().zip(&hands.phases) {
            let difference = (w.max_translation_m - h.max_translation_m).abs();
            if w.name.starts_with("translate") {
                assert!(
                    difference < 5e-5,
                    "dt {timestep_s}, phase {}: {w:?} against {h:?}",
                    w.name
                );
            }
            assert!(
                (w.max_rotation_rad - h.max_rotation_rad).abs() < 0.003,
                "dt {timestep_s}, phase {}: {w:?} against {h:?}",
                w.name
            );
            largest = largest.max(difference);
        }
        worst.push(largest);
    }
    assert!(
        worst[0] < 6e-4,
        "at 120 Hz the frames differ by {:.3} mm",
        worst[0] * 1e3
    );
    assert!(
        worst[1] < 1.5e-4 && worst[1] < 0.5 * worst[0] && worst[2] < 1e-5,
        "the frames differ by {:.4} mm at 480 Hz, {:.4} mm at 1920 Hz and {:.4} mm at 120 Hz",
        worst[1] * 1e3,
        worst[2] * 1e3,
        worst[0] * 1e3
    );
}

/// In the hands' frame gravity turns against the hands (by the step's middle rotation), and
/// the object's pose reads back in the world; the world frame keeps gravity as it is.
#[test]
fn gravity_turns_against_the_hands_in_their_frame() {
    let bodies = servo_gripper(40.0);
    let turned = Pose::from_rotation(Quat::from_rotation_x(0.2));
    let gravity = Vec3::new(0.0, 0.0, -9.81);
    for frame in [SimFrame::Hands, SimFrame::World] {
        let params = ShakeParams {
            frame,
            ..motor_grip_params()
        };
        let mut sim = Sim::build(&box_object(), &bodies, &params).unwrap();
        sim.step(&bodies, turned, 1.0);
        let expected = match frame {
            SimFrame::Hands => Quat::from_rotation_x(-0.1) * gravity,
            SimFrame::World => gravity,
        };
        assert!(
            (sim.world.gravity - expected).length() < 1e-4,
            "{frame:?}: gravity {} against {expected}",
            sim.world.gravity
        );
        let rapier_pose = *sim.world.bodies[sim.object].position();
        let world_pose = match frame {
            SimFrame::Hands => turned * rapier_pose,
            SimFrame::World => rapier_pose,
        };
        assert_eq!(sim.world_from_object(), world_pose, "{frame:?}");
    }
}

/// A body no force acts on stays where the world has it, whatever the hands do: a 0.5 kg
/// slab off every axis, turned so that its principal axes are oblique, with no hands and no
/// gravity, seen from hands turning about x, y and z in turn (the default's rotation phases).
/// In the world frame it does not move at all; in the hands' frame the frame's twist changes,
/// centrifugal, Coriolis and turning-frame terms must keep it there. Their error is first order
/// in the step: under 1 mm at 120 Hz and under half of that at 480 Hz (0.66 and 0.17 mm when
/// written); the slab's turn stays within 0.2 mrad, f32 rounding, at both (a sign flipped in
/// one torque term turns it 6.7 mrad).
#[test]
fn a_free_body_stays_put_in_the_world_seen_from_turning_hands() {
    let tilt = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
    let slab: Vec<Vec3> = box_corners(Vec3::new(-0.01, -0.02, -0.04), Vec3::new(0.01, 0.02, 0.04))
        .into_iter()
        .map(|corner| tilt * corner + Vec3::new(0.05, 0.08, -0.03))
        .collect();
    let object = ShakeObject::new(&[slab], 0.5).unwrap();
    let drift = |timestep_s: f32| {
        let params = ShakeParams {
            timestep_s,
            gravity_m_s2: 0.0,
            ..ShakeParams::default()
        };
        let mut sim = Sim::build(&object, &[], &params).unwrap();
        assert!(sim.in_hands_frame());
        let start = sim.world_from_object();
        let (mut worst_m, mut worst_rad) = (0.0f32, 0.0f32);
        for motion in [Motion::RotateX, Motion::RotateY, Motion::RotateZ] {
            let n = params.steps_in(0.25);
            for k in 1..=n {
                let t = 0.25 * k as f32 / n as f32;
                sim.step(&[], motion.world_from_hands(0.2 * (TAU * 2.0 * t).sin()), 1.0);
                let now = sim.world_from_object();
                worst_m = worst_m.max(now.translation.distance(start.translation));
                // From the relative rotation's vector part: acos of a dot product near 1 is
                // all rounding in f32.
                let relative = start.rotation.inverse() * now.rotation;
                let half_sine = Vec3::new(relative.x, relative.y, relative.z).length().min(1.0);
                worst_rad = worst_rad.max(2.0 * half_sine.asin());
            }
        }
        (worst_m, worst_rad)
    };
    let (coarse, fine) = (drift(1.0 / 120.0), drift(1.0 / 480.0));
    eprintln!(
        "120 Hz: {:.4} mm {:.5} rad; 480 Hz: {:.4} mm {:.5} rad",
        coarse.0 * 1e3,
        coarse.1,
        fine.0 * 1e3,
        fine.1
    );
    assert!(
        coarse.0 < 1e-3 && coarse.1 < 2e-4,
        "at 120 Hz the free body drifted {coarse:?}"
    );
    assert!(
        fine.0 < 0.5 * coarse.0 && fine.1 < 2e-4,
        "at 480 Hz {fine:?}, at 120 Hz {coarse:?}: the error must shrink with the step"
    );
}

/// The hands' frame is chosen only where it is exact: the motor grip on a rigid wrist with the
/// palm on its grasp pose. A compliant wrist, a palm squeeze or `frame = "world"` simulate in
/// the world.
#[test]
fn the_hands_frame_is_chosen_only_where_it_is_exact() {
    let params = motor_grip_params();
    let in_hands = |bodies: &[ShakeBody], params: &ShakeParams| {
        Sim::build(&box_object(), bodies, params).unwrap().in_hands_frame()
    };
    assert!(in_hands(&servo_gripper(40.0), &params), "motor grip, rigid wrist");
    let world = ShakeParams {
        frame: SimFrame::World,
        ..params.clone()
    };
    assert!(!in_hands(&servo_gripper(40.0), &world), "frame = world");
    let mut squeezed = servo_gripper(40.0);
    squeezed[0].world_from_body_squeezed =
        squeezed[0].world_from_body_grasp * Pose::from_translation(Vec3::new(0.0, 0.0, 0.002));
    assert!(!in_hands(&squeezed, &params), "a palm squeeze");
    assert!(
        !in_hands(&servo_gripper_on(wrist_palm(), 40.0, 0.0), &params),
        "a compliant wrist"
    );
}

/// The sine profile starts and ends every phase at the hands' peak speed, a velocity step the
/// grip must absorb within one step: two servo plates whose friction could carry twice the
/// box's weight let it slip 9 mm over the default phases. The smooth profile, at rest at each
/// phase's ends and at most 2 A w^2 (6.3 m/s^2) in between, asks at most 1.6 times the weight of
/// friction in `translate_z`; the same grip holds the box within a few millimetres, most of it
/// the soft contacts' give when `translate_x` presses the box into one plate.
#[test]
fn a_grip_with_friction_to_spare_rides_the_smooth_shake() {
    let slip = |motion_profile| {
        let params = ShakeParams {
            motion_profile,
            ..ShakeParams::default()
        };
        let force = 2.0 * 0.5 * params.gravity_m_s2 / (2.0 * params.friction);
        let result = shake_test(&box_object(), &servo_gripper(force), &params).unwrap();
        assert!(result.passed, "{motion_profile:?}: {result:?}");
        result.max_translation_m
    };
    let (smooth, sine) = (slip(MotionProfile::Smooth), slip(MotionProfile::Sine));
    println!("slip {:.2} mm smooth, {:.2} mm sine", smooth * 1e3, sine * 1e3);
    assert!(
        smooth < 0.003 && sine > 2.0 * smooth,
        "slip {:.2} mm smooth, {:.2} mm sine",
        smooth * 1e3,
        sine * 1e3
    );
}

/// The narrow phase's culling changes nothing a test gives: the pairs the pipeline keeps on the
/// bundled bowl (12 parts) with the RH8D give bit-for-bit the same result and step trace with
/// the object's part planes as without them (nothing culled), and culling did skip queries.
#[test]
fn culling_leaves_rh8d_shake_tests_bit_for_bit() {
    use crate::config::RunConfig;
    use crate::physics::setup::{pair_shake_bodies, shake_object};
    use std::sync::Arc;
    let mut config = RunConfig::default();
    config.sample_points.points_per_side = 24;
    config.shake_test.enabled = false;
    let hands = crate::test_support::rh8d();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let loaded = crate::object::load_object(&root.join("assets/objects/bowl.obj")).expect("the bundled bowl loads");
    let result = crate::pipeline::run_object(loaded, Arc::new(hands.clone()), Arc::new(config.clone()), 7)
        .expect("the bowl runs");
    let st = &config.shake_test;
    let culled = shake_object(&result.object, st.object_shape).expect("the bowl's parts");
    let mut unculled = culled.clone();
    unculled.planes = Arc::new(super::culling::PartPlanes::default());
    assert!(!result.pairs.is_empty(), "no pair kept on the bowl");
    for pair in result.pairs.iter().take(3) {
        let (right, left) = (
            &result.grasps[pair.right].final_pose,
            &result.grasps[pair.left].final_pose,
        );
        let bodies = pair_shake_bodies(&hands, right, left, &result.object, st);
        let with = shake_test_traced(&culled, &bodies, &st.physics).unwrap();
        let without = shake_test_traced(&unculled, &bodies, &st.physics).unwrap();
        assert_eq!(with, without, "pair {} {}", pair.right, pair.left);
    }
    let culled_queries = culled.planes.culled.load(std::sync::atomic::Ordering::Relaxed);
    assert!(culled_queries > 100, "only {culled_queries} queries culled");
}
