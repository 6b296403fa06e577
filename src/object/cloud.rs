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
    near: NearMask,
    /// Centre and radius of a sphere holding every point.
    bounding_sphere: (Vec3, f32),
}

/// A coarse occupancy grid dilated by one cell: a query point whose cell is clear has no cloud
/// point within one cell size, so short-range queries far from the surface skip the tree.
struct NearMask {
    origin: Vec3,
    cell: f32,
    dims: [usize; 3],
    bits: Vec<bool>,
}

impl NearMask {
    const CELL: f32 = 0.01;
    const MAX_CELLS: usize = 1 << 24;

    fn new(points: &[Vec3]) -> Self {
        let cell = Self::CELL;
        let empty = Self {
            origin: Vec3::ZERO,
            cell,
            dims: [0; 3],
            bits: Vec::new(),
        };
        let Some(first) = points.first() else {
            return empty;
        };
        let (lo, hi) = points
            .iter()
            .fold((*first, *first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let origin = lo - Vec3::splat(2.0 * cell);
        let size = ((hi - origin) / cell).ceil().as_uvec3() + glam::UVec3::splat(3);
        let dims = [size.x as usize, size.y as usize, size.z as usize];
        if dims.iter().product::<usize>() > Self::MAX_CELLS {
            return empty;
        }
        let mut bits = vec![false; dims[0] * dims[1] * dims[2]];
        for p in points {
            let c = ((*p - origin) / cell).floor().as_ivec3();
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let (x, y, z) = ((c.x + dx) as usize, (c.y + dy) as usize, (c.z + dz) as usize);
                        bits[(x * dims[1] + y) * dims[2] + z] = true;
                    }
                }
            }
        }
        Self {
            origin,
            cell,
            dims,
            bits,
        }
    }

    /// False only when no cloud point can lie within `radius` (<= one cell) of `q`.
    #[inline]
    fn maybe_near(&self, q: Vec3, radius: f32) -> bool {
        if self.bits.is_empty() || radius > self.cell {
            return true;
        }
        let c = ((q - self.origin) / self.cell).floor();
        if c.x < 0.0 || c.y < 0.0 || c.z < 0.0 {
            return false;
        }
        let (x, y, z) = (c.x as usize, c.y as usize, c.z as usize);
        if x >= self.dims[0] || y >= self.dims[1] || z >= self.dims[2] {
            return false;
        }
        self.bits[(x * self.dims[1] + y) * self.dims[2] + z]
    }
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
        let near = NearMask::new(&points);
        let bounding_sphere = match points.first() {
            None => (Vec3::ZERO, 0.0),
            Some(first) => {
                let (lo, hi) = points
                    .iter()
                    .fold((*first, *first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
                (0.5 * (lo + hi), 0.5 * (hi - lo).length())
            }
        };
        Self {
            points,
            normals,
            tree,
            near,
            bounding_sphere,
        }
    }

    /// Centre and radius of a sphere (about the bounding box) holding every point.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        self.bounding_sphere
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
        if self.points.is_empty() || !self.near.maybe_near(query, max_distance) {
            return None;
        }
        // A radius-bounded search prunes every branch beyond `max_distance`, where an unbounded
        // nearest-point search would keep looking for a far neighbour.
        let one = std::num::NonZero::new(1).expect("1 is non-zero");
        let found =
            self.tree
                .nearest_n_within::<SquaredEuclidean>(&query.to_array(), max_distance * max_distance, one, true);
        found.first().map(|n| (n.item as usize, n.distance.sqrt()))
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
    fn near_mask_never_hides_a_point_within_range() {
        let c = grid();
        for k in 0..2000 {
            let q = Vec3::new(
                (k % 20) as f32 * 0.007 - 0.02,
                (k / 20 % 10) as f32 * 0.011 - 0.01,
                (k / 200) as f32 * 0.004 - 0.02,
            );
            let brute = c.points.iter().map(|p| p.distance(q)).fold(f32::INFINITY, f32::min);
            let found = c.nearest_within(q, 0.01);
            assert_eq!(found.is_some(), brute <= 0.01, "query {q:?}: nearest {brute}");
        }
    }

    #[test]
    fn radius_query_matches_brute_force() {
        let c = grid();
        let centre = Vec3::new(0.045, 0.045, 0.0);
        let expected: Vec<usize> = (0..c.len())
            .filter(|&i| c.points[i].distance_squared(centre) <= 0.02f32 * 0.02)
            .collect();
        let mut found = Vec::new();
        c.for_each_within(centre, 0.02, |i| found.push(i));
        found.sort_unstable();
        assert_eq!(found, expected);
    }
}
