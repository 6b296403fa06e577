//! The C-shape configurations of a derived profile: joint values at each closing fraction, the
//! thumb turned to oppose the fingertips, and the C's radii and width from the thumb-fingertip
//! gap and the hand's size.

use super::fingers::closing_range;
use super::tree::{neutral_joints, palm_link_from_links};
use super::{derive_side, DerivedCShape, DerivedFinger, DerivedProfile, DerivedSide};
use crate::error::Result;
use crate::hand::kinematics::resolve_mimic;
use crate::hand::model::HandModel;
use crate::math::Vec3;
use std::collections::BTreeMap;

/// Closing fractions of the C-shape configurations, most closed first: each finger joint goes
/// this fraction of the way from neutral to its closing limit.
pub const CLOSING_FRACTIONS: [f32; 4] = [0.3, 0.2, 0.1, 0.0];
/// Largest inner radius, as a fraction of the knuckle-to-tip length: the fingers cannot wrap
/// a wider C (the hand-written RH8D and Allegro profiles both stop at about 0.6).
const MAX_RADIUS_PER_FINGER_LENGTH: f32 = 0.6;
/// Grid steps per thumb joint in the opposition search.
const THUMB_GRID_STEPS: usize = 9;

/// Joint values of a side as the profile will set them for `preshape`: finger joints at
/// `sign * preshape` clamped, held joints at their values, the thumb at `thumb` (joint, value).
pub fn joints_at(side: &DerivedSide, preshape: f32, thumb: &[(usize, f32)]) -> Vec<f32> {
    let mut q = neutral_joints(&side.model);
    for h in &side.fixed_joints {
        q[h.joint] = h.value;
    }
    for f in &side.fingers {
        for (&j, &s) in f.joints.iter().zip(&f.closing_sign) {
            q[j] = side.model.joints[j].clamp(s * preshape);
        }
    }
    for &(j, v) in thumb {
        q[j] = v;
    }
    resolve_mimic(&side.model, &mut q);
    q
}

/// A point of the palm link frame in the palm frame.
pub fn to_palm_frame(side: &DerivedSide, p: Vec3) -> Vec3 {
    let d = p - side.palm_origin;
    Vec3::new(
        d.dot(side.approach_axis),
        d.dot(side.finger_axis),
        d.dot(side.approach_axis.cross(side.finger_axis)),
    )
}

/// Fingertips (non-thumb mean, thumb) in the palm frame at joint values `q`.
pub fn tips_in_palm_frame(side: &DerivedSide, q: &[f32]) -> (Vec3, Option<Vec3>) {
    let poses = palm_link_from_links(&side.model, side.palm_link, q);
    let at = |f: &DerivedFinger| to_palm_frame(side, poses[f.tip.link] * f.tip.point_link_frame);
    let fingers: Vec<Vec3> = side.fingers.iter().filter(|f| !f.is_thumb).map(at).collect();
    let mean = fingers.iter().sum::<Vec3>() / fingers.len().max(1) as f32;
    (mean, side.fingers.iter().find(|f| f.is_thumb).map(at))
}

/// The opposition joint of a thumb with two or more joints: its first (base) joint, which turns
/// the thumb across the palm; the others flex it like any finger.
fn opposition_joint(side: &DerivedSide) -> Option<usize> {
    side.fingers
        .iter()
        .find(|f| f.is_thumb && f.joints.len() >= 2)
        .map(|f| f.joints[0])
}

/// The opposition joint's value at `preshape` that puts the thumb tip opposite the
/// fingertips: level with them along the approach axis and under them across the palm
/// (least |dx| + |dz| in the palm frame), by a grid over its closing range.
pub fn oppose_thumb(side: &DerivedSide, preshape: f32) -> Vec<(usize, f32)> {
    let Some(j) = opposition_joint(side) else {
        return Vec::new();
    };
    let thumb = side
        .fingers
        .iter()
        .find(|f| f.is_thumb)
        .expect("an opposition joint is a thumb's");
    let s = thumb.closing_sign[0];
    let joint = &side.model.joints[j];
    let (n, r) = (joint.clamp(0.0), closing_range(&side.model, j, s));
    let mut best = (f32::INFINITY, Vec::new());
    for k in 0..THUMB_GRID_STEPS {
        let v = joint.clamp(n + s * r * k as f32 / (THUMB_GRID_STEPS - 1) as f32);
        let q = joints_at(side, preshape, &[(j, v)]);
        if let (fingers, Some(tip)) = tips_in_palm_frame(side, &q) {
            let d = (tip.x - fingers.x).abs() + (tip.z - fingers.z).abs() + k as f32 * 1e-4;
            if d < best.0 {
                best = (d, vec![(j, v)]);
            }
        }
    }
    best.1
}

