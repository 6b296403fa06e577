//! Objects described by URDF, as simulators ship them: one or many links joined by fixed
//! joints (often under an empty `world` root), each with any number of `<visual>` and
//! `<collision>` elements of primitive or mesh geometry.
//!
//! The rule: the object is the union of every link's geometry, posed by the fixed joints.
//! Collision geometry gives the physics hulls (one per primitive or mesh part); the surface to
//! sample is the visual or the collision geometry as the schedule chooses, the other when the
//! chosen one is absent. A moving joint is an error that names it.
//!
//! Also the URDF pieces hand URDFs share: pose conversion and mesh filename resolution.

use super::formats::load_mesh_parts;
use super::mesh::TriMesh;
use crate::error::{Error, Result};
use crate::math::{quat_from_rpy, Pose, Quat, Vec3};
use crate::object::params::SampleGeometry;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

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
    let text = crate::error::read_text_bounded(path, "the object URDF", crate::error::MAX_TEXT_BYTES)?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| err(format!("not a valid URDF object: {e}")))?;
    if robot.links.is_empty() {
        return Err(err(
            "the URDF has no <link>; an object needs a link with geometry".into()
        ));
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
    let surface = if preferred.triangles.is_empty() {
        other
    } else {
        preferred
    };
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

/// The mesh files a URDF object names (none for another file), resolved as [`load_urdf_object`] resolves them, in
/// document order without repeats; empty when the file is not a readable URDF (its load then
/// fails with the reason).
pub fn urdf_mesh_files(path: &Path) -> Vec<PathBuf> {
    if !path.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf")) {
        return Vec::new();
    }
    let Ok(robot) = crate::error::read_text_bounded(path, "the object URDF", crate::error::MAX_TEXT_BYTES)
        .map(|t| urdf_rs::read_from_string(&t))
    else {
        return Vec::new();
    };
    let Ok(robot) = robot else { return Vec::new() };
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut files: Vec<PathBuf> = Vec::new();
    for link in &robot.links {
        let geometries = link.visual.iter().map(|v| &v.geometry);
        for geometry in geometries.chain(link.collision.iter().map(|c| &c.geometry)) {
            if let urdf_rs::Geometry::Mesh { filename, .. } = geometry {
                let file = resolve_mesh_path(dir, filename);
                if !files.contains(&file) {
                    files.push(file);
                }
            }
        }
    }
    files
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
                return Err(format!(
                    "the joints above link `{}` form a cycle",
                    robot.links[start].name
                ));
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
            let s = scale
                .as_ref()
                .map_or(Vec3::ONE, |s| Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32));
            if !(s.is_finite() && s.abs().min_element() > 0.0) {
                return Err(err(format!(
                    "mesh `{filename}`: scale {s:?} must be finite and non-zero"
                )));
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
            let (r, l) = (
                positive("<cylinder> radius", *radius)?,
                positive("<cylinder> length", *length)?,
            );
            let (v, t) = Cylinder::new(l * 0.5, r).to_trimesh(32);
            (v.into_iter().map(|p| y_to_z * p).collect(), t)
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            let (r, l) = (
                positive("<capsule> radius", *radius)?,
                positive("<capsule> length", *length)?,
            );
            Capsule::new_z(l * 0.5, r).to_trimesh(24, 12)
        }
        urdf_rs::Geometry::Mesh { filename, .. } => return Err(format!("mesh `{filename}` is not a primitive")),
    };
    Ok(TriMesh { vertices, triangles })
}

/// Converts an urdf-rs pose to ours.
pub fn pose_from_urdf(p: &urdf_rs::Pose) -> Pose {
    let t = Vec3::new(p.xyz[0] as f32, p.xyz[1] as f32, p.xyz[2] as f32);
    let r = quat_from_rpy(p.rpy[0] as f32, p.rpy[1] as f32, p.rpy[2] as f32);
    Pose::from_parts(t, r)
}

