//! The object's surface point cloud with outward normals and a k-d tree over it.

use crate::math::Vec3;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;

type Tree = ImmutableKdTree<f32, u32, 3, 32>;

/// Surface points with unit outward normals, indexed for nearest and radius queries.
pub struct PointCloud {
    pub points: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    tree: Tree,
}

impl std::fmt::Debug for PointCloud {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PointCloud({} points)", self.points.len())
    }
}

impl PointCloud {
    /// Builds the index over `points` (same length as `normals`).
    pub fn new(points: Vec<Vec3>, normals: Vec<Vec3>) -> Self {
        assert_eq!(points.len(), normals.len(), "one normal per point");
        let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let tree = Tree::new_from_slice(&coords);
        Self {
            points,
            normals,
            tree,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point's index and distance, if any point lies within `max_distance`.
    #[inline]
    pub fn nearest_within(&self, query: Vec3, max_distance: f32) -> Option<(usize, f32)> {
        if self.points.is_empty() {
            return None;
        }
        let n = self.tree.nearest_one::<SquaredEuclidean>(&query.to_array());
        (n.distance <= max_distance * max_distance).then(|| (n.item as usize, n.distance.sqrt()))
    }

    /// Calls `f` with the index of every point within `radius` of `centre`, in no order.
    #[inline]
    pub fn for_each_within(&self, centre: Vec3, radius: f32, mut f: impl FnMut(usize)) {
        if self.points.is_empty() {
            return;
        }
        for n in self
            .tree
            .within_unsorted::<SquaredEuclidean>(&centre.to_array(), radius * radius)
        {
            f(n.item as usize);
        }
    }

    /// Indices of every point within `radius` of `centre`, sorted ascending (deterministic).
    pub fn indices_within(&self, centre: Vec3, radius: f32) -> Vec<usize> {
        let mut out = Vec::new();
        self.for_each_within(centre, radius, |i| out.push(i));
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> PointCloud {
        let mut points = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                points.push(Vec3::new(i as f32 * 0.01, j as f32 * 0.01, 0.0));
            }
        }
        let normals = vec![Vec3::Z; points.len()];
        PointCloud::new(points, normals)
    }

    #[test]
    fn nearest_matches_brute_force() {
        let c = grid();
        for q in [Vec3::new(0.033, 0.052, 0.001), Vec3::new(-0.1, 0.2, 0.0)] {
            let brute = (0..c.len())
                .min_by(|&a, &b| c.points[a].distance(q).total_cmp(&c.points[b].distance(q)))
                .unwrap();
            let (i, d) = c.nearest_within(q, 1.0).unwrap();
            assert!(
                (d - c.points[brute].distance(q)).abs() < 1e-6,
                "query {q:?}: {i} vs {brute}"
            );
        }
        assert!(c.nearest_within(Vec3::new(1.0, 1.0, 1.0), 0.01).is_none());
    }

    #[test]
    fn radius_query_matches_brute_force() {
        let c = grid();
        let centre = Vec3::new(0.045, 0.045, 0.0);
        let expected: Vec<usize> = (0..c.len())
            .filter(|&i| c.points[i].distance_squared(centre) <= 0.02f32 * 0.02)
            .collect();
        assert_eq!(c.indices_within(centre, 0.02), expected);
    }
}
