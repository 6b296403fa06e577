//! The object's physics geometry as convex shapes, for exact penetration depths. These are the
//! shapes the shake test simulates, so a grasp that does not penetrate them starts the shake
//! test without an overlap for either engine to push out.

use crate::math::{Pose, Vec3};
use crate::object::{PointCloud, TriMesh};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::shape::{ConvexPolyhedron, Shape};
use serde::Serialize;

/// The object's convex physics pieces, object frame, each with its bounding box.
#[derive(Clone, Debug, Default)]
pub struct ObjectSolid {
    hulls: Vec<SolidHull>,
}

#[derive(Clone, Debug)]
struct SolidHull {
    shape: ConvexPolyhedron,
    aabb: Aabb,
    /// Face planes (outward unit normal, offset): a point is inside when behind every one.
    planes: Vec<(Vec3, f32)>,
}

impl ObjectSolid {
    /// The solid of convex pieces given as point sets (object frame). A piece whose hull is
    /// degenerate (flat, fewer than four points) is left out: it has no inside to penetrate,
    /// and the shake test refuses it with its own error.
    pub fn new(hulls_object_frame: &[Vec<Vec3>]) -> Self {
        let hulls = hulls_object_frame
            .iter()
            .filter_map(|points| {
                let shape = ConvexPolyhedron::from_convex_hull(points)?;
                let aabb = shape.compute_local_aabb();
                let planes = crate::math::supporting_face_planes(&shape);
                (aabb.volume() > 0.0).then_some(SolidHull { shape, aabb, planes })
            })
            .collect();
        Self { hulls }
    }

    /// Number of convex pieces.
    pub fn len(&self) -> usize {
        self.hulls.len()
    }

    /// Whether the solid has no piece (every depth is then 0).
    pub fn is_empty(&self) -> bool {
        self.hulls.is_empty()
    }

    /// How deep `shape` at `world_from_shape` sits inside the piece it penetrates most, 0 when
    /// it penetrates none: the exact convex-convex depth (GJK, then EPA). `bound_centre` and
    /// `bound_radius` are a sphere holding the shape (world frame); pieces whose box it misses
    /// are skipped.
    pub fn depth_of(&self, shape: &dyn Shape, world_from_shape: &Pose, bound_centre: Vec3, bound_radius: f32) -> f32 {
        let mut deepest = 0.0f32;
        for hull in &self.hulls {
            let nearest_in_box = bound_centre.clamp(hull.aabb.mins, hull.aabb.maxs);
            if nearest_in_box.distance_squared(bound_centre) >= bound_radius * bound_radius {
                continue;
            }
            // A face plane with the whole bounding sphere in front of it separates the two:
            // most colliders near a piece's box end here, without GJK.
            if hull
                .planes
                .iter()
                .any(|&(n, d)| n.dot(bound_centre) - d >= bound_radius)
            {
                continue;
            }
            if let Ok(Some(contact)) =
                parry3d::query::contact(world_from_shape, shape, &Pose::IDENTITY, &hull.shape, 0.0)
            {
                deepest = deepest.max(-contact.dist);
            }
        }
        deepest
    }

    /// Signed distance from `point` to the solid's surface: negative inside a piece (minus the
    /// depth of the deepest piece holding it), else the distance to the nearest piece.
    pub fn signed_distance(&self, point: Vec3) -> f32 {
        use parry3d::query::PointQuery;
        // A piece's outermost face plane gives the depth inside it exactly, and a lower bound
        // of the distance outside.
        let outermost = |hull: &SolidHull| {
            hull.planes
                .iter()
                .map(|&(n, d)| n.dot(point) - d)
                .fold(f32::NEG_INFINITY, f32::max)
        };
        let deepest = self
            .hulls
            .iter()
            .map(outermost)
            .filter(|&o| o <= 0.0)
            .map(|o| -o)
            .reduce(f32::max);
        if let Some(depth) = deepest {
            return -depth;
        }
        let mut nearest = f32::INFINITY;
        for hull in &self.hulls {
            if outermost(hull) < nearest {
                nearest = nearest.min(hull.shape.project_local_point(point, false).point.distance(point));
            }
        }
        nearest
    }

