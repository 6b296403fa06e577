//! A summary of a finished (or partly finished) dataset directory, with the figures the
//! reference dataset reports: objects tried / complete / without a grasp,
//! pairs per object, rejections by reason, per-metric mean / min / max, shake-test pass rate,
//! enclosed points and contact points.
//!
//! Only complete objects are read: those whose `_complete/<id>.json` marker is valid and whose
//! files have the size and SHA-256 it records (others are reported as damaged). Their tables
//! live under `<table>/object=<id>/part-0.parquet`. A column that is absent counts as empty,
//! not as an error. The object lists come from the markers and from every `manifest.json` /
//! `manifest-shard-<i>-of-<n>.json` in the root. The dataset is called complete only when a
//! finished manifest exists and nothing is missing, failed, damaged or left unnormalised.

use crate::dataset::normalise::covers_in_place;
use crate::dataset::read::Table;
use crate::dataset::{Dataset, DatasetPlan, Manifest, Marker, RejectionRow, Scan};
use crate::error::Result;
use crate::rejection::RejectionReason;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// Count, mean, min and max of a set of values; NaN (and infinite) values are ignored.
/// With no finite value, `count` is 0 and the rest `None`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Summary {
    pub count: usize,
    pub mean: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    #[serde(skip)]
    sum: f64,
}

impl Summary {
    /// The summary of `values`.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut s = Self::default();
        for v in values {
            s.push(v);
        }
        s
    }

    /// Adds one value (ignored unless finite).
    pub fn push(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        self.count += 1;
        self.sum += v;
        self.mean = Some(self.sum / self.count as f64);
        self.min = Some(self.min.map_or(v, |m| m.min(v)));
        self.max = Some(self.max.map_or(v, |m| m.max(v)));
    }

    /// Sum of the values taken.
    pub fn sum(&self) -> f64 {
        self.sum
    }
}

/// Object counts. `tried` = every object named in a manifest (planned, processed or failed)
/// plus every one with a marker; `missing` = in a manifest but neither complete, failed nor
/// damaged (an unfinished shard, or a marker removed since).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ObjectCounts {
    pub tried: usize,
    pub complete: usize,
    /// Complete objects with no bimanual pair.
    pub no_grasp: usize,
    /// Failed in a manifest and not complete since.
    pub failed: usize,
    pub missing: usize,
    /// With a marker that is invalid, or files missing or altered since it was written.
    pub damaged: usize,
    pub failed_ids: Vec<Failure>,
    pub missing_ids: Vec<String>,
    /// Damaged objects and what is wrong with each.
    pub damaged_ids: Vec<Failure>,
    /// Shards of a recorded plan that never wrote a manifest, as `i/n`, with their missing
    /// objects.
    pub shards_never_run: Vec<NeverRun>,
    /// Complete objects whose input files changed since they were done: stale, to be redone.
    pub changed: usize,
    pub changed_ids: Vec<Failure>,
    /// Complete objects whose object file is not found from the current directory, so their
    /// inputs could not be checked (not counted against completeness).
    pub inputs_unchecked: usize,
}

/// A shard that never ran and the planned objects it holds that are not done.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct NeverRun {
    pub shard: String,
    pub objects: Vec<String>,
}

pub use crate::dataset::Failure;

/// Per-metric summaries over the pairs (per grasp for `shape_complementarity_grasp`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct MetricStats {
    /// Bimanual shape complementarity E_right + E_left, per pair.
    pub shape_complementarity: Summary,
    /// Single-hand shape complementarity, per grasp.
    pub shape_complementarity_grasp: Summary,
    pub fc_residual: Summary,
    pub fc_residual_sq: Summary,
    pub sigma_min: Summary,
    pub torque_t: Summary,
    pub torque_t_sign_free: Summary,
    /// (E_right + E_left) / 2 per pair, as the published dataset reports shape complementarity.
    pub shape_complementarity_mean: Summary,
    /// The published code's "dexterity", 1 / sigma_max(G), per pair.
    pub inv_sigma_max: Summary,
    /// Combined score; `None` until the dataset has been normalised (all NaN).
    pub score: Option<Summary>,
}

