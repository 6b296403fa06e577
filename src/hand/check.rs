//! `bimanus hand check`: what forward kinematics says about a loaded profile. Pure: it returns
//! findings; the CLI prints them and sets the exit code.

use super::derive::{derive_side, farthest_collider_point, tip_velocity, TipPoint};
use super::profile::{Hand, HandPair, Side};
use crate::math::{Pose, Vec3};
use std::fmt;

/// How bad a finding is: errors make `hand check` exit non-zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    Info,
    Warning,
    Error,
}

/// One thing the check found.
#[derive(Clone, Debug)]
pub struct Finding {
    pub severity: Severity,
    pub side: Option<Side>,
    pub message: String,
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let level = match self.severity {
            Severity::Info => "info",
            Severity::Warning => "warning",
            Severity::Error => "error",
        };
        match self.side {
            Some(s) => write!(f, "{level} [{}] {}", s.as_str(), self.message),
            None => write!(f, "{level} {}", self.message),
        }
    }
}

/// Angle between the approach axis and the fingers' closing motion beyond which the profile's
/// axes are an error (deg), and beyond which a warning.
const AXIS_ERROR_DEG: f32 = 30.0;
const AXIS_WARNING_DEG: f32 = 10.0;
/// Palm-origin distance from the derived one that earns a warning (m).
const ORIGIN_WARNING_M: f32 = 0.01;
/// Left/right fingertip mirror mismatch that earns a warning (m).
const MIRROR_WARNING_M: f32 = 0.01;
/// Extra depth into the palm at a preshape, over the neutral pose, that earns a warning (m).
const PALM_PENETRATION_M: f32 = 0.002;

/// Every check on both hands and the C-shapes.
pub fn check_pair(pair: &HandPair) -> Vec<Finding> {
    let mut out = Vec::new();
    if pair.same_urdf {
        let urdf = pair.right.model.urdf_path.display();
        out.push(if pair.allow_same_urdf {
            Finding {
                severity: Severity::Info,
                side: None,
                message: format!("both sides read {urdf}, as the profile's `allow_same_urdf = true` allows"),
            }
        } else {
            Finding {
                severity: Severity::Error,
                side: None,
                message: format!(
                    "both sides read the same URDF ({urdf}), so the left hand is not a mirror of the right; \
                     name the left hand's URDF in `[left] urdf`, or set `allow_same_urdf = true` in the profile for a symmetric hand"
                ),
            }
        });
    }
    let mut tips = Vec::new();
    for side in Side::BOTH {
        let hand = pair.hand(side);
        let mut push = |severity, message: String| {
            out.push(Finding {
                severity,
                side: Some(side),
                message,
            })
        };
        for w in &hand.warnings {
            push(Severity::Warning, w.clone());
        }
        check_frames(hand, &mut push);
        let finger_tips = fingertips(hand);
        check_closing_signs(hand, &finger_tips, &mut push);
        check_c_shapes(pair, side, &finger_tips, &mut push);
        check_palm_penetration(pair, side, &mut push);
        tips.push(finger_tips);
    }
    check_mirror(pair, &tips, &mut out);
    out
}

/// Each finger's tip point (the collider vertex of its links farthest from the palm origin).
pub fn fingertips(hand: &Hand) -> Vec<Option<TipPoint>> {
    let q = hand.preshape_joints(0.0);
    let palm_from = super::derive::palm_link_from_links(&hand.model, hand.palm_link, &q);
    let mut links_of: Vec<Vec<usize>> = vec![Vec::new(); hand.fingers.len()];
    for (l, f) in hand.finger_of_link.iter().enumerate() {
        if let Some(f) = f {
            links_of[*f].push(l);
        }
    }
    links_of
        .iter()
        .map(|links| farthest_collider_point(&hand.model, links, hand.palm_link_from_palm.translation, &palm_from))
        .collect()
}

fn angle_deg(a: Vec3, b: Vec3) -> f32 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

