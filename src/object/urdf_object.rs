//! Objects described by URDF, as simulators ship them: one or many links joined by fixed
//! joints (often under an empty `world` root), each with any number of `<visual>` and
//! `<collision>` elements of primitive or mesh geometry.
//!
//! The rule: the object is the union of every link's geometry, posed by the fixed joints.
//! Collision geometry gives the physics hulls (one per primitive or mesh part); the surface to
//! sample is the visual or the collision geometry as the schedule chooses, the other when the
//! chosen one is absent. A moving joint is an error that names it.

use super::load::{load_mesh_parts, pose_from_urdf, resolve_mesh_path};
use super::mesh::TriMesh;
use crate::error::{Error, Result};
use crate::math::{Pose, Quat, Vec3};
use crate::schedule::SampleGeometry;
use std::collections::HashMap;
use std::path::Path;

/// Heaviest mass a URDF object link may declare (kg); more is taken for a unit mistake.
pub const MAX_LINK_MASS_KG: f64 = 1000.0;

/// What a URDF object gives: the surface to sample, the collision hulls and the total mass.
#[derive(Clone, Debug)]
pub struct UrdfObject {
    pub surface: TriMesh,
    pub hulls: Vec<Vec<Vec3>>,
    pub mass_kg: Option<f32>,
}

/// Reads a URDF object; see the module documentation for the rule.
pub fn load_urdf_object(path: &Path, geometry: SampleGeometry) -> Result<UrdfObject> {
    let err = |message: String| Error::Urdf {
        path: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| err(format!("not a valid URDF object: {e}")))?;
    if robot.links.is_empty() {
        return Err(err("the URDF has no <link>; an object needs a link with geometry".into()));
    }
    let world_from_link = link_poses(&robot).map_err(err)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let (mut visual, mut collision) = (TriMesh::default(), TriMesh::default());
    let mut hulls = Vec::new();
    let mut mass = 0.0f64;
    for (link, world_from_link) in robot.links.iter().zip(&world_from_link) {
        for (k, v) in link.visual.iter().enumerate() {
            let where_ = format!("link `{}`, visual {}", link.name, k + 1);
            for part in element_parts(path, dir, &where_, &v.geometry, world_from_link, &v.origin)? {
                visual.append(&part);
            }
        }
        for (k, c) in link.collision.iter().enumerate() {
            let where_ = format!("link `{}`, collision {}", link.name, k + 1);
            for part in element_parts(path, dir, &where_, &c.geometry, world_from_link, &c.origin)? {
                collision.append(&part);
                hulls.push(part.vertices);
            }
        }
        let m = link.inertial.mass.value;
        if !(m.is_finite() && (0.0..=MAX_LINK_MASS_KG).contains(&m)) {
            return Err(err(format!(
                "link `{}`: <mass value=\"{m}\"> must be in [0, {MAX_LINK_MASS_KG}] kg (0 or no <inertial>: the mass comes from `object.density_kg_m3`)",
                link.name
            )));
        }
        mass += m;
    }
    let (preferred, other) = match geometry {
        SampleGeometry::Visual => (visual, collision),
        SampleGeometry::Collision => (collision, visual),
    };
    let surface = if preferred.triangles.is_empty() { other } else { preferred };
    if surface.triangles.is_empty() {
        return Err(err(
            "no link has geometry; add a <visual> or <collision> with a <mesh>, <box>, <cylinder> or <sphere>".into(),
        ));
    }
    Ok(UrdfObject {
        surface,
        hulls,
        mass_kg: (mass > 0.0).then_some(mass as f32),
    })
}

