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

/// The union of both hands' contacts as metric inputs (positions about the centre of mass,
/// inward normals), right hand first, each in its stored order, in float64.
pub fn bimanual_contacts(right: &[ContactPoint], left: &[ContactPoint]) -> Vec<Contact> {
    right
        .iter()
        .chain(left)
        .map(|c| Contact::new(c.position_object_frame.as_dvec3(), c.normal_inward.as_dvec3()))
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
}

impl Default for PairHandsParams {
    fn default() -> Self {
        Self {
            d_min_m: 0.14,
            d_max_m: 2.0,
            max_pairs_per_object: 200,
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
