//! Hand-object geometry at a hand pose: penetration depth, contact points, and Kiatos' shape
//! complementarity. The object frame is the world frame here.

use crate::hand::Hand;
use crate::math::{Pose, Vec3};
use crate::object::{Neighbourhood, ObjectSolid, PointCloud};
use crate::params::{in_range, ParamResult};
use serde::{Deserialize, Serialize};

/// An object point touching a hand link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// Index of the point in the object's cloud.
    pub point: u32,
    pub link: usize,
    pub position_object_frame: Vec3,
    /// Unit normal into the object (the direction the finger pushes).
    pub normal_inward: Vec3,
    /// Signed distance to the link surface: negative inside.
    pub signed_distance_m: f32,
}

/// Calls `f(point index, signed distance)` for every cloud point within `reach` of a collider
/// of link `link` at `world_from_link` (negative distance inside), once per collider.
fn visit_link_points(
    hand: &Hand,
    link: usize,
    world_from_link: &Pose,
    cloud: &PointCloud,
    reach: f32,
    mut f: impl FnMut(usize, f32),
) {
    for c in &hand.model.links[link].colliders {
        let world_from_shape = *world_from_link * c.link_from_shape;
        let centre = *world_from_link * c.bounding_centre_link_frame;
        cloud.for_each_within(centre, c.bounding_radius + reach, |i| {
            let local = world_from_shape.inverse_transform_point(cloud.points[i]);
            f(i, c.signed_distance(local));
        });
    }
}

/// Depth of the deepest object point inside any link of the hand (0 when none is inside).
pub fn max_penetration(hand: &Hand, world_from_links: &[Pose], cloud: &PointCloud) -> f32 {
    (0..world_from_links.len())
        .map(|l| link_penetration(hand, l, &world_from_links[l], cloud))
        .fold(0.0, f32::max)
}

/// Depth of the deepest object point inside link `link` at `world_from_link` (0 when none is).
fn link_penetration(hand: &Hand, link: usize, world_from_link: &Pose, cloud: &PointCloud) -> f32 {
    let mut deepest = 0.0f32;
    let clearance = cloud.clearance(0.0);
    for c in &hand.model.links[link].colliders {
        let centre = *world_from_link * c.bounding_centre_link_frame;
        // Nothing lies within the collider's bounding sphere: no point can be inside it.
        if clearance
            .as_ref()
            .is_some_and(|clearance| clearance(centre) > c.bounding_radius)
        {
            continue;
        }
        let world_from_shape = *world_from_link * c.link_from_shape;
        cloud.for_each_within(centre, c.bounding_radius, |i| {
            let local = world_from_shape.inverse_transform_point(cloud.points[i]);
            if let Some(d) = c.depth_inside(local) {
                deepest = deepest.max(d);
            }
        });
    }
    deepest
}

/// How deep link `link` at `world_from_link` sits inside the object's physics solid: its
/// deepest collider's exact depth into any convex piece (0 when it penetrates none).
pub fn link_solid_depth(hand: &Hand, link: usize, world_from_link: &Pose, solid: &ObjectSolid) -> f32 {
    let mut deepest = 0.0f32;
    for c in &hand.model.links[link].colliders {
        let centre = *world_from_link * c.bounding_centre_link_frame;
        let world_from_shape = *world_from_link * c.link_from_shape;
        deepest = deepest.max(solid.depth_of(c.shape.as_ref(), &world_from_shape, centre, c.bounding_radius));
    }
    deepest
}

/// The deepest penetration of any link into the object's physics solid (0 when none).
pub fn solid_penetration(hand: &Hand, world_from_links: &[Pose], solid: &ObjectSolid) -> f32 {
    (0..world_from_links.len())
        .map(|l| link_solid_depth(hand, l, &world_from_links[l], solid))
        .fold(0.0, f32::max)
}

/// Link `link`'s penetration as refinement judges it: the depth of the deepest cloud point
/// inside it, and with `solid`, its depth into the physics solid, whichever is deeper.
fn link_depth(
    hand: &Hand,
    link: usize,
    world_from_link: &Pose,
    cloud: &PointCloud,
    solid: Option<&ObjectSolid>,
) -> f32 {
    let surface = link_penetration(hand, link, world_from_link, cloud);
    match solid {
        Some(solid) => surface.max(link_solid_depth(hand, link, world_from_link, solid)),
        None => surface,
    }
}

