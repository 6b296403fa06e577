//! ECS components: one fact each. Grasp candidates carry the facts of the stages they passed;
//! a candidate a stage rejects gets `Rejected` and is left alone by later stages.

use crate::grasp::hand_object::ContactPoint;
use crate::grasp::pso::{Particle, SearchBox, SwarmBest};
use crate::grasp::refine::{HandPose, PsoPhase};
use crate::hand::Side;
use crate::math::{Pose, Vec3};
use crate::schedule::CloseMethod;
use bevy_ecs::prelude::*;

/// Which hand a candidate is for.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct HandSide(pub Side);

/// The candidate's index among its side's samples: with the side, its stable identity.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct SampleIndex(pub u32);

/// The sampled surface point, object frame.
#[derive(Component, Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub point_index: u32,
    pub position_object_frame: Vec3,
}

/// The smoothed outward surface normal at the point; the palm approaches against it.
#[derive(Component, Clone, Copy, Debug)]
pub struct ApproachNormal(pub Vec3);

/// The first C-shape configuration and rotation that did not collide.
#[derive(Component, Clone, Copy, Debug)]
pub struct CShapeFit {
    pub config: usize,
    pub rotation_rad: f32,
}

/// The C-shape pose after the approach, object frame.
#[derive(Component, Clone, Copy, Debug)]
pub struct WorldFromCShape(pub Pose);

/// How far the approach moved the C-shape.
#[derive(Component, Clone, Copy, Debug)]
pub struct ApproachTravel(pub f32);

/// Object points the C-shape encloses (cloud indices, ascending).
#[derive(Component, Clone, Debug)]
pub struct EnclosedPoints(pub Vec<u32>);

/// The hand pose the C-shape stands for, before refinement.
#[derive(Component, Clone, Debug)]
pub struct InitialHandPose(pub HandPose);

/// The current (and, after close_fingers, final) hand pose.
#[derive(Component, Clone, Debug)]
pub struct CurrentHandPose(pub HandPose);

/// What close_fingers did: method, shape complementarity before and after, penetration.
#[derive(Component, Clone, Copy, Debug)]
pub struct Refinement {
    pub method: CloseMethod,
    pub shape_complementarity_initial: f32,
    pub shape_complementarity: f32,
    pub penetration_m: f32,
    pub pso_iterations: u32,
}

/// Contact points at the final pose.
#[derive(Component, Clone, Debug)]
pub struct Contacts(pub Vec<ContactPoint>);

/// Why a stage dropped the candidate.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Rejected {
    CShapeCollision,
    TooFewEnclosed,
    Penetration,
    NoContacts,
}

/// The link whose collider held the deepest object point when a grasp was rejected for
/// penetration (for the per-link rejection figures).
#[derive(Component, Clone, Copy, Debug)]
pub struct PenetratingLink(pub usize);

impl Rejected {
    /// The stage that rejects for this reason.
    pub fn stage(self) -> &'static str {
        match self {
            Rejected::CShapeCollision => "fit_c_shape",
            Rejected::TooFewEnclosed => "approach",
            Rejected::Penetration => "close_fingers",
            Rejected::NoContacts => "contacts",
        }
    }

    /// The reason's name in the manifest.
    pub fn as_str(self) -> &'static str {
        match self {
            Rejected::CShapeCollision => "c_shape_collision",
            Rejected::TooFewEnclosed => "too_few_enclosed",
            Rejected::Penetration => "penetration",
            Rejected::NoContacts => "no_contacts",
        }
    }
}

/// A grasp candidate's particle swarm for the current refinement phase.
#[derive(Component, Clone, Debug)]
pub struct Swarm {
    pub phase: PsoPhase,
    pub search: SearchBox,
    pub base: HandPose,
    pub best: SwarmBest,
    pub running: bool,
}

/// A particle of the swarm on grasp candidate `grasp`.
#[derive(Component, Clone, Debug)]
pub struct ParticleOf {
    pub grasp: Entity,
    pub index: u32,
}

/// The particle's motion state.
#[derive(Component, Clone, Debug)]
pub struct ParticleState(pub Particle);

/// Every link's pose at the final grasp, object frame (indexed like the hand's links).
#[derive(Component, Clone, Debug)]
pub struct FinalLinkPoses(pub Vec<Pose>);

/// A bimanual pair: its right and left grasp entities.
#[derive(Component, Clone, Copy, Debug)]
pub struct GraspPairOf {
    pub right: Entity,
    pub left: Entity,
}

/// The pair's stable identity: the two sample indices.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct PairKey {
    pub right_sample: u32,
    pub left_sample: u32,
}

/// Distance between the two palms.
#[derive(Component, Clone, Copy, Debug)]
pub struct PalmDistance(pub f32);

/// The pair's four bimanual metrics, raw.
#[derive(Component, Clone, Debug)]
pub struct PairMetrics(pub crate::metrics::BimanualMetrics);

/// Dropped by the per-object cap (stratified sample).
#[derive(Component, Clone, Copy, Debug)]
pub struct CappedOut;

/// The shake test's verdict and figures.
#[derive(Component, Clone, Debug)]
pub struct ShakeOutcome(pub crate::physics::ShakeResult);
