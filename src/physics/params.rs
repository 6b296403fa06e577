//! Stage 10's parameters, all in one place: `[shake_test]` (the grip and its servos),
//! `[shake_test.wrist]` ([`Wrist`]) and `[shake_test.physics]` (the rapier world and protocol,
//! [`ShakeParams`]). Each is validated once, when the schedule is loaded, and every message
//! names its TOML key.

use crate::math::{Pose, Quat, Vec3};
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
    pub wrist: Wrist,
    /// The rapier world and protocol.
    pub physics: ShakeParams,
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
            palm_squeeze_m: 0.0,
            link_margin_m: 0.005,
            object_shape: ObjectShape::Hulls,
            grip: Grip::Motor,
            servo_stiffness: 20.0,
            servo_damping: 0.2,
            servo_armature_kg_m2: 1e-3,
            effort_scale: 1.0,
            default_effort: 1.0,
            default_link_mass_kg: 0.02,
            wrist: Wrist::default(),
            physics: ShakeParams::default(),
        }
    }
}

impl ShakeTestParams {
    /// Checks every value's range, the wrist's and the rapier world's (`physics.*`) included;
    /// the message names the key (`shake_test.*`).
    pub fn validate(&self) -> ParamResult {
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
        ];
        for (key, v, lo, hi) in ranges {
            in_range(&format!("shake_test.{key}"), v, lo, hi)?;
        }
        self.wrist.validate()?;
        if self.wrist.compliant && self.grip == Grip::Kinematic {
            return Err(InvalidParam(
                "`shake_test.wrist.compliant = true` needs `shake_test.grip = \"motor\"`: the kinematic grip has no \
                 hand root to hold by a wrist; set the grip to motor or the wrist's `compliant` to false"
                    .to_string(),
            ));
        }
        self.physics.validate()
    }
}

/// The arm that holds each hand root in the motor grip (`[shake_test.wrist]`): rigid (the palm
/// follows its path exactly, with unbounded force), or a six-axis PD spring between the path and
/// the palm, each axis's force or torque bounded. A rigid palm driven a few millimetres into the
/// object presses it, and the fingers it carries, with whatever force the engine's contact
/// stiffness gives; a compliant one with the spring's.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Wrist {
    /// Hold the palm by the spring (true) or rigidly on its path (false, the default).
    pub compliant: bool,
    /// Translational stiffness per axis of the palm frame (N/m; default 2000).
    pub stiffness_n_m: f32,
    /// Translational damping per axis (N s/m; default 50).
    pub damping_n_s_m: f32,
    /// Largest force per axis (N; default 100).
    pub max_force_n: f32,
    /// Rotational stiffness per axis (N m/rad; default 50).
    pub angular_stiffness_n_m_rad: f32,
    /// Rotational damping per axis (N m s/rad; default 0.5).
    pub angular_damping_n_m_s_rad: f32,
    /// Largest torque per axis (N m; default 10).
    pub max_torque_n_m: f32,
}

impl Default for Wrist {
    fn default() -> Self {
        Wrist {
            compliant: false,
            stiffness_n_m: 2000.0,
            damping_n_s_m: 50.0,
            max_force_n: 100.0,
            angular_stiffness_n_m_rad: 50.0,
            angular_damping_n_m_s_rad: 0.5,
            max_torque_n_m: 10.0,
        }
    }
}

impl Wrist {
    /// The gains and limit of one axis (0-2 translations, 3-5 rotations about the palm's axes).
    pub fn axis(&self, axis: usize) -> (f32, f32, f32) {
        if axis < 3 {
            (self.stiffness_n_m, self.damping_n_s_m, self.max_force_n)
        } else {
            (
                self.angular_stiffness_n_m_rad,
                self.angular_damping_n_m_s_rad,
                self.max_torque_n_m,
            )
        }
    }
}

impl Wrist {
    /// Checks every gain and limit (`shake_test.wrist.*`).
    pub fn validate(&self) -> ParamResult {
        let ranges = [
            ("stiffness_n_m", self.stiffness_n_m, 0.0, 1e7),
            ("damping_n_s_m", self.damping_n_s_m, 0.0, 1e6),
            ("max_force_n", self.max_force_n, 0.0, 1e5),
            ("angular_stiffness_n_m_rad", self.angular_stiffness_n_m_rad, 0.0, 1e6),
            ("angular_damping_n_m_s_rad", self.angular_damping_n_m_s_rad, 0.0, 1e4),
            ("max_torque_n_m", self.max_torque_n_m, 0.0, 1e4),
        ];
        for (key, v, lo, hi) in ranges {
            in_range(&format!("shake_test.wrist.{key}"), v, lo, hi)?;
        }
        Ok(())
    }
}

