//! The typed JSON records of a dataset: the settings every writer must share, the completion
//! marker of an object (its provenance and the size and SHA-256 of each of its files), the run
//! manifest and the normalisation record. Parsing with these types is the schema check: unknown
//! or missing fields, a wrong `format` tag or a malformed hash make a record invalid.

use super::owner::Owner;
use crate::metrics::{DexterityNormaliser, Weights};
use crate::rejection::RejectionReason;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::Path;

/// Format tag of a completion marker.
pub const MARKER_FORMAT: &str = "bimanus-marker/1";
/// Format tag of the settings file.
pub const SETTINGS_FORMAT: &str = "bimanus-settings/1";
/// Format tag of the normalisation record.
pub const NORMALISATION_FORMAT: &str = "bimanus-normalisation/1";

/// Hex SHA-256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|x| format!("{x:02x}")).collect()
}

/// Hex SHA-256 of a file's bytes (empty string when unreadable).
pub fn file_sha256(path: &Path) -> String {
    std::fs::read(path).map(|b| sha256_hex(&b)).unwrap_or_default()
}

/// Size and SHA-256 of one written file.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileRecord {
    pub bytes: u64,
    pub sha256: String,
}

impl FileRecord {
    /// The record of `bytes`.
    pub fn of(bytes: &[u8]) -> Self {
        Self {
            bytes: bytes.len() as u64,
            sha256: sha256_hex(bytes),
        }
    }

    /// `None` when the file at `path` matches this record, else what is wrong with it.
    pub fn mismatch(&self, path: &Path) -> Option<String> {
        match std::fs::read(path) {
            Err(e) => Some(format!("{}: {}", path.display(), crate::error::describe_io(&e))),
            Ok(b) if b.len() as u64 != self.bytes => Some(format!(
                "{} has {} bytes, the marker records {}",
                path.display(),
                b.len(),
                self.bytes
            )),
            Ok(b) if sha256_hex(&b) != self.sha256 => Some(format!(
                "{}: SHA-256 differs from the recorded one (the file was changed or corrupted)",
                path.display()
            )),
            Ok(_) => None,
        }
    }

    fn well_formed(&self) -> bool {
        self.sha256.len() == 64 && self.sha256.bytes().all(|b| b.is_ascii_hexdigit())
    }
}

/// Hashes of the hand files a dataset was made with.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandsFingerprint {
    pub name: String,
    pub profile_sha256: String,
    pub right_urdf_sha256: String,
    pub left_urdf_sha256: String,
    /// SHA-256 over every mesh file the two URDFs name (path and SHA-256 of each, in order):
    /// a hand whose meshes changed is another hand. Empty in datasets written before it.
    #[serde(default)]
    pub meshes_sha256: String,
}

impl HandsFingerprint {
    /// The fingerprint of the hand pair `name` from its profile, URDFs and the mesh files the
    /// URDFs name.
    pub fn of(name: &str, profile: &Path, urdfs: [&Path; 2], meshes: &[std::path::PathBuf]) -> Self {
        let listing: String = meshes
            .iter()
            .map(|m| format!("{}\0{}\n", m.display(), file_sha256(m)))
            .collect();
        Self {
            name: name.to_string(),
            profile_sha256: file_sha256(profile),
            right_urdf_sha256: file_sha256(urdfs[0]),
            left_urdf_sha256: file_sha256(urdfs[1]),
            meshes_sha256: sha256_hex(listing.as_bytes()),
        }
    }

    /// What differs between the recorded fingerprint (`self`) and the hand files now
    /// (`now`), by file kind; a recorded empty mesh hash (an older dataset) is not compared.
    pub fn changes(&self, now: &HandsFingerprint) -> Vec<&'static str> {
        let mut out = Vec::new();
        if self.profile_sha256 != now.profile_sha256 {
            out.push("the hand profile");
        }
        if self.right_urdf_sha256 != now.right_urdf_sha256 {
            out.push("the right hand's URDF");
        }
        if self.left_urdf_sha256 != now.left_urdf_sha256 {
            out.push("the left hand's URDF");
        }
        if !self.meshes_sha256.is_empty() && self.meshes_sha256 != now.meshes_sha256 {
            out.push("a mesh file a hand URDF names");
        }
        out
    }
}

