//! MJCF scenes built from the bundled RH8D hands and a two-link test finger, parsed back.

use super::mjcf::{build_scene, hulls_mass_properties, unused_name, MjcfScene, SceneHand, SceneObject, SceneSettings};
use crate::hand::model::JointKind;
use crate::hand::profile::Finger;
use crate::hand::{Hand, HandModel, HandPose, Side};
use crate::math::{Pose, Quat, Vec3};
use crate::physics::params::{Grip, ShakeTestParams};
use crate::physics::setup::every_collider;
use crate::physics::shake::MULTIBODY_ANGULAR_DAMPING;
use crate::test_support::rh8d;
use std::path::Path;

fn cube(centre: Vec3, half: f32) -> Vec<Vec3> {
    let mut corners = Vec::new();
    for x in [-half, half] {
        for y in [-half, half] {
            for z in [-half, half] {
                corners.push(centre + Vec3::new(x, y, z));
            }
        }
    }
    corners
}

/// The default `[shake_test]` section with the grip kind `grip`.
fn grip_params(grip: Grip) -> ShakeTestParams {
    ShakeTestParams {
        grip,
        ..ShakeTestParams::default()
    }
}

fn settings(grip: &ShakeTestParams) -> SceneSettings<'_> {
    SceneSettings {
        grip,
        friction: 0.8,
        gravity_m_s2: 9.81,
    }
}

/// The motor-grip scene of the one hand `h` and a 0.1 kg cube of half side 2 cm at `centre`.
fn motor_scene_near_cube(h: SceneHand, centre: Vec3) -> MjcfScene {
    let hulls = [cube(centre, 0.02)];
    let object = SceneObject {
        id: "cube",
        hulls: &hulls,
        mass_kg: 0.1,
    };
    build_scene(&object, &[h], &settings(&grip_params(Grip::Motor))).unwrap()
}

/// The right RH8D hand half closed, palm 0.1 m out along +y and turned, around a 6 cm cube.
fn rh8d_scene(grip: Grip) -> (Hand, HandPose, MjcfScene) {
    rh8d_scene_with(&grip_params(grip))
}

/// [`rh8d_scene`] with the whole `[shake_test]` section given.
fn rh8d_scene_with(params: &ShakeTestParams) -> (Hand, HandPose, MjcfScene) {
    let hand = rh8d().right;
    let grasp = HandPose {
        world_from_palm: Pose::from_parts(Vec3::new(0.01, 0.1, -0.02), Quat::from_rotation_z(0.7)),
        joints: hand.preshape_joints(0.5),
    };
    let squeezed = crate::physics::setup::squeezed_pose(&hand, &grasp, 0.1, 0.003);
    let colliders = every_collider(&hand);
    let hulls = [cube(Vec3::ZERO, 0.03)];
    let object = SceneObject {
        id: "cube",
        hulls: &hulls,
        mass_kg: 0.3,
    };
    let scene_hand = SceneHand {
        name: "right",
        hand: &hand,
        grasp: &grasp,
        squeezed: &squeezed,
        colliders: &colliders,
    };
    let scene = build_scene(&object, &[scene_hand], &settings(params)).unwrap();
    (hand.clone(), grasp, scene)
}

fn elements<'a>(doc: &'a roxmltree::Document, tag: &str) -> Vec<roxmltree::Node<'a, 'a>> {
    doc.descendants().filter(|n| n.has_tag_name(tag)).collect()
}

fn numbers(node: &roxmltree::Node, attribute: &str) -> Vec<f32> {
    node.attribute(attribute)
        .unwrap_or_else(|| panic!("<{}> has no `{attribute}`", node.tag_name().name()))
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect()
}

