//! Reading a hand from URDF, one function per element (robot, link, collision, geometry,
//! joint, mimic, inertial), as openrr's `k` does; every error names the file and the element.

use super::model::*;
use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::formats::load_mesh;
use crate::object::urdf_object::{pose_from_urdf, resolve_mesh_path};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The file being read, for errors and relative mesh paths, and the meshes skipped so far.
struct UrdfFile<'a> {
    path: &'a Path,
    allow_missing_meshes: bool,
    skipped_meshes: Vec<(String, PathBuf)>,
}

impl UrdfFile<'_> {
    fn err(&self, message: String) -> Error {
        Error::Urdf {
            path: self.path.to_path_buf(),
            message,
        }
    }
}

impl HandModel {
    /// Reads a URDF file. Mesh collisions become convex hulls; a missing mesh is an error
    /// naming link and path unless `allow_missing_meshes`, which skips it.
    pub fn from_urdf_file(path: &Path, allow_missing_meshes: bool) -> Result<Self> {
        let text = crate::error::read_text_bounded(path, "the hand URDF", crate::error::MAX_TEXT_BYTES)?;
        Self::from_urdf_str(&text, path, allow_missing_meshes)
    }

    /// Parses URDF text; `path` names the file in errors and anchors relative mesh paths.
    pub fn from_urdf_str(text: &str, path: &Path, allow_missing_meshes: bool) -> Result<Self> {
        let mut file = UrdfFile {
            path,
            allow_missing_meshes,
            skipped_meshes: Vec::new(),
        };
        precheck_xml(&file, text)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| file.err(format!("not a valid URDF: {e}")))?;
        let links = robot
            .links
            .iter()
            .map(|l| link_from_urdf(&mut file, l))
            .collect::<Result<Vec<_>>>()?;
        let link_of: HashMap<&str, usize> = links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
        let joint_of: HashMap<&str, usize> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.as_str(), i))
            .collect();
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut has_parent = vec![false; links.len()];
        for j in &robot.joints {
            let joint = joint_from_urdf(&file, j, &link_of, &joint_of)?;
            if std::mem::replace(&mut has_parent[joint.child], true) {
                return Err(file.err(format!("link `{}` is the child of two joints", j.child.link)));
            }
            joints.push(joint);
        }
        let root = root_link(&file, &links, &has_parent)?;
        let joints = topological_order(joints, &links, root).map_err(|m| file.err(m))?;
        check_mimic_masters(&file, &joints)?;
        let mut parent_joint = vec![None; links.len()];
        for (i, j) in joints.iter().enumerate() {
            parent_joint[j.child] = Some(i);
        }
        let link_by_name = links.iter().enumerate().map(|(i, l)| (l.name.clone(), i)).collect();
        let joint_by_name = joints.iter().enumerate().map(|(i, j)| (j.name.clone(), i)).collect();
        Ok(HandModel {
            name: robot.name.clone(),
            urdf_path: path.to_path_buf(),
            links,
            joints,
            root,
            skipped_meshes: file.skipped_meshes,
            parent_joint,
            link_by_name,
            joint_by_name,
        })
    }
}

/// Reads the XML before the URDF parser does, so two mistakes are named by element and line
/// rather than by what they break later: an unexpanded xacro file (`${...}` or `$(...)` in a
/// value, a `<xacro:...>` element), which the parser reports as a bad number, and a `<link>` or
/// `<joint>` defined twice, which it reports as two root links. Malformed XML is left to the
/// parser's own message.
fn precheck_xml(file: &UrdfFile, text: &str) -> Result<()> {
    use quick_xml::events::Event;
    const RUN_XACRO: &str =
        "expand the xacro file first (`xacro hand.urdf.xacro > hand.urdf`) and give the expanded URDF";
    let (mut counted, mut lines) = (0usize, 1usize);
    let mut line_at = |pos: u64| {
        let end = (pos as usize).clamp(counted, text.len());
        lines += text.as_bytes()[counted..end].iter().filter(|&&b| b == b'\n').count();
        counted = end;
        lines
    };
    let is_xacro = |v: &str| v.contains("${") || v.contains("$(");
    let mut reader = quick_xml::Reader::from_str(text);
    let mut open: Vec<String> = Vec::new();
    let mut defined: HashMap<(String, String), usize> = HashMap::new();
    loop {
        let at = reader.buffer_position();
        let (e, empty) = match reader.read_event() {
            Ok(Event::Start(e)) => (e, false),
            Ok(Event::Empty(e)) => (e, true),
            Ok(Event::End(_)) => {
                open.pop();
                continue;
            }
            Ok(Event::Text(t)) => {
                let content = String::from_utf8_lossy(&t);
                if is_xacro(&content) {
                    let element = open.last().map_or("robot", String::as_str);
                    return Err(file.err(format!(
                        "line {}: the text of <{element}> holds an unexpanded xacro expression `{}`; {RUN_XACRO}",
                        line_at(at),
                        content.trim()
                    )));
                }
                continue;
            }
            Ok(Event::Eof) | Err(_) => return Ok(()),
            Ok(_) => continue,
        };
        let line = line_at(at);
        let element = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        if element.starts_with("xacro:") {
            return Err(file.err(format!("line {line}: <{element}> is a xacro macro; {RUN_XACRO}")));
        }
        let mut name = None;
        for attr in e.attributes().flatten() {
            let key = String::from_utf8_lossy(attr.key.as_ref()).into_owned();
            let value = String::from_utf8_lossy(&attr.value).into_owned();
            if is_xacro(&value) {
                return Err(file.err(format!(
                    "line {line}: <{element}> attribute `{key}=\"{value}\"` is an unexpanded xacro expression; {RUN_XACRO}"
                )));
            }
            if key == "name" {
                name = Some(value);
            }
        }
        if let (1, "link" | "joint", Some(name)) = (open.len(), element.as_str(), name) {
            if let Some(first) = defined.insert((element.clone(), name.clone()), line) {
                return Err(file.err(format!(
                    "line {line}: <{element} name=\"{name}\"> is defined twice (first on line {first}); give each {element} its own name, or remove one"
                )));
            }
        }
        if !empty {
            open.push(element);
        }
    }
}

