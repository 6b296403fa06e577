//! The grip settings an exported scene needs (grip-model.md): how the hands hold the object,
//! the servo gains and limits, and the mass of links without an `<inertial>`.
//!
//! They are read from the dataset's recorded `[shake_test]` section by key, each with its
//! documented default where the section lacks it, so a scene can be exported from datasets
//! written before or after the keys existed.

use serde::{Deserialize, Serialize};

/// How the hands hold the object in the shake test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripKind {
    /// The root link follows the hands' motion; every other joint is a torque-limited PD servo.
    Motor,
    /// Every link is a kinematic body driven from the grasp pose to the squeezed pose.
    Kinematic,
}

/// The grip model's parameters, as the schedule states them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GripParams {
    pub grip: GripKind,
    /// Servo stiffness (N m/rad, or N/m for prismatic joints).
    pub servo_stiffness: f32,
    /// Servo damping (N m s/rad, or N s/m).
    pub servo_damping: f32,
    /// Torque limit = `effort_scale` * the URDF `<limit effort>`.
    pub effort_scale: f32,
    /// The effort used where the URDF gives 0 (N m or N).
    pub default_effort: f32,
    /// Mass of a link without an `<inertial>` (kg); its inertia is a 1 cm solid sphere's.
    pub default_link_mass_kg: f32,
}

impl Default for GripParams {
    fn default() -> Self {
        Self {
            grip: GripKind::Motor,
            servo_stiffness: 5.0,
            servo_damping: 0.2,
            effort_scale: 1.0,
            default_effort: 1.0,
            default_link_mass_kg: 0.02,
        }
    }
}

/// Radius of the solid sphere whose inertia a link without an `<inertial>` gets (m).
pub const DEFAULT_LINK_RADIUS_M: f32 = 0.01;

impl GripParams {
    /// The grip keys of a recorded `[shake_test]` section (JSON), defaults where absent.
    /// A key is looked up in the section and then in its `physics` table.
    pub fn from_shake_test(section: &serde_json::Value) -> Result<Self, String> {
        let d = Self::default();
        let find = |key: &str| section.get(key).or_else(|| section.get("physics")?.get(key));
        let number = |key: &str, default: f32| -> Result<f32, String> {
            match find(key) {
                None => Ok(default),
                Some(v) => v
                    .as_f64()
                    .map(|x| x as f32)
                    .filter(|x| x.is_finite() && *x >= 0.0)
                    .ok_or_else(|| format!("`shake_test.{key}` = {v} is not a non-negative number")),
            }
        };
        let grip = match find("grip") {
            None => d.grip,
            Some(v) => serde_json::from_value(v.clone())
                .map_err(|_| format!("`shake_test.grip` = {v}: expected \"motor\" or \"kinematic\""))?,
        };
        Ok(Self {
            grip,
            servo_stiffness: number("servo_stiffness", d.servo_stiffness)?,
            servo_damping: number("servo_damping", d.servo_damping)?,
            effort_scale: number("effort_scale", d.effort_scale)?,
            default_effort: number("default_effort", d.default_effort)?,
            default_link_mass_kg: number("default_link_mass_kg", d.default_link_mass_kg)?,
        })
    }

    /// The force (or torque) limit of a joint whose URDF effort is `urdf_effort`.
    pub fn force_limit(&self, urdf_effort: f32) -> f32 {
        let effort = if urdf_effort > 0.0 {
            urdf_effort
        } else {
            self.default_effort
        };
        self.effort_scale * effort
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn absent_keys_take_the_documented_defaults() {
        let p = GripParams::from_shake_test(&json!({"squeeze_rad": 0.1})).unwrap();
        assert_eq!(p, GripParams::default(), "empty section");
        assert_eq!((p.servo_stiffness, p.servo_damping), (5.0, 0.2));
    }

    #[test]
    fn present_keys_are_read_from_the_section_or_its_physics_table() {
        let section = json!({"grip": "kinematic", "servo_stiffness": 12.5, "physics": {"effort_scale": 0.5}});
        let p = GripParams::from_shake_test(&section).unwrap();
        assert_eq!(p.grip, GripKind::Kinematic);
        assert_eq!(p.servo_stiffness, 12.5);
        assert_eq!(p.effort_scale, 0.5);
        assert_eq!(p.force_limit(30.0), 15.0, "half of effort 30");
        assert_eq!(p.force_limit(0.0), 0.5, "default effort 1 when the URDF gives 0");
    }

    #[test]
    fn a_bad_value_names_its_key() {
        let e = GripParams::from_shake_test(&json!({"servo_damping": -1.0})).unwrap_err();
        assert!(e.contains("shake_test.servo_damping"), "{e}");
        let e = GripParams::from_shake_test(&json!({"grip": "glue"})).unwrap_err();
        assert!(e.contains("shake_test.grip") && e.contains("motor"), "{e}");
    }
}