#[test]
fn rh8d_scene_parses_with_every_body_joint_servo_and_mimic() {
    let (hand, _, scene) = rh8d_scene(Grip::Motor);
    let doc = roxmltree::Document::parse(&scene.xml).expect("well-formed XML");
    let names = |tag: &str| -> Vec<String> {
        elements(&doc, tag)
            .iter()
            .filter_map(|n| n.attribute("name").map(String::from))
            .collect()
    };
    let bodies = names("body");
    assert_eq!(
        bodies.len(),
        1 + hand.model.links.len(),
        "object + every link: {bodies:?}"
    );
    for link in &hand.model.links {
        assert!(
            bodies.contains(&format!("right/{}", link.name)),
            "no body for {}",
            link.name
        );
    }
    let model = &hand.model;
    // The wrist joints above the palm are held with it, as rapier holds them.
    let held: Vec<String> = joints_above_palm(&hand)
        .iter()
        .map(|&j| format!("right/{}", model.joints[j].name))
        .collect();
    let moving = model.joints.iter().filter(|j| j.kind != JointKind::Fixed);
    let mut expected_joints: Vec<String> = moving
        .map(|j| format!("right/{}", j.name))
        .filter(|n| !held.contains(n))
        .collect();
    let mut joints: Vec<String> = names("joint").into_iter().filter(|n| !n.ends_with("/mimic")).collect();
    let in_qpos_order: Vec<String> = scene.joints.iter().map(|j| j.name.clone()).collect();
    assert_eq!(
        joints, in_qpos_order,
        "the replay's joint list follows the XML's pre-order"
    );
    joints.sort();
    expected_joints.sort();
    assert_eq!(joints, expected_joints, "one hinge per moving joint");
    let mut actuated: Vec<String> = hand
        .actuated_joint_names()
        .iter()
        .map(|n| format!("right/{n}"))
        .filter(|n| !held.contains(n))
        .collect();
    actuated.sort();
    let mut servos = names("position");
    servos.sort();
    assert_eq!(servos, actuated, "one servo per actuated joint below the palm");
    let mimics = model.joints.iter().filter(|j| j.mimic.is_some()).count();
    assert_eq!(
        elements(&doc, "equality")[0]
            .children()
            .filter(|n| n.is_element())
            .count(),
        mimics
    );
    let free: Vec<_> = elements(&doc, "freejoint")
        .iter()
        .map(|j| j.parent().unwrap().attribute("name").unwrap().to_string())
        .collect();
    let root = format!("right/{}", model.links[model.root].name);
    assert_eq!(
        free,
        ["object".to_string(), root.clone()],
        "object and the driven root are free"
    );
    assert_eq!(scene.driven.len(), 1, "one driven body");
    assert_eq!(scene.driven[0].body, root);
    let key = elements(&doc, "key")[0];
    assert_eq!(
        numbers(&key, "qpos").len(),
        14 + expected_joints.len(),
        "two free joints + hinges"
    );
    assert_eq!(numbers(&key, "ctrl").len(), actuated.len());
}

#[test]
fn servo_gains_limits_and_contact_bits_follow_the_grip_model() {
    let (hand, _, scene) = rh8d_scene(Grip::Motor);
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    for servo in elements(&doc, "position") {
        let joint = servo.attribute("joint").unwrap().trim_start_matches("right/");
        let effort = hand.model.joints[hand.model.joint_index(joint).unwrap()].effort;
        let grip = crate::physics::params::ShakeTestParams::default();
        assert_eq!(numbers(&servo, "kp"), [grip.servo_stiffness], "{joint} kp");
        assert_eq!(numbers(&servo, "kv"), [grip.servo_damping], "{joint} kv");
        assert_eq!(
            numbers(&servo, "forcerange"),
            [-effort, effort],
            "{joint} limit = URDF effort"
        );
    }
    for geom in elements(&doc, "geom") {
        let name = geom.attribute("name").unwrap();
        let bits = (
            geom.attribute("contype").unwrap(),
            geom.attribute("conaffinity").unwrap(),
        );
        let expected = if name.starts_with("object/") {
            ("1", "0")
        } else {
            ("0", "1")
        };
        assert_eq!(bits, expected, "geom {name}: hands touch only the object");
        assert_eq!(numbers(&geom, "friction")[0], 0.8, "geom {name} friction");
    }
}

