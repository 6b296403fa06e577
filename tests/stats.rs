//! `bimanus::stats::dataset_stats` against figures recomputed straight from the Parquet files
//! of a small real run, and against a hand-made dataset with every object state.

use arrow::array::{Array, RecordBatch, StringArray, UInt32Array};
mod common;
use common::ids_of;

use bimanus::dataset::{f64_column, read_parquet, Dataset};
use bimanus::stats::{dataset_stats, Summary};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn temp_dir(case: &str) -> PathBuf {
    common::temp_dir("stats", case)
}

/// Every `<table>/object=<id>/part-0.parquet` of the dataset, read, by object id.
fn table(out: &Path, name: &str) -> BTreeMap<String, RecordBatch> {
    let dir = out.join(name);
    let mut found = BTreeMap::new();
    for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
        let id = e
            .file_name()
            .to_string_lossy()
            .trim_start_matches("object=")
            .to_string();
        let file = e.path().join("part-0.parquet");
        if file.is_file() {
            found.insert(id, read_parquet(&file).unwrap());
        }
    }
    found
}

fn u32s(b: &RecordBatch, name: &str) -> Vec<u32> {
    b.column_by_name(name)
        .unwrap_or_else(|| panic!("column {name}"))
        .as_any()
        .downcast_ref::<UInt32Array>()
        .unwrap()
        .values()
        .to_vec()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn totals_match_the_parquet_files_of_a_small_run() {
    let work = temp_dir("run");
    let objects = work.join("objects");
    common::copy_bundled_objects(&objects, &["bowl", "box", "cylinder"]);
    // An object that cannot load: the run records it as a failure and goes on.
    std::fs::write(objects.join("broken.obj"), "this is not a mesh\n").unwrap();
    let out = work.join("out");
    let schedule = "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n";
    let summary = common::run_quiet(&objects, schedule, &out, 7);
    let failed = summary.failures.len();

    let s = dataset_stats(&out).unwrap();
    let markers = std::fs::read_dir(out.join("_complete")).unwrap().count();

    assert_eq!(s.objects.tried, 4);
    assert_eq!(s.objects.complete, markers);
    assert_eq!(s.objects.complete + s.objects.failed, 4);
    assert_eq!(s.objects.failed, failed);
    assert_eq!(
        s.objects.failed_ids.first().map(|f| f.object_id.as_str()),
        Some("broken")
    );
    assert_eq!(s.objects.missing, 0);
    assert_eq!(s.manifests, vec!["manifest.json".to_string()]);

    // Pairs, contacts and metrics, recomputed.
    let pairs = table(&out, "pairs");
    let total_pairs: usize = pairs.values().map(|b| b.num_rows()).sum();
    assert_eq!(s.pairs, total_pairs);
    assert_eq!(s.pairs, summary.pairs);
    let with_pairs: Vec<usize> = pairs.values().map(|b| b.num_rows()).filter(|n| *n > 0).collect();
    assert_eq!(s.pairs_per_object.count, with_pairs.len());
    assert_eq!(s.objects.no_grasp, s.objects.complete - with_pairs.len());
    assert_eq!(s.pairs_per_object.max, with_pairs.iter().max().map(|n| *n as f64));
    let contacts: Vec<f64> = pairs
        .values()
        .flat_map(|b| {
            let (r, l) = (u32s(b, "contacts_right"), u32s(b, "contacts_left"));
            r.into_iter().zip(l).map(|(r, l)| (r + l) as f64).collect::<Vec<_>>()
        })
        .collect();
    let expect = Summary::of(contacts.iter().copied());
    assert_eq!(s.contacts_per_pair.count, total_pairs);
    assert_eq!(s.contacts_per_pair.min, expect.min);
    assert_eq!(s.contacts_per_pair.max, expect.max);
    assert!(close(
        s.contacts_per_pair.mean.unwrap_or(0.0),
        expect.mean.unwrap_or(0.0)
    ));
    let fc: Vec<f64> = pairs
        .values()
        .flat_map(|b| f64_column(b, "fc_residual").unwrap().values().to_vec())
        .filter(|v| v.is_finite())
        .collect();
    assert_eq!(s.metrics.fc_residual.count, fc.len());
    assert_eq!(s.metrics.fc_residual.max, fc.iter().copied().reduce(f64::max));
    // One object failed: the others are normalised all the same, and the dataset is not
    // called complete.
    assert!(s.normalised, "failed object blocked normalisation");
    assert_eq!(s.metrics.score.map(|x| x.count), Some(total_pairs), "scores");
    assert!(
        !s.complete && s.incomplete.iter().any(|w| w.contains("1 object(s) failed")),
        "{:?}",
        s.incomplete
    );
    // Shake disabled: nothing tested, translation column present but all NaN.
    assert_eq!(s.shake.tested, 0);
    assert_eq!(s.shake.passed, 0);
    assert_eq!(s.shake.pass_rate, None);
    assert_eq!(s.shake.max_translation_m.map(|x| x.count), Some(0));

    // Grasps per side and enclosed points.
    let grasps = table(&out, "grasps");
    let mut sides: BTreeMap<String, usize> = BTreeMap::new();
    let mut enclosed_total = 0u64;
    for b in grasps.values() {
        let side = b
            .column_by_name("side")
            .unwrap()
            .as_any()
            .downcast_ref::<StringArray>()
            .unwrap();
        for v in side.iter().flatten() {
            *sides.entry(v.to_string()).or_default() += 1;
        }
        enclosed_total += u32s(b, "enclosed_count").iter().map(|c| *c as u64).sum::<u64>();
    }
    assert_eq!(s.grasps, summary.grasps);
    assert_eq!(s.grasps, sides.values().sum::<usize>());
    for (side, n) in &sides {
        assert_eq!(s.grasps_per_side.get(side), Some(n), "side {side}");
    }
    assert_eq!(s.enclosed_points_per_grasp.count, s.grasps);
    assert_eq!(s.enclosed_points_per_grasp.sum(), enclosed_total as f64);
    assert_eq!(s.enclosed_points_per_object.sum(), enclosed_total as f64);
    let enclosed_rows: usize = table(&out, "enclosed_points").values().map(|b| b.num_rows()).sum();
    assert_eq!(enclosed_rows as u64, enclosed_total);

    // Rejections: the markers' sums, which equal the run's own tally.
    for (reason, n) in &summary.stages.rejected {
        assert_eq!(s.rejected.get(reason).copied(), Some(*n), "reason {reason}");
    }

    let text = s.to_string();
    assert!(text.contains("tried") && text.contains("pair_distance"), "{text}");
    serde_json::to_string(&s).unwrap();
    std::fs::remove_dir_all(&work).ok();
}

#[test]
fn a_run_with_every_object_state() {
    // a: complete. b: planned by a shard, never finished. c: failed. d: marker damaged.
    let work = temp_dir("states");
    let objects = work.join("objects");
    common::copy_bundled_objects(&objects, &["box", "cylinder"]);
    std::fs::rename(objects.join("box.obj"), objects.join("a.obj")).unwrap();
    std::fs::rename(objects.join("cylinder.obj"), objects.join("d.obj")).unwrap();
    std::fs::write(objects.join("c.obj"), "not a mesh\n").unwrap();
    let out = work.join("out");
    let schedule = "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n";
    let summary = common::run_quiet(&objects, schedule, &out, 3);
    assert_eq!(summary.failures.len(), 1, "{summary:?}");
    std::fs::write(out.join("_complete/d.json"), r#"{"hello":1}"#).unwrap();
    let mut manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    manifest["planned"].as_array_mut().unwrap().push("b".into());
    std::fs::write(out.join("manifest.json"), manifest.to_string()).unwrap();

    let s = dataset_stats(&out).unwrap();
    assert_eq!(s.objects.tried, 4, "tried");
    assert_eq!(s.objects.complete, 1, "complete");
    assert_eq!(ids_of(&s.objects.failed_ids), vec!["c"]);
    assert_eq!(s.objects.missing_ids, vec!["b".to_string()], "missing");
    assert_eq!(s.objects.damaged_ids[0].object_id, "d", "damaged");
    assert!(
        s.objects.damaged_ids[0].error.contains("not a valid marker"),
        "{:?}",
        s.objects.damaged_ids
    );
    let a_pairs = read_parquet(&Dataset::open(&out).unwrap().table_file("pairs", "a"))
        .unwrap()
        .num_rows();
    assert_eq!(s.pairs, a_pairs, "pairs of the complete object only");
    assert!(
        !s.complete,
        "called complete with a missing, a failed and a damaged object"
    );
    assert!(!s.normalised, "the normalisation covered a and d; d is damaged now");
    let text = s.to_string();
    assert!(
        text.contains("status: INCOMPLETE") && text.contains("missing: b") && text.contains("damaged d:"),
        "{text}"
    );
    std::fs::remove_dir_all(&work).ok();
}

/// A finished run of the bundled box (8 points per side, no shake test): (work dir, dataset).
fn small_box_run(case: &str) -> (PathBuf, PathBuf) {
    let work = temp_dir(case);
    let objects = work.join("objects");
    common::copy_bundled_objects(&objects, &["box"]);
    let out = work.join("out");
    let schedule = "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n";
    common::run_quiet(&objects, schedule, &out, 3);
    (work, out)
}

/// Bug: `stats` on a killed run with no manifest yet said "complete 1, missing 0".
#[test]
fn stats_without_a_manifest_do_not_call_the_dataset_complete() {
    let (work, out) = small_box_run("no-manifest");
    assert!(dataset_stats(&out).unwrap().complete, "a finished run is not complete");
    std::fs::remove_file(out.join("manifest.json")).unwrap();
    let s = dataset_stats(&out).unwrap();
    assert!(!s.complete, "complete without a manifest");
    assert!(s.incomplete[0].starts_with("no manifest"), "{:?}", s.incomplete);
    std::fs::remove_dir_all(&work).ok();
}

/// Regression: `bimanus stats OUT | head -1` panicked with "failed printing to stdout: Broken
/// pipe" once `head` closed the pipe.
#[cfg(unix)]
#[test]
fn stats_into_a_closed_pipe_does_not_panic() {
    let (work, out) = small_box_run("pipe");
    let bin = env!("CARGO_BIN_EXE_bimanus");
    let script = format!(
        "'{bin}' stats '{}' | head -c 1 >/dev/null; echo ${{PIPESTATUS[0]}} >&2",
        out.display()
    );
    let done = std::process::Command::new("bash")
        .arg("-c")
        .arg(&script)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(
        !stderr.contains("panicked"),
        "stats panicked on a closed pipe: {stderr}"
    );
    let status: i32 = stderr.trim().lines().last().unwrap_or("").parse().unwrap_or(-1);
    assert!(
        status == 0 || status == 141,
        "stats exited {status} on a closed pipe: {stderr}"
    );
    std::fs::remove_dir_all(&work).ok();
}

#[test]
fn bad_directories_are_errors_naming_the_path() {
    let work = temp_dir("bad");
    let missing = work.join("no-such-dataset");
    let e = dataset_stats(&missing).unwrap_err().to_string();
    assert!(
        e.contains(&missing.display().to_string()) && e.contains("does not exist"),
        "{e}"
    );
    let empty = work.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = dataset_stats(&empty).unwrap_err().to_string();
    assert!(!e.contains("cannot read"), "{e}");
    assert!(
        e.contains(&empty.display().to_string()) && e.contains("not a bimanus dataset"),
        "{e}"
    );
    let file = work.join("file");
    std::fs::write(&file, "x").unwrap();
    let e = dataset_stats(&file).unwrap_err().to_string();
    assert!(e.contains("not a directory"), "{e}");
    let broken = work.join("broken");
    std::fs::create_dir_all(broken.join("_complete")).unwrap();
    std::fs::write(broken.join("manifest.json"), "{ not json").unwrap();
    let e = dataset_stats(&broken).unwrap_err().to_string();
    assert!(e.contains("manifest.json") && e.contains("invalid JSON"), "{e}");
    std::fs::remove_dir_all(&work).ok();
}
