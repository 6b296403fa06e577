//! Shake test: the object is a dynamic rapier body held by the hands' bodies. A hand body is
//! either kinematic (driven from its grasp pose to a pose squeezed a little past contact, the
//! design card's model) or a finger link on a motor-driven joint whose torque is bounded by the
//! joint's effort limit (a physical grip). The hands then shake together (or gravity is turned
//! in six directions) and the object's slip relative to the hands decides pass or fail.

use crate::math::{Pose, Quat, Vec3};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::{ConvexPolyhedron, Shape, SharedShape};
use rapier3d::dynamics::{
    CCDSolver, FrictionModel, GenericJoint, GenericJointBuilder, ImpulseJointSet, IntegrationParameters, IslandManager,
    JointAxesMask, JointAxis, MotorModel, MultibodyDofCoupling, MultibodyJointHandle, MultibodyJointSet,
    RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SoftBodySet, SpringCoefficients,
};
use rapier3d::geometry::{
    BroadPhaseBvh, ColliderBuilder, ColliderSet, Group, InteractionGroups, InteractionTestMode, NarrowPhase,
};
use rapier3d::pipeline::{CollisionPipeline, PhysicsPipeline, PhysicsWorld};
use serde::{Deserialize, Serialize};
use std::f32::consts::TAU;

/// Object for the shake test; its frame has the origin at the centre of mass, and world = object
/// frame at t = 0. Its collision shape is built once, so every pair of an object shares it.
#[derive(Clone)]
pub struct ShakeObject {
    /// Total mass of the object; the hulls share it in proportion to their volume.
    pub mass_kg: f32,
    shape: SharedShape,
}

impl std::fmt::Debug for ShakeObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShakeObject")
            .field("mass_kg", &self.mass_kg)
            .finish_non_exhaustive()
    }
}

impl ShakeObject {
    /// The object from convex pieces (each a point cloud in the object frame) and its mass: one
    /// hull is used as it is, several become a compound.
    pub fn new(hulls_object_frame: &[Vec<Vec3>], mass_kg: f32) -> Result<Self, ShakeError> {
        if !(mass_kg.is_finite() && mass_kg > 0.0) {
            return Err(ShakeError::InvalidMass(mass_kg));
        }
        let mut hulls = Vec::with_capacity(hulls_object_frame.len());
        for (index, points) in hulls_object_frame.iter().enumerate() {
            let hull = ConvexPolyhedron::from_convex_hull(points)
                .filter(|h| h.mass_properties(1.0).mass() > 0.0)
                .ok_or(ShakeError::DegenerateHull { index })?;
            hulls.push(SharedShape::new(hull));
        }
        let shape = match hulls.len() {
            0 => return Err(ShakeError::NoHulls),
            1 => hulls.pop().expect("one hull"),
            _ => SharedShape::compound(hulls.into_iter().map(|h| (Pose::IDENTITY, h)).collect()),
        };
        Ok(Self { mass_kg, shape })
    }
}

/// One rigid body of a hand in the shake scene: a link, or links welded by fixed joints.
#[derive(Clone)]
pub struct ShakeBody {
    /// Collision shapes in the body frame (may be empty for a link that only carries a joint).
    pub colliders: Vec<(Pose, SharedShape)>,
    /// Body pose at the grasp (contact), where the squeeze starts.
    pub world_from_body_grasp: Pose,
    /// Body pose squeezed a little past contact; a kinematic body is driven there, a jointed one
    /// gets there only as far as its motor and the object allow.
    pub world_from_body_squeezed: Pose,
    /// How the body moves.
    pub drive: BodyDrive,
}

/// How a hand body moves in the shake test.
#[derive(Clone, Debug)]
pub enum BodyDrive {
    /// Follows its poses exactly: the hand root, or every link of the kinematic grip.
    Kinematic,
    /// A dynamic body hanging from an earlier body of the same slice by a motor-driven joint.
    Joint(ShakeJoint),
    /// A dynamic hand root held on its path by a compliant, force-limited wrist ([`Wrist`]):
    /// what the arm does, pushing the palm only as hard as the spring's deflection says.
    Wrist(WristBody),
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

/// A hand root on a compliant wrist: its mass (the links welded to it, in its frame) and the
/// wrist's gains. Its path is its grasp-to-squeezed poses, moved with the hands.
#[derive(Clone, Debug)]
pub struct WristBody {
    pub mass: MassProperties,
    pub wrist: Wrist,
}

/// A motor-driven revolute or prismatic joint between two shake bodies; its free axis is the
/// x axis of both joint frames.
#[derive(Clone, Debug)]
pub struct ShakeJoint {
    /// Index of the parent body in the slice passed to [`shake_test`]; earlier than the child.
    pub parent: usize,
    /// Joint frame in the parent body's frame.
    pub parent_body_from_joint: Pose,
    /// Joint frame in this body's frame (at joint value 0 the two frames coincide).
    pub body_from_joint: Pose,
    /// Slides along x instead of turning about it.
    pub prismatic: bool,
    /// Joint limits (rad or m); `None` for a continuous joint.
    pub limits: Option<[f32; 2]>,
    /// Servo target at the grasp and once squeezed (rad or m); the target ramps between them.
    pub target_grasp: f32,
    pub target_squeezed: f32,
    /// PD gains of the position servo (N m/rad and N m s/rad, or N/m and N s/m).
    pub stiffness: f32,
    pub damping: f32,
    /// Largest torque (or force) the servo gives: the joint's effort limit.
    pub max_force: f32,
    /// Mass properties of the body, in the body frame.
    pub mass: MassProperties,
    /// Reflected rotor inertia of the servo on this degree of freedom (kg m^2, or kg), MuJoCo's
    /// joint `armature`.
    pub armature: f32,
    /// A mimic joint: held at `multiplier * q_master + offset` of the joint of body `master` by
    /// a coupling constraint (MuJoCo's `<equality><joint>`), with no servo: its gains and
    /// targets are not used.
    pub coupling: Option<Coupling>,
}

impl ShakeJoint {
    /// The servo target at squeeze fraction `squeeze` (0 at the grasp, 1 squeezed).
    fn target_at(&self, squeeze: f32) -> f32 {
        self.target_grasp + (self.target_squeezed - self.target_grasp) * squeeze
    }
}

/// A mimic coupling to another jointed body's joint value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coupling {
    pub master: usize,
    pub multiplier: f32,
    pub offset: f32,
}

impl ShakeBody {
    /// A kinematic body with one collider, for constructed scenes and tests.
    pub fn kinematic(shape: SharedShape, world_from_body_grasp: Pose, world_from_body_squeezed: Pose) -> Self {
        ShakeBody {
            colliders: vec![(Pose::IDENTITY, shape)],
            world_from_body_grasp,
            world_from_body_squeezed,
            drive: BodyDrive::Kinematic,
        }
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
    /// The hands' pose when the sinusoid is at `offset` (metres or radians).
    fn world_from_hands(self, offset: f32) -> Pose {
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

/// One shake phase: the hands follow `amplitude * sin(2 pi frequency_hz t)` for `duration_s`.
#[derive(Deserialize, Serialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShakePhase {
    /// Name reported in [`PhaseResult::name`].
    pub name: String,
    /// Axis and kind of the motion.
    pub motion: Motion,
    /// Peak offset: metres for translations, radians for rotations.
    pub amplitude: f32,
    /// Frequency of the sinusoid.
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
    /// Solver substeps per step, rapier's `num_solver_iterations` (default 1).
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
    /// Time over which links move from grasp to squeezed pose, gravity on (default 0.1 s).
    pub squeeze_s: f32,
    /// Time the links are held at the squeezed pose before shaking (default 0.25 s).
    pub settle_s: f32,
    /// Shake the hands, or turn gravity in six directions (default shake).
    pub mode: ShakeMode,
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
            substeps: 1,
            solver_iterations: 4,
            contact_frequency_hz: 30.0,
            contact_damping_ratio: 1.0,
            friction_model: FrictionModelName::Coulomb,
            friction_in_bias_pass: false,
            max_corrective_velocity_m_s: 0.2,
            gravity_m_s2: 9.81,
            seat_s: 0.0,
            squeeze_s: 0.1,
            settle_s: 0.25,
            mode: ShakeMode::Shake,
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

fn invalid(field: impl Into<String>, reason: &str) -> ShakeError {
    ShakeError::InvalidParam {
        field: field.into(),
        reason: reason.to_string(),
    }
}

fn positive(field: &str, value: f32) -> Result<(), ShakeError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be positive and finite"))
    }
}

fn non_negative(field: &str, value: f32) -> Result<(), ShakeError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "must be non-negative and finite"))
    }
}

