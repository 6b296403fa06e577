//! Stage 10's parameters (`[shake_test]`): the grip, its servos and the rapier world
//! (`[shake_test.physics]`, [`ShakeParams`]).

use super::{ShakeMode, ShakeParams};
use crate::params::{in_range, in_range_int, InvalidParam, ParamResult};
use serde::{Deserialize, Serialize};

/// Which collision shape the object gets in the physics world.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObjectShape {
    /// The hulls the object file ships (URDF wrappers), else the convex hull.
    Hulls,
    /// The convex hull of the whole mesh.
    ConvexHull,
}

/// Stage 10, shake_test.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShakeTestParams {
    /// Run the shake test (false: the pairs table's shake columns are null-valued NaN/false).
    pub enabled: bool,
    /// How far past the grasp the finger joints are driven to squeeze the object (rad).
    pub squeeze_rad: f32,
    /// How far the palms move toward the object to squeeze it (m).
    pub palm_squeeze_m: f32,
    /// Only links whose geometry comes within this distance of the object get colliders (m).
    pub link_margin_m: f32,
    pub object_shape: ObjectShape,
    /// How the hands hold the object: effort-limited finger servos (default: bounded grip forces,
    /// cross-checked against MuJoCo) or kinematic links (the design card's model).
    pub grip: Grip,
    /// Stiffness of each finger joint's position servo (N m/rad; N/m for prismatic joints).
    pub servo_stiffness: f32,
    /// Damping of each finger joint's position servo (N m s/rad; N s/m for prismatic joints).
    pub servo_damping: f32,
    /// Armature of each finger joint: the servo's reflected rotor inertia on the joint's degree
    /// of freedom (kg m^2, or kg for prismatic joints), as MuJoCo's joint `armature`. It keeps
    /// the implicit servo as stiff as `servo_stiffness` on links of a few grams.
    pub servo_armature_kg_m2: f32,
    /// The servos' torque limit is this times the URDF `<limit effort>`.
    pub effort_scale: f32,
    /// Torque limit (N m, or N) for joints whose URDF effort is 0 or missing.
    pub default_effort: f32,
    /// Mass of a link without a URDF `<inertial>` (kg; inertia of a 1 cm solid sphere).
    pub default_link_mass_kg: f32,
    /// The arm holding each hand root in the motor grip (`[shake_test.wrist]`): rigid, the
    /// default, or a compliant, force-limited spring.
    pub wrist: crate::physics::Wrist,
    /// The rapier world and protocol.
    pub physics: crate::physics::ShakeParams,
}

/// How the shake test's hands hold the object.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Grip {
    /// Finger links are dynamic bodies on their URDF joints, each driven toward the squeezed
    /// joint values by a PD servo whose torque is bounded by the joint's effort limit; the hand
    /// roots are kinematic. Grip forces are bounded as a real hand's are.
    Motor,
    /// Every link near the object is a kinematic body driven from the grasp pose to the squeezed
    /// pose: the design card's model; the squeeze's grip force is unbounded.
    Kinematic,
}

impl Default for ShakeTestParams {
    fn default() -> Self {
        Self {
            enabled: true,
            squeeze_rad: 0.1,
            palm_squeeze_m: 0.003,
            link_margin_m: 0.005,
            object_shape: ObjectShape::Hulls,
            grip: Grip::Motor,
            servo_stiffness: 20.0,
            servo_damping: 0.2,
            servo_armature_kg_m2: 1e-3,
            effort_scale: 1.0,
            default_effort: 1.0,
            default_link_mass_kg: 0.02,
            wrist: crate::physics::Wrist::default(),
            physics: crate::physics::ShakeParams::default(),
        }
    }
}