/// Derives the whole profile from the two hands' models.
pub fn derive_profile(name: &str, right: HandModel, left: HandModel) -> Result<DerivedProfile> {
    let right = derive_side(right)?;
    let left = derive_side(left)?;
    let mut c_shapes = Vec::new();
    let mut mismatch: Option<f32> = (right.fingers.len() == left.fingers.len()).then_some(0.0);
    let width = 0.5 * (right.hand_width + left.hand_width);
    let thickness = right.finger_thickness.max(left.finger_thickness);
    let mut last_inner = 0.0f32;
    let range = median_closing_range(&right);
    for &t in CLOSING_FRACTIONS.iter() {
        let preshape = t * range;
        let mut per_joint = [BTreeMap::new(), BTreeMap::new()];
        let mut gaps = [0.0f32; 2];
        let mut tips_by_side = Vec::new();
        for (k, side) in [&right, &left].into_iter().enumerate() {
            let thumb = oppose_thumb(side, preshape);
            let q = joints_at(side, preshape, &thumb);
            let (fingers, thumb_tip) = tips_in_palm_frame(side, &q);
            gaps[k] = thumb_tip.map_or(2.0 * fingers.y.abs(), |th| {
                Vec3::new(fingers.x - th.x, fingers.y - th.y, 0.0).length()
            });
            for (j, v) in thumb {
                let f = side
                    .fingers
                    .iter()
                    .find(|f| f.joints.contains(&j))
                    .expect("a thumb joint");
                let s = f.closing_sign[f.joints.iter().position(|&x| x == j).expect("listed")];
                per_joint[k].insert(side.model.joints[j].name.clone(), s * v);
            }
            tips_by_side.push(per_finger_tips(side, &q));
        }
        if let (Some(m), [r, l]) = (mismatch.as_mut(), tips_by_side.as_slice()) {
            for (a, b) in r.iter().zip(l) {
                *m = m.max(a.distance(Vec3::new(b.x, b.y, -b.z)));
            }
        }
        let reach = MAX_RADIUS_PER_FINGER_LENGTH * 0.5 * (right.finger_length + left.finger_length);
        let inner = (0.25 * (gaps[0] + gaps[1]))
            .min(reach)
            .max(last_inner + 0.005)
            .max(0.01);
        last_inner = inner;
        c_shapes.push(DerivedCShape {
            inner_radius: inner,
            outer_radius: inner + thickness,
            width,
            closing_fraction: t,
            preshape_default: preshape,
            per_joint,
            gap_m: gaps,
        });
    }
    Ok(DerivedProfile {
        name: name.to_string(),
        suggested_d_min_m: width,
        right,
        left,
        c_shapes,
        mirror_mismatch_m: mismatch,
        allow_same_urdf: false,
    })
}

/// Every finger's tip in the palm frame at `q`, in finger order.
fn per_finger_tips(side: &DerivedSide, q: &[f32]) -> Vec<Vec3> {
    let poses = palm_link_from_links(&side.model, side.palm_link, q);
    side.fingers
        .iter()
        .map(|f| to_palm_frame(side, poses[f.tip.link] * f.tip.point_link_frame))
        .collect()
}

/// The median closing range of the non-thumb finger joints (rad).
fn median_closing_range(side: &DerivedSide) -> f32 {
    let mut r: Vec<f32> = side
        .fingers
        .iter()
        .filter(|f| !f.is_thumb)
        .flat_map(|f| {
            f.joints
                .iter()
                .zip(&f.closing_sign)
                .map(|(&j, &s)| closing_range(&side.model, j, s))
        })
        .collect();
    if r.is_empty() {
        return 1.0;
    }
    r.sort_by(f32::total_cmp);
    r[r.len() / 2]
}