    /// Points on the pieces' boundary faces, about `spacing` apart: each face triangle's
    /// corners and, for one larger than `spacing`², a deterministic spread of points in
    /// proportion to its area. A point inside another piece, or on it within half the spacing,
    /// is not on the union's boundary (the faces where decomposed parts meet) and is left out.
    pub fn boundary_samples(&self, spacing: f32) -> Vec<Vec3> {
        let cell = spacing.max(1e-6).powi(2);
        let mut out = Vec::new();
        for (h, hull) in self.hulls.iter().enumerate() {
            let points = hull.shape.points();
            let kept = out.len();
            for face in hull.shape.faces() {
                let first = face.first_vertex_or_edge as usize;
                let ids = &hull.shape.vertices_adj_to_face()[first..first + face.num_vertices_or_edges as usize];
                let a = points[ids[0] as usize];
                for w in ids[1..].windows(2) {
                    let (b, c) = (points[w[0] as usize], points[w[1] as usize]);
                    out.extend([a, b, c]);
                    let area = 0.5 * (b - a).cross(c - a).length();
                    // At most 10^5 points a triangle, whatever the spacing asks.
                    let n = ((area / cell).ceil() as usize).min(100_000);
                    for k in 1..n {
                        // The R2 sequence folded into the triangle: even, and without draws.
                        let (u, v) = (
                            (0.5 + k as f32 * 0.754_877_7) % 1.0,
                            (0.5 + k as f32 * 0.569_840_3) % 1.0,
                        );
                        let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
                        out.push(a + (b - a) * u + (c - a) * v);
                    }
                }
            }
            let mut k = kept;
            for i in kept..out.len() {
                let p = out[i];
                if self
                    .hulls
                    .iter()
                    .enumerate()
                    .all(|(o, other)| o == h || !other.within(p, 0.5 * spacing))
                {
                    out[k] = p;
                    k += 1;
                }
            }
            out.truncate(k);
        }
        out
    }
}

/// At most `max_vertices` of `points`' convex hull vertices: those hull vertices that are
/// farthest along `max_vertices` directions spread evenly over the sphere (a Fibonacci
/// lattice). Their hull lies inside the full hull, within about 2.5% of its radius for 256
/// directions, and costs the GJK queries of refinement and the shake test's contacts a
/// fraction of the full hull's thousands of vertices (a scan's V-HACD part).
pub fn simplify_hull(points: &[Vec3], max_vertices: usize) -> Vec<Vec3> {
    let hull = match ConvexPolyhedron::from_convex_hull(points) {
        Some(hull) if hull.points().len() > max_vertices.max(4) => hull,
        Some(hull) => return hull.points().to_vec(),
        None => return points.to_vec(),
    };
    let vertices = hull.points();
    let n = max_vertices.max(4);
    let golden = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
    let mut chosen: Vec<usize> = (0..n)
        .map(|k| {
            let z = 1.0 - 2.0 * (k as f32 + 0.5) / n as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let direction = Vec3::new(r * (golden * k as f32).cos(), r * (golden * k as f32).sin(), z);
            (0..vertices.len())
                .max_by(|&a, &b| vertices[a].dot(direction).total_cmp(&vertices[b].dot(direction)))
                .expect("a hull has vertices")
        })
        .collect();
    chosen.sort_unstable();
    chosen.dedup();
    chosen.into_iter().map(|i| vertices[i]).collect()
}

/// How closely the physics solid hugs the sampled surface, both ways (m): from the surface
/// points to the solid's boundary, and from points on the solid's boundary to the nearest
/// surface point. A solid fatter than the surface (a convex hull over a concave object, coarse
/// parts) holds grasps off the surface the shape complementarity sees.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SurfaceFit {
    /// 95th percentile of the surface points' distance to the solid's boundary.
    pub surface_to_physics_p95_m: f32,
    /// 95th percentile of the solid boundary's distance to the nearest surface point.
    pub physics_to_surface_p95_m: f32,
    /// The largest of either (the Hausdorff distance, on these samples).
    pub hausdorff_m: f32,
}

