//! Stage 8 as pure functions: palm distance, hand-hand collision, the bimanual contact set,
//! and the stratified cap over force closure.

use super::hand_object::ContactPoint;
use crate::hand::Hand;
use crate::math::{DVec3, Pose, Vec3};
use crate::metrics::Contact;
use crate::params::{in_range, in_range_int, InvalidParam, ParamResult};
use serde::{Deserialize, Serialize};

/// Distance between the two palm frames' origins.
pub fn palm_distance(world_from_right_palm: &Pose, world_from_left_palm: &Pose) -> f32 {
    world_from_right_palm
        .translation
        .distance(world_from_left_palm.translation)
}

/// The centre of the palm link's collision geometry in its link frame, as the published code
/// takes the palm mesh's centre (open3d's `get_center`, the mean of the mesh's vertices): a
/// primitive's centre, a convex mesh's vertex mean, and for several colliders the mean of their
/// centres. A palm link without colliders gives its frame's origin.
pub fn palm_collider_centre(hand: &Hand) -> Vec3 {
    let colliders = &hand.model.links[hand.palm_link].colliders;
    if colliders.is_empty() {
        return Vec3::ZERO;
    }
    let centre_of = |c: &crate::hand::model::LinkCollider| match &c.geometry {
        crate::hand::model::Geometry::Convex { vertices } if !vertices.is_empty() => {
            c.link_from_shape * (vertices.iter().copied().sum::<Vec3>() / vertices.len() as f32)
        }
        _ => c.link_from_shape.translation,
    };
    colliders.iter().map(centre_of).sum::<Vec3>() / colliders.len() as f32
}

/// Between which points of the two hands the pair distance is measured
/// (`pair_hands.distance_between`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PairDistanceBetween {
    /// The palm frames' origins (the profiles' `palm_origin`, the palm's inner surface).
    #[default]
    PalmFrames,
    /// The centres of the palm links' collision geometry ([`palm_collider_centre`]), as the
    /// published code measures between its palm meshes' centres (`grasp_center`).
    PalmColliderCentres,
}

impl PairDistanceBetween {
    /// The distance between the right and the left hand at `right` and `left` (palm frame and
    /// link poses in the object frame), measured between the points `self` names.
    pub fn distance(self, hands: (&Hand, &Hand), right: (&Pose, &[Pose]), left: (&Pose, &[Pose])) -> f32 {
        match self {
            PairDistanceBetween::PalmFrames => palm_distance(right.0, left.0),
            PairDistanceBetween::PalmColliderCentres => {
                let at = |hand: &Hand, links: &[Pose]| links[hand.palm_link] * palm_collider_centre(hand);
                at(hands.0, right.1).distance(at(hands.1, left.1))
            }
        }
    }
}

/// True when any collider of one hand intersects any collider of the other (parry
/// intersection tests, after a bounding-sphere check).
pub fn hands_collide(right: &Hand, right_links: &[Pose], left: &Hand, left_links: &[Pose]) -> bool {
    first_collision(right, right_links, left, left_links).is_some()
}

/// The first (right link, left link) whose colliders intersect, in link order.
pub fn first_collision(right: &Hand, right_links: &[Pose], left: &Hand, left_links: &[Pose]) -> Option<(usize, usize)> {
    // The left colliders in the object frame, once, rather than once per right collider.
    let left_colliders: Vec<(usize, Vec3, f32, Pose, &dyn parry3d::shape::Shape)> = left_links
        .iter()
        .zip(&left.model.links)
        .enumerate()
        .flat_map(|(l, (pl, link))| {
            link.colliders.iter().map(move |c| {
                (
                    l,
                    *pl * c.bounding_centre_link_frame,
                    c.bounding_radius,
                    *pl * c.link_from_shape,
                    c.shape.as_ref(),
                )
            })
        })
        .collect();
    for (r, (pr, link)) in right_links.iter().zip(&right.model.links).enumerate() {
        for cr in &link.colliders {
            let centre_r = *pr * cr.bounding_centre_link_frame;
            let pose_r = *pr * cr.link_from_shape;
            for (l, centre_l, radius_l, pose_l, shape_l) in &left_colliders {
                if centre_r.distance(*centre_l) > cr.bounding_radius + radius_l {
                    continue;
                }
                if parry3d::query::intersection_test(&pose_r, cr.shape.as_ref(), pose_l, *shape_l)
                    .map_or(true, |i| i.intersecting)
                {
                    return Some((r, *l));
                }
            }
        }
    }
    None
}

