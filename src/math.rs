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

#[cfg(test)]
mod tests {
    use super::*;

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