/// Composes the parsed bodies' pos/quat and hinge rotations at the keyframe's joint values:
/// every link must land where bimanus's forward kinematics puts it.
#[test]
fn body_tree_at_the_grasp_keyframe_reproduces_forward_kinematics() {
    let (hand, grasp, scene) = rh8d_scene(Grip::Motor);
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    let mut expected = Vec::new();
    hand.world_from_links(&grasp.world_from_palm, &grasp.joints, &mut expected);
    let values: std::collections::HashMap<_, _> = scene.joints.iter().map(|j| (j.name.clone(), j.grasp)).collect();
    let mut checked = 0;
    for body in elements(&doc, "body")
        .into_iter()
        .filter(|b| b.attribute("name") != Some("object"))
    {
        let mut world_from_body = Pose::IDENTITY;
        for node in body.ancestors().filter(|n| n.has_tag_name("body")) {
            let p = numbers(&node, "pos");
            let q = numbers(&node, "quat");
            let mut local = Pose::from_parts(Vec3::new(p[0], p[1], p[2]), Quat::from_xyzw(q[1], q[2], q[3], q[0]));
            if let Some(j) = node.children().find(|n| n.has_tag_name("joint")) {
                let a = numbers(&j, "axis");
                let angle = values[j.attribute("name").unwrap()];
                local = local * Pose::from_rotation(Quat::from_axis_angle(Vec3::new(a[0], a[1], a[2]), angle));
            }
            world_from_body = local * world_from_body;
        }
        let name = body.attribute("name").unwrap().trim_start_matches("right/");
        let want = expected[hand.model.link_index(name).unwrap()];
        let dt = (world_from_body.translation - want.translation).length();
        let dr = 2.0 * (world_from_body.rotation.inverse() * want.rotation).xyz().length();
        assert!(dt < 1e-5 && dr < 1e-4, "link {name}: off by {dt} m, {dr} rad");
        checked += 1;
    }
    assert_eq!(checked, hand.model.links.len());
}

/// A hand of the two-link test finger: j1 actuated, j2 mimics it (x2).
fn two_link_hand() -> Hand {
    let model = HandModel::from_urdf_str(crate::hand::model::tests::TWO_LINK, Path::new("finger.urdf"), false).unwrap();
    let links = model.links.len();
    Hand {
        side: Side::Right,
        palm_link: model.root,
        palm_link_from_palm: Pose::IDENTITY,
        fixed_joints: Vec::new(),
        fingers: vec![Finger {
            name: "f".into(),
            joints: vec![0],
            closing_sign: vec![1.0],
        }],
        contact_links: (0..links).collect(),
        finger_of_link: vec![None; links],
        surface_points: Vec::new(),
        surface_point_groups: Vec::new(),
        preshape_overrides: Vec::new(),
        warnings: Vec::new(),
        model,
    }
}

#[test]
fn a_mimic_joint_becomes_an_equality_and_gets_no_servo() {
    let hand = two_link_hand();
    let grasp = HandPose {
        world_from_palm: Pose::IDENTITY,
        joints: hand.preshape_joints(0.3),
    };
    let squeezed = crate::physics::setup::squeezed_pose(&hand, &grasp, 0.1, 0.0);
    let h = SceneHand {
        name: "f",
        hand: &hand,
        grasp: &grasp,
        squeezed: &squeezed,
        colliders: &every_collider(&hand),
    };
    let scene = motor_scene_near_cube(h, Vec3::new(0.3, 0.0, 0.0));
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    let eq = elements(&doc, "equality")[0]
        .children()
        .find(|n| n.is_element())
        .unwrap();
    assert_eq!(
        (eq.attribute("joint1"), eq.attribute("joint2")),
        (Some("f/j2"), Some("f/j1"))
    );
    assert_eq!(
        numbers(&eq, "polycoef"),
        [0.0, 2.0, 0.0, 0.0, 0.0],
        "offset 0, multiplier 2"
    );
    let servos: Vec<_> = elements(&doc, "position")
        .iter()
        .map(|n| n.attribute("joint").unwrap())
        .collect();
    assert_eq!(servos, ["f/j1"], "the mimic joint has no servo");
    let targets = &scene.actuators[0];
    assert_eq!(
        (targets.grasp, targets.squeezed),
        (0.3, 0.4),
        "servo ramps by squeeze_rad"
    );
    assert!((scene.joints[1].grasp - 0.6).abs() < 1e-6, "mimic qpos = 2 x master");
    assert_eq!(targets.force_limit, 1.0, "URDF effort 1");
}

