//! The published code's close-until-contact (the closing loop after Kiatos' optimiser): each
//! finger in turn closes in joint steps until the number of object points inside the hand's link
//! boxes rises, with no tolerance. A finger that reaches its limit untouched is reset to 0; the
//! contacts are taken at the touching pose, and the grasp is stored one step back.

use crate::hand::kinematics::resolve_mimic;
use crate::hand::{Hand, HandPair, HandPose, Side};
use crate::math::{Pose, Vec3};
use crate::object::PointCloud;

/// A link's box: the bounding box of its colliders in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkBox {
    pub link: usize,
    pub centre_link_frame: Vec3,
    pub half_extents: Vec3,
}

/// The boxes of the hand's contact links that have colliders, in contact-link order.
pub fn link_boxes(hand: &Hand) -> Vec<LinkBox> {
    hand.contact_links
        .iter()
        .filter_map(|&link| {
            let colliders = &hand.model.links[link].colliders;
            let (lo, hi) = colliders.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), c| {
                    let aabb = c.shape.compute_aabb(&c.link_from_shape);
                    (lo.min(aabb.mins), hi.max(aabb.maxs))
                },
            );
            (lo.cmple(hi).all()).then(|| LinkBox {
                link,
                centre_link_frame: 0.5 * (lo + hi),
                half_extents: 0.5 * (hi - lo),
            })
        })
        .collect()
}

/// Both hands' link boxes ([`link_boxes`]): they depend on the hands alone, so a run computes
/// them once for its pair instead of for every grasp that closes by box hits or matches
/// contacts against the boxes.
#[derive(Clone, Debug, PartialEq)]
pub struct PairLinkBoxes {
    right: Vec<LinkBox>,
    left: Vec<LinkBox>,
}

impl PairLinkBoxes {
    /// The link boxes of both hands of `hands`.
    pub fn new(hands: &HandPair) -> Self {
        Self {
            right: link_boxes(&hands.right),
            left: link_boxes(&hands.left),
        }
    }

    /// The boxes of `side`'s hand.
    pub fn of(&self, side: Side) -> &[LinkBox] {
        match side {
            Side::Right => &self.right,
            Side::Left => &self.left,
        }
    }
}

/// The cloud points inside any of `boxes` at `world_from_links` (the published
/// `get_collision_pts`), written to `out` sorted and without repeats.
pub fn points_in_link_boxes(boxes: &[LinkBox], world_from_links: &[Pose], cloud: &PointCloud, out: &mut Vec<u32>) {
    out.clear();
    for b in boxes {
        let pose = &world_from_links[b.link];
        let centre = *pose * b.centre_link_frame;
        cloud.for_each_within(centre, b.half_extents.length(), |i| {
            let local = pose.inverse_transform_point(cloud.points[i]) - b.centre_link_frame;
            if local.abs().cmple(b.half_extents).all() {
                out.push(i as u32);
            }
        });
    }
    out.sort_unstable();
    out.dedup();
}

/// What closing by box hits gives: the stored grasp, one step back from contact, and the
/// touching pose its contacts are taken at.
#[derive(Clone, Debug, PartialEq)]
pub struct ClosedByHits {
    pub pose: HandPose,
    pub touching: HandPose,
    /// Per finger, whether it touched before its limit.
    pub touched: Vec<bool>,
}

