//! A dataset that nothing can silently corrupt: failed objects, resumes and concurrent runs
//! with other settings, damaged files, shards with other weights, and write errors, each
//! through the `bimanus` command line as a user meets them.

mod common;

use bimanus::stats::dataset_stats;
use common::{assert_same_tables, copy_bundled_objects, ids_of, root};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Asserts `o` exited 1 with `needle` in its stderr.
fn assert_refused(case: &str, o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(1), "{case}: not refused: {}", stderr(o));
    assert!(stderr(o).contains(needle), "{case}: no `{needle}` in: {}", stderr(o));
}

const SCHEDULE: &str = "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n";

/// `bimanus run` on `objects` into `out` with `seed` and the small schedule; extra args last.
fn run_cmd(objects: &Path, out: &Path, seed: u64, extra: &[&str]) -> Command {
    let schedule = out.with_extension("schedule.toml");
    if !schedule.exists() {
        std::fs::write(&schedule, SCHEDULE).unwrap();
    }
    let mut c = common::run_command(objects, &schedule, out, seed);
    c.arg("--quiet").args(extra);
    c
}

fn run(case: &str, objects: &Path, out: &Path, seed: u64, extra: &[&str]) -> Output {
    let o = run_cmd(objects, out, seed, extra).output().expect("start bimanus");
    eprintln!(
        "{case}: exit {:?}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn objects(work: &Path, names: &[&str]) -> PathBuf {
    let dir = work.join("objects");
    copy_bundled_objects(&dir, names);
    dir
}

/// Bug: one failed object left every `score` NaN until a manual `merge`; fixing the object
/// and rerunning must renormalise over all of them.
#[test]
fn a_failed_object_does_not_block_normalisation_and_a_retry_renormalises() {
    let work = common::temp_dir("integrity", "failed");
    let objects = objects(&work, &["box", "cylinder"]);
    std::fs::write(objects.join("broken.obj"), "not a mesh\n").unwrap();
    let out = work.join("out");
    let first = run("with a broken object", &objects, &out, 3, &[]);
    assert_eq!(first.status.code(), Some(2), "a failed object gives exit 2");
    let s = dataset_stats(&out).unwrap();
    assert!(
        s.normalised,
        "not normalised over the complete objects: {:?}",
        s.incomplete
    );
    assert_eq!(
        s.metrics.score.map(|x| x.count),
        Some(s.pairs),
        "every pair has a score"
    );
    assert!(s.pairs > 0, "no pairs: the check is vacuous");
    assert_eq!(s.normalised_objects, 2, "covered objects");
    std::fs::copy(root().join("assets/objects/box.obj"), objects.join("broken.obj")).unwrap();
    let second = run("after fixing it", &objects, &out, 3, &[]);
    assert!(second.status.success(), "{}", stderr(&second));
    let s = dataset_stats(&out).unwrap();
    assert!(s.complete, "not complete after the retry: {:?}", s.incomplete);
    assert_eq!(s.normalised_objects, 3, "the retry did not renormalise over 3 objects");
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: resuming into an existing `--out` with another seed or schedule mixed the data and
/// rewrote the manifest to claim the new settings for all.
#[test]
fn resume_with_another_seed_or_schedule_is_refused_naming_the_difference() {
    let work = common::temp_dir("integrity", "resume-settings");
    let objects = objects(&work, &["box"]);
    let out = work.join("out");
    assert!(run("first", &objects, &out, 3, &[]).status.success());
    let manifest_before = std::fs::read(out.join("manifest.json")).unwrap();
    let other_seed = run("seed 4", &objects, &out, 4, &[]);
    assert_refused(
        "other seed accepted",
        &other_seed,
        "seed: 3 in the dataset, 4 in this run",
    );
    std::fs::write(
        out.with_extension("schedule.toml"),
        "[sample_points]\npoints_per_side = 9\n",
    )
    .unwrap();
    let other_schedule = run("schedule 9", &objects, &out, 3, &[]);
    assert_refused(
        "other schedule accepted",
        &other_schedule,
        "schedule.sample_points.points_per_side: 8 in the dataset, 9 in this run",
    );
    assert_eq!(
        std::fs::read(out.join("manifest.json")).unwrap(),
        manifest_before,
        "manifest rewritten"
    );
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: two runs with different seeds into one `--out` gave a mix of both.
#[test]
fn concurrent_runs_share_objects_by_lease_and_other_seeds_are_refused() {
    let work = common::temp_dir("integrity", "concurrent");
    let objects = objects(&work, &["box", "cylinder", "bowl"]);
    let out = work.join("out");
    let spawn = |seed: u64, host: &str| {
        run_cmd(&objects, &out, seed, &[])
            .env("BIMANUS_HOSTNAME", host)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(3, "node-a"), spawn(3, "node-b"));
    let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
    assert!(
        a.status.success() && b.status.success(),
        "a: {}\nb: {}",
        stderr(&a),
        stderr(&b)
    );
    let s = dataset_stats(&out).unwrap();
    assert!(s.complete, "two runs with the same settings: {:?}", s.incomplete);
    let reference = work.join("reference");
    assert!(run("reference", &objects, &reference, 3, &[]).status.success());
    assert_same_tables("two concurrent runs vs one", &out, &reference);
    // Two first runs with other seeds into a fresh directory: one claims it, one is refused.
    let fresh = work.join("fresh");
    let spawn_into = |seed: u64| {
        run_cmd(&objects, &fresh, seed, &[])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (c, d) = (spawn_into(5), spawn_into(6));
    let outcomes = [(5, c.wait_with_output().unwrap()), (6, d.wait_with_output().unwrap())];
    let refused: Vec<_> = outcomes.iter().filter(|(_, o)| o.status.code() == Some(1)).collect();
    let ok: Vec<_> = outcomes.iter().filter(|(_, o)| o.status.success()).collect();
    assert!(
        refused.len() == 1 && ok.len() == 1,
        "seeds 5 and 6 at once: {outcomes:?}"
    );
    let (winner, (loser, refusal)) = (ok[0].0, (refused[0].0, &refused[0].1));
    let expected = format!("seed: {winner} in the dataset, {loser} in this run");
    assert!(stderr(refusal).contains(&expected), "{}", stderr(refusal));
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: with a pairs file deleted and its marker kept, `stats` claimed the old count, `report`
/// showed another, and resume never regenerated the file.
#[test]
fn a_deleted_pairs_file_is_reported_by_stats_and_merge_and_redone_on_resume() {
    let work = common::temp_dir("integrity", "deleted");
    let objects = objects(&work, &["box", "cylinder"]);
    let out = work.join("out");
    assert!(run("first", &objects, &out, 3, &[]).status.success());
    let reference = work.join("reference");
    assert!(run("reference", &objects, &reference, 3, &[]).status.success());
    std::fs::remove_file(out.join("pairs/object=box/part-0.parquet")).unwrap();
    let s = dataset_stats(&out).unwrap();
    assert_eq!(ids_of(&s.objects.damaged_ids), vec!["box"]);
    assert!(!s.complete, "complete with a deleted file");
    let merged = bimanus::job::merge(&out, bimanus::dataset::DEFAULT_LEASE_TIMEOUT).unwrap();
    assert!(
        merged.normalisation.is_none() && merged.damaged.len() == 1,
        "{merged:?}"
    );
    let report = bimanus::report::write_report(&out, &work.join("report"), &Default::default()).unwrap();
    assert_eq!(report.objects, 1, "the report shows the damaged object");
    let resumed = run("resume", &objects, &out, 3, &[]);
    assert!(stderr(&resumed).contains("object box: damaged"), "{}", stderr(&resumed));
    assert!(dataset_stats(&out).unwrap().complete, "not complete after the resume");
    assert_same_tables("redone vs reference", &out, &reference);
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: merge took the metric weights from the first manifest without checking the shards.
#[test]
fn merge_refuses_shards_with_other_metric_weights() {
    let work = common::temp_dir("integrity", "merge-weights");
    let objects = objects(&work, &["box", "cylinder", "bowl"]);
    let (a, b) = (work.join("a"), work.join("b"));
    assert!(run("shard 0", &objects, &a, 3, &["--shard", "0/2"]).status.success());
    std::fs::write(
        b.with_extension("schedule.toml"),
        format!("{SCHEDULE}\n[metrics]\nalpha = 0.5\nbeta = 0.25\ngamma = 0.25\n"),
    )
    .unwrap();
    assert!(run("shard 1", &objects, &b, 3, &["--shard", "1/2"]).status.success());
    common::copy_tree(&b, &a, &["_settings.json"]);
    let e = bimanus::job::merge(&a, bimanus::dataset::DEFAULT_LEASE_TIMEOUT)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("manifest-shard-1-of-2.json")
            && e.contains("schedule.metrics.alpha: 0.4 in the dataset, 0.5 in this run"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&work);
}

/// Bug: write errors (`--out` a file, a read-only directory) were reported as "cannot read
/// file", with the OS text repeated. An `--out` that is a file is now refused as bad input
/// before anything is written (issue 26, item 20).
#[test]
fn write_errors_say_what_was_being_written_without_repeating_the_os_text() {
    let work = common::temp_dir("integrity", "write-errors");
    let objects = objects(&work, &["box"]);
    let file = work.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = run("--out a file", &objects, &file, 3, &[]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("--out exists and is not a folder"),
        "refused before writing: {e}"
    );
    assert!(!e.contains("cannot read") && !e.contains("File exists"), "{e}");
    let read_only = work.join("read-only");
    std::fs::create_dir_all(&read_only).unwrap();
    let mut perms = std::fs::metadata(&read_only).unwrap().permissions();
    perms.set_readonly(true);
    std::fs::set_permissions(&read_only, perms).unwrap();
    if std::fs::write(read_only.join("probe"), "x").is_ok() {
        eprintln!("read-only case skipped: this user (root?) can write into a read-only directory");
        return;
    }
    let o = run("read-only --out", &objects, &read_only.join("out"), 3, &[]);
    let e = stderr(&o);
    assert!(
        e.contains("cannot write the dataset directory") && e.contains("read-only"),
        "{e}"
    );
    assert_eq!(e.matches("ermission denied").count(), 1, "OS text repeated: {e}");
}

/// Bug: after a resume the manifest listed only the current run's objects, so the SHA-256 of
/// objects finished before were gone.
#[test]
fn a_resumed_run_rebuilds_the_manifest_from_every_marker() {
    let work = common::temp_dir("integrity", "provenance");
    let objects = objects(&work, &["box"]);
    let out = work.join("out");
    assert!(run("first", &objects, &out, 3, &[]).status.success());
    copy_bundled_objects(&objects, &["cylinder"]);
    assert!(run("resume with one more", &objects, &out, 3, &[]).status.success());
    let (_, manifest) = bimanus::dataset::read_manifests(&out).unwrap().pop().unwrap();
    assert!(manifest.finished, "manifest not finished");
    assert_eq!(
        manifest.objects.keys().collect::<Vec<_>>(),
        vec!["box", "cylinder"],
        "manifest objects"
    );
    let box_sha = bimanus::dataset::file_sha256(&objects.join("box.obj"));
    assert_eq!(manifest.objects["box"].source_sha256, box_sha, "box's provenance lost");
    let _ = std::fs::remove_dir_all(&work);
}