impl SurfaceFit {
    /// The larger of the two 95th percentiles, which `object.max_physics_gap_m` bounds.
    pub fn gap_m(&self) -> f32 {
        self.surface_to_physics_p95_m.max(self.physics_to_surface_p95_m)
    }
}

/// [`SurfaceFit`] of `solid` against the surface `mesh` and its samples `cloud`, the solid's
/// boundary sampled every `spacing`. Distances beyond `max_m` count as `max_m`.
pub fn surface_fit(solid: &ObjectSolid, mesh: &TriMesh, cloud: &PointCloud, spacing: f32, max_m: f32) -> SurfaceFit {
    use parry3d::query::PointQuery;
    if solid.is_empty() || cloud.is_empty() {
        return SurfaceFit::default();
    }
    let mut to_physics: Vec<f32> = cloud.points.iter().map(|&p| solid.signed_distance(p).abs()).collect();
    // To the mesh itself where parry takes it (the cloud's spacing would floor every distance),
    // else to the nearest cloud point.
    let surface = parry3d::shape::TriMesh::new(mesh.vertices.clone(), mesh.triangles.clone()).ok();
    let mut to_surface: Vec<f32> = solid
        .boundary_samples(spacing)
        .into_iter()
        .map(|p| match &surface {
            Some(surface) => surface.project_local_point(p, false).point.distance(p).min(max_m),
            None => cloud.nearest_within(p, max_m).map_or(max_m, |(_, d)| d),
        })
        .collect();
    let max = |v: &[f32]| v.iter().copied().fold(0.0f32, f32::max);
    let hausdorff_m = max(&to_physics).max(max(&to_surface)).min(max_m);
    SurfaceFit {
        surface_to_physics_p95_m: percentile(&mut to_physics, 0.95).min(max_m),
        physics_to_surface_p95_m: percentile(&mut to_surface, 0.95),
        hausdorff_m,
    }
}

/// The `q` quantile of `values` (nearest rank), 0 for none; reorders `values`.
fn percentile(values: &mut [f32], q: f32) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let k = ((q * values.len() as f32).ceil() as usize).clamp(1, values.len()) - 1;
    *values.select_nth_unstable_by(k, f32::total_cmp).1
}