/// One `<link>`: its colliders (skipped meshes left out) and its mass properties.
fn link_from_urdf(file: &mut UrdfFile, link: &urdf_rs::Link) -> Result<Link> {
    let mut colliders = Vec::new();
    for (k, c) in link.collision.iter().enumerate() {
        if let Some(collider) = collider_from_urdf(file, &link.name, k + 1, c)? {
            colliders.push(collider);
        }
    }
    Ok(Link {
        name: link.name.clone(),
        colliders,
        inertial: inertial_from_urdf(&link.inertial),
    })
}

/// The `k`-th `<collision>` of link `link`; `None` when its mesh is missing and skipped.
fn collider_from_urdf(
    file: &mut UrdfFile,
    link: &str,
    k: usize,
    c: &urdf_rs::Collision,
) -> Result<Option<LinkCollider>> {
    let origin = pose_from_urdf(&c.origin);
    if !origin.is_finite() {
        return Err(file.err(format!("link `{link}`, collision {k}: origin is not finite")));
    }
    let Some(geometry) = geometry_from_urdf(file, link, &c.geometry)? else {
        return Ok(None);
    };
    if let Err(what) = check_geometry_size(&geometry) {
        return Err(file.err(format!(
            "link `{link}`, collision {k}: {what}; sizes must be finite, positive and at most {MAX_LINK_SIZE_M} m"
        )));
    }
    let collider = LinkCollider::new(origin, geometry.clone()).ok_or_else(|| {
        file.err(format!(
            "link `{link}`, collision {k}: degenerate geometry {geometry:?}; give it a positive size"
        ))
    })?;
    Ok(Some(collider))
}

/// A `<geometry>`: primitives as they are, a mesh as its (scaled) vertices for a convex hull;
/// `None` for a missing mesh when the file allows skipping it.
fn geometry_from_urdf(file: &mut UrdfFile, link: &str, g: &urdf_rs::Geometry) -> Result<Option<Geometry>> {
    Ok(Some(match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box {
            half_extents: Vec3::new(size[0] as f32, size[1] as f32, size[2] as f32) * 0.5,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius as f32 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: *radius as f32,
            half_length: *length as f32 * 0.5,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: *radius as f32,
            half_length: *length as f32 * 0.5,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let resolved = resolve_mesh_path(file.path.parent().unwrap_or(Path::new(".")), filename);
            if !resolved.exists() {
                if file.allow_missing_meshes {
                    file.skipped_meshes.push((link.to_string(), resolved));
                    return Ok(None);
                }
                return Err(Error::MissingMesh {
                    urdf: file.path.to_path_buf(),
                    link: link.to_string(),
                    mesh: filename.clone(),
                    resolved,
                });
            }
            let s = scale
                .as_ref()
                .map(|s| Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32))
                .unwrap_or(Vec3::ONE);
            let mesh = load_mesh(&resolved).map_err(|e| file.err(format!("link `{link}`: collision mesh: {e}")))?;
            Geometry::Convex {
                vertices: mesh.vertices.iter().map(|v| *v * s).collect(),
            }
        }
    }))
}

