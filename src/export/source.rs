//! One pair of a written dataset, rebuilt as its run saw it: the recorded schedule, the hands
//! from the recorded hand files, the object through the same preparation with the same seed,
//! and the pair's poses from the grasps table; then written as an MJCF scene and its protocol.

use super::mjcf::{build_scene, MjcfScene, SceneHand, SceneObject, SceneSettings};
use super::protocol::{protocol_path, PhaseVerdict, Protocol, Verdict};
use crate::config::RunConfig;
use crate::dataset::read::{self as data, Table};
use crate::dataset::recorded::{object_of_pair, recorded_hand_pose, resolve_hands_dir};
use crate::dataset::{file_sha256, Dataset, Manifest, Marker};
use crate::error::{Error, Result};
use crate::hand::{HandPair, Side};
use crate::object::prepare::prepare_object_within;
use crate::object::PreparedObject;
use crate::physics::params::{ObjectShape, ShakeTestParams};
use crate::physics::setup::{colliders_near_object, phase_names, push_shake_bodies, shake_object, squeezed_pose};
use crate::physics::{ShakeBody, ShakeObject};
use std::path::{Path, PathBuf};

fn export_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Export {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A dataset opened for scene export: its manifest, schedule, grip settings and hands.
pub struct PairSource {
    dataset: Dataset,
    manifest: Manifest,
    schedule: RunConfig,
    hands: HandPair,
}

impl PairSource {
    /// Reads the manifest of the dataset at `dir`, its schedule, and loads the hands it names.
    pub fn open(dir: &Path) -> Result<Self> {
        let dataset = Dataset::open(dir)?;
        let manifest = data::manifest(dir)?;
        let manifest_path = dir.join(Manifest::file_name(manifest.shard));
        let schedule: RunConfig = serde_json::from_value(manifest.schedule.clone()).map_err(|e| {
            export_err(
                &manifest_path,
                format!(
                    "the recorded schedule does not parse ({e}); export with the bimanus version that wrote it ({})",
                    manifest.version
                ),
            )
        })?;
        let hands = load_recorded_hands(&manifest, &manifest_path, schedule.hands.allow_missing_meshes)?;
        Ok(Self {
            dataset,
            manifest,
            schedule,
            hands,
        })
    }

    /// Everything one pair's shake test is built from, as the run had it.
    fn load_pair(&self, pair_id: &str) -> Result<LoadedPair> {
        let object_id = object_of_pair(pair_id);
        let marker = self.complete_marker(object_id, pair_id)?;
        let file = |t: &str| self.dataset.table_file(t, object_id);
        let pairs = Table::read(&file("pairs"))?;
        let grasps = Table::read(&file("grasps"))?;
        let row = pair_row(&pairs, pair_id)?;
        let object = self.rebuild_object(&marker, &Table::read(&file("objects"))?)?;
        let mut poses = Vec::new();
        for (side, column) in [(Side::Right, "right_grasp_id"), (Side::Left, "left_grasp_id")] {
            let grasp_id = &pairs.strings(column)?[row];
            let g = grasps
                .find("grasp_id", grasp_id)?
                .ok_or_else(|| data::data_err(&grasps.path, format!("no grasp `{grasp_id}` (pair `{pair_id}`)")))?;
            let order = &self.hand_record(side).joint_order;
            poses.push((side, recorded_hand_pose(&grasps, g, self.hands.hand(side), order)?));
        }
        let verdict = pair_verdict(&pairs, row, &phase_names(&self.schedule.shake_test.physics))?;
        Ok(LoadedPair { object, poses, verdict })
    }

    /// The scene of pair `pair_id` and its protocol (whose `scene` names `scene_path`).
    pub fn scene(&self, pair_id: &str, scene_path: &Path) -> Result<(MjcfScene, Protocol)> {
        let LoadedPair { object, poses, verdict } = self.load_pair(pair_id)?;
        let st = &self.schedule.shake_test;
        let mut hand_poses = Vec::new();
        for (side, grasp) in poses {
            let hand = self.hands.hand(side);
            let squeezed = squeezed_pose(hand, &grasp, st.squeeze_rad, st.palm_squeeze_m);
            let mut at_grasp = Vec::new();
            hand.world_from_links(&grasp.world_from_palm, &grasp.joints, &mut at_grasp);
            let colliders = colliders_near_object(hand, &at_grasp, &object, st.link_margin_m);
            hand_poses.push((side, grasp, squeezed, colliders));
        }
        let hands: Vec<SceneHand> = hand_poses
            .iter()
            .map(|(side, grasp, squeezed, colliders)| SceneHand {
                name: side.as_str(),
                hand: self.hands.hand(*side),
                grasp,
                squeezed,
                colliders,
            })
            .collect();
        let hulls = match st.object_shape {
            ObjectShape::Hulls => object.hulls.clone(),
            ObjectShape::ConvexHull => vec![object.mesh.vertices.clone()],
        };
        let settings = SceneSettings {
            grip: st,
            friction: st.physics.friction,
            gravity_m_s2: st.physics.gravity_m_s2,
        };
        let scene_object = SceneObject {
            id: object_of_pair(pair_id),
            hulls: &hulls,
            mass_kg: object.mass_kg,
        };
        let scene = build_scene(&scene_object, &hands, &settings)?;
        let protocol = Protocol::new(pair_id, &scene, scene_path, st, &st.physics, verdict);
        Ok((scene, protocol))
    }

    /// Pair `pair_id`'s shake test as the pipeline builds it, under `params` (the recorded
    /// `[shake_test]` or a user's), with the verdict the run recorded.
    pub fn shake_inputs(&self, pair_id: &str, params: &ShakeTestParams) -> Result<PairShakeInputs> {
        let LoadedPair { object, poses, verdict } = self.load_pair(pair_id)?;
        let shake_object = shake_object(&object, params.object_shape)
            .map_err(|e| export_err(&self.dataset.marker_file(object_of_pair(pair_id)), e.to_string()))?;
        let mut bodies = Vec::new();
        for (side, grasp) in &poses {
            push_shake_bodies(self.hands.hand(*side), grasp, &object, params, &mut bodies);
        }
        Ok(PairShakeInputs {
            object: shake_object,
            bodies,
            recorded: verdict,
        })
    }

    /// The `[shake_test]` section the run recorded.
    pub fn shake_params(&self) -> &ShakeTestParams {
        &self.schedule.shake_test
    }

    fn hand_record(&self, side: Side) -> &crate::dataset::HandRecord {
        match side {
            Side::Right => &self.manifest.hands.right,
            Side::Left => &self.manifest.hands.left,
        }
    }

    /// The marker of the pair's object, or an error naming what is missing.
    fn complete_marker(&self, object_id: &str, pair_id: &str) -> Result<Marker> {
        self.dataset.verify(object_id)?.map_err(|why| {
            export_err(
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
        let marker_path = self.dataset.marker_file(&marker.object_id);
        if file_sha256(&source) != marker.source_sha256 {
            return Err(export_err(
                &marker_path,
                format!(
                    "the object file `{}` the run read is missing or changed since (SHA-256 differs); \
                     run the export from the directory the run started in, with the same object file",
                    source.display()
                ),
            ));
        }
        let loaded = crate::object::load_object_with(&source, self.schedule.object.sample_geometry)?;
        let seed = crate::seed::derive_seed(self.manifest.seed, &marker.object_id, "prepare_object", 0);
        let object = prepare_object_within(loaded, &self.schedule.object, &self.schedule.run, seed)?;
        let recorded = objects.floats("cloud_points")?.first().copied().unwrap_or(f64::NAN);
        if recorded != object.cloud.len() as f64 {
            return Err(export_err(
                &objects.path,
                format!(
                    "the rebuilt object has {} cloud points, the run recorded {recorded}; \
                     export with the bimanus version that wrote the dataset ({})",
                    object.cloud.len(),
                    self.manifest.version
                ),
            ));
        }
        Ok(object)
    }
}

/// The hand pair from the manifest's recorded profile and URDFs, refused when a URDF changed.
fn load_recorded_hands(manifest: &Manifest, manifest_path: &Path, allow_missing: bool) -> Result<HandPair> {
    let profile = PathBuf::from(&manifest.hands.profile);
    let right_urdf = PathBuf::from(&manifest.hands.right.urdf);
    let hands_dir = resolve_hands_dir(&profile, &right_urdf);
    for record in [&manifest.hands.right, &manifest.hands.left] {
        if file_sha256(Path::new(&record.urdf)) != record.urdf_sha256 {
            return Err(export_err(
                manifest_path,
                format!(
                    "hand URDF `{}` is missing or changed since the run (SHA-256 differs); \
                     run the export from the directory the run started in, with the same hand files",
                    record.urdf
                ),
            ));
        }
    }
    HandPair::load(&hands_dir, &profile, allow_missing)
}

/// The row of `pair_id` in an object's pairs table, or an error that shows what ids exist.
fn pair_row(pairs: &Table, pair_id: &str) -> Result<usize> {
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

/// bimanus's shake verdict of one pairs row.
fn pair_verdict(pairs: &Table, row: usize, phases: &[String]) -> Result<Verdict> {
    let translations = pairs.vector("shake_phase_max_translation_m", row)?;
    let rotations = pairs.vector("shake_phase_max_rotation_rad", row)?;
    Ok(Verdict {
        tested: pairs.bools("shake_tested")?[row],
        passed: pairs.bools("shake_passed")?[row],
        max_translation_m: pairs.floats("shake_max_translation_m")?[row] as f32,
        max_rotation_rad: pairs.floats("shake_max_rotation_rad")?[row] as f32,
        phases: phases
            .iter()
            .zip(translations.iter().zip(&rotations))
            .map(|(name, (t, r))| PhaseVerdict {
                name: name.clone(),
                max_translation_m: *t as f32,
                max_rotation_rad: *r as f32,
            })
            .collect(),
    })
}

/// One recorded pair loaded back: its object, its two hand poses and its recorded verdict.
struct LoadedPair {
    object: PreparedObject,
    poses: Vec<(Side, crate::hand::HandPose)>,
    verdict: Verdict,
}

/// A recorded pair's shake test inputs (`bimanus shake`), with the verdict the run recorded.
pub struct PairShakeInputs {
    pub object: ShakeObject,
    pub bodies: Vec<ShakeBody>,
    pub recorded: Verdict,
}

/// What an export wrote.
#[derive(Clone, Debug)]
pub struct ExportSummary {
    pub scene: PathBuf,
    pub protocol: PathBuf,
    pub bodies_with_joints: usize,
    pub actuators: usize,
}

/// Writes pair `pair_id` of the dataset at `dir` as an MJCF scene at `scene_path` and its
/// protocol beside it; `grip` overrides the recorded grip kind.
pub fn export_pair_mjcf(
    dir: &Path,
    pair_id: &str,
    scene_path: &Path,
    grip: Option<crate::physics::params::Grip>,
) -> Result<ExportSummary> {
    let mut source = PairSource::open(dir)?;
    if let Some(kind) = grip {
        source.schedule.shake_test.grip = kind;
    }
    let (scene, protocol) = source.scene(pair_id, scene_path)?;
    if let Some(parent) = scene_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::write(parent, "the scene's folder", e))?;
    }
    let protocol_file = protocol_path(scene_path);
    let json = serde_json::to_vec_pretty(&protocol).expect("protocols serialise");
    crate::dataset::write_file(scene_path, scene.xml.as_bytes(), "the MJCF scene")?;
    crate::dataset::write_file(&protocol_file, &json, "the scene's replay protocol")?;
    Ok(ExportSummary {
        scene: scene_path.to_path_buf(),
        protocol: protocol_file,
        bodies_with_joints: scene.joints.len(),
        actuators: scene.actuators.len(),
    })
}
