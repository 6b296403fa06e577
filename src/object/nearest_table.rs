//! The nearest cloud point within one fixed radius, looked up instead of searched: space near
//! the cloud is cut into small cubic cells, and each cell lists the only points that can be the
//! nearest within the radius of a query anywhere in it. Shape complementarity asks this question
//! for every hand surface point of every particle, so its radius gets a table.

use super::grid::{floor_to_i32, keep_nearest, CellGrid};
use crate::math::Vec3;
use std::sync::OnceLock;

/// Per cell of side `radius / SUB`, the points that may be nearest within `radius` to a query
/// in the cell. An answer is the whole-cloud answer, bit for bit: the same point (of equally
/// near points, the lowest index) and the same squared distance.
pub struct NearestTable {
    radius: f32,
    origin: Vec3,
    inverse_cell: f32,
    /// Cells per axis, a whole number of blocks.
    dims: [i32; 3],
    /// Blocks (SUB³ cells) per axis.
    block_dims: [i32; 3],
    /// Per block, its index in `blocks`, or [`Self::NO_BLOCK`] where no point lies within
    /// `radius` of the block.
    slot_of_block: Vec<u32>,
    /// The blocks some point can reach, each filled when a query first lands in it.
    blocks: Vec<OnceLock<Block>>,
}

/// One block's cells: the candidates of cell `k` are `candidates[cell_start[k]..cell_start[k + 1]]`,
/// point indices in ascending order.
struct Block {
    cell_start: [u32; CELLS + 1],
    candidates: Box<[u32]>,
}

/// Cells per block side: a block is `radius` wide, a cell a quarter of it, so a cell on the
/// surface of a cloud sampled every half radius lists a handful of points.
const SUB: i32 = 4;
const SUB_SHIFT: i32 = 2;
const CELLS: usize = (SUB * SUB * SUB) as usize;

impl NearestTable {
    const NO_BLOCK: u32 = u32::MAX;
    /// Most blocks over the padded bounding box; a larger cloud (relative to the radius) keeps
    /// the searched path.
    const MAX_BLOCKS: usize = 1 << 22;