/// Shake-test figures over the pairs.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ShakeStats {
    pub tested: usize,
    pub passed: usize,
    /// passed / tested; `None` when no pair was tested.
    pub pass_rate: Option<f64>,
    /// Largest object translation per tested pair (`None` when the column is absent).
    pub max_translation_m: Option<Summary>,
    /// Largest object rotation per tested pair (`None` when the column is absent).
    pub max_rotation_rad: Option<Summary>,
}

/// What `bimanus stats` reports.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DatasetStats {
    pub root: PathBuf,
    /// Manifest files read, by file name.
    pub manifests: Vec<String>,
    pub objects: ObjectCounts,
    pub pairs: usize,
    /// Pairs per complete object that has at least one pair (as the reference figure).
    pub pairs_per_object: Summary,
    pub grasps: usize,
    /// Grasps by side (`right`, `left`).
    pub grasps_per_side: BTreeMap<String, usize>,
    /// Rejections by reason, summed over the completion markers.
    pub rejected: BTreeMap<RejectionReason, u64>,
    /// Rejections by side, stage, reason and link, summed over the markers.
    pub rejections: Vec<RejectionRow>,
    /// Per side, per finger: grasps with at least one contact on that finger.
    pub grasps_touching: BTreeMap<String, BTreeMap<String, usize>>,
    /// True when the dataset is finished: a finished manifest, no object missing, failed or
    /// damaged, and the normalisation covering every complete object.
    pub complete: bool,
    /// Why the dataset is not complete (empty when it is).
    pub incomplete: Vec<String>,
    /// True when the finished normalisation record covers exactly the complete objects.
    pub normalised: bool,
    /// Objects the normalisation record covers.
    pub normalised_objects: usize,
    pub metrics: MetricStats,
    pub shake: ShakeStats,
    /// Enclosed points summed per complete object that has at least one grasp.
    pub enclosed_points_per_object: Summary,
    /// Enclosed points per grasp (`enclosed_count`).
    pub enclosed_points_per_grasp: Summary,
    /// Contact points per pair, `contacts_right + contacts_left`.
    pub contacts_per_pair: Summary,
}

/// Object counts from the manifests and the verified markers.
fn object_counts(
    manifests: &[(PathBuf, Manifest)],
    scan: &Scan,
    plan: &DatasetPlan,
    dataset: &Dataset,
) -> ObjectCounts {
    let mut listed: BTreeSet<String> = plan.objects.keys().cloned().collect();
    let mut failures: BTreeMap<String, String> = BTreeMap::new();
    for (_, m) in manifests {
        listed.extend(m.planned.iter().chain(m.objects.keys()).cloned());
        for f in &m.failures {
            failures.insert(f.object_id.clone(), f.error.clone());
        }
    }
    let known = |id: &String| scan.complete.contains_key(id) || scan.damaged.contains_key(id);
    let tried: BTreeSet<&String> = listed
        .iter()
        .chain(failures.keys())
        .chain(scan.complete.keys())
        .chain(scan.damaged.keys())
        .collect();
    let as_failures = |m: &mut dyn Iterator<Item = (&String, &String)>| -> Vec<Failure> {
        m.map(|(id, e)| Failure {
            object_id: id.clone(),
            error: e.clone(),
        })
        .collect()
    };
    let failed_ids = as_failures(&mut failures.iter().filter(|(id, _)| !known(id)));
    let missing_ids: Vec<String> = listed
        .iter()
        .filter(|id| !known(id) && !failures.contains_key(*id))
        .cloned()
        .collect();
    let (changed, unchecked) = dataset.changed_inputs(&scan.complete);
    let shards_never_run = plan
        .shards_never_run(&missing_ids, manifests)
        .into_iter()
        .map(|(shard, objects)| NeverRun {
            shard: format!("{}/{}", shard.index, shard.count),
            objects,
        })
        .collect();
    ObjectCounts {
        shards_never_run,
        changed: changed.len(),
        changed_ids: as_failures(&mut changed.iter()),
        inputs_unchecked: unchecked.len(),
        tried: tried.len(),
        complete: scan.complete.len(),
        no_grasp: 0,
        failed: failed_ids.len(),
        missing: missing_ids.len(),
        damaged: scan.damaged.len(),
        failed_ids,
        missing_ids,
        damaged_ids: as_failures(&mut scan.damaged.iter()),
    }
}

