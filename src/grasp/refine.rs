//! Stage 6 as pure functions: the hand pose a C-shape stands for, the refinement objective the
//! particle swarm maximises (palm phase, then joint phase), and close-until-contact.

use super::hand_object::{max_penetration_of_links, pose_quality, pose_quality_within, LinkTerms};
use super::pso::SearchBox;
use crate::grasp::hand_object::ShapeComplementarityParams;
use crate::grasp::pso::PsoParams;
use crate::hand::{Hand, HandPose};
use crate::math::{Pose, Quat, Vec3};
use crate::object::{ObjectSolid, PointCloud};
use crate::params::{in_range, ParamResult};
use serde::{Deserialize, Serialize};

/// What the refinement objective sees of a pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseQuality {
    pub shape_complementarity: f32,
    pub penetration_m: f32,
}

/// Everything the objective needs, borrowed from the hand and object resources.
pub struct Refiner<'a> {
    pub hand: &'a Hand,
    pub cloud: &'a PointCloud,
    /// The physics solid penetration is also measured against; `None` measures it against the
    /// cloud alone (`close_fingers.penetration_against = "surface_points"`).
    pub solid: Option<&'a ObjectSolid>,
    pub sc: &'a ShapeComplementarityParams,
    pub penetration_tolerance_m: f32,
}

/// Which part of the pose a swarm moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PsoPhase {
    /// Palm translation and rotation (6 values, palm frame), joints fixed.
    Palm,
    /// Finger joint values, palm fixed.
    Joints,
}