/// Rapier's friction models, by name in schedules.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModelName {
    /// One friction constraint per group of four contacts plus a twist constraint.
    Simplified,
    /// One Coulomb friction cone per contact point.
    Coulomb,
}

/// How the object's convex parts enter rapier.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObjectColliders {
    /// One collider per part, each with its share of the mass by volume: a link touching two
    /// parts gets a contact pair with each, as MuJoCo's geoms do.
    PerPart,
    /// One compound collider: rapier merges the parts' contact manifolds whose normals are
    /// parallel into solver clusters.
    Compound,
}

/// The frame rapier simulates the shake test in.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SimFrame {
    /// The hands' frame, where the palms stand still and the shake moves the object by the
    /// frame's inertial forces and turning gravity: the finger chains then hang from fixed
    /// roots, whose six degrees of freedom leave rapier's per-substep mass matrices. Used for
    /// the motor grip with a rigid wrist and no palm squeeze; other grips simulate in the world.
    Hands,
    /// The world, where driven roots carry the finger chains along the shake.
    World,
}

/// What the hands do after squeeze and settle.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShakeMode {
    /// Move both hands together through [`ShakeParams::phases`].
    Shake,
    /// Hold the hands still and point gravity along +x, -x, +y, -y, +z, -z in turn
    /// (DexGraspNet style), each from the post-settle state.
    GravitySixDirections,
}

/// Rigid motion of both hands during one shake phase, along or about a world axis through the
/// object's initial centre of mass.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// Translate along world x.
    TranslateX,
    /// Translate along world y.
    TranslateY,
    /// Translate along world z.
    TranslateZ,
    /// Rotate about the world x axis through the origin.
    RotateX,
    /// Rotate about the world y axis through the origin.
    RotateY,
    /// Rotate about the world z axis through the origin.
    RotateZ,
}

impl Motion {
    /// The hands' pose at `offset` (metres or radians) along or about the motion's axis.
    pub(crate) fn world_from_hands(self, offset: f32) -> Pose {
        match self {
            Motion::TranslateX => Pose::from_translation(Vec3::X * offset),
            Motion::TranslateY => Pose::from_translation(Vec3::Y * offset),
            Motion::TranslateZ => Pose::from_translation(Vec3::Z * offset),
            Motion::RotateX => Pose::from_rotation(Quat::from_rotation_x(offset)),
            Motion::RotateY => Pose::from_rotation(Quat::from_rotation_y(offset)),
            Motion::RotateZ => Pose::from_rotation(Quat::from_rotation_z(offset)),
        }
    }
}

/// The path of a shake phase between its zero crossings, as an offset `amplitude * profile(2 pi
/// frequency_hz t)`.
#[derive(Deserialize, Serialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MotionProfile {
    /// `sin(w t)`: the hands start and end every phase at their peak speed `amplitude * w`, a
    /// velocity step that the grip has to absorb within one time step, as an impulse whose
    /// effect depends on the engine's contact compliance.
    Sine,
    /// `sin(w t) |sin(w t)|`: the same amplitude, frequency and zero crossings, but at rest at
    /// every crossing, so at both ends of a phase; the speed peaks at `amplitude * w`, as the
    /// sine's, and the acceleration, finite everywhere, at `2 amplitude w^2`.
    Smooth,
}

impl MotionProfile {
    /// The offset, as a share of the amplitude, at phase angle `angle` (`2 pi f t`).
    pub fn at(self, angle: f32) -> f32 {
        let s = angle.sin();
        match self {
            MotionProfile::Sine => s,
            MotionProfile::Smooth => s * s.abs(),
        }
    }
}

/// One shake phase: the hands follow `amplitude * profile(2 pi frequency_hz t)` for `duration_s`
/// ([`MotionProfile`]).
#[derive(Deserialize, Serialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShakePhase {
    /// Name reported in [`PhaseResult::name`].
    pub name: String,
    /// Axis and kind of the motion.
    pub motion: Motion,
    /// Peak offset: metres for translations, radians for rotations.
    pub amplitude: f32,
    /// Frequency of the profile's sinusoid.
    pub frequency_hz: f32,
    /// Length of the phase; must hold a whole number of half cycles so the hands end where they
    /// started.
    pub duration_s: f32,
}

impl ShakePhase {
    fn new(name: &str, motion: Motion, amplitude: f32) -> Self {
        ShakePhase {
            name: name.to_string(),
            motion,
            amplitude,
            frequency_hz: 2.0,
            duration_s: 0.25,
        }
    }
}

