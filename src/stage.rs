//! Each stage's work on one entity, as one pure operation over the run's shared inputs (hand
//! pair, prepared object, schedule). The ECS systems call these over their entities in
//! parallel; the benchmarks and tests call the same functions.

use crate::config::RunConfig;
use crate::grasp::approach::{approach, Approach};
use crate::grasp::c_shape::{self, world_from_candidate, CShape, Fit, FitSearch, FittedWhen};
use crate::grasp::closing::{close_by_hit_count, points_in_link_boxes, PairLinkBoxes};
use crate::grasp::hand_object::{
    deepest_buried_link, deepest_penetrating_link, find_contacts, matched_contacts, max_penetration, solid_penetration,
    ContactPoint,
};
use crate::grasp::hand_object::{ContactMethod, MatchAgainst};
use crate::grasp::local_frame::{local_frame, LocalFrame};
use crate::grasp::pairing::{bimanual_contacts, first_collision};
use crate::grasp::refine::{ClosingRule, PenetrationAgainst, PoseQuality, Refiner};
use crate::grasp::sampling::on_side;
use crate::hand::{HandPair, HandPose, Side};
use crate::math::{Pose, Vec3};
use crate::metrics::BimanualMetrics;
use crate::object::PreparedObject;
use crate::rejection::RejectionReason;
use rand::{Rng, SeedableRng};

/// What every stage reads: the hand pair with its link boxes, the prepared object and the
/// schedule.
#[derive(Clone, Copy)]
pub struct StageInputs<'a> {
    pub hands: &'a HandPair,
    /// `hands`' link boxes ([`PairLinkBoxes::new`]), computed once for the pair.
    pub link_boxes: &'a PairLinkBoxes,
    pub object: &'a PreparedObject,
    pub params: &'a RunConfig,
}

/// An approached candidate: the C-shape pose after the slide and the side's enclosed points.
#[derive(Clone, Debug, PartialEq)]
pub struct Approached {
    pub approach: Approach,
    pub enclosed: Vec<u32>,
}

/// The refined pose judged against the initial one: both qualities, and the link to blame
/// when it penetrates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefinementVerdict {
    pub initial: PoseQuality,
    pub last: PoseQuality,
    pub rejected: Option<RejectionReason>,
    pub penetrating_link: Option<usize>,
    /// The refined pose's deepest link inside the physics solid, exact, whatever
    /// `close_fingers.penetration_against` says: what the shake test starts with.
    pub physics_penetration_m: f32,
    /// The refined pose's deepest sampled surface point inside a link.
    pub surface_penetration_m: f32,
}

/// A grasp as pair_hands sees it: its final palm pose and link poses.
#[derive(Clone, Copy)]
pub struct PairSide<'a> {
    pub world_from_palm: &'a Pose,
    pub world_from_links: &'a [Pose],
}

