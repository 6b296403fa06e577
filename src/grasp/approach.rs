//! Stage 5: slide the C-shape along its approach axis until it touches the object.

use super::c_shape::collides;
use crate::hand::CShapeConfig;
use crate::math::{Pose, Vec3};
use crate::object::PointCloud;

/// The result of an approach: the last pose that does not collide and how far it travelled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approach {
    pub world_from_c: Pose,
    pub travel_m: f32,
    /// False when the travel limit stopped the approach before any contact.
    pub touched: bool,
}

/// Moves the C-shape from `start` along its +x in steps of `step` until the next step would
/// collide (or `max_travel` is reached); `start` must not collide.
pub fn approach(config: &CShapeConfig, start: &Pose, cloud: &PointCloud, step: f32, max_travel: f32) -> Approach {
    let axis = start.rotation * Vec3::X;
    let mut travel = 0.0;
    loop {
        let next = travel + step;
        if next > max_travel {
            return Approach {
                world_from_c: pose_at(start, axis, travel),
                travel_m: travel,
                touched: false,
            };
        }
        if collides(config, &pose_at(start, axis, next), cloud) {
            return Approach {
                world_from_c: pose_at(start, axis, travel),
                travel_m: travel,
                touched: true,
            };
        }
        travel = next;
    }
}

fn pose_at(start: &Pose, axis: Vec3, travel: f32) -> Pose {
    Pose::from_parts(start.translation + axis * travel, start.rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::c_shape::world_from_c_shape;

    /// A sphere of radius `r` sampled densely.
    fn sphere_cloud(r: f32) -> PointCloud {
        let mut points = Vec::new();
        let n = 80;
        for i in 0..n {
            for j in 0..2 * n {
                let (t, p) = (
                    std::f32::consts::PI * (i as f32 + 0.5) / n as f32,
                    std::f32::consts::PI * j as f32 / n as f32,
                );
                points.push(r * Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()));
            }
        }
        let normals = points.iter().map(|p| p.normalize()).collect();
        PointCloud::new(points, normals)
    }

    #[test]
    fn stops_within_one_step_of_first_contact() {
        let cloud = sphere_cloud(0.05);
        let config = CShapeConfig {
            inner_radius: 0.03,
            outer_radius: 0.06,
            width: 0.06,
            opening_deg: 180.0,
            preshape: 0.0,
        };
        let start = world_from_c_shape(Vec3::new(0.0, 0.0, 0.05), Vec3::Z, 0.0);
        assert!(!collides(&config, &start, &cloud));
        let step = 0.002;
        let a = approach(&config, &start, &cloud, step, 0.2);
        assert!(a.touched);
        assert!(!collides(&config, &a.world_from_c, &cloud), "final pose collides");
        let one_more = Pose::from_parts(
            a.world_from_c.translation + start.rotation * Vec3::X * step,
            start.rotation,
        );
        assert!(collides(&config, &one_more, &cloud), "one more step should collide");
        // By hand: the arm ends (rho in [0.03, 0.06] at the C's mid-plane) meet the sphere when
        // the centre is sqrt(0.05^2 - 0.03^2) = 0.04 m from the sphere centre: travel ~0.01 m.
        assert!((a.travel_m - 0.01).abs() <= step + 1e-3, "travel {}", a.travel_m);
    }

    #[test]
    fn travel_limit_stops_a_free_approach() {
        let cloud = PointCloud::new(vec![Vec3::new(10.0, 0.0, 0.0)], vec![Vec3::X]);
        let config = CShapeConfig {
            inner_radius: 0.03,
            outer_radius: 0.06,
            width: 0.06,
            opening_deg: 180.0,
            preshape: 0.0,
        };
        let a = approach(&config, &Pose::IDENTITY, &cloud, 0.01, 0.05);
        assert!(!a.touched);
        assert!((a.travel_m - 0.05).abs() < 1e-5);
    }
}
