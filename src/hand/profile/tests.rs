//! Tests of loaded profiles: the palm frame, closing, the surface points and the loader's
//! refusals of bad values.

use super::*;
use crate::error::Result;
use crate::math::Vec3;
use std::path::Path;

fn bundled() -> Option<HandPair> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
    Some(HandPair::load(&dir, &dir.join("profile.toml"), false).unwrap())
}

#[test]
fn bundled_rh8d_palm_frame_sits_on_the_palm_link() {
    let pair = bundled().unwrap();
    let hand = &pair.right;
    let q = hand.preshape_joints(0.0);
    let mut poses = Vec::new();
    let world_from_palm = Pose::from_translation(Vec3::new(1.0, 2.0, 3.0));
    hand.world_from_links(&world_from_palm, &q, &mut poses);
    let palm = poses[hand.palm_link] * hand.palm_link_from_palm;
    assert!((palm.translation - world_from_palm.translation).length() < 1e-5);
    assert!((palm.rotation * Vec3::X - Vec3::X).length() < 1e-5);
}

#[test]
fn closing_moves_fingertips_toward_the_approach_side() {
    let pair = bundled().unwrap();
    for hand in [&pair.right, &pair.left] {
        let tip = hand
            .model
            .link_index(&format!(
                "{}_index_fingertip",
                if hand.side == Side::Right { "r" } else { "l" }
            ))
            .unwrap();
        let mut open = Vec::new();
        let mut closed = Vec::new();
        hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut open);
        hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.5), &mut closed);
        // Palm frame x is the approach axis, y the finger axis: closing moves the tip
        // forward (+x) and back toward the wrist (-y).
        let (o, c) = (open[tip].translation, closed[tip].translation);
        assert!(
            c.x > o.x + 0.01 && c.y < o.y - 0.01,
            "{:?} side: open {:?} closed {:?}",
            hand.side,
            open[tip].translation,
            closed[tip].translation
        );
    }
}

#[test]
fn surface_point_groups_partition_the_points_into_small_patches() {
    let pair = bundled().unwrap();
    for hand in [&pair.right, &pair.left] {
        let groups = &hand.surface_point_groups;
        assert!(groups.len() > hand.contact_links.len(), "{} groups", groups.len());
        let mut next = 0;
        for g in groups {
            assert_eq!(g.start, next, "{:?}: groups must tile the points in order", hand.side);
            assert!(g.end > g.start);
            next = g.end;
            assert!(g.radius <= SURFACE_GROUP_CELL_M * 3f32.sqrt() + 1e-6, "{g:?}");
            for sp in &hand.surface_points[g.start..g.end] {
                assert_eq!(sp.link, g.link);
                assert!(
                    sp.position_link_frame.distance(g.centre_link_frame) <= g.radius + 1e-6,
                    "{g:?}"
                );
            }
        }
        assert_eq!(next, hand.surface_points.len());
    }
}

#[test]
fn surface_points_have_outward_normals() {
    let pair = bundled().unwrap();
    let hand = &pair.right;
    assert!(hand.surface_points.len() > 200, "{}", hand.surface_points.len());
    for sp in &hand.surface_points {
        let c = hand.model.links[sp.link]
            .colliders
            .iter()
            .min_by(|a, b| {
                a.shape
                    .distance_to_point(&a.link_from_shape, sp.position_link_frame, false)
                    .total_cmp(
                        &b.shape
                            .distance_to_point(&b.link_from_shape, sp.position_link_frame, false),
                    )
            })
            .unwrap();
        let outside = sp.position_link_frame + sp.normal_link_frame * 1e-3;
        let inside = sp.position_link_frame - sp.normal_link_frame * 1e-3;
        assert!(!c.shape.contains_point(&c.link_from_shape, outside), "point {:?}", sp);
        assert!(c.shape.contains_point(&c.link_from_shape, inside), "point {:?}", sp);
    }
}

/// The bundled profile's `spacing = ...` line.
fn bundled_spacing_line() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d/profile.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let line = text.lines().find(|l| l.trim_start().starts_with("spacing"));
    line.unwrap().to_string()
}

/// The bundled profile with `from` replaced by `to`, loaded from a temp copy.
fn load_edited(tag: &str, from: &str, to: &str) -> Result<HandPair> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
    let text = std::fs::read_to_string(dir.join("profile.toml")).unwrap();
    assert!(text.contains(from), "{tag}: profile lacks `{from}`");
    let tmp = std::env::temp_dir().join(format!("bimanus-profile-{tag}-{}.toml", std::process::id()));
    std::fs::write(&tmp, text.replacen(from, to, 1)).unwrap();
    HandPair::load(&dir, &tmp, false)
}