/// The link penetrating deepest ([`max_penetration_of_links`]), with its depth; `None` when
/// none penetrates.
pub fn deepest_penetrating_link(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    solid: Option<&ObjectSolid>,
) -> Option<(usize, f32)> {
    let mut deepest: Option<(usize, f32)> = None;
    for l in 0..world_from_links.len() {
        let d = max_penetration_of_links(hand, &[l], world_from_links, cloud, solid);
        if d > 0.0 && deepest.is_none_or(|(_, best)| d > best) {
            deepest = Some((l, d));
        }
    }
    deepest
}

/// The link whose collider sits deepest inside the object, with the depth of that collider's
/// centre below the surface, when it is deeper than `tolerance`. A link buried in the object
/// holds no object point (the cloud samples only the surface), so
/// [`max_penetration_of_links`] cannot see it. A centre is inside when the nearest cloud point,
/// and every point within 2 mm of that distance, has its outward normal facing away from it.
pub fn deepest_buried_link(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    tolerance: f32,
) -> Option<(usize, f32)> {
    /// Farthest a centre is looked for below the surface (m).
    const MAX_DEPTH_M: f32 = 0.1;
    /// Points this much farther than the nearest also vote on inside or outside (m).
    const VOTE_MARGIN_M: f32 = 0.002;
    let mut deepest: Option<(usize, f32)> = None;
    for (l, link) in hand.model.links.iter().enumerate() {
        for collider in &link.colliders {
            let centre = world_from_links[l] * collider.bounding_centre_link_frame;
            let Some((_, depth)) = cloud.nearest_within(centre, MAX_DEPTH_M) else {
                continue;
            };
            if depth <= tolerance || deepest.is_some_and(|(_, d)| depth <= d) {
                continue;
            }
            let outside = cloud.any_within(centre, depth + VOTE_MARGIN_M, |i| {
                (cloud.points[i] - centre).dot(cloud.normals[i]) <= 0.0
            });
            if !outside {
                deepest = Some((l, depth));
            }
        }
    }
    deepest
}

/// Depth of the deepest object point inside the given links, and with `solid`, of their
/// deepest collider inside the physics solid (0 when nothing penetrates).
pub fn max_penetration_of_links(
    hand: &Hand,
    links: &[usize],
    world_from_links: &[Pose],
    cloud: &PointCloud,
    solid: Option<&ObjectSolid>,
) -> f32 {
    let mut deepest = 0.0f32;
    for &l in links {
        visit_link_points(hand, l, &world_from_links[l], cloud, 0.0, |_, d| {
            deepest = deepest.max(-d)
        });
        if let Some(solid) = solid {
            deepest = deepest.max(link_solid_depth(hand, l, &world_from_links[l], solid));
        }
    }
    deepest
}

/// Object points inside or within `tolerance` of a contact link, each assigned to the link
/// whose surface is nearest; sorted by point index.
pub fn find_contacts(hand: &Hand, world_from_links: &[Pose], cloud: &PointCloud, tolerance: f32) -> Vec<ContactPoint> {
    let mut best: std::collections::BTreeMap<usize, (usize, f32)> = std::collections::BTreeMap::new();
    for &l in &hand.contact_links {
        visit_link_points(hand, l, &world_from_links[l], cloud, tolerance, |i, d| {
            if d <= tolerance {
                let e = best.entry(i).or_insert((l, d));
                if d < e.1 {
                    *e = (l, d);
                }
            }
        });
    }
    best.into_iter()
        .map(|(i, (link, d))| ContactPoint {
            point: i as u32,
            link,
            position_object_frame: cloud.points[i],
            normal_inward: -cloud.normals[i],
            signed_distance_m: d,
        })
        .collect()
}

/// Hand surface points matched one to one to object points (the published dataset's
/// contacts): each hand point takes its nearest object point within `radius` (among `targets`,
/// sorted cloud indices, where given); where several take the same object point the nearest
/// hand point keeps it. The contact sits at the object point and pushes along the hand point's
/// outward normal (the published code stores its negation; no metric depends on that global
/// sign). Sorted by object point index.
pub fn matched_contacts(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    targets: Option<&[u32]>,
    radius: f32,
) -> Vec<ContactPoint> {
    let mut matches = Vec::new();
    one_to_one_matches(hand, world_from_links, cloud, targets, radius, &mut matches);
    matches
        .into_iter()
        .map(|m| ContactPoint {
            point: m.point as u32,
            link: hand.surface_points[m.hand_point].link,
            position_object_frame: cloud.points[m.point],
            normal_inward: m.normal,
            signed_distance_m: m.distance,
        })
        .collect()
}

