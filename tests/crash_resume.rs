//! A run killed (SIGKILL) part-way leaves no partial file where readers look, and a rerun
//! resumes it: it skips the objects that were complete, leaves their files alone, exits 0,
//! and ends with the same tables as a run that was never interrupted.

mod common;

use common::{assert_same_tables, read_parquet, root, tables};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

const SEED: u64 = 11;
const TABLES: [&str; 5] = ["objects", "grasps", "contacts", "enclosed_points", "pairs"];
/// bowl, bowl_2, bowl_3, box, cylinder: about 1 to 2.5 s each on one thread.
const OBJECTS: usize = 5;

/// The bundled objects plus two more copies of the bowl, in `work/objects`.
fn setup(work: &Path) -> (PathBuf, PathBuf) {
    let objects = work.join("objects");
    std::fs::create_dir_all(&objects).unwrap();
    for (from, to) in [
        ("bowl", "bowl"),
        ("bowl", "bowl_2"),
        ("bowl", "bowl_3"),
        ("box", "box"),
        ("cylinder", "cylinder"),
    ] {
        std::fs::copy(
            root().join(format!("assets/objects/{from}.obj")),
            objects.join(format!("{to}.obj")),
        )
        .unwrap();
    }
    let schedule = work.join("schedule.toml");
    std::fs::write(
        &schedule,
        "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n",
    )
    .unwrap();
    (objects, schedule)
}

fn command(objects: &Path, schedule: &Path, out: &Path) -> Command {
    common::run_command(objects, schedule, out, SEED)
}

/// Ids with a `_complete/<id>.json` marker, sorted.
fn markers(out: &Path) -> Vec<String> {
    let mut ids: Vec<String> = std::fs::read_dir(out.join("_complete"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".json").map(str::to_string)
        })
        .collect();
    ids.sort();
    ids
}

/// Every file under the table directories (not `_complete`, not `.staging`), relative to `out`.
fn table_dir_files(out: &Path) -> Vec<PathBuf> {
    fn walk(base: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                out.push(p.strip_prefix(base).unwrap().to_path_buf());
            }
        }
    }
    let mut files = Vec::new();
    for t in TABLES {
        let dir = out.join(t);
        if dir.is_dir() {
            walk(out, &dir, &mut files);
        }
    }
    files.sort();
    files
}