impl Refiner<'_> {
    /// Shape complementarity and penetration at `pose`.
    pub fn quality(&self, pose: &HandPose) -> PoseQuality {
        self.quality_reusing(pose, &LinkTerms::default(), None)
    }

    /// [`Self::quality`], bit for bit, taking the share of links that sit where `reuse`
    /// recorded them from there; with `record`, this pose's shares are written there.
    pub fn quality_reusing(&self, pose: &HandPose, reuse: &LinkTerms, record: Option<&mut LinkTerms>) -> PoseQuality {
        let links = self.links_at(pose);
        let (shape_complementarity, penetration_m) =
            pose_quality(self.hand, &links, self.cloud, self.solid, self.sc, reuse, record);
        PoseQuality {
            shape_complementarity,
            penetration_m,
        }
    }

    /// [`Self::fitness`] of [`Self::quality_reusing`] at `pose`, bit for bit, without computing
    /// shape complementarity where the pose penetrates beyond the tolerance (its fitness
    /// depends on the depth alone there).
    pub fn fitness_reusing(&self, pose: &HandPose, reuse: &LinkTerms) -> f32 {
        let links = self.links_at(pose);
        let within = self.penetration_tolerance_m;
        match pose_quality_within(self.hand, &links, self.cloud, self.solid, self.sc, reuse, within) {
            (Some(shape_complementarity), _) => shape_complementarity,
            (None, penetration_m) => self.penalty(penetration_m),
        }
    }

    /// The swarm's fitness: shape complementarity when penetration is within the tolerance;
    /// otherwise [`Self::penalty`].
    pub fn fitness(&self, q: PoseQuality) -> f32 {
        if q.penetration_m - self.penetration_tolerance_m <= 0.0 {
            q.shape_complementarity
        } else {
            self.penalty(q.penetration_m)
        }
    }

    /// The fitness of a pose penetrating beyond the tolerance: below -1, falling with depth, so
    /// any feasible pose beats any infeasible one.
    fn penalty(&self, penetration_m: f32) -> f32 {
        -1.0 - 100.0 * (penetration_m - self.penetration_tolerance_m)
    }

    /// The world poses of the hand's links at `pose`.
    fn links_at(&self, pose: &HandPose) -> Vec<Pose> {
        let mut links = Vec::with_capacity(self.hand.model.links.len());
        self.hand
            .world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
        links
    }

    /// The search box of a phase around `base`.
    pub fn search_box(&self, phase: PsoPhase, base: &HandPose, params: &PsoParams) -> SearchBox {
        match phase {
            PsoPhase::Palm => SearchBox {
                centre: vec![0.0; 6],
                half_range: [[params.palm_translation_m; 3], [params.palm_rotation_rad; 3]].concat(),
            },
            PsoPhase::Joints => {
                let joints = self.finger_joints();
                SearchBox {
                    centre: joints.iter().map(|&j| base.joints[j]).collect(),
                    half_range: vec![params.joint_range_rad; joints.len()],
                }
            }
        }
    }

    /// The actuated finger joints, in profile order: the joint phase's dimensions.
    pub fn finger_joints(&self) -> Vec<usize> {
        self.hand
            .fingers
            .iter()
            .flat_map(|f| f.joints.iter().copied())
            .collect()
    }

    /// The pose a particle at `x` stands for, in `phase`, around `base`.
    pub fn decode(&self, phase: PsoPhase, base: &HandPose, x: &[f32]) -> HandPose {
        match phase {
            PsoPhase::Palm => {
                let offset = Pose::from_parts(
                    Vec3::new(x[0], x[1], x[2]),
                    Quat::from_scaled_axis(Vec3::new(x[3], x[4], x[5])),
                );
                HandPose {
                    world_from_palm: base.world_from_palm * offset,
                    joints: base.joints.clone(),
                }
            }
            PsoPhase::Joints => {
                let mut joints = base.joints.clone();
                for (k, j) in self
                    .hand
                    .fingers
                    .iter()
                    .flat_map(|f| f.joints.iter().copied())
                    .enumerate()
                {
                    joints[j] = self.hand.model.joints[j].clamp(x[k]);
                }
                crate::hand::kinematics::resolve_mimic(&self.hand.model, &mut joints);
                HandPose {
                    world_from_palm: base.world_from_palm,
                    joints,
                }
            }
        }
    }

    /// Closes each finger from `pose` in joint steps of `step` until the next step would
    /// penetrate beyond the tolerance, backing off to the last step that does not; a finger
    /// that already penetrates is first opened until it no longer does.
    pub fn close_until_contact(&self, pose: &HandPose, step: f32) -> HandPose {
        self.step_fingers(pose, step, true)
    }

    /// Opens, in joint steps of `step`, each finger that penetrates the object beyond the
    /// tolerance until it no longer does (or reaches its limit); other fingers stay.
    pub fn open_until_free(&self, pose: &HandPose, step: f32) -> HandPose {
        self.step_fingers(pose, step, false)
    }

    /// Backs the palm off along its approach axis in steps of `step` (at most `max_travel`)
    /// until the hand no longer penetrates beyond the tolerance; knuckles and thumb base stand
    /// proud of the palm surface, so the C-shape's palm pose can start slightly inside.
    pub fn retreat_until_free(&self, pose: &HandPose, step: f32, max_travel: f32) -> HandPose {
        let mut out = pose.clone();
        let mut travel = 0.0;
        while travel + step <= max_travel && self.quality(&out).penetration_m > self.penetration_tolerance_m {
            travel += step;
            out.world_from_palm = pose.world_from_palm * Pose::from_translation(Vec3::new(-travel, 0.0, 0.0));
        }
        out
    }

    fn step_fingers(&self, pose: &HandPose, step: f32, close: bool) -> HandPose {
        let hand = self.hand;
        let mut q = pose.joints.clone();
        let mut links = Vec::with_capacity(hand.model.links.len());
        for (f, finger) in hand.fingers.iter().enumerate() {
            let finger_links: Vec<usize> = (0..hand.model.links.len())
                .filter(|&l| hand.finger_of_link[l] == Some(f) && !hand.model.links[l].colliders.is_empty())
                .collect();
            let penetrates = |q: &[f32], links: &mut Vec<Pose>| {
                hand.world_from_links(&pose.world_from_palm, q, links);
                max_penetration_of_links(hand, &finger_links, links, self.cloud, self.solid)
                    > self.penetration_tolerance_m
            };
            let moved = |q: &[f32], direction: f32| {
                let mut next = q.to_vec();
                for (&j, &s) in finger.joints.iter().zip(&finger.closing_sign) {
                    next[j] = hand.model.joints[j].clamp(q[j] + direction * s * step);
                }
                crate::hand::kinematics::resolve_mimic(&hand.model, &mut next);
                next
            };
            // A non-finite step (NaN in a sign, mimic or joint value) never settles into
            // `next == q`: stop on it, and after a bounded number of steps in any case.
            let settled = |next: &[f32], q: &[f32]| next == q || next.iter().any(|v| !v.is_finite());
            let max_steps = max_finger_steps(step);
            let mut steps = 0;
            while steps < max_steps && penetrates(&q, &mut links) {
                let next = moved(&q, -1.0);
                if settled(&next, &q) {
                    break;
                }
                q = next;
                steps += 1;
            }
            if !close {
                continue;
            }
            steps = 0;
            while steps < max_steps {
                let next = moved(&q, 1.0);
                if settled(&next, &q) || penetrates(&next, &mut links) {
                    break;
                }
                q = next;
                steps += 1;
            }
        }
        HandPose {
            world_from_palm: pose.world_from_palm,
            joints: q,
        }
    }
}

