//! A uniform grid over a point set: the points sorted by cell, each cell a run of slots. Short
//! radius queries (shape complementarity's nearest point within r, penetration and C-shape
//! tests) visit only the few cells their box overlaps, without a tree walk or an allocation.

use crate::math::Vec3;

/// Points bucketed into cubic cells of one size over their bounding box.
pub struct CellGrid {
    origin: Vec3,
    inverse_cell: f32,
    dims: [i32; 3],
    /// Slot range of cell `c` is `cell_start[c]..cell_start[c + 1]`.
    cell_start: Vec<u32>,
    /// The point index held in each slot, cell by cell, ascending within a cell.
    point_of_slot: Vec<u32>,
    /// The point position in each slot, so a cell's points are contiguous in memory.
    position_of_slot: Vec<Vec3>,
    /// Per cell, the Chebyshev distance in cells to the nearest occupied cell, at most
    /// [`Self::MAX_RING`]: every point lies at least `(ring - 1) * cell` from a query in it.
    ring: Vec<u8>,
}

/// A run of grid slots (one column's cells a ball reaches) and a box holding its points.
#[derive(Clone, Copy, Debug)]
pub struct SlotRange {
    start: u32,
    end: u32,
    lo: Vec3,
    hi: Vec3,
}

impl SlotRange {
    /// Margin on the box (m), beyond any rounding between a point's cell and the box's corners,
    /// so a range is skipped only when every point in it is farther than the best so far.
    const SLACK_M: f32 = 1e-6;
}

/// The inclusive cell box a query visits.
struct CellBox {
    lo: [i32; 3],
    hi: [i32; 3],
}

impl CellBox {
    fn cells(&self) -> usize {
        (0..3).map(|a| (self.hi[a] - self.lo[a] + 1) as usize).product()
    }
}

impl CellGrid {
    /// Preferred cell side (m): the default shape-complementarity radius, so its queries visit
    /// at most 3 x 3 columns of 3 cells. Half that size visits fewer points but makes the
    /// wider queries (patch and penetration tests) twice as slow.
    pub const CELL_M: f32 = 0.01;
    /// Most cells a grid holds; larger objects get larger cells.
    const MAX_CELLS: usize = 1 << 22;
    /// Largest ring distance the grid records; farther cells hold this.
    const MAX_RING: u8 = 16;
    /// Most cells one query visits; a wider query should walk a tree instead.
    pub const MAX_VISITED_CELLS: usize = 16384;

    /// The grid over `points`; `None` when there are none or any coordinate is not finite.
    pub fn new(points: &[Vec3]) -> Option<Self> {
        let first = *points.first()?;
        if !points.iter().all(|p| p.is_finite()) {
            return None;
        }
        let (lo, hi) = points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let extent = (hi - lo).max(Vec3::splat(f32::EPSILON));
        let mut cell = Self::CELL_M;
        while (0..3)
            .map(|a| (extent[a] / cell).floor() as usize + 1)
            .product::<usize>()
            > Self::MAX_CELLS
        {
            cell *= 2.0;
        }
        let dims = [0, 1, 2].map(|a| (extent[a] / cell).floor() as i32 + 1);
        let cells = dims.iter().map(|&d| d as usize).product::<usize>();
        let mut grid = Self {
            origin: lo,
            inverse_cell: 1.0 / cell,
            dims,
            cell_start: vec![0; cells + 1],
            point_of_slot: vec![0; points.len()],
            position_of_slot: vec![Vec3::ZERO; points.len()],
            ring: Vec::new(),
        };
        let cell_of: Vec<usize> = points.iter().map(|p| grid.cell_index(grid.cell_of(*p))).collect();
        for &c in &cell_of {
            grid.cell_start[c + 1] += 1;
        }
        for c in 0..cells {
            grid.cell_start[c + 1] += grid.cell_start[c];
        }
        let mut next = grid.cell_start.clone();
        for (i, &c) in cell_of.iter().enumerate() {
            let slot = next[c] as usize;
            next[c] += 1;
            grid.point_of_slot[slot] = i as u32;
            grid.position_of_slot[slot] = points[i];
        }
        grid.ring = grid.ring_distances();
        Some(grid)
    }

