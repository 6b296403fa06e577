//! `bimanus.run`: a job in-process. The job runs on a thread of its own with the GIL
//! released; this thread wakes every 100 ms to report progress and to let Python handle
//! signals, and on Ctrl-C (KeyboardInterrupt) cancels the job, waits for the objects in
//! progress to be written whole (saying so; a second Ctrl-C stops the wait, and the next run
//! waits for them instead), and raises.

use bimanus::job::{self, Progress, RunControl, RunOptions, RunSummary};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the waiting thread takes the GIL back to report and check signals.
const POLL: Duration = Duration::from_millis(100);

/// The run's thread.
type Worker = JoinHandle<bimanus::Result<RunSummary>>;

/// A cancelled run's thread left to finish its objects in the background (a second Ctrl-C):
/// the next run in this process waits for it, since both would share this process's staging
/// folder and leases.
static DETACHED: Mutex<Option<Worker>> = Mutex::new(None);

/// Runs the job and returns its summary as JSON text. `progress`, when given, is called as
/// `progress(finished, total, grasps, pairs)` on every poll.
#[pyfunction]
#[pyo3(signature = (objects, hands, out, schedule_path=None, schedule_text=None, profile=None, seed=0, jobs=None, shard=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn run(
    py: Python<'_>,
    objects: Vec<PathBuf>,
    hands: PathBuf,
    out: PathBuf,
    schedule_path: Option<PathBuf>,
    schedule_text: Option<String>,
    profile: Option<PathBuf>,
    seed: u64,
    jobs: Option<usize>,
    shard: Option<(usize, usize)>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let shard = shard
        .map(|(i, n)| bimanus::cli::run::parse_shard(&format!("{i}/{n}")))
        .transpose()
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("shard: {e:#}")))?;
    let opts = RunOptions {
        objects,
        hands_dir: hands,
        profile,
        schedule_path,
        schedule_text,
        out,
        seed,
        jobs,
        shard,
        progress: Progress::Quiet,
        lease_timeout: bimanus::dataset::DEFAULT_LEASE_TIMEOUT,
    };
    wait_for_detached(py)?;
    let control = Arc::new(RunControl::default());
    let worker = {
        let control = control.clone();
        std::thread::Builder::new()
            .name("bimanus-run".into())
            .spawn(move || job::run_with(&opts, &control))
            .map_err(|e| crate::BimanusError::new_err(format!("starting the run's thread: {e}")))?
    };
    loop {
        py.detach(|| wait_a_little(&worker));
        let counts = control.counts();
        let reported = match &progress {
            Some(callback) => callback
                .call1((counts.finished, counts.total, counts.grasps, counts.pairs))
                .map(drop),
            None => Ok(()),
        };
        if let Err(e) = reported.and_then(|()| py.check_signals()) {
            control.cancel();
            return Err(finish_cancelled(py, worker, e));
        }
        if worker.is_finished() {
            break;
        }
    }
    let summary = worker
        .join()
        .map_err(|_| crate::BimanusError::new_err("internal error: the run's thread panicked; please report it"))?
        .map_err(crate::lib_err)?;
    Ok(summary_json(&summary).to_string())
}

/// Waits, after a cancel, for the objects in progress to be written whole, saying so on
/// Python's stderr; returns `interrupted`, the error that cancelled the run. A second Ctrl-C
/// stops the wait: the run's thread then finishes those objects in the background, and the
/// next run waits for it ([`DETACHED`]).
fn finish_cancelled(py: Python<'_>, worker: Worker, interrupted: PyErr) -> PyErr {
    say(
        py,
        "bimanus: stopping; writing the objects in progress whole (Ctrl-C again to stop waiting)",
    );
    if let Err(again) = wait_for(py, &worker) {
        say(
            py,
            "bimanus: stopped waiting; the run's thread finishes the objects in progress in the background",
        );
        *DETACHED.lock().unwrap_or_else(|e| e.into_inner()) = Some(worker);
        return again;
    }
    interrupted
}

/// Returns when `worker` has ended, or with the error of a signal Python raised meanwhile.
fn wait_for(py: Python<'_>, worker: &Worker) -> PyResult<()> {
    while !worker.is_finished() {
        py.detach(|| wait_a_little(worker));
        py.check_signals()?;
    }
    Ok(())
}

/// Waits for a run left finishing in the background ([`DETACHED`]), saying so; a Ctrl-C
/// meanwhile leaves it there and raises.
fn wait_for_detached(py: Python<'_>) -> PyResult<()> {
    let Some(worker) = DETACHED.lock().unwrap_or_else(|e| e.into_inner()).take() else {
        return Ok(());
    };
    if !worker.is_finished() {
        say(
            py,
            "bimanus: waiting for the interrupted run to write its objects in progress",
        );
    }
    if let Err(e) = wait_for(py, &worker) {
        *DETACHED.lock().unwrap_or_else(|e| e.into_inner()) = Some(worker);
        return Err(e);
    }
    let _ = worker.join();
    Ok(())
}

/// Writes `line` to Python's `sys.stderr`, where a notebook shows it; a failure to write is
/// ignored (the interrupt is what the caller needs).
fn say(py: Python<'_>, line: &str) {
    let _ = py
        .import("sys")
        .and_then(|sys| sys.getattr("stderr"))
        .and_then(|stderr| stderr.call_method1("write", (format!("{line}\n"),)).map(drop));
}

/// Returns when the run has ended or [`POLL`] has passed.
fn wait_a_little(worker: &Worker) {
    let until = Instant::now() + POLL;
    while !worker.is_finished() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// What `bimanus.run` returns beside the dataset: the figures the CLI prints after a run.
fn summary_json(s: &RunSummary) -> serde_json::Value {
    serde_json::json!({
        "objects_total": s.objects_total,
        "objects_done": s.objects_done,
        "objects_skipped": s.objects_skipped,
        "done_ids": s.done_ids,
        "failures": s.failures,
        "redone_damaged": s.redone_damaged,
        "leased_elsewhere": s.leased_elsewhere,
        "grasps": s.grasps,
        "pairs": s.pairs,
        "normalised": s.normalisation.is_some(),
        "not_normalised": s.not_normalised,
        "cancelled": s.cancelled,
        "seconds": s.seconds,
        "stages": job::stage_rows(&s.stages),
    })
}