/// Why the dataset is not complete: unfinished runs, missing, failed or damaged objects, or
/// a normalisation that does not cover the complete objects.
fn incomplete_reasons(manifests: &[(PathBuf, Manifest)], s: &DatasetStats) -> Vec<String> {
    let mut why = Vec::new();
    if manifests.is_empty() {
        why.push("no manifest: no run has finished writing this dataset (killed, or still running)".to_string());
    }
    for (path, m) in manifests.iter().filter(|(_, m)| !m.finished) {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        why.push(format!(
            "{name}: its run {} has not finished (killed, or still running)",
            m.written_by
        ));
    }
    let o = &s.objects;
    for never in &o.shards_never_run {
        let objects = match never.objects.len() {
            0 => "its objects are unknown (_plans/ is missing)".to_string(),
            n => format!("{n} planned object(s) not done"),
        };
        why.push(format!(
            "shard {} never ran (no manifest of it): {objects}; run it with --shard {}",
            never.shard, never.shard
        ));
    }
    if o.changed > 0 {
        why.push(format!(
            "{} object(s) changed since they were done (an input file's SHA-256 differs); rerun the job to redo them",
            o.changed
        ));
    }
    for (n, what) in [(o.missing, "missing"), (o.failed, "failed"), (o.damaged, "damaged")] {
        if n > 0 {
            why.push(format!("{n} object(s) {what}"));
        }
    }
    if !s.normalised {
        why.push(format!(
            "not normalised over the {} complete objects (the record covers {}); rerun, or run `bimanus merge`",
            o.complete, s.normalised_objects
        ));
    }
    why
}