/// What every writer of one dataset must agree on: tool version, table schema, seed, the
/// effective schedule (every value, defaults filled in) and the hands. Stored as
/// `_settings.json` by the first writer; later runs, shards and merges are refused when theirs
/// differ.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    pub format: String,
    pub version: String,
    pub schema_version: u32,
    pub seed: u64,
    pub schedule: serde_json::Value,
    pub hands: HandsFingerprint,
}

impl Settings {
    /// Hex SHA-256 of the canonical JSON (object keys sorted).
    pub fn sha256(&self) -> String {
        sha256_hex(&serde_json::to_vec(self).expect("settings serialise"))
    }

    /// Each difference between `self` (the dataset's) and `other` (this run's), as
    /// `key: <dataset> in the dataset, <other> in this run`.
    pub fn differences(&self, other: &Settings) -> Vec<String> {
        let (a, b) = (
            serde_json::to_value(self).expect("settings serialise"),
            serde_json::to_value(other).expect("settings serialise"),
        );
        let mut out = Vec::new();
        diff_values("", &a, &b, &mut out);
        out
    }

    /// The metric weights of the schedule, when present and valid.
    pub fn weights(&self) -> Option<Weights> {
        let m = &self.schedule["metrics"];
        Weights::new(m["alpha"].as_f64()?, m["beta"].as_f64()?, m["gamma"].as_f64()?).ok()
    }

    /// The schedule's `metrics.dexterity_normaliser`: the largest `sigma_min` when the settings
    /// predate the option, `None` when the value is not one bimanus knows.
    pub fn dexterity_normaliser(&self) -> Option<DexterityNormaliser> {
        match &self.schedule["metrics"]["dexterity_normaliser"] {
            serde_json::Value::Null => Some(DexterityNormaliser::before_the_option()),
            v => serde_json::from_value(v.clone()).ok(),
        }
    }
}

fn diff_values(key: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    if let (Value::Object(x), Value::Object(y)) = (a, b) {
        let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
        for k in keys {
            let sub = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            diff_values(
                &sub,
                x.get(k).unwrap_or(&Value::Null),
                y.get(k).unwrap_or(&Value::Null),
                out,
            );
        }
    } else if a != b {
        out.push(format!("{key}: {a} in the dataset, {b} in this run"));
    }
}

/// One stage's figures, as recorded in markers and manifests.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageRow {
    pub stage: String,
    pub entities_in: u64,
    pub entities_out: u64,
    /// Wall time on the objects' threads, summed over the objects (which run in parallel).
    pub seconds: f64,
    /// CPU time every thread spent on the stage (absent where the platform has no thread
    /// clock, and in datasets written before it was recorded).
    #[serde(default)]
    pub cpu_seconds: Option<f64>,
    /// Entities in per wall second.
    pub per_second: f64,
}

/// The completion marker `_complete/<id>.json` of one object: written last, after every table
/// file is in place. It carries the object's provenance, so a manifest can be rebuilt from the
/// markers after any number of resumed runs.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Marker {
    pub format: String,
    pub object_id: String,
    /// The object file as given, and the SHA-256 of its bytes.
    pub source: String,
    pub source_sha256: String,
    /// [`Settings::sha256`] of the run that wrote the object.
    pub settings_sha256: String,
    pub written_by: Owner,
    pub grasps: usize,
    pub pairs: usize,
    pub shake_passed: usize,
    pub enclosed_points: usize,
    pub stages: Vec<StageRow>,
    pub rejected: BTreeMap<RejectionReason, u64>,
    /// Rejections by side, stage, reason and link (the link at fault, where there is one).
    #[serde(default)]
    pub rejections: Vec<RejectionRow>,
    /// Each table file of the object, by table name, as written (before normalisation).
    pub files: BTreeMap<String, FileRecord>,
    /// The files the object file names (a URDF's meshes), each with the SHA-256 of its bytes.
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
}

