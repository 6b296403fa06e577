//! `bimanus export --format mjcf` on a tiny job over the bundled box: the scene parses with
//! both hands' servos and the object, the protocol carries the pairs table's verdict, and a
//! pair that is not in the dataset is an error naming the pairs table.

mod common;

use bimanus::dataset::read::Table;
use std::path::{Path, PathBuf};
use std::process::Command;

fn export(dataset: &Path, pair: &str, scene: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bimanus"))
        .args(["export", "--pair", pair])
        .arg(dataset)
        .args(["--format", "mjcf", "-o"])
        .arg(scene)
        .output()
        .unwrap()
}

fn tiny_dataset() -> PathBuf {
    let work = common::temp_dir("export_mjcf", "dataset");
    let objects = work.join("objects");
    common::copy_bundled_objects(&objects, &["box"]);
    let out = work.join("out");
    // The motor grip, so the scene has servos and driven roots only.
    let schedule = "[sample_points]\npoints_per_side = 12\n[close_fingers.pso]\nparticles = 8\niterations = 6\n[shake_test]\ngrip = \"motor\"\n";
    let summary = common::run_quiet(&objects, schedule, &out, 3);
    assert!(summary.failures.is_empty(), "{:?}", summary.failures);
    assert!(summary.pairs > 0, "the tiny schedule gave no pairs");
    out
}

#[test]
fn exported_pair_scene_parses_and_its_protocol_carries_the_verdict() {
    let dataset = tiny_dataset();
    let pairs = Table::read(&dataset.join("pairs/object=box/part-0.parquet")).unwrap();
    let pair = pairs.strings("pair_id").unwrap()[0].clone();
    let scene = dataset.parent().unwrap().join("scene/pair.xml");
    let done = export(&dataset, &pair, &scene);
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));

    let text = std::fs::read_to_string(&scene).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the scene is well-formed XML");
    let count = |tag: &str| doc.descendants().filter(|n| n.has_tag_name(tag)).count();
    assert_eq!(count("freejoint"), 3, "object + two driven hand roots");
    assert!(
        count("position") > 0 && count("mesh") > 0,
        "servos and the object's hull meshes"
    );
    let hand_geoms = doc
        .descendants()
        .filter(|n| n.has_tag_name("geom") && n.attribute("contype") == Some("0"))
        .count();
    assert!(hand_geoms > 0, "the hands have near-object colliders");

    let protocol_file = scene.with_file_name("pair.protocol.json");
    let protocol: serde_json::Value = serde_json::from_slice(&std::fs::read(&protocol_file).unwrap()).unwrap();
    assert_eq!(protocol["pair_id"], pair.as_str());
    assert_eq!(protocol["scene"], "pair.xml");
    assert_eq!(protocol["actuators"].as_array().unwrap().len(), count("position"));
    assert_eq!(protocol["driven"].as_array().unwrap().len(), 2);
    let passed = pairs.bools("shake_passed").unwrap()[0];
    assert_eq!(protocol["bimanus"]["passed"], passed, "verdict from the pairs table");
    let phases = protocol["bimanus"]["phases"].as_array().unwrap();
    assert_eq!(phases.len(), 7, "settle + six shake phases");
    assert_eq!(protocol["shake"]["phases"].as_array().unwrap().len(), 6);

    let missing = export(&dataset, "box/R9999-L9999", &scene);
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(!missing.status.success(), "an unknown pair exported");
    assert!(
        err.contains("no pair `box/R9999-L9999`")
            && err.contains("pairs/object=box/part-0.parquet")
            && err.contains(&pair),
        "{err}"
    );
    let no_object = export(&dataset, "teapot/R0000-L0000", &scene);
    let err = String::from_utf8_lossy(&no_object.stderr);
    assert!(!no_object.status.success() && err.contains("object `teapot`"), "{err}");
}