/// A hand point matched to an object point: the object point (cloud index), their distance,
/// the hand point (index into the hand's surface points) and its world normal.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Match {
    point: usize,
    distance: f32,
    hand_point: usize,
    normal: Vec3,
}

/// Per matched object point, the match that keeps it, written to `out` by object point: the
/// nearest of the hand points whose nearest object point (among `targets` where given) within
/// `radius` it is; ties go to the lower hand point index. `out` is scratch the caller reuses,
/// so no call allocates once it has grown.
fn one_to_one_matches(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    targets: Option<&[u32]>,
    radius: f32,
    out: &mut Vec<Match>,
) {
    out.clear();
    for (k, sp) in hand.surface_points.iter().enumerate() {
        let pose = &world_from_links[sp.link];
        let h = *pose * sp.position_link_frame;
        let nearest = match targets {
            None => cloud.nearest_within(h, radius),
            Some(targets) => nearest_among(cloud, targets, h, radius),
        };
        if let Some((q, d)) = nearest {
            out.push(Match {
                point: q,
                distance: d,
                hand_point: k,
                normal: pose.rotation * sp.normal_link_frame,
            });
        }
    }
    keep_nearest_per_point(out);
}

/// Reduces `matches`, pushed in hand-point order, to one per object point, in object-point
/// order, as folding each object point's matches in hand-point order does: a match replaces
/// the kept one when it is less on (distance, hand point). Hand points are unique, so the
/// unstable sort on (object point, hand point) is deterministic, keeps hand-point order within
/// an object point, and allocates nothing.
fn keep_nearest_per_point(matches: &mut Vec<Match>) {
    matches.sort_unstable_by_key(|m| (m.point, m.hand_point));
    let mut kept = 0usize;
    for i in 0..matches.len() {
        let m = matches[i];
        match kept.checked_sub(1).map(|last| &mut matches[last]) {
            Some(e) if e.point == m.point => {
                if (m.distance, m.hand_point) < (e.distance, e.hand_point) {
                    *e = m;
                }
            }
            _ => {
                matches[kept] = m;
                kept += 1;
            }
        }
    }
    matches.truncate(kept);
}

/// The nearest of the cloud points `targets` to `h` within `radius`, and its distance; ties go
/// to the lower index.
fn nearest_among(cloud: &PointCloud, targets: &[u32], h: Vec3, radius: f32) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for &t in targets {
        let d = cloud.points[t as usize].distance(h);
        if d <= radius && best.is_none_or(|(_, b)| d < b) {
            best = Some((t as usize, d));
        }
    }
    best
}

/// Shape complementarity with one-to-one matches against the whole cloud: the published
/// `compute_shape_complementarity`, `(1/M) * sum (e_p + w * e_n)` over the kept matches.
fn one_to_one_shape_complementarity(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    params: &ShapeComplementarityParams,
) -> f32 {
    let m = hand.surface_points.len();
    if m == 0 {
        return 0.0;
    }
    let r = params.radius_m;
    let sum: f32 = ONE_TO_ONE_MATCHES.with_borrow_mut(|matches| {
        one_to_one_matches(hand, world_from_links, cloud, None, r, matches);
        matches
            .iter()
            .map(|m| position_term(params, m.distance) + params.normal_weight * (-m.normal).dot(cloud.normals[m.point]))
            .sum()
    });
    sum / m as f32
}

/// The position term e_p of a hand point matched at distance `d`.
fn position_term(params: &ShapeComplementarityParams, d: f32) -> f32 {
    match params.position_term {
        PositionTerm::RadiusMinusDistance => params.radius_m - d,
        PositionTerm::Distance => d,
    }
}

/// `clamp_at_zero` applied to a shape complementarity mean.
fn clamped(params: &ShapeComplementarityParams, sc: f32) -> f32 {
    if params.clamp_at_zero && sc <= 0.0 {
        0.0
    } else {
        sc
    }
}

