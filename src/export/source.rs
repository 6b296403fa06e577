//! One pair of a written dataset, rebuilt as its run saw it: the recorded schedule, the hands
//! from the recorded hand files, the object through the same preparation with the same seed,
//! and the pair's poses from the grasps table; then written as an MJCF scene and its protocol.

use super::mjcf::{build_scene, MjcfScene, SceneHand, SceneObject, SceneSettings};
use super::protocol::{protocol_path, PhaseVerdict, Protocol, Verdict};
use crate::dataset::read::Table;
use crate::dataset::recorded::object_of_pair;
use crate::error::{Error, Result};
use crate::hand::HandPose;
use crate::hand::Side;
use crate::object::PreparedObject;
use crate::physics::params::ShakeTestParams;
use crate::physics::setup::{
    colliders_near_object, in_shake_frame, phase_names, push_shake_bodies, shake_hulls, shake_object, squeezed_pose,
};
use crate::physics::{ShakeBody, ShakeObject};
use crate::replay::{pair_row, RecordedRun};
use std::path::{Path, PathBuf};

/// A dataset opened for scene export and shake re-runs: the recorded run, whose schedule a
/// caller may override.
pub struct PairSource {
    run: RecordedRun,
}

impl PairSource {
    /// Reads the manifest of the dataset at `dir`, its schedule, and loads the hands it names.
    pub fn open(dir: &Path) -> Result<Self> {
        Ok(Self {
            run: RecordedRun::open(dir)?,
        })
    }

    /// Everything one pair's shake test is built from, as the run had it.
    fn load_pair(&self, pair_id: &str) -> Result<LoadedPair> {
        let recorded = self.run.object(object_of_pair(pair_id), pair_id)?;
        let row = pair_row(&recorded.pairs, pair_id)?;
        let poses = self.run.pair_poses(&recorded, row)?;
        let verdict = pair_verdict(
            &recorded.pairs,
            row,
            &phase_names(&self.run.schedule.shake_test.physics),
        )?;
        Ok(LoadedPair {
            object: recorded.object,
            poses,
            verdict,
        })
    }

    /// The scene of pair `pair_id` and its protocol (whose `scene` names `scene_path`).
    pub fn scene(&self, pair_id: &str, scene_path: &Path) -> Result<(MjcfScene, Protocol)> {
        let LoadedPair { object, poses, verdict } = self.load_pair(pair_id)?;
        let st = &self.run.schedule.shake_test;
        let mut hand_poses = Vec::new();
        for (side, grasp) in poses {
            let hand = self.run.hands.hand(side);
            let squeezed = squeezed_pose(hand, &grasp, st.squeeze_rad, st.palm_squeeze_m);
            let mut at_grasp = Vec::new();
            hand.world_from_links(&grasp.world_from_palm, &grasp.joints, &mut at_grasp);
            let colliders = colliders_near_object(hand, &at_grasp, &object, st.link_margin_m);
            // The scene is in the shake test's frame, the centre of mass at its origin.
            let in_scene = |p: HandPose| HandPose {
                world_from_palm: in_shake_frame(&object, p.world_from_palm),
                ..p
            };
            hand_poses.push((side, in_scene(grasp), in_scene(squeezed), colliders));
        }
        let hands: Vec<SceneHand> = hand_poses
            .iter()
            .map(|(side, grasp, squeezed, colliders)| SceneHand {
                name: side.as_str(),
                hand: self.run.hands.hand(*side),
                grasp,
                squeezed,
                colliders,
            })
            .collect();
        let hulls = shake_hulls(&object, st.object_shape);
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
        let shake_object = shake_object(&object, params.object_shape).map_err(|e| Error::Export {
            path: self.run.dataset.marker_file(object_of_pair(pair_id)),
            message: e.to_string(),
        })?;
        let mut bodies = Vec::new();
        for (side, grasp) in &poses {
            push_shake_bodies(self.run.hands.hand(*side), grasp, &object, params, &mut bodies);
        }
        Ok(PairShakeInputs {
            object: shake_object,
            bodies,
            recorded: verdict,
        })
    }

    /// The `[shake_test]` section the run recorded.
    pub fn shake_params(&self) -> &ShakeTestParams {
        &self.run.schedule.shake_test
    }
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
    poses: [(Side, HandPose); 2],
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
        source.run.schedule.shake_test.grip = kind;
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
