//! Shake test (DESIGN.md section 4): the object is a dynamic rapier body, every hand link a
//! kinematic body squeezed a little past contact; the hands then shake together (or gravity is
//! turned in six directions) and the object's slip relative to the hands decides pass or fail.

use crate::math::{Pose, Quat, Vec3};
use parry3d::shape::{ConvexPolyhedron, Shape, SharedShape};
use rapier3d::dynamics::{
    CCDSolver, ImpulseJointSet, IntegrationParameters, IslandManager, MultibodyJointSet, RigidBodyBuilder,
    RigidBodyHandle, RigidBodySet, SoftBodySet,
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

/// One hand link: a collision shape with its pose at the grasp and its pose squeezed a little
/// past contact.
#[derive(Clone)]
pub struct ShakeLink {
    /// Which hand the link belongs to: 0 right, 1 left.
    pub hand: u8,
    /// Collision shape in the link frame.
    pub shape: SharedShape,
    /// Link pose at the grasp (contact), where the squeeze starts.
    pub world_from_link_grasp: Pose,
    /// Link pose pushed a little into the object, so the solver produces grip forces.
    pub world_from_link_squeezed: Pose,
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
    /// Solver substeps per step, rapier's `num_solver_iterations` (default 4).
    pub substeps: usize,
    /// PGS iterations per substep, rapier's `num_internal_pgs_iterations` (default 2).
    pub solver_iterations: usize,
    /// Magnitude of gravity, along -z in shake mode (default 9.81 m/s^2).
    pub gravity_m_s2: f32,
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
    /// `max_translation_m` (default 10).
    pub abort_factor: f32,
}

impl Default for ShakeParams {
    fn default() -> Self {
        ShakeParams {
            friction: 1.0,
            timestep_s: 1.0 / 120.0,
            substeps: 4,
            solver_iterations: 2,
            gravity_m_s2: 9.81,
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
        non_negative("gravity_m_s2", self.gravity_m_s2)?;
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
    /// A link pose is not finite.
    #[error("shake link {index} has a non-finite pose")]
    InvalidLink { index: usize },
}

/// Object colliders meet only link colliders; links never meet each other.
const OBJECT_GROUPS: InteractionGroups =
    InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
const LINK_GROUPS: InteractionGroups = InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);

/// The rapier world with handles to the object and the links.
struct Sim {
    world: PhysicsWorld,
    object: RigidBodyHandle,
    links: Vec<RigidBodyHandle>,
}

impl Sim {
    fn build(object: &ShakeObject, links: &[ShakeLink], params: &ShakeParams) -> Result<Sim, ShakeError> {
        let shape = object.shape.clone();

        let mut world = PhysicsWorld::new();
        world.integration_parameters = IntegrationParameters {
            dt: params.timestep_s,
            num_solver_iterations: params.substeps,
            num_internal_pgs_iterations: params.solver_iterations,
            // The grip comes from the squeeze's penetration, which only the biased pass sees;
            // friction solved there too keeps the object from twisting and sliding in the grip.
            friction_in_bias_pass: true,
            // Recycled (stale) contact points let the object twist out of rotating hands.
            contact_recycling: false,
            ..IntegrationParameters::default()
        };
        let (object_handle, _) = world.insert(
            RigidBodyBuilder::dynamic().can_sleep(false),
            ColliderBuilder::new(shape)
                .mass(object.mass_kg)
                .friction(params.friction)
                .collision_groups(OBJECT_GROUPS),
        );
        let mut link_handles = Vec::with_capacity(links.len());
        for (index, link) in links.iter().enumerate() {
            if !(link.world_from_link_grasp.is_finite() && link.world_from_link_squeezed.is_finite()) {
                return Err(ShakeError::InvalidLink { index });
            }
            let (handle, _) = world.insert(
                RigidBodyBuilder::kinematic_position_based().pose(link.world_from_link_grasp),
                ColliderBuilder::new(link.shape.clone())
                    .friction(params.friction)
                    .collision_groups(LINK_GROUPS),
            );
            link_handles.push(handle);
        }
        Ok(Sim {
            world,
            object: object_handle,
            links: link_handles,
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
            links: self.links.clone(),
        }
    }

    /// Moves every link to `world_from_link(i)` over one step, then steps.
    fn step(&mut self, world_from_link: impl Fn(usize) -> Pose) {
        for (i, &handle) in self.links.iter().enumerate() {
            self.world.bodies[handle].set_next_kinematic_position(world_from_link(i));
        }
        self.world.step();
    }

    fn world_from_object(&self) -> Pose {
        *self.world.bodies[self.object].position()
    }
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

    /// Records the current slip and returns the translation part.
    fn record(&mut self, world_from_hands: Pose, world_from_object: Pose) -> f32 {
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
        translation
    }

    fn finish(self) -> PhaseResult {
        PhaseResult {
            name: self.name,
            max_translation_m: self.max_translation_m,
            max_rotation_rad: self.max_rotation_rad,
        }
    }
}

/// Number of whole steps closest to `duration_s`; phase times are scaled so the last step lands
/// exactly on the phase's end.
fn step_count(duration_s: f32, timestep_s: f32) -> usize {
    (duration_s / timestep_s).round() as usize
}

/// Runs the shake test of DESIGN.md section 4 and reports the object's slip relative to the
/// hands per phase; deterministic for equal inputs.
pub fn shake_test(object: &ShakeObject, links: &[ShakeLink], params: &ShakeParams) -> Result<ShakeResult, ShakeError> {
    params.validate()?;
    let mut sim = Sim::build(object, links, params)?;
    let abort_at = params.abort_factor * params.max_translation_m;
    let down = Vec3::new(0.0, 0.0, -params.gravity_m_s2);
    let mut phases = Vec::new();
    let mut aborted = false;

    sim.world.gravity = down;
    let mut settle = Tracker::new("settle".to_string(), Pose::IDENTITY);
    let squeeze_steps = step_count(params.squeeze_s, params.timestep_s);
    let settle_steps = step_count(params.settle_s, params.timestep_s);
    for k in 1..=squeeze_steps + settle_steps {
        let s = (k as f32 / squeeze_steps.max(1) as f32).min(1.0);
        sim.step(|i| {
            links[i]
                .world_from_link_grasp
                .lerp(&links[i].world_from_link_squeezed, s)
        });
        if settle.record(Pose::IDENTITY, sim.world_from_object()) > abort_at {
            aborted = true;
            break;
        }
    }
    phases.push(settle.finish());
    let reference = sim.world_from_object();

    if !aborted {
        match params.mode {
            ShakeMode::Shake => {
                for phase in &params.phases {
                    let n = step_count(phase.duration_s, params.timestep_s).max(1);
                    let mut tracker = Tracker::new(phase.name.clone(), reference);
                    for k in 1..=n {
                        let t = phase.duration_s * k as f32 / n as f32;
                        let offset = phase.amplitude * (TAU * phase.frequency_hz * t).sin();
                        let hands = phase.motion.world_from_hands(offset);
                        sim.step(|i| hands * links[i].world_from_link_squeezed);
                        if tracker.record(hands, sim.world_from_object()) > abort_at {
                            aborted = true;
                            break;
                        }
                    }
                    phases.push(tracker.finish());
                    if aborted {
                        break;
                    }
                }
            }
            ShakeMode::GravitySixDirections => {
                let n = step_count(params.gravity_direction_s, params.timestep_s).max(1);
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
                    run.world.gravity = direction * params.gravity_m_s2;
                    let mut tracker = Tracker::new(name.to_string(), reference);
                    for _ in 0..n {
                        run.step(|i| links[i].world_from_link_squeezed);
                        if tracker.record(Pose::IDENTITY, run.world_from_object()) > abort_at {
                            aborted = true;
                            break;
                        }
                    }
                    phases.push(tracker.finish());
                    if aborted {
                        break;
                    }
                }
            }
        }
    }

    let max_translation_m = phases.iter().map(|p| p.max_translation_m).fold(0.0, f32::max);
    let max_rotation_rad = phases.iter().map(|p| p.max_rotation_rad).fold(0.0, f32::max);
    let passed =
        !aborted && max_translation_m <= params.max_translation_m && max_rotation_rad <= params.max_rotation_rad;
    Ok(ShakeResult {
        phases,
        max_translation_m,
        max_rotation_rad,
        aborted,
        passed,
    })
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

    /// A cuboid link touching the object at `contact` (centre of the link) and pushed `squeeze`
    /// metres further along `inward`.
    fn cuboid_link(hand: u8, half: Vec3, contact: Vec3, inward: Vec3, squeeze: f32) -> ShakeLink {
        ShakeLink {
            hand,
            shape: SharedShape::cuboid(half.x, half.y, half.z),
            world_from_link_grasp: Pose::from_translation(contact),
            world_from_link_squeezed: Pose::from_translation(contact + inward * squeeze),
        }
    }

    /// Two flat plates on the +x (right hand) and -x (left hand) faces, squeezed 3 mm in.
    fn two_plate_grasp() -> Vec<ShakeLink> {
        let half = Vec3::new(0.005, 0.04, 0.04);
        vec![
            cuboid_link(0, half, Vec3::X * (HALF + 0.005), -Vec3::X, 0.003),
            cuboid_link(1, half, -Vec3::X * (HALF + 0.005), Vec3::X, 0.003),
        ]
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
    fn box_mass_matches_requested_mass() {
        let sim = Sim::build(&box_object(), &[], &ShakeParams::default()).unwrap();
        let mass = sim.world.bodies[sim.object].mass();
        assert!((mass - 0.5).abs() < 1e-4, "box mass {mass}");
    }

    #[test]
    fn two_plates_with_friction_hold_the_box() {
        let start = std::time::Instant::now();
        let result = shake_test(&box_object(), &two_plate_grasp(), &ShakeParams::default()).unwrap();
        eprintln!(
            "default shake test, two plates: {:.1} ms, {result:?}",
            start.elapsed().as_secs_f64() * 1e3
        );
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
            let links = [cuboid_link(0, tip, contact, inward, 0.003)];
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