/// Kiatos' shape complementarity of the hand at this pose:
/// `E = (1/M) * sum over matched hand points (e_p + w * e_n)`, where a hand point h with
/// outward normal m matches its nearest object point q within radius r,
/// `e_p = r - |h - q|` (or `|h - q|` for [`PositionTerm::Distance`]) and `e_n = <-m, n_obj(q)>`.
///
/// The object points a surface-point group can match are gathered once per group (the cells
/// within the group's radius plus r of its centre), and each of its hand points takes the
/// nearest of those: the same point, at the same distance, as a query of the whole cloud.
pub fn shape_complementarity(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    params: &ShapeComplementarityParams,
) -> f32 {
    pose_quality(hand, world_from_links, cloud, None, params, &LinkTerms::default(), None).0
}

/// One hand pose's shape-complementarity terms, per surface-point group, and penetration
/// depths, per link, kept so that a pose leaving some links where they were reuses their
/// share: the joint phase of refinement never moves the palm.
#[derive(Clone, Debug, Default)]
pub struct LinkTerms {
    world_from_links: Vec<Pose>,
    /// Per surface-point group, the range in `terms` of its matched points' terms, in order.
    group_terms: Vec<(u32, u32)>,
    terms: Vec<f32>,
    link_depth: Vec<f32>,
}

impl LinkTerms {
    /// Link `link`'s recorded share, if it was recorded at `world_from_link` exactly.
    fn at(&self, link: usize, world_from_link: &Pose) -> bool {
        self.world_from_links.get(link) == Some(world_from_link)
    }
}

/// Shape complementarity ([`shape_complementarity`]) and the deepest penetration
/// ([`max_penetration`]) at this pose. Links at the pose `reuse` recorded them at take its
/// terms and depths, added in the same order, so the result is bit for bit the one computed
/// afresh. With `record`, this pose's terms and depths are written there.
pub fn pose_quality(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    solid: Option<&ObjectSolid>,
    params: &ShapeComplementarityParams,
    reuse: &LinkTerms,
    mut record: Option<&mut LinkTerms>,
) -> (f32, f32) {
    if let Some(out) = record.as_deref_mut() {
        out.world_from_links.clear();
        out.world_from_links.extend_from_slice(world_from_links);
        out.group_terms.clear();
        out.terms.clear();
        out.link_depth.clear();
    }
    let at = HandAt {
        hand,
        world_from_links,
        cloud,
        solid,
        reuse,
    };
    let depth = at.deepest_penetration(record.as_deref_mut());
    (at.shape_complementarity(params, record), depth)
}

/// [`pose_quality`] where the pose penetrates at most `max_depth_m`, bit for bit; deeper, only
/// the penetration, and `None` for shape complementarity, which is not computed. The swarm's
/// fitness of such a pose depends on its depth alone, so a swarm skips the costlier half.
pub fn pose_quality_within(
    hand: &Hand,
    world_from_links: &[Pose],
    cloud: &PointCloud,
    solid: Option<&ObjectSolid>,
    params: &ShapeComplementarityParams,
    reuse: &LinkTerms,
    max_depth_m: f32,
) -> (Option<f32>, f32) {
    let at = HandAt {
        hand,
        world_from_links,
        cloud,
        solid,
        reuse,
    };
    let depth = at.deepest_penetration(None);
    // A NaN depth counts as too deep, as the swarm's fitness counts it infeasible.
    if !(depth <= max_depth_m) {
        return (None, depth);
    }
    (Some(at.shape_complementarity(params, None)), depth)
}

/// A hand at one pose against the object's cloud, with the terms of an earlier pose to reuse
/// where links sit exactly where they sat then.
struct HandAt<'a> {
    hand: &'a Hand,
    world_from_links: &'a [Pose],
    cloud: &'a PointCloud,
    solid: Option<&'a ObjectSolid>,
    reuse: &'a LinkTerms,
}