impl ShakeParams {
    /// Checks every field and names the first bad one, so a config error points at its cause.
    pub fn validate(&self) -> Result<(), ShakeError> {
        non_negative("friction", self.friction)?;
        positive("timestep_s", self.timestep_s)?;
        if self.substeps == 0 {
            return Err(invalid("substeps", "must be at least 1"));
        }
        if self.solver_iterations == 0 {
            return Err(invalid("solver_iterations", "must be at least 1"));
        }
        positive("contact_frequency_hz", self.contact_frequency_hz)?;
        non_negative("contact_damping_ratio", self.contact_damping_ratio)?;
        positive("max_corrective_velocity_m_s", self.max_corrective_velocity_m_s)?;
        non_negative("gravity_m_s2", self.gravity_m_s2)?;
        non_negative("seat_s", self.seat_s)?;
        non_negative("squeeze_s", self.squeeze_s)?;
        non_negative("settle_s", self.settle_s)?;
        for (i, phase) in self.phases.iter().enumerate() {
            if phase.name.is_empty() {
                return Err(invalid(format!("phases[{i}].name"), "must not be empty"));
            }
            if !phase.amplitude.is_finite() {
                return Err(invalid(format!("phases[{i}].amplitude"), "must be finite"));
            }
            positive(&format!("phases[{i}].frequency_hz"), phase.frequency_hz)?;
            positive(&format!("phases[{i}].duration_s"), phase.duration_s)?;
            let half_cycles = 2.0 * phase.frequency_hz * phase.duration_s;
            if (half_cycles - half_cycles.round()).abs() > 1e-3 {
                return Err(invalid(
                    format!("phases[{i}].duration_s"),
                    "must hold a whole number of half cycles (2 * frequency_hz * duration_s an integer)",
                ));
            }
        }
        positive("gravity_direction_s", self.gravity_direction_s)?;
        positive("max_translation_m", self.max_translation_m)?;
        positive("max_rotation_rad", self.max_rotation_rad)?;
        if !(self.abort_factor.is_finite() && self.abort_factor >= 1.0) {
            return Err(invalid("abort_factor", "must be finite and at least 1"));
        }
        Ok(())
    }
}

/// Largest slip of the object relative to the hands during one phase.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct PhaseResult {
    /// "settle" for squeeze plus settle, a shake phase name, or "gravity_+x" and so on.
    pub name: String,
    /// Largest displacement of the object's centre of mass in the hands' frame.
    pub max_translation_m: f32,
    /// Largest rotation angle of the object in the hands' frame.
    pub max_rotation_rad: f32,
}

/// Outcome of one shake test.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct ShakeResult {
    /// Phases in the order run, "settle" first; after an early abort the last entry is the
    /// phase that aborted and later phases are missing.
    pub phases: Vec<PhaseResult>,
    /// Largest translation over all phases.
    pub max_translation_m: f32,
    /// Largest rotation over all phases.
    pub max_rotation_rad: f32,
    /// Whether the run stopped early because the object got too far away.
    pub aborted: bool,
    /// Both maxima within the thresholds and no abort.
    pub passed: bool,
}

/// Reasons a shake test cannot run at all (as opposed to running and failing).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShakeError {
    /// A parameter is out of range.
    #[error("invalid shake parameter `{field}`: {reason}")]
    InvalidParam { field: String, reason: String },
    /// The object has no hulls.
    #[error("shake object has no hulls")]
    NoHulls,
    /// A hull has no volume (fewer than four non-coplanar points).
    #[error("shake object hull {index} is degenerate")]
    DegenerateHull { index: usize },
    /// The mass is not positive and finite.
    #[error("shake object mass must be positive and finite, got {0}")]
    InvalidMass(f32),
    /// A body pose or joint value is not finite, or a joint names a later body.
    #[error("shake body {index}: {reason}")]
    InvalidBody { index: usize, reason: &'static str },
}

/// Mass and inertia of a driven hand root (a motor grip's palm): heavy enough that the grip's
/// reactions within a step do not move it off its path, which resets its pose and velocity every
/// step. MuJoCo's replay drives its roots the same way.
pub const DRIVEN_MASS_KG: f32 = 100.0;
pub const DRIVEN_INERTIA_KG_M2: f32 = 1.0;

/// The damping rapier's multibodies give every free angular degree of freedom (N m s/rad),
/// implicit in their mass matrix, on top of a servo's own: a finger hinge and a compliant
/// wrist's rotations carry it in the shake test, so MuJoCo's scene gives its hinges the same
/// joint damping (a test reads it back from rapier).
pub const MULTIBODY_ANGULAR_DAMPING: f32 = 0.1;

/// Object colliders meet only link colliders; links never meet each other.
const OBJECT_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
const LINK_GROUPS: InteractionGroups = InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);

/// The rapier world with handles to the object and the hands' bodies and joints.
struct Sim {
    world: PhysicsWorld,
    object: RigidBodyHandle,
    bodies: Vec<RigidBodyHandle>,
    joints: Vec<Option<MultibodyJointHandle>>,
    /// Per body, its joint's value at the grasp ([`grasp_value`]; 0 for a kinematic body):
    /// rapier's joint coordinates are relative to it.
    grasp_values: Vec<f32>,
    /// Per-step records, when the test is traced.
    trace: Option<Vec<StepTrace>>,
    /// Steps simulated since the test started (a gravity direction counts from its snapshot).
    steps: u32,
    /// The multibodies' driven roots, one per group of finger chains.
    roots: Vec<DrivenRoot>,
}

/// A heavy, gravity-free dynamic body without colliders that follows a hand body's path exactly
/// (its pose and velocity are reset every step) and carries, as a multibody, some of a
/// kinematic body's finger chains, or a compliant wrist's hand root and all its chains. rapier
/// gives the links of a kinematic multibody root no
/// velocity, so the root must be dynamic for friction to carry the object with the fingers; one
/// root per chain group (chains joined by mimic couplings share one) keeps each multibody small,
/// and its mass matrix, which rapier rebuilds every substep, cheap. The chains are decoupled
/// anyway: their common parent moves as prescribed whatever they push on it.
#[derive(Clone, Copy, Debug)]
struct DrivenRoot {
    /// The kinematic body whose path it follows.
    follows: usize,
    handle: RigidBodyHandle,
    /// Where it was put at the last step.
    at: Pose,
}

impl DrivenRoot {
    /// A driven root following body `follows` (`body`), inserted at its grasp pose.
    fn insert(world: &mut PhysicsWorld, follows: usize, body: &ShakeBody) -> Self {
        let at = body.world_from_body_grasp;
        let builder = RigidBodyBuilder::dynamic()
            .can_sleep(false)
            .gravity_scale(0.0)
            .pose(at)
            .additional_mass_properties(MassProperties::new(
                Vec3::ZERO,
                DRIVEN_MASS_KG,
                Vec3::splat(DRIVEN_INERTIA_KG_M2),
            ));
        DrivenRoot {
            follows,
            handle: world.insert_body(builder),
            at,
        }
    }
}

/// One simulated step of a traced shake test ([`shake_test_traced`]): what a user needs to see
/// why a grasp slips — the slip itself, the grip's contacts and how far each servo lags.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct StepTrace {
    /// Index into [`ShakeResult::phases`] (0: squeeze and settle).
    pub phase: usize,
    /// Time since the test started (s).
    pub time_s: f32,
    /// The object's slip relative to the hands, as the verdict measures it.
    pub slip_m: f32,
    pub slip_rad: f32,
    /// Contact points between the object and the hands, and the sum of their normal forces (N).
    pub contacts: usize,
    pub normal_force_n: f32,
    /// The deepest a hand collider sits inside the object's shape (m; 0 when none does): a
    /// grasp that starts deep inside the physics hulls is pushed out, not held.
    pub deepest_penetration_m: f32,
    /// The object's centre of mass in the world (m).
    pub object_position_m: [f32; 3],
    /// Per servo-driven body (in body order), its joint value minus its current target (rad or m).
    pub servo_errors: Vec<f32>,
}

/// Joint value of `joint` (angle about, or offset along, the joint frames' x axis) for the
/// bodies at `world_from_parent` and `world_from_child`.
fn joint_value(joint: &ShakeJoint, world_from_parent: &Pose, world_from_child: &Pose) -> f32 {
    let relative =
        (*world_from_parent * joint.parent_body_from_joint).inverse() * (*world_from_child * joint.body_from_joint);
    if joint.prismatic {
        relative.translation.x
    } else {
        let q = relative.rotation;
        let half = q.x.atan2(q.w);
        let angle = 2.0 * half;
        (angle + std::f32::consts::PI).rem_euclid(TAU) - std::f32::consts::PI
    }
}

fn check_body(index: usize, body: &ShakeBody) -> Result<(), ShakeError> {
    let bad = |reason| Err(ShakeError::InvalidBody { index, reason });
    if !(body.world_from_body_grasp.is_finite() && body.world_from_body_squeezed.is_finite()) {
        return bad("a pose is not finite");
    }
    if let BodyDrive::Joint(j) = &body.drive {
        if j.parent >= index {
            return bad("its joint's parent is not an earlier body");
        }
        let values = [j.target_grasp, j.target_squeezed, j.stiffness, j.damping, j.max_force];
        if !values.iter().all(|v| v.is_finite()) || j.stiffness < 0.0 || j.damping < 0.0 || j.max_force < 0.0 {
            return bad("a servo target or gain is not finite and non-negative");
        }
        if j.coupling.is_some_and(|c| c.master >= index) {
            return bad("its coupling's master is not an earlier body");
        }
        if !(j.mass.mass() > 0.0) {
            return bad("a jointed body needs a positive mass");
        }
    }
    if let BodyDrive::Wrist(w) = &body.drive {
        if !(w.mass.mass() > 0.0) {
            return bad("a body on a wrist needs a positive mass");
        }
        if !(0..6)
            .map(|a| w.wrist.axis(a))
            .all(|(k, d, f)| [k, d, f].iter().all(|v| v.is_finite() && *v >= 0.0))
        {
            return bad("a wrist gain or limit is not finite and non-negative");
        }
    }
    Ok(())
}