/// Reads the dataset at `root`, verifies its objects and summarises it.
pub fn dataset_stats(root: &Path) -> Result<DatasetStats> {
    let dataset = Dataset::open(root)?;
    let manifests = crate::dataset::read_manifests(root)?;
    let scan = dataset.scan()?;
    let plan = dataset.plan()?;
    let mut s = DatasetStats {
        root: root.to_path_buf(),
        manifests: manifests
            .iter()
            .filter_map(|(p, _)| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect(),
        objects: object_counts(&manifests, &scan, &plan, &dataset),
        rejected: RejectionReason::ALL.iter().map(|r| (*r, 0)).collect(),
        normalised: scan
            .normalisation
            .as_ref()
            .is_some_and(|n| covers_in_place(&dataset, n, scan.complete.keys())),
        normalised_objects: scan.normalisation.as_ref().map_or(0, |n| n.objects.len()),
        ..Default::default()
    };
    for side in ["right", "left"] {
        s.grasps_per_side.insert(side.to_string(), 0);
    }
    let score = add_objects(&mut s, &dataset, &scan.complete)?;
    s.metrics.score = (score.count > 0).then_some(score);
    s.shake.pass_rate = (s.shake.tested > 0).then(|| s.shake.passed as f64 / s.shake.tested as f64);
    s.incomplete = incomplete_reasons(&manifests, &s);
    if let Err(mixed) = plan.check_one_shard_count() {
        s.incomplete.push(mixed.to_string());
    }
    s.complete = s.incomplete.is_empty();
    Ok(s)
}

/// Adds every complete object's rows to `s`; returns the summary of the score column.
fn add_objects(s: &mut DatasetStats, dataset: &Dataset, markers: &BTreeMap<String, Marker>) -> Result<Summary> {
    let mut score = Summary::default();
    let mut rejections: BTreeMap<(String, String, RejectionReason, String), u64> = BTreeMap::new();
    for (id, marker) in markers {
        for (reason, n) in &marker.rejected {
            *s.rejected.entry(*reason).or_default() += n;
        }
        for r in &marker.rejections {
            let key = (r.side.clone(), r.stage.clone(), r.reason, r.link.clone());
            *rejections.entry(key).or_default() += r.count;
        }
        if let Some(g) = Table::read_object(dataset, "grasps", id)? {
            add_grasps(s, &g);
        }
        if let Some(c) = Table::read_object(dataset, "contacts", id)? {
            count_finger_contacts(&c, &mut s.grasps_touching);
        }
        let pairs = match Table::read_object(dataset, "pairs", id)? {
            Some(p) => add_pairs(s, &p, &mut score),
            None => 0,
        };
        s.pairs += pairs;
        if pairs > 0 {
            s.pairs_per_object.push(pairs as f64);
        } else {
            s.objects.no_grasp += 1;
        }
    }
    s.rejections = rejections
        .into_iter()
        .map(|((side, stage, reason, link), count)| RejectionRow {
            side,
            stage,
            reason,
            link,
            count,
        })
        .collect();
    Ok(score)
}

/// Adds one object's single-hand grasps.
fn add_grasps(s: &mut DatasetStats, g: &Table) {
    for side in g.strings("side").into_iter().flatten() {
        *s.grasps_per_side.entry(side).or_default() += 1;
    }
    let mut object_enclosed = 0f64;
    for c in values(g, "enclosed_count") {
        s.enclosed_points_per_grasp.push(c);
        object_enclosed += c;
    }
    for v in values(g, "shape_complementarity") {
        s.metrics.shape_complementarity_grasp.push(v);
    }
    s.grasps += g.rows();
    if g.rows() > 0 {
        s.enclosed_points_per_object.push(object_enclosed);
    }
}

/// Adds one object's bimanual pairs; returns their number.
fn add_pairs(s: &mut DatasetStats, p: &Table, score: &mut Summary) -> usize {
    let m = &mut s.metrics;
    for (name, summary) in [
        ("shape_complementarity", &mut m.shape_complementarity),
        ("shape_complementarity_mean", &mut m.shape_complementarity_mean),
        ("fc_residual", &mut m.fc_residual),
        ("fc_residual_sq", &mut m.fc_residual_sq),
        ("sigma_min", &mut m.sigma_min),
        ("torque_t", &mut m.torque_t),
        ("torque_t_sign_free", &mut m.torque_t_sign_free),
        ("inv_sigma_max", &mut m.inv_sigma_max),
        ("score", score),
    ] {
        for v in values(p, name) {
            summary.push(v);
        }
    }
    if let (Ok(r), Ok(l)) = (p.floats("contacts_right"), p.floats("contacts_left")) {
        for (r, l) in r.iter().zip(&l) {
            s.contacts_per_pair.push(r + l);
        }
    }
    let tested = p.bools("shake_tested").ok();
    if let Some(t) = &tested {
        s.shake.tested += t.iter().filter(|x| **x).count();
    }
    if let Ok(ps) = p.bools("shake_passed") {
        s.shake.passed += ps
            .iter()
            .enumerate()
            .filter(|(i, x)| **x && tested.as_ref().is_none_or(|t| t[*i]))
            .count();
    }
    for (name, acc) in [
        ("shake_max_translation_m", &mut s.shake.max_translation_m),
        ("shake_max_rotation_rad", &mut s.shake.max_rotation_rad),
    ] {
        if let Ok(values) = p.floats(name) {
            let acc = acc.get_or_insert_with(Summary::default);
            for v in values {
                acc.push(v);
            }
        }
    }
    p.rows()
}

/// A numeric column's values (NaN for nulls); none when the column is absent, which counts as
/// empty.
fn values(t: &Table, name: &str) -> Vec<f64> {
    t.floats(name).unwrap_or_default()
}

/// A number in a fixed-width cell: integers plainly, others with four significant decimals.
fn num(v: Option<f64>) -> String {
    match v {
        None => "-".to_string(),
        Some(v) if v == v.trunc() && v.abs() < 1e9 => format!("{v:.0}"),
        Some(v) if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e6) => format!("{v:.4e}"),
        Some(v) if v.abs() >= 100.0 => format!("{v:.1}"),
        Some(v) => format!("{v:.4}"),
    }
}

const LABEL: usize = 30;
const CELL: usize = 12;

