//! A batch run: find the objects, keep this shard's share, check the dataset's settings,
//! skip finished objects and redo damaged ones, run each object through the pipeline on a
//! rayon pool under its lease, write its tables atomically, normalise, and write the manifest.
//! `control` lets an in-process caller (the Python package) follow and cancel a run.

mod control;

pub use control::{Counts, RunControl};

use crate::config::RunConfig;
pub use crate::dataset::shard_of;
use crate::dataset::{
    file_sha256, Dataset, Failure, HandRecord, HandsFingerprint, HandsRecord, Held, Manifest, Marker, Normalisation,
    RunPlan, Settings, Shard, StageRow,
};
use crate::error::{Error, Result};
use crate::hand::HandPair;
use crate::object::load::{load_object_with, OBJECT_EXTENSIONS};
use crate::output::tables;
use crate::pipeline::resources::StageStats;
use crate::pipeline::run_object;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What a run needs.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// A directory of objects, a list file (one path per line), or object files.
    pub objects: Vec<PathBuf>,
    pub hands_dir: PathBuf,
    /// Defaults to `<hands_dir>/profile.toml`.
    pub profile: Option<PathBuf>,
    pub schedule_path: Option<PathBuf>,
    /// The schedule's TOML itself (the Python package's dict schedules), read instead of
    /// `schedule_path`'s file; `schedule_path` then only names it in messages.
    pub schedule_text: Option<String>,
    pub out: PathBuf,
    pub seed: u64,
    pub jobs: Option<usize>,
    /// `(index, count)`, index from 0.
    pub shard: Option<(usize, usize)>,
    pub progress: Progress,
    /// A lease not refreshed for this long is taken over.
    pub lease_timeout: std::time::Duration,
}

/// How a run reports progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    Quiet,
    Lines,
    Bar,
}

/// What a run did.
#[derive(Debug, Default)]
pub struct RunSummary {
    pub objects_total: usize,
    /// Complete before this run, or finished by another process while it ran.
    pub objects_skipped: usize,
    pub objects_done: usize,
    pub done_ids: Vec<String>,
    pub failures: Vec<(String, String)>,
    /// Objects whose marker or files were damaged, or whose input files changed since they
    /// were done, redone by this run.
    pub redone_damaged: Vec<String>,
    /// Objects left undone because another run holds their lease and its heartbeat has
    /// stopped: `(id, the lease, its holder and how to release it)`.
    pub leased_elsewhere: Vec<(String, String)>,
    pub grasps: usize,
    pub pairs: usize,
    pub stages: StageStats,
    /// Set when nothing listed is pending (every object complete or failed) and the pairs of
    /// the complete objects were normalised.
    pub normalisation: Option<Normalisation>,
    /// Why a due normalisation did not happen (the disk filled while writing it).
    pub not_normalised: Option<String>,
    /// The run was cancelled through its [`RunControl`]: the objects not started are left
    /// undone and nothing was normalised.
    pub cancelled: bool,
    pub seconds: f64,
}

