//! Hand profiles: the few facts about a hand pair that its URDFs do not say (palm frame,
//! fingers and their closing direction, C-shape configurations), read from `profile.toml`.

use super::kinematics::{base_from_links, resolve_mimic};
use super::model::HandModel;
use crate::error::{Error, Result};
use crate::math::{rotation_from_axes, Pose, Vec3};
use crate::object::mesh::TriMesh;
use crate::object::prepare::sample_surface;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Valid range of `surface_points.spacing` (m).
pub const MIN_SPACING_M: f32 = 1e-4;
pub const MAX_SPACING_M: f32 = 0.05;
/// Largest coordinate of `palm_origin` (m): the palm frame lies on the palm link.
pub const MAX_PALM_ORIGIN_M: f32 = 1.0;
/// Largest magnitude of a `fixed_joints` value (rad or m) before it is clamped to the limits.
pub const MAX_FIXED_JOINT_VALUE: f32 = 100.0;
/// Most surface points one hand's contact links may imply (area / spacing^2).
pub const MAX_HAND_SURFACE_POINTS: u64 = 500_000;

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Right,
    Left,
}

impl Side {
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];

    /// The name written to the tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }

    /// The one-letter tag used in grasp ids.
    pub fn letter(self) -> char {
        match self {
            Side::Right => 'R',
            Side::Left => 'L',
        }
    }
}

/// One C-shape configuration: a cylindrical shell about the hand's width axis and the finger
/// preshape it stands for (see [`crate::grasp::c_shape`] for the geometry and frames).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CShapeConfig {
    pub inner_radius: f32,
    pub outer_radius: f32,
    /// Extent along the C's axis (m).
    pub width: f32,
    /// Angle φ of the forward slot: `|y| < inner cos φ` from `z = inner sin φ` (rad).
    #[serde(default)]
    pub phi_rad: f32,
    /// Distance from the palm origin to the sampled surface point along the approach (m); the
    /// C's axis sits `inner_radius` in front of the palm origin. The published code's 0.04.
    #[serde(default = "CShapeConfig::default_palm_offset_m")]
    pub palm_offset_m: f32,
    /// Angular gap of the `sector` model only, centred on the approach direction (degrees).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opening_deg: Option<f32>,
    /// Value given to every finger joint (times its closing sign, clamped), rad. In the
    /// profile `preshape` may also be a table `{ default = v, joint = v, ... }`: see
    /// [`HandPair::preshape_joints`].
    pub preshape: f32,
}

impl CShapeConfig {
    /// The published code's palm-to-surface-point distance (`inner_radius - 0.04` centre offset).
    pub const PUBLISHED_PALM_OFFSET_M: f32 = 0.04;

    fn default_palm_offset_m() -> f32 {
        Self::PUBLISHED_PALM_OFFSET_M
    }

    /// A configuration of the published geometry with the published palm offset.
    pub fn published(inner_radius: f32, outer_radius: f32, width: f32, phi_rad: f32, preshape: f32) -> Self {
        Self {
            inner_radius,
            outer_radius,
            width,
            phi_rad,
            palm_offset_m: Self::PUBLISHED_PALM_OFFSET_M,
            opening_deg: None,
            preshape,
        }
    }

    /// Checks the ranges; the message names the field.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let c = self;
        if !(c.inner_radius.is_finite()
            && c.inner_radius > 0.0
            && c.outer_radius.is_finite()
            && c.outer_radius > c.inner_radius)
        {
            return Err(format!(
                "need 0 < inner_radius < outer_radius (finite), got {} and {}",
                c.inner_radius, c.outer_radius
            ));
        }
        if !(c.width.is_finite() && c.width > 0.0) {
            return Err(format!("`width` must be positive, got {}", c.width));
        }
        if !(c.phi_rad.is_finite() && (0.0..std::f32::consts::FRAC_PI_2).contains(&c.phi_rad)) {
            return Err(format!("`phi_rad` must lie in [0, pi/2), got {}", c.phi_rad));
        }
        if !(c.palm_offset_m.is_finite() && c.palm_offset_m >= 0.0) {
            return Err(format!(
                "`palm_offset_m` must be zero or positive, got {}",
                c.palm_offset_m
            ));
        }
        if let Some(o) = c.opening_deg {
            if !(0.0..360.0).contains(&o) {
                return Err(format!("`opening_deg` must lie in [0, 360), got {o}"));
            }
        }
        if !c.preshape.is_finite() {
            return Err(format!("`preshape` must be finite, got {}", c.preshape));
        }
        Ok(())
    }
}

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