/// One `<joint>`, its links and mimic master as indices (in file order).
fn joint_from_urdf(
    file: &UrdfFile,
    j: &urdf_rs::Joint,
    link_of: &HashMap<&str, usize>,
    joint_of: &HashMap<&str, usize>,
) -> Result<Joint> {
    let find = |name: &str, role: &str| {
        link_of.get(name).copied().ok_or_else(|| {
            file.err(format!(
                "joint `{}`: {role} link `{name}` is not defined; add a <link name=\"{name}\">",
                j.name
            ))
        })
    };
    let (parent, child) = (find(&j.parent.link, "parent")?, find(&j.child.link, "child")?);
    let kind = joint_kind(file, j)?;
    let axis = Vec3::new(j.axis.xyz[0] as f32, j.axis.xyz[1] as f32, j.axis.xyz[2] as f32);
    let axis = match axis.try_normalize() {
        Some(a) => a,
        None if kind == JointKind::Fixed => Vec3::X,
        None => return Err(file.err(format!("joint `{}`: axis {axis:?} has zero length", j.name))),
    };
    let (lower, upper) = (j.limit.lower as f32, j.limit.upper as f32);
    if matches!(kind, JointKind::Revolute | JointKind::Prismatic) {
        if !(lower.is_finite() && upper.is_finite()) {
            return Err(file.err(format!(
                "joint `{}`: <limit lower=\"{lower}\" upper=\"{upper}\"> must be finite; give the joint's real range, or make an unlimited joint type=\"continuous\"",
                j.name
            )));
        }
        if lower > upper {
            return Err(file.err(format!("joint `{}`: limit lower {lower} > upper {upper}", j.name)));
        }
    }
    let parent_from_joint = pose_from_urdf(&j.origin);
    if !parent_from_joint.is_finite() {
        return Err(file.err(format!("joint `{}`: origin is not finite", j.name)));
    }
    Ok(Joint {
        name: j.name.clone(),
        kind,
        parent,
        child,
        parent_from_joint,
        axis,
        lower,
        upper,
        effort: if j.limit.effort.is_finite() {
            j.limit.effort.max(0.0) as f32
        } else {
            0.0
        },
        mimic: j
            .mimic
            .as_ref()
            .map(|m| mimic_from_urdf(file, j, m, joint_of))
            .transpose()?,
    })
}

/// A joint's `type`; floating and planar joints are refused.
fn joint_kind(file: &UrdfFile, j: &urdf_rs::Joint) -> Result<JointKind> {
    match j.joint_type {
        urdf_rs::JointType::Revolute => Ok(JointKind::Revolute),
        urdf_rs::JointType::Continuous => Ok(JointKind::Continuous),
        urdf_rs::JointType::Prismatic => Ok(JointKind::Prismatic),
        urdf_rs::JointType::Fixed => Ok(JointKind::Fixed),
        ref other => Err(file.err(format!(
            "joint `{}` has type {other:?}; bimanus supports revolute, continuous, prismatic and fixed joints",
            j.name
        ))),
    }
}

/// Joint `j`'s `<mimic>`, its master as a file-order joint index.
fn mimic_from_urdf(
    file: &UrdfFile,
    j: &urdf_rs::Joint,
    m: &urdf_rs::Mimic,
    joint_of: &HashMap<&str, usize>,
) -> Result<Mimic> {
    let (multiplier, offset) = (m.multiplier.unwrap_or(1.0) as f32, m.offset.unwrap_or(0.0) as f32);
    if !(multiplier.abs() <= MAX_MIMIC_FACTOR && offset.abs() <= MAX_MIMIC_FACTOR) {
        return Err(file.err(format!(
            "joint `{}`: <mimic multiplier=\"{multiplier}\" offset=\"{offset}\"> must be finite, each within [-{MAX_MIMIC_FACTOR}, {MAX_MIMIC_FACTOR}]",
            j.name
        )));
    }
    let master = *joint_of
        .get(m.joint.as_str())
        .ok_or_else(|| file.err(format!("joint `{}` mimics `{}`, which is not defined", j.name, m.joint)))?;
    Ok(Mimic {
        master,
        multiplier,
        offset,
    })
}

