//! Distances to a cloud looked up instead of searched: space near the cloud is cut into small
//! cubic cells, filled on first use. [`NearestTable`] lists per cell the only points that can be
//! the nearest within one radius of a query in it; [`ClearanceField`] keeps per cell a lower
//! bound on the distance to the cloud. Shape complementarity asks for the nearest point within r
//! of every hand surface point of every particle, and skips hand patches the field shows are
//! out of reach.

use super::grid::{floor_to_i32, keep_nearest, CellGrid};
use crate::math::Vec3;
use std::sync::OnceLock;

/// Cells per block side.
const SUB: i32 = 4;
/// `log2(SUB)`: a cell coordinate shifted right by it is its block's coordinate.
const SUB_SHIFT: i32 = 2;
const _: () = assert!(1 << SUB_SHIFT == SUB);
/// Cells per block.
const CELLS: usize = (SUB * SUB * SUB) as usize;

/// Cubic cells over a cloud's bounding box padded by a reach, in blocks of SUB³ cells; only
/// blocks within the reach of some point have a slot.
struct BlockGrid {
    reach: f32,
    cell: f32,
    /// Margin on every cell (m), far beyond the rounding that can put a query in a
    /// neighbouring cell, so no point that may answer a query is left out of its cell's list
    /// or bound: a thousandth of a cell, and some float steps at the grid's largest coordinate.
    slack: f32,
    origin: Vec3,
    inverse_cell: f32,
    /// Cells per axis, a whole number of blocks.
    dims: [i32; 3],
    /// Blocks per axis.
    block_dims: [i32; 3],
    /// Per block, its slot, or [`Self::NO_BLOCK`] where no point lies within the reach of it.
    slot_of_block: Vec<u32>,
    slots: usize,
}

/// Where a query lies: its block's slot and coordinates, and its cell within the block.
struct Located {
    slot: usize,
    block: [i32; 3],
    cell: usize,
}

impl BlockGrid {
    const NO_BLOCK: u32 = u32::MAX;
    /// Most blocks over the padded bounding box; a larger cloud (relative to the cell) gets no
    /// grid, and its queries keep the searched path.
    const MAX_BLOCKS: usize = 1 << 22;

    /// The grid of cells of side `cell` over `points` padded by `reach`; `None` when either is
    /// not positive and finite, there are no points, or there would be too many blocks.
    fn new(points: &[Vec3], cell: f32, reach: f32) -> Option<Self> {
        if !(cell.is_finite() && cell > 0.0 && reach.is_finite() && reach > 0.0) {
            return None;
        }
        let first = *points.first()?;
        let (lo, hi) = points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let block = cell * SUB as f32;
        let pad = Vec3::splat(reach + cell);
        let origin = lo - pad;
        let span = (hi + pad - origin) / block;
        let blocks = (0..3).map(|a| span[a].floor() as f64 + 1.0).product::<f64>();
        if !(span.is_finite() && blocks <= Self::MAX_BLOCKS as f64) {
            return None;
        }
        let block_dims = [0, 1, 2].map(|a| span[a].floor() as i32 + 1);
        let blocks = block_dims.iter().map(|&d| d as usize).product::<usize>();
        let largest = origin.abs().max((hi + pad).abs()).max_element();
        let mut grid = Self {
            reach,
            cell,
            slack: 1e-3 * cell + 1e-6 + 16.0 * f32::EPSILON * largest,
            origin,
            inverse_cell: 1.0 / cell,
            dims: block_dims.map(|d| d * SUB),
            block_dims,
            slot_of_block: vec![Self::NO_BLOCK; blocks],
            slots: 0,
        };
        let margin = Vec3::splat(reach + grid.slack);
        let inverse_block = 1.0 / block;
        for p in points {
            let a = (*p - margin - origin) * inverse_block;
            let b = (*p + margin - origin) * inverse_block;
            let (a, b) = (
                [0, 1, 2].map(|k| floor_to_i32(a[k]).max(0)),
                [0, 1, 2].map(|k| floor_to_i32(b[k]).min(block_dims[k] - 1)),
            );
            for x in a[0]..=b[0] {
                for y in a[1]..=b[1] {
                    for z in a[2]..=b[2] {
                        let b = grid.block_index([x, y, z]);
                        if grid.slot_of_block[b] == Self::NO_BLOCK {
                            grid.slot_of_block[b] = grid.slots as u32;
                            grid.slots += 1;
                        }
                    }
                }
            }
        }
        Some(grid)
    }