fn summary_row(f: &mut fmt::Formatter<'_>, label: &str, s: &Summary) -> fmt::Result {
    writeln!(
        f,
        "  {label:<LABEL$}{:>CELL$}{:>CELL$}{:>CELL$}{:>CELL$}",
        s.count,
        num(s.mean),
        num(s.min),
        num(s.max)
    )
}

fn count_row(f: &mut fmt::Formatter<'_>, label: &str, value: impl fmt::Display) -> fmt::Result {
    writeln!(f, "  {label:<LABEL$}{value:>CELL$}")
}

impl DatasetStats {
    /// The status line with its reasons, and the object counts.
    fn fmt_status_and_objects(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.complete {
            writeln!(f, "status: complete")?;
        } else {
            writeln!(f, "status: INCOMPLETE")?;
            for why in &self.incomplete {
                writeln!(f, "  - {why}")?;
            }
        }
        writeln!(f)?;
        writeln!(f, "objects")?;
        let o = &self.objects;
        count_row(f, "tried", o.tried)?;
        count_row(f, "complete", o.complete)?;
        count_row(f, "no grasp (no pair)", o.no_grasp)?;
        count_row(f, "failed", o.failed)?;
        count_row(f, "missing (unfinished)", o.missing)?;
        count_row(f, "damaged", o.damaged)?;
        count_row(f, "changed since done", o.changed)?;
        for x in &o.failed_ids {
            writeln!(f, "    failed {}: {}", x.object_id, x.error)?;
        }
        for x in &o.damaged_ids {
            writeln!(f, "    damaged {}: {}", x.object_id, x.error)?;
        }
        for x in &o.changed_ids {
            writeln!(f, "    changed {}: {}", x.object_id, x.error)?;
        }
        if o.inputs_unchecked > 0 {
            writeln!(
                f,
                "    inputs of {} object(s) not checked: their files are not found from this directory \
                 (run stats where the run started)",
                o.inputs_unchecked
            )?;
        }
        if !o.missing_ids.is_empty() {
            writeln!(f, "    missing: {}", o.missing_ids.join(", "))?;
        }
        for never in &o.shards_never_run {
            writeln!(f, "    shard {} never ran: {}", never.shard, never.objects.join(", "))?;
        }
        Ok(())
    }
}

/// Link rows shown per (side, stage, reason) in the text output.
const LINK_ROWS: usize = 5;

/// Adds, per side and finger, the grasps of the contacts table `c` that touch with it.
fn count_finger_contacts(c: &Table, out: &mut BTreeMap<String, BTreeMap<String, usize>>) {
    let (Ok(ids), Ok(sides), Ok(fingers)) = (c.strings("grasp_id"), c.strings("side"), c.strings("finger")) else {
        return;
    };
    let mut seen = std::collections::BTreeSet::new();
    for ((id, side), finger) in ids.iter().zip(&sides).zip(&fingers) {
        if seen.insert((id, finger)) {
            *out.entry(side.clone()).or_default().entry(finger.clone()).or_default() += 1;
        }
    }
}

impl DatasetStats {
    /// The rejection rows, grouped by side, stage and reason, with the commonest links.
    fn fmt_rejections(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.rejections.is_empty() {
            writeln!(
                f,
                "rejected by side / stage / reason (/ link: the {LINK_ROWS} commonest; --json lists all)"
            )?;
            let mut groups: BTreeMap<(&str, &str, RejectionReason), Vec<&RejectionRow>> = BTreeMap::new();
            for r in &self.rejections {
                groups.entry((&r.side, &r.stage, r.reason)).or_default().push(r);
            }
            for ((side, stage, reason), mut rows) in groups {
                let total: u64 = rows.iter().map(|r| r.count).sum();
                count_row(f, &format!("{side} / {stage} / {reason}"), total)?;
                rows.retain(|r| !r.link.is_empty());
                rows.sort_by(|a, b| b.count.cmp(&a.count).then(a.link.cmp(&b.link)));
                for r in rows.iter().take(LINK_ROWS) {
                    count_row(f, &format!("    {}", r.link), r.count)?;
                }
            }
            writeln!(f)?;
        }
        Ok(())
    }

