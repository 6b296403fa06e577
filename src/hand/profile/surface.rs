//! Hand surface points for shape complementarity: sampled on the contact links' collision
//! geometry, grouped into small link-frame patches, and refused up front past a point budget.

use super::Hand;
use crate::hand::kinematics::resolve_mimic;
use crate::hand::model::{collider_trimesh, HandModel};
use crate::math::{Pose, Vec3};
use crate::object::prepare::sample_surface;

/// Most surface points one hand's contact links may imply (area / spacing^2).
pub const MAX_HAND_SURFACE_POINTS: u64 = 500_000;

/// A hand surface point for shape complementarity, with its outward normal, in its link frame.
#[derive(Clone, Copy, Debug)]
pub struct HandSurfacePoint {
    pub link: usize,
    pub position_link_frame: Vec3,
    pub normal_link_frame: Vec3,
    /// Distance from its group's centre (m, set when the points are grouped): a point is at
    /// least the group centre's distance to the object minus this from the object.
    pub offset_from_group_centre_m: f32,
}

/// A contiguous run of hand surface points on one link, inside one cell of
/// [`SURFACE_GROUP_CELL_M`] in the link frame.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePointGroup {
    pub link: usize,
    pub start: usize,
    pub end: usize,
    pub centre_link_frame: Vec3,
    pub radius: f32,
}

/// Side of the link-frame cells that group hand surface points (m): a group far from the
/// object is skipped with one query, and a group is small enough that most of a link is.
pub const SURFACE_GROUP_CELL_M: f32 = 0.015;

/// Orders each link's points by link-frame cell and returns one group per (link, cell).
pub(super) fn group_surface_points(points: &mut [HandSurfacePoint]) -> Vec<SurfacePointGroup> {
    let cell = |p: &HandSurfacePoint| {
        (p.position_link_frame / SURFACE_GROUP_CELL_M)
            .floor()
            .as_ivec3()
            .to_array()
    };
    points.sort_by_cached_key(|p| (p.link, cell(p)));
    let mut groups = Vec::new();
    let mut start = 0;
    while start < points.len() {
        let key = (points[start].link, cell(&points[start]));
        let end = start + points[start..].iter().take_while(|p| (p.link, cell(p)) == key).count();
        let run = &mut points[start..end];
        let centre = run.iter().map(|p| p.position_link_frame).sum::<Vec3>() / run.len() as f32;
        for p in run.iter_mut() {
            p.offset_from_group_centre_m = p.position_link_frame.distance(centre);
        }
        let radius = run.iter().map(|p| p.offset_from_group_centre_m).fold(0.0, f32::max);
        groups.push(SurfacePointGroup {
            link: key.0,
            start,
            end,
            centre_link_frame: centre,
            radius,
        });
        start = end;
    }
    groups
}

/// Refuses a hand whose contact links' surface at `spacing` implies more than
/// [`MAX_HAND_SURFACE_POINTS`], naming the largest link, before sampling allocates anything.
pub(super) fn check_surface_budget(model: &HandModel, contact_links: &[usize], spacing: f32) -> Result<(), String> {
    let areas: Vec<(usize, f64)> = contact_links
        .iter()
        .map(|&l| {
            let area = model.links[l]
                .colliders
                .iter()
                .map(|c| collider_trimesh(c).area() as f64)
                .sum::<f64>();
            (l, area)
        })
        .collect();
    let points: f64 = areas.iter().map(|(_, a)| a).sum::<f64>() / (spacing as f64).powi(2);
    if points.is_finite() && points <= MAX_HAND_SURFACE_POINTS as f64 {
        return Ok(());
    }
    let (largest, area) = areas
        .iter()
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0));
    Err(format!(
        "the contact links' surface at `surface_points.spacing` = {spacing} implies about {points:.0} points, over the limit of {MAX_HAND_SURFACE_POINTS}; \
         the largest is link `{}` with {area:.3} m^2 (check its geometry's size and scale, or raise the spacing)",
        model.links.get(largest).map_or("?", |l| l.name.as_str())
    ))
}

/// Hand surface points with outward normals, about `spacing` apart, on the contact links'
/// collision geometry; points buried inside another collider of the same link are dropped.
pub(super) fn sample_hand_surface(model: &HandModel, contact_links: &[usize], spacing: f32) -> Vec<HandSurfacePoint> {
    let mut out = Vec::new();
    for &l in contact_links {
        let colliders = &model.links[l].colliders;
        for (k, c) in colliders.iter().enumerate() {
            let mesh = collider_trimesh(c);
            if mesh.triangles.is_empty() {
                continue;
            }
            let seed = (l as u64) << 16 | k as u64;
            let (points, normals) = sample_surface(&mesh, spacing, 4.0, seed);
            for (p, n) in points.into_iter().zip(normals) {
                let buried = colliders
                    .iter()
                    .enumerate()
                    .any(|(o, other)| o != k && other.shape.distance_to_point(&other.link_from_shape, p, true) <= 0.0);
                if !buried {
                    out.push(HandSurfacePoint {
                        link: l,
                        position_link_frame: p,
                        normal_link_frame: n,
                        offset_from_group_centre_m: 0.0,
                    });
                }
            }
        }
    }
    out
}

/// Least cosine between a pad point's outward normal and the way it moves (a finger link's
/// closing motion, or the approach): within 60 degrees.
const PAD_MIN_COSINE: f32 = 0.5;

/// The hand's pad points at `spacing`, grouped: the contact links' surface points whose outward
/// normal faces the way they move as their finger closes (at the open preshape), or, on links no
/// finger joint moves, along the approach axis (the palm's inner face).
pub fn pad_surface_points(hand: &Hand, spacing: f32) -> (Vec<HandSurfacePoint>, Vec<SurfacePointGroup>) {
    let model = &hand.model;
    let open = hand.preshape_joints(0.0);
    let mut at_open = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &open, &mut at_open);
    // Per finger, the link poses after a small closing step of all its joints.
    let step = 1e-3f32;
    let closed: Vec<Vec<Pose>> = hand
        .fingers
        .iter()
        .map(|f| {
            let mut q = open.clone();
            for (&j, &s) in f.joints.iter().zip(&f.closing_sign) {
                q[j] = model.joints[j].clamp(q[j] + s * step);
            }
            resolve_mimic(model, &mut q);
            let mut links = Vec::new();
            hand.world_from_links(&Pose::IDENTITY, &q, &mut links);
            links
        })
        .collect();
    let mut points = sample_hand_surface(model, &hand.contact_links, spacing);
    points.retain(|sp| {
        let pose = &at_open[sp.link];
        let p = *pose * sp.position_link_frame;
        let normal = pose.rotation * sp.normal_link_frame;
        let motion = hand.finger_of_link[sp.link]
            .map(|f| closed[f][sp.link] * sp.position_link_frame - p)
            .filter(|v| v.length() > 1e-3 * step)
            .unwrap_or(Vec3::X);
        normal.dot(motion.normalize()) >= PAD_MIN_COSINE
    });
    let groups = group_surface_points(&mut points);
    (points, groups)
}
