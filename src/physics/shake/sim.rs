//! The rapier world of one shake test: built from the scene's bodies ([`Sim::build`]) and
//! stepped with the hands moved and squeezed ([`Sim::step`]), with an optional step trace.

use super::culling::CullingDispatcher;
use super::frame::{frame_twist, velocities_in_moving_frame, BodyMotion, Twist};
use super::joints::{
    add_armature_and_couplings, chain_groups, grasp_value, joint_value, servo_axis, servo_joint, wrist_joint,
};
use super::model::{check_body, BodyDrive, ShakeBody, ShakeError, ShakeObject, StepTrace};
use crate::math::{Pose, Vec3};
use crate::physics::params::{FrictionModelName, ShakeParams, SimFrame};
use parry3d::mass_properties::MassProperties;
use rapier3d::dynamics::{
    CCDSolver, FrictionModel, ImpulseJointSet, IntegrationParameters, IslandManager, MultibodyJointHandle,
    MultibodyJointSet, RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SoftBodySet, SpringCoefficients,
};
use rapier3d::geometry::{
    BroadPhaseBvh, ColliderBuilder, ColliderSet, Group, InteractionGroups, InteractionTestMode, NarrowPhase,
};
use rapier3d::pipeline::{CollisionPipeline, PhysicsPipeline, PhysicsWorld};
use std::f32::consts::TAU;

/// Mass and inertia of a driven hand root (a motor grip's palm): heavy enough that the grip's
/// reactions within a step do not move it off its path, which resets its pose and velocity every
/// step. MuJoCo's replay drives its roots the same way. At 100 kg and 1 kg m^2 a squeeze turned
/// the roots by up to 1.5e-3 rad in a step, 0.3 mm at a fingertip 0.2 m away; at these values
/// the step trace's `driven_lag_*` stay below 0.01 mm and 1e-4 rad.
pub const DRIVEN_MASS_KG: f32 = 1000.0;
pub const DRIVEN_INERTIA_KG_M2: f32 = 100.0;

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
pub(super) struct Sim {
    pub(super) world: PhysicsWorld,
    pub(super) object: RigidBodyHandle,
    pub(super) bodies: Vec<RigidBodyHandle>,
    pub(super) joints: Vec<Option<MultibodyJointHandle>>,
    /// Per body, its joint's value at the grasp ([`grasp_value`]; 0 for a kinematic body):
    /// rapier's joint coordinates are relative to it.
    pub(super) grasp_values: Vec<f32>,
    /// Per-step records, when the test is traced.
    pub(super) trace: Option<Vec<StepTrace>>,
    /// Steps simulated since the test started (a gravity direction counts from its snapshot).
    pub(super) steps: u32,
    /// The multibodies' driven roots, one per group of finger chains.
    roots: Vec<DrivenRoot>,
    /// Gravity in the world; rapier's follows it, turned into the hands' frame there.
    pub(super) gravity_world: Vec3,
    /// Where the hands are, when rapier simulates in their frame ([`SimFrame::Hands`]).
    hands: Option<HandsFrame>,
}

/// The hands' frame rapier simulates in: its world pose at the last step and its twist over
/// that step.
#[derive(Clone, Copy, Debug)]
struct HandsFrame {
    world_from_hands: Pose,
    twist: Twist,
}

/// Whether a test of `bodies` can run in the hands' frame: no compliant wrist (its palm lags
/// the arm by its own inertia, which the frame would not give it) and no kinematic body that
/// moves in the hands (a palm squeeze, the kinematic grip), since rapier gives a multibody
/// with a moving kinematic root no velocity.
fn simulates_in_hands(bodies: &[ShakeBody], frame: SimFrame) -> bool {
    frame == SimFrame::Hands
        && bodies.iter().all(|body| match body.drive {
            BodyDrive::Wrist(_) => false,
            BodyDrive::Kinematic => body.world_from_body_grasp == body.world_from_body_squeezed,
            BodyDrive::Joint(_) => true,
        })
}

/// A heavy, gravity-free dynamic body without colliders that follows a hand body's path exactly
/// (its pose and velocity are reset every step) and carries, as a multibody, some of a
/// kinematic body's finger chains, or a compliant wrist's hand root and all its chains. rapier
/// gives the links of a moving kinematic multibody root no velocity, so the root must be dynamic for friction to carry the object with the fingers; one
/// root per chain group (chains joined by mimic couplings share one) keeps each multibody small,
/// and its mass matrix, which rapier rebuilds every substep, cheap. The chains are decoupled
/// anyway: their common parent moves as prescribed whatever they push on it. In the hands'
/// frame the root is a fixed body instead: it stands still, and its chains have no root degrees
/// of freedom.
#[derive(Clone, Copy, Debug)]
struct DrivenRoot {
    /// The kinematic body whose path it follows.
    follows: usize,
    handle: RigidBodyHandle,
    /// Where it was put at the last step.
    at: Pose,
}

