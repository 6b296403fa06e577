//! Deriving a hand profile from the URDFs alone, by forward kinematics: palm link, fingers,
//! closing signs, palm frame and C-shape configurations. Pure: no file I/O (see `profile_file`).
//!
//! Frames: everything is computed in the palm link's frame at the neutral pose (every joint at
//! 0, clamped to its limits, mimic joints resolved). The palm frame is x = approach (out of the
//! palm), y = finger axis (wrist to fingertips), z = x cross y, as `Hand::palm_link_from_palm`.

use super::kinematics::{base_from_links, resolve_mimic};
use super::model::{HandModel, JointKind};
use super::profile::collider_trimesh;
use crate::error::{Error, Result};
use crate::math::{Pose, Vec3};
use std::collections::BTreeMap;

/// Closing fractions of the C-shape configurations, most closed first: each finger joint goes
/// this fraction of the way from neutral to its closing limit.
pub const CLOSING_FRACTIONS: [f32; 4] = [0.3, 0.2, 0.1, 0.0];
/// Largest inner radius, as a fraction of the knuckle-to-tip length: the fingers cannot wrap
/// a wider C (the hand-written RH8D and Allegro profiles both stop at about 0.6).
const MAX_RADIUS_PER_FINGER_LENGTH: f32 = 0.6;
/// Grid steps per thumb joint in the opposition search.
const THUMB_GRID_STEPS: usize = 9;
/// Finite-difference step for tip velocities (rad or m).
const FD_STEP: f32 = 0.02;

/// A point on a finger's last link, fixed in that link's frame: the tip used for FK figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipPoint {
    pub link: usize,
    pub point_link_frame: Vec3,
}

/// One derived finger.
#[derive(Clone, Debug)]
pub struct DerivedFinger {
    pub name: String,
    /// Whether the name came from the link names (else it was made up from the finger's place).
    pub named_from_links: bool,
    pub joints: Vec<usize>,
    pub closing_sign: Vec<f32>,
    pub tip: TipPoint,
    pub is_thumb: bool,
}

/// An actuated joint held still, with why.
#[derive(Clone, Debug)]
pub struct HeldJoint {
    pub joint: usize,
    pub value: f32,
    pub why: String,
}

/// Everything derived for one hand.
#[derive(Clone, Debug)]
pub struct DerivedSide {
    pub model: HandModel,
    pub palm_link: usize,
    /// Palm frame in the palm link frame.
    pub palm_origin: Vec3,
    pub approach_axis: Vec3,
    pub finger_axis: Vec3,
    pub fixed_joints: Vec<HeldJoint>,
    pub contact_links: Vec<usize>,
    pub fingers: Vec<DerivedFinger>,
    /// Extent of the hand across the knuckles (palm z), m.
    pub hand_width: f32,
    /// Thickest finger link along the approach axis, m.
    pub finger_thickness: f32,
    /// Mean knuckle-to-tip length of the non-thumb fingers at neutral, m.
    pub finger_length: f32,
    /// Lines for the profile's header: what was found and how.
    pub notes: Vec<String>,
}

/// One derived C-shape configuration.
#[derive(Clone, Debug)]
pub struct DerivedCShape {
    pub inner_radius: f32,
    pub outer_radius: f32,
    pub width: f32,
    pub closing_fraction: f32,
    /// The `preshape` number given to joints not in `per_joint`.
    pub preshape_default: f32,
    /// Per side (right, left): joint name -> preshape value (before the closing sign).
    pub per_joint: [BTreeMap<String, f32>; 2],
    /// Thumb-fingertip gap per side (right, left), m.
    pub gap_m: [f32; 2],
}

/// A whole derived profile.
#[derive(Clone, Debug)]
pub struct DerivedProfile {
    pub name: String,
    pub right: DerivedSide,
    pub left: DerivedSide,
    pub c_shapes: Vec<DerivedCShape>,
    pub suggested_d_min_m: f32,
    /// Largest distance between a right fingertip and the mirrored left one over the
    /// configurations (palm frames, z mirrored), m; `None` when the finger counts differ.
    pub mirror_mismatch_m: Option<f32>,
}