/// Issue 12: a NaN or infinite `palm_origin` gave 8 grasps and 0 pairs without a word; a NaN
/// in `fixed_joints` looped forever; `spacing = inf` made every shape complementarity 0.
#[test]
fn nan_palm_origin_fixed_joint_and_infinite_spacing_are_errors_naming_the_key() {
    let cases = [
        (
            "palm_origin = [0.0, 0.045, 0.0]",
            "palm_origin = [nan, 0.045, 0.0]",
            "palm_origin",
        ),
        (
            "palm_origin = [0.0, 0.045, 0.0]",
            "palm_origin = [inf, 0.045, 0.0]",
            "palm_origin",
        ),
        (
            "r_wrist_rotation_joint = 0.0",
            "r_wrist_rotation_joint = nan",
            "fixed_joints.r_wrist_rotation_joint",
        ),
        (
            "approach_axis = [-1.0, 0.0, 0.0]",
            "approach_axis = [-1.0, nan, 0.0]",
            "approach_axis",
        ),
    ];
    for (from, to, key) in cases {
        let err = load_edited("nan", from, to)
            .err()
            .unwrap_or_else(|| panic!("`{to}` accepted"))
            .to_string();
        assert!(err.contains(key), "{to}: {err}");
    }
    let spacing_line = bundled_spacing_line();
    for bad in ["inf", "nan", "1e-9", "-0.01"] {
        let err = load_edited("spacing", &spacing_line, &format!("spacing = {bad}"))
            .err()
            .unwrap_or_else(|| panic!("spacing {bad} accepted"))
            .to_string();
        assert!(
            err.contains("surface_points.spacing") && err.contains('['),
            "{bad}: {err}"
        );
    }
}

/// Issue 12: a tiny spacing (or a huge hand link) aborted on allocation while sampling the
/// hand surface; the estimate refuses it first, naming the largest link.
#[test]
fn hand_surface_beyond_the_point_budget_is_refused_naming_the_largest_link() {
    let spacing_line = bundled_spacing_line();
    let err = load_edited("budget", &spacing_line, "spacing = 0.0001")
        .unwrap_err()
        .to_string();
    assert!(err.contains("largest is link `r_") && err.contains("500000"), "{err}");
}

/// Issue 26 item 18: contradictory profiles loaded and `hand check` gave 0 errors. Each
/// contradiction is refused, naming the finger(s) and joint.
#[test]
fn contradictory_fingers_and_held_joints_are_errors_naming_them() {
    let middle = "joints = [\"r_middle_proximal_joint\"] # medial and distal mimic it\nclosing_sign = [1.0]";
    let index = "name = \"index\"                       # finger label\njoints = [\"r_index_proximal_joint\"]";
    let cases = [
        (
            index,
            "name = \"middle\"\njoints = [\"r_index_proximal_joint\"]",
            &["two fingers are named `middle`"][..],
        ),
        (
            middle,
            "joints = [\"r_middle_proximal_joint\", \"r_index_proximal_joint\"]\nclosing_sign = [1.0, 1.0]",
            &["joint `r_index_proximal_joint`", "`index`", "`middle`"][..],
        ),
        (
            middle,
            "joints = [\"r_middle_proximal_joint\", \"r_middle_proximal_joint\"]\nclosing_sign = [1.0, 1.0]",
            &["finger `middle` lists joint `r_middle_proximal_joint` twice"][..],
        ),
        (
            "r_wrist_rotation_joint = 0.0",
            "r_wrist_rotation_joint = 0.0, r_index_proximal_joint = 0.2",
            &["joint `r_index_proximal_joint`", "fixed_joints", "finger `index`"][..],
        ),
        (
            "\"r_palm\", \"r_thumb_base\",",
            "\"r_palm\", \"r_thumb_base\", \"r_palm\",",
            &["`contact_links` lists link `r_palm` twice"][..],
        ),
    ];
    for (k, (from, to, needles)) in cases.into_iter().enumerate() {
        let err = load_edited(&format!("contradiction{k}"), from, to)
            .err()
            .unwrap_or_else(|| panic!("`{to}` accepted"))
            .to_string();
        for n in needles {
            assert!(err.contains(n), "`{to}`: `{n}` not in: {err}");
        }
    }
}