/// Settings of the shake test; every field has a default, so a config may name only a few.
#[derive(Deserialize, Serialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShakeParams {
    /// Coulomb friction coefficient between links and object (default 1.0).
    pub friction: f32,
    /// Simulation step (default 1/120 s).
    pub timestep_s: f32,
    /// Solver substeps per step, rapier's `num_solver_iterations` (default 4: substeps, not
    /// iterations, are what brings a grip's verdict to converge; docs/shake-test.md).
    pub substeps: usize,
    /// PGS iterations per substep, rapier's `num_internal_pgs_iterations` (default 4).
    pub solver_iterations: usize,
    /// Natural frequency of rapier's soft contacts (default 30 Hz, rapier's own).
    pub contact_frequency_hz: f32,
    /// Damping ratio of the soft contacts (default 1, critical; rapier's own is 10).
    pub contact_damping_ratio: f32,
    /// Rapier's friction model (default coulomb): `coulomb` solves one friction cone per
    /// contact point, as MuJoCo's `condim = 3`; `simplified` (rapier's default) one per
    /// manifold plus a twist constraint that resists turning about the contact normal.
    pub friction_model: FrictionModelName,
    /// How the object's parts enter rapier (default `per_part`); `compound` converged less
    /// on multi-part objects (docs/shake-test.md).
    pub object_colliders: ObjectColliders,
    /// The frame rapier simulates in (default `hands`: the same motion, without the cost of
    /// driving the finger chains' roots; docs/shake-test.md).
    pub frame: SimFrame,
    /// Solve friction in rapier's biased (penetration-correcting) pass too (default false). Its
    /// friction bound then includes the push-out impulse, which holds grasps MuJoCo drops. The
    /// kinematic grip, whose squeeze is all push-out, needs it: without it the bundled pairs'
    /// median settle rotation is 0.16 rad against 0.10 (schedules/kinematic_grip.toml sets it).
    pub friction_in_bias_pass: bool,
    /// Fastest speed at which a penetration is pushed apart (default 0.2 m/s; rapier's own is
    /// 3 m/s). Grasps start up to a few millimetres inside the object, and a fast push-out
    /// throws the object or light fingers off.
    pub max_corrective_velocity_m_s: f32,
    /// Magnitude of gravity, along -z in shake mode (default 9.81 m/s^2).
    pub gravity_m_s2: f32,
    /// Time the object is held at its start pose before the squeeze, while the servo fingers,
    /// driven to the grasp, give way to its contacts (default 0 s, off). Grasps start up to a
    /// few millimetres inside the object; seated, such a finger has settled against its servo
    /// before the object can move, instead of throwing it with a push-out whose violence
    /// depends on the engine's contact stiffness.
    pub seat_s: f32,
    /// Hold the object the same way through the squeeze (default true): the servos ramp to the
    /// squeezed targets and build their force-limited grip while the object stays put, as on a
    /// support; it is released at rest once the grip is made. Without the hold the object falls
    /// until the squeeze closes on it, and how far depends on each engine's contact stiffness
    /// at the grasp's first touch (docs/shake-test.md).
    pub hold_through_squeeze: bool,
    /// Time over which links move from grasp to squeezed pose, gravity on (default 0.1 s).
    pub squeeze_s: f32,
    /// Time the links are held at the squeezed pose before shaking (default 0.25 s).
    pub settle_s: f32,
    /// Shake the hands, or turn gravity in six directions (default shake).
    pub mode: ShakeMode,
    /// The path of every shake phase (default `smooth`: at rest where each phase starts and
    /// ends, so a verdict does not hang on how an engine absorbs a velocity step;
    /// docs/shake-test.md).
    pub motion_profile: MotionProfile,
    /// Shake phases run in order in [`ShakeMode::Shake`] (default: translate x, y, z by 0.02 m,
    /// then rotate x, y, z by 0.2 rad, each at 2 Hz for 0.25 s (one half period)).
    pub phases: Vec<ShakePhase>,
    /// Duration of each gravity direction in [`ShakeMode::GravitySixDirections`] (default 0.5 s).
    pub gravity_direction_s: f32,
    /// Largest allowed slip of the object's centre of mass relative to the hands (default 0.02 m).
    pub max_translation_m: f32,
    /// Largest allowed rotation of the object relative to the hands (default 0.3 rad).
    pub max_rotation_rad: f32,
    /// The test stops early, failed, once the slip exceeds this many times
    /// `max_translation_m` (default 10); used when `stop_at_verdict` is off.
    pub abort_factor: f32,
    /// Stop a test, failed, as soon as its slip passes `max_translation_m` or its rotation
    /// `max_rotation_rad`: the verdict can no longer change (default true). The maxima of a
    /// failed pair are then the values when it stopped.
    pub stop_at_verdict: bool,
}

