//! The palm frame and the hand's size: the approach axis from the fingers' closing motion and
//! the palm's face, the palm origin on that face, and the hand's width and finger thickness.

use super::fingers::{range_sign, tip_velocity};
use super::tree::{links_below, Branch};
use super::{derive_err, unit, DerivedSide, TipPoint};
use crate::error::Result;
use crate::hand::model::{collider_trimesh, HandModel};
use crate::math::{Pose, Vec3};

/// The approach axis: the mean closing motion of the non-thumb tips (joints signed by their
/// wider range), perpendicular to the finger axis.
pub(super) fn approach_from_closing(
    model: &HandModel,
    palm: usize,
    found: &[(Branch, TipPoint)],
    others: &[usize],
    q0: &[f32],
    finger_axis: Vec3,
) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for &i in others {
        let (b, tip) = &found[i];
        for &j in &b.actuated {
            let v = tip_velocity(model, palm, tip, q0, j) * range_sign(model, j);
            sum += v - finger_axis * v.dot(finger_axis);
        }
    }
    unit(sum)
}

/// The palm's face normal nearest the fingers' closing motion `closing`: the area-weighted mean
/// normal of the palm colliders' triangles within 20 deg of the best-covered direction among
/// those within 45 deg of `closing`; `closing` itself when no face faces that way.
pub(super) fn palm_face_normal(model: &HandModel, palm: usize, closing: Vec3) -> Vec3 {
    let faces: Vec<(Vec3, f32)> = model.links[palm]
        .colliders
        .iter()
        .flat_map(|c| {
            let m = collider_trimesh(c);
            (0..m.triangles.len())
                .map(|t| {
                    let n = m.scaled_normal(t);
                    (unit(n), n.length())
                })
                .collect::<Vec<_>>()
        })
        .filter(|(n, _)| n.dot(closing) > std::f32::consts::FRAC_1_SQRT_2)
        .collect();
    let near = |axis: Vec3| {
        faces
            .iter()
            .filter(move |(n, _)| n.dot(axis) > 20f32.to_radians().cos())
    };
    let best = faces
        .iter()
        .map(|(n, _)| (*n, near(*n).map(|(_, a)| a).sum::<f32>()))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    match best {
        Some((axis, _)) => unit(near(axis).map(|(n, a)| *n * *a).sum::<Vec3>()),
        None => closing,
    }
}

/// Centre of the palm link's collision hull face on the approach side: the farthest extent
/// along the approach axis, the middle of the extents along the other two axes.
pub(super) fn palm_face_centre(side: &DerivedSide, palm_from: &[Pose]) -> Result<Vec3> {
    let model = &side.model;
    let points: Vec<Vec3> = model.links[side.palm_link]
        .colliders
        .iter()
        .flat_map(|c| collider_trimesh(c).vertices)
        .map(|v| palm_from[side.palm_link] * v)
        .collect();
    if points.is_empty() {
        return Err(derive_err(
            model,
            format!(
                "palm link `{}` has no collision geometry to place the palm origin on",
                model.links[side.palm_link].name
            ),
        ));
    }
    let z = side.approach_axis.cross(side.finger_axis);
    let extent = |axis: Vec3| {
        points
            .iter()
            .map(|p| p.dot(axis))
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), d| (lo.min(d), hi.max(d)))
    };
    let (_, front) = extent(side.approach_axis);
    let (ylo, yhi) = extent(side.finger_axis);
    let (zlo, zhi) = extent(z);
    Ok(side.approach_axis * front + side.finger_axis * 0.5 * (ylo + yhi) + z * 0.5 * (zlo + zhi))
}

/// Hand width (extent along palm z of the non-thumb finger colliders: what the C's width
/// stands for) and the thickest finger link along the approach axis, at neutral.
pub(super) fn hand_extents(side: &DerivedSide, palm_from: &[Pose], z: Vec3) -> (f32, f32) {
    let finger_links: Vec<usize> = side
        .contact_links
        .iter()
        .copied()
        .filter(|&l| l != side.palm_link)
        .collect();
    let span = |links: &[usize], axis: Vec3| {
        let (lo, hi) = links
            .iter()
            .flat_map(|&l| {
                side.model.links[l].colliders.iter().flat_map(move |c| {
                    collider_trimesh(c)
                        .vertices
                        .into_iter()
                        .map(move |v| (palm_from[l] * v).dot(axis))
                })
            })
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), d| (lo.min(d), hi.max(d)));
        if hi >= lo {
            hi - lo
        } else {
            0.0
        }
    };
    let in_thumb = links_below(
        &side.model,
        side.fingers
            .iter()
            .filter(|f| f.is_thumb)
            .flat_map(|f| f.joints.iter().copied()),
    );
    let hand_links: Vec<usize> = finger_links.iter().copied().filter(|&l| !in_thumb[l]).collect();
    let width = span(&hand_links, z);
    let thickness = finger_links
        .iter()
        .map(|&l| span(&[l], side.approach_axis))
        .fold(0.0, f32::max);
    (width, thickness)
}
