//! The kinematic tree as a profile sees it: neutral joints and link poses in the palm link's
//! frame, the palm link (where the finger chains branch), the chains below it, their tips and
//! the contact links.

use super::{derive_err, TipPoint};
use crate::error::Result;
use crate::hand::kinematics::{base_from_links, resolve_mimic};
use crate::hand::model::{collider_trimesh, HandModel, LinkCollider};
use crate::math::{Pose, Vec3};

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
    tip_position_with(model, palm_link, tip, q, None)
}

/// The tip point in the palm link frame at `q` with joint `set.0` at `set.1`: as
/// `palm_link_from_links` computes it (same products, mimics resolved alike), but composing
/// only the joints on the root-to-tip and root-to-palm paths, so a finite difference per joint
/// does not cost a pass over the whole hand.
pub(super) fn tip_position_with(
    model: &HandModel,
    palm_link: usize,
    tip: &TipPoint,
    q: &[f32],
    set: Option<(usize, f32)>,
) -> Vec3 {
    let raw = |i: usize| match set {
        Some((j, v)) if j == i => v,
        _ => q[i],
    };
    let value = |i: usize| {
        let joint = &model.joints[i];
        match joint.mimic {
            Some(m) => joint.clamp(m.multiplier * raw(m.master) + m.offset),
            None => raw(i),
        }
    };
    let base_from = |link: usize| {
        let mut pose = Pose::IDENTITY;
        for l in model.path_from_root(link) {
            if let Some(j) = model.parent_joint[l] {
                let joint = &model.joints[j];
                pose = pose * joint.parent_from_joint * joint.motion(value(j));
            }
        }
        pose
    };
    (base_from(palm_link).inverse() * base_from(tip.link)) * tip.point_link_frame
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
/// the one nearest the root. That is the common ancestor of the finger chains. One pass each
/// way over the joints (they are in topological order).
pub fn find_palm_link(model: &HandModel) -> Result<usize> {
    let children = child_joints(model);
    let mut holds_actuated = vec![false; model.joints.len()];
    for j in (0..model.joints.len()).rev() {
        holds_actuated[j] =
            model.joints[j].is_actuated() || children[model.joints[j].child].iter().any(|&k| holds_actuated[k]);
    }
    let mut depth = vec![0usize; model.links.len()];
    for j in &model.joints {
        depth[j.child] = depth[j.parent] + 1;
    }
    let actuated_branches = |l: usize| children[l].iter().filter(|&&j| holds_actuated[j]).count();
    let mut order = vec![model.root];
    order.extend(model.joints.iter().map(|j| j.child));
    let best = order
        .iter()
        .copied()
        .max_by_key(|&l| (actuated_branches(l), std::cmp::Reverse(depth[l])))
        .expect("a model has a root");
    if actuated_branches(best) < 2 {
        return Err(derive_err(
            model,
            "no link has two or more finger chains below it (a hand needs at least a thumb and a finger)".into(),
        ));
    }
    Ok(best)
}

/// A chain below the palm: its first joint, its actuated joints and links.
pub(super) struct Branch {
    pub(super) joints: Vec<usize>,
    pub(super) actuated: Vec<usize>,
    pub(super) links: Vec<usize>,
}

pub(super) fn branches(model: &HandModel, palm: usize) -> Vec<Branch> {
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

fn collider_trimesh_vertices(c: &LinkCollider) -> Vec<Vec3> {
    collider_trimesh(c).vertices
}

pub(super) fn branch_tip(model: &HandModel, branch: &Branch, palm_from: &[Pose]) -> Option<TipPoint> {
    let base = palm_from[model.joints[branch.joints[0]].child].translation;
    farthest_collider_point(model, &branch.links, base, palm_from)
}

/// The palm link and its subtree's links that have collision geometry.
pub(super) fn contact_links(model: &HandModel, palm: usize) -> Vec<usize> {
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

/// Per link, whether it is the child of one of `joints` or lies below one: one pass over the
/// joints in topological order.
pub(super) fn links_below(model: &HandModel, joints: impl IntoIterator<Item = usize>) -> Vec<bool> {
    let mut below = vec![false; model.links.len()];
    for j in joints {
        below[model.joints[j].child] = true;
    }
    for j in &model.joints {
        if below[j.parent] {
            below[j.child] = true;
        }
    }
    below
}
