//! Stage 5: slide the C-shape along its approach axis (candidate z) until it touches the
//! object, then count the points it encloses.

use super::c_shape::CShape;
use crate::math::{Pose, Vec3};
use crate::object::PointCloud;
use crate::params::{in_range, in_range_int, ParamResult};
use serde::{Deserialize, Serialize};

/// The result of an approach: the last pose that does not collide and how far it travelled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approach {
    pub world_from_candidate: Pose,
    pub travel_m: f32,
}

/// Moves the candidate from `start` along its +z in steps of `step` until the next step would
/// collide with the cloud, and returns the last free pose (the published `push_forward`: the
/// collision step is taken back). `max_travel` bounds the travel; without it the approach stops
/// once the C-shape has passed the whole cloud, where no later step can collide. It never takes
/// more than `max_steps` steps.
pub fn approach(
    shape: &CShape,
    start: &Pose,
    cloud: &PointCloud,
    step: f32,
    max_travel: Option<f32>,
    max_steps: u64,
) -> Approach {
    let axis = start.rotation * Vec3::Z;
    let limit = max_travel.unwrap_or_else(|| travel_past_cloud(shape, start, cloud));
    let steps = ((limit / step).floor().max(0.0) as u64).min(max_steps);
    let mut travel = 0.0;
    for k in 1..=steps {
        let next = k as f32 * step;
        if shape.collides(&pose_at(start, axis, next), cloud, |_| true) {
            break;
        }
        travel = next;
    }
    Approach {
        world_from_candidate: pose_at(start, axis, travel),
        travel_m: travel,
    }
}

/// A travel after which the C-shape's bounding sphere lies beyond the cloud's.
fn travel_past_cloud(shape: &CShape, start: &Pose, cloud: &PointCloud) -> f32 {
    let (centre, radius) = cloud.bounding_sphere();
    let reach = (shape.outer_radius.powi(2) + shape.half_width.powi(2)).sqrt() + shape.centre_z.abs();
    start.translation.distance(centre) + radius + reach
}

fn pose_at(start: &Pose, axis: Vec3, travel: f32) -> Pose {
    Pose::from_parts(start.translation + axis * travel, start.rotation)
}

/// Stage 5, approach.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ApproachParams {
    /// Distance moved per approach step (m).
    pub step_m: f32,
    /// Longest approach travel (m); unset: no limit, the approach ends once the C-shape has
    /// passed the whole object (the published code).
    pub max_travel_m: Option<f32>,
    /// Candidates enclosing fewer object points are rejected (paper 1000, published code 200).
    pub min_enclosed: u32,
}

impl Default for ApproachParams {
    fn default() -> Self {
        Self {
            step_m: 0.005,
            max_travel_m: None,
            min_enclosed: 200,
        }
    }
}

impl ApproachParams {
    /// Checks every value's range; the message names the key (`approach.*`).
    pub fn validate(&self) -> ParamResult {
        in_range("approach.step_m", self.step_m, 1e-5, 0.1)?;
        if let Some(t) = self.max_travel_m {
            in_range("approach.max_travel_m", t, 1e-3, 100.0)?;
        }
        in_range_int("approach.min_enclosed", self.min_enclosed, 0, 10_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::c_shape::{world_from_candidate, CShapeModel};
    use crate::grasp::local_frame::LocalFrame;
    use crate::hand::CShapeConfig;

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

    fn top_frame() -> LocalFrame {
        LocalFrame {
            normal: Vec3::Z,
            curvature_axis: Vec3::Y,
            binormal: Vec3::X,
        }
    }

    #[test]
    fn stops_one_step_before_the_first_collision_on_a_small_ball() {
        // A 2 cm ball fits the 5 cm slot of the most closed published RH8D C and then the
        // hollow inside the inner radius. The C slides on until the ball meets the inner
        // surface at the palm, which starts 0.04 behind the ball's top: travel 0.04.
        let cloud = sphere_cloud(0.01);
        let shape = CShape::new(
            &CShapeConfig::published(0.025, 0.067, 0.09, 0.0, 0.4),
            CShapeModel::Published,
        );
        let start = world_from_candidate(Vec3::new(0.0, 0.0, 0.01), &top_frame(), 0.0);
        assert!(!shape.collides(&start, &cloud, |_| true));
        let step = 0.001;
        let a = approach(&shape, &start, &cloud, step, None, u64::MAX);
        assert!(
            !shape.collides(&a.world_from_candidate, &cloud, |_| true),
            "final pose collides"
        );
        let one_more = pose_at(&a.world_from_candidate, Vec3::NEG_Z, step);
        assert!(
            shape.collides(&one_more, &cloud, |_| true),
            "one more step should collide"
        );
        assert!((a.travel_m - 0.04).abs() <= step + 1e-4, "travel {}", a.travel_m);
    }

    #[test]
    fn without_a_limit_a_free_approach_ends_past_the_cloud() {
        let cloud = PointCloud::new(vec![Vec3::new(10.0, 0.0, 0.0)], vec![Vec3::X]);
        let shape = CShape::new(
            &CShapeConfig::published(0.03, 0.06, 0.06, 0.0, 0.0),
            CShapeModel::Published,
        );
        let a = approach(&shape, &Pose::IDENTITY, &cloud, 0.5, None, u64::MAX);
        assert!(a.travel_m >= 10.0, "travel {} should reach the far point", a.travel_m);
        let limited = approach(&shape, &Pose::IDENTITY, &cloud, 0.01, Some(0.05), u64::MAX);
        let capped = approach(&shape, &Pose::IDENTITY, &cloud, 0.01, None, 3);
        assert!(
            (capped.travel_m - 0.03).abs() < 1e-5,
            "step cap: travel {}",
            capped.travel_m
        );
        assert!((limited.travel_m - 0.05).abs() < 1e-5, "travel {}", limited.travel_m);
    }
}
