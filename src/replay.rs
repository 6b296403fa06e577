//! A written dataset read back as its run had it, for every tool that rebuilds a pair (the
//! MJCF and GLB exports, the report's gallery and `bimanus shake`): the recorded schedule,
//! the hands from the recorded hand files (refused when their SHA-256 changed), and each
//! object prepared again from its recorded file with the recorded seed (refused when the file
//! changed or the rebuilt cloud does not match the recorded one).

use crate::config::RunConfig;
use crate::dataset::read::{self as data, data_err, Table};
use crate::dataset::recorded::{recorded_hand_pose, resolve_hands_dir};
use crate::dataset::{Dataset, HandRecord, Manifest, Marker};
use crate::error::{Error, Result};
use crate::hand::HandPose;
use crate::hand::{HandPair, Side};
use crate::object::prepare::prepare_object_within;
use crate::object::PreparedObject;
use std::path::{Path, PathBuf};

/// A schedule value as a run recorded before its key existed behaved.
#[derive(Clone, Copy)]
enum OldValue {
    Bool(bool),
    Name(&'static str),
}

/// Keys a later bimanus added to the schedule, with the value that reproduces a run recorded
/// before them: such a run's schedule lacks the key, and the key's default now differs.
const KEYS_ADDED_SINCE: [(&str, &str, &str, OldValue); 4] = [
    ("shake_test", "physics", "hold_through_squeeze", OldValue::Bool(false)),
    ("shake_test", "physics", "object_colliders", OldValue::Name("compound")),
    ("shake_test", "physics", "frame", OldValue::Name("world")),
    ("shake_test", "physics", "motion_profile", OldValue::Name("sine")),
];

/// The recorded schedule `schedule` with every key of [`KEYS_ADDED_SINCE`] it lacks set to the
/// value its run had, so that replaying an older dataset simulates what its run simulated.
fn as_its_run_had_it(mut schedule: serde_json::Value) -> serde_json::Value {
    for (section, table, key, value) in KEYS_ADDED_SINCE {
        if let Some(table) = schedule
            .get_mut(section)
            .and_then(|s| s.get_mut(table))
            .and_then(|t| t.as_object_mut())
        {
            table.entry(key).or_insert(match value {
                OldValue::Bool(b) => serde_json::Value::Bool(b),
                OldValue::Name(name) => serde_json::Value::String(name.to_string()),
            });
        }
    }
    schedule
}

/// An error about a recorded dataset: `path` is the dataset (or input) file at fault.
fn recorded_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Export {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A dataset opened to rebuild its pairs: its manifest, its schedule and its hands.
pub struct RecordedRun {
    pub dataset: Dataset,
    pub manifest: Manifest,
    /// The manifest file read, which errors about the recorded settings name.
    pub manifest_path: PathBuf,
    pub schedule: RunConfig,
    pub hands: HandPair,
}

/// One complete object of a recorded run, prepared again as the run prepared it, with the
/// tables its pairs are read from.
pub struct RecordedObject {
    pub object: PreparedObject,
    pub grasps: Table,
    pub pairs: Table,
}

impl RecordedRun {
    /// Reads the manifest of the dataset at `dir` and its schedule, and loads the hands it
    /// names after checking that their URDFs are the files the run read.
    pub fn open(dir: &Path) -> Result<Self> {
        let dataset = Dataset::open(dir)?;
        let manifest = data::manifest(dir)?;
        let manifest_path = dir.join(Manifest::file_name(manifest.shard));
        check_manifest_copies(&dataset, &manifest, &manifest_path)?;
        if manifest.schema_version != crate::output::tables::SCHEMA_VERSION {
            return Err(recorded_err(
                &manifest_path,
                format!(
                    "the dataset has table schema {} (bimanus {}), this bimanus writes and replays schema {}: the physics shapes and defaults it would rebuild the objects with differ from the run's; replay it with the bimanus that wrote it, or run it again",
                    manifest.schema_version,
                    manifest.version,
                    crate::output::tables::SCHEMA_VERSION
                ),
            ));
        }
        let schedule: RunConfig =
            serde_json::from_value(as_its_run_had_it(manifest.schedule.clone())).map_err(|e| {
                recorded_err(
                    &manifest_path,
                    format!(
                    "the recorded schedule does not parse ({e}); use the bimanus version that wrote the dataset ({})",
                    manifest.version
                ),
                )
            })?;
        let hands = recorded_hands(&manifest, &manifest_path, schedule.hands.allow_missing_meshes)?
            .with_surface_points(&schedule.hands, &manifest_path)?;
        Ok(Self {
            dataset,
            manifest,
            manifest_path,
            schedule,
            hands,
        })
    }

    /// The manifest's record of one side's hand.
    pub fn hand_record(&self, side: Side) -> &HandRecord {
        match side {
            Side::Right => &self.manifest.hands.right,
            Side::Left => &self.manifest.hands.left,
        }
    }

    /// Object `object_id` (the object of pair `pair_id`) rebuilt from its recorded file with
    /// the recorded seed and schedule, with its grasps and pairs tables. Refused when the
    /// object is not complete, when its file changed since the run, or when the rebuilt
    /// cloud's size differs from the recorded one.
    pub fn object(&self, object_id: &str, pair_id: &str) -> Result<RecordedObject> {
        let marker = self.complete_marker(object_id, pair_id)?;
        let table = |t: &str| Table::read_required(&self.dataset, t, object_id);
        let objects = table("objects")?;
        Ok(RecordedObject {
            object: self.rebuild_object(&marker, &objects)?,
            grasps: table("grasps")?,
            pairs: table("pairs")?,
        })
    }

    /// The hand poses (right, then left) of row `row` of `object`'s pairs table.
    pub fn pair_poses(&self, object: &RecordedObject, row: usize) -> Result<[(Side, HandPose); 2]> {
        let pose = |side: Side, column: &str| -> Result<(Side, HandPose)> {
            let grasps = &object.grasps;
            let grasp_id = &object.pairs.strings(column)?[row];
            let g = grasps
                .find("grasp_id", grasp_id)?
                .ok_or_else(|| data_err(&grasps.path, format!("no grasp `{grasp_id}`")))?;
            let order = &self.hand_record(side).joint_order;
            Ok((side, recorded_hand_pose(grasps, g, self.hands.hand(side), order)?))
        };
        Ok([pose(Side::Right, "right_grasp_id")?, pose(Side::Left, "left_grasp_id")?])
    }

    /// The marker of the pair's object, or an error naming what is missing.
    fn complete_marker(&self, object_id: &str, pair_id: &str) -> Result<Marker> {
        self.dataset.verify(object_id)?.map_err(|why| {
            recorded_err(
                &self.dataset.marker_file(object_id),
                format!(
                    "pair `{pair_id}`: object `{object_id}` is not a complete object of this dataset ({why}); \
                     pair ids are `<object>/R<right>-L<left>`; rerun the job to finish the object"
                ),
            )
        })
    }

    /// The object prepared as the run prepared it (same file, schedule and seed), checked
    /// against the objects table.
    fn rebuild_object(&self, marker: &Marker, objects: &Table) -> Result<PreparedObject> {
        let source = PathBuf::from(&marker.source);
        if let Some(change) = marker.changed_input(&source) {
            return Err(recorded_err(
                &self.dataset.marker_file(&marker.object_id),
                format!(
                    "object `{}`: {change}; rerun the job into this dataset to redo the object (run from the \
                     directory the run started in)",
                    marker.object_id
                ),
            ));
        }
        let loaded = crate::object::load_object_with(&source, self.schedule.object.sample_geometry)?;
        let seed = crate::seed::derive_seed(self.manifest.seed, &marker.object_id, "prepare_object", 0);
        let object = prepare_object_within(loaded, &self.schedule.object, &self.schedule.run, seed)?;
        let recorded = objects.floats("cloud_points")?.first().copied().unwrap_or(f64::NAN);
        if recorded != object.cloud.len() as f64 {
            return Err(recorded_err(
                &objects.path,
                format!(
                    "the rebuilt object has {} cloud points, the run recorded {recorded}; \
                     use the bimanus version that wrote the dataset ({})",
                    object.cloud.len(),
                    self.manifest.version
                ),
            ));
        }
        Ok(object)
    }
}

/// Refuses a manifest whose copies of the settings (its seed, schedule and `settings`) differ
/// from the dataset's `_settings.json`, which every object was checked against: a rebuild from
/// an edited manifest would silently use other settings than the run's.
fn check_manifest_copies(dataset: &Dataset, manifest: &Manifest, manifest_path: &Path) -> Result<()> {
    let settings = dataset.settings()?.ok_or_else(|| {
        recorded_err(
            &dataset.root,
            "the dataset has no _settings.json, so its settings are unknown",
        )
    })?;
    let mut differences = settings.differences(&manifest.settings);
    if manifest.seed != settings.seed {
        differences.push(format!("seed: {} against {}", manifest.seed, settings.seed));
    }
    if manifest.schedule != settings.schedule {
        differences.push("schedule: the manifest's copy differs from the settings'".into());
    }
    if differences.is_empty() {
        return Ok(());
    }
    Err(recorded_err(
        manifest_path,
        format!(
            "the manifest's settings differ from the dataset's _settings.json ({}); restore the manifest, or \
             rerun the job to write it again",
            differences.join("; ")
        ),
    ))
}

/// The row of `pair_id` in an object's pairs table, or an error that shows what ids exist.
pub fn pair_row(pairs: &Table, pair_id: &str) -> Result<usize> {
    pairs.find("pair_id", pair_id)?.ok_or_else(|| {
        let ids = pairs.strings("pair_id").unwrap_or_default();
        let examples = match ids.len() {
            0 => "nothing: the object has no pairs".to_string(),
            n => format!(
                "`{}` ({n} in all)",
                ids.iter().take(3).cloned().collect::<Vec<_>>().join("`, `")
            ),
        };
        Error::PairNotFound {
            table: pairs.path.clone(),
            pair: pair_id.to_string(),
            examples,
        }
    })
}

/// The hand pair from the manifest's recorded profile and URDFs, refused when a URDF changed
/// since the run; `manifest_path` is the manifest file errors name.
pub fn recorded_hands(manifest: &Manifest, manifest_path: &Path, allow_missing: bool) -> Result<HandPair> {
    let profile = PathBuf::from(&manifest.hands.profile);
    let right_urdf = PathBuf::from(&manifest.hands.right.urdf);
    let left_urdf = PathBuf::from(&manifest.hands.left.urdf);
    let hands_dir = resolve_hands_dir(&profile, &right_urdf);
    let recorded = &manifest.settings.hands;
    let now = crate::job::hands_fingerprint(&recorded.name, &profile, &right_urdf, &left_urdf);
    let changes = recorded.changes(&now);
    if !changes.is_empty() {
        return Err(recorded_err(
            manifest_path,
            format!(
                "the hand files the run read changed since (SHA-256 differs: {}; profile `{}`, URDFs `{}` and \
                 `{}`); run from the directory the run started in, with the same hand files",
                changes.join(", "),
                profile.display(),
                right_urdf.display(),
                left_urdf.display()
            ),
        ));
    }
    HandPair::load(&hands_dir, &profile, allow_missing)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A schedule recorded before `hold_through_squeeze`, `object_colliders`, `frame` or
    /// `motion_profile`
    /// existed replays with the values its run had; one that names the keys keeps them.
    #[test]
    fn a_schedule_recorded_before_a_key_replays_as_its_run_had_it() {
        use crate::physics::params::{MotionProfile, ObjectColliders, SimFrame};
        let mut recorded = serde_json::to_value(RunConfig::default()).expect("schedule as JSON");
        let physics = recorded["shake_test"]["physics"].as_object_mut().expect("a table");
        physics.remove("hold_through_squeeze");
        physics.remove("object_colliders");
        physics.remove("frame");
        physics.remove("motion_profile");
        let older: RunConfig = serde_json::from_value(as_its_run_had_it(recorded.clone())).expect("parses");
        assert!(
            !older.shake_test.physics.hold_through_squeeze,
            "recorded without the key"
        );
        assert_eq!(older.shake_test.physics.object_colliders, ObjectColliders::Compound);
        assert_eq!(older.shake_test.physics.frame, SimFrame::World);
        assert_eq!(older.shake_test.physics.motion_profile, MotionProfile::Sine);
        recorded["shake_test"]["physics"]["hold_through_squeeze"] = true.into();
        recorded["shake_test"]["physics"]["object_colliders"] = "per_part".into();
        recorded["shake_test"]["physics"]["frame"] = "hands".into();
        recorded["shake_test"]["physics"]["motion_profile"] = "smooth".into();
        let newer: RunConfig = serde_json::from_value(as_its_run_had_it(recorded)).expect("parses");
        assert!(newer.shake_test.physics.hold_through_squeeze, "recorded with the key");
        assert_eq!(newer.shake_test.physics.object_colliders, ObjectColliders::PerPart);
        assert_eq!(newer.shake_test.physics.frame, SimFrame::Hands);
        assert_eq!(newer.shake_test.physics.motion_profile, MotionProfile::Smooth);
    }
}
