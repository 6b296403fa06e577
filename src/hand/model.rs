//! A hand read from URDF: links with parry collision shapes, joints with limits and mimic
//! couplings, ordered so forward kinematics is one pass.

use crate::math::{Pose, Quat, Vec3};
use crate::object::mesh::TriMesh;
use parry3d::shape::SharedShape;
use std::collections::HashMap;
use std::path::PathBuf;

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
    /// A convex mesh's face planes in the shape frame (outward unit normal, offset): a point is
    /// inside when it is behind every plane, as deep as the nearest one. Empty for primitives.
    pub face_planes_shape_frame: Vec<(Vec3, f32)>,
    /// A convex mesh's boundary triangles in the shape frame, for distances outside it.
    pub hull_triangles_shape_frame: Vec<parry3d::shape::Triangle>,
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
    /// How deep `point_shape_frame` lies inside the shape: `None` outside, else the distance to
    /// the nearest surface point. A convex mesh answers from its face planes (exact for a convex
    /// polyhedron, without parry's iterative projection); a primitive from parry.
    #[inline]
    pub fn depth_inside(&self, point_shape_frame: Vec3) -> Option<f32> {
        if self.face_planes_shape_frame.is_empty() {
            return self
                .shape
                .contains_local_point(point_shape_frame)
                .then(|| point_shape_frame.distance(self.shape.project_local_point(point_shape_frame, false).point));
        }
        let mut outermost = f32::NEG_INFINITY;
        for &(normal, offset) in &self.face_planes_shape_frame {
            outermost = outermost.max(normal.dot(point_shape_frame) - offset);
            if outermost > 0.0 {
                return None;
            }
        }
        Some(-outermost)
    }

    /// Signed distance from `point_shape_frame` to the shape's surface, negative inside: depth
    /// as [`Self::depth_inside`] answers it; outside a convex mesh, the distance to its nearest
    /// boundary triangle, outside a primitive, parry's projection.
    #[inline]
    pub fn signed_distance(&self, point_shape_frame: Vec3) -> f32 {
        if !self.face_planes_shape_frame.is_empty() {
            if let Some(depth) = self.depth_inside(point_shape_frame) {
                return -depth;
            }
            return self
                .hull_triangles_shape_frame
                .iter()
                .map(|t| {
                    point_shape_frame
                        .distance(parry3d::query::PointQuery::project_local_point(t, point_shape_frame, false).point)
                })
                .fold(f32::INFINITY, f32::min);
        }
        let projection = self.shape.project_local_point(point_shape_frame, false);
        let d = point_shape_frame.distance(projection.point);
        if projection.is_inside {
            -d
        } else {
            d
        }
    }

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
        let face_planes_shape_frame = shape
            .as_convex_polyhedron()
            .map_or_else(Vec::new, crate::math::supporting_face_planes);
        let hull_triangles_shape_frame = shape.as_convex_polyhedron().map_or_else(Vec::new, |hull| {
            let (points, triangles) = hull.to_trimesh();
            triangles
                .iter()
                .map(|t| {
                    parry3d::shape::Triangle::new(points[t[0] as usize], points[t[1] as usize], points[t[2] as usize])
                })
                .collect()
        });
        Some(Self {
            bounding_centre_link_frame: link_from_shape * sphere.center,
            bounding_radius: sphere.radius,
            face_planes_shape_frame,
            hull_triangles_shape_frame,
            link_from_shape,
            geometry,
            shape,
        })
    }
}

/// Triangulates a collider in its link frame.
pub fn collider_trimesh(c: &LinkCollider) -> TriMesh {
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
    /// The joint each link is the child of (`None` for the root), indexed like `links`.
    pub parent_joint: Vec<Option<usize>>,
    /// Link and joint indices by name, so a lookup by name does not scan the model.
    pub(crate) link_by_name: HashMap<String, usize>,
    pub(crate) joint_by_name: HashMap<String, usize>,
}

impl HandModel {
    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_by_name.get(name).copied()
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_by_name.get(name).copied()
    }

    /// Links from the root to `link` (both included): every link's depth is its place here.
    pub fn path_from_root(&self, link: usize) -> Vec<usize> {
        let mut path = vec![link];
        let mut l = link;
        while let Some(j) = self.parent_joint[l] {
            l = self.joints[j].parent;
            path.push(l);
        }
        path.reverse();
        path
    }
}

