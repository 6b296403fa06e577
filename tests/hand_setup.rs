//! A hand pair from its URDFs alone: `hand init` on the bundled pentad hand (mesh colliders,
//! a fixed wrist link, a mimic-coupled two-joint opposable thumb) gives a profile that loads,
//! passes `hand check` and yields grasps on both sides in which the thumb touches the object.

mod common;

use bimanus::config::RunConfig;
use bimanus::hand::check::{check_pair, Severity};
use bimanus::hand::derive::derive_profile;
use bimanus::hand::profile::write::{find_urdf_pair, profile_toml, write_profile};
use bimanus::hand::{HandModel, HandPair, Side};
use bimanus::pipeline::run_object;
use std::process::Command;
use std::sync::Arc;

fn init_pentad(case: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let hands = common::root().join("assets/hands/pentad");
    let dir = common::temp_dir("hand_setup", case);
    let (r, l) = find_urdf_pair(&hands).unwrap();
    let derived = derive_profile(
        "pentad",
        HandModel::from_urdf_file(&r, false).unwrap(),
        HandModel::from_urdf_file(&l, false).unwrap(),
    )
    .unwrap();
    let profile = dir.join("profile.toml");
    write_profile(
        &profile,
        &profile_toml(&derived, "pentad_right.urdf", "pentad_left.urdf"),
    )
    .unwrap();
    (hands, profile)
}

#[test]
fn pentad_profile_from_init_loads_and_passes_check() {
    let (hands, profile) = init_pentad("check");
    let pair = HandPair::load(&hands, &profile, false).unwrap();
    for side in Side::BOTH {
        let hand = pair.hand(side);
        let thumb = hand.fingers.iter().find(|f| f.name == "thumb").expect("a thumb");
        assert_eq!(
            thumb.joints.len(),
            2,
            "{side:?}: rotation and flexion are both thumb joints"
        );
        assert_eq!(hand.fingers.len(), 5, "{side:?}: five fingers");
        assert!(
            hand.warnings.iter().any(|w| w.contains("thumb_distal_joint")),
            "{side:?}: the thumb's distal mimic passes its limit and must be reported: {:?}",
            hand.warnings
        );
    }
    let findings = check_pair(&pair);
    let errors: Vec<_> = findings.iter().filter(|f| f.severity == Severity::Error).collect();
    assert!(errors.is_empty(), "hand check errors: {errors:?}");
}

#[test]
fn pentad_profile_from_init_grasps_with_the_thumb_on_both_sides() {
    let (hands, profile) = init_pentad("run");
    let pair = Arc::new(HandPair::load(&hands, &profile, false).unwrap());
    let mut schedule = RunConfig::default();
    schedule.sample_points.points_per_side = 16;
    schedule.close_fingers.pso.particles = 6;
    schedule.close_fingers.pso.iterations = 4;
    schedule.shake_test.enabled = false;
    let object = bimanus::object::load_object(&common::root().join("assets/objects/cylinder.obj")).unwrap();
    let result = run_object(object, pair.clone(), Arc::new(schedule), 3).unwrap();
    for side in [Side::Left, Side::Right] {
        let grasps: Vec<_> = result.grasps.iter().filter(|g| g.side == side).collect();
        assert!(
            grasps.len() >= 3,
            "{side:?}: {} grasps; {:?}",
            grasps.len(),
            result.stats
        );
        let hand = pair.hand(side);
        let thumb = hand.fingers.iter().position(|f| f.name == "thumb").unwrap();
        let with_thumb = grasps
            .iter()
            .filter(|g| g.contacts.iter().any(|c| hand.finger_of_link[c.link] == Some(thumb)))
            .count();
        eprintln!("{side:?}: {} grasps, {with_thumb} with the thumb", grasps.len());
        assert!(with_thumb > 0, "{side:?}: no grasp touches with the thumb");
    }
}