    /// Per side and finger, the grasps that touch the object with that finger.
    fn fmt_touching(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.grasps_touching.is_empty() {
            writeln!(f, "grasps touching the object with each finger, per side")?;
            for (side, fingers) in &self.grasps_touching {
                let total = self.grasps_per_side.get(side).copied().unwrap_or(0).max(1);
                for (finger, n) in fingers {
                    count_row(
                        f,
                        &format!("{side} {finger}"),
                        format!("{n} ({:.0} %)", 100.0 * *n as f64 / total as f64),
                    )?;
                }
            }
            writeln!(f)?;
        }
        Ok(())
    }
}

impl fmt::Display for DatasetStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "dataset {}", self.root.display())?;
        if !self.manifests.is_empty() {
            writeln!(f, "manifests: {}", self.manifests.join(", "))?;
        }
        self.fmt_status_and_objects(f)?;
        writeln!(f)?;
        writeln!(f, "totals")?;
        count_row(f, "pairs", self.pairs)?;
        count_row(f, "grasps", self.grasps)?;
        for (side, n) in &self.grasps_per_side {
            count_row(f, &format!("grasps {side}"), n)?;
        }
        writeln!(f)?;
        writeln!(f, "rejected (sum over markers)")?;
        for reason in RejectionReason::ALL {
            if let Some(n) = self.rejected.get(&reason) {
                count_row(f, reason.as_str(), n)?;
            }
        }
        writeln!(f)?;
        self.fmt_rejections(f)?;
        self.fmt_touching(f)?;
        writeln!(
            f,
            "  {:<LABEL$}{:>CELL$}{:>CELL$}{:>CELL$}{:>CELL$}",
            "per item", "count", "mean", "min", "max"
        )?;
        summary_row(f, "pairs per object (with pair)", &self.pairs_per_object)?;
        summary_row(f, "enclosed points per object", &self.enclosed_points_per_object)?;
        summary_row(f, "enclosed points per grasp", &self.enclosed_points_per_grasp)?;
        summary_row(f, "contact points per pair", &self.contacts_per_pair)?;
        let m = &self.metrics;
        summary_row(f, "shape complementarity", &m.shape_complementarity)?;
        summary_row(f, "shape compl. per grasp", &m.shape_complementarity_grasp)?;
        summary_row(f, "fc_residual ||Gc||", &m.fc_residual)?;
        summary_row(f, "fc_residual_sq ||Gc||^2", &m.fc_residual_sq)?;
        summary_row(f, "sigma_min(G)", &m.sigma_min)?;
        summary_row(f, "torque_t", &m.torque_t)?;
        summary_row(f, "torque_t_sign_free", &m.torque_t_sign_free)?;
        match &m.score {
            Some(s) => summary_row(f, "score", s)?,
            None => writeln!(f, "  {:<LABEL$}{:>CELL$}", "score", "not normalised")?,
        }
        if let Some(s) = &self.shake.max_translation_m {
            summary_row(f, "shake max translation (m)", s)?;
        }
        if let Some(s) = &self.shake.max_rotation_rad {
            summary_row(f, "shake max rotation (rad)", s)?;
        }
        writeln!(f)?;
        writeln!(f, "shake test")?;
        count_row(f, "tested", self.shake.tested)?;
        count_row(f, "passed", self.shake.passed)?;
        let rate = self
            .shake
            .pass_rate
            .map_or("-".to_string(), |r| format!("{:.1} %", 100.0 * r));
        count_row(f, "pass rate", rate)
    }
}

/// One figure of the published dataset beside the dataset's.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PublishedFigure {
    pub figure: &'static str,
    /// The published mean (or count), and its range where one was published.
    pub published_mean: f64,
    pub published_range: Option<(f64, f64)>,
    /// The dataset's mean (or count) and range.
    pub dataset: Summary,
    /// Whether the dataset's mean lies within the published range (or, without a range,
    /// within a factor 2 of the published value).
    pub mean_in_published_range: bool,
}