impl Marker {
    /// The SHA-256 of each file `source` names (`named`), as a marker records them.
    pub fn fingerprint_inputs(named: &[std::path::PathBuf]) -> BTreeMap<String, String> {
        named
            .iter()
            .map(|p| (p.display().to_string(), file_sha256(p)))
            .collect()
    }

    /// What changed since the object was done, when its file (now at `source`) or a file it
    /// names no longer has the recorded SHA-256: the one message every tool gives for it.
    pub fn changed_input(&self, source: &Path) -> Option<String> {
        if file_sha256(source) != self.source_sha256 {
            return Some(format!(
                "its file `{}` is missing or changed since the object was done (SHA-256 differs)",
                source.display()
            ));
        }
        self.inputs
            .iter()
            .find(|(file, sha)| file_sha256(Path::new(file)) != **sha)
            .map(|(file, _)| {
                format!(
                    "`{file}`, which its file `{}` names, is missing or changed since the object was done \
                     (SHA-256 differs)",
                    source.display()
                )
            })
    }

    /// What is wrong with a parsed marker of object `id`, beyond what serde checks.
    pub fn problem(&self, id: &str, tables: &[&str]) -> Option<String> {
        if self.format != MARKER_FORMAT {
            return Some(format!("format is `{}`, expected `{MARKER_FORMAT}`", self.format));
        }
        if self.object_id != id {
            return Some(format!("names object `{}`", self.object_id));
        }
        if let Some(t) = tables.iter().find(|t| !self.files.contains_key(**t)) {
            return Some(format!("records no `{t}` file"));
        }
        if let Some((t, _)) = self.files.iter().find(|(_, f)| !f.well_formed()) {
            return Some(format!("the `{t}` file's sha256 is not 64 hex digits"));
        }
        None
    }
}

/// One row of the per-side, per-stage, per-link rejection figures.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RejectionRow {
    pub side: String,
    pub stage: String,
    pub reason: RejectionReason,
    pub link: String,
    pub count: u64,
}

/// A failed object as a manifest records it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    pub object_id: String,
    pub error: String,
}

/// A shard: index from 0, of `count`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// One hand as the manifest records it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandRecord {
    pub urdf: String,
    pub urdf_sha256: String,
    /// Actuated joints in the order of the `joint_values_rad` column.
    pub joint_order: Vec<String>,
    pub skipped_meshes: Vec<serde_json::Value>,
}

/// The hand pair as the manifest records it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandsRecord {
    pub name: String,
    pub profile: String,
    pub profile_sha256: String,
    pub right: HandRecord,
    pub left: HandRecord,
}

/// `manifest.json` (or `manifest-shard-<i>-of-<n>.json`): written when a run starts, with
/// `finished: false` and the objects it plans, and again when it ends. `objects` holds the
/// markers of every complete object of the run's list (and, unsharded, of the whole dataset),
/// so the provenance of objects finished by earlier, killed runs is kept.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub tool: String,
    pub version: String,
    pub schema_version: u32,
    pub finished: bool,
    pub written_by: Owner,
    pub seed: u64,
    pub shard: Option<Shard>,
    pub schedule_path: String,
    pub schedule_text: String,
    pub schedule: serde_json::Value,
    pub hands: HandsRecord,
    pub settings: Settings,
    /// Every object this run was given (after sharding).
    pub planned: Vec<String>,
    pub objects: BTreeMap<String, Marker>,
    pub failures: Vec<Failure>,
    /// Objects another process held a lease on, left to it.
    pub leased_elsewhere: Vec<String>,
    pub stages: Vec<StageRow>,
    pub rejected: BTreeMap<RejectionReason, u64>,
    pub normalisation: Option<Normalisation>,
    pub seconds: f64,
}