impl Default for ShakeParams {
    fn default() -> Self {
        ShakeParams {
            friction: 1.0,
            timestep_s: 1.0 / 120.0,
            substeps: 4,
            solver_iterations: 4,
            contact_frequency_hz: 30.0,
            contact_damping_ratio: 1.0,
            friction_model: FrictionModelName::Coulomb,
            object_colliders: ObjectColliders::PerPart,
            frame: SimFrame::Hands,
            friction_in_bias_pass: false,
            max_corrective_velocity_m_s: 0.2,
            gravity_m_s2: 9.81,
            seat_s: 0.0,
            hold_through_squeeze: true,
            squeeze_s: 0.1,
            settle_s: 0.25,
            mode: ShakeMode::Shake,
            motion_profile: MotionProfile::Smooth,
            phases: vec![
                ShakePhase::new("translate_x", Motion::TranslateX, 0.02),
                ShakePhase::new("translate_y", Motion::TranslateY, 0.02),
                ShakePhase::new("translate_z", Motion::TranslateZ, 0.02),
                ShakePhase::new("rotate_x", Motion::RotateX, 0.2),
                ShakePhase::new("rotate_y", Motion::RotateY, 0.2),
                ShakePhase::new("rotate_z", Motion::RotateZ, 0.2),
            ],
            gravity_direction_s: 0.5,
            max_translation_m: 0.02,
            max_rotation_rad: 0.3,
            abort_factor: 10.0,
            stop_at_verdict: true,
        }
    }
}

impl ShakeParams {
    /// Checks every field of `[shake_test.physics]` and names the first bad one by its key.
    pub fn validate(&self) -> ParamResult {
        let key = |k: &str| format!("shake_test.physics.{k}");
        let ranges = [
            ("friction", self.friction, 0.0, 10.0),
            ("timestep_s", self.timestep_s, 1e-4, 0.1),
            ("contact_frequency_hz", self.contact_frequency_hz, 1.0, 1e4),
            ("contact_damping_ratio", self.contact_damping_ratio, 0.0, 100.0),
            (
                "max_corrective_velocity_m_s",
                self.max_corrective_velocity_m_s,
                1e-4,
                100.0,
            ),
            ("gravity_m_s2", self.gravity_m_s2, 0.0, 100.0),
            ("seat_s", self.seat_s, 0.0, 10.0),
            ("squeeze_s", self.squeeze_s, 0.0, 10.0),
            ("settle_s", self.settle_s, 0.0, 10.0),
            ("gravity_direction_s", self.gravity_direction_s, 1e-3, 10.0),
            ("max_translation_m", self.max_translation_m, 1e-4, 1.0),
            ("max_rotation_rad", self.max_rotation_rad, 1e-4, 3.2),
            ("abort_factor", self.abort_factor, 1.0, 1000.0),
        ];
        for (k, v, lo, hi) in ranges {
            in_range(&key(k), v, lo, hi)?;
        }
        in_range_int(&key("substeps"), self.substeps, 1, 64)?;
        in_range_int(&key("solver_iterations"), self.solver_iterations, 1, 64)?;
        in_range_int(&key("phases (count)"), self.phases.len(), 0, 64)?;
        for (i, phase) in self.phases.iter().enumerate() {
            let key = |k: &str| format!("shake_test.physics.phases[{i}].{k}");
            if phase.name.is_empty() {
                return Err(InvalidParam(format!("`{}` must not be empty", key("name"))));
            }
            in_range(&key("amplitude"), phase.amplitude, -1.0, 1.0)?;
            in_range(&key("frequency_hz"), phase.frequency_hz, 0.01, 100.0)?;
            in_range(&key("duration_s"), phase.duration_s, 1e-3, 10.0)?;
            let half_cycles = 2.0 * phase.frequency_hz * phase.duration_s;
            if (half_cycles - half_cycles.round()).abs() > 1e-3 {
                return Err(InvalidParam(format!(
                    "`{}` must hold a whole number of half cycles (2 * frequency_hz * duration_s an integer), \
                     got {} s at {} Hz",
                    key("duration_s"),
                    phase.duration_s,
                    phase.frequency_hz
                )));
            }
        }
        Ok(())
    }

    /// Whole steps of `timestep_s` closest to `duration_s`: the one formula for every part of
    /// the test (seat, squeeze, settle, each phase), whose times are scaled so the last step
    /// lands exactly on the part's end.
    pub fn steps_in(&self, duration_s: f32) -> usize {
        (duration_s / self.timestep_s).round() as usize
    }