/// A finger: actuated joints that close it, with the sign of closing per joint (+1 or -1).
#[derive(Clone, Debug)]
pub struct Finger {
    pub name: String,
    pub joints: Vec<usize>,
    pub closing_sign: Vec<f32>,
}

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

/// One hand, ready for grasping: model, palm frame, fingers, contact links, surface points.
#[derive(Clone, Debug)]
pub struct Hand {
    pub side: Side,
    pub model: HandModel,
    pub palm_link: usize,
    /// The palm frame (x: approach, y: fingers, z: x cross y) in the palm link's frame.
    pub palm_link_from_palm: Pose,
    pub fixed_joints: Vec<(usize, f32)>,
    pub fingers: Vec<Finger>,
    pub contact_links: Vec<usize>,
    /// For each link, the finger it belongs to (by the joints above it), if any.
    pub finger_of_link: Vec<Option<usize>>,
    pub surface_points: Vec<HandSurfacePoint>,
    /// Runs of `surface_points` that share a link and a link-frame cell, with a bounding sphere
    /// in the link frame, so a patch far from the object is skipped with one query.
    pub surface_point_groups: Vec<SurfacePointGroup>,
    /// Per C-shape configuration, the joints whose preshape value the profile sets apart from
    /// the configuration's `preshape` (joint index, value before the closing sign).
    pub preshape_overrides: Vec<Vec<(usize, f32)>>,
    /// Findings worth a warning that do not stop a run (mimic joints clamped at their limits).
    pub warnings: Vec<String>,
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
fn group_surface_points(points: &mut [HandSurfacePoint]) -> Vec<SurfacePointGroup> {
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

/// The left and right hands with their shared C-shape configurations.
#[derive(Clone, Debug)]
pub struct HandPair {
    pub name: String,
    pub profile_path: PathBuf,
    pub right: Hand,
    pub left: Hand,
    pub c_shapes: Vec<CShapeConfig>,
}

impl HandPair {
    /// Joint values of `side` at C-shape configuration `config`'s preshape, with the
    /// profile's per-joint preshape values where it gives them.
    pub fn preshape_joints(&self, side: Side, config: usize) -> Vec<f32> {
        let hand = self.hand(side);
        hand.preshape_joints_with(self.c_shapes[config].preshape, &hand.preshape_overrides[config])
    }

    /// The hand of `side`.
    pub fn hand(&self, side: Side) -> &Hand {
        match side {
            Side::Right => &self.right,
            Side::Left => &self.left,
        }
    }

    /// Reads `profile` and the URDFs it names, resolved in `hands_dir`.
    pub fn load(hands_dir: &Path, profile: &Path, allow_missing_meshes: bool) -> Result<Self> {
        let text = std::fs::read_to_string(profile).map_err(|e| Error::io(profile, e))?;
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
        Ok(HandPair {
            name: file.name,
            profile_path: profile.to_path_buf(),
            right,
            left,
            c_shapes,
        })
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
    let model = HandModel::from_urdf_file(&dir.join(&f.urdf), allow_missing)?;
    let palm_link = link_named(&model, &f.palm_link, "palm_link")?;
    let palm_link_from_palm = palm_link_from_palm(f)?;
    let fixed_joints = fixed_joints(&model, f)?;
    let fingers = f
        .fingers
        .iter()
        .map(|fi| finger(&model, fi))
        .collect::<Result<Vec<_>>>()?;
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
        let (Some(m), true) = (
            j.mimic,
            matches!(
                j.kind,
                super::model::JointKind::Revolute | super::model::JointKind::Prismatic
            ),
        ) else {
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
    let mut out = vec![None; model.links.len()];
    for j in &model.joints {
        let own = fingers.iter().position(|f| {
            let idx = model.joint_index(&j.name).unwrap_or(usize::MAX);
            f.joints.contains(&idx) || j.mimic.is_some_and(|m| f.joints.contains(&m.master))
        });
        out[j.child] = own.or(out[j.parent]);
    }
    out
}

/// Triangulates a collider in its link frame.
pub fn collider_trimesh(c: &super::model::LinkCollider) -> TriMesh {
    use super::model::Geometry;
    use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder};
    let (vertices, triangles) = match &c.geometry {
        Geometry::Box { half_extents } => Cuboid::new(*half_extents).to_trimesh(),
        Geometry::Sphere { radius } => Ball::new(*radius).to_trimesh(12, 8),
        Geometry::Cylinder { radius, half_length } => Cylinder::new(*half_length, *radius).to_trimesh(16),
        Geometry::Capsule { radius, half_length } => Capsule::new_z(*half_length, *radius).to_trimesh(12, 6),
        Geometry::Convex { .. } => match c.shape.as_convex_polyhedron() {
            Some(p) => p.to_trimesh(),
            None => (Vec::new(), Vec::new()),
        },
    };
    TriMesh {
        vertices: vertices.into_iter().map(|v| c.link_from_shape * v).collect(),
        triangles,
    }
}

/// Refuses a hand whose contact links' surface at `spacing` implies more than
/// [`MAX_HAND_SURFACE_POINTS`], naming the largest link, before sampling allocates anything.
fn check_surface_budget(model: &HandModel, contact_links: &[usize], spacing: f32) -> Result<(), String> {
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
fn sample_hand_surface(model: &HandModel, contact_links: &[usize], spacing: f32) -> Vec<HandSurfacePoint> {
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

impl Hand {
    /// The largest radius of a surface-point group (m; 0 without surface points).
    pub fn max_surface_group_radius(&self) -> f32 {
        self.surface_point_groups.iter().map(|g| g.radius).fold(0.0, f32::max)
    }

    /// Joint values (one per joint) for the preshape value `preshape`: fixed joints at their
    /// values, finger joints at `sign * preshape` clamped, everything else at 0 clamped.
    pub fn preshape_joints(&self, preshape: f32) -> Vec<f32> {
        self.preshape_joints_with(preshape, &[])
    }

    /// As [`Hand::preshape_joints`], with the finger joints of `overrides` (joint, value) at
    /// `sign * value` instead.
    pub fn preshape_joints_with(&self, preshape: f32, overrides: &[(usize, f32)]) -> Vec<f32> {
        let mut q: Vec<f32> = self.model.joints.iter().map(|j| j.clamp(0.0)).collect();
        for &(j, v) in &self.fixed_joints {
            q[j] = v;
        }
        for f in &self.fingers {
            for (&j, &s) in f.joints.iter().zip(&f.closing_sign) {
                let v = overrides.iter().find(|o| o.0 == j).map_or(preshape, |o| o.1);
                q[j] = self.model.joints[j].clamp(s * v);
            }
        }
        resolve_mimic(&self.model, &mut q);
        q
    }

    /// Every link's world pose for the palm frame at `world_from_palm` and joint values `q`
    /// (mimic joints resolved). `scratch` avoids an allocation per call.
    pub fn world_from_links(&self, world_from_palm: &Pose, q: &[f32], out: &mut Vec<Pose>) {
        base_from_links(&self.model, q, out);
        let base_from_palm = out[self.palm_link] * self.palm_link_from_palm;
        let world_from_base = *world_from_palm * base_from_palm.inverse();
        for p in out.iter_mut() {
            *p = world_from_base * *p;
        }
    }

    /// The meshes this hand's URDF names but that were missing, as JSON for the manifest.
    pub fn skipped_meshes_json(&self) -> Vec<serde_json::Value> {
        self.model
            .skipped_meshes
            .iter()
            .map(|(link, path)| serde_json::json!({"link": link, "path": path.display().to_string()}))
            .collect()
    }

    /// Names of the actuated joints, in model order: the column order of `joint_values`.
    pub fn actuated_joint_names(&self) -> Vec<String> {
        self.model
            .joints
            .iter()
            .filter(|j| j.is_actuated())
            .map(|j| j.name.clone())
            .collect()
    }

    /// A full joint vector from actuated joints' values by name (a grasps row's
    /// `joint_values_rad` with the manifest's `joint_order`): unnamed joints at 0 clamped,
    /// mimic joints resolved. Names this hand lacks are skipped.
    pub fn joints_from_actuated(&self, names: &[String], values: &[f64]) -> Vec<f32> {
        let mut q: Vec<f32> = self.model.joints.iter().map(|j| j.clamp(0.0)).collect();
        for (name, v) in names.iter().zip(values) {
            if let Some(j) = self.model.joint_index(name) {
                q[j] = *v as f32;
            }
        }
        resolve_mimic(&self.model, &mut q);
        q
    }

    /// The actuated joints' values out of a full joint vector.
    pub fn actuated_values(&self, q: &[f32]) -> Vec<f32> {
        self.model
            .joints
            .iter()
            .zip(q)
            .filter(|(j, _)| j.is_actuated())
            .map(|(_, v)| *v)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{rh8d, rh8d_dir};

    #[test]
    fn bundled_rh8d_palm_frame_sits_on_the_palm_link() {
        let pair = rh8d();
        let hand = &pair.right;
        let q = hand.preshape_joints(0.0);
        let mut poses = Vec::new();
        let world_from_palm = Pose::from_translation(Vec3::new(1.0, 2.0, 3.0));
        hand.world_from_links(&world_from_palm, &q, &mut poses);
        let palm = poses[hand.palm_link] * hand.palm_link_from_palm;
        assert!((palm.translation - world_from_palm.translation).length() < 1e-5);
        assert!((palm.rotation * Vec3::X - Vec3::X).length() < 1e-5);
    }

    #[test]
    fn closing_moves_fingertips_toward_the_approach_side() {
        let pair = rh8d();
        for hand in [&pair.right, &pair.left] {
            let tip = hand
                .model
                .link_index(&format!(
                    "{}_index_fingertip",
                    if hand.side == Side::Right { "r" } else { "l" }
                ))
                .unwrap();
            let mut open = Vec::new();
            let mut closed = Vec::new();
            hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.0), &mut open);
            hand.world_from_links(&Pose::IDENTITY, &hand.preshape_joints(0.5), &mut closed);
            // Palm frame x is the approach axis, y the finger axis: closing moves the tip
            // forward (+x) and back toward the wrist (-y).
            let (o, c) = (open[tip].translation, closed[tip].translation);
            assert!(
                c.x > o.x + 0.01 && c.y < o.y - 0.01,
                "{:?} side: open {:?} closed {:?}",
                hand.side,
                open[tip].translation,
                closed[tip].translation
            );
        }
    }

    #[test]
    fn surface_point_groups_partition_the_points_into_small_patches() {
        let pair = rh8d();
        for hand in [&pair.right, &pair.left] {
            let groups = &hand.surface_point_groups;
            assert!(groups.len() > hand.contact_links.len(), "{} groups", groups.len());
            let mut next = 0;
            for g in groups {
                assert_eq!(g.start, next, "{:?}: groups must tile the points in order", hand.side);
                assert!(g.end > g.start);
                next = g.end;
                assert!(g.radius <= SURFACE_GROUP_CELL_M * 3f32.sqrt() + 1e-6, "{g:?}");
                for sp in &hand.surface_points[g.start..g.end] {
                    assert_eq!(sp.link, g.link);
                    assert!(
                        sp.position_link_frame.distance(g.centre_link_frame) <= g.radius + 1e-6,
                        "{g:?}"
                    );
                }
            }
            assert_eq!(next, hand.surface_points.len());
        }
    }

    #[test]
    fn surface_points_have_outward_normals() {
        let pair = rh8d();
        let hand = &pair.right;
        assert!(hand.surface_points.len() > 200, "{}", hand.surface_points.len());
        for sp in &hand.surface_points {
            let c = hand.model.links[sp.link]
                .colliders
                .iter()
                .min_by(|a, b| {
                    a.shape
                        .distance_to_point(&a.link_from_shape, sp.position_link_frame, false)
                        .total_cmp(
                            &b.shape
                                .distance_to_point(&b.link_from_shape, sp.position_link_frame, false),
                        )
                })
                .unwrap();
            let outside = sp.position_link_frame + sp.normal_link_frame * 1e-3;
            let inside = sp.position_link_frame - sp.normal_link_frame * 1e-3;
            assert!(!c.shape.contains_point(&c.link_from_shape, outside), "point {:?}", sp);
            assert!(c.shape.contains_point(&c.link_from_shape, inside), "point {:?}", sp);
        }
    }

    /// The bundled profile's `spacing = ...` line.
    fn bundled_spacing_line() -> String {
        let text = std::fs::read_to_string(rh8d_dir().join("profile.toml")).unwrap();
        let line = text.lines().find(|l| l.trim_start().starts_with("spacing"));
        line.unwrap().to_string()
    }

    /// The bundled profile with `from` replaced by `to`, loaded from a temp copy.
    fn load_edited(tag: &str, from: &str, to: &str) -> Result<HandPair> {
        let dir = rh8d_dir();
        let text = std::fs::read_to_string(dir.join("profile.toml")).unwrap();
        assert!(text.contains(from), "{tag}: profile lacks `{from}`");
        let tmp = std::env::temp_dir().join(format!("bimanus-profile-{tag}-{}.toml", std::process::id()));
        std::fs::write(&tmp, text.replacen(from, to, 1)).unwrap();
        HandPair::load(&dir, &tmp, false)
    }

    /// Issue 12: a NaN or infinite `palm_origin` gave 8 grasps and 0 pairs without a word; a NaN
    /// in `fixed_joints` looped forever; `spacing = inf` made every shape complementarity 0.
    #[test]
    fn nan_palm_origin_fixed_joint_and_infinite_spacing_are_errors_naming_the_key() {
        let cases = [
            (
                "palm_origin = [0.0, 0.045, 0.0]",
                "palm_origin = [nan, 0.045, 0.0]",
                "palm_origin",
            ),
            (
                "palm_origin = [0.0, 0.045, 0.0]",
                "palm_origin = [inf, 0.045, 0.0]",
                "palm_origin",
            ),
            (
                "r_wrist_rotation_joint = 0.0",
                "r_wrist_rotation_joint = nan",
                "fixed_joints.r_wrist_rotation_joint",
            ),
            (
                "approach_axis = [-1.0, 0.0, 0.0]",
                "approach_axis = [-1.0, nan, 0.0]",
                "approach_axis",
            ),
        ];
        for (from, to, key) in cases {
            let err = load_edited("nan", from, to)
                .err()
                .unwrap_or_else(|| panic!("`{to}` accepted"))
                .to_string();
            assert!(err.contains(key), "{to}: {err}");
        }
        let spacing_line = bundled_spacing_line();
        for bad in ["inf", "nan", "1e-9", "-0.01"] {
            let err = load_edited("spacing", &spacing_line, &format!("spacing = {bad}"))
                .err()
                .unwrap_or_else(|| panic!("spacing {bad} accepted"))
                .to_string();
            assert!(
                err.contains("surface_points.spacing") && err.contains('['),
                "{bad}: {err}"
            );
        }
    }

    /// Issue 12: a tiny spacing (or a huge hand link) aborted on allocation while sampling the
    /// hand surface; the estimate refuses it first, naming the largest link.
    #[test]
    fn hand_surface_beyond_the_point_budget_is_refused_naming_the_largest_link() {
        let spacing_line = bundled_spacing_line();
        let err = load_edited("budget", &spacing_line, "spacing = 0.0001")
            .unwrap_err()
            .to_string();
        assert!(err.contains("largest is link `r_") && err.contains("500000"), "{err}");
    }
}

#[cfg(test)]
mod key_tests {
    use super::*;

    fn rh8d_with(edit: impl Fn(String) -> String, case: &str) -> Result<HandPair> {
        let dir = crate::test_support::rh8d_dir();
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