impl Sim {
    fn build(object: &ShakeObject, bodies: &[ShakeBody], params: &ShakeParams) -> Result<Sim, ShakeError> {
        let mut world = PhysicsWorld::new();
        world.integration_parameters = IntegrationParameters {
            dt: params.timestep_s,
            num_solver_iterations: params.substeps,
            num_internal_pgs_iterations: params.solver_iterations,
            friction_in_bias_pass: params.friction_in_bias_pass,
            // Recycled (stale) contact points let the object twist out of rotating hands.
            contact_recycling: false,
            contact_softness: SpringCoefficients::new(params.contact_frequency_hz, params.contact_damping_ratio),
            normalized_max_corrective_velocity: params.max_corrective_velocity_m_s,
            friction_model: match params.friction_model {
                FrictionModelName::Simplified => FrictionModel::Simplified,
                FrictionModelName::Coulomb => FrictionModel::Coulomb,
            },
            ..IntegrationParameters::default()
        };
        let (object_handle, _) = world.insert(
            RigidBodyBuilder::dynamic().can_sleep(false),
            ColliderBuilder::new(object.shape.clone())
                .mass(object.mass_kg)
                .friction(params.friction)
                .collision_groups(OBJECT_GROUPS),
        );
        let mut handles = Vec::with_capacity(bodies.len());
        let mut joints = Vec::with_capacity(bodies.len());
        for (index, body) in bodies.iter().enumerate() {
            check_body(index, body)?;
        }
        let root_of = chain_groups(bodies);
        let mut roots: Vec<DrivenRoot> = Vec::new();
        // Per chain group, its root's index in `roots` (wrists have roots of their own).
        let mut group_roots: Vec<usize> = Vec::new();
        for (index, body) in bodies.iter().enumerate() {
            let builder = match &body.drive {
                BodyDrive::Kinematic => RigidBodyBuilder::kinematic_position_based(),
                BodyDrive::Joint(j) => RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .additional_mass_properties(j.mass),
                // The arm carries the palm body's weight, as MuJoCo's gravcomp does.
                BodyDrive::Wrist(w) => RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .gravity_scale(0.0)
                    .additional_mass_properties(w.mass),
            };
            let handle = world.insert_body(builder.pose(body.world_from_body_grasp));
            for (body_from_shape, shape) in &body.colliders {
                let collider = ColliderBuilder::new(shape.clone())
                    .position(*body_from_shape)
                    .density(0.0)
                    .friction(params.friction)
                    .collision_groups(LINK_GROUPS);
                world.colliders.insert_with_parent(collider, handle, &mut world.bodies);
            }
            let joint = match &body.drive {
                BodyDrive::Kinematic => None,
                BodyDrive::Wrist(w) => {
                    let root = DrivenRoot::insert(&mut world, index, body);
                    roots.push(root);
                    let joint = world
                        .multibody_joints
                        .insert(root.handle, handle, wrist_joint(&w.wrist), true);
                    Some(joint.ok_or(ShakeError::InvalidBody {
                        index,
                        reason: "its wrist would close a loop",
                    })?)
                }
                BodyDrive::Joint(j) => Some({
                    let parent = match root_of[index] {
                        Some(group) => {
                            if group == group_roots.len() {
                                group_roots.push(roots.len());
                                roots.push(DrivenRoot::insert(&mut world, j.parent, &bodies[j.parent]));
                            }
                            roots[group_roots[group]].handle
                        }
                        None => handles[j.parent],
                    };
                    world
                        .multibody_joints
                        .insert(
                            parent,
                            handle,
                            servo_joint(
                                j,
                                &bodies[j.parent].world_from_body_grasp,
                                &body.world_from_body_grasp,
                                grasp_value(bodies, index),
                            ),
                            true,
                        )
                        .ok_or(ShakeError::InvalidBody {
                            index,
                            reason: "its joint would close a loop",
                        })?
                }),
            };
            handles.push(handle);
            joints.push(joint);
        }
        add_armature_and_couplings(&mut world, bodies, &handles);
        Ok(Sim {
            world,
            object: object_handle,
            bodies: handles,
            joints,
            grasp_values: (0..bodies.len()).map(|i| grasp_value(bodies, i)).collect(),
            trace: None,
            steps: 0,
            roots,
        })
    }

    /// A copy of the whole simulation state with fresh pipeline workspaces.
    fn snapshot(&self) -> Sim {
        let w = &self.world;
        Sim {
            world: PhysicsWorld {
                gravity: w.gravity,
                integration_parameters: w.integration_parameters,
                physics_pipeline: PhysicsPipeline::new(),
                collision_pipeline: CollisionPipeline::new(),
                islands: IslandManager::clone(&w.islands),
                broad_phase: BroadPhaseBvh::clone(&w.broad_phase),
                narrow_phase: NarrowPhase::clone(&w.narrow_phase),
                bodies: RigidBodySet::clone(&w.bodies),
                colliders: ColliderSet::clone(&w.colliders),
                impulse_joints: ImpulseJointSet::clone(&w.impulse_joints),
                multibody_joints: MultibodyJointSet::clone(&w.multibody_joints),
                soft_bodies: SoftBodySet::clone(&w.soft_bodies),
                ccd_solver: CCDSolver::clone(&w.ccd_solver),
            },
            object: self.object,
            bodies: self.bodies.clone(),
            joints: self.joints.clone(),
            grasp_values: self.grasp_values.clone(),
            trace: self.trace.as_ref().map(|_| Vec::new()),
            steps: self.steps,
            roots: self.roots.clone(),
        }
    }

    /// Appends this step's record when tracing, with the servo targets at `squeeze`.
    fn record_step(&mut self, bodies: &[ShakeBody], phase: usize, squeeze: f32, slip: (f32, f32)) {
        let Some(trace) = self.trace.as_mut() else { return };
        let w = &self.world;
        let dt = w.integration_parameters.dt;
        let (mut contacts, mut normal_impulse, mut deepest) = (0, 0.0, 0.0f32);
        for collider in w.bodies[self.object].colliders() {
            for pair in w.narrow_phase.contact_pairs_with(*collider) {
                for manifold in pair.manifolds() {
                    contacts += manifold.data.solver_contacts.len();
                    normal_impulse += manifold.points.iter().map(|p| p.data.impulse).sum::<f32>();
                    deepest = manifold.points.iter().fold(deepest, |d, p| d.max(-p.dist));
                }
            }
        }
        let servo_errors = bodies
            .iter()
            .enumerate()
            .filter_map(|(i, body)| match &body.drive {
                BodyDrive::Joint(j) => {
                    let q = joint_value(
                        j,
                        w.bodies[self.bodies[j.parent]].position(),
                        w.bodies[self.bodies[i]].position(),
                    );
                    Some(q - j.target_at(squeeze))
                }
                BodyDrive::Kinematic | BodyDrive::Wrist(_) => None,
            })
            .collect();
        trace.push(StepTrace {
            phase,
            time_s: self.steps as f32 * dt,
            slip_m: slip.0,
            slip_rad: slip.1,
            contacts,
            normal_force_n: normal_impulse / dt,
            deepest_penetration_m: deepest,
            object_position_m: w.bodies[self.object].translation().into(),
            servo_errors,
        });
    }

    /// One step with the hands moved rigidly by `world_from_hands` and squeezed by the fraction
    /// `squeeze` (0 at the grasp, 1 fully squeezed): kinematic bodies are placed and servo
    /// targets set (coupled joints follow their masters through the multibody's couplings).
    fn step(&mut self, bodies: &[ShakeBody], world_from_hands: Pose, squeeze: f32) {
        let dt = self.world.integration_parameters.dt;
        for (i, body) in bodies.iter().enumerate() {
            match &body.drive {
                BodyDrive::Kinematic | BodyDrive::Wrist(_) => {
                    let pose =
                        world_from_hands * body.world_from_body_grasp.lerp(&body.world_from_body_squeezed, squeeze);
                    if matches!(body.drive, BodyDrive::Kinematic) {
                        self.world.bodies[self.bodies[i]].set_next_kinematic_position(pose);
                    }
                    for r in 0..self.roots.len() {
                        if self.roots[r].follows == i {
                            let from = std::mem::replace(&mut self.roots[r].at, pose);
                            self.drive_root(self.roots[r].handle, from, pose, dt);
                        }
                    }
                }
                BodyDrive::Joint(j) if j.coupling.is_none() => {
                    let target = j.target_at(squeeze) - self.grasp_values[i];
                    let handle = self.joints[i].expect("jointed body has a joint");
                    if let Some((multibody, link)) = self.world.multibody_joints.get_mut(handle) {
                        if let Some(link) = multibody.link_mut(link) {
                            link.joint
                                .data
                                .set_motor_position(servo_axis(j), target, j.stiffness, 0.0);
                        }
                    }
                }
                BodyDrive::Joint(_) => {}
            }
        }
        self.world.step();
        self.steps += 1;
    }

