//! A batch run: find the objects, keep this shard's share, skip finished ones, run each object
//! through the pipeline on a rayon pool, write its tables atomically, and write the manifest.

use crate::error::{Error, Result};
use crate::hand::HandPair;
use crate::object::load::{load_object, OBJECT_EXTENSIONS};
use crate::output::{tables, Dataset};
use crate::pipeline::resources::StageStats;
use crate::pipeline::run_object;
use crate::schedule::Schedule;
use rayon::prelude::*;
use serde_json::json;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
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
    pub out: PathBuf,
    pub seed: u64,
    pub jobs: Option<usize>,
    /// `(index, count)`, index from 0.
    pub shard: Option<(usize, usize)>,
    pub progress: Progress,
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
    pub objects_skipped: usize,
    pub objects_done: usize,
    pub failures: Vec<(String, String)>,
    pub grasps: usize,
    pub pairs: usize,
    pub stages: StageStats,
    /// Set when every listed object is complete and the pairs were normalised.
    pub normalisation: Option<crate::output::finalise::Normalisation>,
    pub seconds: f64,
}

/// The objects named by `inputs`: directories are scanned (non-recursively) for object files,
/// `.txt`/`.list` files hold one path per line (relative to the list), others are objects.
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
            let text = std::fs::read_to_string(input).map_err(|e| Error::io(input, e))?;
            let base = input.parent().unwrap_or(Path::new("."));
            for line in text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with('#'))
            {
                out.push(base.join(line));
            }
        } else if input.exists() {
            out.push(input.clone());
        } else {
            return Err(Error::mesh(input, "object file does not exist"));
        }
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

/// Stable shard of an object id: FNV-1a of the id modulo the count.
pub fn shard_of(object_id: &str, count: usize) -> usize {
    (crate::seed::derive_seed(0, object_id, "shard", 0) % count as u64) as usize
}

/// Hex SHA-256 of a file's bytes (empty string when unreadable).
pub fn file_sha256(path: &Path) -> String {
    std::fs::read(path)
        .map(|b| Sha256::digest(&b).iter().map(|x| format!("{x:02x}")).collect())
        .unwrap_or_default()
}

