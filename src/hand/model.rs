//! A hand read from URDF: links with parry collision shapes, joints with limits and mimic
//! couplings, ordered so forward kinematics is one pass.

use crate::error::{Error, Result};
use crate::math::{Pose, Quat, Vec3};
use crate::object::load::{load_mesh, pose_from_urdf, resolve_mesh_path};
use parry3d::shape::SharedShape;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// How a joint moves its child link.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

/// A joint whose value follows another's: `q = multiplier * q_master + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mimic {
    pub master: usize,
    pub multiplier: f32,
    pub offset: f32,
}

/// One URDF joint, with its parent and child as link indices.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: usize,
    pub child: usize,
    pub parent_from_joint: Pose,
    /// Unit axis in the joint frame.
    pub axis: Vec3,
    pub lower: f32,
    pub upper: f32,
    /// The URDF `<limit effort>`: the most torque (N m) or force (N) the joint's motor gives;
    /// 0 when the URDF leaves it out.
    pub effort: f32,
    pub mimic: Option<Mimic>,
}

impl Joint {
    /// True for joints a controller sets directly (moving and not a mimic).
    pub fn is_actuated(&self) -> bool {
        self.kind != JointKind::Fixed && self.mimic.is_none()
    }

    /// `q` clamped to the limits (continuous joints are unbounded).
    pub fn clamp(&self, q: f32) -> f32 {
        match self.kind {
            JointKind::Continuous | JointKind::Fixed => q,
            _ => q.clamp(self.lower, self.upper),
        }
    }

    /// The child's motion relative to the joint frame at value `q`.
    pub fn motion(&self, q: f32) -> Pose {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => Pose::from_rotation(Quat::from_axis_angle(self.axis, q)),
            JointKind::Prismatic => Pose::from_translation(self.axis * q),
            JointKind::Fixed => Pose::IDENTITY,
        }
    }
}

/// A collision primitive as the URDF states it; kept beside the parry shape for export.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    Box {
        half_extents: Vec3,
    },
    Sphere {
        radius: f32,
    },
    /// Along the shape frame's z, as URDF defines cylinders and capsules.
    Cylinder {
        radius: f32,
        half_length: f32,
    },
    Capsule {
        radius: f32,
        half_length: f32,
    },
    /// A mesh collision, used as its convex hull; vertices in the shape frame.
    Convex {
        vertices: Vec<Vec3>,
    },
}

/// One collision shape of a link, placed in the link frame.
#[derive(Clone)]
pub struct LinkCollider {
    pub link_from_shape: Pose,
    pub geometry: Geometry,
    pub shape: SharedShape,
    /// Bounding sphere in the link frame: centre and radius, for radius queries.
    pub bounding_centre_link_frame: Vec3,
    pub bounding_radius: f32,
}

impl std::fmt::Debug for LinkCollider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkCollider")
            .field("geometry", &self.geometry)
            .field("link_from_shape", &self.link_from_shape)
            .finish()
    }
}

impl LinkCollider {
    /// Builds the parry shape for `geometry`; `None` for a degenerate shape.
    pub fn new(link_from_urdf_shape: Pose, geometry: Geometry) -> Option<Self> {
        // parry's cylinders and capsules run along y; URDF's along z.
        let y_to_z = Pose::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2));
        let (shape, link_from_shape) = match &geometry {
            Geometry::Box { half_extents } => (
                SharedShape::cuboid(half_extents.x, half_extents.y, half_extents.z),
                link_from_urdf_shape,
            ),
            Geometry::Sphere { radius } => (SharedShape::ball(*radius), link_from_urdf_shape),
            Geometry::Cylinder { radius, half_length } => (
                SharedShape::cylinder(*half_length, *radius),
                link_from_urdf_shape * y_to_z,
            ),
            Geometry::Capsule { radius, half_length } => {
                (SharedShape::capsule_z(*half_length, *radius), link_from_urdf_shape)
            }
            Geometry::Convex { vertices } => (SharedShape::convex_hull(vertices)?, link_from_urdf_shape),
        };
        let sphere = shape.compute_local_bounding_sphere();
        Some(Self {
            bounding_centre_link_frame: link_from_shape * sphere.center,
            bounding_radius: sphere.radius,
            link_from_shape,
            geometry,
            shape,
        })
    }
}

/// A link's mass properties from its URDF `<inertial>`, in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    pub mass_kg: f32,
    /// Pose of the inertial frame (centre of mass, principal-axis guess) in the link frame.
    pub link_from_inertial: Pose,
    /// Inertia tensor in the inertial frame: ixx, iyy, izz, ixy, ixz, iyz (kg m^2).
    pub inertia_kg_m2: [f32; 6],
}