    /// Puts a driven root at `from` with the velocity that reaches `to` in one step of `dt`.
    fn drive_root(&mut self, handle: RigidBodyHandle, from: Pose, to: Pose, dt: f32) {
        let linvel = (to.translation - from.translation) / dt;
        let (axis, angle) = (to.rotation * from.rotation.inverse()).to_axis_angle();
        let angle = if angle > std::f32::consts::PI {
            angle - TAU
        } else {
            angle
        };
        let angvel = axis * (angle / dt);
        self.world.bodies[handle].set_position(from, true);
        let link = self.world.multibody_joints.rigid_body_link(handle).copied();
        let multibody = link.and_then(|l| self.world.multibody_joints.get_multibody_mut(l.multibody));
        if let Some(mut v) = multibody.map(|m| m.generalized_velocity_mut()).filter(|v| v.len() >= 6) {
            for k in 0..3 {
                v[k] = linvel[k];
                v[3 + k] = angvel[k];
            }
        }
    }

    fn world_from_object(&self) -> Pose {
        *self.world.bodies[self.object].position()
    }

    /// Puts the object back at `pose`, at rest ([`seat`] holds it so before every step).
    fn hold_object(&mut self, pose: Pose) {
        let object = &mut self.world.bodies[self.object];
        object.set_position(pose, true);
        object.set_linvel(Vec3::ZERO, true);
        object.set_angvel(Vec3::ZERO, true);
    }
}

/// Per body, the driven root group of a finger chain's first jointed body (its parent is
/// kinematic), numbered in body order; chains whose joints are mimic-coupled share a group.
/// The bodies are checked ([`check_body`]): parents and coupling masters come earlier.
fn chain_groups(bodies: &[ShakeBody]) -> Vec<Option<usize>> {
    // Each jointed body's chain: the index of its first jointed ancestor (or itself).
    let mut chain = vec![usize::MAX; bodies.len()];
    for (i, body) in bodies.iter().enumerate() {
        if let BodyDrive::Joint(j) = &body.drive {
            chain[i] = match bodies[j.parent].drive {
                BodyDrive::Joint(_) => chain[j.parent],
                BodyDrive::Kinematic | BodyDrive::Wrist(_) => i,
            };
        }
    }
    // Chains joined by a coupling share the smaller chain's id (a union over body order).
    let find = |chain: &[usize], mut c: usize| {
        while chain[c] != c {
            c = chain[c];
        }
        c
    };
    for (i, body) in bodies.iter().enumerate() {
        if let BodyDrive::Joint(ShakeJoint { coupling: Some(c), .. }) = &body.drive {
            if chain[c.master] != usize::MAX {
                let (a, b) = (find(&chain, chain[i]), find(&chain, chain[c.master]));
                let (low, high) = (a.min(b), a.max(b));
                chain[high] = low;
            }
        }
    }
    // (chain root, kinematic parent, group): chains on different parents never share a root.
    let mut groups: Vec<(usize, usize, usize)> = Vec::new();
    let mut out = vec![None; bodies.len()];
    for (i, body) in bodies.iter().enumerate() {
        let BodyDrive::Joint(j) = &body.drive else { continue };
        if !matches!(bodies[j.parent].drive, BodyDrive::Kinematic) {
            continue;
        }
        let root = find(&chain, chain[i]);
        let group = match groups.iter().find(|(r, p, _)| (*r, *p) == (root, j.parent)) {
            Some(&(_, _, g)) => g,
            None => {
                groups.push((root, j.parent, groups.len()));
                groups.len() - 1
            }
        };
        out[i] = Some(group);
    }
    out
}

/// Armature and the servo's damping on every servo's degree of freedom, and the mimic
/// couplings, once every joint is in its multibody (the link ids are final then).
fn add_armature_and_couplings(world: &mut PhysicsWorld, bodies: &[ShakeBody], handles: &[RigidBodyHandle]) {
    for (i, body) in bodies.iter().enumerate() {
        let BodyDrive::Joint(j) = &body.drive else { continue };
        let Some(&link) = world.multibody_joints.rigid_body_link(handles[i]) else {
            continue;
        };
        let master = j
            .coupling
            .and_then(|c| Some((c, *world.multibody_joints.rigid_body_link(handles[c.master])?)));
        let Some(multibody) = world.multibody_joints.get_multibody_mut(link.multibody) else {
            continue;
        };
        if let Some(dof) = multibody.link(link.id).map(|l| l.assembly_id()) {
            if let Some(a) = multibody.armature_mut().get_mut(dof) {
                *a = j.armature;
            }
            // The servo's damping is implicit in the mass matrix, as MuJoCo's `implicitfast`
            // takes an actuator's `kv`; its motor carries the stiffness only. A mimic joint
            // has no servo, so no servo damping.
            if let Some(d) = multibody.damping_mut().get_mut(dof).filter(|_| j.coupling.is_none()) {
                *d += j.damping;
            }
        }
        if let Some((c, master)) = master.filter(|(_, m)| m.multibody == link.multibody) {
            let axis = if j.prismatic { 0 } else { 3 };
            multibody.add_dof_coupling(MultibodyDofCoupling {
                link1: master.id,
                dof1: 0,
                axis1: axis,
                link2: link.id,
                dof2: 0,
                axis2: axis,
                coeff: c.multiplier,
                offset: c.multiplier * grasp_value(bodies, c.master) + c.offset - grasp_value(bodies, i),
            });
        }
    }
}

fn servo_axis(joint: &ShakeJoint) -> JointAxis {
    if joint.prismatic {
        JointAxis::LinX
    } else {
        JointAxis::AngX
    }
}

/// The rapier joint of a servo: every axis locked but the free one, which carries a
/// force-based position motor bounded by the effort limit, and the limits where there are any.
/// The joint's value at the grasp poses of its bodies. A multibody starts every joint at
/// coordinate 0, so the rapier joint is defined relative to it: its frames coincide at the grasp
/// and its coordinate is `q - grasp_value`.
fn grasp_value(bodies: &[ShakeBody], index: usize) -> f32 {
    match &bodies[index].drive {
        BodyDrive::Kinematic | BodyDrive::Wrist(_) => 0.0,
        BodyDrive::Joint(j) => joint_value(
            j,
            &bodies[j.parent].world_from_body_grasp,
            &bodies[index].world_from_body_grasp,
        ),
    }
}

/// The rapier joint of a servo whose value at the grasp is `q_grasp`: every axis locked but the
/// free one, which carries a force-based position motor (stiffness only: the damping is the
/// multibody's, [`add_armature_and_couplings`]) bounded by the effort limit unless the joint is
/// a mimic joint, and the limits where there are any, all relative to the grasp.
fn servo_joint(joint: &ShakeJoint, world_from_parent: &Pose, world_from_child: &Pose, q_grasp: f32) -> GenericJoint {
    let locked = if joint.prismatic {
        JointAxesMask::LOCKED_PRISMATIC_AXES
    } else {
        JointAxesMask::LOCKED_REVOLUTE_AXES
    };
    let axis = servo_axis(joint);
    let mut builder = GenericJointBuilder::new(locked)
        .local_frame1(joint.parent_body_from_joint)
        .local_frame2(world_from_child.inverse() * *world_from_parent * joint.parent_body_from_joint)
        .contacts_enabled(false);
    // A mimic joint has no servo of its own (MuJoCo's scene gives it none): its coupling alone
    // moves it.
    if joint.coupling.is_none() {
        builder = builder
            .motor_model(axis, MotorModel::ForceBased)
            .motor_position(axis, joint.target_grasp - q_grasp, joint.stiffness, 0.0)
            .motor_max_force(axis, joint.max_force);
    }
    if let Some([lower, upper]) = joint.limits {
        builder = builder.limits(axis, [lower - q_grasp, upper - q_grasp]);
    }
    builder.build()
}

/// The rapier joint of a compliant wrist, from its driven root to the hand root: all six axes
/// free, each with a force-based position motor at the path (the frames coincide there),
/// bounded by the wrist's force or torque limit. rapier measures the three rotations as the
/// integrated relative angular velocity about the root's axes, MuJoCo's replay as three hinges
/// in series: the same for the small deflections a wrist spring allows.
fn wrist_joint(wrist: &Wrist) -> GenericJoint {
    let mut builder = GenericJointBuilder::new(JointAxesMask::empty()).contacts_enabled(false);
    let axes = [
        JointAxis::LinX,
        JointAxis::LinY,
        JointAxis::LinZ,
        JointAxis::AngX,
        JointAxis::AngY,
        JointAxis::AngZ,
    ];
    for (a, axis) in axes.into_iter().enumerate() {
        let (stiffness, damping, max_force) = wrist.axis(a);
        builder = builder
            .motor_model(axis, MotorModel::ForceBased)
            .motor_position(axis, 0.0, stiffness, damping)
            .motor_max_force(axis, max_force);
    }
    builder.build()
}

/// Running maxima of one phase, measured as `reference^-1 * hands_from_object`.
struct Tracker {
    name: String,
    reference: Pose,
    max_translation_m: f32,
    max_rotation_rad: f32,
}