fn derive_err(model: &HandModel, message: String) -> Error {
    Error::Urdf {
        path: model.urdf_path.clone(),
        message: format!("cannot derive a profile: {message}"),
    }
}

/// Every joint at 0 clamped to its limits, mimic joints resolved.
pub fn neutral_joints(model: &HandModel) -> Vec<f32> {
    let mut q: Vec<f32> = model.joints.iter().map(|j| j.clamp(0.0)).collect();
    resolve_mimic(model, &mut q);
    q
}

/// Every link's pose in the palm link's frame at joint values `q` (mimics resolved here).
pub fn palm_link_from_links(model: &HandModel, palm_link: usize, q: &[f32]) -> Vec<Pose> {
    let mut q = q.to_vec();
    resolve_mimic(model, &mut q);
    let mut poses = Vec::new();
    base_from_links(model, &q, &mut poses);
    let palm_from_base = poses[palm_link].inverse();
    poses.iter().map(|p| palm_from_base * *p).collect()
}

/// The tip point in the palm link frame at `q`.
pub fn tip_position(model: &HandModel, palm_link: usize, tip: &TipPoint, q: &[f32]) -> Vec3 {
    palm_link_from_links(model, palm_link, q)[tip.link] * tip.point_link_frame
}

/// Joints directly below each link.
fn child_joints(model: &HandModel) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); model.links.len()];
    for (i, j) in model.joints.iter().enumerate() {
        out[j.parent].push(i);
    }
    out
}

/// Joints in the subtree starting with joint `first` (itself included), base to tip.
fn subtree_joints(model: &HandModel, children: &[Vec<usize>], first: usize) -> Vec<usize> {
    let mut out = vec![first];
    let mut k = 0;
    while k < out.len() {
        out.extend(children[model.joints[out[k]].child].iter().copied());
        k += 1;
    }
    out.sort_unstable();
    out
}

/// The palm link: the link with the most child branches that hold an actuated joint; on a tie,
/// the one nearest the root. That is the common ancestor of the finger chains.
pub fn find_palm_link(model: &HandModel) -> Result<usize> {
    let children = child_joints(model);
    let actuated_branches = |l: usize| {
        children[l]
            .iter()
            .filter(|&&j| {
                subtree_joints(model, &children, j)
                    .iter()
                    .any(|&k| model.joints[k].is_actuated())
            })
            .count()
    };
    let mut order = vec![model.root];
    order.extend(model.joints.iter().map(|j| j.child));
    let best = order
        .iter()
        .copied()
        .max_by_key(|&l| (actuated_branches(l), std::cmp::Reverse(depth(model, l))))
        .expect("a model has a root");
    if actuated_branches(best) < 2 {
        return Err(derive_err(
            model,
            "no link has two or more finger chains below it (a hand needs at least a thumb and a finger)".into(),
        ));
    }
    Ok(best)
}

fn depth(model: &HandModel, link: usize) -> usize {
    let mut d = 0;
    let mut l = link;
    while let Some(j) = model.joints.iter().find(|j| j.child == l) {
        l = j.parent;
        d += 1;
    }
    d
}

/// A chain below the palm: its first joint, its actuated joints and links.
struct Branch {
    joints: Vec<usize>,
    actuated: Vec<usize>,
    links: Vec<usize>,
}

fn branches(model: &HandModel, palm: usize) -> Vec<Branch> {
    let children = child_joints(model);
    children[palm]
        .iter()
        .map(|&first| {
            let joints = subtree_joints(model, &children, first);
            Branch {
                actuated: joints
                    .iter()
                    .copied()
                    .filter(|&j| model.joints[j].is_actuated())
                    .collect(),
                links: joints.iter().map(|&j| model.joints[j].child).collect(),
                joints,
            }
        })
        .filter(|b| !b.actuated.is_empty())
        .collect()
}

