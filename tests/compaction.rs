//! `bimanus compact` (issue 31): a compacted dataset holds the same rows in a few files, every
//! tool reads it as before, later runs add objects to it and redo changed ones without a row
//! seen twice, and a kill at any step of the commit leaves a valid dataset whose table folders
//! a glob reader reads whole.

mod common;

use arrow::array::{Array, RecordBatch, StringArray};
use bimanus::dataset::compact::{compact, CompactOptions, CRASH_AT_ENV, NO_EXCHANGE_ENV};
use bimanus::dataset::{Dataset, TABLES};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const SCHEDULE: &str = "[sample_points]\npoints_per_side = 6\n\n[shake_test]\nenabled = false\n";
const SEED: u64 = 5;

/// A finished dataset of `names` (bundled objects) in `work/<case>`.
fn dataset(work: &Path, case: &str, names: &[&str]) -> PathBuf {
    let objects = work.join(format!("{case}-objects"));
    common::copy_bundled_objects(&objects, names);
    let out = work.join(case);
    let summary = common::run_quiet(&objects, SCHEDULE, &out, SEED);
    assert!(summary.failures.is_empty(), "{case}: {:?}", summary.failures);
    out
}

/// Every row a glob reader of `out/<table>` finds (files below folders not starting with `.` or
/// `_`), by object (the `object` column, or the `object=` folder), without the object column:
/// the frame pyarrow, polars and pandas build, as Rust sees it.
fn glob_rows(out: &Path, table: &str) -> BTreeMap<String, Vec<RecordBatch>> {
    fn walk(dir: &Path, hive: Option<&str>, found: &mut BTreeMap<String, Vec<RecordBatch>>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for p in entries {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with('.') || name.starts_with('_') {
                continue;
            }
            if p.is_dir() {
                walk(&p, name.strip_prefix("object="), found);
            } else if name.ends_with(".parquet") {
                for batch in common::read_parquet(&p).unwrap() {
                    split_by_object(batch, hive, found);
                }
            }
        }
    }
    let mut found = BTreeMap::new();
    walk(&out.join(table), None, &mut found);
    found
}

fn split_by_object(batch: RecordBatch, hive: Option<&str>, found: &mut BTreeMap<String, Vec<RecordBatch>>) {
    let Ok(i) = batch.schema().index_of("object") else {
        let id = hive.expect("a per-object file sits in its object= folder").to_string();
        found.entry(id).or_default().push(batch);
        return;
    };
    let names = arrow::compute::cast(batch.column(i), &arrow::datatypes::DataType::Utf8).unwrap();
    let names = names.as_any().downcast_ref::<StringArray>().unwrap();
    let mut plain = batch.clone();
    plain.remove_column(i);
    let mut start = 0;
    while start < batch.num_rows() {
        let mut end = start;
        while end < batch.num_rows() && names.value(end) == names.value(start) {
            end += 1;
        }
        found
            .entry(names.value(start).to_string())
            .or_default()
            .push(plain.slice(start, end - start));
        start = end;
    }
}

/// The rows of each object of `table`, as one batch per object.
fn rows_by_object(out: &Path, table: &str) -> BTreeMap<String, RecordBatch> {
    glob_rows(out, table)
        .into_iter()
        .map(|(id, batches)| {
            let schema = batches[0].schema();
            (id, arrow::compute::concat_batches(&schema, &batches).unwrap())
        })
        .collect()
}

/// Asserts that every table of `a` and `b` holds the same rows per object, in the same order
/// (schemas without the object column, every column equal).
fn assert_same_rows(case: &str, a: &Path, b: &Path) {
    for table in TABLES {
        let (ra, rb) = (rows_by_object(a, table), rows_by_object(b, table));
        assert_eq!(
            ra.keys().collect::<Vec<_>>(),
            rb.keys().collect::<Vec<_>>(),
            "{case}: {table}: objects differ"
        );
        for (id, x) in &ra {
            let y = &rb[id];
            assert_eq!(x.schema(), y.schema(), "{case}: {table}/{id}: schemas differ");
            for (c, f) in x.schema().fields().iter().enumerate() {
                assert_eq!(
                    x.column(c).as_ref(),
                    y.column(c).as_ref(),
                    "{case}: {table}/{id}: column `{}` differs",
                    f.name()
                );
            }
        }
    }
}