impl Tracker {
    fn new(name: String, reference: Pose) -> Self {
        Tracker {
            name,
            reference,
            max_translation_m: 0.0,
            max_rotation_rad: 0.0,
        }
    }

    /// Records the current slip and returns it (translation, rotation angle).
    fn record(&mut self, world_from_hands: Pose, world_from_object: Pose) -> (f32, f32) {
        let hands_from_object = world_from_hands.inverse() * world_from_object;
        let delta = self.reference.inverse() * hands_from_object;
        let (translation, rotation) = if delta.is_finite() {
            let q = delta.rotation;
            let angle = 2.0 * q.xyz().length().atan2(q.w.abs());
            (delta.translation.length(), angle)
        } else {
            (f32::INFINITY, f32::INFINITY)
        };
        self.max_translation_m = self.max_translation_m.max(translation);
        self.max_rotation_rad = self.max_rotation_rad.max(rotation);
        (translation, rotation)
    }

    fn finish(self) -> PhaseResult {
        PhaseResult {
            name: self.name,
            max_translation_m: self.max_translation_m,
            max_rotation_rad: self.max_rotation_rad,
        }
    }
}

/// When a test stops early, failed: a translation or rotation above these.
#[derive(Clone, Copy, Debug)]
struct StopRule {
    translation_m: f32,
    rotation_rad: f32,
}

impl StopRule {
    fn of(params: &ShakeParams) -> Self {
        if params.stop_at_verdict {
            StopRule {
                translation_m: params.max_translation_m,
                rotation_rad: params.max_rotation_rad,
            }
        } else {
            StopRule {
                translation_m: params.abort_factor * params.max_translation_m,
                rotation_rad: f32::INFINITY,
            }
        }
    }

    fn stops(&self, (translation, rotation): (f32, f32)) -> bool {
        translation > self.translation_m || rotation > self.rotation_rad
    }
}

/// Number of whole steps closest to `duration_s`; phase times are scaled so the last step lands
/// exactly on the phase's end.
fn step_count(duration_s: f32, timestep_s: f32) -> usize {
    (duration_s / timestep_s).round() as usize
}

/// Runs the shake test with the hands' `bodies` and reports the object's slip relative to the
/// hands per phase; deterministic for equal inputs.
pub fn shake_test(object: &ShakeObject, bodies: &[ShakeBody], params: &ShakeParams) -> Result<ShakeResult, ShakeError> {
    run_shake_test(object, bodies, params, false).map(|(result, _)| result)
}

/// [`shake_test`] with a record of every simulated step (the same result: tracing only reads
/// the world).
pub fn shake_test_traced(
    object: &ShakeObject,
    bodies: &[ShakeBody],
    params: &ShakeParams,
) -> Result<(ShakeResult, Vec<StepTrace>), ShakeError> {
    run_shake_test(object, bodies, params, true)
}

fn run_shake_test(
    object: &ShakeObject,
    bodies: &[ShakeBody],
    params: &ShakeParams,
    traced: bool,
) -> Result<(ShakeResult, Vec<StepTrace>), ShakeError> {
    params.validate()?;
    let mut sim = Sim::build(object, bodies, params)?;
    sim.trace = traced.then(Vec::new);
    let stop = StopRule::of(params);
    sim.world.gravity = Vec3::new(0.0, 0.0, -params.gravity_m_s2);
    seat(&mut sim, bodies, step_count(params.seat_s, params.timestep_s));
    let squeeze_steps = step_count(params.squeeze_s, params.timestep_s);
    let settle_steps = step_count(params.settle_s, params.timestep_s);
    let mut settle = Tracker::new("settle".to_string(), Pose::IDENTITY);
    let mut aborted = false;
    for k in 1..=squeeze_steps + settle_steps {
        let s = (k as f32 / squeeze_steps.max(1) as f32).min(1.0);
        sim.step(bodies, Pose::IDENTITY, s);
        let slip = settle.record(Pose::IDENTITY, sim.world_from_object());
        sim.record_step(bodies, 0, s, slip);
        if stop.stops(slip) {
            aborted = true;
            break;
        }
    }
    let mut phases = vec![settle.finish()];
    if !aborted {
        let after_settle = AfterSettle {
            bodies,
            params,
            reference: sim.world_from_object(),
            stop,
        };
        aborted = match params.mode {
            ShakeMode::Shake => shake_phases(&mut sim, &after_settle, &mut phases),
            ShakeMode::GravitySixDirections => gravity_phases(&mut sim, &after_settle, &mut phases),
        };
    }
    let max_translation_m = phases.iter().map(|p| p.max_translation_m).fold(0.0, f32::max);
    let max_rotation_rad = phases.iter().map(|p| p.max_rotation_rad).fold(0.0, f32::max);
    let passed =
        !aborted && max_translation_m <= params.max_translation_m && max_rotation_rad <= params.max_rotation_rad;
    let result = ShakeResult {
        phases,
        max_translation_m,
        max_rotation_rad,
        aborted,
        passed,
    };
    Ok((result, sim.trace.unwrap_or_default()))
}

/// Runs `steps` seat steps ([`ShakeParams::seat_s`]): the object is put back at its start pose,
/// at rest and with gravity off for it, before every step, while the servos at the grasp give
/// way to its contacts; then it is released at rest. MuJoCo's replay holds it the same way.
fn seat(sim: &mut Sim, bodies: &[ShakeBody], steps: usize) {
    if steps == 0 {
        return;
    }
    let start = sim.world_from_object();
    sim.world.bodies[sim.object].set_gravity_scale(0.0, true);
    for _ in 0..steps {
        sim.hold_object(start);
        sim.step(bodies, Pose::IDENTITY, 0.0);
        sim.record_step(bodies, 0, 0.0, (0.0, 0.0));
    }
    sim.world.bodies[sim.object].set_gravity_scale(1.0, true);
    sim.hold_object(start);
}

/// What the phases after settling share: the bodies, the parameters, the object's pose in the
/// hands after settling (slip is measured from it) and when to stop.
struct AfterSettle<'a> {
    bodies: &'a [ShakeBody],
    params: &'a ShakeParams,
    reference: Pose,
    stop: StopRule,
}

/// Runs the shake phases in order, moving both hands together, and appends one result per
/// phase; returns whether a phase aborted (the later ones are not run).
fn shake_phases(sim: &mut Sim, plan: &AfterSettle, phases: &mut Vec<PhaseResult>) -> bool {
    for phase in &plan.params.phases {
        let n = step_count(phase.duration_s, plan.params.timestep_s).max(1);
        let tracker = Tracker::new(phase.name.clone(), plan.reference);
        let index = phases.len();
        let (result, aborted) = track_phase(sim, plan.bodies, (index, tracker), n, plan.stop, |k| {
            let t = phase.duration_s * k as f32 / n as f32;
            phase
                .motion
                .world_from_hands(phase.amplitude * (TAU * phase.frequency_hz * t).sin())
        });
        phases.push(result);
        if aborted {
            return true;
        }
    }
    false
}

/// Steps `n` times with the hands at `world_from_hands(k)` (k = 1..=n, fully squeezed),
/// recording the slip; returns the phase's result and whether it passed the abort distance.
fn track_phase(
    sim: &mut Sim,
    bodies: &[ShakeBody],
    (index, mut tracker): (usize, Tracker),
    n: usize,
    stop: StopRule,
    world_from_hands: impl Fn(usize) -> Pose,
) -> (PhaseResult, bool) {
    for k in 1..=n {
        let hands = world_from_hands(k);
        sim.step(bodies, hands, 1.0);
        let slip = tracker.record(hands, sim.world_from_object());
        sim.record_step(bodies, index, 1.0, slip);
        if stop.stops(slip) {
            return (tracker.finish(), true);
        }
    }
    (tracker.finish(), false)
}