    /// Physics substeps one full shake test runs (seat, squeeze, settle and every phase or
    /// gravity direction), counted as the test counts them ([`Self::steps_in`]).
    pub fn total_substeps(&self) -> u64 {
        let moving = match self.mode {
            ShakeMode::Shake => self.phases.iter().map(|ph| self.steps_in(ph.duration_s).max(1)).sum(),
            ShakeMode::GravitySixDirections => 6 * self.steps_in(self.gravity_direction_s).max(1),
        };
        let steps = self.steps_in(self.seat_s) + self.steps_in(self.squeeze_s) + self.steps_in(self.settle_s) + moving;
        steps as u64 * self.substeps as u64
    }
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

    /// Every `[shake_test.physics]` check names its full key, the phases' included.
    #[test]
    fn physics_validate_names_the_bad_key() {
        let cases: [(&str, fn(&mut ShakeParams)); 6] = [
            ("shake_test.physics.timestep_s", |p| p.timestep_s = 0.0),
            ("shake_test.physics.phases[1].frequency_hz", |p| {
                p.phases[1].frequency_hz = -1.0
            }),
            ("shake_test.physics.phases[0].duration_s", |p| {
                p.phases[0].duration_s = 0.3
            }),
            ("shake_test.physics.phases[2].name", |p| p.phases[2].name.clear()),
            ("shake_test.physics.max_rotation_rad", |p| p.max_rotation_rad = f32::NAN),
            ("shake_test.physics.max_corrective_velocity_m_s", |p| {
                p.max_corrective_velocity_m_s = 0.0
            }),
        ];
        assert!(ShakeParams::default().validate().is_ok(), "defaults are valid");
        for (key, break_it) in cases {
            let mut params = ShakeTestParams::default();
            break_it(&mut params.physics);
            let message = params.validate().expect_err(key).0;
            assert!(message.contains(&format!("`{key}`")), "case {key}: {message}");
        }
    }

    /// The step budget counts each part as the protocol does: 0.1 s of squeeze at 1/120 s is
    /// 12 steps, and a phase shorter than a step still takes one.
    #[test]
    fn total_substeps_adds_each_part_rounded_to_whole_steps() {
        let mut p = ShakeParams {
            timestep_s: 0.01,
            seat_s: 0.0,
            squeeze_s: 0.104,
            settle_s: 0.25,
            substeps: 2,
            ..ShakeParams::default()
        };
        p.phases.truncate(2);
        p.phases[1].duration_s = 0.001;
        // 0 + round(10.4) + 25 + (25 + max(round(0.1), 1)) = 10 + 25 + 26 = 61 steps.
        assert_eq!(p.total_substeps(), 61 * 2);
        p.mode = ShakeMode::GravitySixDirections;
        p.gravity_direction_s = 0.5;
        assert_eq!(p.total_substeps(), (10 + 25 + 6 * 50) * 2);
    }

    /// The smooth profile keeps the sine's amplitude, sign and zero crossings, but its slope,
    /// the hands' speed, is zero at every crossing where the sine's is at its peak (checked by
    /// central differences); the sine is unchanged.
    #[test]
    fn the_smooth_profile_is_at_rest_where_the_sine_is_fastest() {
        use std::f32::consts::PI;
        let slope = |p: MotionProfile, a: f32| (p.at(a + 1e-3) - p.at(a - 1e-3)) / 2e-3;
        for crossing in [0.0, PI, 2.0 * PI] {
            assert!(MotionProfile::Smooth.at(crossing).abs() < 1e-6, "offset at {crossing}");
            assert!(
                slope(MotionProfile::Smooth, crossing).abs() < 1e-2,
                "speed at {crossing}"
            );
            assert!(
                slope(MotionProfile::Sine, crossing).abs() > 0.99,
                "sine speed at {crossing}"
            );
        }
        for k in 1..40 {
            let a = k as f32 * 0.157;
            let (sine, smooth) = (MotionProfile::Sine.at(a), MotionProfile::Smooth.at(a));
            assert_eq!(sine, a.sin(), "the sine at {a}");
            assert!(
                smooth.signum() == sine.signum() && smooth.abs() <= sine.abs() + 1e-7,
                "at {a}"
            );
            assert!((smooth - sine * sine.abs()).abs() < 1e-7, "at {a}");
        }
        assert_eq!(MotionProfile::Smooth.at(PI / 2.0), 1.0, "peak at the amplitude");
        assert!((MotionProfile::Smooth.at(1.5 * PI) + 1.0).abs() < 1e-6, "trough");
    }
}