/// The tip used for FK figures: on the link of the collider vertex farthest from `base` (palm
/// link frame, at the poses `palm_from`), the mean of that link's vertices within 2 mm of the
/// farthest distance, so a box's end face gives its centre rather than one corner.
pub fn farthest_collider_point(model: &HandModel, links: &[usize], base: Vec3, palm_from: &[Pose]) -> Option<TipPoint> {
    let vertices = |l: usize| model.links[l].colliders.iter().flat_map(collider_trimesh_vertices);
    let far = |l: usize, v: Vec3| (palm_from[l] * v).distance(base);
    let (link, d_max) = links
        .iter()
        .flat_map(|&l| vertices(l).map(move |v| (l, far(l, v))))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let near: Vec<Vec3> = vertices(link).filter(|&v| far(link, v) > d_max - 0.002).collect();
    Some(TipPoint {
        link,
        point_link_frame: near.iter().sum::<Vec3>() / near.len() as f32,
    })
}

fn collider_trimesh_vertices(c: &super::model::LinkCollider) -> Vec<Vec3> {
    collider_trimesh(c).vertices
}

fn branch_tip(model: &HandModel, branch: &Branch, palm_from: &[Pose]) -> Option<TipPoint> {
    let base = palm_from[model.joints[branch.joints[0]].child].translation;
    farthest_collider_point(model, &branch.links, base, palm_from)
}

/// The finger's name from its link names: the token every link of the branch shares and
/// the hand's links do not all share (`r_index_proximal`, `r_index_distal` -> `index`).
fn name_from_links(model: &HandModel, branch: &Branch) -> Option<String> {
    let tokens = |name: &str| -> Vec<String> {
        name.split(|c: char| c == '_' || c == '-' || c == '.')
            .filter(|t| !t.is_empty() && !t.chars().all(|c| c.is_ascii_digit()))
            .map(|t| t.to_ascii_lowercase())
            .collect()
    };
    let everywhere: Vec<String> = tokens(&model.links[model.root].name)
        .into_iter()
        .filter(|t| model.links.iter().all(|l| tokens(&l.name).contains(t)))
        .collect();
    let first = tokens(&model.links[branch.links[0]].name);
    let generic = [
        "link",
        "joint",
        "base",
        "tip",
        "fingertip",
        "finger",
        "left",
        "right",
        "r",
        "l",
    ];
    first.into_iter().find(|t| {
        !everywhere.contains(t)
            && !generic.contains(&t.as_str())
            && branch.links.iter().all(|&l| tokens(&model.links[l].name).contains(t))
    })
}

/// Tip velocity (palm link frame) for joint `j` moved by `+FD_STEP` from `q`, per unit.
pub fn tip_velocity(model: &HandModel, palm: usize, tip: &TipPoint, q: &[f32], j: usize) -> Vec3 {
    let joint = &model.joints[j];
    let room_up = joint.clamp(q[j] + FD_STEP) - q[j];
    let (a, b) = if room_up > 0.5 * FD_STEP {
        (q[j], q[j] + FD_STEP)
    } else {
        (q[j] - FD_STEP, q[j])
    };
    let at = |v: f32| {
        let mut qq = q.to_vec();
        qq[j] = v;
        tip_position(model, palm, tip, &qq)
    };
    (at(b) - at(a)) / (b - a)
}

/// +1 when the joint's wider range from neutral is upward (fingers flex further than they
/// extend), else -1.
fn range_sign(model: &HandModel, j: usize) -> f32 {
    let joint = &model.joints[j];
    if joint.kind == JointKind::Continuous {
        return 1.0;
    }
    let n = joint.clamp(0.0);
    if joint.upper - n >= n - joint.lower {
        1.0
    } else {
        -1.0
    }
}