/// The one link no joint has as its child.
fn root_link(file: &UrdfFile, links: &[Link], has_parent: &[bool]) -> Result<usize> {
    let roots: Vec<usize> = (0..links.len()).filter(|&i| !has_parent[i]).collect();
    match roots.as_slice() {
        [r] => Ok(*r),
        [] if links.is_empty() => Err(file
            .err("the URDF has no <link>; a hand needs a palm link with finger chains joined to it by joints".into())),
        [] => Err(file.err("no root link: the joints form a cycle".into())),
        many => Err(file.err(format!(
            "{} root links ({}); a hand must be one tree",
            many.len(),
            many.iter()
                .map(|&i| links[i].name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}

/// Mimic masters must be actuated: a chain of mimics would need ordering we don't keep.
fn check_mimic_masters(file: &UrdfFile, joints: &[Joint]) -> Result<()> {
    for j in joints {
        if let Some(m) = &j.mimic {
            if joints[m.master].name == j.name {
                return Err(file.err(format!(
                    "joint `{}` mimics itself; name the actuated joint it follows in <mimic joint=\"...\">, or remove the <mimic>",
                    j.name
                )));
            }
            if joints[m.master].mimic.is_some() {
                return Err(file.err(format!(
                    "joint `{}` mimics `{}`, which is itself a mimic",
                    j.name, joints[m.master].name
                )));
            }
        }
    }
    Ok(())
}

/// The link's mass properties, or `None` when the mass or inertia is missing, zero or not
/// finite (URDF writes a default `<inertial>` of mass 0 when it is left out).
fn inertial_from_urdf(inertial: &urdf_rs::Inertial) -> Option<Inertial> {
    let i = &inertial.inertia;
    let inertia_kg_m2 = [i.ixx, i.iyy, i.izz, i.ixy, i.ixz, i.iyz].map(|v| v as f32);
    let mass_kg = inertial.mass.value as f32;
    let link_from_inertial = pose_from_urdf(&inertial.origin);
    let finite = inertia_kg_m2.iter().all(|v| v.is_finite()) && link_from_inertial.is_finite();
    (mass_kg.is_finite() && mass_kg > 0.0 && finite).then_some(Inertial {
        mass_kg,
        link_from_inertial,
        inertia_kg_m2,
    })
}

/// Rejects NaN, infinite, zero, negative or huge primitive sizes and mesh extents.
fn check_geometry_size(geometry: &Geometry) -> Result<(), String> {
    let ok = |v: f32| v.is_finite() && v > 0.0 && v <= MAX_LINK_SIZE_M;
    match geometry {
        Geometry::Box { half_extents } if !half_extents.to_array().iter().all(|&h| ok(2.0 * h)) => {
            Err(format!("<box> size {:?}", *half_extents * 2.0))
        }
        Geometry::Sphere { radius } if !ok(*radius) => Err(format!("<sphere> radius {radius}")),
        Geometry::Cylinder { radius, half_length } | Geometry::Capsule { radius, half_length }
            if !(ok(*radius) && ok(2.0 * half_length)) =>
        {
            Err(format!("radius {radius}, length {}", 2.0 * half_length))
        }
        Geometry::Convex { vertices } => {
            let (lo, hi) = vertices
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(*v), hi.max(*v))
                });
            let extent = (hi - lo).max_element();
            if ok(extent) {
                Ok(())
            } else {
                Err(format!("scaled mesh extent {extent} m"))
            }
        }
        _ => Ok(()),
    }
}

/// Orders joints breadth-first from the root and remaps mimic masters to the new indices.
fn topological_order(joints: Vec<Joint>, links: &[Link], root: usize) -> Result<Vec<Joint>, String> {
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    for (i, j) in joints.iter().enumerate() {
        children[j.parent].push(i);
    }
    let mut order = Vec::with_capacity(joints.len());
    let mut queue = std::collections::VecDeque::from([root]);
    while let Some(l) = queue.pop_front() {
        for &j in &children[l] {
            order.push(j);
            queue.push_back(joints[j].child);
        }
    }
    if order.len() != joints.len() {
        return Err("some joints are not reachable from the root link (a cycle?)".into());
    }
    let mut new_index = vec![0; joints.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    let mut sorted: Vec<Joint> = order.iter().map(|&i| joints[i].clone()).collect();
    for j in &mut sorted {
        if let Some(m) = &mut j.mimic {
            m.master = new_index[m.master];
        }
    }
    Ok(sorted)
}

/// How hands are loaded.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HandParams {
    /// Go on with a link's primitive collisions when a mesh it references is missing.
    pub allow_missing_meshes: bool,
    /// Which hand surface points shape complementarity and matched contacts use.
    pub surface_points: HandSurfacePoints,
    /// `pads`: their spacing (m).
    pub pad_spacing_m: f32,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            allow_missing_meshes: false,
            surface_points: HandSurfacePoints::AllSurfaces,
            pad_spacing_m: 0.01,
        }
    }
}

impl HandParams {
    /// Checks `pad_spacing_m`; the message names the key.
    pub fn validate(&self) -> crate::params::ParamResult {
        crate::params::in_range(
            "hands.pad_spacing_m",
            self.pad_spacing_m,
            crate::hand::profile::MIN_SPACING_M as f64,
            crate::hand::profile::MAX_SPACING_M as f64,
        )
    }
}

/// The hand surface points a run uses.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum HandSurfacePoints {
    /// Every contact link's collision surface at the profile's `surface_points.spacing`, back
    /// faces included.
    #[default]
    AllSurfaces,
    /// Only the pads, at `pad_spacing_m`: on a finger link the surface that faces the way the
    /// finger closes, elsewhere the surface that faces along the approach (the published code's
    /// sparse virtual contact points).
    Pads,
}