/// Runs the job.
pub fn run(opts: &RunOptions) -> Result<RunSummary> {
    let started = Instant::now();
    let schedule_text = match &opts.schedule_path {
        Some(p) => std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?,
        None => String::new(),
    };
    let schedule_path = opts
        .schedule_path
        .clone()
        .unwrap_or_else(|| PathBuf::from("<defaults>"));
    let schedule = Arc::new(Schedule::from_toml(&schedule_text, &schedule_path)?);
    let profile = opts
        .profile
        .clone()
        .unwrap_or_else(|| opts.hands_dir.join("profile.toml"));
    let hands = Arc::new(HandPair::load(
        &opts.hands_dir,
        &profile,
        schedule.hands.allow_missing_meshes,
    )?);
    let mut objects = discover_objects(&opts.objects)?;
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
    let all_ids: Vec<String> = objects.iter().map(|p| object_id(p)).collect();
    if let Some((i, n)) = opts.shard {
        objects.retain(|p| shard_of(&object_id(p), n) == i);
    }
    let dataset = Dataset::create(&opts.out)?;
    let total = objects.len();
    let todo: Vec<PathBuf> = objects
        .into_iter()
        .filter(|p| !dataset.is_complete(&object_id(p)))
        .collect();
    let skipped = total - todo.len();
    let bar = (opts.progress == Progress::Bar).then(|| {
        let b = indicatif::ProgressBar::new(todo.len() as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} objects, {msg} ETA {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    });
    let shared = Mutex::new(RunSummary {
        objects_total: total,
        objects_skipped: skipped,
        ..Default::default()
    });
    let object_records = Mutex::new(BTreeMap::new());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.unwrap_or(0))
        .build()
        .map_err(|e| Error::Object {
            object: "<pool>".into(),
            message: e.to_string(),
        })?;
    pool.install(|| {
        todo.par_iter().for_each(|path| {
            let id = object_id(path);
            let t = Instant::now();
            let outcome = process_object(path, &hands, &schedule, opts.seed, &dataset);
            let mut s = shared.lock().expect("no panics while holding the lock");
            match outcome {
                Ok((grasps, pairs, stats)) => {
                    s.objects_done += 1;
                    s.grasps += grasps;
                    s.pairs += pairs;
                    for (k, f) in &stats.stages {
                        s.stages.record(k, f.order, f.entities_in as usize, f.entities_out as usize, f.seconds);
                    }
                    for (k, v) in &stats.rejected {
                        *s.stages.rejected.entry(k).or_default() += v;
                    }
                    for (k, v) in &stats.rejections {
                        *s.stages.rejections.entry(k.clone()).or_default() += v;
                    }
                    object_records.lock().expect("no panics").insert(
                        id.clone(),
                        json!({"source": path.display().to_string(), "sha256": file_sha256(path), "grasps": grasps, "pairs": pairs, "rejected": stats.rejected}),
                    );
                    let msg = format!("{} grasps, {} pairs", s.grasps, s.pairs);
                    match &bar {
                        Some(b) => {
                            b.set_message(msg);
                            b.inc(1);
                        }
                        None if opts.progress == Progress::Lines => {
                            eprintln!(
                                "[{}/{}] {id}: {grasps} grasps, {pairs} pairs in {:.1} s ({msg} so far)",
                                s.objects_done + s.failures.len(),
                                todo.len(),
                                t.elapsed().as_secs_f64()
                            )
                        }
                        None => {}
                    }
                }
                Err(e) => {
                    eprintln!("object {}: {e}", path.display());
                    s.failures.push((id, e.to_string()));
                    if let Some(b) = &bar {
                        b.inc(1);
                    }
                }
            }
        })
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let mut summary = shared.into_inner().expect("no panics");
    let all_listed_complete = opts.shard.is_none() && all_ids.iter().all(|id| dataset.is_complete(id));
    if all_listed_complete {
        let m = &schedule.metrics;
        let weights = crate::metrics::Weights::new(m.alpha, m.beta, m.gamma).map_err(|e| Error::Schedule {
            path: schedule_path.clone(),
            message: e.to_string(),
        })?;
        summary.normalisation = Some(crate::output::finalise::finalise(&dataset, &weights)?);
    }
    summary.seconds = started.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir(opts.out.join(".staging"));
    let manifest = json!({
        "tool": "bimanus",
        "version": env!("CARGO_PKG_VERSION"),
        "schema_version": tables::SCHEMA_VERSION,
        "seed": opts.seed,
        "shard": opts.shard.map(|(i, n)| json!({"index": i, "count": n})),
        "schedule_path": schedule_path.display().to_string(),
        "schedule_text": schedule_text,
        "schedule": serde_json::to_value(&*schedule).unwrap_or_default(),
        "hands": {
            "name": hands.name,
            "profile": profile.display().to_string(),
            "profile_sha256": file_sha256(&profile),
            "right": hand_json(&hands.right),
            "left": hand_json(&hands.left),
        },
        "objects": object_records.into_inner().expect("no panics"),
        "failures": summary.failures.iter().map(|(id, e)| json!({"object_id": id, "error": e})).collect::<Vec<_>>(),
        "stages": stages_json(&summary.stages),
        "rejected": summary.stages.rejected,
        "rejections": crate::pipeline::resources::rejections_json(&summary.stages.rejections),
        "normalisation": summary.normalisation,
        "seconds": summary.seconds,
    });
    let name = match opts.shard {
        Some((i, n)) => format!("manifest-shard-{i}-of-{n}.json"),
        None => "manifest.json".to_string(),
    };
    let text = serde_json::to_vec_pretty(&manifest).expect("json values serialise");
    crate::output::dataset::write_atomic(&opts.out.join(name), &text)?;
    Ok(summary)
}

fn hand_json(hand: &crate::hand::Hand) -> serde_json::Value {
    json!({
        "urdf": hand.model.urdf_path.display().to_string(),
        "urdf_sha256": file_sha256(&hand.model.urdf_path),
        "joint_order": hand.actuated_joint_names(),
        "skipped_meshes": hand.skipped_meshes_json(),
        "warnings": hand.warnings,
    })
}

/// Per-stage figures as JSON rows, in pipeline order.
pub fn stages_json(stats: &StageStats) -> Vec<serde_json::Value> {
    let mut rows: Vec<_> = stats.stages.iter().collect();
    rows.sort_by_key(|(_, f)| f.order);
    rows.into_iter()
        .map(|(name, f)| {
            json!({"stage": name, "entities_in": f.entities_in, "entities_out": f.entities_out, "seconds": f.seconds,
                   "per_second": if f.seconds > 0.0 { f.entities_in as f64 / f.seconds } else { 0.0 }})
        })
        .collect()
}

fn process_object(
    path: &Path,
    hands: &Arc<HandPair>,
    schedule: &Arc<Schedule>,
    seed: u64,
    dataset: &Dataset,
) -> Result<(usize, usize, StageStats)> {
    let loaded = load_object(path)?;
    let id = loaded.id.clone();
    let result = run_object(loaded, hands.clone(), schedule.clone(), seed)?;
    let source = path.display().to_string();
    let batches = [
        ("objects", tables::objects_table(&result, &source)),
        ("grasps", tables::grasps_table(&result, hands)),
        ("contacts", tables::contacts_table(&result, hands)),
        ("enclosed_points", tables::enclosed_points_table(&result)),
        (
            "pairs",
            tables::pairs_table(
                &result,
                &crate::physics::setup::phase_names(&schedule.shake_test.physics),
            ),
        ),
    ];
    let marker = json!({"object_id": id, "grasps": result.grasps.len(), "pairs": result.pairs.len(),
        "shake_passed": result.pairs.iter().filter(|p| p.shake.as_ref().is_some_and(|s| s.passed)).count(),
        "enclosed_points": result.grasps.iter().map(|g| g.enclosed_points.len()).sum::<usize>(), "stages": stages_json(&result.stats), "rejected": result.stats.rejected,
        "rejections": crate::pipeline::resources::rejections_json(&result.stats.rejections)});
    dataset.write_object(&id, &batches, &marker)?;
    Ok((result.grasps.len(), result.pairs.len(), result.stats))
}

/// What `merge` found in a dataset written by one or many runs.
#[derive(Debug, Default, serde::Serialize)]
pub struct MergeSummary {
    /// Objects some manifest lists (run or failed).
    pub objects_listed: usize,
    pub objects_complete: usize,
    /// Listed but neither complete nor failed: a shard that has not finished.
    pub missing: Vec<String>,
    pub failed: Vec<String>,
    pub normalisation: Option<crate::output::finalise::Normalisation>,
}

/// Reads every manifest of a dataset (`manifest.json`, `manifest-shard-*.json`) as JSON.
pub fn read_manifests(root: &Path) -> Result<Vec<serde_json::Value>> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(root).map_err(|e| Error::io(root, e))?;
    let mut paths: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.starts_with("manifest") && name.ends_with(".json")
        })
        .collect();
    paths.sort();
    for p in paths {
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        out.push(serde_json::from_str(&text).map_err(|e| Error::Output {
            path: p.clone(),
            message: format!("not a bimanus manifest: {e}"),
        })?);
    }
    Ok(out)
}