#[test]
fn hand_cli_init_check_preview_round_trip() {
    let dir = common::temp_dir("hand_setup", "cli");
    let bin = env!("CARGO_BIN_EXE_bimanus");
    let hands = common::root().join("assets/hands/pentad");
    let profile = dir.join("p.toml");
    let glb = dir.join("preview.glb");
    let run = |args: &[&std::ffi::OsStr]| Command::new(bin).args(args).output().unwrap();
    let hand_check = || {
        let args: [&std::ffi::OsStr; 6] = [
            "hand".as_ref(),
            "check".as_ref(),
            "--hands".as_ref(),
            hands.as_os_str(),
            "--profile".as_ref(),
            profile.as_os_str(),
        ];
        run(&args)
    };
    let init = run(&[
        "hand".as_ref(),
        "init".as_ref(),
        "--hands".as_ref(),
        hands.as_os_str(),
        "-o".as_ref(),
        profile.as_os_str(),
    ]);
    assert!(init.status.success(), "{}", String::from_utf8_lossy(&init.stderr));
    let check = hand_check();
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success() && text.contains("0 error(s)"), "{text}");
    let preview = run(&[
        "hand".as_ref(),
        "preview".as_ref(),
        "--hands".as_ref(),
        hands.as_os_str(),
        "--profile".as_ref(),
        profile.as_os_str(),
        "-o".as_ref(),
        glb.as_os_str(),
    ]);
    assert!(preview.status.success(), "{}", String::from_utf8_lossy(&preview.stderr));
    let bytes = std::fs::read(&glb).unwrap();
    assert_eq!(&bytes[..4], b"glTF", "a GLB starts with its magic");
    // A closing sign flipped on purpose: check must report it and exit non-zero.
    let text = std::fs::read_to_string(&profile).unwrap();
    let flipped = text.replacen(
        "joints = [\"r_index_proximal_joint\"]  # actuated, non-mimic joints of the chain, base to tip\nclosing_sign = [1.0]",
        "joints = [\"r_index_proximal_joint\"]\nclosing_sign = [-1.0]",
        1,
    );
    assert_ne!(flipped, text, "the test edits the index finger's sign");
    std::fs::write(&profile, flipped).unwrap();
    let check = hand_check();
    let out = String::from_utf8_lossy(&check.stdout);
    assert!(!check.status.success() && out.contains("opens the finger"), "{out}");
}

/// Issue 13 item 6 (the right thumb almost never touched): its cause is a thumb opposition
/// joint whose sign was copied from the other side. `hand check` must name that joint on that
/// side and report the left/right mismatch it causes.
#[test]
fn thumb_opposition_sign_wrong_on_one_side_is_an_error_naming_it_and_a_mirror_mismatch() {
    let (hands, profile) = init_pentad("thumb_sign");
    let text = std::fs::read_to_string(&profile).unwrap();
    let derived = "joints = [\"r_thumb_rotation_joint\", \"r_thumb_flexion_joint\"]  # actuated, non-mimic joints of the chain, base to tip\nclosing_sign = [1.0, 1.0]";
    assert!(
        text.contains(derived),
        "init's right thumb is not as the test expects:\n{text}"
    );
    let copied = text.replacen(
        derived,
        "joints = [\"r_thumb_rotation_joint\", \"r_thumb_flexion_joint\"]\nclosing_sign = [-1.0, 1.0]",
        1,
    );
    std::fs::write(&profile, copied).unwrap();
    let findings = check_pair(&HandPair::load(&hands, &profile, false).unwrap());
    let error = findings
        .iter()
        .find(|f| f.severity == Severity::Error)
        .unwrap_or_else(|| panic!("no error for the flipped right thumb: {findings:?}"));
    assert_eq!(error.side, Some(Side::Right), "{error}");
    assert!(
        error.message.contains("r_thumb_rotation_joint") && error.message.contains("opens the finger"),
        "{error}"
    );
    assert!(
        findings.iter().any(|f| f.severity == Severity::Warning
            && f.message.contains("left vs right")
            && f.message.contains("thumb")),
        "no left/right mismatch naming the thumb: {findings:?}"
    );
    assert!(
        !findings
            .iter()
            .any(|f| f.severity == Severity::Error && f.side == Some(Side::Left)),
        "the left hand is unchanged: {findings:?}"
    );
}
