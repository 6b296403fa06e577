//! A summary of a finished (or partly finished) dataset directory, with the figures the
//! reference dataset reports (DESIGN.md section 1): objects tried / complete / without a grasp,
//! pairs per object, rejections by reason, per-metric mean / min / max, shake-test pass rate,
//! enclosed points and contact points.
//!
//! Only complete objects (those with a `_complete/<id>.json` marker) are read; their tables
//! live under `<table>/object=<id>/part-0.parquet`. A table or column that is absent counts
//! as empty, not as an error. The object lists come from the markers and from every
//! `manifest.json` / `manifest-shard-<i>-of-<n>.json` in the root.

use crate::error::{Error, Result};
use crate::output::finalise::{f64_column, read_parquet};
use arrow::array::{Array, BooleanArray, Float32Array, RecordBatch, StringArray, UInt32Array};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// The rejection reasons the pipeline records, always listed (zero when none occurred).
pub const REJECTION_REASONS: [&str; 7] = [
    "pair_distance",
    "pair_hand_collision",
    "pair_cap",
    "c_shape_collision",
    "too_few_enclosed",
    "penetration",
    "no_contacts",
];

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

/// Object counts. `tried` = every object named in a manifest (processed or failed) plus every
/// complete one; `missing` = in a manifest but neither complete nor failed (an unfinished
/// shard, or a marker removed since).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ObjectCounts {
    pub tried: usize,
    pub complete: usize,
    /// Complete objects with no bimanual pair.
    pub no_grasp: usize,
    /// Failed in a manifest and not complete since.
    pub failed: usize,
    pub missing: usize,
    pub failed_ids: Vec<Failure>,
    pub missing_ids: Vec<String>,
}

/// A failed object as a manifest recorded it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Failure {
    pub object_id: String,
    pub error: String,
}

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

/// Link rows shown per (side, stage, reason) in the text output.
const LINK_ROWS: usize = 5;

/// One row of the per-side, per-stage, per-link rejection figures.
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
pub struct RejectionRow {
    pub side: String,
    pub stage: String,
    pub reason: String,
    pub link: String,
    pub count: u64,
}

/// Sums the markers' `rejections` rows by (side, stage, reason, link).
fn sum_rejection_rows<'a>(markers: impl Iterator<Item = &'a serde_json::Value>) -> Vec<RejectionRow> {
    let mut sums: BTreeMap<[String; 4], u64> = BTreeMap::new();
    for rows in markers.filter_map(|m| m.get("rejections").and_then(|r| r.as_array())) {
        for row in rows {
            let field = |k: &str| row.get(k).and_then(|v| v.as_str()).unwrap_or("").to_string();
            let key = [field("side"), field("stage"), field("reason"), field("link")];
            *sums.entry(key).or_default() += row.get("count").and_then(|v| v.as_u64()).unwrap_or(0);
        }
    }
    sums.into_iter()
        .map(|([side, stage, reason, link], count)| RejectionRow {
            side,
            stage,
            reason,
            link,
            count,
        })
        .collect()
}

/// Adds, per side and finger, the grasps of the contacts table `c` that touch with it.
fn count_finger_contacts(c: &RecordBatch, out: &mut BTreeMap<String, BTreeMap<String, usize>>) {
    let (Some(ids), Some(sides), Some(fingers)) = (
        typed::<StringArray>(c, "grasp_id"),
        typed::<StringArray>(c, "side"),
        typed::<StringArray>(c, "finger"),
    ) else {
        return;
    };
    let mut seen = std::collections::BTreeSet::new();
    for ((id, side), finger) in ids.iter().zip(sides.iter()).zip(fingers.iter()) {
        if let (Some(id), Some(side), Some(finger)) = (id, side, finger) {
            if seen.insert((id, finger)) {
                *out.entry(side.to_string())
                    .or_default()
                    .entry(finger.to_string())
                    .or_default() += 1;
            }
        }
    }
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
    pub rejected: BTreeMap<String, u64>,
    /// Rejections by side, stage, reason and link, summed over the markers.
    pub rejections: Vec<RejectionRow>,
    /// Per side, per finger: grasps with at least one contact on that finger.
    pub grasps_touching: BTreeMap<String, BTreeMap<String, usize>>,
    /// True when the combined score has been filled in.
    pub normalised: bool,
    pub metrics: MetricStats,
    pub shake: ShakeStats,
    /// Enclosed points summed per complete object that has at least one grasp.
    pub enclosed_points_per_object: Summary,
    /// Enclosed points per grasp (`enclosed_count`).
    pub enclosed_points_per_grasp: Summary,
    /// Contact points per pair, `contacts_right + contacts_left`.
    pub contacts_per_pair: Summary,
}

