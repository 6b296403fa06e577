//! Both hands (the bundled RH8D and the shared Allegro) on a shared YCB object, and the shared
//! RH8D URDF's missing meshes. Needs `../shared`: skips, saying so, when it is absent, and
//! fails when it is absent under CI.

mod common;

use bimanus::config::RunConfig;
use bimanus::hand::{HandModel, HandPair, Side};
use bimanus::object::load_object;
use bimanus::pipeline::run_object;
use std::path::Path;
use std::sync::Arc;

use common::{rh8d, root, shared_dir};

/// A bottle: its neck and edges fit the C-shape's slot. (The published C-shape is a width
/// filter, so the cracker box, every face of which is wider than the slot, rarely fits.)
const OBJECT: &str = "objects/ycb/bleach_cleanser.urdf";
const SEED: u64 = 11;

fn schedule() -> RunConfig {
    let mut s = RunConfig::default();
    s.object.target_extent_m = Some(0.3);
    s.sample_points.points_per_side = 16;
    s.validate().unwrap();
    s
}

fn assert_both_sides(name: &str, hands: HandPair, shared: &Path) {
    let loaded = load_object(&shared.join(OBJECT)).unwrap_or_else(|e| panic!("{name}: cannot load {OBJECT}: {e}"));
    let r = run_object(loaded, Arc::new(hands), Arc::new(schedule()), SEED)
        .unwrap_or_else(|e| panic!("{name} on {OBJECT}: {e}"));
    let extent = r.object.extent_m.max_element();
    assert!(
        (extent - 0.3).abs() < 0.01,
        "{name}: {OBJECT} was not scaled to a 0.3 m extent: {:?}",
        r.object.extent_m
    );
    eprintln!(
        "{name} on {OBJECT}: {} right, {} left grasps",
        r.grasps.iter().filter(|g| g.side == Side::Right).count(),
        r.grasps.iter().filter(|g| g.side == Side::Left).count()
    );
    for side in Side::BOTH {
        let n = r.grasps.iter().filter(|g| g.side == side).count();
        assert!(
            n > 0,
            "{name} on {OBJECT}: no {side:?} grasp (seed {SEED}); stats {:?}",
            r.stats
        );
    }
}

#[test]
fn rh8d_grasps_a_scaled_ycb_object_with_both_hands() {
    let Some(shared) = shared_dir("rh8d_grasps_a_scaled_ycb_object_with_both_hands") else {
        return;
    };
    assert_both_sides("rh8d", rh8d(), &shared);
}

#[test]
fn allegro_grasps_a_scaled_ycb_object_with_both_hands() {
    let Some(shared) = shared_dir("allegro_grasps_a_scaled_ycb_object_with_both_hands") else {
        return;
    };
    let hands = HandPair::load(
        &shared.join("hands/allegro"),
        &root().join("assets/hands/allegro/profile.toml"),
        false,
    )
    .unwrap_or_else(|e| panic!("shared allegro with the bundled profile: {e}"));
    assert_both_sides("allegro", hands, &shared);
}

#[test]
fn shared_rh8d_urdf_reports_missing_meshes() {
    let Some(shared) = shared_dir("shared_rh8d_urdf_reports_missing_meshes") else {
        return;
    };
    let urdf = shared.join("hands/rh8d/rh8d_right.urdf");
    let err = HandModel::from_urdf_file(&urdf, false)
        .expect_err("shared rh8d_right.urdf names absent meshes but loaded without allow_missing_meshes");
    let msg = err.to_string();
    match &err {
        bimanus::Error::MissingMesh {
            link, mesh, resolved, ..
        } => {
            assert!(!link.is_empty(), "missing-mesh error names no link: {msg}");
            assert!(msg.contains(&format!("`{link}`")), "message lacks the link: {msg}");
            assert!(mesh.ends_with(".stl"), "mesh reference {mesh}: {msg}");
            assert!(
                msg.contains(mesh.as_str()) && msg.contains(&resolved.display().to_string()),
                "message lacks the mesh path: {msg}"
            );
            assert!(!resolved.exists(), "reported mesh {resolved:?} exists");
        }
        other => panic!("expected a MissingMesh error, got {other:?}"),
    }
    assert!(msg.contains("rh8d_right.urdf"), "message lacks the URDF: {msg}");
    assert!(msg.contains("allow_missing_meshes"), "message lacks the way out: {msg}");

    let model = HandModel::from_urdf_file(&urdf, true)
        .unwrap_or_else(|e| panic!("shared rh8d_right.urdf with allow_missing_meshes: {e}"));
    assert!(
        !model.skipped_meshes.is_empty(),
        "allow_missing_meshes loaded but listed no skipped mesh"
    );
    let text = std::fs::read_to_string(&urdf).unwrap();
    for (link, path) in &model.skipped_meshes {
        assert!(
            model.link_index(link).is_some(),
            "skipped mesh names unknown link `{link}`"
        );
        assert!(!path.exists(), "skipped mesh {path:?} exists");
        let file = path.file_name().unwrap().to_str().unwrap();
        assert!(text.contains(file), "skipped mesh {file} is not named in the URDF");
    }
    // The palm's collision mesh is one of them.
    assert!(
        model
            .skipped_meshes
            .iter()
            .any(|(l, p)| l == "r_palm" && p.ends_with("right_palm_collision.stl")),
        "r_palm's collision mesh is not listed: {:?}",
        model.skipped_meshes
    );
    // Primitive collisions survive: some link still has colliders.
    assert!(
        model.links.iter().any(|l| !l.colliders.is_empty()),
        "no collider left after skipping meshes"
    );
}