/// The union of both hands' contacts as metric inputs (positions about `moment_origin`, the
/// object-frame point the moment arms are taken about, inward normals), right hand first, each
/// in its stored order, in float64.
pub fn bimanual_contacts(right: &[ContactPoint], left: &[ContactPoint], moment_origin: Vec3) -> Vec<Contact> {
    right
        .iter()
        .chain(left)
        .map(|c| {
            Contact::new(
                (c.position_object_frame - moment_origin).as_dvec3(),
                c.normal_inward.as_dvec3(),
            )
        })
        .collect()
}

/// Flattens contact positions (or normals) to `x, y, z, x, y, z, ...` as stored in `pairs`.
pub fn flatten(contacts: &[Contact], f: impl Fn(&Contact) -> DVec3) -> Vec<f64> {
    contacts.iter().flat_map(|c| f(c).to_array()).collect()
}

/// Indices of at most `cap` items, a stratified sample: items are ranked by `key` (ascending,
/// ties by index), split into thirds (best, middle, worst), and each third contributes evenly
/// spaced items, as DA2 does. Returns all indices when `cap` is 0 or not smaller than the count.
pub fn stratified_sample(keys: &[f64], cap: usize) -> Vec<usize> {
    let n = keys.len();
    if cap == 0 || cap >= n {
        return (0..n).collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| keys[a].total_cmp(&keys[b]).then(a.cmp(&b)));
    let bounds = [0, n / 3, 2 * n / 3, n];
    let mut picked = Vec::with_capacity(cap);
    for s in 0..3 {
        let stratum = &order[bounds[s]..bounds[s + 1]];
        let want = cap / 3 + usize::from(s < cap % 3);
        let want = want.min(stratum.len());
        for k in 0..want {
            picked.push(stratum[k * stratum.len() / want]);
        }
    }
    picked.sort_unstable();
    picked
}

/// Stage 8, pair_hands.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PairHandsParams {
    /// Smallest allowed distance between the two palms (m).
    pub d_min_m: f32,
    /// Largest allowed distance between the two palms (m).
    pub d_max_m: f32,
    /// Keep at most this many pairs per object, a stratified sample over the best, middle and
    /// worst thirds by force closure residual (0: keep all).
    pub max_pairs_per_object: u32,
    /// Reject a pair whose hands' colliders intersect (the published code tests the distance
    /// only).
    pub collision_test: bool,
    /// Which points of the two hands `d_min_m` and `d_max_m` are measured between.
    pub distance_between: PairDistanceBetween,
}

impl Default for PairHandsParams {
    fn default() -> Self {
        Self {
            d_min_m: 0.14,
            d_max_m: 2.0,
            max_pairs_per_object: 200,
            collision_test: true,
            distance_between: PairDistanceBetween::PalmFrames,
        }
    }
}