fn output_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_json(path: &Path) -> Result<serde_json::Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| output_err(path, format!("invalid JSON: {e}")))
}

fn is_manifest_name(name: &str) -> bool {
    name == "manifest.json" || (name.starts_with("manifest-shard-") && name.ends_with(".json") && name.contains("-of-"))
}

fn table_file(root: &Path, table: &str, id: &str) -> PathBuf {
    root.join(table).join(format!("object={id}")).join("part-0.parquet")
}

/// The table's batch for one object, `None` when the file is absent.
fn read_table(root: &Path, table: &str, id: &str) -> Result<Option<RecordBatch>> {
    let path = table_file(root, table, id);
    if path.is_file() {
        read_parquet(&path).map(Some)
    } else {
        Ok(None)
    }
}

fn typed<'a, T: 'static>(batch: &'a RecordBatch, name: &str) -> Option<&'a T> {
    batch.column_by_name(name)?.as_any().downcast_ref::<T>()
}

fn f32_values(batch: &RecordBatch, name: &str) -> Option<Vec<f64>> {
    typed::<Float32Array>(batch, name).map(|a| a.iter().map(|v| v.map_or(f64::NAN, f64::from)).collect())
}

fn f64_values(batch: &RecordBatch, name: &str) -> Option<Vec<f64>> {
    f64_column(batch, name).map(|a| a.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

fn u32_values(batch: &RecordBatch, name: &str) -> Option<Vec<u32>> {
    typed::<UInt32Array>(batch, name).map(|a| a.iter().map(|v| v.unwrap_or(0)).collect())
}

fn bool_values(batch: &RecordBatch, name: &str) -> Option<Vec<bool>> {
    typed::<BooleanArray>(batch, name).map(|a| a.iter().map(|v| v.unwrap_or(false)).collect())
}

/// Reads the dataset at `root` and summarises it.
pub fn dataset_stats(root: &Path) -> Result<DatasetStats> {
    if !root.exists() {
        return Err(output_err(root, "dataset directory does not exist"));
    }
    if !root.is_dir() {
        return Err(output_err(
            root,
            "not a directory; expected a bimanus dataset directory",
        ));
    }
    let complete_dir = root.join("_complete");
    let mut manifest_paths: Vec<PathBuf> = std::fs::read_dir(root)
        .map_err(|e| Error::io(root, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.file_name().and_then(|n| n.to_str()).is_some_and(is_manifest_name))
        .collect();
    manifest_paths.sort();
    if manifest_paths.is_empty() && !complete_dir.is_dir() {
        return Err(output_err(
            root,
            "not a bimanus dataset: no manifest.json, manifest-shard-*.json or _complete/ directory",
        ));
    }

    // Object lists from the manifests.
    let mut listed: BTreeSet<String> = BTreeSet::new();
    let mut failures: BTreeMap<String, String> = BTreeMap::new();
    for path in &manifest_paths {
        let m = read_json(path)?;
        if let Some(objects) = m.get("objects").and_then(|o| o.as_object()) {
            listed.extend(objects.keys().cloned());
        }
        for f in m.get("failures").and_then(|f| f.as_array()).into_iter().flatten() {
            if let Some(id) = f.get("object_id").and_then(|v| v.as_str()) {
                let error = f.get("error").and_then(|v| v.as_str()).unwrap_or("").to_string();
                failures.insert(id.to_string(), error);
            }
        }
    }

    // Completion markers.
    let mut markers: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    if complete_dir.is_dir() {
        for e in std::fs::read_dir(&complete_dir)
            .map_err(|e| Error::io(&complete_dir, e))?
            .flatten()
        {
            let p = e.path();
            if !p.is_file() || p.extension().and_then(|x| x.to_str()) != Some("json") {
                continue;
            }
            let Some(id) = p.file_stem().and_then(|s| s.to_str()) else {
                continue;
            };
            markers.insert(id.to_string(), read_json(&p)?);
        }
    }

    let mut s = DatasetStats {
        root: root.to_path_buf(),
        manifests: manifest_paths
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect(),
        rejected: REJECTION_REASONS.iter().map(|r| (r.to_string(), 0)).collect(),
        ..Default::default()
    };
    for side in ["right", "left"] {
        s.grasps_per_side.insert(side.to_string(), 0);
    }

    let tried: BTreeSet<&String> = listed.iter().chain(failures.keys()).chain(markers.keys()).collect();
    let o = &mut s.objects;
    o.tried = tried.len();
    o.complete = markers.len();
    o.failed_ids = failures
        .iter()
        .filter(|(id, _)| !markers.contains_key(*id))
        .map(|(id, e)| Failure {
            object_id: id.clone(),
            error: e.clone(),
        })
        .collect();
    o.failed = o.failed_ids.len();
    o.missing_ids = listed
        .iter()
        .filter(|id| !markers.contains_key(*id) && !failures.contains_key(*id))
        .cloned()
        .collect();
    o.missing = o.missing_ids.len();

    let mut shake_translation: Option<Summary> = None;
    let mut shake_rotation: Option<Summary> = None;
    let mut score = Summary::default();
    for (id, marker) in &markers {
        if let Some(rejected) = marker.get("rejected").and_then(|r| r.as_object()) {
            for (reason, n) in rejected {
                *s.rejected.entry(reason.clone()).or_default() += n.as_u64().unwrap_or(0);
            }
        }

        // Single-hand grasps.
        let mut object_grasps = 0usize;
        let mut object_enclosed = 0f64;
        if let Some(g) = read_table(root, "grasps", id)? {
            object_grasps = g.num_rows();
            if let Some(sides) = typed::<StringArray>(&g, "side") {
                for side in sides.iter().flatten() {
                    *s.grasps_per_side.entry(side.to_string()).or_default() += 1;
                }
            }
            if let Some(counts) = u32_values(&g, "enclosed_count") {
                for c in counts {
                    s.enclosed_points_per_grasp.push(c as f64);
                    object_enclosed += c as f64;
                }
            }
            for v in f32_values(&g, "shape_complementarity").into_iter().flatten() {
                s.metrics.shape_complementarity_grasp.push(v);
            }
        }
        if let Some(c) = read_table(root, "contacts", id)? {
            count_finger_contacts(&c, &mut s.grasps_touching);
        }
        s.grasps += object_grasps;
        if object_grasps > 0 {
            s.enclosed_points_per_object.push(object_enclosed);
        }

        // Bimanual pairs.
        let mut object_pairs = 0usize;
        if let Some(p) = read_table(root, "pairs", id)? {
            object_pairs = p.num_rows();
            let m = &mut s.metrics;
            for v in f32_values(&p, "shape_complementarity").into_iter().flatten() {
                m.shape_complementarity.push(v);
            }
            for (name, summary) in [
                ("fc_residual", &mut m.fc_residual),
                ("fc_residual_sq", &mut m.fc_residual_sq),
                ("sigma_min", &mut m.sigma_min),
                ("torque_t", &mut m.torque_t),
                ("torque_t_sign_free", &mut m.torque_t_sign_free),
                ("score", &mut score),
            ] {
                for v in f64_values(&p, name).into_iter().flatten() {
                    summary.push(v);
                }
            }
            if let (Some(r), Some(l)) = (u32_values(&p, "contacts_right"), u32_values(&p, "contacts_left")) {
                for (r, l) in r.iter().zip(&l) {
                    s.contacts_per_pair.push((r + l) as f64);
                }
            }
            let tested = bool_values(&p, "shake_tested");
            let passed = bool_values(&p, "shake_passed");
            if let Some(t) = &tested {
                s.shake.tested += t.iter().filter(|x| **x).count();
            }
            if let Some(ps) = &passed {
                s.shake.passed += ps
                    .iter()
                    .enumerate()
                    .filter(|(i, x)| **x && tested.as_ref().is_none_or(|t| t[*i]))
                    .count();
            }
            for (name, acc) in [
                ("shake_max_translation_m", &mut shake_translation),
                ("shake_max_rotation_rad", &mut shake_rotation),
            ] {
                if let Some(values) = f32_values(&p, name) {
                    let acc = acc.get_or_insert_with(Summary::default);
                    for v in values {
                        acc.push(v);
                    }
                }
            }
        } else if let Some(n) = marker.get("pairs").and_then(|v| v.as_u64()) {
            // No pairs file: trust the marker's count (0 in practice).
            object_pairs = n as usize;
        }
        s.pairs += object_pairs;
        if object_pairs > 0 {
            s.pairs_per_object.push(object_pairs as f64);
        } else {
            s.objects.no_grasp += 1;
        }
    }
    s.rejections = sum_rejection_rows(markers.values());
    s.normalised = score.count > 0;
    s.metrics.score = s.normalised.then_some(score);
    s.shake.pass_rate = (s.shake.tested > 0).then(|| s.shake.passed as f64 / s.shake.tested as f64);
    s.shake.max_translation_m = shake_translation;
    s.shake.max_rotation_rad = shake_rotation;
    Ok(s)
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
    /// The rejection rows, grouped by side, stage and reason, with the commonest links.
    fn fmt_rejections(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.rejections.is_empty() {
            writeln!(
                f,
                "rejected by side / stage / reason (/ link: the {LINK_ROWS} commonest; --json lists all)"
            )?;
            let mut groups: BTreeMap<(&str, &str, &str), Vec<&RejectionRow>> = BTreeMap::new();
            for r in &self.rejections {
                groups.entry((&r.side, &r.stage, &r.reason)).or_default().push(r);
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
        writeln!(f)?;
        writeln!(f, "objects")?;
        let o = &self.objects;
        count_row(f, "tried", o.tried)?;
        count_row(f, "complete", o.complete)?;
        count_row(f, "no grasp (no pair)", o.no_grasp)?;
        count_row(f, "failed", o.failed)?;
        count_row(f, "missing (unfinished)", o.missing)?;
        for x in &o.failed_ids {
            writeln!(f, "    failed {}: {}", x.object_id, x.error)?;
        }
        if !o.missing_ids.is_empty() {
            writeln!(f, "    missing: {}", o.missing_ids.join(", "))?;
        }
        writeln!(f)?;
        writeln!(f, "totals")?;
        count_row(f, "pairs", self.pairs)?;
        count_row(f, "grasps", self.grasps)?;
        for (side, n) in &self.grasps_per_side {
            count_row(f, &format!("grasps {side}"), n)?;
        }
        writeln!(f)?;
        writeln!(f, "rejected (sum over markers)")?;
        let known = REJECTION_REASONS.iter().filter_map(|r| self.rejected.get_key_value(*r));
        let other = self
            .rejected
            .iter()
            .filter(|(r, _)| !REJECTION_REASONS.contains(&r.as_str()));
        for (reason, n) in known.chain(other) {
            count_row(f, reason, n)?;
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