    /// Breadth-first rings from the occupied cells over the 26-neighbourhood: the Chebyshev
    /// distance in cells, saturated at [`Self::MAX_RING`].
    fn ring_distances(&self) -> Vec<u8> {
        let cells = self.cell_start.len() - 1;
        let mut ring = vec![Self::MAX_RING; cells];
        let mut frontier: Vec<usize> = (0..cells)
            .filter(|&c| self.cell_start[c + 1] > self.cell_start[c])
            .collect();
        frontier.iter().for_each(|&c| ring[c] = 0);
        let [nx, ny, nz] = self.dims;
        for k in 1..Self::MAX_RING {
            let mut next = Vec::new();
            for &c in &frontier {
                let (x, y, z) = (
                    (c / (ny * nz) as usize) as i32,
                    (c / nz as usize % ny as usize) as i32,
                    (c % nz as usize) as i32,
                );
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            let (a, b, d) = (x + dx, y + dy, z + dz);
                            if a < 0 || b < 0 || d < 0 || a >= nx || b >= ny || d >= nz {
                                continue;
                            }
                            let n = self.cell_index([a, b, d]);
                            if ring[n] == Self::MAX_RING {
                                ring[n] = k;
                                next.push(n);
                            }
                        }
                    }
                }
            }
            frontier = next;
        }
        ring
    }

    /// True when no point can lie within `radius` of `centre`, from its cell's ring alone.
    #[inline]
    pub(crate) fn surely_clear(&self, centre: Vec3, radius: f32) -> bool {
        let c = (centre - self.origin) * self.inverse_cell;
        let i = [0, 1, 2].map(|a| floor_to_i32(c[a]));
        if (0..3).any(|a| i[a] < 0 || i[a] >= self.dims[a]) {
            return false;
        }
        let ring = self.ring[self.cell_index(i)];
        ring > 1 && (ring - 1) as f32 > radius * self.inverse_cell
    }

    #[inline]
    fn cell_of(&self, p: Vec3) -> [i32; 3] {
        let c = (p - self.origin) * self.inverse_cell;
        [0, 1, 2].map(|a| floor_to_i32(c[a]).clamp(0, self.dims[a] - 1))
    }

    #[inline]
    fn cell_index(&self, c: [i32; 3]) -> usize {
        (c[0] as usize * self.dims[1] as usize + c[1] as usize) * self.dims[2] as usize + c[2] as usize
    }

    /// The cells the box `centre ± radius` overlaps, clamped to the grid; `None` when it misses
    /// the grid or is not finite.
    #[inline]
    fn cell_box(&self, centre: Vec3, radius: f32) -> Option<CellBox> {
        let lo = (centre - Vec3::splat(radius) - self.origin) * self.inverse_cell;
        let hi = (centre + Vec3::splat(radius) - self.origin) * self.inverse_cell;
        if !(lo.is_finite() && hi.is_finite()) {
            return None;
        }
        let mut out = CellBox { lo: [0; 3], hi: [0; 3] };
        for a in 0..3 {
            let (lo, hi) = (floor_to_i32(lo[a]), floor_to_i32(hi[a]));
            if hi < 0 || lo >= self.dims[a] {
                return None;
            }
            out.lo[a] = lo.max(0);
            out.hi[a] = hi.min(self.dims[a] - 1);
        }
        Some(out)
    }

    /// How many cells a query of `radius` about `centre` visits (0 when it misses the grid).
    #[cfg(test)]
    pub(crate) fn visited_cells(&self, centre: Vec3, radius: f32) -> usize {
        self.cell_box(centre, radius).map_or(0, |b| b.cells())
    }

    /// Calls `f(x, y, z_lo, z_hi)` for each column `(x, y)` of cells a ball of `radius` about
    /// `centre` reaches, with the z cells its chord through the column spans, until `f` returns
    /// true; returns whether it did, or `None` (nothing called) when the query would visit more
    /// than [`Self::MAX_VISITED_CELLS`] cells. Columns are visited in index order.
    #[inline]
    fn find_chord(&self, centre: Vec3, radius: f32, mut f: impl FnMut(i32, i32, i32, i32) -> bool) -> Option<bool> {
        if self.surely_clear(centre, radius) {
            return Some(false);
        }
        let Some(b) = self.cell_box(centre, radius) else {
            return Some(false);
        };
        if b.cells() > Self::MAX_VISITED_CELLS {
            return None;
        }
        let r2 = radius * radius;
        let cell = 1.0 / self.inverse_cell;
        let local = centre - self.origin;
        // Squared distance along one axis from the query to cell `i`'s slab.
        let gap2 = |axis: usize, i: i32| {
            let lo = i as f32 * cell;
            let d = (lo - local[axis]).max(local[axis] - lo - cell).max(0.0);
            d * d
        };
        for x in b.lo[0]..=b.hi[0] {
            let gx = gap2(0, x);
            for y in b.lo[1]..=b.hi[1] {
                let gxy = gx + gap2(1, y);
                if gxy > r2 {
                    continue;
                }
                let half = (r2 - gxy).sqrt();
                let z_lo = floor_to_i32((local.z - half) * self.inverse_cell).max(b.lo[2]);
                let z_hi = floor_to_i32((local.z + half) * self.inverse_cell).min(b.hi[2]);
                if z_lo <= z_hi && f(x, y, z_lo, z_hi) {
                    return Some(true);
                }
            }
        }
        Some(false)
    }

    /// The slots of column `(x, y)` from cell `z_lo` to cell `z_hi`, contiguous by construction.
    #[inline]
    fn column_slots(&self, x: i32, y: i32, z_lo: i32, z_hi: i32) -> (u32, u32) {
        let row = self.cell_index([x, y, 0]);
        (
            self.cell_start[row + z_lo as usize],
            self.cell_start[row + z_hi as usize + 1],
        )
    }

    /// Calls `f(point index, squared distance)` for every point within `radius` of `centre`
    /// until `f` returns true, and returns whether it did; `None` (nothing called) when the
    /// query would visit more than [`Self::MAX_VISITED_CELLS`] cells. Cells are visited in
    /// index order.
    #[inline]
    pub fn find_within(&self, centre: Vec3, radius: f32, mut f: impl FnMut(usize, f32) -> bool) -> Option<bool> {
        let r2 = radius * radius;
        self.find_chord(centre, radius, |x, y, z_lo, z_hi| {
            let (start, end) = self.column_slots(x, y, z_lo, z_hi);
            (start as usize..end as usize).any(|slot| {
                let d2 = self.position_of_slot[slot].distance_squared(centre);
                d2 <= r2 && f(self.point_of_slot[slot] as usize, d2)
            })
        })
    }

    /// Appends to `out` the slot ranges of the cells a ball of `radius` about `centre` reaches
    /// (each column's chord through the ball): every point within the ball, and some beyond.
    /// False, with nothing appended, when the ball is too wide for the grid.
    pub fn gather_slots(&self, centre: Vec3, radius: f32, out: &mut Vec<SlotRange>) -> bool {
        let cell = 1.0 / self.inverse_cell;
        let found = self.find_chord(centre, radius, |x, y, z_lo, z_hi| {
            let (start, end) = self.column_slots(x, y, z_lo, z_hi);
            if start < end {
                let lo = self.origin + Vec3::new(x as f32, y as f32, z_lo as f32) * cell;
                let hi = self.origin + Vec3::new((x + 1) as f32, (y + 1) as f32, (z_hi + 1) as f32) * cell;
                out.push(SlotRange {
                    start,
                    end,
                    lo: lo - Vec3::splat(SlotRange::SLACK_M),
                    hi: hi + Vec3::splat(SlotRange::SLACK_M),
                });
            }
            false
        });
        found.is_some()
    }

    /// The nearest point's index and squared distance within `radius` of `query` among the
    /// slots of `ranges`; of equally near points, the lowest index.
    #[inline]
    pub fn nearest_in_slots(&self, ranges: &[SlotRange], query: Vec3, radius: f32) -> Option<(usize, f32)> {
        let mut best: Option<(u32, f32)> = None;
        let mut bound2 = radius * radius;
        for range in ranges {
            let gap = (range.lo - query).max(query - range.hi).max(Vec3::ZERO);
            if gap.length_squared() > bound2 {
                continue;
            }
            let (start, end) = (range.start as usize, range.end as usize);
            for (p, &i) in self.position_of_slot[start..end]
                .iter()
                .zip(&self.point_of_slot[start..end])
            {
                keep_nearest(&mut best, &mut bound2, i, p.distance_squared(query));
            }
        }
        best.map(|(i, d2)| (i as usize, d2))
    }

    /// The nearest point's index and squared distance within `radius` of `query`; of equally
    /// near points, the lowest index. `None` as for [`Self::find_within`] when the query is too
    /// wide for the grid.
    #[inline]
    pub fn nearest_within(&self, query: Vec3, radius: f32) -> Option<Option<(usize, f32)>> {
        let mut best: Option<(usize, f32)> = None;
        let mut bound2 = radius * radius;
        self.find_within(query, radius, |i, d2| {
            keep_nearest(&mut best, &mut bound2, i, d2);
            false
        })?;
        Some(best)
    }
}