    #[inline]
    fn block_index(&self, b: [i32; 3]) -> usize {
        (b[0] as usize * self.block_dims[1] as usize + b[1] as usize) * self.block_dims[2] as usize + b[2] as usize
    }

    /// The block and cell of `query`; `None` outside every kept block (no point is within the
    /// reach there), and for a NaN coordinate.
    #[inline]
    fn locate(&self, query: Vec3) -> Option<Located> {
        let c = (query - self.origin) * self.inverse_cell;
        let dims = Vec3::new(self.dims[0] as f32, self.dims[1] as f32, self.dims[2] as f32);
        if !(c.cmpge(Vec3::ZERO).all() && c.cmplt(dims).all()) {
            return None;
        }
        // Non-negative and below dims (exact in f32), so truncation is the floor.
        let i = [0, 1, 2].map(|a| c[a] as i32);
        let block = i.map(|v| v >> SUB_SHIFT);
        let slot = self.slot_of_block[self.block_index(block)];
        if slot == Self::NO_BLOCK {
            return None;
        }
        let mask = SUB - 1;
        Some(Located {
            slot: slot as usize,
            block,
            cell: (((i[0] & mask) * SUB + (i[1] & mask)) * SUB + (i[2] & mask)) as usize,
        })
    }

    /// The indices of the points that may lie within the reach of block `b` (some farther),
    /// ascending: from `grid` where it answers so wide a query, else all of them.
    fn block_pool(&self, b: [i32; 3], points: &[Vec3], grid: &CellGrid) -> Vec<u32> {
        let block = self.cell * SUB as f32;
        let centre = self.block_lo(b) + Vec3::splat(0.5 * block);
        let reach = self.reach + 0.5 * 3f32.sqrt() * block + 2.0 * self.slack;
        let mut pool = Vec::new();
        let gathered = grid.find_within(centre, reach, |i, _| {
            pool.push(i as u32);
            false
        });
        if gathered.is_none() {
            pool = (0..points.len() as u32).collect();
        }
        pool.sort_unstable();
        pool
    }

    fn block_lo(&self, b: [i32; 3]) -> Vec3 {
        self.origin + Vec3::new(b[0] as f32, b[1] as f32, b[2] as f32) * (self.cell * SUB as f32)
    }

    /// Per axis and cell slab of block `b`, each pool point's squared distances to the slab
    /// (grown by the slack; 0 within it) and to its farther face: a cell's distances to a
    /// point are sums of three of them, so a block costs 12 per point rather than 64.
    fn slab_distances(&self, b: [i32; 3], pool: &[u32], points: &[Vec3]) -> SlabDistances {
        let grow = self.slack;
        let block_lo = self.block_lo(b);
        let mut out = SlabDistances::default();
        for axis in 0..3 {
            for slab in 0..SUB as usize {
                let start = block_lo[axis] + slab as f32 * self.cell;
                let (lo, hi) = (start - grow, start + self.cell + grow);
                let (near2, far2) = (&mut out.near2[axis][slab], &mut out.far2[axis][slab]);
                near2.reserve_exact(pool.len());
                far2.reserve_exact(pool.len());
                for &i in pool {
                    let x = points[i as usize][axis];
                    let near = (lo - x).max(x - hi).max(0.0);
                    let far = (x - lo).abs().max((hi - x).abs());
                    near2.push(near * near);
                    far2.push(far * far);
                }
            }
        }
        out
    }
}

/// [`BlockGrid::slab_distances`]: `near2[axis][slab][j]` and `far2[axis][slab][j]` for pool point `j`.
#[derive(Default)]
struct SlabDistances {
    near2: [[Vec<f32>; SUB as usize]; 3],
    far2: [[Vec<f32>; SUB as usize]; 3],
}

impl SlabDistances {
    /// The squared distance of every pool point to cell `k`'s box (grown by the slack).
    fn near2_of_cell(&self, k: usize) -> impl Iterator<Item = f32> + '_ {
        Self::sum_of_cell(&self.near2, k)
    }

    /// The squared distance of every pool point to the farthest corner of cell `k`'s box.
    fn far2_of_cell(&self, k: usize) -> impl Iterator<Item = f32> + '_ {
        Self::sum_of_cell(&self.far2, k)
    }

    fn sum_of_cell(per_axis: &[[Vec<f32>; SUB as usize]; 3], k: usize) -> impl Iterator<Item = f32> + '_ {
        let s = SUB as usize;
        let (x, y, z) = (k / (s * s), k / s % s, k % s);
        per_axis[0][x]
            .iter()
            .zip(&per_axis[1][y])
            .zip(&per_axis[2][z])
            .map(|((a, b), c)| a + b + c)
    }
}