impl<'a> StageInputs<'a> {
    /// The refinement objective of `side`'s hand on this object.
    pub fn refiner(&self, side: Side) -> Refiner<'a> {
        Refiner {
            hand: self.hands.hand(side),
            cloud: &self.object.cloud,
            solid: match self.params.close_fingers.penetration_against {
                PenetrationAgainst::SurfaceAndPhysics => Some(&self.object.solid),
                PenetrationAgainst::SurfacePoints => None,
            },
            sc: &self.params.shape_complementarity,
            penetration_tolerance_m: self.params.close_fingers.penetration_tolerance_m,
        }
    }

    /// The C-shapes of the profile's configurations, most closed first.
    pub fn c_shapes(&self) -> Vec<CShape> {
        CShape::all(&self.hands.c_shapes, self.params.fit_c_shape.model)
    }

    /// The schedule's fitting rotations, rad.
    pub fn rotations_rad(&self) -> Vec<f32> {
        self.params
            .fit_c_shape
            .rotations_deg
            .iter()
            .map(|d| d.to_radians())
            .collect()
    }

    /// True when cloud point `i` lies on `side`'s half.
    pub fn on_side(&self, i: usize, side: Side) -> bool {
        on_side(
            self.object.cloud.points[i],
            self.params.sample_points.split_axis.index(),
            side,
        )
    }

    /// Stage 2: one of `side_points` (cloud indices), drawn with `seed`.
    pub fn draw_point(&self, side_points: &[u32], seed: u64) -> (u32, Vec3) {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let i = side_points[rng.random_range(0..side_points.len())];
        (i, self.object.cloud.points[i as usize])
    }

    /// Stage 3: the local frame at cloud point `point_index` (at `position`).
    pub fn orient(&self, point_index: u32, position: Vec3) -> LocalFrame {
        let cloud = &self.object.cloud;
        let p = &self.params.orient;
        let fallback = cloud.normals[point_index as usize];
        local_frame(cloud, position, p.normal_radius_m, p.max_neighbours as usize, fallback)
    }

    /// Stage 4: the C-shape fits at an oriented point of `side` (`shapes`, `rotations_rad`
    /// from [`Self::c_shapes`] and [`Self::rotations_rad`]). With `fitted_when =
    /// "enough_enclosed"` a collision-free configuration fits only once its approach encloses
    /// enough points, and the fit carries that approach: it is stage 5's for the same start,
    /// so stage 5 need not run it again.
    pub fn fit(
        &self,
        shapes: &[CShape],
        rotations_rad: &[f32],
        side: Side,
        point: Vec3,
        frame: &LocalFrame,
    ) -> Vec<(Fit, Option<Approached>)> {
        let p = &self.params.fit_c_shape;
        let search = FitSearch {
            shapes,
            rotations_rad,
            candidates: p.candidates,
            order: p.order,
        };
        let keep = |i: usize| self.on_side(i, side);
        let cloud = &self.object.cloud;
        match p.fitted_when {
            FittedWhen::CollisionFree => search.run(point, frame, cloud, keep, |_, _| Some(None)),
            FittedWhen::EnoughEnclosed => search.run(point, frame, cloud, keep, |config, start| {
                let approached = self.approach_from(&shapes[config], side, start);
                self.approach_rejection(&approached)
                    .is_none()
                    .then_some(Some(approached))
            }),
        }
    }

    /// Stage 5: the fitted C-shape `shape` slid in from the point until it touches, and the
    /// side's points it then encloses.
    pub fn approach(
        &self,
        shape: &CShape,
        side: Side,
        point: Vec3,
        frame: &LocalFrame,
        rotation_rad: f32,
    ) -> Approached {
        self.approach_from(shape, side, &world_from_candidate(point, frame, rotation_rad))
    }

    /// [`Self::approach`] from the candidate pose `start`.
    fn approach_from(&self, shape: &CShape, side: Side, start: &Pose) -> Approached {
        let p = &self.params.approach;
        let cloud = &self.object.cloud;
        let a = approach(
            shape,
            start,
            cloud,
            p.step_m,
            p.max_travel_m,
            self.params.run.max_approach_steps,
        );
        let enclosed = shape.enclosed_points(&a.world_from_candidate, cloud, |i| self.on_side(i, side));
        Approached { approach: a, enclosed }
    }

    /// Stage 5's verdict: too few enclosed points rejects the candidate.
    pub fn approach_rejection(&self, approached: &Approached) -> Option<RejectionReason> {
        (approached.enclosed.len() < self.params.approach.min_enclosed as usize)
            .then_some(RejectionReason::TooFewEnclosed)
    }

    /// Stage 6's start: the hand pose C-shape configuration `config` at `world_from_candidate`
    /// stands for, fingers at the preshape, opened where a finger would start inside the object,
    /// and the palm backed off until nothing penetrates (at most `close_fingers.max_retreat_m`).
    pub fn initial_pose(&self, side: Side, config: usize, world_from_candidate: &Pose) -> HandPose {
        let shape = CShape::new(&self.hands.c_shapes[config], self.params.fit_c_shape.model);
        let preshaped = HandPose {
            world_from_palm: c_shape::world_from_palm(
                world_from_candidate,
                &shape,
                self.params.fit_c_shape.hand_placement,
            ),
            joints: self.hands.preshape_joints(side, config),
        };
        let r = self.refiner(side);
        let cf = &self.params.close_fingers;
        let opened = r.open_until_free(&preshaped, cf.closing_step_rad);
        r.retreat_until_free(&opened, self.params.approach.step_m, cf.max_retreat_m)
    }

    /// Stage 6 by close-until-contact: every finger closed from `pose` until contact, by
    /// `close_fingers.closing_rule`; with `box_hits`, also the touching pose its contacts are
    /// taken at.
    pub fn close_until_contact(&self, side: Side, pose: &HandPose) -> (HandPose, Option<HandPose>) {
        let cf = &self.params.close_fingers;
        match cf.closing_rule {
            ClosingRule::Penetration => (self.refiner(side).close_until_contact(pose, cf.closing_step_rad), None),
            ClosingRule::BoxHits => {
                let hand = self.hands.hand(side);
                let boxes = self.link_boxes.of(side);
                let closed = close_by_hit_count(
                    hand,
                    boxes,
                    pose,
                    &self.object.cloud,
                    cf.closing_step_rad,
                    cf.opposition_rad,
                );
                (closed.pose, Some(closed.touching))
            }
        }
    }

    /// Stage 6's verdict on the refined pose `last` against the initial one.
    pub fn judge_refinement(&self, side: Side, initial: &HandPose, last: &HandPose) -> RefinementVerdict {
        let r = self.refiner(side);
        let (q0, q1) = (r.quality(initial), r.quality(last));
        let finite = last.is_finite() && q1.shape_complementarity.is_finite() && q1.penetration_m.is_finite();
        let links = self.world_from_links(side, last);
        let penetrating_link = if !finite {
            None
        } else if q1.penetration_m > r.penetration_tolerance_m {
            deepest_penetrating_link(r.hand, &links, r.cloud, r.solid).map(|(l, _)| l)
        } else {
            deepest_buried_link(r.hand, &links, r.cloud, r.penetration_tolerance_m).map(|(l, _)| l)
        };
        let penetrates = q1.penetration_m > r.penetration_tolerance_m || penetrating_link.is_some();
        let rejected = if !finite {
            Some(RejectionReason::NonFinitePose)
        } else {
            penetrates.then_some(RejectionReason::Penetration)
        };
        RefinementVerdict {
            initial: q0,
            last: q1,
            rejected,
            penetrating_link,
            physics_penetration_m: solid_penetration(r.hand, &links, &self.object.solid),
            surface_penetration_m: max_penetration(r.hand, &links, r.cloud),
        }
    }

    /// Every link's pose of `side`'s hand at `pose`, object frame.
    pub fn world_from_links(&self, side: Side, pose: &HandPose) -> Vec<Pose> {
        let mut links = Vec::new();
        self.hands
            .hand(side)
            .world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
        links
    }

    /// Stage 7: the object points touching `side`'s hand at `contact_pose` (`pose` when none),
    /// and its link poses at `pose`.
    pub fn contacts(
        &self,
        side: Side,
        pose: &HandPose,
        contact_pose: Option<&HandPose>,
    ) -> (Vec<ContactPoint>, Vec<Pose>) {
        let hand = self.hands.hand(side);
        let links = self.world_from_links(side, pose);
        let touching = contact_pose.map(|p| self.world_from_links(side, p));
        let at = touching.as_deref().unwrap_or(&links);
        let p = &self.params.contacts;
        let cloud = &self.object.cloud;
        let contacts = match (p.method, p.match_against) {
            (ContactMethod::LinkGeometry, _) => find_contacts(hand, at, cloud, p.tolerance_m),
            (ContactMethod::MatchedSurfacePoints, MatchAgainst::SurfaceCloud) => {
                matched_contacts(hand, at, cloud, None, p.match_radius_m)
            }
            (ContactMethod::MatchedSurfacePoints, MatchAgainst::PointsInLinkBoxes) => {
                let mut targets = Vec::new();
                points_in_link_boxes(self.link_boxes.of(side), at, cloud, &mut targets);
                matched_contacts(hand, at, cloud, Some(&targets), p.match_radius_m)
            }
        };
        (contacts, links)
    }

    /// Stage 8: the palm distance of a right and a left grasp, or why they do not pair (with
    /// the colliding links as `right+left` for a hand-hand collision).
    pub fn pair(&self, right: PairSide, left: PairSide) -> Result<f32, (RejectionReason, String)> {
        let p = &self.params.pair_hands;
        let (r, l) = (&self.hands.right, &self.hands.left);
        let d = p.distance_between.distance(
            (r, l),
            (right.world_from_palm, right.world_from_links),
            (left.world_from_palm, left.world_from_links),
        );
        let collision = || {
            p.collision_test
                .then(|| first_collision(r, right.world_from_links, l, left.world_from_links))
                .flatten()
        };
        if !(p.d_min_m..=p.d_max_m).contains(&d) {
            Err((RejectionReason::PairDistance, String::new()))
        } else if let Some((rl, ll)) = collision() {
            let names = format!("{}+{}", r.model.links[rl].name, l.model.links[ll].name);
            Err((RejectionReason::PairHandCollision, names))
        } else {
            Ok(d)
        }
    }

    /// Stage 9: the raw bimanual metrics of a pair from both hands' contacts.
    pub fn metrics(&self, right: &[ContactPoint], left: &[ContactPoint]) -> BimanualMetrics {
        let about = self.params.metrics.moment_origin.point(self.object.centre_of_mass);
        BimanualMetrics::compute(&bimanual_contacts(right, left, about), self.params.metrics.eps)
    }
}
