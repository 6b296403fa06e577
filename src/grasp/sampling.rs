//! Stage 2's side split: which cloud points belong to the right or the left hand's side.

use crate::hand::Side;
use crate::math::Vec3;
use crate::params::{in_range_int, ParamResult};
use serde::{Deserialize, Serialize};

/// True when `p` lies on `side`'s half: positive coordinate on `axis` for the right hand,
/// negative for the left (points on the plane belong to neither).
#[inline]
pub fn on_side(p: Vec3, axis: usize, side: Side) -> bool {
    match side {
        Side::Right => p[axis] > 0.0,
        Side::Left => p[axis] < 0.0,
    }
}

/// The cloud indices of one side, ascending.
pub fn side_indices(points: &[Vec3], axis: usize, side: Side) -> Vec<u32> {
    (0..points.len() as u32)
        .filter(|&i| on_side(points[i as usize], axis, side))
        .collect()
}

/// Axis that splits the object into a right (positive) and a left (negative) half.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// Index of the axis in a vector.
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// Stage 2, sample_points.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SamplePointsParams {
    /// Samples per side whose C-shape fits (stage 4): points are drawn until this many fit.
    pub points_per_side: u32,
    /// Draw budget per wanted sample: at most `points_per_side * max_draws_per_point` points
    /// are drawn per side (1: one draw per sample, no redraw; the published code allows 500).
    pub max_draws_per_point: u32,
    /// Axis splitting right (positive side) from left.
    pub split_axis: Axis,
}

impl Default for SamplePointsParams {
    fn default() -> Self {
        Self {
            points_per_side: 64,
            max_draws_per_point: 20,
            split_axis: Axis::Y,
        }
    }
}

impl SamplePointsParams {
    /// Checks every value's range; the message names the key (`sample_points.*`).
    pub fn validate(&self) -> ParamResult {
        in_range_int("sample_points.points_per_side", self.points_per_side, 1, 100_000)?;
        in_range_int(
            "sample_points.max_draws_per_point",
            self.max_draws_per_point,
            1,
            100_000,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_by_sign_with_the_plane_in_neither() {
        let points = [
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.0, -1.0, 0.0),
            Vec3::ZERO,
            Vec3::new(0.0, 2.0, -3.0),
        ];
        assert_eq!(side_indices(&points, 1, Side::Right), vec![0, 3]);
        assert_eq!(side_indices(&points, 1, Side::Left), vec![1]);
        assert_eq!(side_indices(&points, 2, Side::Left), vec![3]);
    }
}