impl HandAt<'_> {
    /// The deepest penetration of any link ([`link_depth`]), links where `reuse` recorded
    /// them taking its depths; with `record`, each link's depth is appended there.
    fn deepest_penetration(&self, mut record: Option<&mut LinkTerms>) -> f32 {
        let (hand, world_from_links, cloud, reuse) = (self.hand, self.world_from_links, self.cloud, self.reuse);
        let mut depth = 0.0f32;
        for (l, pose) in world_from_links.iter().enumerate() {
            let d = if reuse.at(l, pose) {
                reuse.link_depth[l]
            } else {
                link_depth(hand, l, pose, cloud, self.solid)
            };
            depth = depth.max(d);
            if let Some(out) = record.as_deref_mut() {
                out.link_depth.push(d);
            }
        }
        depth
    }

    /// Shape complementarity as `params` define it: by nearest matches ([`Self::surface_terms`])
    /// or one to one, then clamped where `clamp_at_zero` says.
    fn shape_complementarity(&self, params: &ShapeComplementarityParams, record: Option<&mut LinkTerms>) -> f32 {
        let sc = match params.matching {
            Matching::Nearest => self.surface_terms(params, record),
            Matching::OneToOne => {
                one_to_one_shape_complementarity(self.hand, self.world_from_links, self.cloud, params)
            }
        };
        clamped(params, sc)
    }

    /// Shape complementarity's mean over the hand's surface points, groups where `reuse` recorded
    /// them taking its terms; with `record`, each group's terms are appended there.
    fn surface_terms(&self, params: &ShapeComplementarityParams, mut record: Option<&mut LinkTerms>) -> f32 {
        let (hand, world_from_links, cloud, reuse) = (self.hand, self.world_from_links, self.cloud, self.reuse);
        let m = hand.surface_points.len();
        if m == 0 {
            return 0.0;
        }
        let r = params.radius_m;
        // One matched hand point's term: its position term at distance `d` from object point `q`,
        // plus the weighted agreement of its normal with the negated object normal.
        let term = |d: f32, normal: Vec3, q: usize| {
            position_term(params, d) + params.normal_weight * (-normal).dot(cloud.normals[q])
        };
        let table = cloud.nearest_by_table(r);
        let clearance = cloud.clearance(clearance_reach(r, hand.max_surface_group_radius()));
        let mut sum = 0.0f32;
        GROUP_NEIGHBOURHOOD.with_borrow_mut(|near| {
            for (g, group) in hand.surface_point_groups.iter().enumerate() {
                let pose = &world_from_links[group.link];
                let start = record.as_deref().map_or(0, |out| out.terms.len() as u32);
                if reuse.at(group.link, pose) {
                    let (a, b) = reuse.group_terms[g];
                    for &term in &reuse.terms[a as usize..b as usize] {
                        sum += term;
                        if let Some(out) = record.as_deref_mut() {
                            out.terms.push(term);
                        }
                    }
                } else if let Some(nearest) = &table {
                    let centre = *pose * group.centre_link_frame;
                    let reach = clearance_reach(r, group.radius);
                    // A lower bound on the centre's distance to the object (where the clearance
                    // field reaches past the group): no point of the group is nearer the object
                    // than it minus the point's offset.
                    let centre_distance = match &clearance {
                        Some(clearance) => clearance(centre),
                        None if cloud.surely_clear(centre, reach) => f32::INFINITY,
                        None => 0.0,
                    };
                    if centre_distance <= reach {
                        for sp in &hand.surface_points[group.start..group.end] {
                            if centre_distance - sp.offset_from_group_centre_m > r + GATHER_SLACK_M {
                                continue;
                            }
                            let h = *pose * sp.position_link_frame;
                            if let Some((q, d)) = nearest(h) {
                                let term = term(d, pose.rotation * sp.normal_link_frame, q);
                                sum += term;
                                if let Some(out) = record.as_deref_mut() {
                                    out.terms.push(term);
                                }
                            }
                        }
                    }
                } else {
                    let centre = *pose * group.centre_link_frame;
                    cloud.gather(centre, clearance_reach(r, group.radius), near);
                    if !near.is_empty() {
                        for sp in &hand.surface_points[group.start..group.end] {
                            let h = *pose * sp.position_link_frame;
                            if let Some((q, d)) = cloud.nearest_in(near, h, r) {
                                let term = term(d, pose.rotation * sp.normal_link_frame, q);
                                sum += term;
                                if let Some(out) = record.as_deref_mut() {
                                    out.terms.push(term);
                                }
                            }
                        }
                    }
                }
                if let Some(out) = record.as_deref_mut() {
                    out.group_terms.push((start, out.terms.len() as u32));
                }
            }
        });
        sum / m as f32
    }
}