/// One link and its collision shapes.
#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub colliders: Vec<LinkCollider>,
    /// `None` when the URDF gives no `<inertial>` or a non-positive mass.
    pub inertial: Option<Inertial>,
}

/// A hand (or any tree robot) from URDF.
#[derive(Clone, Debug)]
pub struct HandModel {
    pub name: String,
    pub urdf_path: PathBuf,
    pub links: Vec<Link>,
    /// In topological order: a joint's parent link is placed before the joint is reached.
    pub joints: Vec<Joint>,
    pub root: usize,
    /// Meshes that were missing and skipped (link, path), when the schedule allows it.
    pub skipped_meshes: Vec<(String, PathBuf)>,
}

impl HandModel {
    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Reads a URDF file. Mesh collisions become convex hulls; a missing mesh is an error
    /// naming link and path unless `allow_missing_meshes`, which skips it.
    pub fn from_urdf_file(path: &Path, allow_missing_meshes: bool) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_urdf_str(&text, path, allow_missing_meshes)
    }

    /// Parses URDF text; `path` names the file in errors and anchors relative mesh paths.
    pub fn from_urdf_str(text: &str, path: &Path, allow_missing_meshes: bool) -> Result<Self> {
        let urdf_err = |message: String| Error::Urdf {
            path: path.to_path_buf(),
            message,
        };
        let robot = urdf_rs::read_from_string(text).map_err(|e| urdf_err(format!("not a valid URDF: {e}")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut skipped_meshes = Vec::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for link in &robot.links {
            let mut colliders = Vec::new();
            for (k, c) in link.collision.iter().enumerate() {
                let origin = pose_from_urdf(&c.origin);
                if !origin.is_finite() {
                    return Err(urdf_err(format!(
                        "link `{}`, collision {}: origin is not finite",
                        link.name,
                        k + 1
                    )));
                }
                let geometry = match &c.geometry {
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
                        let resolved = resolve_mesh_path(dir, filename);
                        if !resolved.exists() {
                            if allow_missing_meshes {
                                skipped_meshes.push((link.name.clone(), resolved));
                                continue;
                            }
                            return Err(Error::MissingMesh {
                                urdf: path.to_path_buf(),
                                link: link.name.clone(),
                                mesh: filename.clone(),
                                resolved,
                            });
                        }
                        let s = scale
                            .as_ref()
                            .map(|s| Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32))
                            .unwrap_or(Vec3::ONE);
                        let mesh = load_mesh(&resolved)
                            .map_err(|e| urdf_err(format!("link `{}`: collision mesh: {e}", link.name)))?;
                        Geometry::Convex {
                            vertices: mesh.vertices.iter().map(|v| *v * s).collect(),
                        }
                    }
                };
                if let Err(what) = check_geometry_size(&geometry) {
                    return Err(urdf_err(format!(
                        "link `{}`, collision {}: {what}; sizes must be finite, positive and at most {MAX_LINK_SIZE_M} m",
                        link.name,
                        k + 1
                    )));
                }
                let collider = LinkCollider::new(origin, geometry.clone()).ok_or_else(|| {
                    urdf_err(format!(
                        "link `{}`, collision {}: degenerate geometry {geometry:?}; give it a positive size",
                        link.name,
                        k + 1
                    ))
                })?;
                colliders.push(collider);
            }
            links.push(Link {
                name: link.name.clone(),
                colliders,
                inertial: inertial_from_urdf(&link.inertial),
            });
        }
        let link_of: HashMap<&str, usize> = links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
        let joint_index: HashMap<&str, usize> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (j.name.as_str(), i))
            .collect();
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut has_parent = vec![false; links.len()];
        for j in &robot.joints {
            let find = |name: &str, role: &str| {
                link_of.get(name).copied().ok_or_else(|| {
                    urdf_err(format!(
                        "joint `{}`: {role} link `{name}` is not defined; add a <link name=\"{name}\">",
                        j.name
                    ))
                })
            };
            let (parent, child) = (find(&j.parent.link, "parent")?, find(&j.child.link, "child")?);
            if has_parent[child] {
                return Err(urdf_err(format!("link `{}` is the child of two joints", j.child.link)));
            }
            has_parent[child] = true;
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                ref other => {
                    return Err(urdf_err(format!(
                    "joint `{}` has type {other:?}; bimanus supports revolute, continuous, prismatic and fixed joints",
                    j.name
                )))
                }
            };
            let axis = Vec3::new(j.axis.xyz[0] as f32, j.axis.xyz[1] as f32, j.axis.xyz[2] as f32);
            let axis = match axis.try_normalize() {
                Some(a) => a,
                None if kind == JointKind::Fixed => Vec3::X,
                None => return Err(urdf_err(format!("joint `{}`: axis {axis:?} has zero length", j.name))),
            };
            let (lower, upper) = (j.limit.lower as f32, j.limit.upper as f32);
            if matches!(kind, JointKind::Revolute | JointKind::Prismatic) && !(lower <= upper) {
                return Err(urdf_err(format!(
                    "joint `{}`: limit lower {lower} > upper {upper}",
                    j.name
                )));
            }
            let mimic = match &j.mimic {
                None => None,
                Some(m) => {
                    let (multiplier, offset) = (m.multiplier.unwrap_or(1.0) as f32, m.offset.unwrap_or(0.0) as f32);
                    if !(multiplier.abs() <= MAX_MIMIC_FACTOR && offset.abs() <= MAX_MIMIC_FACTOR) {
                        return Err(urdf_err(format!(
                            "joint `{}`: <mimic multiplier=\"{multiplier}\" offset=\"{offset}\"> must be finite, each within [-{MAX_MIMIC_FACTOR}, {MAX_MIMIC_FACTOR}]",
                            j.name
                        )));
                    }
                    Some(Mimic {
                        master: *joint_index.get(m.joint.as_str()).ok_or_else(|| {
                            urdf_err(format!("joint `{}` mimics `{}`, which is not defined", j.name, m.joint))
                        })?,
                        multiplier,
                        offset,
                    })
                }
            };
            let parent_from_joint = pose_from_urdf(&j.origin);
            if !parent_from_joint.is_finite() {
                return Err(urdf_err(format!("joint `{}`: origin is not finite", j.name)));
            }
            joints.push(Joint {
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
                mimic,
            });
        }
        let roots: Vec<usize> = (0..links.len()).filter(|&i| !has_parent[i]).collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => return Err(urdf_err("no root link: the joints form a cycle".into())),
            many => {
                return Err(urdf_err(format!(
                    "{} root links ({}); a hand must be one tree",
                    many.len(),
                    many.iter()
                        .map(|&i| links[i].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )))
            }
        };
        let joints = topological_order(joints, &links, root).map_err(urdf_err)?;
        // Mimic masters must be actuated: a chain of mimics would need ordering we don't keep.
        for j in &joints {
            if let Some(m) = &j.mimic {
                if joints[m.master].mimic.is_some() {
                    return Err(urdf_err(format!(
                        "joint `{}` mimics `{}`, which is itself a mimic",
                        j.name, joints[m.master].name
                    )));
                }
            }
        }
        Ok(HandModel {
            name: robot.name.clone(),
            urdf_path: path.to_path_buf(),
            links,
            joints,
            root,
            skipped_meshes,
        })
    }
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