    /// The table for queries of `radius` over `points`; `None` when the radius is not positive
    /// and finite, the cloud is empty, or the padded box would hold more than
    /// [`Self::MAX_BLOCKS`] blocks. Blocks are filled on first use, from `grid` (built over
    /// the same points), so a run pays only for the places its hands reach.
    pub fn new(points: &[Vec3], radius: f32) -> Option<Self> {
        if !(radius.is_finite() && radius > 0.0) {
            return None;
        }
        let first = *points.first()?;
        let (lo, hi) = points
            .iter()
            .fold((first, first), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let cell = radius / SUB as f32;
        let pad = Vec3::splat(radius + cell);
        let origin = lo - pad;
        let span = (hi + pad - origin) / radius;
        let blocks = (0..3).map(|a| span[a].floor() as f64 + 1.0).product::<f64>();
        if !(span.is_finite() && blocks <= Self::MAX_BLOCKS as f64) {
            return None;
        }
        let block_dims = [0, 1, 2].map(|a| span[a].floor() as i32 + 1);
        let blocks = block_dims.iter().map(|&d| d as usize).product::<usize>();
        let mut table = Self {
            radius,
            origin,
            inverse_cell: 1.0 / cell,
            dims: block_dims.map(|d| d * SUB),
            block_dims,
            slot_of_block: vec![Self::NO_BLOCK; blocks],
            blocks: Vec::new(),
        };
        let reach = Vec3::splat(radius + Self::slack(cell));
        let inverse_block = 1.0 / radius;
        for p in points {
            let a = (*p - reach - origin) * inverse_block;
            let b = (*p + reach - origin) * inverse_block;
            let (a, b) = (
                [0, 1, 2].map(|k| floor_to_i32(a[k]).max(0)),
                [0, 1, 2].map(|k| floor_to_i32(b[k]).min(block_dims[k] - 1)),
            );
            for x in a[0]..=b[0] {
                for y in a[1]..=b[1] {
                    for z in a[2]..=b[2] {
                        let b = table.block_index([x, y, z]);
                        if table.slot_of_block[b] == Self::NO_BLOCK {
                            table.slot_of_block[b] = table.blocks.len() as u32;
                            table.blocks.push(OnceLock::new());
                        }
                    }
                }
            }
        }
        Some(table)
    }

    /// Margin on every cell (m), far beyond the rounding that can put a query in a neighbouring
    /// cell, so no point that may answer a query is left out of its cell's list.
    fn slack(cell: f32) -> f32 {
        1e-3 * cell + 1e-6
    }

    /// The radius the table answers.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    #[inline]
    fn block_index(&self, b: [i32; 3]) -> usize {
        (b[0] as usize * self.block_dims[1] as usize + b[1] as usize) * self.block_dims[2] as usize + b[2] as usize
    }

    /// Lists each cell's candidates of block `b` (block coordinates): the points within the
    /// radius of the cell that are no farther from it than some point's farthest corner, since
    /// any other point is farther from every query in the cell than that point is.
    fn fill_block(&self, b: [i32; 3], points: &[Vec3], grid: &CellGrid) -> Block {
        let cell = 1.0 / self.inverse_cell;
        let slack = Self::slack(cell);
        let block_lo = self.origin + Vec3::new(b[0] as f32, b[1] as f32, b[2] as f32) * self.radius;
        let centre = block_lo + Vec3::splat(0.5 * self.radius);
        let mut pool: Vec<u32> = Vec::new();
        let reach = self.radius * (1.0 + 0.5 * 3f32.sqrt()) + 2.0 * slack;
        let gathered = grid.find_within(centre, reach, |i, _| {
            pool.push(i as u32);
            false
        });
        if gathered.is_none() {
            // Wider than the grid answers: every point is a candidate for the bounds below.
            pool = (0..points.len() as u32).collect();
        }
        pool.sort_unstable();
        let mut cell_start = [0u32; CELLS + 1];
        let mut candidates = Vec::new();
        let mut k = 0;
        for sx in 0..SUB {
            for sy in 0..SUB {
                for sz in 0..SUB {
                    let lo = block_lo + Vec3::new(sx as f32, sy as f32, sz as f32) * cell - Vec3::splat(slack);
                    let hi = lo + Vec3::splat(cell + 2.0 * slack);
                    let farthest = pool
                        .iter()
                        .map(|&i| far_corner_distance(points[i as usize], lo, hi))
                        .fold(f32::INFINITY, f32::min);
                    let bound = farthest.min(self.radius) + slack;
                    candidates.extend(
                        pool.iter()
                            .copied()
                            .filter(|&i| box_distance(points[i as usize], lo, hi) <= bound),
                    );
                    k += 1;
                    cell_start[k] = candidates.len() as u32;
                }
            }
        }
        Block {
            cell_start,
            candidates: candidates.into_boxed_slice(),
        }
    }

    /// The nearest of `points` (the table's cloud, indexed by `grid`) within the table's
    /// radius of `query`: its index and squared distance; of equally near points, the lowest
    /// index.
    #[inline]
    pub fn nearest(&self, points: &[Vec3], grid: &CellGrid, query: Vec3) -> Option<(usize, f32)> {
        let c = (query - self.origin) * self.inverse_cell;
        let dims = Vec3::new(self.dims[0] as f32, self.dims[1] as f32, self.dims[2] as f32);
        // Also false for a NaN coordinate. Outside the padded box no point is within reach.
        if !(c.cmpge(Vec3::ZERO).all() && c.cmplt(dims).all()) {
            return None;
        }
        let i = [0, 1, 2].map(|a| floor_to_i32(c[a]).min(self.dims[a] - 1));
        let b = i.map(|v| v >> SUB_SHIFT);
        let slot = self.slot_of_block[self.block_index(b)];
        if slot == Self::NO_BLOCK {
            return None;
        }
        let block = self.blocks[slot as usize].get_or_init(|| self.fill_block(b, points, grid));
        let mask = SUB - 1;
        let k = (((i[0] & mask) * SUB + (i[1] & mask)) * SUB + (i[2] & mask)) as usize;
        let (start, end) = (block.cell_start[k] as usize, block.cell_start[k + 1] as usize);
        let mut best: Option<(u32, f32)> = None;
        let mut bound2 = self.radius * self.radius;
        for &j in &block.candidates[start..end] {
            keep_nearest(&mut best, &mut bound2, j, points[j as usize].distance_squared(query));
        }
        best.map(|(j, d2)| (j as usize, d2))
    }
}

/// Distance from `p` to the box `lo..hi` (0 inside).
fn box_distance(p: Vec3, lo: Vec3, hi: Vec3) -> f32 {
    (lo - p).max(p - hi).max(Vec3::ZERO).length()
}

/// Distance from `p` to the box corner farthest from it.
fn far_corner_distance(p: Vec3, lo: Vec3, hi: Vec3) -> f32 {
    (p - lo).abs().max((hi - p).abs()).length()
}

#[cfg(test)]
mod tests {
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
                        let c =
                            (Vec3::new(rng.random(), rng.random(), rng.random()) * 0.24 - 0.12 - table.origin) / cell;
                        table.origin + c.round() * cell
                    }
                    2 => Vec3::new(rng.random(), rng.random(), rng.random()) * 0.3 - 0.15,
                    _ => Vec3::new(rng.random(), rng.random(), rng.random()) * 4.0 - 2.0,
                };
                let expected = brute_nearest(&points, q, radius);
                let got = table.nearest(&points, &grid, q);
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
        assert_eq!(table.nearest(&points, &grid, Vec3::new(f32::NAN, 0.0, 0.0)), None);
        assert_eq!(table.nearest(&points, &grid, Vec3::splat(f32::INFINITY)), None);
    }
}