/// The objects named by `inputs`: directories are scanned (non-recursively) for object files,
/// `.txt`/`.list` files hold one path per line (relative to the list), others are objects.
/// An object that exists but is not a regular file is an error (a FIFO would block the run);
/// a listed file that does not exist is left for its object to fail.
/// An empty list file is an error, as an empty directory is.
/// So is an object path that is not UTF-8.
pub fn discover_objects(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for input in inputs {
        if input.is_dir() {
            let mut found: Vec<PathBuf> = std::fs::read_dir(input)
                .map_err(|e| Error::io(input, e))?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file() && has_object_extension(p))
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(Error::Object {
                    object: input.display().to_string(),
                    message: format!("directory holds no object files ({})", OBJECT_EXTENSIONS.join(", ")),
                });
            }
            out.extend(found);
        } else if matches!(input.extension().and_then(|e| e.to_str()), Some("txt" | "list")) {
            let text = crate::error::read_text_bounded(input, "the object list", crate::error::MAX_TEXT_BYTES)?;
            let base = input.parent().unwrap_or(Path::new("."));
            let listed = out.len();
            for line in text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
            {
                let path = base.join(line);
                if path.exists() {
                    crate::error::require_regular_file(&path, "the listed object")?;
                }
                out.push(path);
            }
            if out.len() == listed {
                return Err(Error::Input {
                    path: input.clone(),
                    message: "the object list names no objects (only blank lines and # comments); list one object path per line".into(),
                });
            }
        } else if input.exists() {
            crate::error::require_regular_file(input, "the object")?;
            out.push(input.clone());
        } else {
            return Err(Error::mesh(input, "object file does not exist"));
        }
    }
    for path in &out {
        crate::inputs::require_utf8_path(path, "the object")?;
    }
    Ok(out)
}

