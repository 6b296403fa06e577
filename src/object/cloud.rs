//! The object's surface point cloud with outward normals and a k-d tree over it.

use crate::math::Vec3;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;

use super::grid::{keep_nearest, CellGrid, SlotRange};
use super::nearest_table::{ClearanceField, NearestTable};

type Tree = ImmutableKdTree<f32, u32, 3, 32>;

/// Surface points with unit outward normals, indexed for nearest and radius queries.
pub struct PointCloud {
    pub points: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    tree: Tree,
    /// Answers the short queries; `None` for a cloud without finite points.
    grid: Option<CellGrid>,
    /// Answers nearest-point queries of one radius by lookup ([`Self::build_lookups`]).
    nearest_table: Option<NearestTable>,
    /// Bounds the distance to the cloud by lookup ([`Self::build_lookups`]).
    clearance_field: Option<ClearanceField>,
    /// Centre and radius of a sphere holding every point.
    bounding_sphere: (Vec3, f32),
}

/// Points of a cloud gathered about one place ([`PointCloud::gather`]): grid slot ranges, or
/// point indices where the grid cannot answer. Reused between gatherings so that none allocates.
#[derive(Clone, Debug, Default)]
pub struct Neighbourhood {
    slot_ranges: Vec<SlotRange>,
    indices: Vec<u32>,
}

impl Neighbourhood {
    /// True when nothing was gathered: no cell (or point) the ball reaches holds a point.
    pub fn is_empty(&self) -> bool {
        self.slot_ranges.is_empty() && self.indices.is_empty()
    }
}

impl std::fmt::Debug for PointCloud {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PointCloud({} points)", self.points.len())
    }
}

impl PointCloud {
    /// The first radius a wider nearest-point query tries on the grid (m).
    const FIRST_WIDE_RADIUS_M: f32 = 0.03;