/// Per cell of side `radius / 4`, the points that may be nearest within `radius` to a query in
/// the cell. An answer is the whole-cloud answer, bit for bit: the same point (of equally near
/// points, the lowest index) and the same squared distance.
pub struct NearestTable {
    /// Cells of side `radius / SUB` reaching `radius` (the grid's reach) past the cloud.
    grid: BlockGrid,
    /// Per kept block, its cells' candidates, listed when a query first lands in it; `None`
    /// for a block that would list more than [`Self::MAX_LISTED_PER_BLOCK`].
    blocks: Vec<OnceLock<Option<Box<Candidates>>>>,
}

/// One block's cells: the candidates of cell `k` are `points[start[k]..start[k + 1]]`, point
/// indices in ascending order.
struct Candidates {
    start: [u32; CELLS + 1],
    points: Box<[u32]>,
}

impl NearestTable {
    /// Most candidates one block lists (4 bytes each). A cloud sampled far finer than the
    /// radius lists more; its queries there go to the searched path instead.
    const MAX_LISTED_PER_BLOCK: usize = 1 << 14;

    /// The table for queries of `radius` over `points`; `None` when the radius is not positive
    /// and finite, the cloud is empty, or the padded box would hold too many blocks. Blocks are
    /// filled on first use, so a run pays only for the places its hands reach.
    pub fn new(points: &[Vec3], radius: f32) -> Option<Self> {
        let grid = BlockGrid::new(points, radius / SUB as f32, radius)?;
        Some(Self {
            blocks: (0..grid.slots).map(|_| OnceLock::new()).collect(),
            grid,
        })
    }

    /// The radius the table answers.
    pub fn radius(&self) -> f32 {
        self.grid.reach
    }

    /// The side of its cells (m).
    pub fn cell(&self) -> f32 {
        self.grid.cell
    }

    /// Lists each cell's candidates of block `b`: the points within the radius of the cell that
    /// are no farther from it than some point's farthest corner, since any other point is
    /// farther from every query in the cell than that point is.
    fn fill(&self, b: [i32; 3], points: &[Vec3], grid: &CellGrid) -> Option<Box<Candidates>> {
        let pool = self.grid.block_pool(b, points, grid);
        let slabs = self.grid.slab_distances(b, &pool, points);
        let slack = self.grid.slack;
        let mut start = [0u32; CELLS + 1];
        let mut listed = Vec::new();
        for k in 0..CELLS {
            let farthest2 = slabs.far2_of_cell(k).fold(f32::INFINITY, f32::min);
            let bound = farthest2.sqrt().min(self.radius()) + slack;
            listed.extend(
                slabs
                    .near2_of_cell(k)
                    .zip(&pool)
                    .filter(|(near2, _)| *near2 <= bound * bound)
                    .map(|(_, &i)| i),
            );
            if listed.len() > Self::MAX_LISTED_PER_BLOCK {
                return None;
            }
            start[k + 1] = listed.len() as u32;
        }
        Some(Box::new(Candidates {
            start,
            points: listed.into_boxed_slice(),
        }))
    }

    /// The nearest of `points` (the table's cloud, indexed by `grid`) within the table's
    /// radius of `query`: its index and squared distance; of equally near points, the lowest
    /// index. `None` (no answer) where the query's block lists too many points to be kept.
    #[inline]
    pub fn nearest(&self, points: &[Vec3], grid: &CellGrid, query: Vec3) -> Option<Option<(usize, f32)>> {
        let Some(at) = self.grid.locate(query) else {
            return Some(None);
        };
        let block = self.blocks[at.slot]
            .get_or_init(|| self.fill(at.block, points, grid))
            .as_deref()?;
        let (start, end) = (block.start[at.cell] as usize, block.start[at.cell + 1] as usize);
        let mut best: Option<(u32, f32)> = None;
        let mut bound2 = self.radius() * self.radius();
        for &j in &block.points[start..end] {
            keep_nearest(&mut best, &mut bound2, j, points[j as usize].distance_squared(query));
        }
        Some(best.map(|(j, d2)| (j as usize, d2)))
    }
}

/// Per cell, a lower bound on the distance from any place in the cell to the cloud, up to a
/// reach: a query learns at once that nothing lies within some distance of it.
pub struct ClearanceField {
    grid: BlockGrid,
    /// Per kept block, its cells' bounds, computed when a query first lands in it.
    blocks: Vec<OnceLock<Box<[f32; CELLS]>>>,
}