/// Turns gravity along +x, -x, +y, -y, +z, -z in turn, each from the post-settle state, and
/// appends one result per direction; returns whether one aborted (the later ones are not run).
fn gravity_phases(sim: &mut Sim, plan: &AfterSettle, phases: &mut Vec<PhaseResult>) -> bool {
    let n = step_count(plan.params.gravity_direction_s, plan.params.timestep_s).max(1);
    let directions = [
        ("gravity_+x", Vec3::X),
        ("gravity_-x", -Vec3::X),
        ("gravity_+y", Vec3::Y),
        ("gravity_-y", -Vec3::Y),
        ("gravity_+z", Vec3::Z),
        ("gravity_-z", -Vec3::Z),
    ];
    for (name, direction) in directions {
        let mut run = sim.snapshot();
        run.world.gravity = direction * plan.params.gravity_m_s2;
        let tracker = (phases.len(), Tracker::new(name.to_string(), plan.reference));
        let (result, aborted) = track_phase(&mut run, plan.bodies, tracker, n, plan.stop, |_| Pose::IDENTITY);
        if let (Some(all), Some(steps)) = (sim.trace.as_mut(), run.trace) {
            all.extend(steps);
        }
        phases.push(result);
        if aborted {
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    const HALF: f32 = 0.05;

    fn box_object() -> ShakeObject {
        let mut corners = Vec::new();
        for x in [-HALF, HALF] {
            for y in [-HALF, HALF] {
                for z in [-HALF, HALF] {
                    corners.push(Vec3::new(x, y, z));
                }
            }
        }
        ShakeObject::new(&[corners], 0.5).unwrap()
    }

    /// A 0.5 kg tetrahedron 5 m away, for tests of links that must not touch the object.
    fn distant_object() -> ShakeObject {
        let far: Vec<Vec3> = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z]
            .iter()
            .map(|v| *v * 0.1 + Vec3::new(5.0, 0.0, 0.0))
            .collect();
        ShakeObject::new(&[far], 0.5).unwrap()
    }

    /// A kinematic cuboid touching the object at `contact` (centre of the link) and pushed
    /// `squeeze` metres further along `inward`.
    fn cuboid_link(half: Vec3, contact: Vec3, inward: Vec3, squeeze: f32) -> ShakeBody {
        ShakeBody::kinematic(
            SharedShape::cuboid(half.x, half.y, half.z),
            Pose::from_translation(contact),
            Pose::from_translation(contact + inward * squeeze),
        )
    }

    /// Two flat plates on the +x (right hand) and -x (left hand) faces, squeezed 3 mm in.
    fn two_plate_grasp() -> Vec<ShakeBody> {
        let half = Vec3::new(0.005, 0.04, 0.04);
        vec![
            cuboid_link(half, Vec3::X * (HALF + 0.005), -Vec3::X, 0.003),
            cuboid_link(half, -Vec3::X * (HALF + 0.005), Vec3::X, 0.003),
        ]
    }

    /// A kinematic palm below the box with two prismatic fingers (plates on the +x and -x
    /// faces) whose servos squeeze 3 mm past contact with at most `max_force` newtons each.
    fn servo_gripper(max_force: f32) -> Vec<ShakeBody> {
        servo_gripper_inside(max_force, 0.0)
    }

    /// [`servo_gripper`] with both plates starting `inside` metres inside the box.
    fn servo_gripper_inside(max_force: f32, inside: f32) -> Vec<ShakeBody> {
        servo_gripper_on(BodyDrive::Kinematic, max_force, inside)
    }

    /// [`servo_gripper_inside`] with the palm driven by `palm`.
    fn servo_gripper_on(palm_drive: BodyDrive, max_force: f32, inside: f32) -> Vec<ShakeBody> {
        let palm = Pose::from_translation(Vec3::new(0.0, 0.0, -HALF - 0.03));
        let plate = SharedShape::cuboid(0.005, 0.04, 0.04);
        let mut bodies = vec![ShakeBody {
            colliders: Vec::new(),
            world_from_body_grasp: palm,
            world_from_body_squeezed: palm,
            drive: palm_drive,
        }];
        for inward in [-Vec3::X, Vec3::X] {
            // The finger's joint x axis points inward; its body sits at the contact.
            let contact = -inward * (HALF + 0.005 - inside);
            let body_pose = Pose::from_translation(contact);
            let joint_frame = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, inward));
            bodies.push(ShakeBody {
                colliders: vec![(Pose::IDENTITY, plate.clone())],
                world_from_body_grasp: body_pose,
                world_from_body_squeezed: body_pose,
                drive: BodyDrive::Joint(ShakeJoint {
                    parent: 0,
                    parent_body_from_joint: palm.inverse() * body_pose * joint_frame,
                    body_from_joint: joint_frame,
                    prismatic: true,
                    limits: Some([-0.05, 0.05]),
                    target_grasp: 0.0,
                    target_squeezed: 0.003,
                    stiffness: 2.0e4,
                    damping: 50.0,
                    max_force,
                    // A 50 g plate of 1 x 8 x 8 cm: I = m (b^2 + c^2) / 12.
                    mass: MassProperties::new(Vec3::ZERO, 0.05, Vec3::new(5.3e-5, 2.7e-5, 2.7e-5)),
                    armature: 0.0,
                    coupling: None,
                }),
            });
        }
        bodies
    }

    /// Two 50 g plates on the +x and -x faces, each a hand root on its own `wrist`, whose path
    /// goes `squeeze` metres past contact.
    fn wrist_plates(wrist: Wrist, squeeze: f32) -> Vec<ShakeBody> {
        let plate = SharedShape::cuboid(0.005, 0.04, 0.04);
        let mass = MassProperties::new(Vec3::ZERO, 0.05, Vec3::new(5.3e-5, 2.7e-5, 2.7e-5));
        [-Vec3::X, Vec3::X]
            .map(|inward| {
                let contact = -inward * (HALF + 0.005);
                ShakeBody {
                    colliders: vec![(Pose::IDENTITY, plate.clone())],
                    world_from_body_grasp: Pose::from_translation(contact),
                    world_from_body_squeezed: Pose::from_translation(contact + inward * squeeze),
                    drive: BodyDrive::Wrist(WristBody { mass, wrist }),
                }
            })
            .to_vec()
    }

    fn compliant(stiffness_n_m: f32, max_force_n: f32) -> Wrist {
        Wrist {
            compliant: true,
            stiffness_n_m,
            max_force_n,
            ..Wrist::default()
        }
    }

    /// The settled grip force of two wrist plates squeezed 3 mm, and the test's result.
    fn settled_wrist_grip(wrist: Wrist) -> (f32, ShakeResult) {
        let mut params = motor_grip_params();
        params.phases.clear();
        let (result, steps) = shake_test_traced(&box_object(), &wrist_plates(wrist, 0.003), &params).unwrap();
        (steps.last().expect("traced steps").normal_force_n, result)
    }

    /// A compliant wrist presses with its spring: about stiffness x squeeze per plate, more
    /// for a stiffer spring, and a limited one less than the same spring unlimited.
    #[test]
    fn compliant_wrists_press_with_their_spring_force() {
        let weight = 0.5 * ShakeParams::default().gravity_m_s2;
        let (soft, result) = settled_wrist_grip(compliant(2000.0, 100.0));
        assert!(result.passed, "2000 N/m: {result:?}");
        assert!(
            soft >= weight && soft <= 1.1 * 2.0 * 2000.0 * 0.003,
            "2000 N/m x 3 mm on each plate: {soft:.2} N in all"
        );
        let (stiff, _) = settled_wrist_grip(compliant(4000.0, 100.0));
        assert!(
            stiff > 1.5 * soft,
            "4000 N/m presses harder: {stiff:.2} against {soft:.2} N"
        );
        // The contacts' push-out adds to what the limited springs press with, so the bound is
        // loose; the unlimited spring of the same stiffness (whose force rapier's soft contacts
        // bound near 31 N) shows that the limit is what holds.
        let (limited, _) = settled_wrist_grip(compliant(1e5, 8.0));
        let (unlimited, _) = settled_wrist_grip(compliant(1e5, 1e4));
        assert!(
            limited <= 1.5 * 2.0 * 8.0 && unlimited > 1.4 * limited,
            "1e5 N/m springs limited to 8 N per axis: {limited:.2} N in all, unlimited {unlimited:.2} N"
        );
    }

    /// The control for the wrist's limit: 1 N per axis cannot carry a 4.9 N box.
    #[test]
    fn a_wrist_too_weak_for_the_weight_drops_the_box() {
        let (_, result) = settled_wrist_grip(compliant(2000.0, 1.0));
        assert!(!result.passed, "{result:?}");
    }

    /// The wrists carry the box through every shake motion: the hands' path moves the plates,
    /// and their friction the box.
    #[test]
    fn compliant_wrists_carry_the_box_through_every_shake_motion() {
        let result = shake_test(
            &box_object(),
            &wrist_plates(compliant(2.0e4, 50.0), 0.003),
            &motor_grip_params(),
        )
        .unwrap();
        assert!(result.passed, "{result:?}");
        assert_eq!(result.phases.len(), 7, "settle and six phases ran");
    }

    /// A 300 g palm on a stiff, 50 N wrist, for [`servo_gripper_on`].
    fn wrist_palm() -> BodyDrive {
        BodyDrive::Wrist(WristBody {
            mass: MassProperties::new(Vec3::ZERO, 0.3, Vec3::splat(3e-4)),
            wrist: compliant(2.0e4, 50.0),
        })
    }

    /// The shipped configuration: servo fingers in one multibody under a palm on a compliant
    /// wrist. With ample effort they carry the box through every shake motion; with 1 N each
    /// they drop it, whatever the wrist.
    #[test]
    fn servo_fingers_on_a_compliant_wrist_hold_the_box_and_drop_it_when_weak() {
        let strong = shake_test(
            &box_object(),
            &servo_gripper_on(wrist_palm(), 40.0, 0.0),
            &motor_grip_params(),
        )
        .unwrap();
        assert!(strong.passed, "40 N servos on a wrist: {strong:?}");
        assert_eq!(strong.phases.len(), 7, "settle and six phases ran");
        let weak = shake_test(
            &box_object(),
            &servo_gripper_on(wrist_palm(), 1.0, 0.0),
            &motor_grip_params(),
        )
        .unwrap();
        assert!(!weak.passed, "1 N servos on a wrist: {weak:?}");
    }

    /// The settings the motor grip is tested with: the defaults.
    fn motor_grip_params() -> ShakeParams {
        ShakeParams::default()
    }

    #[test]
    fn servo_fingers_with_ample_effort_hold_the_box() {
        let result = shake_test(&box_object(), &servo_gripper(40.0), &motor_grip_params()).unwrap();
        assert!(result.passed, "servo gripper, 40 N per finger, friction 1: {result:?}");
    }

    /// Seating holds the object still while the servos give way to the contacts: plates
    /// starting 3 mm inside the box end the seat shallower, the box has not moved, and the grip
    /// still holds it.
    #[test]
    fn seating_pushes_fingers_out_of_a_held_object() {
        let params = ShakeParams {
            seat_s: 0.1,
            ..motor_grip_params()
        };
        let seat_steps = step_count(params.seat_s, params.timestep_s);
        let (result, steps) = shake_test_traced(&box_object(), &servo_gripper_inside(40.0, 0.003), &params).unwrap();
        let seat = &steps[..seat_steps];
        for (k, step) in seat.iter().enumerate() {
            let moved = Vec3::from(step.object_position_m).length();
            assert!(moved < 2e-4, "seat step {k}: the held box moved {:.3} mm", moved * 1e3);
        }
        let depth = |k: usize| seat[k].deepest_penetration_m;
        let (first, last) = (depth(0), depth(seat_steps - 1));
        assert!(first > 0.0025, "the plates start inside the box: {:.2} mm", first * 1e3);
        assert!(
            last < first - 3e-4,
            "seating left the plates {:.2} mm deep (first step {:.2} mm)",
            last * 1e3,
            first * 1e3
        );
        assert!(result.passed, "seated servo gripper: {result:?}");
    }

    #[test]
    fn servo_fingers_too_weak_for_the_weight_drop_the_box() {
        // 0.5 kg needs 4.9 N of friction; two fingers of 1 N each give at most 2 N.
        let result = shake_test(&box_object(), &servo_gripper(1.0), &motor_grip_params()).unwrap();
        assert!(!result.passed, "servo gripper, 1 N per finger: {result:?}");
    }

    #[test]
    fn servo_fingers_without_friction_drop_the_box() {
        let params = ShakeParams {
            friction: 0.0,
            ..motor_grip_params()
        };
        let result = shake_test(&box_object(), &servo_gripper(40.0), &params).unwrap();
        assert!(!result.passed, "servo gripper, friction 0: {result:?}");
    }

    /// Regression: rapier gives the links of a multibody with a kinematic root no velocity, so
    /// a servo grip that was teleported along the shake left the object behind (its slip was
    /// the full 2 cm amplitude in every phase). The root is now a driven dynamic body.
    #[test]
    fn servo_grip_carries_the_box_through_every_shake_motion() {
        let result = shake_test(&box_object(), &servo_gripper(40.0), &motor_grip_params()).unwrap();
        for phase in &result.phases[1..] {
            assert!(
                phase.max_translation_m < 0.01,
                "servo gripper, phase {}: the box slipped {:.1} mm of the 20 mm shake",
                phase.name,
                phase.max_translation_m * 1e3
            );
        }
        assert_eq!(result.phases.len(), 1 + ShakeParams::default().phases.len());
    }

    /// The servo grip's force is bounded by the servos: once settled, the plates press the 0.5 kg
    /// box with at least its weight over the friction coefficient in all (it is held) and at
    /// most the two plates' 2 x 40 N effort (plus what friction carries of the weight).
    #[test]
    fn servo_grip_force_is_bounded_by_the_effort_and_holds_the_weight() {
        let mut params = motor_grip_params();
        params.phases.clear();
        let (result, steps) = shake_test_traced(&box_object(), &servo_gripper(40.0), &params).unwrap();
        assert!(result.passed, "{result:?}");
        let settled = steps.last().expect("traced steps");
        let weight = 0.5 * params.gravity_m_s2;
        assert!(
            settled.normal_force_n >= weight / params.friction && settled.normal_force_n <= 2.0 * 40.0 + weight,
            "settled grip force {:.1} N, weight {weight:.1} N, effort 2 x 40 N: {settled:?}",
            settled.normal_force_n
        );
        let simulated =
            step_count(params.squeeze_s, params.timestep_s) + step_count(params.settle_s, params.timestep_s);
        assert_eq!(steps.len(), simulated, "one record per simulated step");
        assert_eq!(settled.servo_errors.len(), 2, "one error per servo");
    }

    #[test]
    fn joint_value_reads_the_servo_axis() {
        let bodies = servo_gripper(40.0);
        let BodyDrive::Joint(j) = &bodies[1].drive else {
            panic!("finger 1 is jointed")
        };
        let parent = bodies[0].world_from_body_grasp;
        let inward = j.body_from_joint.rotation * Vec3::X;
        let moved = Pose::from_translation(inward * 0.004) * bodies[1].world_from_body_grasp;
        let q = joint_value(j, &parent, &moved);
        assert!((q - 0.004).abs() < 1e-6, "prismatic value after 4 mm inward: {q}");
        let mut hinge = j.clone();
        hinge.prismatic = false;
        let turned = bodies[1].world_from_body_grasp
            * j.body_from_joint
            * Pose::from_rotation(Quat::from_rotation_x(0.3))
            * j.body_from_joint.inverse();
        let q = joint_value(&hinge, &parent, &turned);
        assert!((q - 0.3).abs() < 1e-5, "revolute value after 0.3 rad: {q}");
    }

    /// Regressions: a multibody starts every joint at coordinate 0, so a finger grasped at
    /// 0.5 rad snapped open; and without armature rapier's implicit servo on a 40 g link sagged
    /// 0.2 rad under its own weight (0.0006 rad at its stiffness). A hinged link at 0.5 rad,
    /// far from the object, must stay there within 0.005 rad.
    #[test]
    fn servo_link_stays_at_its_grasp_angle_under_gravity() {
        let axis = Vec3::Y;
        let x_to_axis = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, axis));
        let hinge = Pose::from_translation(Vec3::new(0.0, 0.0, 0.05));
        let at = |q: f32| hinge * Pose::from_rotation(Quat::from_axis_angle(axis, q));
        let palm = ShakeBody {
            colliders: Vec::new(),
            world_from_body_grasp: Pose::IDENTITY,
            world_from_body_squeezed: Pose::IDENTITY,
            drive: BodyDrive::Kinematic,
        };
        let finger = ShakeBody {
            colliders: Vec::new(),
            world_from_body_grasp: at(0.5),
            world_from_body_squeezed: at(0.5),
            drive: BodyDrive::Joint(ShakeJoint {
                parent: 0,
                parent_body_from_joint: hinge * x_to_axis,
                body_from_joint: x_to_axis,
                prismatic: false,
                limits: Some([-1.0, 1.0]),
                target_grasp: 0.5,
                target_squeezed: 0.5,
                stiffness: 20.0,
                damping: 0.05,
                max_force: 10.0,
                mass: MassProperties::new(Vec3::new(0.03, 0.0, 0.0), 0.04, Vec3::splat(1e-6)),
                armature: 1e-3,
                coupling: None,
            }),
        };
        let bodies = [palm, finger];
        let object = distant_object();
        let params = ShakeParams::default();
        let mut sim = Sim::build(&object, &bodies, &params).unwrap();
        sim.world.gravity = Vec3::new(0.0, 0.0, -params.gravity_m_s2);
        let BodyDrive::Joint(joint) = &bodies[1].drive else {
            unreachable!()
        };
        for step in 1..=60 {
            sim.step(&bodies, Pose::IDENTITY, 1.0);
            let q = joint_value(
                joint,
                sim.world.bodies[sim.bodies[0]].position(),
                sim.world.bodies[sim.bodies[1]].position(),
            );
            assert!(
                (q - 0.5).abs() < 0.005,
                "step {step}: the finger is at {q} rad, grasped at 0.5"
            );
        }
    }

    /// Regression: a mimic joint carried a servo of its own, holding it at its grasp angle with
    /// the servo's stiffness and damping, which MuJoCo's scene (an equality, no actuator) does
    /// not have; squeezed by 0.2 rad, a master with one such follower reached only 0.1 rad. The
    /// master must reach its target, the follower follow it, and the follower's degree of
    /// freedom carry rapier's damping only.
    #[test]
    fn a_mimic_joint_follows_its_master_with_no_servo_of_its_own() {
        let axis = Vec3::Y;
        let x_to_axis = Pose::from_rotation(Quat::from_rotation_arc(Vec3::X, axis));
        let hinge = Pose::from_translation(Vec3::new(0.0, 0.0, 0.05));
        let link = Pose::from_translation(Vec3::new(0.03, 0.0, 0.0));
        let servo = |parent: usize, parent_body_from_joint: Pose, squeezed: f32, coupling: Option<Coupling>| {
            BodyDrive::Joint(ShakeJoint {
                parent,
                parent_body_from_joint,
                body_from_joint: x_to_axis,
                prismatic: false,
                limits: Some([-1.0, 1.0]),
                target_grasp: 0.0,
                target_squeezed: squeezed,
                stiffness: 20.0,
                damping: 0.2,
                max_force: 10.0,
                mass: MassProperties::new(Vec3::new(0.015, 0.0, 0.0), 0.02, Vec3::splat(1e-6)),
                armature: 1e-3,
                coupling,
            })
        };
        let body = |at: Pose, drive: BodyDrive| ShakeBody {
            colliders: Vec::new(),
            world_from_body_grasp: at,
            world_from_body_squeezed: at,
            drive,
        };
        let follower = Coupling {
            master: 1,
            multiplier: 1.0,
            offset: 0.0,
        };
        let bodies = [
            body(Pose::IDENTITY, BodyDrive::Kinematic),
            body(hinge, servo(0, hinge * x_to_axis, 0.2, None)),
            body(hinge * link, servo(1, link * x_to_axis, 0.0, Some(follower))),
        ];
        let object = distant_object();
        let mut sim = Sim::build(&object, &bodies, &ShakeParams::default()).unwrap();
        sim.world.gravity = Vec3::ZERO;
        for _ in 0..120 {
            sim.step(&bodies, Pose::IDENTITY, 1.0);
        }
        let value = |i: usize| {
            let BodyDrive::Joint(joint) = &bodies[i].drive else {
                unreachable!()
            };
            let at = |b: usize| *sim.world.bodies[sim.bodies[b]].position();
            joint_value(joint, &at(joint.parent), &at(i))
        };
        let (master, mimic) = (value(1), value(2));
        assert!((master - 0.2).abs() < 0.01, "the master reached {master} rad of 0.2");
        assert!(
            (mimic - master).abs() < 0.005,
            "the mimic joint is at {mimic} rad, its master at {master}"
        );
        let link = *sim.world.multibody_joints.rigid_body_link(sim.bodies[2]).unwrap();
        let multibody = sim.world.multibody_joints.get_multibody(link.multibody).unwrap();
        let dof = multibody.link(link.id).unwrap().assembly_id();
        assert_eq!(
            multibody.damping()[dof],
            MULTIBODY_ANGULAR_DAMPING,
            "the mimic joint's damping"
        );
    }

    /// [`MULTIBODY_ANGULAR_DAMPING`] is what rapier puts on a servo hinge's and a wrist's
    /// angular degrees of freedom, and nothing on linear ones (MuJoCo's scenes copy it); a
    /// servo's own damping is added to its degree of freedom.
    #[test]
    fn rapier_damps_free_angular_dofs_by_the_exported_constant() {
        let mut bodies = servo_gripper_on(wrist_palm(), 40.0, 0.0);
        // One revolute finger on the wrist palm, beside the two prismatic ones.
        let mut hinge = bodies[1].clone();
        if let BodyDrive::Joint(j) = &mut hinge.drive {
            j.prismatic = false;
        }
        bodies.push(hinge);
        let sim = Sim::build(&box_object(), &bodies, &ShakeParams::default()).unwrap();
        let link = *sim.world.multibody_joints.rigid_body_link(sim.bodies[0]).unwrap();
        let multibody = sim.world.multibody_joints.get_multibody(link.multibody).unwrap();
        let damping: Vec<f32> = multibody.damping().iter().copied().collect();
        let a = MULTIBODY_ANGULAR_DAMPING;
        // The driven root's free joint, the wrist's six, two slides and the hinge; each servo's
        // own damping (50 here) is implicit too.
        let expected = [0.0, 0.0, 0.0, a, a, a, 0.0, 0.0, 0.0, a, a, a, 50.0, 50.0, a + 50.0];
        assert_eq!(damping, expected);
    }

    #[test]
    fn joint_parent_must_come_first() {
        let mut bodies = servo_gripper(40.0);
        bodies.swap(0, 1);
        let err = shake_test(&box_object(), &bodies, &ShakeParams::default()).unwrap_err();
        assert!(matches!(err, ShakeError::InvalidBody { index: 0, .. }), "{err:?}");
    }

    #[test]
    fn object_without_links_falls() {
        let result = shake_test(&box_object(), &[], &ShakeParams::default()).unwrap();
        assert!(
            !result.passed && result.max_translation_m > 0.02,
            "free box: {result:?}"
        );
    }

    #[test]
    fn stop_at_verdict_keeps_every_verdict_and_stops_failures_sooner() {
        let full = ShakeParams {
            stop_at_verdict: false,
            ..ShakeParams::default()
        };
        let slippery = |base: &ShakeParams| ShakeParams {
            friction: 0.0,
            ..base.clone()
        };
        let cases: [(&str, Vec<ShakeBody>, ShakeParams, ShakeParams); 3] = [
            ("two plates", two_plate_grasp(), ShakeParams::default(), full.clone()),
            (
                "two plates, friction 0",
                two_plate_grasp(),
                slippery(&ShakeParams::default()),
                slippery(&full),
            ),
            ("no hands", Vec::new(), ShakeParams::default(), full.clone()),
        ];
        for (name, bodies, stopping, running) in cases {
            let early = shake_test(&box_object(), &bodies, &stopping).unwrap();
            let late = shake_test(&box_object(), &bodies, &running).unwrap();
            assert_eq!(early.passed, late.passed, "{name}: {early:?} against {late:?}");
            if late.passed {
                assert_eq!(early, late, "{name}: a pass runs every phase either way");
            } else {
                assert!(early.aborted, "{name}: a failure stops at the verdict: {early:?}");
                assert!(
                    early.max_translation_m > stopping.max_translation_m
                        || early.max_rotation_rad > stopping.max_rotation_rad,
                    "{name}: it stops only past a threshold: {early:?}"
                );
                assert!(early.max_translation_m <= late.max_translation_m, "{name}");
            }
        }
    }

    #[test]
    fn box_mass_matches_requested_mass() {
        let sim = Sim::build(&box_object(), &[], &ShakeParams::default()).unwrap();
        let mass = sim.world.bodies[sim.object].mass();
        assert!((mass - 0.5).abs() < 1e-4, "box mass {mass}");
    }

    #[test]
    fn two_plates_with_friction_hold_the_box() {
        let result = shake_test(&box_object(), &two_plate_grasp(), &ShakeParams::default()).unwrap();
        assert_eq!(result.phases.len(), 7, "settle + six phases: {result:?}");
        assert!(result.passed, "two plates, friction 1: {result:?}");
    }

    #[test]
    fn two_plates_without_friction_drop_the_box() {
        let params = ShakeParams {
            friction: 0.0,
            ..ShakeParams::default()
        };
        let result = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
        assert!(!result.passed, "two plates, friction 0: {result:?}");
    }

    #[test]
    fn single_fingertip_does_not_hold() {
        let tip = Vec3::splat(0.005);
        let cases = [
            ("top", Vec3::Z * (HALF + 0.005), -Vec3::Z),
            ("side", Vec3::X * (HALF + 0.005), -Vec3::X),
        ];
        for (name, contact, inward) in cases {
            let links = [cuboid_link(tip, contact, inward, 0.003)];
            let result = shake_test(&box_object(), &links, &ShakeParams::default()).unwrap();
            assert!(!result.passed, "single fingertip on {name}: {result:?}");
        }
    }

    #[test]
    fn same_inputs_give_bitwise_equal_results() {
        let params = ShakeParams::default();
        let a = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
        let b = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
        assert_eq!(a.phases.len(), b.phases.len(), "phase counts differ");
        for (pa, pb) in a.phases.iter().zip(&b.phases) {
            assert_eq!(
                (pa.max_translation_m.to_bits(), pa.max_rotation_rad.to_bits()),
                (pb.max_translation_m.to_bits(), pb.max_rotation_rad.to_bits()),
                "phase {} differs: {pa:?} vs {pb:?}",
                pa.name
            );
        }
        assert_eq!(a, b, "results differ");
    }

    #[test]
    fn gravity_six_directions_holds_squeezed_box() {
        let params = ShakeParams {
            mode: ShakeMode::GravitySixDirections,
            ..ShakeParams::default()
        };
        let result = shake_test(&box_object(), &two_plate_grasp(), &params).unwrap();
        let names: Vec<&str> = result.phases.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "settle",
                "gravity_+x",
                "gravity_-x",
                "gravity_+y",
                "gravity_-y",
                "gravity_+z",
                "gravity_-z"
            ],
            "six gravity phases after settle"
        );
        assert!(result.passed, "gravity six directions, friction 1: {result:?}");
    }

    #[test]
    fn degenerate_hull_is_an_error() {
        let flat = [vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)]];
        let err = ShakeObject::new(&flat, 1.0).unwrap_err();
        assert_eq!(err, ShakeError::DegenerateHull { index: 0 }, "flat hull");
    }

    #[test]
    fn validate_names_the_bad_field() {
        let cases: [(&str, fn(&mut ShakeParams)); 4] = [
            ("timestep_s", |p| p.timestep_s = 0.0),
            ("phases[1].frequency_hz", |p| p.phases[1].frequency_hz = -1.0),
            ("phases[0].duration_s", |p| p.phases[0].duration_s = 0.3),
            ("max_rotation_rad", |p| p.max_rotation_rad = f32::NAN),
        ];
        assert!(ShakeParams::default().validate().is_ok(), "defaults are valid");
        for (field, break_it) in cases {
            let mut params = ShakeParams::default();
            break_it(&mut params);
            match params.validate() {
                Err(ShakeError::InvalidParam { field: f, .. }) => assert_eq!(f, field),
                other => panic!("case {field}: expected InvalidParam, got {other:?}"),
            }
        }
    }
}
