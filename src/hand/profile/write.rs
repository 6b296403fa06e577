//! Writing a derived profile as a commented `profile.toml`: each value's comment says how it
//! was derived. The text is built here; `write_profile` is the only file I/O.

use crate::error::{Error, Result};
use crate::hand::derive::{DerivedProfile, DerivedSide, CLOSING_FRACTIONS};
use crate::math::Vec3;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

fn round4(v: f32) -> f32 {
    let r = (v * 1e4).round() / 1e4;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// Writes `key = value  # comment`.
fn kv(out: &mut String, key: &str, value: impl std::fmt::Display, comment: &str) {
    let _ = writeln!(out, "{key} = {value}  # {comment}");
}

fn vec_text(v: Vec3) -> String {
    format!("[{}, {}, {}]", round4(v.x), round4(v.y), round4(v.z))
}

/// `value` as an inline TOML value written by the toml serializer: strings quoted and escaped
/// (quotes, backslashes, newlines), keys quoted where TOML needs it, so any name a URDF or the
/// user gives reads back as it was.
fn toml_value(value: &impl Serialize) -> String {
    let mut out = String::new();
    value
        .serialize(toml::ser::ValueSerializer::new(&mut out))
        .expect("strings, numbers and tables of them always serialize");
    out
}

/// An inline table of `entries` in their order (`{ "j1" = 0.5, j2 = 0.0 }`).
fn inline_table(entries: Vec<(String, f32)>) -> String {
    struct Ordered(Vec<(String, f32)>);
    impl Serialize for Ordered {
        fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
            s.collect_map(self.0.iter().map(|(k, v)| (k, v)))
        }
    }
    toml_value(&Ordered(entries))
}

/// Text for a `#` comment: control characters (a newline would end the comment) escaped.
fn comment(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// The two axes as written (4 decimals), the finger axis made perpendicular to the rounded
/// approach axis again so the loader's perpendicularity check holds.
fn written_axes(side: &DerivedSide) -> (Vec3, Vec3) {
    let r = |v: Vec3| Vec3::new(round4(v.x), round4(v.y), round4(v.z));
    let a = r(side.approach_axis);
    let f = side.finger_axis - a * side.finger_axis.dot(a) / a.length_squared();
    (a, r(f.normalize()))
}

fn side_text(out: &mut String, key: &str, side: &DerivedSide, urdf: &str) {
    let m = &side.model;
    let (a, f) = written_axes(side);
    let _ = writeln!(out, "[{key}]");
    let _ = writeln!(out, "urdf = {}  # resolved relative to --hands", toml_value(&urdf));
    kv(
        out,
        "palm_link",
        toml_value(&m.links[side.palm_link].name),
        "common ancestor of the finger chains (the link with the most chains below it)",
    );
    kv(
        out,
        "palm_origin",
        vec_text(side.palm_origin),
        "m, palm link frame: centre of the palm colliders' face on the approach side",
    );
    kv(
        out,
        "approach_axis",
        vec_text(a),
        "mean closing motion of the non-thumb fingertips at neutral, perpendicular to finger_axis",
    );
    kv(
        out,
        "finger_axis",
        vec_text(f),
        "mean knuckle-to-tip direction of the non-thumb fingers at neutral",
    );
    for h in &side.fixed_joints {
        let _ = writeln!(out, "# fixed: {} ({:.4})", comment(&h.why), h.value);
    }
    let fixed = side
        .fixed_joints
        .iter()
        .map(|h| (m.joints[h.joint].name.clone(), round4(h.value)))
        .collect();
    let _ = writeln!(out, "fixed_joints = {}", inline_table(fixed));
    let _ = writeln!(
        out,
        "# the palm link and the links below it that have collision geometry"
    );
    let _ = writeln!(
        out,
        "contact_links = {}",
        toml_value(&side.contact_links.iter().map(|&l| &m.links[l].name).collect::<Vec<_>>())
    );
    for finger in &side.fingers {
        let _ = writeln!(out, "\n[[{key}.fingers]]");
        let how = if finger.is_thumb {
            "the chain whose tip opposes the others"
        } else if finger.named_from_links {
            "named from its links' shared name part"
        } else {
            "no shared name part in its links: numbered"
        };
        let _ = writeln!(out, "name = {}  # {how}", toml_value(&finger.name));
        let _ = writeln!(
            out,
            "joints = {}  # actuated, non-mimic joints of the chain, base to tip",
            toml_value(&finger.joints.iter().map(|&j| &m.joints[j].name).collect::<Vec<_>>())
        );
        let signs: Vec<String> = finger.closing_sign.iter().map(|s| format!("{s:.1}")).collect();
        let toward = if finger.is_thumb {
            "toward the space in front of the palm"
        } else {
            "along approach_axis"
        };
        let _ = writeln!(
            out,
            "closing_sign = [{}]  # sign of the tip's motion {toward} as the joint increases, at neutral",
            signs.join(", ")
        );
    }
    out.push('\n');
}

/// The commented profile text for `p`, naming the URDF files `right_urdf` and `left_urdf`.
pub fn profile_toml(p: &DerivedProfile, right_urdf: &str, left_urdf: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Hand profile derived by `bimanus hand init` from {} and {}.",
        comment(right_urdf),
        comment(left_urdf)
    );
    let _ = writeln!(
        out,
        "# Every value comes from the URDFs by forward kinematics; `bimanus hand check` validates it and"
    );
    let _ = writeln!(
        out,
        "# `bimanus hand preview` draws it. Neutral pose: every joint at 0, clamped to its limits."
    );
    let _ = writeln!(
        out,
        "# Hand size: width {:.3} m across the knuckles, fingers {:.3} m knuckle to tip, finger links up to {:.3} m thick.",
        p.right.hand_width, p.right.finger_length, p.right.finger_thickness
    );
    match p.mirror_mismatch_m {
        Some(d) => {
            let _ = writeln!(
                out,
                "# Left vs right: derived independently; fingertips mirror (palm z -> -z) within {:.1} mm at every C-shape.",
                d * 1e3
            );
        }
        None => {
            let _ = writeln!(
                out,
                "# Left vs right: derived independently; the finger counts differ, so they are not mirrors."
            );
        }
    }
    let _ = writeln!(
        out,
        "# Suggested for the schedule: pair_hands.d_min_m = {:.2}  (one hand width: two palms closer than that overlap)\n",
        p.suggested_d_min_m
    );
    let _ = writeln!(out, "name = {}\n", toml_value(&p.name));
    if p.allow_same_urdf {
        let _ = writeln!(
            out,
            "# both sides read the same URDF, as `hand init --allow-same-urdf` asked\nallow_same_urdf = true\n"
        );
    }
    side_text(&mut out, "right", &p.right, right_urdf);
    side_text(&mut out, "left", &p.left, left_urdf);
    c_shapes_text(&mut out, p);
    let _ = writeln!(out, "[surface_points]");
    let _ = writeln!(
        out,
        "spacing = 0.005  # m, spacing of the hand surface points on the contact links"
    );
    out
}