#[test]
fn kinematic_grip_makes_one_driven_body_per_touching_link_and_no_servos() {
    let (hand, _, scene) = rh8d_scene(Grip::Kinematic);
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    let with_colliders = hand.model.links.iter().filter(|l| !l.colliders.is_empty()).count();
    assert_eq!(scene.driven.len(), with_colliders);
    assert!(elements(&doc, "position").is_empty() && elements(&doc, "joint").is_empty());
    assert_eq!(
        elements(&doc, "freejoint").len(),
        1 + with_colliders,
        "object + driven links"
    );
    assert_eq!(
        numbers(&elements(&doc, "key")[0], "qpos").len(),
        7 * (1 + with_colliders)
    );
}

#[test]
fn object_mass_is_shared_by_hull_volume() {
    // A 2 cm cube at x = 0 and a 4 cm cube at x = 0.1: volumes 1:8, so the centre of mass
    // sits 8/9 of the way to the big one.
    let hulls = [cube(Vec3::ZERO, 0.01), cube(Vec3::new(0.1, 0.0, 0.0), 0.02)];
    let props = hulls_mass_properties("two", &hulls, 0.9).unwrap();
    assert!((props.mass() - 0.9).abs() < 1e-5, "mass {}", props.mass());
    assert!(
        (props.local_com.x - 0.1 * 8.0 / 9.0).abs() < 1e-5,
        "com {:?}",
        props.local_com
    );
    let flat = [vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)]];
    let err = hulls_mass_properties("flat", &flat, 1.0).unwrap_err().to_string();
    assert!(err.contains("hull 0") && err.contains("flat"), "{err}");
}

#[test]
fn motor_scene_keeps_only_the_bodies_rapier_keeps() {
    // Colliders on the index fingertip alone: rapier keeps the chain from the root to it (and
    // what hangs on those bodies by fixed joints), and leaves the other fingers out.
    let hand = rh8d().right;
    let grasp = HandPose {
        world_from_palm: Pose::IDENTITY,
        joints: hand.preshape_joints(0.3),
    };
    let tip = hand.model.link_index("r_index_fingertip").unwrap();
    let h = SceneHand {
        name: "right",
        hand: &hand,
        grasp: &grasp,
        squeezed: &grasp,
        colliders: &[(tip, 0)],
    };
    let scene = motor_scene_near_cube(h, Vec3::new(0.0, 0.2, 0.0));
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    let bodies: Vec<_> = elements(&doc, "body")
        .iter()
        .map(|b| b.attribute("name").unwrap())
        .collect();
    for kept in ["r_palm", "r_index_proximal", "r_index_distal", "r_index_fingertip"] {
        assert!(
            bodies.contains(&format!("right/{kept}").as_str()),
            "{kept} left out: {bodies:?}"
        );
    }
    for dropped in ["r_thumb_distal", "r_middle_proximal", "r_little_fingertip"] {
        assert!(!bodies.contains(&format!("right/{dropped}").as_str()), "{dropped} kept");
    }
    let coupled: Vec<_> = elements(&doc, "equality")[0]
        .children()
        .filter_map(|n| n.attribute("joint1"))
        .collect();
    assert!(
        coupled.iter().all(|j| j.contains("index")),
        "only the index's mimics: {coupled:?}"
    );
    assert_eq!(geom_count(&doc, "right/"), 1, "one hand geom");
}