fn check_frames(hand: &Hand, push: &mut impl FnMut(Severity, String)) {
    let frame = hand.palm_link_from_palm;
    let (approach, finger) = (frame.rotation * Vec3::X, frame.rotation * Vec3::Y);
    push(
        Severity::Info,
        format!(
            "palm frame in `{}`: origin {:.4?}, approach {:.3?}, finger {:.3?}",
            hand.model.links[hand.palm_link].name, frame.translation, approach, finger
        ),
    );
    let derived = match derive_side(hand.model.clone()) {
        Ok(d) => d,
        Err(e) => return push(Severity::Info, format!("no derived frame to compare with: {e}")),
    };
    if derived.palm_link != hand.palm_link {
        push(
            Severity::Info,
            format!(
                "the derived palm link is `{}`; frames compared in `{}`",
                hand.model.links[derived.palm_link].name, hand.model.links[hand.palm_link].name
            ),
        );
        return;
    }
    for (key, given, got) in [
        ("approach_axis", approach, derived.approach_axis),
        ("finger_axis", finger, derived.finger_axis),
    ] {
        let a = angle_deg(given, got);
        let severity = if a > AXIS_ERROR_DEG {
            Severity::Error
        } else if a > AXIS_WARNING_DEG {
            Severity::Warning
        } else {
            Severity::Info
        };
        push(
            severity,
            format!("`{key}` is {a:.1} deg from the one FK derives ({got:.3?})"),
        );
    }
    let d = frame.translation.distance(derived.palm_origin);
    if d > ORIGIN_WARNING_M {
        push(
            Severity::Warning,
            format!(
                "`palm_origin` is {:.1} mm from the palm colliders' face centre ({:.4?})",
                d * 1e3,
                derived.palm_origin
            ),
        );
    }
}

/// A closing sign is wrong when moving the joint that way takes the tip backwards: against
/// the approach axis for a finger, away from the space in front of the palm for a thumb.
fn check_closing_signs(hand: &Hand, tips: &[Option<TipPoint>], push: &mut impl FnMut(Severity, String)) {
    let q = hand.preshape_joints(0.0);
    let frame = hand.palm_link_from_palm;
    let approach = frame.rotation * Vec3::X;
    let poses = super::derive::palm_link_from_links(&hand.model, hand.palm_link, &q);
    let reach = tips
        .iter()
        .flatten()
        .map(|t| (poses[t.link] * t.point_link_frame).distance(frame.translation))
        .fold(0.0, f32::max);
    for (finger, tip) in hand.fingers.iter().zip(tips) {
        let Some(tip) = tip else { continue };
        let tip_now = poses[tip.link] * tip.point_link_frame;
        let thumb = finger.name.contains("thumb");
        let toward = if thumb {
            (frame.translation + approach * 0.5 * reach - tip_now).normalize_or_zero()
        } else {
            approach
        };
        for (&j, &s) in finger.joints.iter().zip(&finger.closing_sign) {
            let v = tip_velocity(&hand.model, hand.palm_link, tip, &q, j) * s;
            if v.length() < 1e-4 {
                continue;
            }
            if v.dot(toward) < -0.1 * v.length() {
                push(
                    Severity::Error,
                    format!(
                        "finger `{}`: closing_sign {s} of `{}` opens the finger (its tip moves {:.0}% against the closing direction); flip it",
                        finger.name,
                        hand.model.joints[j].name,
                        -100.0 * v.dot(toward) / v.length()
                    ),
                );
            }
        }
    }
}

/// A tip's place in the C frame of a configuration, at link poses `poses` (palm link frame):
/// (radius from the C's axis, z).
fn in_c_frame(hand: &Hand, tip: &TipPoint, poses: &[Pose], inner_radius: f32) -> (f32, f32) {
    let palm = hand.palm_link_from_palm.inverse() * (poses[tip.link] * tip.point_link_frame);
    (Vec3::new(palm.x - inner_radius, palm.y, 0.0).length(), palm.z)
}