/// Each link's pose in the root link's frame, in `robot.links` order; fails on a moving joint,
/// a link with two parents, several roots or a joint naming an undefined link.
fn link_poses(robot: &urdf_rs::Robot) -> std::result::Result<Vec<Pose>, String> {
    let index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    let mut parent_of: Vec<Option<(usize, Pose)>> = vec![None; robot.links.len()];
    for j in &robot.joints {
        if j.joint_type != urdf_rs::JointType::Fixed {
            return Err(format!(
                "joint `{}` is {:?}; an object may only have fixed joints (make it type=\"fixed\", or load the articulated model as a hand)",
                j.name, j.joint_type
            ));
        }
        let find = |name: &str| {
            index
                .get(name)
                .copied()
                .ok_or_else(|| format!("joint `{}` names link `{name}`, which is not defined", j.name))
        };
        let (parent, child) = (find(&j.parent.link)?, find(&j.child.link)?);
        let origin = pose_from_urdf(&j.origin);
        if !origin.is_finite() {
            return Err(format!("joint `{}`: <origin> is not finite", j.name));
        }
        if parent_of[child].replace((parent, origin)).is_some() {
            return Err(format!("link `{}` is the child of two joints", j.child.link));
        }
    }
    let roots: Vec<&str> = (0..robot.links.len())
        .filter(|&i| parent_of[i].is_none())
        .map(|i| robot.links[i].name.as_str())
        .collect();
    if roots.len() != 1 {
        return Err(format!(
            "an object must be one tree of fixed joints; root links: [{}]",
            roots.join(", ")
        ));
    }
    let mut poses: Vec<Option<Pose>> = vec![None; robot.links.len()];
    for start in 0..robot.links.len() {
        // Walk up to a placed link (or the root), then place the walked chain top-down.
        let mut chain = Vec::new();
        let mut at = start;
        while poses[at].is_none() {
            if chain.len() > robot.links.len() {
                return Err(format!("the joints above link `{}` form a cycle", robot.links[start].name));
            }
            chain.push(at);
            match parent_of[at] {
                Some((p, _)) => at = p,
                None => break,
            }
        }
        for &l in chain.iter().rev() {
            poses[l] = Some(match parent_of[l] {
                Some((p, origin)) => poses[p].expect("parent placed first") * origin,
                None => Pose::IDENTITY,
            });
        }
    }
    Ok(poses.into_iter().map(|p| p.expect("every link placed")).collect())
}

/// The triangulated parts of one `<visual>` or `<collision>` element, in the object frame.
fn element_parts(
    urdf: &Path,
    dir: &Path,
    where_: &str,
    geometry: &urdf_rs::Geometry,
    world_from_link: &Pose,
    origin: &urdf_rs::Pose,
) -> Result<Vec<TriMesh>> {
    let err = |message: String| Error::Urdf {
        path: urdf.to_path_buf(),
        message: format!("{where_}: {message}"),
    };
    let link_from_element = pose_from_urdf(origin);
    if !link_from_element.is_finite() {
        return Err(err("<origin> is not finite".into()));
    }
    let place = *world_from_link * link_from_element;
    let mut parts = match geometry {
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let s = scale.as_ref().map_or(Vec3::ONE, |s| Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32));
            if !(s.is_finite() && s.abs().min_element() > 0.0) {
                return Err(err(format!("mesh `{filename}`: scale {s:?} must be finite and non-zero")));
            }
            let resolved = resolve_mesh_path(dir, filename);
            let mut parts = load_mesh_parts(&resolved).map_err(|e| err(format!("mesh `{filename}`: {e}")))?;
            for p in &mut parts {
                p.map_vertices(|v| v * s);
            }
            parts
        }
        primitive => vec![primitive_trimesh(primitive).map_err(err)?],
    };
    for p in &mut parts {
        p.map_vertices(|v| place * v);
    }
    Ok(parts)
}

/// Triangulates a URDF primitive (box, cylinder and capsule along z, sphere) at its origin.
fn primitive_trimesh(geometry: &urdf_rs::Geometry) -> std::result::Result<TriMesh, String> {
    use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder};
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v as f32)
        } else {
            Err(format!("{what} {v} must be a positive number"))
        }
    };
    // parry's cylinders run along y; URDF's along z.
    let y_to_z = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
    let (vertices, triangles) = match geometry {
        urdf_rs::Geometry::Box { size } => {
            let half = Vec3::new(
                positive("<box> size x", size[0])?,
                positive("<box> size y", size[1])?,
                positive("<box> size z", size[2])?,
            ) * 0.5;
            Cuboid::new(half).to_trimesh()
        }
        urdf_rs::Geometry::Sphere { radius } => Ball::new(positive("<sphere> radius", *radius)?).to_trimesh(24, 12),
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let (r, l) = (positive("<cylinder> radius", *radius)?, positive("<cylinder> length", *length)?);
            let (v, t) = Cylinder::new(l * 0.5, r).to_trimesh(32);
            (v.into_iter().map(|p| y_to_z * p).collect(), t)
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            let (r, l) = (positive("<capsule> radius", *radius)?, positive("<capsule> length", *length)?);
            Capsule::new_z(l * 0.5, r).to_trimesh(24, 12)
        }
        urdf_rs::Geometry::Mesh { filename, .. } => return Err(format!("mesh `{filename}` is not a primitive")),
    };
    Ok(TriMesh { vertices, triangles })
}
