//! Stage 2's side split: which cloud points belong to the right or the left hand's side.

use crate::hand::Side;
use crate::math::Vec3;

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