/// The published dataset's figures (RH8D, 48 ShapeNet objects of 78 tried, as its code
/// computed them) beside this dataset's: objects with no grasp, pairs per object, contacts per
/// pair, and the metric means and ranges under the published conventions (shape
/// complementarity as (R + L) / 2, ||Gc||^2, dexterity 1 / sigma_max(G), torque t).
pub fn compare_published(s: &DatasetStats) -> Vec<PublishedFigure> {
    let objects = s.objects.complete.max(1) as f64;
    let no_grasp_fraction = Summary::of([s.objects.no_grasp as f64 / objects]);
    let rows: [(&'static str, f64, Option<(f64, f64)>, Summary); 8] = [
        ("objects with no grasp (fraction)", 30.0 / 78.0, None, no_grasp_fraction),
        (
            "pairs per object (with pair)",
            174.0,
            Some((1.0, 240.0)),
            s.pairs_per_object,
        ),
        ("enclosed points per object", 1706.0, None, s.enclosed_points_per_object),
        ("contact points per pair", 37.0, Some((7.0, 90.0)), s.contacts_per_pair),
        (
            "shape complementarity (R+L)/2",
            0.037,
            Some((0.0, 0.110)),
            s.metrics.shape_complementarity_mean,
        ),
        (
            "force closure ||Gc||^2",
            382.0,
            Some((0.58, 4054.0)),
            s.metrics.fc_residual_sq,
        ),
        (
            "dexterity 1/sigma_max(G)",
            0.167,
            Some((0.099, 0.372)),
            s.metrics.inv_sigma_max,
        ),
        ("torque t", 0.499, Some((0.0, 1.0)), s.metrics.torque_t),
    ];
    rows.into_iter()
        .map(|(figure, published_mean, published_range, dataset)| {
            let mean_in_published_range = dataset.mean.is_some_and(|m| match published_range {
                Some((lo, hi)) => (lo..=hi).contains(&m),
                None => m >= 0.5 * published_mean && m <= 2.0 * published_mean,
            });
            PublishedFigure {
                figure,
                published_mean,
                published_range,
                dataset,
                mean_in_published_range,
            }
        })
        .collect()
}

/// The comparison as a text table.
pub fn format_published_comparison(rows: &[PublishedFigure]) -> String {
    let num = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    let mut out = format!(
        "{:<34}{:>10}{:>16}{:>12}{:>12}{:>12}  {}\n",
        "published figure", "mean", "range", "ours", "min", "max", "in range"
    );
    for r in rows {
        let range = r
            .published_range
            .map_or("-".to_string(), |(lo, hi)| format!("{lo} to {hi}"));
        out += &format!(
            "{:<34}{:>10.4}{:>16}{:>12}{:>12}{:>12}  {}\n",
            r.figure,
            r.published_mean,
            range,
            num(r.dataset.mean),
            num(r.dataset.min),
            num(r.dataset.max),
            if r.mean_in_published_range { "yes" } else { "no" }
        );
    }
    out
}

#[cfg(test)]
mod published_tests {
    use super::*;

    #[test]
    fn comparison_flags_means_outside_the_published_range() {
        let mut s = DatasetStats::default();
        s.objects.complete = 10;
        s.objects.no_grasp = 4;
        s.pairs_per_object = Summary::of([100.0, 300.0]);
        s.contacts_per_pair = Summary::of([120.0]);
        s.metrics.inv_sigma_max = Summary::of([0.1, 0.2]);
        let rows = compare_published(&s);
        let row = |name: &str| rows.iter().find(|r| r.figure.starts_with(name)).unwrap();
        assert!(
            row("objects with no grasp").mean_in_published_range,
            "0.4 is within 2x of 30/78"
        );
        assert!(
            row("pairs per object").mean_in_published_range,
            "mean 200 within 1..240"
        );
        assert!(!row("contact points").mean_in_published_range, "120 is beyond 90");
        assert!(row("dexterity").mean_in_published_range, "0.15 within 0.099..0.372");
        assert!(
            !row("shape complementarity").mean_in_published_range,
            "no value: not in range"
        );
        let text = format_published_comparison(&rows);
        assert_eq!(text.lines().count(), rows.len() + 1, "{text}");
    }
}