/// Keeps `(i, d2)` as the nearest so far if it is nearer than `best`, or as near with a lower
/// index, and within `bound2`, which then shrinks to its distance.
#[inline]
pub(crate) fn keep_nearest<I: Copy + Ord>(best: &mut Option<(I, f32)>, bound2: &mut f32, i: I, d2: f32) {
    if d2 <= *bound2 && best.is_none_or(|(j, b)| d2 < b || i < j) {
        *best = Some((i, d2));
        *bound2 = d2;
    }
}

/// `x.floor()` as an integer, saturating, without the libm call `floor` compiles to on a
/// baseline x86-64 target (it was a sixth of the refinement's time).
#[inline]
pub(crate) fn floor_to_i32(x: f32) -> i32 {
    let truncated = x as i32;
    truncated.saturating_sub(i32::from(x < truncated as f32))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_points(seed: u64, n: usize, extent: f32) -> Vec<Vec3> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()) * extent)
            .collect()
    }

    /// The nearest point within `radius` of `q` from slot ranges gathered about a centre 3 mm
    /// away, as shape complementarity gathers one patch for many hand points.
    fn gathered_nearest(grid: &CellGrid, q: Vec3, radius: f32) -> Option<(usize, f32)> {
        let mut ranges = Vec::new();
        assert!(grid.gather_slots(q + Vec3::new(0.003, 0.0, 0.0), radius + 0.003, &mut ranges));
        grid.nearest_in_slots(&ranges, q, radius)
    }

    #[test]
    fn floor_to_i32_matches_floor() {
        for x in [-2.5f32, -2.0, -1e-7, 0.0, 1e-7, 0.999_999, 1.0, 7.5, 1e12, -1e12] {
            assert_eq!(
                floor_to_i32(x),
                x.floor().clamp(i32::MIN as f32, i32::MAX as f32) as i32,
                "x = {x}"
            );
        }
    }

    #[test]
    fn nearest_within_matches_brute_force() {
        for seed in 0..4 {
            let points = random_points(seed, 3000, 0.3);
            let grid = CellGrid::new(&points).unwrap();
            let queries = random_points(seed + 100, 500, 0.4);
            for (k, q) in queries.iter().enumerate() {
                let q = *q - Vec3::splat(0.05);
                for radius in [0.004, 0.01, 0.025] {
                    let brute = (0..points.len())
                        .map(|i| (i, points[i].distance_squared(q)))
                        .filter(|&(_, d2)| d2 <= radius * radius)
                        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                    assert_eq!(
                        grid.nearest_within(q, radius),
                        Some(brute),
                        "seed {seed}, query {k} at {q:?}, radius {radius}"
                    );
                    assert_eq!(
                        gathered_nearest(&grid, q, radius),
                        brute,
                        "gathered: seed {seed}, query {k} at {q:?}, radius {radius}"
                    );
                }
            }
        }
    }

    #[test]
    fn nearest_within_breaks_ties_by_the_lowest_index_across_cells() {
        // A lattice of 1/256 m, shuffled so index order is not cell order. Every coordinate and
        // distance is exact in f32, so a query at a lattice midpoint ties 2, 4 or 8 points, often
        // in different cells.
        let step = 1.0 / 256.0;
        let mut points: Vec<Vec3> = (0..1000)
            .map(|k| Vec3::new((k % 10) as f32, (k / 10 % 10) as f32, (k / 100) as f32) * step)
            .collect();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for i in (1..points.len()).rev() {
            points.swap(i, rng.random_range(0..=i));
        }
        let grid = CellGrid::new(&points).unwrap();
        let mut ties = 0;
        for k in 0..729 {
            let mut q = Vec3::new((k % 9) as f32 + 0.5, (k / 9 % 9) as f32 + 0.5, (k / 81) as f32 + 0.5) * step;
            if k % 2 == 1 {
                q.y -= 0.5 * step;
            }
            let d2: Vec<f32> = points.iter().map(|p| p.distance_squared(q)).collect();
            let nearest = d2.iter().copied().fold(f32::INFINITY, f32::min);
            ties += usize::from(d2.iter().filter(|&&d| d == nearest).count() > 1);
            let brute = (0..points.len())
                .filter(|&i| d2[i] == nearest)
                .min()
                .map(|i| (i, nearest));
            assert_eq!(grid.nearest_within(q, 0.01), Some(brute), "query {k} at {q:?}");
            assert_eq!(gathered_nearest(&grid, q, 0.01), brute, "gathered: query {k} at {q:?}");
        }
        assert_eq!(ties, 729, "every query is a tie");
    }

    #[test]
    fn rings_are_chebyshev_cell_distances_to_the_nearest_point() {
        let points = vec![Vec3::ZERO, Vec3::new(0.2, 0.05, 0.0)];
        let grid = CellGrid::new(&points).unwrap();
        for x in 0..grid.dims[0] {
            for y in 0..grid.dims[1] {
                let expected = [(0, 0), (20, 5)]
                    .iter()
                    .map(|&(px, py): &(i32, i32)| (x - px).abs().max((y - py).abs()))
                    .min()
                    .unwrap()
                    .min(CellGrid::MAX_RING as i32);
                assert_eq!(
                    grid.ring[grid.cell_index([x, y, 0])] as i32,
                    expected,
                    "cell ({x}, {y})"
                );
            }
        }
        let q = Vec3::new(0.1, 0.025, 0.0);
        assert!(grid.surely_clear(q, 0.05), "the nearest point is 0.103 m away");
        assert!(!grid.surely_clear(q, 0.11));
    }

    #[test]
    fn find_within_visits_exactly_the_points_in_range_and_stops_when_asked() {
        let points = random_points(9, 2000, 0.2);
        let grid = CellGrid::new(&points).unwrap();
        let centre = Vec3::splat(0.1);
        let mut found = Vec::new();
        assert_eq!(
            grid.find_within(centre, 0.03, |i, _| {
                found.push(i);
                false
            }),
            Some(false)
        );
        found.sort_unstable();
        let expected: Vec<usize> = (0..points.len())
            .filter(|&i| points[i].distance_squared(centre) <= 0.03 * 0.03)
            .collect();
        assert_eq!(found, expected);
        let mut visits = 0;
        assert_eq!(
            grid.find_within(centre, 0.03, |_, _| {
                visits += 1;
                true
            }),
            Some(true)
        );
        let wide = CellGrid::new(&random_points(9, 2000, 0.4)).unwrap();
        assert_eq!(
            wide.find_within(Vec3::splat(0.2), 1.0, |_, _| true),
            None,
            "a query over every cell of a 0.4 m cloud is too wide"
        );
        assert_eq!(visits, 1, "the search goes on after its predicate said stop");
    }

    #[test]
    fn a_huge_object_gets_larger_cells_and_no_finite_point_set_is_refused() {
        let points = vec![Vec3::ZERO, Vec3::new(100.0, 100.0, 100.0)];
        let grid = CellGrid::new(&points).unwrap();
        assert!(grid.cell_start.len() <= CellGrid::MAX_CELLS + 1);
        assert_eq!(
            grid.nearest_within(Vec3::splat(99.9), 1.0).flatten().map(|(i, _)| i),
            Some(1)
        );
        assert!(CellGrid::new(&[Vec3::new(f32::NAN, 0.0, 0.0)]).is_none());
        assert!(CellGrid::new(&[]).is_none());
        let flat = CellGrid::new(&[Vec3::ZERO, Vec3::X * 0.05]).unwrap();
        assert_eq!(
            flat.nearest_within(Vec3::new(0.05, 0.001, 0.0), 0.01)
                .flatten()
                .map(|(i, _)| i),
            Some(1)
        );
        assert_eq!(flat.nearest_within(Vec3::splat(f32::NAN), 0.01), Some(None));
    }
}
