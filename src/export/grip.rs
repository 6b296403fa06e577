//! The grip settings an exported scene needs (grip-model.md): how the hands hold the object,
//! the servo gains and limits, the mass of links without an `<inertial>` and the wrist, as the run's
//! `[shake_test]` section ([`ShakeTestParams`]) set them. The scene reads them from that struct;
//! the protocol writes them as its `grip` object, under the schedule's key names.

use crate::physics::params::ShakeTestParams;
use serde::ser::{SerializeStruct, Serializer};

/// Writes the grip settings of `p` as the protocol's `grip` object (`serialize_with`).
pub fn serialize_grip<S: Serializer>(p: &ShakeTestParams, s: S) -> Result<S::Ok, S::Error> {
    let mut grip = s.serialize_struct("GripParams", 8)?;
    grip.serialize_field("grip", &p.grip)?;
    grip.serialize_field("servo_stiffness", &p.servo_stiffness)?;
    grip.serialize_field("servo_damping", &p.servo_damping)?;
    grip.serialize_field("servo_armature_kg_m2", &p.servo_armature_kg_m2)?;
    grip.serialize_field("effort_scale", &p.effort_scale)?;
    grip.serialize_field("default_effort", &p.default_effort)?;
    grip.serialize_field("default_link_mass_kg", &p.default_link_mass_kg)?;
    grip.serialize_field("wrist", &p.wrist)?;
    grip.end()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::params::Grip;

    #[test]
    fn the_limit_is_the_scaled_urdf_effort_or_the_default() {
        let p = ShakeTestParams {
            effort_scale: 0.5,
            ..ShakeTestParams::default()
        };
        let limit = |e| crate::physics::setup::servo_force_limit(e, p.effort_scale, p.default_effort);
        assert_eq!(limit(30.0), 15.0, "half of effort 30");
        assert_eq!(limit(0.0), 0.5, "default effort 1 when the URDF gives 0");
    }

    /// The protocol's `grip` object carries the eight grip keys of `[shake_test]`, each with the
    /// value the schedule section holds, and nothing else (mujoco_crosscheck.py reads `grip`).
    #[test]
    fn protocol_grip_object_is_the_schedules_grip_keys() {
        let p = ShakeTestParams {
            grip: Grip::Motor,
            servo_stiffness: 7.0,
            default_link_mass_kg: 0.05,
            ..ShakeTestParams::default()
        };
        let written = serialize_grip(&p, serde_json::value::Serializer).unwrap();
        let section = serde_json::to_value(&p).unwrap();
        let keys: Vec<&String> = written.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 8, "grip keys: {keys:?}");
        for key in keys {
            assert_eq!(written[key], section[key], "`{key}` differs from `[shake_test]`");
        }
        assert_eq!(written["grip"], "motor");
    }
}