/// Per configuration, the tips' distances from the C's axis: a warning when no finger tip
/// lies within reach of the C's radii (the C stands for no finger at that preshape).
fn check_c_shapes(pair: &HandPair, side: Side, tips: &[Option<TipPoint>], push: &mut impl FnMut(Severity, String)) {
    let hand = pair.hand(side);
    for (k, c) in pair.c_shapes.iter().enumerate() {
        let poses = super::derive::palm_link_from_links(&hand.model, hand.palm_link, &pair.preshape_joints(side, k));
        let radii: Vec<(String, f32)> = hand
            .fingers
            .iter()
            .zip(tips)
            .filter_map(|(f, t)| {
                t.as_ref()
                    .map(|t| (f.name.clone(), in_c_frame(hand, t, &poses, c.inner_radius).0))
            })
            .collect();
        let near = |rho: f32| rho >= 0.5 * c.inner_radius && rho <= c.outer_radius + 0.02;
        let severity = if radii.iter().any(|(_, r)| near(*r)) {
            Severity::Info
        } else {
            Severity::Warning
        };
        let list: Vec<String> = radii.iter().map(|(n, r)| format!("{n} {r:.3}")).collect();
        push(
            severity,
            format!(
                "c_shapes[{k}] (radii {:.3}..{:.3} m): tips at the preshape are this far from the C's axis (m): {}{}",
                c.inner_radius,
                c.outer_radius,
                list.join(", "),
                if severity == Severity::Warning {
                    "; none is near the C, so it does not stand for this hand shape"
                } else {
                    ""
                }
            ),
        );
    }
}

/// Deepest overlap of `link`'s colliders with the palm link's at link poses `poses`.
fn palm_depth(hand: &Hand, link: usize, poses: &[Pose]) -> f32 {
    let mut deepest = 0.0f32;
    for a in &hand.model.links[link].colliders {
        for b in &hand.model.links[hand.palm_link].colliders {
            let (pa, pb) = (
                poses[link] * a.link_from_shape,
                poses[hand.palm_link] * b.link_from_shape,
            );
            if let Ok(Some(c)) = parry3d::query::contact(&pa, a.shape.as_ref(), &pb, b.shape.as_ref(), 0.0) {
                deepest = deepest.max(-c.dist);
            }
        }
    }
    deepest
}

fn check_palm_penetration(pair: &HandPair, side: Side, push: &mut impl FnMut(Severity, String)) {
    let hand = pair.hand(side);
    let mut neutral = Vec::new();
    hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut neutral);
    let mut poses = Vec::new();
    for k in 0..pair.c_shapes.len() {
        hand.world_from_links(&Pose::IDENTITY, &pair.preshape_joints(side, k), &mut poses);
        for l in 0..hand.model.links.len() {
            if l == hand.palm_link || hand.model.links[l].colliders.is_empty() {
                continue;
            }
            let extra = palm_depth(hand, l, &poses) - palm_depth(hand, l, &neutral);
            if extra > PALM_PENETRATION_M {
                push(
                    Severity::Warning,
                    format!(
                        "c_shapes[{k}]: link `{}` goes {:.1} mm deeper into the palm than at neutral",
                        hand.model.links[l].name,
                        extra * 1e3
                    ),
                );
            }
        }
    }
}

/// Right vs left fingertips at each preshape, in their palm frames with z mirrored.
fn check_mirror(pair: &HandPair, tips: &[Vec<Option<TipPoint>>], out: &mut Vec<Finding>) {
    let (r, l) = (&pair.right, &pair.left);
    if r.fingers.len() != l.fingers.len() {
        out.push(Finding {
            severity: Severity::Warning,
            side: None,
            message: format!(
                "the right hand has {} fingers, the left {}: not mirrors",
                r.fingers.len(),
                l.fingers.len()
            ),
        });
        return;
    }
    let mut worst = (0.0f32, String::new());
    for k in 0..pair.c_shapes.len() {
        let poses = |hand: &Hand, side: Side| {
            let mut poses = Vec::new();
            hand.world_from_links(&Pose::IDENTITY, &pair.preshape_joints(side, k), &mut poses);
            poses
        };
        let (pr, pl) = (poses(r, Side::Right), poses(l, Side::Left));
        for (f, (tr, tl)) in tips[0].iter().zip(&tips[1]).enumerate() {
            let (Some(tr), Some(tl)) = (tr, tl) else { continue };
            let (a, b) = (pr[tr.link] * tr.point_link_frame, pl[tl.link] * tl.point_link_frame);
            let d = a.distance(Vec3::new(b.x, b.y, -b.z));
            if d > worst.0 {
                worst = (d, format!("c_shapes[{k}], finger `{}`", r.fingers[f].name));
            }
        }
    }
    out.push(Finding {
        severity: if worst.0 > MIRROR_WARNING_M {
            Severity::Warning
        } else {
            Severity::Info
        },
        side: None,
        message: format!(
            "left vs right (palm frames, z mirrored): fingertips differ by up to {:.1} mm ({})",
            worst.0 * 1e3,
            worst.1
        ),
    });
}
