//! One test per fixed bug.

mod common;

use bimanus::config::RunConfig;
use bimanus::hand::HandPair;
use bimanus::pipeline::run_object;
use bimanus::rejection::RejectionReason;
use common::{rh8d, root};
use std::sync::Arc;

fn hands() -> Arc<HandPair> {
    Arc::new(rh8d())
}

/// Bug: the per-object rejection counts were replaced by the grasp-stage counts at the end of
/// the run, so pair rejections (distance, hand collision, cap) never reached the manifest.
#[test]
fn pair_rejections_survive_into_the_object_stats() {
    let mut schedule = RunConfig::default();
    schedule.sample_points.points_per_side = 10;
    schedule.pair_hands.max_pairs_per_object = 5;
    schedule.shake_test.enabled = false;
    let loaded = bimanus::object::load_object(&root().join("assets/objects/cylinder.obj")).unwrap();
    let r = run_object(loaded, hands(), Arc::new(schedule), 7).unwrap();
    let rejected = &r.stats.rejected;
    assert!(r.pairs.len() <= 5, "cap of 5 kept {} pairs", r.pairs.len());
    let capped = rejected.get(&RejectionReason::PairCap).copied().unwrap_or(0);
    let pair_stage = r.stats.stages["pair_hands"];
    assert_eq!(
        capped + r.pairs.len() as u64,
        pair_stage.entities_out,
        "kept + capped must equal the pairs that passed pair_hands: {rejected:?}"
    );
    let dropped_by_pairing: u64 = [RejectionReason::PairDistance, RejectionReason::PairHandCollision]
        .iter()
        .map(|k| rejected.get(k).copied().unwrap_or(0))
        .sum();
    assert_eq!(
        dropped_by_pairing,
        pair_stage.entities_in - pair_stage.entities_out,
        "{rejected:?}"
    );
}

/// Bug: the C-shape's palm pose put the RH8D's knuckles (which stand proud of the palm) inside
/// the object, so most close_until_contact grasps were rejected for penetration. The palm now
/// backs off before refinement.
#[test]
fn few_grasps_are_lost_to_penetration_with_close_until_contact() {
    let mut schedule = RunConfig::default();
    schedule.sample_points.points_per_side = 16;
    schedule.close_fingers.method = bimanus::grasp::refine::CloseMethod::CloseUntilContact;
    schedule.shake_test.enabled = false;
    let loaded = bimanus::object::load_object(&root().join("assets/objects/cylinder.obj")).unwrap();
    let r = run_object(loaded, hands(), Arc::new(schedule), 7).unwrap();
    let penetrating = r
        .stats
        .rejected
        .get(&RejectionReason::Penetration)
        .copied()
        .unwrap_or(0);
    let refined = r.stats.stages["close_fingers"].entities_in;
    assert!(
        penetrating * 4 <= refined,
        "{penetrating} of {refined} candidates rejected for penetration"
    );
}

/// Bug: a dataset written before the table schema changed (schema 1: penetration against cloud
/// points, a file's hulls whatever their fit) was replayed with today's defaults, so `shake`
/// and `export` simulated shapes the run never had. Replay now refuses another schema by name.
#[test]
fn a_dataset_of_another_table_schema_is_not_replayed() {
    let work = common::temp_dir("regressions", "old_schema");
    let objects = work.join("objects");
    common::copy_bundled_objects(&objects, &["box"]);
    let out = work.join("out");
    common::run_quiet(&objects, "[sample_points]\npoints_per_side = 6\n", &out, 7);
    let manifest_path = out.join("manifest.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest_path).unwrap()).unwrap();
    assert_eq!(manifest["schema_version"], bimanus::output::tables::SCHEMA_VERSION);
    manifest["schema_version"] = serde_json::json!(1);
    std::fs::write(&manifest_path, serde_json::to_string_pretty(&manifest).unwrap()).unwrap();
    let err = match bimanus::replay::RecordedRun::open(&out) {
        Ok(_) => panic!("a schema-1 dataset was opened for replay"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("table schema 1") && err.contains("manifest.json"), "{err}");
}