impl PairHandsParams {
    /// Checks every value's range and that `d_min_m <= d_max_m`; the message names the key
    /// (`pair_hands.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("pair_hands.d_min_m", self.d_min_m, 0.0, 10.0)?;
        in_range("pair_hands.d_max_m", self.d_max_m, 1e-3, 10.0)?;
        in_range_int(
            "pair_hands.max_pairs_per_object",
            self.max_pairs_per_object,
            0,
            1_000_000,
        )?;
        if self.d_min_m > self.d_max_m {
            return Err(InvalidParam(format!(
                "`pair_hands.d_min_m` ({}) exceeds `pair_hands.d_max_m` ({})",
                self.d_min_m, self.d_max_m
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stratified_sample_takes_from_every_third() {
        let keys: Vec<f64> = (0..30).map(|i| (29 - i) as f64).collect(); // index 29 is best
        let picked = stratified_sample(&keys, 6);
        assert_eq!(picked.len(), 6);
        let ranks: Vec<f64> = picked.iter().map(|&i| keys[i]).collect();
        for (lo, hi) in [(0.0, 10.0), (10.0, 20.0), (20.0, 30.0)] {
            assert_eq!(
                ranks.iter().filter(|&&r| r >= lo && r < hi).count(),
                2,
                "third [{lo}, {hi}) in {ranks:?}"
            );
        }
        assert_eq!(stratified_sample(&keys, 0).len(), 30);
        assert_eq!(stratified_sample(&keys, 40).len(), 30);
    }

    #[test]
    fn palm_distance_is_euclidean() {
        let a = Pose::from_translation(crate::math::Vec3::new(0.0, 0.3, 0.0));
        let b = Pose::from_translation(crate::math::Vec3::new(0.0, -0.1, 0.3));
        assert!((palm_distance(&a, &b) - 0.5).abs() < 1e-6);
    }

    /// The right palm frame at the origin, the left one 0.3 m along y: palm frames 0.3 m apart.
    /// Turning the left hand half a turn about its palm frame's z keeps that distance but
    /// swings its palm collider (offset from the palm frame) round, so the collider-centre
    /// distance changes.
    #[test]
    fn pair_distance_is_measured_between_the_points_the_option_names() {
        let pair = crate::test_support::rh8d();
        let (r, l) = (&pair.right, &pair.left);
        let (mut rl, mut ll) = (Vec::new(), Vec::new());
        let (rp, lp) = (Pose::IDENTITY, Pose::from_translation(Vec3::new(0.0, 0.3, 0.0)));
        r.world_from_links(&rp, &r.preshape_joints(0.0), &mut rl);
        l.world_from_links(&lp, &l.preshape_joints(0.0), &mut ll);
        let frames = PairDistanceBetween::PalmFrames.distance((r, l), (&rp, &rl), (&lp, &ll));
        assert!((frames - 0.3).abs() < 1e-6, "palm frames: {frames}");
        // RH8D's palm collider is a box centred at (0.015, 0.045, 0) in the palm link.
        assert!((palm_collider_centre(r) - Vec3::new(0.015, 0.045, 0.0)).length() < 1e-6);
        let centre = |h: &Hand, links: &[Pose]| links[h.palm_link] * palm_collider_centre(h);
        let centres = PairDistanceBetween::PalmColliderCentres.distance((r, l), (&rp, &rl), (&lp, &ll));
        let expected = centre(r, &rl).distance(centre(l, &ll));
        assert!(
            (centres - expected).abs() < 1e-6,
            "collider centres: {centres} vs {expected}"
        );
        let turned = lp * Pose::from_rotation(crate::math::Quat::from_rotation_z(std::f32::consts::PI));
        l.world_from_links(&turned, &l.preshape_joints(0.0), &mut ll);
        let frames = PairDistanceBetween::PalmFrames.distance((r, l), (&rp, &rl), (&turned, &ll));
        let turned_centres = PairDistanceBetween::PalmColliderCentres.distance((r, l), (&rp, &rl), (&turned, &ll));
        assert!((frames - 0.3).abs() < 1e-6, "turned: palm frames {frames}");
        assert!(
            (turned_centres - centres).abs() > 1e-3,
            "turned: centres {turned_centres}, before {centres}"
        );
    }

    /// A contact at (0.3, 0, 0) in the object frame is at (0.2, 0, 0) about (0.1, 0, 0).
    #[test]
    fn bimanual_contacts_are_relative_to_the_moment_origin() {
        let at = |x: f32| ContactPoint {
            point: 0,
            link: 0,
            position_object_frame: Vec3::new(x, 0.0, 0.0),
            normal_inward: Vec3::X,
            signed_distance_m: 0.0,
        };
        let c = bimanual_contacts(&[at(0.3)], &[at(-0.3)], Vec3::new(0.1, 0.0, 0.0));
        assert!(
            (c[0].position.x - 0.2).abs() < 1e-7 && (c[1].position.x + 0.4).abs() < 1e-7,
            "{c:?}"
        );
        let c = bimanual_contacts(&[at(0.3)], &[], Vec3::ZERO);
        assert_eq!(c[0].position.x, 0.3f32 as f64, "about the frame's origin: as stored");
    }

    #[test]
    fn pair_hands_options_read_from_toml() {
        let p: PairHandsParams =
            toml::from_str("collision_test = false\ndistance_between = \"palm_collider_centres\"\n").unwrap();
        assert!(!p.collision_test);
        assert_eq!(p.distance_between, PairDistanceBetween::PalmColliderCentres);
        assert!(toml::from_str::<PairHandsParams>("distance_between = \"wrists\"").is_err());
    }

    #[test]
    fn two_hands_at_one_place_collide_and_far_apart_do_not() {
        let pair = crate::test_support::rh8d();
        let (mut r, mut l) = (Vec::new(), Vec::new());
        pair.right
            .world_from_links(&Pose::IDENTITY, &pair.right.preshape_joints(0.0), &mut r);
        pair.left
            .world_from_links(&Pose::IDENTITY, &pair.left.preshape_joints(0.0), &mut l);
        assert!(hands_collide(&pair.right, &r, &pair.left, &l));
        let far = Pose::from_translation(crate::math::Vec3::new(0.0, 0.0, 1.0));
        pair.left
            .world_from_links(&far, &pair.left.preshape_joints(0.0), &mut l);
        assert!(!hands_collide(&pair.right, &r, &pair.left, &l));
    }
}
