//! Helpers shared by the integration tests: the bundled RH8D pair, temp dirs and Parquet
//! dataset comparison.
#![allow(dead_code)]

use arrow::array::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The bundled RH8D pair and its directory, shared with the unit tests and the benches.
#[allow(unused_imports)]
pub use bimanus::test_support::{rh8d, rh8d_dir};

/// The crate root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// True when the CI environment variable is set (to anything but empty, `0` or `false`).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

/// The shared test data `../shared`, or `None` (the test skips, saying so) when it is absent.
/// Under CI, where the data must be present, its absence fails the test instead.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    let dir = root().join("../shared");
    if dir.is_dir() {
        return Some(dir);
    }
    assert!(!in_ci(), "{test}: ../shared ({}) is missing under CI", dir.display());
    eprintln!(
        "{test}: skipped, ../shared ({}) not found; nothing was checked",
        dir.display()
    );
    None
}

/// A fresh, empty temp dir for one test case.
pub fn temp_dir(suite: &str, case: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bimanus-{suite}-{}-{case}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Reads a whole Parquet file; the error says why it cannot be read.
pub fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| e.to_string())?
        .build()
        .map_err(|e| e.to_string())?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| e.to_string())
}

/// Every Parquet file under `dir`, by path relative to it, read back as record batches.
pub fn tables(dir: &Path) -> BTreeMap<PathBuf, Vec<RecordBatch>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<RecordBatch>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(base, &p, out);
            } else if p.extension().is_some_and(|e| e == "parquet") {
                let batches = read_parquet(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                out.insert(p.strip_prefix(base).unwrap().to_path_buf(), batches);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Names of the completion markers of a dataset, sorted.
pub fn marker_names(dir: &Path) -> Vec<String> {
    let mut ids: Vec<String> = std::fs::read_dir(dir.join("_complete"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    ids.sort();
    ids
}

/// Asserts two datasets hold the same Parquet files with equal schemas and columns, and the
/// same completed objects.
pub fn assert_same_tables(case: &str, a: &Path, b: &Path) {
    let (ta, tb) = (tables(a), tables(b));
    assert!(!ta.is_empty(), "{case}: no Parquet files in {}", a.display());
    assert_eq!(
        ta.keys().collect::<Vec<_>>(),
        tb.keys().collect::<Vec<_>>(),
        "{case}: different Parquet files"
    );
    for (path, batches) in &ta {
        let other = &tb[path];
        assert_eq!(
            batches.len(),
            other.len(),
            "{case}: {} has a different number of batches",
            path.display()
        );
        for (k, (x, y)) in batches.iter().zip(other).enumerate() {
            assert_eq!(
                x.schema(),
                y.schema(),
                "{case}: {} batch {k}: schemas differ",
                path.display()
            );
            for (c, field) in x.schema().fields().iter().enumerate() {
                assert_eq!(
                    x.column(c).as_ref(),
                    y.column(c).as_ref(),
                    "{case}: {} batch {k}: column `{}` differs",
                    path.display(),
                    field.name()
                );
            }
        }
    }
    assert_eq!(marker_names(a), marker_names(b), "{case}: different completed objects");
}

/// Copies the named bundled objects (`assets/objects/<name>.obj`) into `dir`, created if needed.
pub fn copy_bundled_objects(dir: &Path, names: &[&str]) {
    std::fs::create_dir_all(dir).unwrap();
    for name in names {
        std::fs::copy(
            root().join(format!("assets/objects/{name}.obj")),
            dir.join(format!("{name}.obj")),
        )
        .unwrap();
    }
}

/// Runs the job quietly on 2 threads with the bundled RH8D hands and the given schedule text.
pub fn run_quiet(objects: &Path, schedule_text: &str, out: &Path, seed: u64) -> bimanus::job::RunSummary {
    let schedule = out.with_extension("schedule.toml");
    std::fs::write(&schedule, schedule_text).unwrap();
    bimanus::job::run(&bimanus::job::RunOptions {
        objects: vec![objects.to_path_buf()],
        hands_dir: rh8d_dir(),
        profile: None,
        schedule_path: Some(schedule),
        schedule_text: None,
        out: out.to_path_buf(),
        seed,
        jobs: Some(2),
        shard: None,
        progress: bimanus::job::Progress::Quiet,
        lease_timeout: bimanus::dataset::DEFAULT_LEASE_TIMEOUT,
    })
    .unwrap()
}

/// `bimanus run` on `objects` with the bundled RH8D hands, `schedule`, `out` and `seed`, on one
/// thread, with the job schedulers' shard variables removed.
pub fn run_command(objects: &Path, schedule: &Path, out: &Path, seed: u64) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_bimanus"));
    c.arg("run")
        .arg("--objects")
        .arg(objects)
        .arg("--hands")
        .arg(rh8d_dir())
        .arg("--schedule")
        .arg(schedule)
        .arg("--out")
        .arg(out)
        .args(["--seed", &seed.to_string(), "--jobs", "1"])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("SLURM_ARRAY_TASK_COUNT")
        .env_remove("JOB_COMPLETION_INDEX")
        .stdin(std::process::Stdio::null());
    c
}

/// The object ids of a list of failures (or damaged objects), in order.
pub fn ids_of(list: &[bimanus::stats::Failure]) -> Vec<&str> {
    list.iter().map(|f| f.object_id.as_str()).collect()
}

/// Waits for `child`, started at `started`, until `limit` has passed; past it, kills and
/// reaps it and returns `None`, so that a hang fails one case instead of the whole suite.
pub fn wait_or_kill(
    child: &mut std::process::Child,
    started: std::time::Instant,
    limit: std::time::Duration,
) -> Option<std::process::ExitStatus> {
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(status);
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Copies every file under `from` into `to`, except the names in `skip`.
pub fn copy_tree(from: &Path, to: &Path, skip: &[&str]) {
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let target = to.join(&name);
        if skip.contains(&name.as_str()) {
            continue;
        }
        if e.path().is_dir() {
            std::fs::create_dir_all(&target).unwrap();
            copy_tree(&e.path(), &target, skip);
        } else {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}
