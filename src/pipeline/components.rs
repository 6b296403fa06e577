//! ECS components: one fact each. Grasp candidates carry the facts of the stages they passed;
//! a candidate a stage rejects gets `Rejected` and is left alone by later stages.

use crate::grasp::hand_object::{ContactPoint, LinkTerms};
use crate::grasp::local_frame::LocalFrame;
use crate::grasp::pso::{Particle, SearchBox, SwarmBest};
use crate::grasp::refine::CloseMethod;
use crate::grasp::refine::PsoPhase;
use crate::hand::{HandPose, Side};
use crate::math::{Pose, Vec3};
use crate::rejection::RejectionReason;
use bevy_ecs::prelude::*;

/// Which hand a candidate is for.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct HandSide(pub Side);

/// The candidate's stable identity with its side: the index of its surface sample and, when a
/// sample yields one candidate per fitting rotation (`fit_c_shape.candidates =
/// "every_rotation"`), the index of its rotation in the schedule's list.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SampleIndex {
    pub sample: u32,
    pub rotation: Option<u8>,
}

impl SampleIndex {
    /// A sample's only (or first) candidate.
    pub fn new(sample: u32) -> Self {
        Self { sample, rotation: None }
    }

    /// A key for seed derivation, unique per candidate (fits in 40 bits).
    pub fn seed_key(self) -> u64 {
        (self.sample as u64) << 8 | self.rotation.map_or(0, |r| r as u64 + 1)
    }

    /// The id suffix: `0004`, or `0004r2` for rotation 2's candidate.
    pub fn label(self) -> String {
        match self.rotation {
            None => format!("{:04}", self.sample),
            Some(r) => format!("{:04}r{r}", self.sample),
        }
    }
}

/// The sampled surface point, object frame.
#[derive(Component, Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub point_index: u32,
    pub position_object_frame: Vec3,
}

/// The local frame at the point (normal, curvature axis, binormal), object frame; the palm
/// approaches against the normal.
#[derive(Component, Clone, Copy, Debug)]
pub struct SurfaceFrame(pub LocalFrame);

/// The C-shape configuration and rotation (index into the schedule's list, and angle) fitted.
#[derive(Component, Clone, Copy, Debug)]
pub struct CShapeFit {
    pub config: usize,
    pub rotation_index: usize,
    pub rotation_rad: f32,
}

/// The approach stage 4 ran to fit the candidate (`fit_c_shape.fitted_when =
/// "enough_enclosed"`): stage 5 takes it as it is instead of running the same approach again,
/// and removes it.
#[derive(Component, Clone, Debug)]
pub struct FitApproach(pub crate::stage::Approached);

/// The C-shape candidate frame after the approach (x the C's axis, z the approach), object frame.
#[derive(Component, Clone, Copy, Debug)]
pub struct WorldFromCandidate(pub Pose);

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

/// Where closing touched, when contacts are taken there rather than at the final pose
/// (`close_fingers.closing_rule = "box_hits"`: one step past the stored grasp).
#[derive(Component, Clone, Debug)]
pub struct TouchingHandPose(pub HandPose);

/// What close_fingers did: method, shape complementarity before and after, penetration.
#[derive(Component, Clone, Copy, Debug)]
pub struct Refinement {
    pub method: CloseMethod,
    pub shape_complementarity_initial: f32,
    pub shape_complementarity: f32,
    /// Deepest penetration of a link into the physics shapes the shake test simulates (exact).
    pub penetration_m: f32,
    /// Deepest sampled surface point inside a link.
    pub surface_penetration_m: f32,
    pub pso_iterations: u32,
}

/// Contact points at the final pose.
#[derive(Component, Clone, Debug)]
pub struct Contacts(pub Vec<ContactPoint>);

/// Why a stage dropped the candidate.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Rejected(pub RejectionReason);

/// The link whose collider held the deepest object point when a grasp was rejected for
/// penetration (for the per-link rejection figures).
#[derive(Component, Clone, Copy, Debug)]
pub struct PenetratingLink(pub usize);

/// A particle swarm refining one phase of a grasp candidate's pose. It is its own entity, found
/// through the candidate's [`CandidateSwarms`], so that a candidate can hold a palm and a joint
/// swarm at once (`close_fingers.pso.phases = "alternating"`).
#[derive(Component, Clone, Debug)]
pub struct Swarm {
    pub side: crate::hand::Side,
    pub phase: PsoPhase,
    pub search: SearchBox,
    pub base: HandPose,
    /// The base pose's quality shares per link, reused by particles that leave links there.
    pub base_terms: LinkTerms,
    pub best: SwarmBest,
    pub running: bool,
    /// Whether the base follows the other swarm's best every iteration (alternating phases);
    /// then the best is folded from each iteration's own evaluations, never from particle
    /// bests scored against an older base.
    pub follows_other: bool,
    /// The swarm's particle entities, by particle index.
    pub particles: Vec<Entity>,
}

/// The swarms refining a grasp candidate now, by phase.
#[derive(Component, Clone, Copy, Debug, Default)]
pub struct CandidateSwarms {
    pub palm: Option<Entity>,
    pub joints: Option<Entity>,
}

/// A particle of swarm entity `swarm`.
#[derive(Component, Clone, Debug)]
pub struct ParticleOf {
    pub swarm: Entity,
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
    pub right: SampleIndex,
    pub left: SampleIndex,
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