impl ClearanceField {
    /// The field of cells of side `cell` over `points`, up to `reach`; `None` as for a
    /// [`NearestTable`].
    pub fn new(points: &[Vec3], cell: f32, reach: f32) -> Option<Self> {
        let grid = BlockGrid::new(points, cell, reach)?;
        Some(Self {
            blocks: (0..grid.slots).map(|_| OnceLock::new()).collect(),
            grid,
        })
    }

    /// How far the bounds reach (m).
    pub fn reach(&self) -> f32 {
        self.grid.reach
    }

    /// A distance no point of `points` (the field's cloud, indexed by `grid`) is nearer to
    /// `query` than, at most the reach: the nearest point's distance to the query's cell. A NaN
    /// query gets the reach.
    #[inline]
    pub fn clearance(&self, points: &[Vec3], grid: &CellGrid, query: Vec3) -> f32 {
        let Some(at) = self.grid.locate(query) else {
            return self.grid.reach;
        };
        self.blocks[at.slot].get_or_init(|| self.fill(at.block, points, grid))[at.cell]
    }

    fn fill(&self, b: [i32; 3], points: &[Vec3], grid: &CellGrid) -> Box<[f32; CELLS]> {
        let pool = self.grid.block_pool(b, points, grid);
        let slabs = self.grid.slab_distances(b, &pool, points);
        let mut bounds = [self.grid.reach; CELLS];
        for (k, bound) in bounds.iter_mut().enumerate() {
            let nearest2 = slabs.near2_of_cell(k).fold(f32::INFINITY, f32::min);
            *bound = bound.min(nearest2.sqrt());
        }
        Box::new(bounds)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute_nearest(points: &[Vec3], q: Vec3, radius: f32) -> Option<(usize, f32)> {
        let mut best = None;
        let mut bound2 = radius * radius;
        for (i, p) in points.iter().enumerate() {
            keep_nearest(&mut best, &mut bound2, i, p.distance_squared(q));
        }
        best
    }

    /// Points on a sphere and a plane crossing it (surfaces, as clouds are), with duplicates
    /// so that ties occur.
    fn surface_points(seed: u64) -> Vec<Vec3> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut points: Vec<Vec3> = (0..3000)
            .map(|_| {
                let v = Vec3::new(
                    rng.random::<f32>() - 0.5,
                    rng.random::<f32>() - 0.5,
                    rng.random::<f32>() - 0.5,
                );
                v.normalize_or(Vec3::X) * 0.08
            })
            .collect();
        for i in 0..40 {
            for j in 0..40 {
                points.push(Vec3::new(i as f32 * 0.005 - 0.1, j as f32 * 0.005 - 0.1, 0.01));
            }
        }
        let copies: Vec<Vec3> = points.iter().step_by(7).copied().collect();
        points.extend(copies);
        points
    }