    /// Builds the index over `points` (same length as `normals`).
    pub fn new(points: Vec<Vec3>, normals: Vec<Vec3>) -> Self {
        assert_eq!(points.len(), normals.len(), "one normal per point");
        let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
        let tree = Tree::new_from_slice(&coords);
        let grid = CellGrid::new(&points);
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
            grid,
            nearest_table: None,
            clearance_field: None,
            bounding_sphere,
        }
    }

    /// Builds the lookups shape complementarity uses: a [`NearestTable`] that answers
    /// [`Self::nearest_within`] for `radius` ([`Self::nearest_by_table`]), and a
    /// [`ClearanceField`] of cells as fine, up to `clearance_reach` ([`Self::clearance`]).
    /// A cloud too large for them at these sizes keeps the searched paths.
    pub fn build_lookups(&mut self, radius: f32, clearance_reach: f32) {
        if self.grid.is_none() {
            return;
        }
        self.nearest_table = NearestTable::new(&self.points, radius);
        self.clearance_field = self
            .nearest_table
            .as_ref()
            .and_then(|table| ClearanceField::new(&self.points, table.cell(), clearance_reach));
    }

    /// [`Self::nearest_within`] for `radius`, by lookup (the same answer, bit for bit), when
    /// the table was built for that radius; `None` when it was not.
    #[inline]
    pub fn nearest_by_table(&self, radius: f32) -> Option<impl Fn(Vec3) -> Option<(usize, f32)> + '_> {
        let table = self.nearest_table.as_ref().filter(|t| t.radius() == radius)?;
        let grid = self.grid.as_ref()?;
        Some(move |query: Vec3| match table.nearest(&self.points, grid, query) {
            Some(found) => found.map(|(i, d2)| (i, d2.sqrt())),
            None => self.nearest_within(query, radius),
        })
    }

    /// A lower bound on the distance from `query` to the cloud, at most the field's reach,
    /// by lookup; `None` when no field was built, or it reaches less than `reach`.
    #[inline]
    pub fn clearance(&self, reach: f32) -> Option<impl Fn(Vec3) -> f32 + '_> {
        let field = self.clearance_field.as_ref().filter(|f| f.reach() >= reach)?;
        let grid = self.grid.as_ref()?;
        Some(move |query: Vec3| field.clearance(&self.points, grid, query))
    }

    /// True when no point lies within `radius` of `centre`, from the grid's coarse distances
    /// alone; false means there may be one.
    #[inline]
    pub fn surely_clear(&self, centre: Vec3, radius: f32) -> bool {
        self.points.is_empty() || self.grid.as_ref().is_some_and(|g| g.surely_clear(centre, radius))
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
        // Also false for a NaN distance, which would never end the widening below.
        if self.points.is_empty() || !(max_distance >= 0.0) {
            return None;
        }
        if let Some(grid) = &self.grid {
            // A wide query looks close by first: the nearest point within a short radius is
            // the nearest within any longer one, ties included, so the grid answers it.
            let mut radius = max_distance.min(Self::FIRST_WIDE_RADIUS_M);
            while let Some(found) = grid.nearest_within(query, radius) {
                if found.is_some() || radius >= max_distance {
                    return found.map(|(i, d2)| (i, d2.sqrt()));
                }
                radius = (2.0 * radius).min(max_distance);
            }
        }
        // A radius-bounded search prunes every branch beyond `max_distance`, where an unbounded
        // nearest-point search would keep looking for a far neighbour.
        let one = std::num::NonZero::new(1).expect("1 is non-zero");
        let found =
            self.tree
                .nearest_n_within::<SquaredEuclidean>(&query.to_array(), max_distance * max_distance, one, true);
        found.first().map(|n| (n.item as usize, n.distance.sqrt()))
    }

    /// Gathers into `out` the points within `radius` of `centre` (and possibly some farther),
    /// for many [`Self::nearest_in`] queries near it.
    pub fn gather(&self, centre: Vec3, radius: f32, out: &mut Neighbourhood) {
        out.slot_ranges.clear();
        out.indices.clear();
        if self.points.is_empty() {
            return;
        }
        if let Some(grid) = &self.grid {
            if grid.gather_slots(centre, radius, &mut out.slot_ranges) {
                return;
            }
        }
        let indices = &mut out.indices;
        self.tree
            .within_unsorted::<SquaredEuclidean>(&centre.to_array(), radius * radius)
            .into_iter()
            .for_each(|n| indices.push(n.item));
    }

    /// [`Self::nearest_within`] among the gathered points of `near`: the same answer for a query
    /// whose ball of `max_distance` lies inside the gathered ball.
    #[inline]
    pub fn nearest_in(&self, near: &Neighbourhood, query: Vec3, max_distance: f32) -> Option<(usize, f32)> {
        let found = match &self.grid {
            Some(grid) if near.indices.is_empty() => grid.nearest_in_slots(&near.slot_ranges, query, max_distance),
            _ => {
                let mut best: Option<(usize, f32)> = None;
                let mut bound2 = max_distance * max_distance;
                for &i in &near.indices {
                    let i = i as usize;
                    keep_nearest(&mut best, &mut bound2, i, self.points[i].distance_squared(query));
                }
                best
            }
        };
        found.map(|(i, d2)| (i, d2.sqrt()))
    }

    /// Calls `f` with the index of every point within `radius` of `centre`, in no order.
    #[inline]
    pub fn for_each_within(&self, centre: Vec3, radius: f32, mut f: impl FnMut(usize)) {
        self.any_within(centre, radius, |i| {
            f(i);
            false
        });
    }

    /// Calls `pred` with the index of points within `radius` of `centre`, in no order, until it
    /// returns true; returns whether it did.
    #[inline]
    pub fn any_within(&self, centre: Vec3, radius: f32, mut pred: impl FnMut(usize) -> bool) -> bool {
        if self.points.is_empty() {
            return false;
        }
        if let Some(grid) = &self.grid {
            if let Some(found) = grid.find_within(centre, radius, |i, _| pred(i)) {
                return found;
            }
        }
        self.tree
            .within_unsorted::<SquaredEuclidean>(&centre.to_array(), radius * radius)
            .into_iter()
            .any(|n| pred(n.item as usize))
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

    /// A cloud sampled far finer than the radius lists too many points per lookup block; its
    /// queries go to the searched path and get the same answers.
    #[test]
    fn a_cloud_too_dense_for_the_lookup_table_gets_the_same_answers() {
        let points = crate::object::nearest_table::tests::dense_patch();
        let mut cloud = PointCloud::new(points.clone(), vec![Vec3::Z; points.len()]);
        cloud.build_lookups(0.01, 0.02);
        let nearest = cloud.nearest_by_table(0.01).expect("a table is built");
        for k in 0..400 {
            let q = Vec3::new(
                (k % 20) as f32 * 0.0017,
                (k / 20) as f32 * 0.0017,
                0.004 - (k % 7) as f32 * 0.001,
            );
            let mut best = None;
            let mut bound2 = 0.01f32 * 0.01;
            for (i, p) in points.iter().enumerate() {
                keep_nearest(&mut best, &mut bound2, i, p.distance_squared(q));
            }
            assert_eq!(nearest(q), best.map(|(i, d2)| (i, d2.sqrt())), "query {k} at {q:?}");
        }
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
        // Regression: a NaN distance kept the widening search looping.
        assert!(c.nearest_within(Vec3::new(f32::NAN, 0.0, 0.0), f32::NAN).is_none());
        assert!(c.nearest_within(Vec3::new(0.03, 0.05, 0.0), f32::NAN).is_none());
    }

    #[test]
    fn short_queries_never_miss_a_point_within_range() {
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
    fn wide_queries_walk_the_tree_and_agree_with_brute_force() {
        // A 0.3 m lattice: a 0.2 m query covers more cells than the grid visits.
        let points: Vec<Vec3> = (0..1000)
            .map(|k| Vec3::new((k % 10) as f32, (k / 10 % 10) as f32, (k / 100) as f32) * 0.033)
            .collect();
        let wide = PointCloud::new(points.clone(), vec![Vec3::Z; points.len()]);
        let centre = Vec3::new(0.1, 0.12, 0.15);
        assert!(wide.grid.as_ref().unwrap().visited_cells(centre, 0.2) > CellGrid::MAX_VISITED_CELLS);
        let mut found = Vec::new();
        wide.for_each_within(centre, 0.2, |i| found.push(i));
        found.sort_unstable();
        let expected: Vec<usize> = (0..points.len())
            .filter(|&i| points[i].distance_squared(centre) <= 0.04)
            .collect();
        assert_eq!(found, expected);
        let near = wide.nearest_within(Vec3::splat(0.5), 0.4).map(|(i, _)| i);
        assert_eq!(near, Some(999), "the far corner's nearest point");
        let c = grid();
        let centre = Vec3::new(0.045, 0.045, 0.0);
        let mut visits = 0;
        assert!(c.any_within(centre, 0.02, |_| {
            visits += 1;
            true
        }));
        assert_eq!(visits, 1, "any_within goes on after a hit");
        assert!(!c.any_within(Vec3::splat(5.0), 0.02, |_| true));
    }

    #[test]
    fn gathered_nearest_matches_the_whole_cloud_query() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let mut random = |n: usize, extent: f32| -> Vec<Vec3> {
            (0..n)
                .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()) * extent)
                .collect()
        };
        let points = random(4000, 0.3);
        let cloud = PointCloud::new(points.clone(), vec![Vec3::Z; points.len()]);
        let mut near = Neighbourhood::default();
        // A 2 cm ball (grid slots) and a 0.5 m ball (too wide for the grid: tree indices).
        for (ball, reach) in [(0.02f32, 0.01f32), (0.5, 0.2)] {
            for (k, centre) in random(40, 0.3).into_iter().enumerate() {
                cloud.gather(centre, ball + reach, &mut near);
                for (j, offset) in random(20, 2.0 * ball).into_iter().enumerate() {
                    let q = centre + offset - Vec3::splat(ball);
                    if q.distance(centre) > ball {
                        continue;
                    }
                    assert_eq!(
                        cloud.nearest_in(&near, q, reach),
                        cloud.nearest_within(q, reach),
                        "ball {ball}, centre {k}, query {j} at {q:?}"
                    );
                }
            }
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
