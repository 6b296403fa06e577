//! Pose and vector aliases shared by every module, and small frame helpers.
//!
//! Geometry runs in `f32` with the glam types parry and rapier use; metrics run in `f64`.

pub use glam::{DVec3, Quat, Vec3};
pub use parry3d::math::Pose;

/// The skew-symmetric matrix `[p]x` such that `[p]x v = p x v`.
pub fn skew(p: DVec3) -> glam::DMat3 {
    glam::DMat3::from_cols(
        DVec3::new(0.0, p.z, -p.y),
        DVec3::new(-p.z, 0.0, p.x),
        DVec3::new(p.y, -p.x, 0.0),
    )
}

/// A unit vector perpendicular to `v` (which need not be normalised), chosen deterministically.
pub fn any_perpendicular(v: Vec3) -> Vec3 {
    let helper = if v.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    v.cross(helper).normalize()
}

/// The rotation whose columns are the given orthonormal axes.
pub fn rotation_from_axes(x: Vec3, y: Vec3, z: Vec3) -> Quat {
    Quat::from_mat3(&glam::Mat3::from_cols(x, y, z)).normalize()
}

/// URDF `rpy` (fixed-axis roll about x, then pitch about y, then yaw about z) as a quaternion.
pub fn quat_from_rpy(roll: f32, pitch: f32, yaw: f32) -> Quat {
    Quat::from_rotation_z(yaw) * Quat::from_rotation_y(pitch) * Quat::from_rotation_x(roll)
}

/// One plane per face of `hull` (outward unit normal, offset): the supporting plane along the
/// face's normal, so that every point of the hull lies behind or on it. For a well-formed face it
/// is the face's own plane. parry can give a face of nearly coplanar points a normal that is not
/// the face's (one part of the YCB skillet lid at 0.4 m had a face with a hull vertex 0.27 m in
/// front of its plane); a plane through that face's first vertex then cut through the hull, and
/// a test that culled by it took colliders 30 mm inside the part for clear of it.
pub fn supporting_face_planes(hull: &parry3d::shape::ConvexPolyhedron) -> Vec<(Vec3, f32)> {
    let points = hull.points();
    hull.faces()
        .iter()
        .map(|f| {
            let offset = points
                .iter()
                .map(|p| f.normal.dot(*p))
                .fold(f32::NEG_INFINITY, f32::max);
            (f.normal, offset)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every hull point lies behind or on every plane, and a face's plane passes through the
    /// face's own vertices (the hull of a seeded random cloud and of a cube).
    #[test]
    fn supporting_face_planes_hold_the_hull_and_touch_their_faces() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let cloud: Vec<Vec3> = (0..200)
            .map(|_| {
                Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.1..0.1),
                )
            })
            .collect();
        let cube: Vec<Vec3> = (0..8)
            .map(|k| Vec3::new((k & 1) as f32, ((k >> 1) & 1) as f32, ((k >> 2) & 1) as f32))
            .collect();
        for (case, points) in [("random cloud", cloud), ("cube", cube)] {
            let hull = parry3d::shape::ConvexPolyhedron::from_convex_hull(&points).expect("a hull");
            let planes = supporting_face_planes(&hull);
            assert_eq!(planes.len(), hull.faces().len(), "{case}");
            for ((n, d), face) in planes.iter().zip(hull.faces()) {
                for p in hull.points() {
                    assert!(n.dot(*p) <= d + 1e-6, "{case}: a hull point in front of a plane");
                }
                let first = hull.vertices_adj_to_face()[face.first_vertex_or_edge as usize] as usize;
                assert!(
                    (n.dot(hull.points()[first]) - d).abs() < 1e-5,
                    "{case}: a plane off its face"
                );
            }
        }
    }

    #[test]
    fn skew_matches_cross_product() {
        let p = DVec3::new(1.0, -2.0, 3.0);
        let v = DVec3::new(0.5, 4.0, -1.0);
        assert!((skew(p) * v - p.cross(v)).length() < 1e-12);
    }

    #[test]
    fn rpy_yaw_only_rotates_x_to_y() {
        let q = quat_from_rpy(0.0, 0.0, std::f32::consts::FRAC_PI_2);
        assert!((q * Vec3::X - Vec3::Y).length() < 1e-6);
    }

    #[test]
    fn rpy_applies_roll_before_yaw() {
        // roll 90 deg maps y to z; the following yaw about world z leaves z alone.
        let q = quat_from_rpy(std::f32::consts::FRAC_PI_2, 0.0, std::f32::consts::FRAC_PI_2);
        assert!((q * Vec3::Y - Vec3::Z).length() < 1e-6);
    }

    #[test]
    fn perpendicular_is_unit_and_orthogonal() {
        for v in [Vec3::X, Vec3::Y, Vec3::new(0.3, -0.2, 0.9)] {
            let p = any_perpendicular(v);
            assert!((p.length() - 1.0).abs() < 1e-6 && p.dot(v).abs() < 1e-6, "case {v:?}");
        }
    }
}