/// Closes each finger of `hand` from `pose`, in profile order, in steps of `step` on its last
/// actuated joint, until the count of cloud points in its link boxes `boxes` ([`link_boxes`])
/// exceeds the count the fingers before it left (0 at the start); a finger's other joints are
/// held at `opposition_rad` where given (the code's thumb rotation at 1.57 rad), else where
/// `pose` has them. A finger that reaches its limit untouched goes to 0.
pub fn close_by_hit_count(
    hand: &Hand,
    boxes: &[LinkBox],
    pose: &HandPose,
    cloud: &PointCloud,
    step: f32,
    opposition_rad: Option<f32>,
) -> ClosedByHits {
    let model = &hand.model;
    let mut q = pose.joints.clone();
    if let Some(opposition) = opposition_rad {
        for f in &hand.fingers {
            for &j in f.joints.iter().rev().skip(1) {
                q[j] = model.joints[j].clamp(opposition);
            }
        }
    }
    resolve_mimic(model, &mut q);
    let (mut links, mut hits) = (Vec::with_capacity(model.links.len()), Vec::new());
    let mut count = 0usize;
    let mut touched = vec![false; hand.fingers.len()];
    let max_steps = (std::f32::consts::TAU / step.abs()).ceil().min(100_000.0) as usize;
    for (f, finger) in hand.fingers.iter().enumerate() {
        let (Some(&j), Some(&sign)) = (finger.joints.last(), finger.closing_sign.last()) else {
            continue;
        };
        for _ in 0..max_steps {
            let next = model.joints[j].clamp(q[j] + sign * step);
            if next == q[j] || !next.is_finite() {
                q[j] = model.joints[j].clamp(0.0);
                break;
            }
            q[j] = next;
            resolve_mimic(model, &mut q);
            hand.world_from_links(&pose.world_from_palm, &q, &mut links);
            points_in_link_boxes(boxes, &links, cloud, &mut hits);
            if hits.len() > count {
                count = hits.len();
                touched[f] = true;
                break;
            }
        }
        resolve_mimic(model, &mut q);
    }
    let touching = HandPose {
        world_from_palm: pose.world_from_palm,
        joints: q.clone(),
    };
    for (finger, _) in hand.fingers.iter().zip(&touched).filter(|(_, &t)| t) {
        if let (Some(&j), Some(&sign)) = (finger.joints.last(), finger.closing_sign.last()) {
            q[j] = model.joints[j].clamp(q[j] - sign * step);
        }
    }
    resolve_mimic(model, &mut q);
    ClosedByHits {
        pose: HandPose {
            world_from_palm: pose.world_from_palm,
            joints: q,
        },
        touching,
        touched,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::rh8d;

    /// A flat plate of points at palm-frame x = `d` (in front of the palm), 2 mm apart.
    fn plate(d: f32) -> PointCloud {
        let mut pts = Vec::new();
        for i in -60..=60 {
            for k in -60..=60 {
                pts.push(Vec3::new(d, i as f32 * 0.002, k as f32 * 0.002));
            }
        }
        let normals = vec![-Vec3::X; pts.len()];
        PointCloud::new(pts, normals)
    }

    #[test]
    fn a_point_is_in_a_box_exactly_when_it_lies_within_its_half_extents() {
        let hand = rh8d().right;
        let boxes = link_boxes(&hand);
        assert_eq!(
            boxes.len(),
            hand.contact_links.len(),
            "every RH8D contact link has colliders"
        );
        let palm = boxes.iter().find(|b| b.link == hand.palm_link).expect("palm box");
        let links = vec![Pose::IDENTITY; hand.model.links.len()];
        let inside = palm.centre_link_frame + 0.9 * palm.half_extents;
        let outside = palm.centre_link_frame + Vec3::new(1.1 * palm.half_extents.x, 0.0, 0.0);
        let cloud = PointCloud::new(vec![inside, outside], vec![Vec3::X; 2]);
        let mut hits = Vec::new();
        points_in_link_boxes(&[*palm], &links, &cloud, &mut hits);
        assert_eq!(hits, vec![0]);
    }

    #[test]
    fn fingers_stop_one_step_past_the_first_new_hit_and_store_one_step_back() {
        let hand = rh8d().right;
        let step = 0.05;
        let start = HandPose {
            world_from_palm: Pose::IDENTITY,
            joints: hand.preshape_joints(0.0),
        };
        let boxes = link_boxes(&hand);
        // Far in front: no finger reaches, each ends reset to 0.
        let far = close_by_hit_count(&hand, &boxes, &start, &plate(1.0), step, None);
        assert!(far.touched.iter().all(|t| !t), "{:?}", far.touched);
        for f in &hand.fingers {
            let j = *f.joints.last().unwrap();
            assert_eq!(far.pose.joints[j], hand.model.joints[j].clamp(0.0), "{}", f.name);
        }
        // A plate the curled fingers reach: each touching finger's stored joint is exactly one
        // step short of its touching value, and closing it to the touching value adds hits.
        let cloud = plate(0.06);
        let closed = close_by_hit_count(&hand, &boxes, &start, &cloud, step, Some(1.57));
        assert!(
            closed.touched.iter().filter(|t| **t).count() >= 2,
            "{:?}",
            closed.touched
        );
        let mut links = Vec::new();
        let mut hits = Vec::new();
        for (f, finger) in hand.fingers.iter().enumerate().filter(|(f, _)| closed.touched[*f]) {
            let j = *finger.joints.last().unwrap();
            let back = closed.touching.joints[j] - finger.closing_sign.last().unwrap() * step;
            assert!((closed.pose.joints[j] - back).abs() < 1e-6, "finger {f}");
        }
        let mut hits_at = |pose: &HandPose| {
            hand.world_from_links(&pose.world_from_palm, &pose.joints, &mut links);
            points_in_link_boxes(&boxes, &links, &cloud, &mut hits);
            hits.len()
        };
        let (stored, touching) = (hits_at(&closed.pose), hits_at(&closed.touching));
        assert!(
            touching > stored,
            "the touching pose has more points in its boxes ({touching}) than the stored one ({stored})"
        );
        let thumb = &hand.fingers[0];
        assert!(
            (closed.pose.joints[thumb.joints[0]] - hand.model.joints[thumb.joints[0]].clamp(1.57)).abs() < 1e-6,
            "the thumb's opposition is held"
        );
    }

    #[test]
    fn the_pair_keeps_each_hands_own_boxes() {
        // The stages read these in place of link_boxes(hand): they must be the same boxes.
        let pair = rh8d();
        let boxes = PairLinkBoxes::new(&pair);
        for side in Side::BOTH {
            assert_eq!(boxes.of(side), link_boxes(pair.hand(side)).as_slice(), "{side:?}");
        }
        assert!(!boxes.of(Side::Left).is_empty(), "the RH8D contact links have boxes");
    }
}
