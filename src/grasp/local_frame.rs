//! Stage 3's local frame at a surface point, from the normals around it (the published
//! `FrameEstimator`): eigenvectors of `NᵀN` over the normals within a radius.

use crate::math::Vec3;
use crate::object::PointCloud;
use crate::params::{in_range, in_range_int, ParamResult};
use nalgebra::{Matrix3, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The local frame at a surface point: a right-handed `(binormal, curvature_axis, normal)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalFrame {
    /// Outward normal: eigenvector of `NᵀN` for its largest eigenvalue, turned to agree with the
    /// mean of the neighbours' normals.
    pub normal: Vec3,
    /// Direction of least curvature: eigenvector for the smallest eigenvalue.
    pub curvature_axis: Vec3,
    /// `curvature_axis × normal`, the direction of greatest curvature.
    pub binormal: Vec3,
}

/// The local frame at `point` from the normals of the (at most `max_neighbours` nearest) cloud
/// points within `radius`. With no neighbour, or a degenerate neighbourhood whose normals
/// cancel, the frame is built around `fallback_normal`.
pub fn local_frame(
    cloud: &PointCloud,
    point: Vec3,
    radius: f32,
    max_neighbours: usize,
    fallback_normal: Vec3,
) -> LocalFrame {
    let mut near: Vec<(f32, u32)> = Vec::new();
    cloud.for_each_within(point, radius, |i| {
        near.push((cloud.points[i].distance_squared(point), i as u32))
    });
    if near.len() > max_neighbours {
        near.select_nth_unstable_by(max_neighbours, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        near.truncate(max_neighbours);
    }
    frame_from_normals(near.iter().map(|&(_, i)| cloud.normals[i as usize]), fallback_normal)
}

/// The frame from a set of unit normals (see [`local_frame`]).
pub fn frame_from_normals(normals: impl Iterator<Item = Vec3>, fallback_normal: Vec3) -> LocalFrame {
    let mut correlation = Matrix3::<f64>::zeros();
    let mut sum = glam::DVec3::ZERO;
    for n in normals {
        let n = n.as_dvec3();
        sum += n;
        let v = nalgebra::Vector3::new(n.x, n.y, n.z);
        correlation += v * v.transpose();
    }
    let mean = sum.try_normalize().unwrap_or(fallback_normal.as_dvec3());
    let eigen = SymmetricEigen::new(correlation);
    let order = |pick: fn(f64, f64) -> bool| {
        (1..3).fold(0, |k, i| {
            if pick(eigen.eigenvalues[i], eigen.eigenvalues[k]) {
                i
            } else {
                k
            }
        })
    };
    let column = |k: usize| {
        let c = eigen.eigenvectors.column(k);
        glam::DVec3::new(c[0], c[1], c[2])
    };
    let (largest, smallest) = (order(|a, b| a > b), order(|a, b| a < b));
    if eigen.eigenvalues[largest] <= 0.0 || largest == smallest {
        return frame_about(mean.as_vec3());
    }
    let mut normal = column(largest);
    if normal.dot(mean) < 0.0 {
        normal = -normal;
    }
    let curvature_axis = column(smallest);
    let binormal = curvature_axis.cross(normal);
    LocalFrame {
        normal: normal.as_vec3().normalize(),
        curvature_axis: curvature_axis.as_vec3().normalize(),
        binormal: binormal.as_vec3().normalize(),
    }
}

/// A frame about `normal` alone, for neighbourhoods with no usable spread of normals.
fn frame_about(normal: Vec3) -> LocalFrame {
    let normal = normal.try_normalize().unwrap_or(Vec3::Z);
    let curvature_axis = crate::math::any_perpendicular(normal);
    LocalFrame {
        normal,
        curvature_axis,
        binormal: curvature_axis.cross(normal),
    }
}

/// Stage 3, orient.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OrientParams {
    /// Radius of the neighbourhood whose normals give the local frame (m).
    pub normal_radius_m: f32,
    /// At most this many nearest neighbours within the radius are used (the published 1000).
    pub max_neighbours: u32,
}

impl Default for OrientParams {
    fn default() -> Self {
        Self {
            normal_radius_m: 0.02,
            max_neighbours: 1000,
        }
    }
}

impl OrientParams {
    /// Checks every value's range; the message names the key (`orient.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("orient.normal_radius_m", self.normal_radius_m, 1e-4, 0.5)?;
        in_range_int("orient.max_neighbours", self.max_neighbours, 1, 1_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a horizontal cylinder of radius `r` along x, outward normals.
    fn cylinder_cloud(r: f32) -> PointCloud {
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in -20..=20 {
            for k in 0..90 {
                let a = k as f32 * std::f32::consts::TAU / 90.0;
                let n = Vec3::new(0.0, a.cos(), a.sin());
                points.push(Vec3::new(i as f32 * 0.003, 0.0, 0.0) + r * n);
                normals.push(n);
            }
        }
        PointCloud::new(points, normals)
    }

    #[test]
    fn cylinder_frame_has_curvature_axis_along_the_cylinder() {
        let cloud = cylinder_cloud(0.03);
        let top = Vec3::new(0.0, 0.0, 0.03);
        let f = local_frame(&cloud, top, 0.02, 1000, Vec3::Z);
        assert!((f.normal - Vec3::Z).length() < 1e-3, "normal {:?}", f.normal);
        assert!(
            f.curvature_axis.x.abs() > 0.999,
            "curvature axis {:?}",
            f.curvature_axis
        );
        assert!(f.binormal.y.abs() > 0.999, "binormal {:?}", f.binormal);
        assert!(
            (f.curvature_axis.cross(f.normal) - f.binormal).length() < 1e-5,
            "right-handed"
        );
    }

    #[test]
    fn normal_is_oriented_with_the_mean_normal() {
        // NᵀN cannot tell n from -n: the mean normal decides.
        let up = vec![
            Vec3::new(0.1, 0.0, 1.0).normalize(),
            Vec3::new(-0.1, 0.0, 1.0).normalize(),
        ];
        let f = frame_from_normals(up.iter().copied(), Vec3::Z);
        assert!(f.normal.z > 0.99, "{:?}", f.normal);
        let down: Vec<Vec3> = up.iter().map(|n| -*n).collect();
        let g = frame_from_normals(down.iter().copied(), Vec3::Z);
        assert!(g.normal.z < -0.99, "{:?}", g.normal);
        assert!(
            f.curvature_axis.y.abs() > 0.99,
            "least curvature along y: {:?}",
            f.curvature_axis
        );
    }

    #[test]
    fn frame_rolls_with_the_geometry_not_the_axes() {
        // The same cylinder turned 30 deg about z: the curvature axis turns with it.
        let cloud = cylinder_cloud(0.03);
        let turn = crate::math::Quat::from_rotation_z(0.5236);
        let turned = PointCloud::new(
            cloud.points.iter().map(|p| turn * *p).collect(),
            cloud.normals.iter().map(|n| turn * *n).collect(),
        );
        let f = local_frame(&turned, Vec3::new(0.0, 0.0, 0.03), 0.02, 1000, Vec3::Z);
        assert!(
            f.curvature_axis.dot(turn * Vec3::X).abs() > 0.999,
            "{:?}",
            f.curvature_axis
        );
    }

    #[test]
    fn neighbourhood_is_capped_at_the_nearest_points() {
        // Near points face +z; far ones (still within the radius) face +x. With a cap that
        // keeps only the near ones, the normal is +z.
        let mut points = vec![Vec3::ZERO; 4];
        let mut normals = vec![Vec3::Z; 4];
        for k in 0..10 {
            points.push(Vec3::new(0.015, 0.0, k as f32 * 1e-4));
            normals.push(Vec3::X);
        }
        let cloud = PointCloud::new(points, normals);
        let capped = local_frame(&cloud, Vec3::ZERO, 0.02, 4, Vec3::Z);
        assert!((capped.normal - Vec3::Z).length() < 1e-5, "{:?}", capped.normal);
        let all = local_frame(&cloud, Vec3::ZERO, 0.02, 1000, Vec3::Z);
        assert!(all.normal.x > 0.9, "uncapped, the x normals dominate: {:?}", all.normal);
    }

    #[test]
    fn empty_neighbourhood_falls_back_to_the_given_normal() {
        let cloud = PointCloud::new(vec![Vec3::new(5.0, 0.0, 0.0)], vec![Vec3::X]);
        let f = local_frame(&cloud, Vec3::ZERO, 0.02, 1000, Vec3::Y);
        assert_eq!(f.normal, Vec3::Y);
        assert!(f.curvature_axis.dot(f.normal).abs() < 1e-6);
    }

    /// The frames at mirror-image points (y -> -y) mirror: normal and curvature axis alike, so
    /// the left side's candidate at rotation -θ is the mirror image of the right side's at θ
    /// (issue 13, item 6: the frames are not where a one-sided asymmetry comes from).
    #[test]
    fn frame_at_a_mirrored_point_is_the_mirror_image() {
        let (a, b, c) = (0.06f32, 0.035f32, 0.02f32);
        let tilt = glam::Quat::from_rotation_y(0.4);
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        for i in 1..60 {
            for k in 0..120 {
                let (th, ph) = (
                    std::f32::consts::PI * i as f32 / 60.0,
                    std::f32::consts::TAU * k as f32 / 120.0,
                );
                let p = Vec3::new(a * th.sin() * ph.cos(), b * th.sin() * ph.sin(), c * th.cos());
                points.push(tilt * p);
                normals.push(tilt * Vec3::new(p.x / (a * a), p.y / (b * b), p.z / (c * c)).normalize());
            }
        }
        let cloud = PointCloud::new(points.clone(), normals);
        let mirror = |v: Vec3| Vec3::new(v.x, -v.y, v.z);
        for p in points.iter().filter(|p| p.y > 0.005) {
            let right = local_frame(&cloud, *p, 0.01, 64, Vec3::Z);
            let left = local_frame(&cloud, mirror(*p), 0.01, 64, Vec3::Z);
            assert!(left.normal.dot(mirror(right.normal)) > 0.99, "normal at {p:?}");
            assert!(
                left.curvature_axis.dot(mirror(right.curvature_axis)) > 0.0,
                "curvature axis at {p:?}"
            );
        }
    }
}