impl ShakeTestParams {
    /// Checks every value's range, the rapier world's (`physics.*`) and each phase's included;
    /// the message names the key (`shake_test.*`).
    pub fn validate(&self) -> ParamResult {
        let p = &self.physics;
        p.validate()
            .map_err(|e| InvalidParam(format!("`shake_test.physics`: {e}")))?;
        let ranges = [
            ("squeeze_rad", self.squeeze_rad, 0.0, 1.0),
            ("palm_squeeze_m", self.palm_squeeze_m, 0.0, 0.05),
            ("link_margin_m", self.link_margin_m, 0.0, 0.5),
            ("servo_stiffness", self.servo_stiffness, 0.0, 1e6),
            ("servo_damping", self.servo_damping, 0.0, 1e6),
            ("servo_armature_kg_m2", self.servo_armature_kg_m2, 0.0, 10.0),
            ("effort_scale", self.effort_scale, 0.0, 1e3),
            ("default_effort", self.default_effort, 0.0, 1e4),
            ("default_link_mass_kg", self.default_link_mass_kg, 1e-6, 100.0),
            ("wrist.stiffness_n_m", self.wrist.stiffness_n_m, 0.0, 1e7),
            ("wrist.damping_n_s_m", self.wrist.damping_n_s_m, 0.0, 1e6),
            ("wrist.max_force_n", self.wrist.max_force_n, 0.0, 1e5),
            (
                "wrist.angular_stiffness_n_m_rad",
                self.wrist.angular_stiffness_n_m_rad,
                0.0,
                1e6,
            ),
            (
                "wrist.angular_damping_n_m_s_rad",
                self.wrist.angular_damping_n_m_s_rad,
                0.0,
                1e4,
            ),
            ("wrist.max_torque_n_m", self.wrist.max_torque_n_m, 0.0, 1e4),
            ("physics.friction", p.friction, 0.0, 10.0),
            ("physics.timestep_s", p.timestep_s, 1e-4, 0.1),
            ("physics.contact_frequency_hz", p.contact_frequency_hz, 1.0, 1e4),
            ("physics.contact_damping_ratio", p.contact_damping_ratio, 0.0, 100.0),
            ("physics.gravity_m_s2", p.gravity_m_s2, 0.0, 100.0),
            ("physics.seat_s", p.seat_s, 0.0, 10.0),
            ("physics.squeeze_s", p.squeeze_s, 0.0, 10.0),
            ("physics.settle_s", p.settle_s, 0.0, 10.0),
            ("physics.gravity_direction_s", p.gravity_direction_s, 1e-3, 10.0),
            ("physics.max_translation_m", p.max_translation_m, 1e-4, 1.0),
            ("physics.max_rotation_rad", p.max_rotation_rad, 1e-4, 3.2),
            ("physics.abort_factor", p.abort_factor, 1.0, 1000.0),
        ];
        for (key, v, lo, hi) in ranges {
            in_range(&format!("shake_test.{key}"), v, lo, hi)?;
        }
        if self.wrist.compliant && self.grip == Grip::Kinematic {
            return Err(InvalidParam(
                "`shake_test.wrist.compliant = true` needs `shake_test.grip = \"motor\"`: the kinematic grip has no \
                 hand root to hold by a wrist; set the grip to motor or the wrist's `compliant` to false"
                    .to_string(),
            ));
        }
        in_range_int("shake_test.physics.substeps", p.substeps, 1, 64)?;
        in_range_int("shake_test.physics.solver_iterations", p.solver_iterations, 1, 64)?;
        in_range_int("shake_test.physics.phases (count)", p.phases.len(), 0, 64)?;
        for (i, phase) in p.phases.iter().enumerate() {
            let key = |k: &str| format!("shake_test.physics.phases[{i}].{k}");
            in_range(&key("amplitude"), phase.amplitude, -1.0, 1.0)?;
            in_range(&key("frequency_hz"), phase.frequency_hz, 0.01, 100.0)?;
            in_range(&key("duration_s"), phase.duration_s, 1e-3, 10.0)?;
        }
        Ok(())
    }
}

/// Physics substeps one shake test runs: squeeze, settle and every phase (or gravity direction).
pub fn shake_substeps(p: &ShakeParams) -> u64 {
    let moving: f32 = match p.mode {
        ShakeMode::Shake => p.phases.iter().map(|ph| ph.duration_s).sum(),
        ShakeMode::GravitySixDirections => 6.0 * p.gravity_direction_s,
    };
    let seconds = (p.seat_s + p.squeeze_s + p.settle_s + moving) as f64;
    (seconds / p.timestep_s as f64).ceil() as u64 * p.substeps as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A compliant wrist needs the motor grip's hand roots; the message names both keys.
    #[test]
    fn a_compliant_wrist_with_the_kinematic_grip_is_refused() {
        let mut p = ShakeTestParams::default();
        p.wrist.compliant = true;
        assert!(p.validate().is_ok(), "motor grip with a compliant wrist");
        p.grip = Grip::Kinematic;
        let message = p.validate().unwrap_err().0;
        assert!(
            message.contains("shake_test.wrist.compliant") && message.contains("shake_test.grip"),
            "{message}"
        );
        p.grip = Grip::Motor;
        p.wrist.max_force_n = -1.0;
        let message = p.validate().unwrap_err().0;
        assert!(message.contains("shake_test.wrist.max_force_n"), "{message}");
    }
}