/// Joins the shards of a dataset: reports missing and failed objects and, when nothing is
/// missing, normalises the metrics over the whole dataset with the runs' metric weights.
pub fn merge(root: &Path) -> Result<MergeSummary> {
    let dataset = Dataset::create(root)?;
    let manifests = read_manifests(root)?;
    if manifests.is_empty() {
        return Err(Error::Output {
            path: root.to_path_buf(),
            message: "no manifest*.json here: is this a bimanus dataset directory?".into(),
        });
    }
    let mut listed = std::collections::BTreeSet::new();
    let mut failed = std::collections::BTreeSet::new();
    for m in &manifests {
        if let Some(objects) = m["objects"].as_object() {
            listed.extend(objects.keys().cloned());
        }
        for f in m["failures"].as_array().into_iter().flatten() {
            if let Some(id) = f["object_id"].as_str() {
                failed.insert(id.to_string());
                listed.insert(id.to_string());
            }
        }
    }
    let complete = dataset.complete_objects();
    listed.extend(complete.iter().cloned());
    let missing: Vec<String> = listed
        .iter()
        .filter(|id| !complete.contains(id) && !failed.contains(*id))
        .cloned()
        .collect();
    let mut summary = MergeSummary {
        objects_listed: listed.len(),
        objects_complete: complete.len(),
        missing,
        failed: failed.into_iter().collect(),
        normalisation: None,
    };
    if summary.missing.is_empty() {
        let metrics: crate::schedule::MetricsParams =
            serde_json::from_value(manifests[0]["schedule"]["metrics"].clone()).unwrap_or_default();
        let weights =
            crate::metrics::Weights::new(metrics.alpha, metrics.beta, metrics.gamma).map_err(|e| Error::Output {
                path: root.to_path_buf(),
                message: e.to_string(),
            })?;
        summary.normalisation = Some(crate::output::finalise::finalise(&dataset, &weights)?);
    }
    Ok(summary)
}