/// Largest size of a hand link's collision geometry (m): a hand link is not metres long.
pub const MAX_LINK_SIZE_M: f32 = 2.0;
/// Largest magnitude of a mimic multiplier or offset.
pub const MAX_MIMIC_FACTOR: f32 = 100.0;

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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Two-link planar finger: base -> (revolute z at x=0.1) -> l1 -> (revolute z at x=0.1, mimic 2x) -> l2.
    pub const TWO_LINK: &str = r#"<robot name="finger">
      <link name="base"><collision><geometry><box size="0.02 0.02 0.02"/></geometry></collision></link>
      <link name="l1"><collision><origin xyz="0.05 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.01" length="0.1"/></geometry></collision></link>
      <link name="l2"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
      <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/><mimic joint="j1" multiplier="2" offset="0"/></joint>
      <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
    </robot>"#;

    #[test]
    fn joints_are_ordered_from_the_root_and_mimic_remapped() {
        let h = HandModel::from_urdf_str(TWO_LINK, Path::new("finger.urdf"), false).unwrap();
        assert_eq!(h.joints[0].name, "j1");
        assert_eq!(h.joints[1].mimic.unwrap().master, 0);
        assert_eq!(h.links[h.root].name, "base");
        assert!(h.joints[0].is_actuated() && !h.joints[1].is_actuated());
    }

    #[test]
    fn effort_and_inertial_are_read_and_a_massless_link_has_none() {
        let text = TWO_LINK.replace(
            r#"<link name="l2">"#,
            r#"<link name="l2"><inertial><origin xyz="0.01 0 0"/><mass value="0.05"/><inertia ixx="1e-5" iyy="2e-5" izz="3e-5" ixy="0" ixz="0" iyz="0"/></inertial>"#,
        );
        let h = HandModel::from_urdf_str(&text, Path::new("finger.urdf"), false).unwrap();
        assert_eq!(h.joints[0].effort, 1.0, "j1 effort");
        let l2 = h.links[h.link_index("l2").unwrap()]
            .inertial
            .expect("l2 has an inertial");
        assert_eq!(l2.mass_kg, 0.05);
        assert!((l2.link_from_inertial.translation - Vec3::new(0.01, 0.0, 0.0)).length() < 1e-6);
        assert_eq!(l2.inertia_kg_m2[..3], [1e-5, 2e-5, 3e-5]);
        assert!(
            h.links[h.link_index("base").unwrap()].inertial.is_none(),
            "no <inertial> -> None"
        );
    }

    #[test]
    fn urdf_cylinder_runs_along_the_shape_z() {
        let h = HandModel::from_urdf_str(TWO_LINK, Path::new("finger.urdf"), false).unwrap();
        let c = &h.links[1].colliders[0];
        // rpy pitch 90 deg turns the cylinder's z onto the link's x: its ends are at x = 0 and 0.1.
        let end = c.link_from_shape * Vec3::new(0.0, 0.05, 0.0); // parry's axis is y
        assert!(
            (end - Vec3::new(0.0, 0.0, 0.0)).length() < 1e-4 || (end - Vec3::new(0.1, 0.0, 0.0)).length() < 1e-4,
            "{end:?}"
        );
    }

    #[test]
    fn malformed_urdf_is_an_error_naming_the_file() {
        let err = HandModel::from_urdf_str("<robot name=\"x\"><link>", Path::new("bad.urdf"), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.urdf"), "{err}");
    }

    #[test]
    fn undefined_parent_link_is_named() {
        let text = TWO_LINK.replace("<parent link=\"base\"/>", "<parent link=\"nowhere\"/>");
        let err = HandModel::from_urdf_str(&text, Path::new("f.urdf"), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("nowhere") && err.contains("j1"), "{err}");
    }

    #[test]
    fn missing_mesh_is_reported_by_link_and_path_or_skipped() {
        let text = TWO_LINK.replace(
            "<sphere radius=\"0.01\"/>",
            "<mesh filename=\"package://pkg/meshes/tip.stl\" scale=\"0.001 0.001 0.001\"/>",
        );
        let err = HandModel::from_urdf_str(&text, Path::new("/tmp/f.urdf"), false)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("l2") && err.contains("tip.stl") && err.contains("allow_missing_meshes"),
            "{err}"
        );
        let h = HandModel::from_urdf_str(&text, Path::new("/tmp/f.urdf"), true).unwrap();
        assert_eq!(h.skipped_meshes.len(), 1);
        assert!(h.links[2].colliders.is_empty());
    }

    /// Issue 12: NaN or negative primitive sizes in a hand URDF were accepted; a huge box link
    /// aborted on allocation; a NaN mimic multiplier looped in the finger closing.
    #[test]
    fn bad_primitive_sizes_and_mimic_factors_are_errors_naming_the_link() {
        let cases = [
            (
                "<box size=\"0.02 0.02 0.02\"/>",
                "<box size=\"nan 0.02 0.02\"/>",
                "link `base`",
            ),
            (
                "<box size=\"0.02 0.02 0.02\"/>",
                "<box size=\"-0.02 0.02 0.02\"/>",
                "link `base`",
            ),
            (
                "<box size=\"0.02 0.02 0.02\"/>",
                "<box size=\"1000 1000 1000\"/>",
                "link `base`",
            ),
            ("<sphere radius=\"0.01\"/>", "<sphere radius=\"-0.01\"/>", "link `l2`"),
            (
                "<cylinder radius=\"0.01\" length=\"0.1\"/>",
                "<cylinder radius=\"0.01\" length=\"inf\"/>",
                "link `l1`",
            ),
            ("multiplier=\"2\"", "multiplier=\"nan\"", "joint `j2`"),
        ];
        for (from, to, what) in cases {
            let text = TWO_LINK.replace(from, to);
            assert_ne!(text, TWO_LINK, "{to}: nothing replaced");
            let err = HandModel::from_urdf_str(&text, Path::new("f.urdf"), false)
                .err()
                .unwrap_or_else(|| panic!("`{to}` accepted"))
                .to_string();
            assert!(err.contains(what), "{to}: {err}");
        }
    }
}
