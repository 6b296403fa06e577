//! The C-shape hand proxy: a cylindrical shell sector, its placement at a surface point, and
//! the object points it collides with or encloses.

use crate::hand::CShapeConfig;
use crate::math::{any_perpendicular, rotation_from_axes, Pose, Quat, Vec3};
use crate::object::PointCloud;

/// The C-shape frame: origin on the C's axis, x the approach direction (the C's open mouth
/// faces +x, toward the object), z the C's axis (its width direction), y = z cross x.
/// The palm frame of a hand has the same axes, with its origin at the back of the inner
/// surface, `inner_radius` behind the C's origin.
pub fn world_from_c_shape(point: Vec3, outward_normal: Vec3, rotation_rad: f32) -> Pose {
    let x = -outward_normal.normalize();
    let z = Quat::from_axis_angle(x, rotation_rad) * any_perpendicular(x);
    let y = z.cross(x);
    Pose::from_parts(point, rotation_from_axes(x, y, z))
}

/// The palm frame that the C-shape at `world_from_c` stands for.
pub fn world_from_palm(world_from_c: &Pose, config: &CShapeConfig) -> Pose {
    *world_from_c * Pose::from_translation(Vec3::new(-config.inner_radius, 0.0, 0.0))
}

/// True when `p` (C frame) lies strictly inside the shell: between the radii, between the end
/// faces, and outside the opening gap centred on +x.
#[inline]
pub fn shell_contains(config: &CShapeConfig, p: Vec3) -> bool {
    if p.z.abs() >= 0.5 * config.width {
        return false;
    }
    let rho_sq = p.x * p.x + p.y * p.y;
    if rho_sq <= config.inner_radius * config.inner_radius || rho_sq >= config.outer_radius * config.outer_radius {
        return false;
    }
    // Angle from +x; the gap covers |phi| < opening / 2.
    let phi = p.y.atan2(p.x).abs();
    phi > 0.5 * config.opening_deg.to_radians()
}

/// True when `p` (C frame) is enclosed: inside the outer radius and between the end faces.
#[inline]
pub fn encloses(config: &CShapeConfig, p: Vec3) -> bool {
    p.z.abs() <= 0.5 * config.width && p.x * p.x + p.y * p.y <= config.outer_radius * config.outer_radius
}

/// Radius of the sphere about the C's origin that contains the whole C-shape.
fn bounding_radius(config: &CShapeConfig) -> f32 {
    (config.outer_radius.powi(2) + (0.5 * config.width).powi(2)).sqrt()
}

/// True when any cloud point lies inside the shell at `world_from_c`.
pub fn collides(config: &CShapeConfig, world_from_c: &Pose, cloud: &PointCloud) -> bool {
    let mut hit = false;
    cloud.for_each_within(world_from_c.translation, bounding_radius(config), |i| {
        hit = hit || shell_contains(config, world_from_c.inverse_transform_point(cloud.points[i]));
    });
    hit
}

/// Indices (ascending) of the cloud points the C-shape at `world_from_c` encloses.
pub fn enclosed_points(config: &CShapeConfig, world_from_c: &Pose, cloud: &PointCloud) -> Vec<u32> {
    let mut out = Vec::new();
    cloud.for_each_within(world_from_c.translation, bounding_radius(config), |i| {
        if encloses(config, world_from_c.inverse_transform_point(cloud.points[i])) {
            out.push(i as u32);
        }
    });
    out.sort_unstable();
    out
}