impl Manifest {
    /// The manifest's file name for a shard (or the unsharded run).
    pub fn file_name(shard: Option<Shard>) -> String {
        match shard {
            Some(Shard { index, count }) => format!("manifest-shard-{index}-of-{count}.json"),
            None => "manifest.json".to_string(),
        }
    }

    /// True for `manifest.json` and `manifest-shard-<i>-of-<n>.json`.
    pub fn is_file_name(name: &str) -> bool {
        name == "manifest.json"
            || (name.starts_with("manifest-shard-") && name.ends_with(".json") && name.contains("-of-"))
    }
}

/// The normalisation record (`dataset.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Normalisation {
    pub format: String,
    /// False while the normalised files are being moved into place.
    pub finished: bool,
    pub weights: Weights,
    /// What divided `sigma_min` for `q_dexterity`; a record written before the option existed
    /// divided by the largest `sigma_min`.
    #[serde(default = "DexterityNormaliser::before_the_option")]
    pub dexterity_normaliser: DexterityNormaliser,
    pub max_fc_residual: f64,
    pub max_sigma_min: f64,
    /// The largest `sigma_max(G)` over the pairs (0 in a record written before it was kept).
    #[serde(default)]
    pub max_sigma_max: f64,
    pub pairs: usize,
    /// The objects the maxima were taken over, each with its normalised pairs file.
    pub objects: BTreeMap<String, FileRecord>,
    /// Pairs files of earlier normalisations, still valid until this one is in place.
    pub superseded: BTreeMap<String, Vec<FileRecord>>,
}

impl Normalisation {
    /// True when the pairs file of `object_id` at `file` is one this record (or one it
    /// supersedes) wrote.
    pub fn accepts(&self, object_id: &str, file: &Path) -> bool {
        self.objects
            .get(object_id)
            .into_iter()
            .chain(self.superseded.get(object_id).into_iter().flatten())
            .any(|r| r.mismatch(file).is_none())
    }

    /// True when `record` is the pairs file of `object_id` this record (or one it supersedes)
    /// wrote.
    pub fn accepts_record(&self, object_id: &str, record: &FileRecord) -> bool {
        self.objects
            .get(object_id)
            .into_iter()
            .chain(self.superseded.get(object_id).into_iter().flatten())
            .any(|r| r == record)
    }

    /// True when this finished record covers exactly `objects`.
    pub fn covers<'a>(&self, objects: impl Iterator<Item = &'a String>) -> bool {
        self.finished && self.objects.keys().eq(objects)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(seed: u64, points: u32) -> Settings {
        Settings {
            format: SETTINGS_FORMAT.into(),
            version: "1.0".into(),
            schema_version: 1,
            seed,
            schedule: serde_json::json!({"sample_points": {"points_per_side": points}, "metrics": {"alpha": 0.4}}),
            hands: HandsFingerprint {
                name: "h".into(),
                profile_sha256: "p".into(),
                right_urdf_sha256: "r".into(),
                left_urdf_sha256: "l".into(),
                meshes_sha256: "m".into(),
            },
        }
    }

    #[test]
    fn settings_differences_name_each_key_with_both_values() {
        let (a, b) = (settings(7, 8), settings(8, 16));
        let d = a.differences(&b);
        assert_eq!(
            d,
            vec![
                "schedule.sample_points.points_per_side: 8 in the dataset, 16 in this run".to_string(),
                "seed: 7 in the dataset, 8 in this run".to_string()
            ],
            "seed 7/8 and points 8/16"
        );
        assert!(
            a.differences(&a.clone()).is_empty(),
            "equal settings differ: {:?}",
            a.differences(&a)
        );
        assert_ne!(a.sha256(), b.sha256(), "different settings share a hash");
    }

    #[test]
    fn markers_with_unknown_or_missing_fields_are_rejected() {
        // The inputs that counted as complete before markers had a schema.
        for text in ["", "{", r#"{"hello":1}"#, r#"{"object_id":"a","grasps":0,"pairs":0}"#] {
            assert!(
                serde_json::from_str::<Marker>(text).is_err(),
                "accepted marker `{text}`"
            );
        }
    }
}