/// Parquet files a glob reader of `dir` lists.
fn walkdir_count(dir: &Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || name.starts_with('_') {
            continue;
        }
        if e.path().is_dir() {
            n += walkdir_count(&e.path());
        } else if name.ends_with(".parquet") {
            n += 1;
        }
    }
    n
}

/// `stats` as JSON, without the dataset's path.
fn stats_json(out: &Path) -> serde_json::Value {
    let s = bimanus::stats::dataset_stats(out).unwrap();
    let mut v = serde_json::to_value(&s).unwrap();
    v.as_object_mut().unwrap().remove("root");
    v
}

fn bimanus(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_bimanus"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap()
}

#[test]
fn a_compacted_dataset_has_one_file_per_table_and_the_same_rows_stats_and_exports() {
    let work = common::temp_dir("compaction", "same");
    let before = dataset(&work, "before", &["box", "cylinder", "bowl"]);
    let after = work.join("after");
    std::fs::create_dir_all(&after).unwrap();
    common::copy_tree(&before, &after, &[]);
    let summary = compact(&after, &CompactOptions::default()).unwrap();
    assert_eq!(summary.objects, 3);
    for table in TABLES {
        assert_eq!(walkdir_count(&after.join(table)), 1, "{table}: files after compaction");
        assert!(after.join(table).join("part-00000.parquet").is_file(), "{table}");
        assert_eq!(summary.tables[table].files_before, 3, "{table}: files before");
    }
    assert_same_rows("compacted vs per-object", &before, &after);
    assert_eq!(stats_json(&before), stats_json(&after), "stats differ");
    assert!(bimanus::stats::dataset_stats(&after).unwrap().complete);
    assert_eq!(common::marker_names(&before), common::marker_names(&after));
    // A row group per object here (they are small, so they share one): the index locates
    // each object's rows, and the object column names them.
    let ds = Dataset::open(&after).unwrap();
    for id in ["box", "cylinder", "bowl"] {
        let t = bimanus::dataset::read::Table::read_object(&ds, "pairs", id)
            .unwrap()
            .unwrap();
        let ids = t.strings("object_id").unwrap();
        // The bowl has no pair with this schedule: an object of no rows.
        assert_eq!(ids.is_empty(), id == "bowl", "{id}: {ids:?}");
        assert!(ids.iter().all(|x| x == id), "{id}: {ids:?}");
    }
    // export reads a pair of a compacted dataset as it does a per-object one.
    let pair = rows_by_object(&after, "pairs")["box"]
        .column_by_name("pair_id")
        .unwrap()
        .as_any()
        .downcast_ref::<StringArray>()
        .unwrap()
        .value(0)
        .to_string();
    for (out, name) in [(&before, "a.xml"), (&after, "b.xml")] {
        let o = bimanus(&[
            "export",
            "--pair",
            &pair,
            out.to_str().unwrap(),
            "--format",
            "mjcf",
            "-o",
            work.join(name).to_str().unwrap(),
        ]);
        assert!(o.status.success(), "export: {}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(
        std::fs::read(work.join("a.xml")).unwrap(),
        std::fs::read(work.join("b.xml")).unwrap(),
        "the exported scenes differ"
    );
    let o = bimanus(&[
        "report",
        after.to_str().unwrap(),
        "-o",
        work.join("report").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "report: {}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn a_later_run_adds_objects_flat_and_they_are_compacted_again() {
    let work = common::temp_dir("compaction", "later");
    let out = dataset(&work, "grown", &["box", "cylinder"]);
    compact(&out, &CompactOptions::default()).unwrap();
    let objects = work.join("grown-objects");
    common::copy_bundled_objects(&objects, &["bowl"]);
    let reference = work.join("reference");
    common::run_quiet(&objects, SCHEDULE, &reference, SEED);
    let s = common::run_quiet(&objects, SCHEDULE, &out, SEED);
    assert_eq!(
        (s.objects_skipped, s.objects_done),
        (2, 1),
        "resume did the compacted objects again"
    );
    for table in ["objects", "grasps", "contacts", "enclosed_points"] {
        assert!(
            out.join(table).join("object-bowl.parquet").is_file(),
            "{table}: bowl not written flat"
        );
        assert!(
            !out.join(table).join("object=bowl").exists(),
            "{table}: bowl written in a hive folder"
        );
    }
    // The new maxima are normalised into every object's pairs, compacted ones included.
    let st = bimanus::stats::dataset_stats(&out).unwrap();
    assert!(st.complete && st.normalised, "{:?}", st.incomplete);
    assert_same_rows("grown, before the second compaction", &reference, &out);
    compact(&out, &CompactOptions::default()).unwrap();
    for table in TABLES {
        assert_eq!(walkdir_count(&out.join(table)), 1, "{table}");
    }
    assert_same_rows("grown and compacted again", &reference, &out);
    assert_eq!(stats_json(&reference), stats_json(&out));
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn an_object_changed_after_compaction_is_redone_without_its_old_rows() {
    let work = common::temp_dir("compaction", "changed");
    let out = dataset(&work, "d", &["box", "cylinder"]);
    compact(&out, &CompactOptions::default()).unwrap();
    let objects = work.join("d-objects");
    // The box is swapped for the cylinder's mesh under its name: a changed input.
    std::fs::copy(objects.join("cylinder.obj"), objects.join("box.obj")).unwrap();
    let s = common::run_quiet(&objects, SCHEDULE, &out, SEED);
    assert_eq!(s.objects_done, 1, "the changed box was not redone");
    let st = bimanus::stats::dataset_stats(&out).unwrap();
    assert!(st.complete, "{:?}", st.incomplete);
    let rows = rows_by_object(&out, "pairs");
    let ids = |id: &str| -> Vec<String> {
        let c = rows[id].column_by_name("pair_id").unwrap();
        let a = c.as_any().downcast_ref::<StringArray>().unwrap();
        (0..a.len()).map(|i| a.value(i).to_string()).collect()
    };
    let unique: std::collections::BTreeSet<String> = ids("box").into_iter().collect();
    assert_eq!(unique.len(), ids("box").len(), "box rows seen twice");
    assert_eq!(st.pairs, rows.values().map(|b| b.num_rows()).sum::<usize>());
    let _ = std::fs::remove_dir_all(&work);
}

/// Each step of the commit, killed with SIGKILL: the dataset stays complete, a glob reader
/// reads every row once, and a second `compact` finishes the job.
#[test]
fn a_compaction_killed_at_any_step_leaves_a_valid_dataset_and_completes_when_rerun() {
    let work = common::temp_dir("compaction", "crash");
    let reference = dataset(&work, "reference", &["box", "cylinder"]);
    let expected = stats_json(&reference);
    let points: [(&str, bool); 6] = [
        ("objects:staged", false),
        ("grasps:indexed", false),
        ("contacts:swapped", false),
        ("enclosed_points:committed", false),
        ("pairs:half-swapped", true),
        ("grasps:swapped", true),
    ];
    for (point, no_exchange) in points {
        let out = work.join(point.replace(':', "-"));
        std::fs::create_dir_all(&out).unwrap();
        common::copy_tree(&reference, &out, &[]);
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_bimanus"));
        c.args(["compact", out.to_str().unwrap()]).env(CRASH_AT_ENV, point);
        if no_exchange {
            c.env(NO_EXCHANGE_ENV, "1");
        }
        let status = c.status().unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            assert_eq!(status.signal(), Some(9), "{point}: not killed: {status}");
        }
        // A reader (nothing repaired yet, except a table folder the two renames left aside).
        if !point.ends_with("half-swapped") {
            assert_same_rows(point, &reference, &out);
        }
        // A writer's open puts back a folder left between two renames.
        drop(Dataset::create(&out).unwrap());
        assert_same_rows(point, &reference, &out);
        assert_eq!(stats_json(&out), expected, "{point}: stats after the kill");
        let o = bimanus(&["compact", out.to_str().unwrap()]);
        assert!(
            o.status.success(),
            "{point}: rerun: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        for table in TABLES {
            assert_eq!(walkdir_count(&out.join(table)), 1, "{point}: {table}");
        }
        assert!(!out.join(".compact").exists(), "{point}: .compact left");
        assert_same_rows(point, &reference, &out);
        assert_eq!(stats_json(&out), expected, "{point}: stats after the rerun");
    }
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn compact_refuses_what_is_not_a_finished_dataset_it_may_write_alone() {
    let work = common::temp_dir("compaction", "refuse");
    let err = |out: &Path| compact(out, &CompactOptions::default()).unwrap_err().to_string();
    let plain = work.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    let e = err(&plain);
    assert!(e.contains("plain") && e.contains("not a bimanus dataset"), "{e}");
    let out = dataset(&work, "d", &["box"]);
    // A run that holds an object's lease (this process: alive, fresh heartbeat).
    let ds = Dataset::create(&out).unwrap();
    let lease = ds.lease_object("box").unwrap().unwrap();
    let e = err(&out);
    assert!(
        e.contains("a run is writing this dataset") && e.contains("box.lease"),
        "{e}"
    );
    drop(lease);
    // An unfinished manifest.
    let manifest = out.join("manifest.json");
    let text = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(&manifest, text.replace("\"finished\": true", "\"finished\": false")).unwrap();
    let e = err(&out);
    assert!(e.contains("not finished") && e.contains("bimanus run"), "{e}");
    std::fs::write(&manifest, &text).unwrap();
    // A damaged object.
    let file = out.join("grasps/object=box/part-0.parquet");
    let mut bytes = std::fs::read(&file).unwrap();
    bytes[10] ^= 1;
    std::fs::write(&file, bytes).unwrap();
    let e = err(&out);
    assert!(e.contains("damaged") && e.contains("rerun the job"), "{e}");
    assert!(
        !out.join("_compaction.json").exists(),
        "a refused compaction wrote the index"
    );
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn merge_compact_compacts_a_finished_dataset() {
    let work = common::temp_dir("compaction", "merge");
    let out = dataset(&work, "d", &["box"]);
    let o = bimanus(&["merge", out.to_str().unwrap(), "--compact", "--target-size-mb", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("compacted 1 objects"));
    for table in TABLES {
        assert_eq!(walkdir_count(&out.join(table)), 1, "{table}");
    }
    assert!(bimanus::stats::dataset_stats(&out).unwrap().complete);
    let _ = std::fs::remove_dir_all(&work);
}

#[test]
fn a_run_waits_while_a_compaction_holds_its_lease() {
    let work = common::temp_dir("compaction", "wait");
    let out = dataset(&work, "d", &["box"]);
    let ds = Dataset::create(&out).unwrap();
    let exclusive = ds.lease_exclusive(true).unwrap();
    match ds.lease_object("cylinder").unwrap() {
        Ok(_) => panic!("an object lease was granted during a compaction"),
        Err(held) => assert!(held.path.ends_with("compact.lease"), "{held}"),
    }
    assert!(!ds.lease_file("cylinder").exists(), "the refused object lease was kept");
    drop(exclusive);
    assert!(ds.lease_object("cylinder").unwrap().is_ok());
    let _ = std::fs::remove_dir_all(&work);
}
