//! Deriving a hand profile from the URDFs alone, by forward kinematics: palm link, fingers,
//! closing signs, palm frame and C-shape configurations. Pure: no file I/O (see `profile::write`).
//!
//! Frames: everything is computed in the palm link's frame at the neutral pose (every joint at
//! 0, clamped to its limits, mimic joints resolved). The palm frame is x = approach (out of the
//! palm), y = finger axis (wrist to fingertips), z = x cross y, as `Hand::palm_link_from_palm`.
//!
//! This file holds the derived types and `derive_side`, one hand's derivation. The parts:
//! `tree` walks the kinematic tree (palm link, finger chains, tips, contact links), `fingers`
//! assigns fingers and closing signs and picks the thumb, `palm` places the palm frame and
//! measures the hand, `c_shapes` builds the C-shape configurations and the whole profile.

mod c_shapes;
mod fingers;
mod palm;
mod tree;

pub use c_shapes::{derive_profile, joints_at, oppose_thumb, tips_in_palm_frame, to_palm_frame, CLOSING_FRACTIONS};
pub use fingers::tip_velocity;
pub use tree::{farthest_collider_point, find_palm_link, neutral_joints, palm_link_from_links, tip_position};

use super::model::HandModel;
use crate::error::{Error, Result};
use crate::math::Vec3;
use fingers::{assign_fingers, hand_wide_tokens, hold_other_joints, name_from_links, pick_thumb};
use palm::{approach_from_closing, hand_extents, palm_face_centre, palm_face_normal};
use std::collections::BTreeMap;
use tree::{branch_tip, branches, contact_links};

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
    /// Both sides come from one URDF on purpose (`hand init --allow-same-urdf`): the profile
    /// says so, and `hand check` accepts it.
    pub allow_same_urdf: bool,
}

fn derive_err(model: &HandModel, message: String) -> Error {
    Error::Urdf {
        path: model.urdf_path.clone(),
        message: format!("cannot derive a profile: {message}"),
    }
}

fn unit(v: Vec3) -> Vec3 {
    v.try_normalize().unwrap_or(Vec3::ZERO)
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
    let everywhere = hand_wide_tokens(&model);
    let names: Vec<Option<String>> = found
        .iter()
        .map(|(b, _)| name_from_links(&model, b, &everywhere))
        .collect();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::HandPair;
    use std::path::Path;
    use std::time::Duration;

    fn rh8d() -> DerivedProfile {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
        let model = |f: &str| HandModel::from_urdf_file(&dir.join(f), false).unwrap();
        derive_profile("rh8d", model("rh8d_right.urdf"), model("rh8d_left.urdf")).unwrap()
    }

    #[test]
    fn derived_rh8d_palm_frame_is_within_1_cm_and_10_deg_of_the_hand_written_one() {
        let derived = rh8d();
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
        let written = HandPair::load(&dir, &dir.join("profile.toml"), false).unwrap();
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
            let text = crate::hand::profile::write::profile_toml(p, "r.urdf", "l.urdf");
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
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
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

    /// A generated hand of about `n` links: a palm with two-link fingers side by side
    /// (`wide`), or a palm with two chains of `n / 2` links each.
    pub(crate) fn generated_urdf(n: usize, wide: bool) -> String {
        let mut out = String::from(
            "<robot name=\"big\">\n<link name=\"palm\"><collision><geometry><box size=\"0.1 0.1 0.02\"/></geometry></collision></link>\n",
        );
        let mut link = |name: &str, parent: &str, xyz: String| {
            out.push_str(&format!(
                "<link name=\"{name}\"><collision><origin xyz=\"0 0.01 0\"/><geometry><box size=\"0.005 0.02 0.005\"/></geometry></collision></link>\n\
                 <joint name=\"{name}_joint\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{name}\"/><origin xyz=\"{xyz}\"/>\
                 <axis xyz=\"1 0 0\"/><limit lower=\"0\" upper=\"1.5\" effort=\"1\" velocity=\"1\"/></joint>\n"
            ))
        };
        let half = (n - 1) / 2;
        if wide {
            for i in 0..half {
                let x = (i as f32 / half as f32 - 0.5) * 0.1;
                link(&format!("f{i}_a"), "palm", format!("{x} 0.05 0.01"));
                link(&format!("f{i}_b"), &format!("f{i}_a"), "0 0.02 0".into());
            }
        } else {
            for k in 0..2 {
                for i in 0..half {
                    let (parent, xyz) = if i == 0 {
                        ("palm".to_string(), format!("{} 0.05 0.01", 0.03 * k as f32 - 0.015))
                    } else {
                        (format!("c{k}_{}", i - 1), format!("{} 0.001 0", 0.02 * k as f32))
                    };
                    link(&format!("c{k}_{i}"), &parent, xyz);
                }
            }
        }
        out.push_str("</robot>\n");
        out
    }

    /// Issue 26 item 9: deriving took time cubic in the link count (a palm with two
    /// 500-link chains: 44 s), so a 5,000-link pair did not finish for hours. Both shapes must
    /// derive well within the bound; the work runs on a thread so the old code fails here
    /// rather than hanging the suite.
    #[test]
    fn five_thousand_link_hands_derive_within_a_bound() {
        for wide in [true, false] {
            let (tx, rx) = std::sync::mpsc::channel();
            std::thread::spawn(move || {
                let text = generated_urdf(5000, wide);
                let model = |f: &str| HandModel::from_urdf_str(&text, Path::new(f), false).unwrap();
                let p = derive_profile("big", model("r.urdf"), model("l.urdf")).unwrap();
                let in_fingers: usize = p.right.fingers.iter().map(|f| f.joints.len()).sum();
                let _ = tx.send((p.right.fingers.len(), in_fingers + p.right.fixed_joints.len()));
            });
            let (fingers, placed) = rx
                .recv_timeout(Duration::from_secs(30))
                .unwrap_or_else(|e| panic!("wide {wide}: no profile from 5,000 links within 30 s ({e})"));
            assert_eq!(fingers, if wide { 2499 } else { 2 }, "wide {wide}: fingers");
            assert_eq!(placed, 4998, "wide {wide}: every joint is a finger's or held");
        }
    }
}