    #[test]
    fn table_answers_are_the_whole_cloud_answers_bit_for_bit() {
        for (seed, radius) in [(1u64, 0.01f32), (2, 0.004), (3, 0.025)] {
            let points = surface_points(seed);
            let grid = CellGrid::new(&points).unwrap();
            let table = NearestTable::new(&points, radius).expect("small cloud");
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed + 100);
            let mut found = 0;
            for k in 0..20_000 {
                // Queries near the surfaces, on cell corners and far outside.
                let q = match k % 4 {
                    0 => {
                        points[rng.random_range(0..points.len())]
                            + (Vec3::new(rng.random(), rng.random(), rng.random()) - 0.5) * 3.0 * radius
                    }
                    1 => {
                        let cell = radius / SUB as f32;
                        let c = (Vec3::new(rng.random(), rng.random(), rng.random()) * 0.24 - 0.12 - table.grid.origin)
                            / cell;
                        table.grid.origin + c.round() * cell
                    }
                    2 => Vec3::new(rng.random(), rng.random(), rng.random()) * 0.3 - 0.15,
                    _ => Vec3::new(rng.random(), rng.random(), rng.random()) * 4.0 - 2.0,
                };
                let expected = brute_nearest(&points, q, radius);
                let got = table.nearest(&points, &grid, q).expect("no block overflows here");
                assert_eq!(
                    got.map(|(i, d2)| (i, d2.to_bits())),
                    expected.map(|(i, d2)| (i, d2.to_bits())),
                    "seed {seed}, radius {radius}, query {k} at {q:?}"
                );
                found += usize::from(got.is_some());
            }
            assert!(found > 2500, "seed {seed}: only {found} queries had a point in range");
        }
    }

    #[test]
    fn clearance_is_a_lower_bound_within_a_cell_of_the_distance() {
        let points = surface_points(5);
        let grid = CellGrid::new(&points).unwrap();
        let (cell, reach) = (0.0025f32, 0.023f32);
        let field = ClearanceField::new(&points, cell, reach).unwrap();
        assert_eq!(field.reach(), reach);
        let diagonal = 3f32.sqrt() * cell + 2.0 * field.grid.slack;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(6);
        let mut far = 0;
        for k in 0..20_000 {
            let q = if k % 2 == 0 {
                points[rng.random_range(0..points.len())]
                    + (Vec3::new(rng.random(), rng.random(), rng.random()) - 0.5) * 0.08
            } else {
                Vec3::new(rng.random(), rng.random(), rng.random()) * 0.4 - 0.2
            };
            let distance = points.iter().map(|p| p.distance(q)).fold(f32::INFINITY, f32::min);
            let clearance = field.clearance(&points, &grid, q);
            assert!(
                clearance <= distance,
                "query {k} at {q:?}: clearance {clearance} > distance {distance}"
            );
            assert!(clearance <= reach, "query {k}: {clearance} beyond the reach");
            assert!(
                clearance >= distance.min(reach) - diagonal,
                "query {k} at {q:?}: clearance {clearance} loose against {distance}"
            );
            far += usize::from(clearance >= reach);
        }
        assert!(far > 1000, "only {far} queries out of reach");
        assert_eq!(field.clearance(&points, &grid, Vec3::new(f32::NAN, 0.0, 0.0)), reach);
    }

    /// Regression: 1.5 km from the origin a float step (0.1 mm) exceeded the fixed slack, so a
    /// query could lie outside its own cell's box and miss its nearest point.
    #[test]
    fn lookups_far_from_the_origin_stay_exact() {
        let points = vec![
            Vec3::splat(1500.0),
            Vec3::splat(1500.2),
            Vec3::new(1500.0724, 1500.1, 1500.1),
        ];
        let grid = CellGrid::new(&points).unwrap();
        let q = Vec3::new(1500.0625, 1500.1, 1500.1);
        let table = NearestTable::new(&points, 0.01).unwrap();
        assert_eq!(table.nearest(&points, &grid, q), Some(brute_nearest(&points, q, 0.01)));
        assert!(table.nearest(&points, &grid, q).flatten().is_some());
        let field = ClearanceField::new(&points, 0.0025, 0.02).unwrap();
        let distance = points.iter().map(|p| p.distance(q)).fold(f32::INFINITY, f32::min);
        assert!(field.clearance(&points, &grid, q) <= distance);
    }

    /// A 3 cm square of points 0.25 mm apart in the plane z = 0: far denser than a 1 cm
    /// lookup block should list.
    pub(crate) fn dense_patch() -> Vec<Vec3> {
        (0..120 * 120)
            .map(|k| Vec3::new((k / 120) as f32 * 2.5e-4, (k % 120) as f32 * 2.5e-4, 0.0))
            .collect()
    }

    #[test]
    fn a_block_that_would_list_too_many_points_gives_no_answer() {
        let points = dense_patch();
        let grid = CellGrid::new(&points).unwrap();
        let table = NearestTable::new(&points, 0.01).unwrap();
        assert_eq!(table.nearest(&points, &grid, Vec3::new(0.015, 0.015, 0.001)), None);
        assert_eq!(table.nearest(&points, &grid, Vec3::new(0.015, 0.015, 0.5)), Some(None));
    }

    #[test]
    fn a_table_refuses_what_it_cannot_answer() {
        let points = surface_points(4);
        let grid = CellGrid::new(&points).unwrap();
        assert!(NearestTable::new(&points, 0.0).is_none());
        assert!(NearestTable::new(&points, f32::NAN).is_none());
        assert!(NearestTable::new(&[], 0.01).is_none());
        assert!(
            NearestTable::new(&points, 1e-5).is_none(),
            "too many blocks for a 10 µm radius"
        );
        let table = NearestTable::new(&points, 0.01).unwrap();
        assert_eq!(table.nearest(&points, &grid, Vec3::new(f32::NAN, 0.0, 0.0)), Some(None));
        assert_eq!(table.nearest(&points, &grid, Vec3::splat(f32::INFINITY)), Some(None));
    }
}