thread_local! {
    /// The object points near one surface-point group, reused so that shape complementarity
    /// allocates nothing per call.
    static GROUP_NEIGHBOURHOOD: std::cell::RefCell<Neighbourhood> = std::cell::RefCell::new(Neighbourhood::default());
    /// One-to-one shape complementarity's matches, reused for the same reason.
    static ONE_TO_ONE_MATCHES: std::cell::RefCell<Vec<Match>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// How far from a surface-point group's centre shape complementarity of radius `r` looks for
/// object points, for a group of radius `group_radius`; the clearance field must reach this
/// for the largest group, so that a group out of reach is skipped by its centre alone.
pub fn clearance_reach(r: f32, group_radius: f32) -> f32 {
    group_radius + r + GATHER_SLACK_M
}

/// Slack on a group's gathering radius (m): rounding in the group's world transform moves a
/// hand point by far less, so no point within r of it is left out.
const GATHER_SLACK_M: f32 = 1e-5;

/// Stage 7, contacts.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParams {
    /// How contact points are found: on the links' geometry, or matched surface points.
    pub method: ContactMethod,
    /// `link_geometry`: object points within this distance of a link's surface (or inside it)
    /// are contacts (m).
    pub tolerance_m: f32,
    /// `matched_surface_points`: a hand surface point matches the nearest unmatched object
    /// point within this distance (m); the published code's 1 cm.
    pub match_radius_m: f32,
    /// `matched_surface_points`: which object points the hand points are matched to.
    pub match_against: MatchAgainst,
}

/// The object points `matched_surface_points` matches hand points to.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum MatchAgainst {
    /// Every point of the surface cloud.
    #[default]
    SurfaceCloud,
    /// Only the points inside the hand's link boxes at the touching pose (the published
    /// `get_collision_pts_links`).
    PointsInLinkBoxes,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            method: ContactMethod::LinkGeometry,
            tolerance_m: 0.003,
            match_radius_m: 0.01,
            match_against: MatchAgainst::SurfaceCloud,
        }
    }
}

/// How stage 7 finds contact points.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ContactMethod {
    /// Object points inside or within `tolerance_m` of any link's collision geometry, with the
    /// object's normal there.
    #[default]
    LinkGeometry,
    /// Hand surface points matched one to one to object points within `match_radius_m`, at the
    /// object point with the negated hand normal (the published dataset's contacts).
    MatchedSurfacePoints,
}

/// Shape complementarity (Kiatos), used by PSO and stored per grasp.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ShapeComplementarityParams {
    /// Matching radius r between a hand point and its nearest object point (m).
    pub radius_m: f32,
    /// Weight w of the normal term.
    pub normal_weight: f32,
    /// The position term e_p of a matched hand point at distance d: `radius_minus_distance`
    /// (r - d, Kiatos; closer is better) or `distance` (d, the published code's variant).
    pub position_term: PositionTerm,
    /// How hand points are matched: each to its nearest object point, or one to one.
    pub matching: Matching,
    /// A mean that comes out at or below 0 counts as 0 (the published code).
    pub clamp_at_zero: bool,
}

/// How shape complementarity matches hand points to object points.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Matching {
    /// Each hand point to its nearest object point within r; several may share one (Kiatos'
    /// text).
    #[default]
    Nearest,
    /// As `nearest`, but where several hand points share an object point only the nearest
    /// keeps it (the published code's duplicate rule).
    OneToOne,
}

/// The position term of shape complementarity.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PositionTerm {
    /// `e_p = r - d`.
    #[default]
    RadiusMinusDistance,
    /// `e_p = d`, as the published code computed it.
    Distance,
}

impl Default for ShapeComplementarityParams {
    fn default() -> Self {
        Self {
            radius_m: 0.01,
            normal_weight: 0.5,
            position_term: PositionTerm::RadiusMinusDistance,
            matching: Matching::Nearest,
            clamp_at_zero: false,
        }
    }
}

impl ContactParams {
    /// Checks every value's range; the message names the key (`contacts.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("contacts.tolerance_m", self.tolerance_m, 0.0, 0.05)?;
        in_range("contacts.match_radius_m", self.match_radius_m, 1e-4, 0.5)
    }
}

impl ShapeComplementarityParams {
    /// Checks every value's range; the message names the key (`shape_complementarity.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("shape_complementarity.radius_m", self.radius_m, 1e-4, 0.5)?;
        in_range("shape_complementarity.normal_weight", self.normal_weight, 0.0, 100.0)
    }
}

#[cfg(test)]
mod tests;