/// The closing limit's distance from neutral, along the closing sign (rad).
fn closing_range(model: &HandModel, j: usize, sign: f32) -> f32 {
    let joint = &model.joints[j];
    let n = joint.clamp(0.0);
    match joint.kind {
        JointKind::Continuous => std::f32::consts::FRAC_PI_2,
        _ if sign > 0.0 => joint.upper - n,
        _ => n - joint.lower,
    }
}

fn unit(v: Vec3) -> Vec3 {
    v.try_normalize().unwrap_or(Vec3::ZERO)
}

/// The branch that is the thumb: a branch whose links are named `thumb`, else the branch whose
/// knuckle-to-tip direction and base position stand farthest apart from the others'.
fn pick_thumb(names: &[Option<String>], dirs: &[Vec3], bases: &[Vec3], size: f32) -> usize {
    if let Some(i) = names.iter().position(|n| n.as_deref() == Some("thumb")) {
        return i;
    }
    let score = |i: usize| {
        let others: Vec<usize> = (0..dirs.len()).filter(|&k| k != i).collect();
        let mean_dir = unit(others.iter().map(|&k| dirs[k]).sum::<Vec3>());
        let mean_base = others.iter().map(|&k| bases[k]).sum::<Vec3>() / others.len() as f32;
        (1.0 - dirs[i].dot(mean_dir)) + bases[i].distance(mean_base) / size
    };
    (0..dirs.len())
        .max_by(|&a, &b| score(a).total_cmp(&score(b)))
        .expect("two or more branches")
}

/// Derives one hand's palm frame, fingers and held joints.
pub fn derive_side(model: HandModel) -> Result<DerivedSide> {
    let palm = find_palm_link(&model)?;
    let q0 = neutral_joints(&model);
    let palm_from = palm_link_from_links(&model, palm, &q0);
    let all = branches(&model, palm);
    let mut found = Vec::new();
    for b in all {
        match branch_tip(&model, &b, &palm_from) {
            Some(t) => found.push((b, t)),
            None => continue,
        }
    }
    if found.len() < 2 {
        return Err(derive_err(
            &model,
            format!(
                "`{}` has fewer than two finger chains with collision geometry",
                model.links[palm].name
            ),
        ));
    }
    let bases: Vec<Vec3> = found
        .iter()
        .map(|(b, _)| palm_from[model.joints[b.joints[0]].child].translation)
        .collect();
    let tips: Vec<Vec3> = found
        .iter()
        .map(|(_, t)| palm_from[t.link] * t.point_link_frame)
        .collect();
    let dirs: Vec<Vec3> = tips.iter().zip(&bases).map(|(t, b)| unit(*t - *b)).collect();
    let names: Vec<Option<String>> = found.iter().map(|(b, _)| name_from_links(&model, b)).collect();
    let size = tips
        .iter()
        .zip(&bases)
        .map(|(t, b)| t.distance(*b))
        .fold(0.0, f32::max)
        .max(1e-3);
    let thumb = pick_thumb(&names, &dirs, &bases, size);
    let others: Vec<usize> = (0..found.len()).filter(|&i| i != thumb).collect();
    let finger_axis_raw = unit(others.iter().map(|&i| dirs[i]).sum::<Vec3>());
    let closing = approach_from_closing(&model, palm, &found, &others, &q0, finger_axis_raw);
    let approach_axis = palm_face_normal(&model, palm, closing);
    let finger_axis = unit(finger_axis_raw - approach_axis * finger_axis_raw.dot(approach_axis));
    let z = approach_axis.cross(finger_axis);
    let mut side = DerivedSide {
        palm_link: palm,
        palm_origin: Vec3::ZERO,
        approach_axis,
        finger_axis,
        fixed_joints: Vec::new(),
        contact_links: Vec::new(),
        fingers: Vec::new(),
        hand_width: 0.0,
        finger_thickness: 0.0,
        finger_length: others.iter().map(|&i| tips[i].distance(bases[i])).sum::<f32>() / others.len().max(1) as f32,
        notes: Vec::new(),
        model,
    };
    side.palm_origin = palm_face_centre(&side, &palm_from)?;
    assign_fingers(&mut side, found, names, thumb, &q0);
    hold_other_joints(&mut side);
    side.contact_links = contact_links(&side.model, palm);
    let (width, thickness) = hand_extents(&side, &palm_from, z);
    side.hand_width = width;
    side.finger_thickness = thickness;
    Ok(side)
}