/// Largest size of a hand link's collision geometry (m): a hand link is not metres long.
pub const MAX_LINK_SIZE_M: f32 = 2.0;
/// Largest magnitude of a mimic multiplier or offset.
pub const MAX_MIMIC_FACTOR: f32 = 100.0;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::path::Path;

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

    /// Regression: parry's projection onto a convex polyhedron was up to 9 mm off inside this
    /// 1 cm-thick box (0.9 mm too deep on average) and 1.2 mm off outside it, so mesh hands
    /// were judged to penetrate where they did not.
    #[test]
    fn a_convex_mesh_collider_measures_depth_from_its_face_planes() {
        use rand::{Rng, SeedableRng};
        // A 4 x 2 x 1 cm box given as a convex mesh (its corners plus face-centre points), so its
        // depth is known: the smallest gap to a face.
        let half = Vec3::new(0.02, 0.01, 0.005);
        let mut vertices: Vec<Vec3> = (0..8)
            .map(|k| Vec3::new(half.x, half.y, half.z) * Vec3::new(sign(k & 1), sign(k & 2), sign(k & 4)))
            .collect();
        vertices.push(Vec3::new(0.0, 0.0, half.z));
        let mesh = LinkCollider::new(Pose::IDENTITY, Geometry::Convex { vertices }).unwrap();
        assert_eq!(
            mesh.face_planes_shape_frame.len(),
            6,
            "coplanar triangles merge into faces"
        );
        let primitive = LinkCollider::new(Pose::IDENTITY, Geometry::Box { half_extents: half }).unwrap();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
        for k in 0..2000 {
            let p = Vec3::new(rng.random(), rng.random(), rng.random()) * 2.4 * half - 1.2 * half;
            let inside = p.abs().cmple(half).all();
            let expected = inside.then(|| (half - p.abs()).min_element());
            let got = mesh.depth_inside(p);
            match (got, expected) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 1e-6, "point {k} at {p:?}: {a} against {b}"),
                (None, None) => {}
                _ => panic!("point {k} at {p:?}: {got:?} against {expected:?}"),
            }
            let outside = (p.abs() - half).max(Vec3::ZERO).length();
            let signed = expected.map_or(outside, |depth| -depth);
            let got = mesh.signed_distance(p);
            assert!(
                (got - signed).abs() < 1e-5,
                "point {k} at {p:?}: signed {got} against {signed}"
            );
            let parry = primitive.depth_inside(p);
            assert_eq!(parry.is_some(), inside, "point {k}: the cuboid's own test");
        }
    }

    fn sign(bit: usize) -> f32 {
        if bit == 0 {
            -1.0
        } else {
            1.0
        }
    }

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

    /// A revolute joint with `lower="-inf" upper="inf"` loaded: the shake test simulated
    /// infinite limits and `export --format mjcf` wrote `range="-inf inf"`. Now the joint is
    /// named, with the fix.
    #[test]
    fn infinite_joint_limits_are_an_error_naming_the_joint() {
        for (lower, upper) in [("-inf", "inf"), ("-1", "nan"), ("-1e39", "1")] {
            let text = TWO_LINK.replace(
                r#"lower="-1.5" upper="1.5""#,
                &format!(r#"lower="{lower}" upper="{upper}""#),
            );
            let err = HandModel::from_urdf_str(&text, Path::new("finger.urdf"), false)
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("finger.urdf")
                    && err.contains("joint `j1`")
                    && err.contains("must be finite")
                    && err.contains("continuous"),
                "{lower} {upper}: {err}"
            );
        }
    }

    /// A URDF without links was reported as "the joints form a cycle", and a joint that
    /// mimics itself as mimicking "a mimic"; each is now said as it is.
    #[test]
    fn an_empty_robot_and_a_self_mimic_are_said_as_they_are() {
        let err = HandModel::from_urdf_str(r#"<robot name="x"/>"#, Path::new("empty.urdf"), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("empty.urdf") && err.contains("no <link>"), "{err}");
        let text = TWO_LINK.replace(r#"<mimic joint="j1""#, r#"<mimic joint="j2""#);
        let err = HandModel::from_urdf_str(&text, Path::new("finger.urdf"), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("joint `j2` mimics itself"), "{err}");
    }

    #[test]
    fn malformed_urdf_is_an_error_naming_the_file() {
        let err = HandModel::from_urdf_str("<robot name=\"x\"><link>", Path::new("bad.urdf"), false)
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.urdf"), "{err}");
    }

    /// Issue 26 item 16: a `<link>` defined twice was reported as "2 root links" and an
    /// unexpanded xacro expression as "invalid float literal"; each is now named by element
    /// and line, with what to do.
    #[test]
    fn duplicate_names_and_unexpanded_xacro_are_named_by_element_and_line() {
        let cases = [
            (
                r#"<link name="l2">"#,
                "<link name=\"l1\"/>\n      <link name=\"l2\">",
                &["line 4", "<link name=\"l1\"> is defined twice (first on line 3)"][..],
            ),
            (
                "</robot>",
                "<joint name=\"j1\" type=\"fixed\"><parent link=\"l2\"/><child link=\"base\"/></joint></robot>",
                &["<joint name=\"j1\"> is defined twice"][..],
            ),
            (
                r#"rpy="0 1.5707963 0""#,
                r#"rpy="0 ${pi/2} 0""#,
                &["line 3", "<origin>", "rpy=\"0 ${pi/2} 0\"", "xacro"][..],
            ),
            (
                r#"<box size="0.02 0.02 0.02"/>"#,
                r#"<mesh filename="$(find hand)/base.stl"/>"#,
                &["line 2", "<mesh>", "filename", "xacro"][..],
            ),
            (
                "<robot name=\"finger\">",
                "<robot name=\"finger\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:property name=\"pi\" value=\"3.14\"/>",
                &["line 1", "<xacro:property>", "xacro hand.urdf.xacro"][..],
            ),
        ];
        for (from, to, needles) in cases {
            let text = TWO_LINK.replacen(from, to, 1);
            assert_ne!(text, TWO_LINK, "{to}: nothing replaced");
            let err = HandModel::from_urdf_str(&text, Path::new("f.urdf"), false)
                .err()
                .unwrap_or_else(|| panic!("`{to}` accepted"))
                .to_string();
            for n in needles {
                assert!(err.contains(n), "`{to}`: `{n}` not in: {err}");
            }
        }
        let nested = TWO_LINK.replace(
            "</robot>",
            "<transmission name=\"t\"><joint name=\"j1\"/></transmission></robot>",
        );
        HandModel::from_urdf_str(&nested, Path::new("f.urdf"), false)
            .expect("a joint named inside <transmission> is no second joint");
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