impl SolidHull {
    /// Whether `point` lies inside this piece or less than `margin` outside its face planes.
    fn within(&self, point: Vec3, margin: f32) -> bool {
        self.aabb.loosened(margin).contains_local_point(point)
            && self.planes.iter().all(|&(n, d)| n.dot(point) - d < margin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::shape::{Ball, Cuboid};

    /// A closed box mesh of half-side `h` about the origin.
    fn box_mesh(h: f32) -> TriMesh {
        let mut mesh = crate::object::mesh::tests::unit_cube(Vec3::ZERO);
        mesh.vertices.iter_mut().for_each(|v| *v *= 2.0 * h);
        mesh
    }

    /// A 10 cm cube about the origin.
    fn unit_box() -> ObjectSolid {
        ObjectSolid::new(&[box_mesh(0.05).vertices])
    }

    /// Regression: parry gives one face of this part of the YCB skillet lid (222 nearly coplanar
    /// points along one side) a normal that is not the face's. A culling plane through that
    /// face's first vertex had a vertex of the part 0.27 m in front of it, and colliders inside
    /// the part were taken for clear of it (stored grasps 2 to 50 mm deep at 0 mm). Every point
    /// of the part now lies behind every plane, and a ball at the points' centroid, inside the
    /// part, is found as deep as parry's unculled contact query has it.
    #[test]
    fn no_face_plane_cuts_through_its_part() {
        let points = crate::test_support::skillet_lid_part();
        let solid = ObjectSolid::new(std::slice::from_ref(&points));
        let part = &solid.hulls[0];
        for (n, d) in &part.planes {
            let ahead = points.iter().map(|p| n.dot(*p) - d).fold(f32::MIN, f32::max);
            assert!(ahead < 1e-4, "a vertex {ahead} m in front of the plane {n:?}, {d}");
        }
        let centroid = points.iter().copied().sum::<Vec3>() / points.len() as f32;
        let ball = Ball::new(0.005);
        let at = Pose::from_translation(centroid);
        let unculled = parry3d::query::contact(&at, &ball, &Pose::IDENTITY, &part.shape, 0.0)
            .unwrap()
            .expect("the ball is inside the part");
        let depth = solid.depth_of(&ball, &at, centroid, 0.005);
        assert!(
            depth > 0.0 && (depth + unculled.dist).abs() < 1e-6,
            "depth_of {depth}, contact {}",
            -unculled.dist
        );
    }

    #[test]
    fn a_ball_pressed_into_a_face_is_as_deep_as_its_overlap() {
        let solid = unit_box();
        let ball = Ball::new(0.01);
        for overlap in [0.0005f32, 0.002, 0.008] {
            let centre = Vec3::new(0.05 + 0.01 - overlap, 0.0, 0.0);
            let d = solid.depth_of(&ball, &Pose::from_translation(centre), centre, 0.01);
            assert!((d - overlap).abs() < 1e-5, "overlap {overlap}: depth {d}");
        }
        let clear = Vec3::new(0.0605, 0.0, 0.0);
        assert_eq!(solid.depth_of(&ball, &Pose::from_translation(clear), clear, 0.01), 0.0);
    }

    #[test]
    fn a_box_between_surface_points_is_still_found_inside() {
        // A thin plate 4 mm into a face: no face corner is inside it, but the depth is exact.
        let solid = unit_box();
        let plate = Cuboid::new(Vec3::new(0.005, 0.003, 0.003));
        let centre = Vec3::new(0.05 + 0.005 - 0.004, 0.0, 0.0);
        let d = solid.depth_of(&plate, &Pose::from_translation(centre), centre, 0.01);
        assert!((d - 0.004).abs() < 1e-5, "depth {d}");
    }

    #[test]
    fn the_deepest_of_overlapping_pieces_counts_and_distant_pieces_are_skipped() {
        let corners = |c: Vec3, h: f32| -> Vec<Vec3> {
            (0..8)
                .map(|i| {
                    c + Vec3::new(
                        (i & 1) as f32 * 2.0 - 1.0,
                        ((i >> 1) & 1) as f32 * 2.0 - 1.0,
                        ((i >> 2) & 1) as f32 * 2.0 - 1.0,
                    ) * h
                })
                .collect()
        };
        let solid = ObjectSolid::new(&[
            corners(Vec3::ZERO, 0.05),
            corners(Vec3::new(0.05, 0.0, 0.0), 0.02),
            corners(Vec3::new(1.0, 0.0, 0.0), 0.01),
        ]);
        assert_eq!(solid.len(), 3);
        let ball = Ball::new(0.005);
        // 3 mm past the second piece's face at x = 0.07.
        let centre = Vec3::new(0.07 + 0.005 - 0.003, 0.0, 0.0);
        let d = solid.depth_of(&ball, &Pose::from_translation(centre), centre, 0.005);
        assert!((d - 0.003).abs() < 1e-5, "depth {d}");
        assert!((solid.signed_distance(Vec3::new(0.08, 0.0, 0.0)) - 0.01).abs() < 1e-6);
        assert!((solid.signed_distance(Vec3::new(0.0, 0.0, 0.04)) + 0.01).abs() < 1e-6);
    }

    #[test]
    fn a_box_hugs_its_own_surface_and_its_hull_stands_off_a_concave_surface() {
        let solid = unit_box();
        // Points on the box's faces: the fit is exact both ways.
        let on_faces: Vec<Vec3> = solid.boundary_samples(0.005);
        let normals = vec![Vec3::Z; on_faces.len()];
        let mesh = box_mesh(0.05);
        let fit = surface_fit(
            &solid,
            &mesh,
            &PointCloud::new(on_faces.clone(), normals.clone()),
            0.01,
            0.1,
        );
        assert!(fit.gap_m() < 1e-5, "{fit:?}");
        // The same box's surface with its top face pushed 1 cm in: the hull stands 1 cm off the
        // dent (over 5% of the surface), and the top face's samples 1 cm off the surface.
        let dented: Vec<Vec3> = on_faces
            .iter()
            .map(|&p| if p.z > 0.0499 { p - Vec3::Z * 0.01 } else { p })
            .collect();
        let fit = surface_fit(&solid, &mesh, &PointCloud::new(dented, normals), 0.01, 0.1);
        assert!((fit.surface_to_physics_p95_m - 0.01).abs() < 1e-3, "{fit:?}");
        assert!(fit.hausdorff_m >= 0.0099, "{fit:?}");
    }

    #[test]
    fn a_simplified_hull_keeps_few_vertices_inside_and_near_the_full_hull() {
        // 4000 points on a sphere of radius 0.2 m: a hull of about 4000 vertices.
        let n = 4000;
        let golden = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
        let sphere: Vec<Vec3> = (0..n)
            .map(|k| {
                let z = 1.0 - 2.0 * (k as f32 + 0.5) / n as f32;
                let r = (1.0 - z * z).sqrt();
                Vec3::new(
                    r * (golden * k as f32 * 1.37).cos(),
                    r * (golden * k as f32 * 1.37).sin(),
                    z,
                ) * 0.2
            })
            .collect();
        let simple = simplify_hull(&sphere, 256);
        assert!(simple.len() <= 256 && simple.len() >= 128, "{} vertices", simple.len());
        assert!(
            simple.iter().all(|v| sphere.contains(v)),
            "vertices come from the input"
        );
        let solid = ObjectSolid::new(&[simple]);
        let worst = sphere
            .iter()
            .map(|&p| solid.signed_distance(p).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 0.03 * 0.2,
            "the simplified hull stands {worst} m inside the sphere"
        );
        let small = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, Vec3::splat(0.1)];
        assert_eq!(
            simplify_hull(&small, 256).len(),
            4,
            "an interior point is dropped, corners kept"
        );
    }

    /// Regression: where two decomposed parts meet, each part's cut face lies on the other
    /// part, inside the object; counting it as boundary put the apple's two V-HACD parts 36 mm
    /// off its surface. Two boxes sharing a face are one box: no sample on the shared face.
    #[test]
    fn faces_where_parts_meet_are_not_boundary() {
        let half = |x0: f32| -> Vec<Vec3> {
            box_mesh(0.05)
                .vertices
                .iter()
                .map(|v| Vec3::new(x0 + (v.x + 0.05) * 0.5, v.y, v.z))
                .collect()
        };
        let solid = ObjectSolid::new(&[half(-0.05), half(0.0)]);
        let samples = solid.boundary_samples(0.01);
        let on_cut = samples
            .iter()
            .filter(|p| p.x.abs() < 1e-4 && p.y.abs() < 0.045 && p.z.abs() < 0.045)
            .count();
        assert_eq!(on_cut, 0, "{on_cut} samples on the shared face");
        let fit = surface_fit(
            &solid,
            &box_mesh(0.05),
            &PointCloud::new(samples.clone(), vec![Vec3::Z; samples.len()]),
            0.01,
            0.1,
        );
        assert!(fit.gap_m() < 1e-4, "two halves of a box fit the box: {fit:?}");
    }

    #[test]
    fn degenerate_pieces_are_left_out_and_boundary_samples_lie_on_the_faces() {
        let flat = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)];
        assert!(ObjectSolid::new(&[flat]).is_empty());
        let solid = unit_box();
        let samples = solid.boundary_samples(0.01);
        assert!(samples.len() > 6 * 50, "{} samples", samples.len());
        for p in &samples {
            assert!(solid.signed_distance(*p).abs() < 1e-5, "{p} is off the surface");
        }
    }
}
