//! `bimanus export --format mjcf` on a tiny job over the bundled box: the scene parses with
//! both hands' servos and the object, the protocol carries the pairs table's verdict, and a
//! pair that is not in the dataset is an error naming the pairs table; `bimanus shake` re-runs
//! a recorded pair with a per-step trace.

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

fn tiny_dataset(name: &str) -> PathBuf {
    let work = common::temp_dir("export_mjcf", name);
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
    let dataset = tiny_dataset("export");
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

/// `bimanus shake` re-runs a recorded pair's shake test: it reproduces every recorded phase,
/// writes one trace row per simulated step, takes another grip, and names the
/// pairs table for a pair that is not there.
#[test]
fn shake_reruns_a_recorded_pair_and_traces_every_step() {
    let dataset = tiny_dataset("shake");
    let pairs = Table::read(&dataset.join("pairs/object=box/part-0.parquet")).unwrap();
    let pair = pairs.strings("pair_id").unwrap()[0].clone();
    let trace = dataset.parent().unwrap().join("trace.csv");
    let shake = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_bimanus"))
            .args(["shake", "--pair", &pair])
            .arg(&dataset)
            .args(extra)
            .output()
            .unwrap()
    };
    let done = shake(&["--trace", trace.to_str().unwrap()]);
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    let out = String::from_utf8_lossy(&done.stdout);
    let recorded = if pairs.bools("shake_passed").unwrap()[0] {
        "pass"
    } else {
        "fail"
    };
    // Regression: the palm quaternion read back was renormalised, and that last bit grew into
    // a different slip. The run's poses are now kept bit for bit, so the re-run is the run.
    assert!(
        out.contains(&format!("verdict: {recorded} (recorded: {recorded})")),
        "{out}"
    );
    let phase_rows: Vec<Vec<&str>> = out
        .lines()
        .skip(2)
        .map(|l| l.split_whitespace().collect())
        .take_while(|cols: &Vec<&str>| cols.len() == 5)
        .collect();
    assert_eq!(phase_rows.first().map(|c| c[0]), Some("settle"), "{out}");
    for cols in &phase_rows {
        assert_eq!(
            (cols[1], cols[2]),
            (cols[3], cols[4]),
            "phase {} re-run against recorded: {out}",
            cols[0]
        );
    }
    let steps: usize = out
        .split(" steps in ")
        .next()
        .and_then(|head| head.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no step count in {out}"));
    let csv = std::fs::read_to_string(&trace).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("phase,time_s,slip_m,slip_rad,contacts,normal_force_n"),
        "{header}"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), steps, "one trace row per simulated step");
    assert!(rows[0].starts_with("settle,"), "{}", rows[0]);
    let columns = header.split(',').count();
    assert!(
        rows.iter().all(|r| r.split(',').count() == columns),
        "every row has every column"
    );

    let kinematic = shake(&["--grip", "kinematic"]);
    assert!(
        kinematic.status.success(),
        "{}",
        String::from_utf8_lossy(&kinematic.stderr)
    );
    let missing = Command::new(env!("CARGO_BIN_EXE_bimanus"))
        .args(["shake", "--pair", "box/R9999-L9999"])
        .arg(&dataset)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        !missing.status.success() && err.contains("pairs/object=box/part-0.parquet"),
        "{err}"
    );
}