fn geom_count(doc: &roxmltree::Document, prefix: &str) -> usize {
    elements(doc, "geom")
        .iter()
        .filter(|g| g.attribute("name").is_some_and(|n| n.starts_with(prefix)))
        .count()
}

/// The moving joints between the URDF root and the palm link (a forearm or wrist).
fn joints_above_palm(hand: &Hand) -> Vec<usize> {
    let model = &hand.model;
    let mut above = Vec::new();
    let mut link = hand.palm_link;
    while let Some(j) = model.joints.iter().position(|j| j.child == link) {
        if model.joints[j].kind != JointKind::Fixed {
            above.push(j);
        }
        link = model.joints[j].parent;
    }
    above
}

/// Regression: the export built its own copy of the motor grip's body tree from the URDF root,
/// so the RH8D's wrist joints, which rapier holds with the palm, were MuJoCo hinges.
#[test]
fn wrist_joints_above_the_palm_are_welded_as_rapier_holds_them() {
    let (hand, _, scene) = rh8d_scene(Grip::Motor);
    let wrist = joints_above_palm(&hand);
    assert!(!wrist.is_empty(), "the RH8D has joints above its palm link");
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    let hinges: Vec<_> = elements(&doc, "joint")
        .iter()
        .filter_map(|j| j.attribute("name"))
        .map(str::to_string)
        .collect();
    for j in wrist {
        let name = format!("right/{}", hand.model.joints[j].name);
        assert!(!hinges.contains(&name), "{name} is a MuJoCo joint: {hinges:?}");
    }
}

/// A compliant wrist hangs the hand's tree from a driven arm body by six sprung joints at the
/// palm frame, each with a bounded position actuator at 0, and the arm carries the palm body's
/// weight; a rigid wrist has neither.
#[test]
fn a_compliant_wrist_is_six_bounded_actuators_at_the_palm() {
    let mut params = grip_params(Grip::Motor);
    params.wrist = crate::physics::Wrist {
        compliant: true,
        max_force_n: 40.0,
        max_torque_n_m: 6.0,
        ..crate::physics::Wrist::default()
    };
    let (hand, grasp, scene) = rh8d_scene_with(&params);
    let (_, _, rigid) = rh8d_scene(Grip::Motor);
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    let wrist: Vec<_> = elements(&doc, "joint")
        .into_iter()
        .filter(|j| j.attribute("name").is_some_and(|n| n.starts_with("right/wrist/")))
        .collect();
    assert_eq!(wrist.len(), 6, "three slides and three hinges");
    let mut poses = Vec::new();
    hand.world_from_links(&grasp.world_from_palm, &grasp.joints, &mut poses);
    let root_from_palm = poses[hand.model.root].inverse() * poses[hand.palm_link];
    for (a, joint) in wrist.iter().enumerate() {
        assert_eq!(joint.attribute("type"), Some(if a < 3 { "slide" } else { "hinge" }));
        let axis = Vec3::from_slice(&numbers(joint, "axis"));
        let palm_axis = root_from_palm.rotation * [Vec3::X, Vec3::Y, Vec3::Z][a % 3];
        assert!(
            axis.abs_diff_eq(palm_axis, 1e-5),
            "joint {a}: axis {axis} is the palm's {palm_axis}"
        );
        let pos = Vec3::from_slice(&numbers(joint, "pos"));
        assert!(
            pos.abs_diff_eq(root_from_palm.translation, 1e-5),
            "joint {a} pivots at the palm: {pos}"
        );
    }
    let wrist_actuators: Vec<_> = scene
        .actuators
        .iter()
        .filter(|a| a.name.starts_with("right/wrist/"))
        .collect();
    let limits: Vec<f32> = wrist_actuators.iter().map(|a| a.force_limit).collect();
    assert_eq!(limits, [40.0, 40.0, 40.0, 6.0, 6.0, 6.0]);
    assert!(wrist_actuators.iter().all(|a| a.grasp == 0.0 && a.squeezed == 0.0));
    assert_eq!(
        scene.actuators.len(),
        rigid.actuators.len() + 6,
        "the finger servos are kept"
    );
    assert_eq!(scene.driven.len(), 1);
    assert_eq!(scene.driven[0].body, "right/arm");
    let root_name = format!("right/{}", hand.model.links[hand.model.root].name);
    let root = elements(&doc, "body")
        .into_iter()
        .find(|b| b.attribute("name") == Some(root_name.as_str()))
        .expect("the hand root's body");
    assert_eq!(
        root.parent_element().and_then(|p| p.attribute("name")),
        Some("right/arm")
    );
    assert_eq!(root.attribute("gravcomp"), Some("1"), "the arm carries the palm body");
    let gravcomp = |link: usize| {
        let name = format!("right/{}", hand.model.links[link].name);
        let body = elements(&doc, "body")
            .into_iter()
            .find(|b| b.attribute("name") == Some(name.as_str()));
        body.unwrap_or_else(|| panic!("no body {name}"))
            .attribute("gravcomp")
            .is_some()
    };
    assert!(gravcomp(hand.palm_link), "the palm link rides on the arm");
    let finger = hand
        .model
        .joints
        .iter()
        .find(|j| j.child != hand.palm_link && j.parent == hand.palm_link && j.kind != JointKind::Fixed);
    let finger = finger.expect("a moving joint under the palm").child;
    assert!(!gravcomp(finger), "a finger link carries its own weight");
    let qpos = numbers(&elements(&doc, "key")[0], "qpos");
    assert_eq!(
        &qpos[14..20],
        &[0.0; 6],
        "the wrist joints follow the object's and the arm's free joints in qpos"
    );
    assert_eq!(
        numbers(&elements(&doc, "key")[0], "qpos").len(),
        numbers(
            &elements(&roxmltree::Document::parse(&rigid.xml).unwrap(), "key")[0],
            "qpos"
        )
        .len()
            + 6,
        "the six wrist joints in qpos (the arm's free joint is the rigid root's)"
    );
}