/// Issue 26 item 17: `hand init --name 'my "best" hand'` wrote a profile `hand check` could not
/// parse. Names with quotes, backslashes and newlines, in the profile name and in URDF joint
/// names (keys of `fixed_joints`), must read back as they were.
#[test]
fn names_with_quotes_backslashes_and_newlines_round_trip_through_the_written_profile() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
    let dir = std::env::temp_dir().join(format!("bimanus-profile-names-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let odd = "r \"wrist\" \\ rot\njoint";
    let text = std::fs::read_to_string(src.join("rh8d_right.urdf"))
        .unwrap()
        .replace("\"r_wrist_rotation_joint\"", "\"r &quot;wrist&quot; \\ rot&#10;joint\"");
    std::fs::write(dir.join("right.urdf"), text).unwrap();
    std::fs::copy(src.join("rh8d_left.urdf"), dir.join("left.urdf")).unwrap();
    let model = |f: &str| crate::hand::HandModel::from_urdf_file(&dir.join(f), false).unwrap();
    assert!(
        model("right.urdf").joint_index(odd).is_some(),
        "the URDF edit names the joint"
    );
    let name = "my \"best\" \\ hand\nsecond line";
    let derived = crate::hand::derive::derive_profile(name, model("right.urdf"), model("left.urdf")).unwrap();
    let profile = dir.join("profile.toml");
    let text = write::profile_toml(&derived, "right.urdf", "left.urdf");
    std::fs::write(&profile, &text).unwrap();
    let pair = HandPair::load(&dir, &profile, false).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(pair.name, name);
    let j = pair.right.model.joint_index(odd).unwrap();
    assert!(
        pair.right.fixed_joints.iter().any(|&(k, _)| k == j),
        "`{odd}` is held: {text}"
    );
}

/// Bug (found by `profile_parser_survives_any_bytes`): a profile whose `urdf` names a missing
/// file gave an error naming only that path, not the profile or its key.
#[test]
fn a_missing_urdf_is_reported_against_the_profile_key() {
    let e = load_edited("missing-urdf", "rh8d_right.urdf", "rh8d_right. rdf")
        .err()
        .expect("a missing URDF is an error")
        .to_string();
    assert!(
        e.contains("bimanus-profile-missing-urdf") && e.contains("[right] `urdf` = `rh8d_right. rdf`"),
        "{e}"
    );
}

#[test]
fn pads_face_the_closing_motion_or_the_approach_and_cover_every_finger() {
    let pair = bundled().unwrap();
    let params = crate::hand::urdf::HandParams {
        surface_points: crate::hand::urdf::HandSurfacePoints::Pads,
        ..Default::default()
    };
    let pads = pair
        .clone()
        .with_surface_points(&params, std::path::Path::new("s.toml"))
        .unwrap();
    for (hand, full) in [(&pads.right, &pair.right), (&pads.left, &pair.left)] {
        let (n, all) = (hand.surface_points.len(), full.surface_points.len());
        assert!(n > 30 && n * 4 < all, "{:?}: {n} pad points against {all}", hand.side);
        let grouped: usize = hand.surface_point_groups.iter().map(|g| g.end - g.start).sum();
        assert_eq!(grouped, n, "every pad point is in one group");
        let mut at_open = Vec::new();
        hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut at_open);
        for sp in hand.surface_points.iter().filter(|sp| sp.link == hand.palm_link) {
            let normal = at_open[sp.link].rotation * sp.normal_link_frame;
            assert!(
                normal.x >= 0.5 - 1e-4,
                "{:?}: palm pad normal {normal} faces away from the approach",
                hand.side
            );
        }
        for (f, finger) in hand.fingers.iter().enumerate() {
            let on_finger = hand
                .surface_points
                .iter()
                .filter(|sp| hand.finger_of_link[sp.link] == Some(f))
                .count();
            assert!(on_finger > 0, "{:?}: finger {} has no pad", hand.side, finger.name);
        }
    }
}

#[test]
fn a_hand_left_without_pads_is_an_error_naming_the_key() {
    let mut pair = bundled().unwrap();
    pair.left.contact_links.clear();
    let params = crate::hand::urdf::HandParams {
        surface_points: crate::hand::urdf::HandSurfacePoints::Pads,
        ..Default::default()
    };
    let err = pair
        .with_surface_points(&params, std::path::Path::new("s.toml"))
        .err()
        .expect("no contact link, no pad")
        .to_string();
    assert!(
        err.contains("s.toml") && err.contains("hands.surface_points") && err.contains("Left"),
        "{err}"
    );
}
