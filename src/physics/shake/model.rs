//! What a shake test takes and gives: the object, the hands' bodies and joints, and the
//! per-phase results, the step trace and the errors. Its settings are
//! [`ShakeParams`](crate::physics::ShakeParams).

use super::culling::PartPlanes;
use crate::math::{Pose, Vec3};
use crate::physics::params::{ObjectColliders, Wrist};
use parry3d::mass_properties::MassProperties;
use parry3d::shape::{ConvexPolyhedron, Shape, SharedShape};
use serde::Serialize;
use std::sync::Arc;

/// Object for the shake test; its frame has the origin at the centre of mass, and world = object
/// frame at t = 0. Its collision shape is built once, so every pair of an object shares it.
#[derive(Clone)]
pub struct ShakeObject {
    /// Total mass of the object; the hulls share it in proportion to their volume.
    pub mass_kg: f32,
    /// The convex parts, each with its share of the mass by volume (kg; a single part has all
    /// of it, exactly).
    parts: Vec<(SharedShape, f32)>,
    /// The parts as one compound shape, built once (none for a single part).
    compound: Option<SharedShape>,
    /// The parts' supporting planes, for the narrow phase's culling.
    pub(super) planes: Arc<PartPlanes>,
}

impl std::fmt::Debug for ShakeObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShakeObject")
            .field("mass_kg", &self.mass_kg)
            .field("parts", &self.parts.len())
            .finish_non_exhaustive()
    }
}

impl ShakeObject {
    /// The object from convex pieces (each a point cloud in the object frame) and its mass.
    pub fn new(hulls_object_frame: &[Vec<Vec3>], mass_kg: f32) -> Result<Self, ShakeError> {
        if !(mass_kg.is_finite() && mass_kg > 0.0) {
            return Err(ShakeError::InvalidMass(mass_kg));
        }
        let mut parts = Vec::with_capacity(hulls_object_frame.len());
        for (index, points) in hulls_object_frame.iter().enumerate() {
            let (hull, volume) = ConvexPolyhedron::from_convex_hull(points)
                .map(|h| {
                    let volume = h.mass_properties(1.0).mass();
                    (h, volume)
                })
                .filter(|(_, volume)| *volume > 0.0)
                .ok_or(ShakeError::DegenerateHull { index })?;
            parts.push((SharedShape::new(hull), volume));
        }
        let compound = match parts.len() {
            0 => return Err(ShakeError::NoHulls),
            1 => {
                parts[0].1 = mass_kg;
                None
            }
            _ => {
                let volume: f32 = parts.iter().map(|(_, v)| v).sum();
                parts.iter_mut().for_each(|(_, v)| *v = mass_kg * *v / volume);
                Some(SharedShape::compound(
                    parts.iter().map(|(shape, _)| (Pose::IDENTITY, shape.clone())).collect(),
                ))
            }
        };
        let planes = Arc::new(PartPlanes::new(parts.iter().map(|(shape, _)| shape)));
        Ok(Self {
            mass_kg,
            parts,
            compound,
            planes,
        })
    }

    /// The colliders of the object body as `colliders` asks, each with its mass: one per part
    /// with its share by volume, or the compound with all of it. A single part is one collider
    /// with all of it either way.
    pub(super) fn colliders(&self, colliders: ObjectColliders) -> Vec<(SharedShape, f32)> {
        match (&self.compound, colliders) {
            (Some(compound), ObjectColliders::Compound) => vec![(compound.clone(), self.mass_kg)],
            _ => self.parts.clone(),
        }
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
    /// Index of the parent body in the slice passed to [`shake_test`](super::shake_test); earlier than the child.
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
    pub(super) fn target_at(&self, squeeze: f32) -> f32 {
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
    /// The share of the slip thresholds left unused ([`super::protocol::headroom`]): a graded
    /// figure beside the verdict.
    pub headroom: f32,
}

/// Reasons a shake test cannot run at all (as opposed to running and failing).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShakeError {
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

/// One simulated step of a traced shake test ([`shake_test_traced`](super::shake_test_traced)): what a
/// user needs to see why a grasp slips — the slip itself, the grip's contacts and how far each servo lags.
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
    /// How far the driven hand roots ended this step from the poses they were driven to: the
    /// largest translation (m) and rotation (rad) off their paths, before the next step puts
    /// them back.
    pub driven_lag_m: f32,
    pub driven_lag_rad: f32,
    /// Per servo-driven body (in body order), its joint value minus its current target (rad or m).
    pub servo_errors: Vec<f32>,
}

/// Checks one body of the scene: finite poses, and a joint's parent and coupling master earlier
/// in the slice, with finite, non-negative gains and a positive mass.
pub(super) fn check_body(index: usize, body: &ShakeBody) -> Result<(), ShakeError> {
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
