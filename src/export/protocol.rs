//! The replay protocol written beside a scene (`<scene>.protocol.json`): what a simulator must
//! drive and measure to repeat bimanus's shake test on the scene, and bimanus's own verdict.

use super::mjcf::{self, ActuatorTargets, DrivenBody, JointValues, MjcfScene};
use crate::physics::params::ShakeTestParams;
use crate::physics::ShakeParams;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Format tag of the protocol file.
pub const PROTOCOL_FORMAT: &str = "bimanus-mjcf-protocol/1";

/// The MuJoCo settings the scene's `<option>` and geoms use.
#[derive(Clone, Debug, Serialize)]
pub struct MujocoSettings {
    pub timestep_s: f32,
    pub cone: &'static str,
    pub impratio: f32,
    pub condim: u32,
    pub integrator: &'static str,
}

impl Default for MujocoSettings {
    fn default() -> Self {
        Self {
            timestep_s: mjcf::TIMESTEP_S,
            cone: mjcf::CONE,
            impratio: mjcf::IMPRATIO,
            condim: mjcf::CONDIM,
            integrator: mjcf::INTEGRATOR,
        }
    }
}

/// One phase's slip as bimanus measured it (NaN, written as null, for phases not run).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseVerdict {
    pub name: String,
    pub max_translation_m: f32,
    pub max_rotation_rad: f32,
}

/// bimanus's shake-test outcome of the pair, from the pairs table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    pub tested: bool,
    pub passed: bool,
    pub max_translation_m: f32,
    pub max_rotation_rad: f32,
    pub phases: Vec<PhaseVerdict>,
}

/// Everything a replay of the scene needs.
///
/// Protocol: set keyframe `grasp`; for `shake.seat_s`, before every step put the object back
/// at its start pose at rest (gravity compensated) with the actuators and driven bodies at
/// `grasp`, then release it at rest; over `shake.squeeze_s` ramp every actuator's target and
/// every driven body's pose linearly (rotations by slerp) from `grasp` to `squeezed` (with
/// `shake.hold_through_squeeze`, holding the object the same way before every step of the
/// ramp and releasing it at rest at its end), then
/// hold for `shake.settle_s`, measuring the object's pose in the world (the hands' frame
/// before they move); then each phase of `shake.phases` moves every driven body to
/// `Motion(offset) * squeezed` with `offset = amplitude sin(2 pi f t)` (`shake.motion_profile`
/// `sine`) or `amplitude sin(2 pi f t) |sin(2 pi f t)|` (`smooth`), measuring the object in
/// the moved frame relative to its post-settle pose. Slip = translation and rotation angle of
/// that relative pose; the pair passes when no phase exceeds `shake.max_translation_m` or
/// `shake.max_rotation_rad`, and stops, failed, once it passes either threshold
/// (`shake.stop_at_verdict`), or else once the translation exceeds
/// `shake.abort_factor * shake.max_translation_m`.
#[derive(Clone, Debug, Serialize)]
pub struct Protocol {
    pub format: &'static str,
    pub pair_id: String,
    pub object_id: String,
    /// The scene file, relative to this file's folder.
    pub scene: String,
    pub object_body: &'static str,
    pub mujoco: MujocoSettings,
    /// The grip settings of `[shake_test]` (grip kind, servos, default link mass).
    #[serde(serialize_with = "super::grip::serialize_grip")]
    pub grip: ShakeTestParams,
    /// The shake test's protocol and thresholds, as the run's schedule set them.
    pub shake: ShakeParams,
    /// Position servos in ctrl order.
    pub actuators: Vec<ActuatorTargets>,
    /// Bodies the replay moves: before each step, set the free joint's qpos to the body's
    /// pose on its path and its qvel to the velocity that reaches the next pose in one step.
    pub driven: Vec<DrivenBody>,
    /// Hinge and slide joints in qpos order, after the object's free joint.
    pub joints: Vec<JointValues>,
    pub bimanus: Verdict,
}

impl Protocol {
    /// The protocol of `scene` for `pair_id`, written beside the scene file `scene_path`.
    pub fn new(
        pair_id: &str,
        scene: &MjcfScene,
        scene_path: &Path,
        grip: &ShakeTestParams,
        shake: &ShakeParams,
        verdict: Verdict,
    ) -> Self {
        Self {
            format: PROTOCOL_FORMAT,
            pair_id: pair_id.to_string(),
            object_id: crate::dataset::recorded::object_of_pair(pair_id).to_string(),
            scene: scene_path
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            object_body: mjcf::OBJECT_BODY,
            mujoco: MujocoSettings::default(),
            grip: grip.clone(),
            shake: shake.clone(),
            actuators: scene.actuators.clone(),
            driven: scene.driven.clone(),
            joints: scene.joints.clone(),
            bimanus: verdict,
        }
    }
}

/// Where the protocol of the scene at `scene_path` goes: `scene.xml` -> `scene.protocol.json`.
pub fn protocol_path(scene_path: &Path) -> PathBuf {
    let stem = scene_path
        .file_stem()
        .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    scene_path.with_file_name(format!("{stem}.protocol.json"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_protocol_sits_beside_the_scene() {
        assert_eq!(
            protocol_path(Path::new("out/scene.xml")),
            PathBuf::from("out/scene.protocol.json")
        );
        assert_eq!(protocol_path(Path::new("p")), PathBuf::from("p.protocol.json"));
    }
}
