//! The `profile.toml` schema and its loader: each side's URDF, palm frame, fingers and contact
//! links, the C-shape configurations with their per-joint preshape tables, and the checks that
//! name the key at fault.

use super::surface::{check_surface_budget, group_surface_points, sample_hand_surface};
use super::{CShapeConfig, Finger, Hand, HandPair, Side};
use crate::error::{Error, Result};
use crate::hand::model::{HandModel, JointKind};
use crate::math::{rotation_from_axes, Pose, Vec3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Valid range of `surface_points.spacing` (m).
pub const MIN_SPACING_M: f32 = 1e-4;
pub const MAX_SPACING_M: f32 = 0.05;
/// Largest coordinate of `palm_origin` (m): the palm frame lies on the palm link.
pub const MAX_PALM_ORIGIN_M: f32 = 1.0;
/// Largest magnitude of a `fixed_joints` value (rad or m) before it is clamped to the limits.
pub const MAX_FIXED_JOINT_VALUE: f32 = 100.0;

/// A C-shape entry as written: `preshape` is a number or a table of per-joint values.
#[derive(Deserialize)]
struct CShapeFile {
    preshape: PreshapeFile,
    #[serde(flatten)]
    rest: toml::Table,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum PreshapeFile {
    Uniform(f32),
    PerJoint(BTreeMap<String, PreshapeEntry>),
}

/// An entry of a per-joint preshape table: `joint = value` for that joint name in either
/// hand, or `right = { joint = value }` / `left = { ... }` for one hand.
#[derive(Deserialize)]
#[serde(untagged)]
enum PreshapeEntry {
    Value(f32),
    Side(BTreeMap<String, f32>),
}

/// Per-joint preshape values of one configuration: right only, left only, either hand.
type SideTables = [BTreeMap<String, f32>; 3];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProfileFile {
    name: String,
    #[serde(default)]
    allow_same_urdf: bool,
    right: SideFile,
    left: SideFile,
    c_shapes: Vec<CShapeFile>,
    surface_points: SurfacePointsFile,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SurfacePointsFile {
    spacing: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SideFile {
    urdf: PathBuf,
    palm_link: String,
    palm_origin: [f32; 3],
    approach_axis: [f32; 3],
    finger_axis: [f32; 3],
    #[serde(default)]
    fixed_joints: BTreeMap<String, f32>,
    #[serde(default)]
    contact_links: Vec<String>,
    fingers: Vec<FingerFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FingerFile {
    name: String,
    joints: Vec<String>,
    closing_sign: Option<Vec<f32>>,
}

impl HandPair {
    /// Reads `profile` and the URDFs it names, resolved in `hands_dir`.
    pub fn load(hands_dir: &Path, profile: &Path, allow_missing_meshes: bool) -> Result<Self> {
        let text = crate::error::read_text_bounded(profile, "the hand profile", crate::error::MAX_TEXT_BYTES)?;
        let file: ProfileFile = toml::from_str(&text).map_err(|e| Error::Profile {
            path: profile.to_path_buf(),
            message: e.to_string(),
        })?;
        let err = |message: String| Error::Profile {
            path: profile.to_path_buf(),
            message,
        };
        if file.c_shapes.is_empty() {
            return Err(err("`c_shapes` must list at least one configuration".into()));
        }
        let (c_shapes, per_joint) = c_shape_configs(file.c_shapes).map_err(err)?;
        let spacing = file.surface_points.spacing;
        if !(spacing.is_finite() && (MIN_SPACING_M..=MAX_SPACING_M).contains(&spacing)) {
            return Err(err(format!(
                "`surface_points.spacing` must be in [{MIN_SPACING_M}, {MAX_SPACING_M}] m, got {spacing}"
            )));
        }
        let mut hands = Vec::new();
        for (k, (side, side_file)) in [(Side::Right, &file.right), (Side::Left, &file.left)]
            .into_iter()
            .enumerate()
        {
            let mut hand = build_hand(
                side,
                side_file,
                hands_dir,
                file.surface_points.spacing,
                allow_missing_meshes,
            )
            .map_err(|e| prefix(e, profile, side.as_str()))?;
            hand.preshape_overrides = Vec::new();
            for (i, tables) in per_joint.iter().enumerate() {
                let mut row: Vec<(usize, f32)> = tables[2]
                    .iter()
                    .filter_map(|(name, v)| hand.model.joint_index(name).map(|j| (j, *v)))
                    .collect();
                for (name, v) in &tables[k] {
                    let j = hand.model.joint_index(name).ok_or_else(|| {
                        err(format!(
                            "c_shapes[{i}].preshape: joint `{name}` is not in the {} hand's URDF {}; name one of its joints, or use `default`",
                            side.as_str(),
                            hand.model.urdf_path.display()
                        ))
                    })?;
                    row.push((j, *v));
                }
                hand.preshape_overrides.push(row);
            }
            hands.push(hand);
        }
        let (left, right) = (hands.pop().expect("two hands"), hands.pop().expect("two hands"));
        for (i, tables) in per_joint.iter().enumerate() {
            if let Some(name) = tables[2]
                .keys()
                .find(|n| right.model.joint_index(n).is_none() && left.model.joint_index(n).is_none())
            {
                return Err(err(format!(
                    "c_shapes[{i}].preshape: joint `{name}` is in neither URDF; name a joint of either hand, or use `default`"
                )));
            }
        }
        let same_urdf = same_file(&right.model.urdf_path, &left.model.urdf_path);
        Ok(HandPair {
            name: file.name,
            profile_path: profile.to_path_buf(),
            right,
            left,
            c_shapes,
            same_urdf,
            allow_same_urdf: file.allow_same_urdf,
        })
    }
}

/// Whether `a` and `b` are one file (by canonical path) or two files with the same bytes: a
/// left hand is a mirror of the right, so one URDF for both is a mistake unless asked for.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) if x == y => true,
        _ => {
            // Bounded, and refusing FIFOs and devices, like every other text input.
            let read = |p: &Path| crate::error::read_text_bounded(p, "a hand URDF", crate::error::MAX_TEXT_BYTES);
            matches!((read(a), read(b)), (Ok(x), Ok(y)) if x == y)
        }
    }
}

/// The C-shape configurations and, per configuration, its per-joint preshape tables per side
/// (without `default`, which becomes the configuration's `preshape`).
fn c_shape_configs(entries: Vec<CShapeFile>) -> std::result::Result<(Vec<CShapeConfig>, Vec<SideTables>), String> {
    let mut configs = Vec::new();
    let mut tables = Vec::new();
    for (i, entry) in entries.into_iter().enumerate() {
        let (uniform, table) = match entry.preshape {
            PreshapeFile::Uniform(v) => (v, SideTables::default()),
            PreshapeFile::PerJoint(t) => preshape_tables(t).map_err(|e| format!("c_shapes[{i}].preshape: {e}"))?,
        };
        let mut rest = entry.rest;
        rest.insert("preshape".into(), toml::Value::Float(uniform as f64));
        let c: CShapeConfig = toml::Value::Table(rest)
            .try_into()
            .map_err(|e: toml::de::Error| format!("c_shapes[{i}]: {}", e.message()))?;
        c.validate().map_err(|m| format!("c_shapes[{i}]: {m}"))?;
        configs.push(c);
        tables.push(table);
    }
    Ok((configs, tables))
}

/// Splits a per-joint preshape table into `default` and the per-side tables.
fn preshape_tables(t: BTreeMap<String, PreshapeEntry>) -> std::result::Result<(f32, SideTables), String> {
    let mut default = 0.0;
    let mut out = SideTables::default();
    for (key, entry) in t {
        match (key.as_str(), entry) {
            ("default", PreshapeEntry::Value(v)) => default = v,
            (side @ ("right" | "left"), PreshapeEntry::Side(m)) => out[(side == "left") as usize].extend(m),
            (_, PreshapeEntry::Value(v)) => {
                out[2].insert(key, v);
            }
            (_, PreshapeEntry::Side(_)) => {
                return Err(format!(
                    "`{key}` is a table; only `right` and `left` may hold tables of joint = value"
                ))
            }
        }
    }
    let bad = std::iter::once(("default", &default))
        .chain(out.iter().flat_map(|m| m.iter().map(|(k, v)| (k.as_str(), v))))
        .find(|(_, v)| !v.is_finite());
    if let Some((name, v)) = bad {
        return Err(format!("`{name}` = {v} is not a finite number"));
    }
    Ok((default, out))
}

fn prefix(e: Error, profile: &Path, side: &str) -> Error {
    match e {
        Error::Profile { message, .. } => Error::Profile {
            path: profile.to_path_buf(),
            message: format!("[{side}] {message}"),
        },
        other => other,
    }
}

/// An error about the profile's side section; [`prefix`] adds the file and the side.
fn profile_err(message: String) -> Error {
    Error::Profile {
        path: PathBuf::new(),
        message,
    }
}

/// The index of the link `name`, which the profile's `key` names.
fn link_named(model: &HandModel, name: &str, key: &str) -> Result<usize> {
    model.link_index(name).ok_or_else(|| {
        profile_err(format!(
            "`{key}`: link `{name}` is not in {}",
            model.urdf_path.display()
        ))
    })
}

/// The index of the joint `name`, which the profile's `key` names.
fn joint_named(model: &HandModel, name: &str, key: &str) -> Result<usize> {
    model.joint_index(name).ok_or_else(|| {
        profile_err(format!(
            "`{key}`: joint `{name}` is not in {}",
            model.urdf_path.display()
        ))
    })
}

fn build_hand(side: Side, f: &SideFile, dir: &Path, spacing: f32, allow_missing: bool) -> Result<Hand> {
    // A URDF that cannot be read is the profile's `urdf` key at fault: the error names both.
    let model = HandModel::from_urdf_file(&dir.join(&f.urdf), allow_missing).map_err(|e| match e {
        Error::Io { .. } | Error::Input { .. } => profile_err(format!("`urdf` = `{}`: {e}", f.urdf.display())),
        other => other,
    })?;
    let palm_link = link_named(&model, &f.palm_link, "palm_link")?;
    let palm_link_from_palm = palm_link_from_palm(f)?;
    let fixed_joints = fixed_joints(&model, f)?;
    let fingers = f
        .fingers
        .iter()
        .map(|fi| finger(&model, fi))
        .collect::<Result<Vec<_>>>()?;
    check_fingers_apart(&model, &fingers, &fixed_joints)?;
    let contact_links = if f.contact_links.is_empty() {
        (0..model.links.len())
            .filter(|&l| !model.links[l].colliders.is_empty())
            .collect()
    } else {
        f.contact_links
            .iter()
            .map(|n| link_named(&model, n, "contact_links"))
            .collect::<Result<Vec<_>>>()?
    };
    if let Some(name) = first_repeat(f.contact_links.iter()) {
        return Err(profile_err(format!(
            "`contact_links` lists link `{name}` twice; list each link once"
        )));
    }
    let finger_of_link = finger_of_links(&model, &fingers);
    check_surface_budget(&model, &contact_links, spacing).map_err(profile_err)?;
    let warnings = mimic_limit_warnings(&model);
    let mut surface_points = sample_hand_surface(&model, &contact_links, spacing);
    let surface_point_groups = group_surface_points(&mut surface_points);
    Ok(Hand {
        side,
        model,
        palm_link,
        palm_link_from_palm,
        fixed_joints,
        fingers,
        contact_links,
        finger_of_link,
        surface_point_groups,
        surface_points,
        preshape_overrides: Vec::new(),
        warnings,
    })
}

/// The palm frame in the palm link's frame, from `palm_origin`, `approach_axis` and
/// `finger_axis` (finite, in range, non-zero and perpendicular).
fn palm_link_from_palm(f: &SideFile) -> Result<Pose> {
    let origin = Vec3::from(f.palm_origin);
    if !(origin.is_finite() && origin.abs().max_element() <= MAX_PALM_ORIGIN_M) {
        return Err(profile_err(format!(
            "`palm_origin` {:?} must be finite with every coordinate in [-{MAX_PALM_ORIGIN_M}, {MAX_PALM_ORIGIN_M}] m",
            f.palm_origin
        )));
    }
    for (key, axis) in [("approach_axis", f.approach_axis), ("finger_axis", f.finger_axis)] {
        if !Vec3::from(axis).is_finite() {
            return Err(profile_err(format!("`{key}` {axis:?} must be finite")));
        }
    }
    let approach = Vec3::from(f.approach_axis)
        .try_normalize()
        .ok_or_else(|| profile_err("`approach_axis` has zero length".into()))?;
    let finger = Vec3::from(f.finger_axis)
        .try_normalize()
        .ok_or_else(|| profile_err("`finger_axis` has zero length".into()))?;
    if approach.dot(finger).abs() > 1e-3 {
        return Err(profile_err(
            "`approach_axis` and `finger_axis` must be perpendicular".into(),
        ));
    }
    Ok(Pose::from_parts(
        origin,
        rotation_from_axes(approach, finger, approach.cross(finger)),
    ))
}

/// The `fixed_joints` table as (joint index, value clamped to the joint's limits).
fn fixed_joints(model: &HandModel, f: &SideFile) -> Result<Vec<(usize, f32)>> {
    let mut fixed = Vec::new();
    for (name, value) in &f.fixed_joints {
        let j = joint_named(model, name, "fixed_joints")?;
        if !(value.is_finite() && value.abs() <= MAX_FIXED_JOINT_VALUE) {
            return Err(profile_err(format!(
                "`fixed_joints.{name}` must be in [-{MAX_FIXED_JOINT_VALUE}, {MAX_FIXED_JOINT_VALUE}] (rad or m), got {value}"
            )));
        }
        fixed.push((j, model.joints[j].clamp(*value)));
    }
    Ok(fixed)
}

/// The first item that comes twice in `items`.
fn first_repeat<'a>(items: impl Iterator<Item = &'a String>) -> Option<&'a String> {
    let mut seen = std::collections::HashSet::new();
    items.into_iter().find(|n| !seen.insert(*n))
}

/// Fingers that contradict each other or `fixed_joints`: two fingers with one name, a joint
/// in two fingers (or twice in one), a joint both held fixed and listed in a finger. Each
/// would make a finger or a held value silently win over the other.
fn check_fingers_apart(model: &HandModel, fingers: &[Finger], fixed: &[(usize, f32)]) -> Result<()> {
    if let Some(name) = first_repeat(fingers.iter().map(|f| &f.name)) {
        return Err(profile_err(format!(
            "two fingers are named `{name}`; give each `[[fingers]]` entry its own name"
        )));
    }
    let mut owner: Vec<Option<&str>> = vec![None; model.joints.len()];
    for f in fingers {
        for &j in &f.joints {
            if let Some(other) = owner[j].replace(&f.name) {
                let joint = &model.joints[j].name;
                return Err(profile_err(if other == f.name {
                    format!("finger `{other}` lists joint `{joint}` twice; list it once")
                } else {
                    format!(
                        "joint `{joint}` is in fingers `{other}` and `{}`; a joint belongs to one finger",
                        f.name
                    )
                }));
            }
        }
    }
    if let Some((j, finger)) = fixed.iter().find_map(|&(j, _)| owner[j].map(|f| (j, f))) {
        return Err(profile_err(format!(
            "joint `{}` is both held in `fixed_joints` and a joint of finger `{finger}`; remove it from one of them",
            model.joints[j].name
        )));
    }
    Ok(())
}

/// One finger of the profile: its actuated joints and one closing sign (1 or -1) per joint.
fn finger(model: &HandModel, fi: &FingerFile) -> Result<Finger> {
    let joints = fi
        .joints
        .iter()
        .map(|n| joint_named(model, n, &format!("fingers.{}.joints", fi.name)))
        .collect::<Result<Vec<_>>>()?;
    if let Some(&j) = joints.iter().find(|&&j| !model.joints[j].is_actuated()) {
        return Err(profile_err(format!(
            "finger `{}`: joint `{}` is fixed or a mimic; list actuated joints only",
            fi.name, model.joints[j].name
        )));
    }
    let closing_sign = fi.closing_sign.clone().unwrap_or_else(|| vec![1.0; joints.len()]);
    if closing_sign.len() != joints.len() {
        return Err(profile_err(format!(
            "finger `{}`: closing_sign needs one value per joint",
            fi.name
        )));
    }
    if let Some((k, s)) = closing_sign.iter().enumerate().find(|(_, s)| **s != 1.0 && **s != -1.0) {
        return Err(profile_err(format!(
            "finger `{}`: closing_sign[{k}] = {s} is not a sign; write 1 (increasing closes) or -1 (decreasing closes); \
             for a joint that should move less than the others, give it its own value in a C-shape's `preshape` table",
            fi.name
        )));
    }
    Ok(Finger {
        name: fi.name.clone(),
        joints,
        closing_sign,
    })
}

/// One warning per mimic joint whose coupling, over its master's range, leaves its own
/// limits: the value is clamped there, so the coupling no longer holds.
pub fn mimic_limit_warnings(model: &HandModel) -> Vec<String> {
    let mut out = Vec::new();
    for j in &model.joints {
        let (Some(m), true) = (j.mimic, matches!(j.kind, JointKind::Revolute | JointKind::Prismatic)) else {
            continue;
        };
        let master = &model.joints[m.master];
        for q in [master.lower, master.upper] {
            let v = m.multiplier * q + m.offset;
            if v > j.upper + 1e-4 || v < j.lower - 1e-4 {
                out.push(format!(
                    "mimic joint `{}` = {} * `{}` + {} reaches {v:.4} at `{}` = {q:.4}, beyond its limits [{:.4}, {:.4}]; it is clamped there",
                    j.name, m.multiplier, master.name, m.offset, master.name, j.lower, j.upper
                ));
            }
        }
    }
    out
}

/// A link belongs to the finger whose joint (or a mimic of it) lies on its path to the root.
fn finger_of_links(model: &HandModel, fingers: &[Finger]) -> Vec<Option<usize>> {
    let mut finger_of_joint = vec![None; model.joints.len()];
    for (f, finger) in fingers.iter().enumerate() {
        for &j in &finger.joints {
            finger_of_joint[j].get_or_insert(f);
        }
    }
    let mut out = vec![None; model.links.len()];
    for (i, j) in model.joints.iter().enumerate() {
        let own = [Some(i), j.mimic.map(|m| m.master)]
            .into_iter()
            .flatten()
            .filter_map(|k| finger_of_joint[k])
            .min();
        out[j.child] = own.or(out[j.parent]);
    }
    out
}

#[cfg(test)]
mod key_tests {
    use super::*;

    fn rh8d_with(edit: impl Fn(String) -> String, case: &str) -> Result<HandPair> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d");
        let text = edit(std::fs::read_to_string(dir.join("profile.toml")).unwrap());
        let path = std::env::temp_dir().join(format!("bimanus-profile-{}-{case}.toml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let out = HandPair::load(&dir, &path, false);
        let _ = std::fs::remove_file(&path);
        out
    }

    #[test]
    fn closing_sign_with_a_magnitude_is_rejected() {
        // Issue 13 item 4: `closing_sign = [0.5]` used to scale the joint silently.
        let err = rh8d_with(
            |t| t.replacen("closing_sign = [1.0]  ", "closing_sign = [0.5]  ", 1),
            "sign",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("closing_sign[0] = 0.5 is not a sign") && err.contains("index"),
            "{err}"
        );
    }

    #[test]
    fn per_joint_preshape_sets_the_thumb_apart() {
        let pair = rh8d_with(
            |t| {
                t.replacen(
                    "preshape = 0.4 ",
                    "preshape = { default = 0.4, right = { r_thumb_adduction_joint = 0.7 }, l_thumb_adduction_joint = 0.6 } ",
                    1,
                )
            },
            "table",
        )
        .unwrap();
        let (r, l) = (&pair.right.model, &pair.left.model);
        let qr = pair.preshape_joints(Side::Right, 0);
        let ql = pair.preshape_joints(Side::Left, 0);
        assert!((qr[r.joint_index("r_thumb_adduction_joint").unwrap()] - 0.7).abs() < 1e-6);
        assert!((ql[l.joint_index("l_thumb_adduction_joint").unwrap()] - 0.6).abs() < 1e-6);
        assert!((qr[r.joint_index("r_index_proximal_joint").unwrap()] - 0.4).abs() < 1e-6);
        assert_eq!(pair.c_shapes[0].preshape, 0.4);
    }

    #[test]
    fn preshape_joint_in_neither_hand_is_named() {
        let err = rh8d_with(
            |t| t.replacen("preshape = 0.4 ", "preshape = { default = 0.4, r_thumb = 0.7 } ", 1),
            "unknown",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("c_shapes[0].preshape") && err.contains("`r_thumb`"),
            "{err}"
        );
    }

    #[test]
    fn mimic_past_its_limit_is_a_warning() {
        // Issue 13 item 8: a mimic joint driven past its URDF limit was clamped silently.
        let pair = rh8d_with(|t| t, "mimic").unwrap();
        assert!(
            pair.right
                .warnings
                .iter()
                .any(|w| w.contains("r_thumb_medial_joint") && w.contains("clamped")),
            "{:?}",
            pair.right.warnings
        );
    }
}