impl DrivenRoot {
    /// A driven root following body `follows` (`body`), inserted at its grasp pose; `fixed` in
    /// the hands' frame, where it stands still and gives its chains no degrees of freedom.
    fn insert(world: &mut PhysicsWorld, follows: usize, body: &ShakeBody, fixed: bool) -> Self {
        let at = body.world_from_body_grasp;
        if fixed {
            return DrivenRoot {
                follows,
                handle: world.insert_body(RigidBodyBuilder::fixed().pose(at)),
                at,
            };
        }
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

impl Sim {
    /// The world of one test: the object at the origin, then per body in order its rigid body,
    /// colliders and joint (a chain group's driven root just before its first joint), then the
    /// servos' armature and the mimic couplings.
    pub(super) fn build(object: &ShakeObject, bodies: &[ShakeBody], params: &ShakeParams) -> Result<Sim, ShakeError> {
        for (index, body) in bodies.iter().enumerate() {
            check_body(index, body)?;
        }
        let mut world = PhysicsWorld::new();
        world.narrow_phase = NarrowPhase::with_query_dispatcher(CullingDispatcher::new(object.planes.clone()));
        world.integration_parameters = integration_parameters(params);
        let object_handle = world.insert_body(RigidBodyBuilder::dynamic().can_sleep(false));
        for (shape, mass_kg) in object.colliders(params.object_colliders) {
            let collider = ColliderBuilder::new(shape)
                .mass(mass_kg)
                .friction(params.friction)
                .collision_groups(OBJECT_GROUPS);
            world
                .colliders
                .insert_with_parent(collider, object_handle, &mut world.bodies);
        }
        let in_hands = simulates_in_hands(bodies, params.frame);
        let mut scene = SceneBuilder {
            world,
            bodies,
            fixed_roots: in_hands,
            group_of: chain_groups(bodies),
            handles: Vec::with_capacity(bodies.len()),
            roots: Vec::new(),
            group_roots: Vec::new(),
        };
        let mut joints = Vec::with_capacity(bodies.len());
        for (index, body) in bodies.iter().enumerate() {
            let handle = scene.insert_body(body, params.friction);
            joints.push(scene.insert_joint(index, handle)?);
            scene.handles.push(handle);
        }
        let SceneBuilder {
            mut world,
            handles,
            roots,
            ..
        } = scene;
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
            gravity_world: Vec3::new(0.0, 0.0, -params.gravity_m_s2),
            hands: in_hands.then_some(HandsFrame {
                world_from_hands: Pose::IDENTITY,
                twist: Twist::default(),
            }),
        })
    }