fn has_object_extension(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| OBJECT_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The object id of a file: its stem.
pub fn object_id(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// What a run works from: the loaded inputs, the settings they amount to, and its objects.
struct Plan {
    schedule: Arc<RunConfig>,
    schedule_path: PathBuf,
    schedule_text: String,
    profile: PathBuf,
    hands: Arc<HandPair>,
    settings: Settings,
    /// This run's objects (after sharding), by path.
    objects: Vec<PathBuf>,
    /// The whole object list (before sharding) and the shard count, recorded in the dataset.
    run_plan: RunPlan,
}

/// The fingerprint of a hand pair's files: profile, URDFs and the meshes the URDFs name.
pub fn hands_fingerprint(name: &str, profile: &Path, right_urdf: &Path, left_urdf: &Path) -> HandsFingerprint {
    let urdf_mesh_files = crate::object::urdf_object::urdf_mesh_files;
    let meshes: Vec<PathBuf> = urdf_mesh_files(right_urdf)
        .into_iter()
        .chain(urdf_mesh_files(left_urdf))
        .collect();
    HandsFingerprint::of(name, profile, [right_urdf, left_urdf], &meshes)
}

/// Loads the schedule, hands and object list, and keeps this shard's objects.
fn plan(opts: &RunOptions) -> Result<Plan> {
    let schedule_text = match (&opts.schedule_text, &opts.schedule_path) {
        (Some(text), _) => text.clone(),
        (None, Some(p)) => crate::error::read_text_bounded(p, "the schedule", crate::error::MAX_TEXT_BYTES)?,
        (None, None) => String::new(),
    };
    let schedule_path = opts.schedule_path.clone().unwrap_or_else(|| {
        PathBuf::from(if opts.schedule_text.is_some() {
            "<inline schedule>"
        } else {
            "<defaults>"
        })
    });
    let schedule = Arc::new(RunConfig::from_toml(&schedule_text, &schedule_path)?);
    let profile = opts
        .profile
        .clone()
        .unwrap_or_else(|| opts.hands_dir.join("profile.toml"));
    crate::inputs::require_utf8_path(&profile, "the hand profile")?;
    crate::inputs::require_utf8_path(&opts.hands_dir, "the hands folder")?;
    let hands = Arc::new(
        HandPair::load(&opts.hands_dir, &profile, schedule.hands.allow_missing_meshes)?
            .with_surface_points(&schedule.hands, &schedule_path)?,
    );
    let (mut objects, dropped) = crate::inputs::drop_duplicates(discover_objects(&opts.objects)?);
    if dropped > 0 {
        eprintln!("warning: {dropped} duplicate listing(s) of the same object file dropped; each file is taken once");
    }
    let (input_dirs, input_files): (Vec<PathBuf>, Vec<PathBuf>) = opts
        .objects
        .iter()
        .chain(&objects)
        .cloned()
        .chain(std::iter::once(opts.hands_dir.clone()))
        .partition(|p| p.is_dir());
    crate::inputs::check_out(&opts.out, &input_dirs, &input_files)?;
    let mut seen = BTreeMap::new();
    for p in &objects {
        if let Some(other) = seen.insert(object_id(p), p.clone()) {
            return Err(Error::Object {
                object: object_id(p),
                message: format!(
                    "two inputs share this id: {} and {}; rename one",
                    other.display(),
                    p.display()
                ),
            });
        }
    }
    let run_plan = RunPlan::new(opts.shard.map_or(1, |(_, n)| n), seen.into_keys());
    if let Some((i, n)) = opts.shard {
        objects.retain(|p| shard_of(&object_id(p), n) == i);
    }
    let settings = Settings {
        format: crate::dataset::SETTINGS_FORMAT.into(),
        version: env!("CARGO_PKG_VERSION").into(),
        schema_version: tables::SCHEMA_VERSION,
        seed: opts.seed,
        schedule: serde_json::to_value(&*schedule).expect("schedules serialise"),
        hands: hands_fingerprint(
            &hands.name,
            &profile,
            &hands.right.model.urdf_path,
            &hands.left.model.urdf_path,
        ),
    };
    Ok(Plan {
        schedule,
        schedule_path,
        schedule_text,
        profile,
        hands,
        settings,
        objects,
        run_plan,
    })
}

/// Runs the job: plan, check the dataset's settings, redo damaged objects, process the
/// others under per-object leases, normalise when nothing is pending, write the manifest.
pub fn run(opts: &RunOptions) -> Result<RunSummary> {
    run_with(opts, &RunControl::default())
}

/// [`run`], followed and cancellable through `control`. A cancelled run returns its summary
/// with `cancelled` set once the objects in progress are written; the manifest then says the
/// run did not finish, as after a crash, and a later run resumes.
pub fn run_with(opts: &RunOptions, control: &RunControl) -> Result<RunSummary> {
    let started = Instant::now();
    let plan = plan(opts)?;
    let dataset = Dataset::create(&opts.out)?.with_lease_timeout(opts.lease_timeout);
    dataset.claim_settings(&plan.settings)?;
    dataset.record_plan(&plan.run_plan)?;
    let scan = dataset.scan()?;
    let todo: Vec<PathBuf> = plan
        .objects
        .iter()
        .filter(|p| {
            scan.complete
                .get(&object_id(p))
                .is_none_or(|marker| marker.changed_input(p).is_some())
        })
        .cloned()
        .collect();
    take_out_of_compaction(&dataset, &todo)?;
    let mut summary = RunSummary {
        objects_total: plan.objects.len(),
        objects_skipped: plan.objects.len() - todo.len(),
        ..Default::default()
    };
    write_manifest(&plan, opts, &dataset, &summary, false)?;
    control.set_total(todo.len());
    execute(&plan, opts, &dataset, &todo, &mut summary, control)?;
    if control.is_cancelled() {
        summary.cancelled = true;
        summary.seconds = started.elapsed().as_secs_f64();
        dataset.clear_staging();
        return Ok(summary);
    }
    let scan = dataset.scan()?;
    let pending = plan
        .objects
        .iter()
        .map(|p| object_id(p))
        .any(|id| !scan.complete.contains_key(&id) && !summary.failures.iter().any(|(f, _)| *f == id));
    let whole_list = opts.shard.is_none_or(|(_, n)| n == 1);
    if whole_list && !pending {
        let m = &plan.schedule.metrics;
        let weights = crate::metrics::Weights::new(m.alpha, m.beta, m.gamma).map_err(|e| Error::Schedule {
            path: plan.schedule_path.clone(),
            message: e.to_string(),
        })?;
        match crate::dataset::normalise(&dataset, &weights, m.dexterity_normaliser) {
            Ok(n) => summary.normalisation = Some(n),
            // A full disk fails the normalisation as it failed the objects: the dataset stays
            // valid and unnormalised, and the manifest below still records what was done.
            Err(e) if e.is_storage_full() => {
                eprintln!("not normalised: {e}");
                summary.not_normalised = Some(e.to_string());
            }
            Err(e) => return Err(e),
        }
    }
    summary.seconds = started.elapsed().as_secs_f64();
    dataset.clear_staging();
    write_manifest(&plan, opts, &dataset, &summary, true)?;
    Ok(summary)
}

/// Takes the objects of `todo` that the compacted files hold (changed or damaged since they
/// were compacted) out of them before any is redone, so no reader finds their old rows beside
/// the new ones.
fn take_out_of_compaction(dataset: &Dataset, todo: &[PathBuf]) -> Result<()> {
    let Some(index) = dataset.compaction_index()? else {
        return Ok(());
    };
    let compacted = crate::dataset::compact::compacted_objects(&index);
    let redo: Vec<String> = todo
        .iter()
        .map(|p| object_id(p))
        .filter(|id| compacted.contains(id))
        .collect();
    if redo.is_empty() {
        return Ok(());
    }
    eprintln!(
        "{} compacted object(s) to redo ({}); compacting the dataset again without them",
        redo.len(),
        redo.join(", ")
    );
    crate::dataset::compact::drop_objects(dataset, &redo)
}

/// Why object `id` (planned at `path`) must be (re)done, checked while holding its lease:
/// `Ok(None)` when it is complete with unchanged inputs (another process finished it), else
/// what is wrong with its marker or inputs (`Some("")` when it has no marker yet). A damaged
/// or outdated object's marker and then its tables are removed first, so it counts as not
/// done and no reader finds its old rows, even when the redo fails.
fn work_needed(dataset: &Dataset, id: &str, path: &Path) -> Result<Option<String>> {
    let why = match dataset.verify(id)? {
        Ok(marker) => match marker.changed_input(path) {
            None => return Ok(None),
            Some(change) => change,
        },
        Err(_) if !dataset.marker_file(id).exists() => return Ok(Some(String::new())),
        Err(damage) => format!("damaged ({damage})"),
    };
    dataset.remove_marker(id)?;
    dataset.remove_object_tables(id)?;
    Ok(Some(why))
}

/// Processes `todo` on a rayon pool, each object under its lease; then waits for the objects
/// other runs hold while their heartbeat goes on, and does those whose lease is freed or
/// stale. An object whose holder's heartbeat has stopped is left undone and listed.
fn execute(
    plan: &Plan,
    opts: &RunOptions,
    dataset: &Dataset,
    todo: &[PathBuf],
    summary: &mut RunSummary,
    control: &RunControl,
) -> Result<()> {
    let bar = (opts.progress == Progress::Bar).then(|| progress_bar(todo.len()));
    let shared = Mutex::new(std::mem::take(summary));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(clamp_jobs(opts.jobs))
        .build()
        .map_err(|e| Error::Object {
            object: "<pool>".into(),
            message: e.to_string(),
        })?;
    let held = Mutex::new(Vec::new());
    let work = |path: &PathBuf| -> Option<Held> {
        if control.is_cancelled() {
            return None;
        }
        let id = object_id(path);
        let t = Instant::now();
        let outcome = match dataset.lease_object(&id) {
            Ok(Ok(_lease)) => match work_needed(dataset, &id, path) {
                Ok(None) => Ok(None),
                Ok(Some(why)) => {
                    if !why.is_empty() {
                        eprintln!("object {id}: {why}; redoing it");
                        shared
                            .lock()
                            .expect("no panics while holding the lock")
                            .redone_damaged
                            .push(id.clone());
                    }
                    isolate_panic(|| process_object(path, plan, opts.seed, dataset)).map(Some)
                }
                Err(e) => Err(e),
            },
            Ok(Err(h)) => return Some(h),
            Err(e) => Err(e),
        };
        let mut s = shared.lock().expect("no panics while holding the lock");
        match outcome {
            Ok(None) => s.objects_skipped += 1,
            Ok(Some((grasps, pairs, stats, warnings))) => {
                for w in &warnings {
                    eprintln!("object {id}: warning: {w}");
                }
                record_done(&mut s, &id, (grasps, pairs, stats))
            }
            Err(e) => {
                eprintln!("object {}: {e}", path.display());
                s.failures.push((id.clone(), e.to_string()));
            }
        }
        control.object_finished(s.grasps, s.pairs);
        let msg = format!("{} grasps, {} pairs", s.grasps, s.pairs);
        match &bar {
            Some(b) => {
                b.set_message(msg);
                b.inc(1);
            }
            None if opts.progress == Progress::Lines => eprintln!(
                "[{}/{}] {id}: done in {:.1} s ({msg} so far)",
                s.objects_done + s.failures.len(),
                todo.len(),
                t.elapsed().as_secs_f64()
            ),
            None => {}
        }
        None
    };
    pool.install(|| {
        todo.par_iter().for_each(|path| {
            if let Some(h) = work(path) {
                held.lock()
                    .expect("no panics while holding the lock")
                    .push((path.clone(), h));
            }
        })
    });
    // Inside the pool, so the objects done after a wait use `--jobs` threads as the others do.
    pool.install(|| {
        for (path, first) in held.into_inner().expect("no panics") {
            if let Some(stopped) = wait_for_holder(dataset, &path, first, &work, control) {
                let mut s = shared.lock().expect("no panics while holding the lock");
                s.leased_elsewhere.push((object_id(&path), stopped.to_string()));
            }
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    *summary = shared.into_inner().expect("no panics");
    Ok(())
}

/// Waits while another run's heartbeat on `path`'s lease goes on (saying so every 30 s), then
/// does the object with `work` unless it was finished meanwhile or the run is cancelled. Returns the lease when its
/// holder's heartbeat has stopped but it is not yet stale: the object is left undone.
fn wait_for_holder(
    dataset: &Dataset,
    path: &Path,
    mut held: Held,
    work: &dyn Fn(&PathBuf) -> Option<Held>,
    control: &RunControl,
) -> Option<Held> {
    let id = object_id(path);
    let mut said = None::<Instant>;
    loop {
        if control.is_cancelled() {
            return None;
        }
        if !held.is_live() {
            return Some(held);
        }
        if said.is_none_or(|t| t.elapsed() >= crate::dataset::WAIT_REPORT_EVERY) {
            eprintln!("object {id}: waiting for another run: lease {held}");
            said = Some(Instant::now());
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        match dataset.lease_holder(&id) {
            Some(h) => held = h,
            None => match work(&path.to_path_buf()) {
                Some(h) => held = h,
                None => return None,
            },
        }
    }
}

fn progress_bar(len: usize) -> indicatif::ProgressBar {
    let b = indicatif::ProgressBar::new(len as u64);
    b.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} objects, {msg} ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    b
}

fn record_done(s: &mut RunSummary, id: &str, (grasps, pairs, stats): (usize, usize, StageStats)) {
    s.objects_done += 1;
    s.grasps += grasps;
    s.pairs += pairs;
    for (k, f) in &stats.stages {
        s.stages.record(
            k,
            f.order,
            (f.entities_in as usize, f.entities_out as usize),
            (f.seconds, f.cpu_seconds),
        );
    }
    for (k, v) in &stats.rejected {
        *s.stages.rejected.entry(*k).or_default() += v;
    }
    s.done_ids.push(id.to_string());
}

/// Writes the run's manifest: its settings and plan, and the markers of its complete objects
/// (every complete object when unsharded), so earlier runs' provenance is kept.
fn write_manifest(
    plan: &Plan,
    opts: &RunOptions,
    dataset: &Dataset,
    summary: &RunSummary,
    finished: bool,
) -> Result<()> {
    let scan = if finished { dataset.scan()? } else { Default::default() };
    let planned: Vec<String> = plan.objects.iter().map(|p| object_id(p)).collect();
    let objects = scan
        .complete
        .into_iter()
        .filter(|(id, _)| opts.shard.is_none() || planned.contains(id))
        .collect();
    let shard = opts.shard.map(|(index, count)| Shard { index, count });
    let manifest = Manifest {
        tool: "bimanus".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        schema_version: tables::SCHEMA_VERSION,
        finished,
        written_by: dataset.owner().clone(),
        seed: opts.seed,
        shard,
        schedule_path: plan.schedule_path.display().to_string(),
        schedule_text: plan.schedule_text.clone(),
        schedule: plan.settings.schedule.clone(),
        hands: HandsRecord {
            name: plan.hands.name.clone(),
            profile: plan.profile.display().to_string(),
            profile_sha256: plan.settings.hands.profile_sha256.clone(),
            right: hand_record(&plan.hands.right),
            left: hand_record(&plan.hands.left),
        },
        settings: plan.settings.clone(),
        planned,
        objects,
        failures: summary
            .failures
            .iter()
            .map(|(id, e)| Failure {
                object_id: id.clone(),
                error: e.clone(),
            })
            .collect(),
        leased_elsewhere: summary.leased_elsewhere.iter().map(|(id, _)| id.clone()).collect(),
        stages: stage_rows(&summary.stages),
        rejected: summary.stages.rejected.clone(),
        normalisation: summary.normalisation.clone(),
        seconds: summary.seconds,
    };
    let text = serde_json::to_vec_pretty(&manifest).expect("manifests serialise");
    let path = opts.out.join(Manifest::file_name(shard));
    dataset.write_atomic(&path, &text, "the run manifest").map(drop)
}

fn hand_record(hand: &crate::hand::Hand) -> HandRecord {
    HandRecord {
        urdf: hand.model.urdf_path.display().to_string(),
        urdf_sha256: file_sha256(&hand.model.urdf_path),
        joint_order: hand.actuated_joint_names(),
        skipped_meshes: hand.skipped_meshes_json(),
    }
}

/// Per-stage figures as rows, in pipeline order.
pub fn stage_rows(stats: &StageStats) -> Vec<StageRow> {
    let mut rows: Vec<_> = stats.stages.iter().collect();
    rows.sort_by_key(|(_, f)| f.order);
    rows.into_iter()
        .map(|(name, f)| StageRow {
            stage: name.to_string(),
            entities_in: f.entities_in,
            entities_out: f.entities_out,
            seconds: f.seconds,
            cpu_seconds: f.cpu_seconds.is_finite().then_some(f.cpu_seconds),
            per_second: if f.seconds > 0.0 {
                f.entities_in as f64 / f.seconds
            } else {
                0.0
            },
        })
        .collect()
}

/// The most worker threads a run starts: more than the machine's cores only adds contention
/// (and `--jobs 1000000` would try to start a million threads).
pub fn clamp_jobs(requested: Option<usize>) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match requested {
        Some(n) if n > cores => {
            eprintln!("warning: --jobs {n} exceeds the {cores} cores here; using {cores}");
            cores
        }
        Some(n) => n,
        None => 0,
    }
}

/// Runs one object's work so that a panic inside it becomes that object's error, not the
/// end of the batch.
pub fn isolate_panic<T>(work: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).unwrap_or_else(|payload| {
        let what = crate::error::panic_message(payload.as_ref());
        Err(Error::Internal(format!(
            "internal error (panic): {what}; please report it"
        )))
    })
}

type ObjectOutcome = (usize, usize, StageStats, Vec<String>);

fn process_object(path: &Path, plan: &Plan, seed: u64, dataset: &Dataset) -> Result<ObjectOutcome> {
    let loaded = load_object_with(path, plan.schedule.object.sample_geometry)?;
    let id = loaded.id.clone();
    let result = run_object(loaded, plan.hands.clone(), plan.schedule.clone(), seed)?;
    let source = path.display().to_string();
    let hands = &plan.hands;
    let phases = crate::physics::setup::phase_names(&plan.schedule.shake_test.physics);
    let batches = [
        ("objects", tables::objects_table(&result, &source)),
        ("grasps", tables::grasps_table(&result, hands)),
        ("contacts", tables::contacts_table(&result, hands)),
        ("enclosed_points", tables::enclosed_points_table(&result)),
        ("pairs", tables::pairs_table(&result, &phases)),
    ];
    let marker = Marker {
        format: crate::dataset::MARKER_FORMAT.into(),
        object_id: id,
        source,
        source_sha256: file_sha256(path),
        inputs: Marker::fingerprint_inputs(&crate::object::urdf_object::urdf_mesh_files(path)),
        settings_sha256: plan.settings.sha256(),
        written_by: dataset.owner().clone(),
        grasps: result.grasps.len(),
        pairs: result.pairs.len(),
        shake_passed: result
            .pairs
            .iter()
            .filter(|p| p.shake.as_ref().is_some_and(|s| s.passed))
            .count(),
        enclosed_points: result.grasps.iter().map(|g| g.enclosed_points.len()).sum(),
        stages: stage_rows(&result.stats),
        rejections: result
            .stats
            .rejections
            .iter()
            .map(|(k, n)| crate::dataset::RejectionRow {
                side: k.side.into(),
                stage: k.reason.stage().into(),
                reason: k.reason,
                link: k.link.clone(),
                count: *n,
            })
            .collect(),
        rejected: result.stats.rejected.clone(),
        files: BTreeMap::new(),
    };
    dataset.write_object(&batches, marker)?;
    let mut warnings = result.object.warnings.clone();
    if result.pairs.is_empty() {
        let by_reason: BTreeMap<&str, u64> = result.stats.rejected.iter().map(|(r, n)| (r.as_str(), *n)).collect();
        warnings.push(format!("0 pairs; rejections by reason: {by_reason:?}"));
    }
    Ok((result.grasps.len(), result.pairs.len(), result.stats, warnings))
}

/// What `merge` found in a dataset written by one or many runs.
#[derive(Debug, Default, serde::Serialize)]
pub struct MergeSummary {
    /// Objects some manifest lists (planned, run or failed), or that have a marker.
    pub objects_listed: usize,
    pub objects_complete: usize,
    /// Listed but neither complete nor failed: a shard that has not finished.
    pub missing: Vec<String>,
    /// Missing objects whose lease another run holds: `(id, the lease and its holder)`.
    pub leased: Vec<(String, String)>,
    pub failed: Vec<String>,
    /// Objects whose marker or files are damaged, with what is wrong; rerun their shard.
    pub damaged: Vec<(String, String)>,
    /// Shards of the recorded plans that never ran (no manifest), with their missing objects.
    pub shards_never_run: Vec<(Shard, Vec<String>)>,
    /// Complete objects whose input files changed since they were done, with what changed.
    pub changed: Vec<(String, String)>,
    pub normalisation: Option<Normalisation>,
}

/// Refuses manifests whose settings (seed, schedule with its metric weights, hands, version)
/// differ from the dataset's, naming each difference.
fn check_manifest_settings(settings: &Settings, manifests: &[(PathBuf, Manifest)]) -> Result<()> {
    for (path, m) in manifests {
        let differences = settings.differences(&m.settings);
        if !differences.is_empty() {
            return Err(Error::Output {
                path: path.clone(),
                message: format!(
                    "this shard was run with other settings than the dataset, so its objects cannot be merged: {}",
                    differences.join("; ")
                ),
            });
        }
    }
    Ok(())
}

/// Joins the shards of a dataset: checks that they share the dataset's settings, verifies
/// every object, reports missing, failed and damaged objects and, when none is missing or
/// damaged, normalises the metrics over the complete objects.
pub fn merge(root: &Path, lease_timeout: std::time::Duration) -> Result<MergeSummary> {
    Dataset::open(root)?;
    let dataset = Dataset::create(root)?.with_lease_timeout(lease_timeout);
    let manifests = crate::dataset::read_manifests(root)?;
    let Some(settings) = dataset.settings()?.filter(|_| !manifests.is_empty()) else {
        return Err(Error::Output {
            path: root.to_path_buf(),
            message: "no manifest*.json or _settings.json here: is this a bimanus dataset directory?".into(),
        });
    };
    check_manifest_settings(&settings, &manifests)?;
    let plan = dataset.plan()?;
    plan.check_one_shard_count()?;
    let scan = dataset.scan()?;
    let mut listed: BTreeSet<String> = plan.objects.keys().cloned().collect();
    let mut failed = BTreeSet::new();
    for (_, m) in &manifests {
        listed.extend(m.planned.iter().chain(m.objects.keys()).cloned());
        for f in &m.failures {
            failed.insert(f.object_id.clone());
        }
    }
    listed.extend(
        failed
            .iter()
            .chain(scan.complete.keys())
            .chain(scan.damaged.keys())
            .cloned(),
    );
    failed.retain(|id| !scan.complete.contains_key(id) && !scan.damaged.contains_key(id));
    let (changed, _) = dataset.changed_inputs(&scan.complete);
    let missing: Vec<String> = listed
        .iter()
        .filter(|id| !scan.complete.contains_key(*id) && !failed.contains(*id) && !scan.damaged.contains_key(*id))
        .cloned()
        .collect();
    let leased = missing
        .iter()
        .filter_map(|id| dataset.lease_holder(id).map(|h| (id.clone(), h.to_string())))
        .collect();
    let mut summary = MergeSummary {
        changed: changed.into_iter().collect(),
        shards_never_run: plan.shards_never_run(&missing, &manifests),
        objects_listed: listed.len(),
        objects_complete: scan.complete.len(),
        missing,
        leased,
        failed: failed.into_iter().collect(),
        damaged: scan.damaged.into_iter().collect(),
        normalisation: None,
    };
    let nothing_pending = summary.missing.is_empty() && summary.shards_never_run.is_empty();
    if nothing_pending && summary.damaged.is_empty() && summary.changed.is_empty() {
        let weights = settings.weights().ok_or_else(|| Error::Output {
            path: root.to_path_buf(),
            message: "the dataset's settings hold no valid metric weights".into(),
        })?;
        let dexterity = settings.dexterity_normaliser().ok_or_else(|| Error::Output {
            path: root.to_path_buf(),
            message: "the dataset's settings hold an unknown `metrics.dexterity_normaliser`".into(),
        })?;
        summary.normalisation = Some(crate::dataset::normalise(&dataset, &weights, dexterity)?);
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 12: one object's panic took down the whole batch, losing the others' work.
    #[test]
    fn panic_in_one_object_is_recorded_as_its_failure() {
        let err = isolate_panic::<()>(|| panic!("boom in stage 6"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("boom in stage 6") && err.contains("panic"), "{err}");
        let formatted = isolate_panic::<()>(|| panic!("value {}", 7)).unwrap_err().to_string();
        assert!(formatted.contains("value 7"), "{formatted}");
        assert_eq!(isolate_panic(|| Ok(3)).unwrap(), 3);
    }

    /// Issue 12: `--jobs` with a huge count hung starting threads.
    #[test]
    fn huge_jobs_count_is_clamped_to_the_cores() {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert_eq!(clamp_jobs(Some(usize::MAX)), cores);
        assert_eq!(clamp_jobs(Some(1)), 1);
        assert_eq!(clamp_jobs(None), 0);
    }
}
