//! The fingers of a hand: which chain is the thumb, each finger's name and closing signs (from
//! its tip's motion under forward kinematics), and the actuated joints held at neutral.

use super::tree::{palm_link_from_links, tip_position, tip_position_with, Branch};
use super::{unit, DerivedFinger, DerivedSide, HeldJoint, TipPoint};
use crate::hand::model::{HandModel, JointKind};
use crate::math::Vec3;

/// Finite-difference step for tip velocities (rad or m).
const FD_STEP: f32 = 0.02;

/// A link name's lowercase tokens, numbers left out (`r_index_proximal` -> r, index, proximal).
fn tokens(name: &str) -> Vec<String> {
    name.split(|c: char| c == '_' || c == '-' || c == '.')
        .filter(|t| !t.is_empty() && !t.chars().all(|c| c.is_ascii_digit()))
        .map(|t| t.to_ascii_lowercase())
        .collect()
}

/// The root link's tokens that every link of the hand shares (a prefix such as `r`): no finger
/// is named after them. Computed once per hand, not per finger.
pub(super) fn hand_wide_tokens(model: &HandModel) -> Vec<String> {
    let mut shared = tokens(&model.links[model.root].name);
    for l in &model.links {
        let own = tokens(&l.name);
        shared.retain(|t| own.contains(t));
    }
    shared
}

/// The finger's name from its link names: the token every link of the branch shares and
/// the hand's links do not all share (`everywhere`, from [`hand_wide_tokens`]):
/// `r_index_proximal`, `r_index_distal` -> `index`.
pub(super) fn name_from_links(model: &HandModel, branch: &Branch, everywhere: &[String]) -> Option<String> {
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
    let at = |v: f32| tip_position_with(model, palm, tip, q, Some((j, v)));
    (at(b) - at(a)) / (b - a)
}

/// +1 when the joint's wider range from neutral is upward (fingers flex further than they
/// extend), else -1.
pub(super) fn range_sign(model: &HandModel, j: usize) -> f32 {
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
pub(super) fn closing_range(model: &HandModel, j: usize, sign: f32) -> f32 {
    let joint = &model.joints[j];
    let n = joint.clamp(0.0);
    match joint.kind {
        JointKind::Continuous => std::f32::consts::FRAC_PI_2,
        _ if sign > 0.0 => joint.upper - n,
        _ => n - joint.lower,
    }
}

/// The branch that is the thumb: a branch whose links are named `thumb`, else the branch whose
/// knuckle-to-tip direction and base position stand farthest apart from the others'.
pub(super) fn pick_thumb(names: &[Option<String>], dirs: &[Vec3], bases: &[Vec3], size: f32) -> usize {
    if let Some(i) = names.iter().position(|n| n.as_deref() == Some("thumb")) {
        return i;
    }
    let (dir_sum, base_sum) = (dirs.iter().sum::<Vec3>(), bases.iter().sum::<Vec3>());
    let others = (dirs.len() - 1).max(1) as f32;
    let score = |i: usize| {
        let mean_dir = unit(dir_sum - dirs[i]);
        let mean_base = (base_sum - bases[i]) / others;
        (1.0 - dirs[i].dot(mean_dir)) + bases[i].distance(mean_base) / size
    };
    (0..dirs.len())
        .max_by(|&a, &b| score(a).total_cmp(&score(b)))
        .expect("two or more branches")
}

/// Fingers from the branches: closing signs from FK; a non-thumb joint that moves its tip
/// mostly sideways (abduction) or a joint that hardly moves its tip is held at neutral.
pub(super) fn assign_fingers(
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
pub(super) fn hold_other_joints(side: &mut DerivedSide) {
    let mut taken = vec![false; side.model.joints.len()];
    for &j in side.fingers.iter().flat_map(|f| &f.joints) {
        taken[j] = true;
    }
    for h in &side.fixed_joints {
        taken[h.joint] = true;
    }
    for (j, joint) in side.model.joints.iter().enumerate() {
        if joint.is_actuated() && !taken[j] {
            side.fixed_joints.push(HeldJoint {
                joint: j,
                value: joint.clamp(0.0),
                why: format!("`{}` is outside every finger chain: held at neutral", joint.name),
            });
        }
    }
    side.fixed_joints.sort_by_key(|h| h.joint);
}