fn c_shapes_text(out: &mut String, p: &DerivedProfile) {
    let _ = writeln!(
        out,
        "# C-shape configurations, most closed first. Finger joints go {:?} of the way to",
        CLOSING_FRACTIONS
    );
    let _ = writeln!(
        out,
        "# their closing limits (preshape = fraction x the median closing range); the thumb's joints are set per"
    );
    let _ = writeln!(
        out,
        "# joint by a grid search that puts its tip opposite the fingertips. inner_radius = half the thumb-to-"
    );
    let _ = writeln!(out, "# fingertip gap (palm x-y plane, mean of both hands), at most 0.6 x the finger length, each at least 5 mm wider");
    let _ = writeln!(
        out,
        "# than the one before; outer = inner + finger thickness; width = the fingers' width across the knuckles."
    );
    for c in &p.c_shapes {
        let _ = writeln!(out, "\n[[c_shapes]]");
        let _ = writeln!(
            out,
            "inner_radius = {}  # m, from the gap {:.4} (right) / {:.4} (left) m at this preshape",
            round4(c.inner_radius),
            c.gap_m[0],
            c.gap_m[1]
        );
        kv(
            out,
            "outer_radius",
            round4(c.outer_radius),
            "m, inner + finger thickness",
        );
        kv(
            out,
            "width",
            round4(c.width),
            "m, the fingers' width across the knuckles",
        );
        let side_table = |m: &std::collections::BTreeMap<String, f32>| {
            inline_table(m.iter().map(|(k, v)| (k.clone(), round4(*v))).collect())
        };
        if c.per_joint.iter().all(|m| m.is_empty()) {
            let _ = writeln!(
                out,
                "preshape = {}  # rad, closing fraction {}",
                round4(c.preshape_default),
                c.closing_fraction
            );
        } else {
            let _ = writeln!(
                out,
                "# rad: `default` for the fingers (closing fraction {}), the thumb's joints from the opposition search",
                c.closing_fraction
            );
            let _ = writeln!(
                out,
                "preshape = {{ default = {}, right = {}, left = {} }}",
                round4(c.preshape_default),
                side_table(&c.per_joint[0]),
                side_table(&c.per_joint[1])
            );
        }
    }
    out.push('\n');
}

/// Refuses to write `path` when it is one of `inputs` (the URDFs or profile the output is made
/// from, compared by canonical path, so `./a.urdf`, a symlink and an absolute path all match),
/// or, unless `force`, when anything already exists there.
pub fn refuse_overwrite(path: &Path, inputs: &[&Path], force: bool) -> Result<()> {
    let refuse = |message: String| {
        Err(Error::Output {
            path: path.to_path_buf(),
            message,
        })
    };
    let target = path.canonicalize().ok();
    if let Some(input) = inputs
        .iter()
        .find(|i| target.is_some() && i.canonicalize().ok() == target)
    {
        return refuse(format!(
            "is an input ({}); writing there would destroy it (--force does not allow this); give -o another file",
            input.display()
        ));
    }
    if !force && std::fs::symlink_metadata(path).is_ok() {
        return refuse("already exists; give --force to overwrite it, or -o another file".into());
    }
    Ok(())
}

/// Writes the profile text to `path`.
pub fn write_profile(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// The right and left URDFs of `dir`: the two `.urdf` files whose names say `right` and
/// `left` (or `_r`/`_l`, `r_`/`l_`).
pub fn find_urdf_pair(dir: &Path) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut urdfs: Vec<std::path::PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("urdf")))
        .collect();
    urdfs.sort();
    let named = |word: &str| {
        let letter = &word[..1];
        let hits: Vec<&std::path::PathBuf> = urdfs
            .iter()
            .filter(|p| {
                let stem = p
                    .file_stem()
                    .map(|s| s.to_string_lossy().to_ascii_lowercase())
                    .unwrap_or_default();
                stem.contains(word) || stem.ends_with(&format!("_{letter}")) || stem.starts_with(&format!("{letter}_"))
            })
            .collect();
        (hits.len() == 1).then(|| hits[0].clone())
    };
    match (named("right"), named("left")) {
        (Some(r), Some(l)) if r != l => Ok((r, l)),
        _ => Err(Error::Urdf {
            path: dir.to_path_buf(),
            message: format!(
                "found {} .urdf file(s) but not one clearly right and one clearly left (by `right`/`left` in the name); name them with --right and --left",
                urdfs.len()
            ),
        }),
    }
}