/// Regression: the scenes' hinges were undamped while rapier's multibodies damp every free
/// angular degree of freedom by [`MULTIBODY_ANGULAR_DAMPING`]; every hinge, finger or wrist,
/// now carries it, and no slide does.
#[test]
fn every_hinge_carries_rapiers_angular_damping_and_no_slide_does() {
    let mut params = grip_params(Grip::Motor);
    params.wrist.compliant = true;
    let (_, _, scene) = rh8d_scene_with(&params);
    let doc = roxmltree::Document::parse(&scene.xml).unwrap();
    // `<equality><joint>` couplings have no type; every `<joint>` with one is a degree of freedom.
    let joints: Vec<_> = elements(&doc, "joint")
        .into_iter()
        .filter(|j| j.has_attribute("type"))
        .collect();
    let (hinges, slides): (Vec<&roxmltree::Node>, Vec<&roxmltree::Node>) =
        joints.iter().partition(|j| j.attribute("type") == Some("hinge"));
    assert!(hinges.len() > 3 && slides.len() == 3, "fingers and wrist");
    for hinge in &hinges {
        let name = hinge.attribute("name");
        assert_eq!(numbers(hinge, "damping"), [MULTIBODY_ANGULAR_DAMPING], "{name:?}");
    }
    assert!(slides.iter().all(|j| j.attribute("damping").is_none()));
}

/// Regression: a URDF link or joint named `arm` (or `wrist/slide_x`) would have shared its
/// scene name with the wrist's own body or joint; the scene's names now step around the hand's.
#[test]
fn the_wrists_names_step_around_the_hands_own() {
    let mut hand = rh8d().right;
    hand.model.links[0].name = "arm".to_string();
    hand.model.links[1].name = "arm_".to_string();
    hand.model.joints[0].name = "wrist/hinge_z".to_string();
    assert_eq!(unused_name(&hand, "arm"), "arm__");
    assert_eq!(unused_name(&hand, "wrist/hinge_z"), "wrist/hinge_z_");
    assert_eq!(unused_name(&hand, "wrist/slide_x"), "wrist/slide_x");
}