/// Resolves a mesh filename of a URDF: `package://pkg/rest` and `file://` are looked up
/// relative to the URDF's directory (`rest`, then the whole path), other names relative to it.
pub fn resolve_mesh_path(urdf_dir: &Path, filename: &str) -> PathBuf {
    if let Some(rest) = filename.strip_prefix("package://") {
        let without_pkg = rest.split_once('/').map(|(_, r)| r).unwrap_or(rest);
        let candidates = [urdf_dir.join(without_pkg), urdf_dir.join(rest)];
        return candidates
            .iter()
            .find(|c| c.exists())
            .cloned()
            .unwrap_or_else(|| candidates[0].clone());
    }
    let path = Path::new(filename.strip_prefix("file://").unwrap_or(filename));
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        urdf_dir.join(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("bimanus-urdf-object-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn load(tag: &str, urdf: &str, files: &[(&str, &str)], geometry: SampleGeometry) -> Result<UrdfObject> {
        let d = temp_dir(tag);
        for (name, text) in files {
            std::fs::write(d.join(name), text).unwrap();
        }
        let path = d.join(format!("{tag}.urdf"));
        std::fs::write(&path, urdf).unwrap();
        load_urdf_object(&path, geometry)
    }

    fn bounds(o: &UrdfObject) -> (Vec3, Vec3) {
        o.surface.bounds().unwrap()
    }

    fn near(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-4
    }

    const CUBE_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
        f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";

    /// Issue 12: pybullet's table_square.urdf (an empty `world` root, a fixed joint to the
    /// real link) failed with "link `world` has no mesh geometry".
    #[test]
    fn empty_world_root_with_fixed_joint_loads_the_real_link() {
        let urdf = r#"<robot name="table"><link name="world"/>
            <joint name="fix" type="fixed"><parent link="world"/><child link="top"/><origin xyz="0 0 0.5"/></joint>
            <link name="top"><inertial><mass value="2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
              <visual><geometry><box size="1 0.5 0.1"/></geometry></visual>
              <collision><geometry><box size="1 0.5 0.1"/></geometry></collision></link></robot>"#;
        let o = load("world_root", urdf, &[], SampleGeometry::Visual).unwrap();
        let (lo, hi) = bounds(&o);
        assert!(
            near(lo, Vec3::new(-0.5, -0.25, 0.45)) && near(hi, Vec3::new(0.5, 0.25, 0.55)),
            "{lo:?} {hi:?}"
        );
        assert_eq!(o.hulls.len(), 1);
        assert_eq!(o.mass_kg, Some(2.0));
    }

    /// Issue 12: a URDF with only primitives across several links, each element with its own
    /// origin, failed to load; the object is the union of all of them.
    #[test]
    fn primitives_across_links_are_united_at_their_origins() {
        let urdf = r#"<robot name="p"><link name="a">
              <visual><origin xyz="0 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></visual>
              <visual><origin xyz="0.3 0 0"/><geometry><sphere radius="0.05"/></geometry></visual></link>
            <link name="b"><visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></visual></link>
            <joint name="ab" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 0 0.2"/></joint></robot>"#;
        let o = load("primitives", urdf, &[], SampleGeometry::Visual).unwrap();
        let (lo, hi) = bounds(&o);
        // Box from -0.1..0.1; sphere reaches x = 0.35; cylinder along z from 0.2 to 0.4.
        assert!(near(lo, Vec3::new(-0.1, -0.1, -0.1)), "{lo:?}");
        assert!((hi.x - 0.35).abs() < 1e-3 && (hi.z - 0.4).abs() < 1e-4, "{hi:?}");
        assert!(o.hulls.is_empty(), "no collision elements, no hulls");
    }

    /// Issue 12: a mesh with `scale="0.6 0.6 0.08"` next to a primitive collision.
    #[test]
    fn non_uniform_mesh_scale_next_to_a_primitive() {
        let urdf = r#"<robot name="m"><link name="l">
              <visual><origin xyz="0 0 1"/><geometry><mesh filename="cube.obj" scale="0.6 0.6 0.08"/></geometry></visual>
              <collision><origin xyz="0 0 1"/><geometry><mesh filename="cube.obj" scale="0.6 0.6 0.08"/></geometry></collision>
              <collision><origin xyz="2 0 0"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link></robot>"#;
        let o = load("scale", urdf, &[("cube.obj", CUBE_OBJ)], SampleGeometry::Visual).unwrap();
        let (lo, hi) = bounds(&o);
        assert!(
            near(lo, Vec3::new(0.0, 0.0, 1.0)) && near(hi, Vec3::new(0.6, 0.6, 1.08)),
            "{lo:?} {hi:?}"
        );
        assert_eq!(o.hulls.len(), 2, "one hull for the mesh, one for the box");
        let c = load("scale_c", urdf, &[("cube.obj", CUBE_OBJ)], SampleGeometry::Collision).unwrap();
        assert!(
            (bounds(&c).1.x - 2.05).abs() < 1e-4,
            "collision surface includes the box"
        );
    }

    #[test]
    fn moving_joint_is_an_error_naming_it() {
        let urdf = r#"<robot name="door"><link name="a"><visual><geometry><box size="1 1 1"/></geometry></visual></link>
            <link name="b"/><joint name="hinge" type="revolute"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#;
        let err = load("moving", urdf, &[], SampleGeometry::Visual)
            .unwrap_err()
            .to_string();
        assert!(err.contains("hinge") && err.contains("fixed"), "{err}");
    }

    /// Issue 12: V-HACD/CoACD output, an OBJ with several objects, must give one hull per part.
    #[test]
    fn multi_part_collision_obj_gives_one_hull_per_part() {
        let two = format!(
            "o a\n{CUBE_OBJ}o b\nv 3 0 0\nv 4 0 0\nv 3 1 0\nv 3 0 1\nf 9 11 10\nf 9 10 12\nf 9 12 11\nf 10 11 12\n"
        );
        let urdf = r#"<robot name="d"><link name="l">
              <visual><geometry><mesh filename="parts.obj"/></geometry></visual>
              <collision><geometry><mesh filename="parts.obj"/></geometry></collision></link></robot>"#;
        let o = load("parts", urdf, &[("parts.obj", &two)], SampleGeometry::Visual).unwrap();
        assert_eq!(o.hulls.len(), 2);
        assert_eq!((o.hulls[0].len(), o.hulls[1].len()), (8, 4));
    }

    /// Issue 14: a mug's six-part collision mesh became one hull that filled the handle
    /// opening. A U-shaped handle of three cuboid parts, placed by a collision origin, must keep
    /// its opening free: no hull contains the opening's centre, while each part's centre is
    /// inside its own hull.
    #[test]
    fn handle_opening_of_a_multi_part_collision_mesh_stays_open() {
        let cuboid = |name: &str, first: usize, lo: [f32; 3], hi: [f32; 3]| {
            let mut text = format!("o {name}\n");
            for z in [lo[2], hi[2]] {
                for (x, y) in [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])] {
                    text += &format!("v {x} {y} {z}\n");
                }
            }
            for f in [
                [1, 3, 2],
                [1, 4, 3],
                [5, 6, 7],
                [5, 7, 8],
                [1, 2, 6],
                [1, 6, 5],
                [2, 3, 7],
                [2, 7, 6],
                [3, 4, 8],
                [3, 8, 7],
                [4, 1, 5],
                [4, 5, 8],
            ] {
                text += &format!("f {} {} {}\n", f[0] + first, f[1] + first, f[2] + first);
            }
            text
        };
        // Two arms along x at y = 0 and y = 0.08, joined at x = 0.06..0.07: the opening is
        // x < 0.06, 0.01 < y < 0.07.
        let handle = cuboid("top", 0, [0.0, 0.0, 0.0], [0.07, 0.01, 0.02])
            + &cuboid("bottom", 8, [0.0, 0.07, 0.0], [0.07, 0.08, 0.02])
            + &cuboid("joint", 16, [0.06, 0.0, 0.0], [0.07, 0.08, 0.02]);
        let urdf = r#"<robot name="mug"><link name="l">
              <visual><geometry><mesh filename="handle.obj"/></geometry></visual>
              <collision><origin xyz="0.5 0 0"/><geometry><mesh filename="handle.obj"/></geometry></collision></link></robot>"#;
        let o = load("mug_handle", urdf, &[("handle.obj", &handle)], SampleGeometry::Visual).unwrap();
        assert_eq!(o.hulls.len(), 3, "one hull per part");
        let hulls: Vec<_> = o
            .hulls
            .iter()
            .map(|h| parry3d::shape::ConvexPolyhedron::from_convex_hull(h).expect("part hull"))
            .collect();
        let inside = |p: Vec3| {
            use parry3d::query::PointQuery;
            hulls.iter().any(|h| h.contains_local_point(p))
        };
        let origin = Vec3::new(0.5, 0.0, 0.0);
        assert!(
            !inside(origin + Vec3::new(0.03, 0.04, 0.01)),
            "the handle opening is filled"
        );
        for centre in [
            Vec3::new(0.035, 0.005, 0.01),
            Vec3::new(0.035, 0.075, 0.01),
            Vec3::new(0.065, 0.04, 0.01),
        ] {
            assert!(
                inside(origin + centre),
                "part centre {centre:?} (placed by the collision origin) is outside every hull"
            );
        }
    }

    /// Issue 12: a mass of 1e30 passed every shake test; a negative mass silently fell back to
    /// the density.
    #[test]
    fn absurd_or_negative_link_mass_is_an_error() {
        for mass in ["1e30", "-1", "nan"] {
            let urdf = format!(
                r#"<robot name="m"><link name="l"><inertial><mass value="{mass}"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
                <visual><geometry><box size="1 1 1"/></geometry></visual></link></robot>"#
            );
            let err = load("mass", &urdf, &[], SampleGeometry::Visual)
                .err()
                .unwrap_or_else(|| panic!("mass {mass} accepted"))
                .to_string();
            assert!(err.contains("mass") && err.contains("`l`"), "{mass}: {err}");
        }
    }

    /// Issue 12: a NaN scale or origin was reported as "mesh has zero area".
    #[test]
    fn nan_scale_or_origin_is_an_error_naming_the_element() {
        let cases = [
            (
                r#"<origin xyz="nan 0 0"/><geometry><box size="1 1 1"/></geometry>"#,
                "origin",
            ),
            (
                r#"<geometry><mesh filename="cube.obj" scale="nan 1 1"/></geometry>"#,
                "scale",
            ),
            (r#"<geometry><box size="-1 1 1"/></geometry>"#, "positive"),
        ];
        for (element, what) in cases {
            let urdf = format!(r#"<robot name="n"><link name="l"><visual>{element}</visual></link></robot>"#);
            let err = load("nan", &urdf, &[("cube.obj", CUBE_OBJ)], SampleGeometry::Visual)
                .err()
                .unwrap_or_else(|| panic!("{element} accepted"))
                .to_string();
            assert!(
                err.contains("link `l`, visual 1") && err.contains(what),
                "{element}: {err}"
            );
        }
    }

    /// Issue 12: a huge URDF `scale` aborted on allocation; the object is refused by the cloud
    /// budget before sampling.
    #[test]
    fn huge_urdf_mesh_scale_is_refused_by_the_cloud_budget() {
        let urdf = r#"<robot name="h"><link name="l"><visual><geometry><mesh filename="cube.obj" scale="1e6 1e6 1e6"/></geometry></visual></link></robot>"#;
        let o = load("huge_scale", urdf, &[("cube.obj", CUBE_OBJ)], SampleGeometry::Visual).unwrap();
        let loaded = crate::object::LoadedObject {
            id: "h".into(),
            path: "h.urdf".into(),
            mesh: o.surface,
            hulls: o.hulls,
            mass_kg: o.mass_kg,
        };
        let err = crate::object::prepare_object(loaded, &Default::default(), 1)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("run.max_cloud_points") && err.contains("object.units"),
            "{err}"
        );
    }

    /// Issue 12: `.dae` meshes, which many URDFs reference, could not be read.
    #[test]
    fn collada_mesh_loads_with_its_unit() {
        let dae = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries><geometry id="tet" name="tet"><mesh>
    <source id="tet-pos"><float_array id="tet-pos-array" count="12">0 0 0 100 0 0 0 100 0 0 0 100</float_array>
      <technique_common><accessor source="#tet-pos-array" count="4" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
    <vertices id="tet-vtx"><input semantic="POSITION" source="#tet-pos"/></vertices>
    <triangles count="4"><input semantic="VERTEX" source="#tet-vtx" offset="0"/><p>0 2 1 0 1 3 0 3 2 1 2 3</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="Scene"><node id="n"><instance_geometry url="#tet"/></node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#Scene"/></scene>
</COLLADA>"##;
        let urdf = r#"<robot name="d"><link name="l"><visual><geometry><mesh filename="tet.dae"/></geometry></visual></link></robot>"#;
        let o = load("dae", urdf, &[("tet.dae", dae)], SampleGeometry::Visual).unwrap();
        assert_eq!(o.surface.triangles.len(), 4);
        let (lo, hi) = bounds(&o);
        assert!(
            near(lo, Vec3::ZERO) && near(hi, Vec3::ONE),
            "unit 0.01 applied: {lo:?} {hi:?}"
        );
        let err = load(
            "dae_bad",
            urdf,
            &[("tet.dae", "<COLLADA><broken")],
            SampleGeometry::Visual,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("convert it to .obj or .glb"), "{err}");
    }
}
