//! The grip settings an exported scene needs (grip-model.md): how the hands hold the object,
//! the servo gains and limits, and the mass of links without an `<inertial>`, as the run's
//! `[shake_test]` section set them.

use crate::physics::params::{Grip, ShakeTestParams};
use serde::Serialize;

/// The grip model's parameters, as the schedule states them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GripParams {
    pub grip: Grip,
    /// Servo stiffness (N m/rad, or N/m for prismatic joints).
    pub servo_stiffness: f32,
    /// Servo damping (N m s/rad, or N s/m).
    pub servo_damping: f32,
    /// Reflected rotor inertia per finger joint (MuJoCo `armature`, kg m^2 or kg).
    pub servo_armature_kg_m2: f32,
    /// Torque limit = `effort_scale` * the URDF `<limit effort>`.
    pub effort_scale: f32,
    /// The effort used where the URDF gives 0 (N m or N).
    pub default_effort: f32,
    /// Mass of a body without any `<inertial>` (kg); its inertia is a 1 cm solid sphere's.
    pub default_link_mass_kg: f32,
}

impl Default for GripParams {
    fn default() -> Self {
        Self::from(&ShakeTestParams::default())
    }
}

impl From<&ShakeTestParams> for GripParams {
    fn from(p: &ShakeTestParams) -> Self {
        Self {
            grip: p.grip,
            servo_stiffness: p.servo_stiffness,
            servo_damping: p.servo_damping,
            servo_armature_kg_m2: p.servo_armature_kg_m2,
            effort_scale: p.effort_scale,
            default_effort: p.default_effort,
            default_link_mass_kg: p.default_link_mass_kg,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limit_is_the_scaled_urdf_effort_or_the_default() {
        let p = GripParams {
            effort_scale: 0.5,
            ..GripParams::default()
        };
        let limit = |e| crate::physics::setup::servo_force_limit(e, p.effort_scale, p.default_effort);
        assert_eq!(limit(30.0), 15.0, "half of effort 30");
        assert_eq!(limit(0.0), 0.5, "default effort 1 when the URDF gives 0");
    }
}