/// Most joint steps one finger moves in one direction: a full turn of a revolute joint.
fn max_finger_steps(step: f32) -> usize {
    let steps = std::f32::consts::TAU / step.abs();
    if steps.is_finite() {
        (steps.ceil() as usize).clamp(1, 100_000)
    } else {
        1
    }
}

/// The finger refinement method of stage 6.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CloseMethod {
    /// Particle swarm optimisation of shape complementarity (the paper).
    Pso,
    /// Close each finger in joint steps until it touches (the published code).
    CloseUntilContact,
}

impl CloseMethod {
    /// The name written to the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            CloseMethod::Pso => "pso",
            CloseMethod::CloseUntilContact => "close_until_contact",
        }
    }
}

/// When close-until-contact stops a finger.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ClosingRule {
    /// Before the next step would penetrate beyond `penetration_tolerance_m`; the contacts are
    /// taken at that pose.
    #[default]
    Penetration,
    /// Once the count of object points inside the hand's link boxes rises, with no tolerance; a
    /// finger that never touches goes to 0, the contacts are taken at the touching step and the
    /// grasp is stored one step back (the published code).
    BoxHits,
}

/// What refinement measures a hand's penetration against.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PenetrationAgainst {
    /// The sampled surface points inside a link, and each link's exact depth into the physics
    /// shapes the shake test simulates, whichever is deeper.
    SurfaceAndPhysics,
    /// The sampled surface points inside a link alone (a link can sink between points, and
    /// into physics shapes fatter than the surface).
    SurfacePoints,
}

/// Stage 6, close_fingers.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CloseFingersParams {
    pub method: CloseMethod,
    /// Deepest allowed penetration of a hand link into the object (m), as
    /// `penetration_against` measures it.
    pub penetration_tolerance_m: f32,
    /// What penetration is measured against.
    pub penetration_against: PenetrationAgainst,
    pub pso: PsoParams,
    /// Joint step of `close_until_contact` (rad).
    pub closing_step_rad: f32,
    /// When a closing finger stops.
    pub closing_rule: ClosingRule,
    /// `box_hits`: the joints of a finger other than its last (the thumb's rotation) are held
    /// at this value while only the last closes; unset keeps them where the pose has them.
    pub opposition_rad: Option<f32>,
    /// With `method = "pso"`: close the fingers until contact after the swarm, so contacts are
    /// taken where the fingers reach the object (the paper, and the Kiatos code).
    pub close_after_pso: bool,
    /// Longest palm retreat along the approach axis when the initial hand pose penetrates (m).
    pub max_retreat_m: f32,
}