    /// A copy of the whole simulation state with fresh pipeline workspaces.
    pub(super) fn snapshot(&self) -> Sim {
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
            gravity_world: self.gravity_world,
            hands: self.hands,
        }
    }

    /// Appends this step's record when tracing, with the servo targets at `squeeze`.
    pub(super) fn record_step(&mut self, bodies: &[ShakeBody], phase: usize, squeeze: f32, slip: (f32, f32)) {
        if self.trace.is_none() {
            return;
        }
        let object_position_m = self.world_from_object().translation.into();
        let Some(trace) = self.trace.as_mut() else { return };
        let w = &self.world;
        let dt = w.integration_parameters.dt;
        let (mut contacts, mut normal_impulse, mut deepest) = (0, 0.0, 0.0f32);
        for collider in w.bodies[self.object].colliders() {
            for pair in w.narrow_phase.contact_pairs_with(*collider) {
                // A compound object's manifolds with parallel normals reach the solver merged
                // into clusters, which hold the impulses; the manifolds hold every point. Only
                // the points the solver used this step count: a cluster keeps the impulse of a
                // point it solved at an earlier step.
                for manifold in pair.solver_manifolds() {
                    contacts += manifold.data.solver_contacts.len();
                    for solved in &manifold.data.solver_contacts {
                        let point = manifold.points.get(solved.contact_indices()[0] as usize);
                        normal_impulse += point.map_or(0.0, |p| p.data.impulse);
                    }
                }
                for manifold in pair.manifolds() {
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
        let (mut driven_lag_m, mut driven_lag_rad) = (0.0f32, 0.0f32);
        for root in &self.roots {
            let actual = w.bodies[root.handle].position();
            driven_lag_m = driven_lag_m.max(actual.translation.distance(root.at.translation));
            // From the relative rotation's vector part: acos of a dot product near 1 is
            // all rounding in f32 (1.4e-3 rad for identical rotations).
            let relative = root.at.rotation.inverse() * actual.rotation;
            let half_sine = glam::Vec3::new(relative.x, relative.y, relative.z).length().min(1.0);
            driven_lag_rad = driven_lag_rad.max(2.0 * half_sine.asin());
        }
        trace.push(StepTrace {
            phase,
            time_s: self.steps as f32 * dt,
            slip_m: slip.0,
            slip_rad: slip.1,
            contacts,
            normal_force_n: normal_impulse / dt,
            deepest_penetration_m: deepest,
            object_position_m,
            driven_lag_m,
            driven_lag_rad,
            servo_errors,
        });
    }

    /// One step with the hands moved rigidly by `world_from_hands` and squeezed by the fraction
    /// `squeeze` (0 at the grasp, 1 fully squeezed): kinematic bodies are placed and servo
    /// targets set (coupled joints follow their masters through the multibody's couplings).
    /// In the hands' frame the bodies stay where the hands hold them and the object and
    /// gravity take the hands' motion instead ([`Sim::move_hands_frame`]).
    pub(super) fn step(&mut self, bodies: &[ShakeBody], world_from_hands: Pose, squeeze: f32) {
        let dt = self.world.integration_parameters.dt;
        let world_from_hands = match self.hands {
            Some(_) => {
                self.move_hands_frame(world_from_hands, dt);
                Pose::IDENTITY
            }
            None => {
                self.world.gravity = self.gravity_world;
                world_from_hands
            }
        };
        for (i, body) in bodies.iter().enumerate() {
            match &body.drive {
                BodyDrive::Kinematic | BodyDrive::Wrist(_) => {
                    let pose =
                        world_from_hands * body.world_from_body_grasp.lerp(&body.world_from_body_squeezed, squeeze);
                    if matches!(body.drive, BodyDrive::Kinematic) {
                        self.world.bodies[self.bodies[i]].set_next_kinematic_position(pose);
                    }
                    for r in 0..self.roots.len() {
                        if self.roots[r].follows == i && self.hands.is_none() {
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

    /// Moves the hands' frame to `world_from_hands` for the coming step: the object's velocities
    /// follow the frame's change of twist ([`velocities_in_moving_frame`]) and gravity turns
    /// into the frame at the step's middle.
    fn move_hands_frame(&mut self, world_from_hands: Pose, dt: f32) {
        let Some(hands) = self.hands.as_mut() else { return };
        let twist = frame_twist(&hands.world_from_hands, &world_from_hands, dt);
        let middle = hands.world_from_hands.rotation.slerp(world_from_hands.rotation, 0.5);
        self.world.gravity = middle.inverse() * self.gravity_world;
        let object = &mut self.world.bodies[self.object];
        let rotation = glam::Mat3::from_quat(*object.rotation());
        let motion = BodyMotion {
            centre: object.center_of_mass(),
            linvel: object.linvel(),
            angvel: object.angvel(),
            inertia: rotation
                * object.mass_properties().local_mprops.reconstruct_inertia_matrix()
                * rotation.transpose(),
        };
        let (linvel, angvel) = velocities_in_moving_frame(&motion, &hands.twist, &twist, dt);
        object.set_linvel(linvel, true);
        object.set_angvel(angvel, true);
        *hands = HandsFrame {
            world_from_hands,
            twist,
        };
    }

    /// Whether rapier simulates in the hands' frame ([`SimFrame::Hands`] where it is exact).
    #[cfg(test)]
    pub(super) fn in_hands_frame(&self) -> bool {
        self.hands.is_some()
    }

    /// The object's pose in the world (rapier holds it in the hands' frame there).
    pub(super) fn world_from_object(&self) -> Pose {
        let pose = *self.world.bodies[self.object].position();
        match self.hands {
            Some(hands) => hands.world_from_hands * pose,
            None => pose,
        }
    }

    /// Puts the object back at `pose` (in the world), at rest ([`seat`] holds it so before
    /// every step).
    pub(super) fn hold_object(&mut self, pose: Pose) {
        let pose = match self.hands {
            Some(hands) => hands.world_from_hands.inverse() * pose,
            None => pose,
        };
        let object = &mut self.world.bodies[self.object];
        object.set_position(pose, true);
        object.set_linvel(Vec3::ZERO, true);
        object.set_angvel(Vec3::ZERO, true);
    }
}

/// How far apart a link and the object get a contact point (m): rapier's default, set here
/// because the narrow phase's culling relies on it being at least
/// [`MIN_CULL_REACH_M`](super::culling::MIN_CULL_REACH_M). A 5 mm distance saved 4% of a test
/// but changed its slip, so it would change verdicts
/// (docs/measurements/2026-12-25-shake-cost-and-convergence.md).
pub(super) const CONTACT_PREDICTION_M: f32 = 0.02;

/// rapier's integration parameters for the test's settings.
pub(super) fn integration_parameters(params: &ShakeParams) -> IntegrationParameters {
    IntegrationParameters {
        dt: params.timestep_s,
        num_solver_iterations: params.substeps,
        num_internal_pgs_iterations: params.solver_iterations,
        friction_in_bias_pass: params.friction_in_bias_pass,
        // Recycled (stale) contact points let the object twist out of rotating hands.
        contact_recycling: false,
        contact_softness: SpringCoefficients::new(params.contact_frequency_hz, params.contact_damping_ratio),
        normalized_max_corrective_velocity: params.max_corrective_velocity_m_s,
        normalized_prediction_distance: CONTACT_PREDICTION_M,
        friction_model: match params.friction_model {
            FrictionModelName::Simplified => FrictionModel::Simplified,
            FrictionModelName::Coulomb => FrictionModel::Coulomb,
        },
        ..IntegrationParameters::default()
    }
}

/// The world while its hand bodies are inserted in order, with the driven roots made so far.
struct SceneBuilder<'a> {
    world: PhysicsWorld,
    bodies: &'a [ShakeBody],
    /// Per body, its chain group ([`chain_groups`]).
    group_of: Vec<Option<usize>>,
    /// The rigid bodies inserted so far, in body order.
    handles: Vec<RigidBodyHandle>,
    roots: Vec<DrivenRoot>,
    /// Whether the roots are fixed (the hands' frame).
    fixed_roots: bool,
    /// Per chain group, its root's index in `roots` (wrists have roots of their own).
    group_roots: Vec<usize>,
}

impl SceneBuilder<'_> {
    /// Inserts `body`'s rigid body at its grasp pose, with its colliders.
    fn insert_body(&mut self, body: &ShakeBody, friction: f32) -> RigidBodyHandle {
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
        let world = &mut self.world;
        let handle = world.insert_body(builder.pose(body.world_from_body_grasp));
        for (body_from_shape, shape) in &body.colliders {
            let collider = ColliderBuilder::new(shape.clone())
                .position(*body_from_shape)
                .density(0.0)
                .friction(friction)
                .collision_groups(LINK_GROUPS);
            world.colliders.insert_with_parent(collider, handle, &mut world.bodies);
        }
        handle
    }

    /// The joint of body `index` (inserted as `handle`): none for a kinematic body, a wrist
    /// from a driven root of its own, or a servo from its parent (a chain group's driven root
    /// when the parent is kinematic).
    fn insert_joint(
        &mut self,
        index: usize,
        handle: RigidBodyHandle,
    ) -> Result<Option<MultibodyJointHandle>, ShakeError> {
        let body = &self.bodies[index];
        let (parent, joint, closes_a_loop) = match &body.drive {
            BodyDrive::Kinematic => return Ok(None),
            BodyDrive::Wrist(w) => {
                let root = DrivenRoot::insert(&mut self.world, index, body, false);
                self.roots.push(root);
                (root.handle, wrist_joint(&w.wrist), "its wrist would close a loop")
            }
            BodyDrive::Joint(j) => {
                let parent = match self.group_of[index] {
                    Some(group) => self.group_root(group, j.parent),
                    None => self.handles[j.parent],
                };
                let world_from_parent = &self.bodies[j.parent].world_from_body_grasp;
                let joint = servo_joint(
                    j,
                    world_from_parent,
                    &body.world_from_body_grasp,
                    grasp_value(self.bodies, index),
                );
                (parent, joint, "its joint would close a loop")
            }
        };
        let inserted = self.world.multibody_joints.insert(parent, handle, joint, true);
        inserted.map(Some).ok_or(ShakeError::InvalidBody {
            index,
            reason: closes_a_loop,
        })
    }

    /// The driven root of chain group `group`, inserted (following body `parent`) the first
    /// time the group is met.
    fn group_root(&mut self, group: usize, parent: usize) -> RigidBodyHandle {
        if group == self.group_roots.len() {
            self.group_roots.push(self.roots.len());
            self.roots.push(DrivenRoot::insert(
                &mut self.world,
                parent,
                &self.bodies[parent],
                self.fixed_roots,
            ));
        }
        self.roots[self.group_roots[group]].handle
    }
}