/// `(size, mtime)` of every file of the given objects that a resumed run must not touch: the
/// markers and every table but `pairs` (which finalisation rewrites once all are complete).
fn untouchable(out: &Path, ids: &[String]) -> BTreeMap<PathBuf, (u64, SystemTime)> {
    let mut files = BTreeMap::new();
    for id in ids {
        let mut paths = vec![out.join("_complete").join(format!("{id}.json"))];
        for t in TABLES.iter().filter(|t| **t != "pairs") {
            paths.push(out.join(t).join(format!("object={id}")).join("part-0.parquet"));
        }
        for p in paths {
            let m = std::fs::metadata(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            files.insert(p, (m.len(), m.modified().unwrap()));
        }
    }
    files
}

/// `(done, already complete)` from the summary line "N objects: D done, S already complete, ...".
fn summary_counts(stderr: &str) -> (usize, usize) {
    let line = stderr
        .lines()
        .find(|l| l.contains(" done, ") && l.contains(" already complete"))
        .unwrap_or_else(|| panic!("no summary line in stderr:\n{stderr}"));
    let num_before = |word: &str| -> usize {
        let head = &line[..line.find(word).unwrap_or_else(|| panic!("no `{word}` in `{line}`"))];
        head.trim_end()
            .rsplit(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no number before `{word}` in `{line}`"))
    };
    (num_before(" done"), num_before(" already complete"))
}

#[test]
fn a_killed_run_leaves_no_partial_files_and_resumes_to_the_same_tables() {
    let work = common::temp_dir("crash-resume", "kill");
    let (objects, schedule) = setup(&work);
    let out = work.join("killed");

    // Start, wait for the first completion marker, SIGKILL.
    let mut child = command(&objects, &schedule, &out)
        .arg("--quiet")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start bimanus");
    let started = Instant::now();
    loop {
        let n = markers(&out).len();
        if n >= 1 {
            assert!(
                n < OBJECTS,
                "all {OBJECTS} objects completed before the kill: the run is too quick for this test"
            );
            child.kill().expect("SIGKILL bimanus");
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "bimanus exited ({status}) before any object completed; markers {:?}",
                markers(&out)
            );
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no object completed in 300 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = child.wait().unwrap();
    assert!(!status.success(), "the killed run reported success: {status}");
    let killed_at = started.elapsed();

    // What readers see after the crash.
    let complete = markers(&out);
    assert!(
        !complete.is_empty() && complete.len() < OBJECTS,
        "after the kill {} of {OBJECTS} objects are complete: {complete:?}",
        complete.len()
    );
    let visible = table_dir_files(&out);
    let stray: Vec<_> = visible
        .iter()
        .filter(|p| p.to_string_lossy().contains(".tmp") || p.extension().is_none_or(|e| e != "parquet"))
        .collect();
    assert!(
        stray.is_empty(),
        "temporary or stray files visible in the table dirs: {stray:?}"
    );
    for p in &visible {
        let batches = read_parquet(&out.join(p))
            .unwrap_or_else(|e| panic!("partial file visible after kill: {}: {e}", p.display()));
        assert!(!batches.is_empty(), "{}: no batches", p.display());
    }
    for id in &complete {
        for t in TABLES {
            let p = PathBuf::from(t).join(format!("object={id}")).join("part-0.parquet");
            assert!(
                visible.contains(&p),
                "{id} is marked complete but has no {}",
                p.display()
            );
        }
    }
    let staging: Vec<_> = std::fs::read_dir(out.join(".staging"))
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    eprintln!(
        "killed after {:.1} s: {} of {OBJECTS} complete ({complete:?}), {} table files visible, staging {staging:?}",
        killed_at.as_secs_f64(),
        complete.len(),
        visible.len()
    );
    // Bug: `stats` on a killed run said "complete 1, missing 0".
    let s = bimanus::stats::dataset_stats(&out).expect("stats of the killed run");
    assert!(!s.complete, "stats call a killed run complete");
    assert_eq!(
        (s.objects.complete, s.objects.missing),
        (complete.len(), OBJECTS - complete.len()),
        "stats of the killed run: {:?}",
        s.objects
    );
    assert!(
        s.incomplete.iter().any(|w| w.contains("has not finished")),
        "{:?}",
        s.incomplete
    );
    let before = untouchable(&out, &complete);

    // Resume: the same command.
    let t = Instant::now();
    let resumed = command(&objects, &schedule, &out).output().expect("rerun bimanus");
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        resumed.status.success(),
        "resumed run failed: {}\n{stderr}",
        resumed.status
    );
    let (done, skipped) = summary_counts(&stderr);
    assert_eq!(
        (done, skipped),
        (OBJECTS - complete.len(), complete.len()),
        "the resumed run did not skip exactly the complete objects {complete:?}:\n{stderr}"
    );
    for (p, was) in &before {
        let m = std::fs::metadata(p).unwrap();
        assert_eq!(
            &(m.len(), m.modified().unwrap()),
            was,
            "the resumed run rewrote {}",
            p.display()
        );
    }
    eprintln!("resume took {:.1} s", t.elapsed().as_secs_f64());

    // Against a run never interrupted.
    let t = Instant::now();
    let reference = work.join("uninterrupted");
    let r = command(&objects, &schedule, &reference)
        .arg("--quiet")
        .output()
        .expect("run bimanus");
    assert!(
        r.status.success(),
        "uninterrupted run failed: {}\n{}",
        r.status,
        String::from_utf8_lossy(&r.stderr)
    );
    eprintln!("uninterrupted run took {:.1} s", t.elapsed().as_secs_f64());
    assert_eq!(markers(&reference).len(), OBJECTS);
    let grasp_rows: usize = tables(&reference)
        .iter()
        .filter(|(p, _)| p.starts_with("grasps"))
        .flat_map(|(_, b)| b.iter().map(|b| b.num_rows()))
        .sum();
    assert!(grasp_rows > 0, "no grasps at all: the comparison would be vacuous");
    assert_same_tables("killed + resumed vs uninterrupted", &out, &reference);
    let _ = std::fs::remove_dir_all(&work);
}