/// The first configuration (in profile order) and rotation (in schedule order) whose C-shape,
/// centred at the surface point, collides with no object point: `(config index, rotation rad)`.
pub fn fit(
    configs: &[CShapeConfig],
    rotations_rad: &[f32],
    point: Vec3,
    normal: Vec3,
    cloud: &PointCloud,
) -> Option<(usize, f32)> {
    for (k, config) in configs.iter().enumerate() {
        for &r in rotations_rad {
            if !collides(config, &world_from_c_shape(point, normal, r), cloud) {
                return Some((k, r));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> CShapeConfig {
        CShapeConfig {
            inner_radius: 0.03,
            outer_radius: 0.06,
            width: 0.08,
            opening_deg: 180.0,
            preshape: 0.0,
        }
    }

    #[test]
    fn containment_on_constructed_points() {
        let c = config();
        let cases = [
            (Vec3::new(-0.045, 0.0, 0.0), true, "back of the shell"),
            (Vec3::new(-0.03, 0.03, 0.0), true, "upper arm, between radii"),
            (Vec3::new(0.045, 0.0, 0.0), false, "in the mouth gap"),
            (Vec3::new(0.001, 0.045, 0.0), false, "just inside the 180 deg gap"),
            (Vec3::new(-0.001, 0.045, 0.0), true, "just outside the gap"),
            (Vec3::new(-0.01, 0.0, 0.0), false, "inside the inner radius"),
            (Vec3::new(-0.07, 0.0, 0.0), false, "beyond the outer radius"),
            (Vec3::new(-0.045, 0.0, 0.041), false, "beyond an end face"),
        ];
        for (p, inside, case) in cases {
            assert_eq!(shell_contains(&c, p), inside, "{case}: {p:?}");
        }
        let narrow = CShapeConfig { opening_deg: 90.0, ..c };
        assert!(
            shell_contains(&narrow, Vec3::new(0.001, 0.045, 0.0)),
            "90 deg gap leaves the side closed"
        );
    }

    #[test]
    fn enclosure_is_the_outer_cylinder_between_end_faces() {
        let c = config();
        assert!(encloses(&c, Vec3::new(0.05, 0.0, 0.03)));
        assert!(encloses(&c, Vec3::ZERO));
        assert!(!encloses(&c, Vec3::new(0.0, 0.061, 0.0)));
        assert!(!encloses(&c, Vec3::new(0.0, 0.0, 0.05)));
    }

    #[test]
    fn frame_is_right_handed_with_x_against_the_normal() {
        for r in [0.0f32, 0.7, 2.0] {
            let f = world_from_c_shape(Vec3::ONE, Vec3::new(0.0, 1.0, 0.0), r);
            let (x, y, z) = (f.rotation * Vec3::X, f.rotation * Vec3::Y, f.rotation * Vec3::Z);
            assert!((x - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-6, "rotation {r}");
            assert!((x.cross(y) - z).length() < 1e-5, "rotation {r}");
        }
        let a = world_from_c_shape(Vec3::ZERO, Vec3::Z, 0.0).rotation * Vec3::Z;
        let b = world_from_c_shape(Vec3::ZERO, Vec3::Z, std::f32::consts::FRAC_PI_2).rotation * Vec3::Z;
        assert!(
            a.dot(b).abs() < 1e-6,
            "90 deg about the normal turns the C's axis by 90 deg"
        );
    }

    #[test]
    fn palm_sits_inner_radius_behind_the_c_centre() {
        let c = config();
        let f = world_from_c_shape(Vec3::ZERO, Vec3::Z, 0.0);
        let palm = world_from_palm(&f, &c);
        assert!((palm.translation - Vec3::new(0.0, 0.0, 0.03)).length() < 1e-6);
    }

    #[test]
    fn thin_plate_fits_a_c_whose_axis_runs_along_it() {
        // A plate in the x-y plane (z in [-0.005, 0.005]) seen from its +x edge: normal +x.
        let mut points = Vec::new();
        for i in 0..60 {
            for j in -20..=20 {
                for z in [-0.005f32, 0.005] {
                    points.push(Vec3::new(-(i as f32) * 0.002, j as f32 * 0.004, z));
                }
            }
        }
        let normals = vec![Vec3::X; points.len()];
        let cloud = PointCloud::new(points, normals);
        // With a 90 deg mouth the C axis must lie in the plate (along y): the other rotation
        // puts the shell's front arms in the plate's plane. (A 180 deg mouth takes either.)
        let narrow = CShapeConfig {
            opening_deg: 90.0,
            ..config()
        };
        let fit = fit(
            &[narrow],
            &[0.0, std::f32::consts::FRAC_PI_2],
            Vec3::ZERO,
            Vec3::X,
            &cloud,
        );
        let (k, r) = fit.expect("some rotation fits");
        let axis = world_from_c_shape(Vec3::ZERO, Vec3::X, r).rotation * Vec3::Z;
        assert_eq!(k, 0);
        assert!(axis.y.abs() > 0.99, "C axis {axis:?} should run along the plate's edge");
    }
}