/// The approach axis: the mean closing motion of the non-thumb tips (joints signed by their
/// wider range), perpendicular to the finger axis.
fn approach_from_closing(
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
fn palm_face_normal(model: &HandModel, palm: usize, closing: Vec3) -> Vec3 {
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
fn palm_face_centre(side: &DerivedSide, palm_from: &[Pose]) -> Result<Vec3> {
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

/// Fingers from the branches: closing signs from FK; a non-thumb joint that moves its tip
/// mostly sideways (abduction) or a joint that hardly moves its tip is held at neutral.
fn assign_fingers(
    side: &mut DerivedSide,
    found: Vec<(Branch, TipPoint)>,
    names: Vec<Option<String>>,
    thumb: usize,
    q0: &[f32],
) {
    let z = side.approach_axis.cross(side.finger_axis);
    for (i, ((b, tip), name)) in found.into_iter().zip(names).enumerate() {
        let is_thumb = i == thumb;
        let target = side.palm_origin + side.approach_axis * 0.5 * side.finger_length;
        let tip_now = tip_position(&side.model, side.palm_link, &tip, q0);
        let speeds: Vec<Vec3> = b
            .actuated
            .iter()
            .map(|&j| tip_velocity(&side.model, side.palm_link, &tip, q0, j))
            .collect();
        let fastest = speeds.iter().map(|v| v.length()).fold(0.0, f32::max);
        let (mut joints, mut signs) = (Vec::new(), Vec::new());
        for (&j, v) in b.actuated.iter().zip(&speeds) {
            let name_j = side.model.joints[j].name.clone();
            let toward = if is_thumb {
                unit(target - tip_now)
            } else {
                side.approach_axis
            };
            let closing = v.dot(toward);
            let sideways = v.dot(z).abs();
            if v.length() < 0.2 * fastest {
                side.fixed_joints.push(HeldJoint {
                    joint: j,
                    value: side.model.joints[j].clamp(0.0),
                    why: format!("`{name_j}` hardly moves the tip at neutral (a twist joint): held at neutral"),
                });
            } else if !is_thumb && closing.abs() < 0.5 * sideways {
                side.fixed_joints.push(HeldJoint {
                    joint: j,
                    value: side.model.joints[j].clamp(0.0),
                    why: format!("`{name_j}` moves the tip sideways (abduction): held at neutral"),
                });
            } else {
                joints.push(j);
                signs.push(if closing >= 0.0 { 1.0 } else { -1.0 });
            }
        }
        if joints.is_empty() {
            continue;
        }
        let (name, named_from_links) = match (is_thumb, name) {
            (true, _) => ("thumb".to_string(), true),
            (false, Some(n)) => (n, true),
            (false, None) => (String::new(), false),
        };
        side.fingers.push(DerivedFinger {
            name,
            named_from_links,
            joints,
            closing_sign: signs,
            tip,
            is_thumb,
        });
    }
    order_and_number_fingers(side, q0);
}

/// Sorts the fingers thumb first, then from the thumb's side outward, so both hands list (and
/// number) their fingers alike; fingers the link names did not name become `finger1`, ...
fn order_and_number_fingers(side: &mut DerivedSide, q0: &[f32]) {
    let poses = palm_link_from_links(&side.model, side.palm_link, q0);
    let base_of = |f: &DerivedFinger| poses[side.model.joints[f.joints[0]].child].translation;
    let thumb_base = side
        .fingers
        .iter()
        .find(|f| f.is_thumb)
        .map(base_of)
        .unwrap_or(Vec3::ZERO);
    side.fingers.sort_by(|a, b| {
        (!a.is_thumb).cmp(&!b.is_thumb).then(
            base_of(a)
                .distance(thumb_base)
                .total_cmp(&base_of(b).distance(thumb_base)),
        )
    });
    let mut k = 0;
    for f in side.fingers.iter_mut().filter(|f| !f.named_from_links && !f.is_thumb) {
        k += 1;
        f.name = format!("finger{k}");
    }
}

/// Actuated joints outside every finger (wrist joints and the like) are held at neutral.
fn hold_other_joints(side: &mut DerivedSide) {
    for (j, joint) in side.model.joints.iter().enumerate() {
        let in_finger = side.fingers.iter().any(|f| f.joints.contains(&j));
        let held = side.fixed_joints.iter().any(|h| h.joint == j);
        if joint.is_actuated() && !in_finger && !held {
            side.fixed_joints.push(HeldJoint {
                joint: j,
                value: joint.clamp(0.0),
                why: format!("`{}` is outside every finger chain: held at neutral", joint.name),
            });
        }
    }
    side.fixed_joints.sort_by_key(|h| h.joint);
}

/// The palm link and its subtree's links that have collision geometry.
fn contact_links(model: &HandModel, palm: usize) -> Vec<usize> {
    let children = child_joints(model);
    let mut links = vec![palm];
    for &j in &children[palm] {
        links.extend(
            subtree_joints(model, &children, j)
                .iter()
                .map(|&k| model.joints[k].child),
        );
    }
    links.retain(|&l| !model.links[l].colliders.is_empty());
    links.sort_unstable();
    links.dedup();
    links
}

/// Hand width (extent along palm z of the non-thumb finger colliders: what the C's width
/// stands for) and the thickest finger link along the approach axis, at neutral.
fn hand_extents(side: &DerivedSide, palm_from: &[Pose], z: Vec3) -> (f32, f32) {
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
    let thumb_links: Vec<usize> = (0..side.model.links.len())
        .filter(|&l| {
            side.fingers.iter().any(|f| {
                f.is_thumb
                    && f.joints
                        .iter()
                        .any(|&j| is_below(&side.model, l, side.model.joints[j].child))
            })
        })
        .collect();
    let hand_links: Vec<usize> = finger_links
        .iter()
        .copied()
        .filter(|l| !thumb_links.contains(l))
        .collect();
    let width = span(&hand_links, z);
    let thickness = finger_links
        .iter()
        .map(|&l| span(&[l], side.approach_axis))
        .fold(0.0, f32::max);
    (width, thickness)
}

/// True when `link` is `top` or lies below it.
fn is_below(model: &HandModel, link: usize, top: usize) -> bool {
    let mut l = link;
    loop {
        if l == top {
            return true;
        }
        match model.joints.iter().find(|j| j.child == l) {
            Some(j) => l = j.parent,
            None => return false,
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::rh8d_dir;
    use std::path::Path;

    fn rh8d() -> DerivedProfile {
        let dir = rh8d_dir();
        let model = |f: &str| HandModel::from_urdf_file(&dir.join(f), false).unwrap();
        derive_profile("rh8d", model("rh8d_right.urdf"), model("rh8d_left.urdf")).unwrap()
    }

    #[test]
    fn derived_rh8d_palm_frame_is_within_1_cm_and_10_deg_of_the_hand_written_one() {
        let derived = rh8d();
        let written = crate::test_support::rh8d();
        for (side, hand) in [(&derived.right, &written.right), (&derived.left, &written.left)] {
            assert_eq!(side.palm_link, hand.palm_link);
            let frame = hand.palm_link_from_palm;
            let d = side.palm_origin.distance(frame.translation);
            let angle = |a: Vec3, b: Vec3| a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
            let (a, f) = (
                angle(side.approach_axis, frame.rotation * Vec3::X),
                angle(side.finger_axis, frame.rotation * Vec3::Y),
            );
            assert!(
                d < 0.01 && a < 10.0 && f < 10.0,
                "{:?}: origin {d} m, approach {a} deg, finger {f} deg",
                hand.side
            );
        }
    }

    #[test]
    fn derived_rh8d_fingers_match_the_hand_written_ones() {
        let derived = rh8d();
        let names: Vec<&str> = derived.right.fingers.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["thumb", "index", "middle", "ring"]);
        for f in &derived.right.fingers {
            assert!(
                f.closing_sign.iter().all(|&s| s == 1.0),
                "finger {}: {:?}",
                f.name,
                f.closing_sign
            );
        }
        let held: Vec<&str> = derived
            .right
            .fixed_joints
            .iter()
            .map(|h| derived.right.model.joints[h.joint].name.as_str())
            .collect();
        assert_eq!(
            held,
            [
                "r_wrist_rotation_joint",
                "r_wrist_adduction_joint",
                "r_wrist_flexion_joint"
            ]
        );
        let m = derived.mirror_mismatch_m.expect("same finger count");
        assert!(m < 0.01, "the RH8D pair mirrors: {m} m");
    }

    #[test]
    fn suggested_d_min_is_one_hand_width_and_follows_the_hand_size() {
        // Issue 13 item 5: the default pair_hands.d_min_m (0.14 m) was not tied to hand size.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/pentad");
        let model = |f: &str| HandModel::from_urdf_file(&dir.join(f), false).unwrap();
        let pentad = derive_profile("pentad", model("pentad_right.urdf"), model("pentad_left.urdf")).unwrap();
        let rh8d = rh8d();
        for (name, p) in [("rh8d", &rh8d), ("pentad", &pentad)] {
            assert_eq!(
                p.suggested_d_min_m, p.c_shapes[0].width,
                "{name}: d_min is the hand width"
            );
            let text = crate::hand::profile_file::profile_toml(p, "r.urdf", "l.urdf");
            let line = format!("pair_hands.d_min_m = {:.2}", p.suggested_d_min_m);
            assert!(
                text.contains(&line),
                "{name}: the profile header does not suggest `{line}`"
            );
        }
        assert!(
            pentad.suggested_d_min_m < rh8d.suggested_d_min_m,
            "the smaller pentad ({}) gets a smaller d_min than the RH8D ({})",
            pentad.suggested_d_min_m,
            rh8d.suggested_d_min_m
        );
    }

    #[test]
    fn c_shapes_widen_as_the_preshape_opens() {
        let derived = rh8d();
        for w in derived.c_shapes.windows(2) {
            assert!(w[1].inner_radius > w[0].inner_radius, "{:?}", derived.c_shapes);
            assert!(w[1].preshape_default < w[0].preshape_default);
        }
        for c in &derived.c_shapes {
            assert!(
                (c.outer_radius - c.inner_radius - derived.right.finger_thickness.max(derived.left.finger_thickness))
                    .abs()
                    < 1e-6
            );
        }
    }

    #[test]
    fn flipped_flexion_axis_gives_a_negative_closing_sign() {
        // A finger whose URDF axis is reversed closes with decreasing values: FK must see it.
        let dir = rh8d_dir();
        let text = std::fs::read_to_string(dir.join("rh8d_right.urdf")).unwrap();
        let start = text.find("<joint name=\"r_index_proximal_joint\"").unwrap();
        let end = start + text[start..].find("</joint>").unwrap();
        let joint = text[start..end]
            .replace("<axis xyz=\"0 0 1\" />", "<axis xyz=\"0 0 -1\" />")
            .replace("lower=\"-0.05\" upper=\"1.57\"", "lower=\"-1.57\" upper=\"0.05\"");
        let text = format!("{}{}{}", &text[..start], joint, &text[end..]);
        let model = HandModel::from_urdf_str(&text, &dir.join("rh8d_right.urdf"), false).unwrap();
        let side = derive_side(model).unwrap();
        let index = side.fingers.iter().find(|f| f.name == "index").unwrap();
        assert_eq!(index.closing_sign, vec![-1.0]);
    }
}