impl Default for CloseFingersParams {
    fn default() -> Self {
        Self {
            method: CloseMethod::Pso,
            penetration_tolerance_m: 0.001,
            penetration_against: PenetrationAgainst::SurfaceAndPhysics,
            pso: PsoParams::default(),
            closing_step_rad: 0.05,
            closing_rule: ClosingRule::Penetration,
            opposition_rad: None,
            close_after_pso: true,
            max_retreat_m: 0.03,
        }
    }
}

impl CloseFingersParams {
    /// Checks every value's range, `pso` included; the message names the key
    /// (`close_fingers.*`).
    pub fn validate(&self) -> ParamResult {
        in_range(
            "close_fingers.penetration_tolerance_m",
            self.penetration_tolerance_m,
            0.0,
            0.05,
        )?;
        in_range("close_fingers.closing_step_rad", self.closing_step_rad, 1e-4, 1.0)?;
        in_range("close_fingers.max_retreat_m", self.max_retreat_m, 0.0, 0.5)?;
        if let Some(v) = self.opposition_rad {
            in_range("close_fingers.opposition_rad", v, -6.3, 6.3)?;
        }
        self.pso.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::rh8d;

    /// A cylinder of radius `r` along the palm frame's z (the C axis), centred `d` in front.
    fn cylinder(r: f32, d: f32) -> PointCloud {
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for i in 0..120 {
            let a = i as f32 / 120.0 * std::f32::consts::TAU;
            for k in -30..=30 {
                let n = Vec3::new(a.cos(), a.sin(), 0.0);
                pts.push(Vec3::new(d, 0.04, 0.0) + r * n + Vec3::Z * (k as f32 * 0.003));
                nrm.push(n);
            }
        }
        PointCloud::new(pts, nrm)
    }

    #[test]
    fn close_until_contact_stops_without_penetration_and_closes_fingers() {
        let pair = rh8d();
        let hand = &pair.right;
        let cloud = cylinder(0.03, 0.05);
        let sc = ShapeComplementarityParams::default();
        let refiner = Refiner {
            hand,
            cloud: &cloud,
            solid: None,
            sc: &sc,
            penetration_tolerance_m: 0.002,
        };
        let start = HandPose {
            world_from_palm: Pose::IDENTITY,
            joints: hand.preshape_joints(0.0),
        };
        let closed = refiner.close_until_contact(&start, 0.05);
        let q = refiner.quality(&closed);
        assert!(q.penetration_m <= 0.002 + 1e-6, "{q:?}");
        let moved = hand
            .fingers
            .iter()
            .filter(|f| closed.joints[f.joints[0]] > start.joints[f.joints[0]])
            .count();
        assert!(moved >= 2, "only {moved} fingers closed");
    }

    /// Issue 12: a NaN closing sign (or mimic multiplier, or joint value) made
    /// `step_fingers` loop forever, its `next == q` stop never true for NaN.
    #[test]
    fn nan_closing_sign_does_not_loop_in_step_fingers() {
        let pair = rh8d();
        let mut hand = pair.right.clone();
        for f in &mut hand.fingers {
            f.closing_sign.iter_mut().for_each(|s| *s = f32::NAN);
        }
        let cloud = cylinder(0.03, 0.05);
        let sc = ShapeComplementarityParams::default();
        let refiner = Refiner {
            hand: &hand,
            cloud: &cloud,
            solid: None,
            sc: &sc,
            penetration_tolerance_m: 0.002,
        };
        let start = HandPose {
            world_from_palm: Pose::IDENTITY,
            joints: pair.right.preshape_joints(0.3),
        };
        let started = std::time::Instant::now();
        let closed = refiner.close_until_contact(&start, 0.05);
        let opened = refiner.open_until_free(&start, 0.05);
        assert!(started.elapsed().as_secs_f64() < 10.0);
        assert_eq!(closed.joints.len(), start.joints.len());
        assert_eq!(opened.joints.len(), start.joints.len());
        let mut nan_joints = start.clone();
        nan_joints.joints[hand.fingers[1].joints[0]] = f32::NAN;
        assert!(!nan_joints.is_finite(), "a NaN joint makes the pose non-finite");
        let _ = refiner.close_until_contact(&nan_joints, 0.05);
    }
}
