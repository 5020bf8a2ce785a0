//! Convolution of a voxel grid with a ball: `B(x) = sum of grid values at voxels y with
//! |y - x| <= r` (centre distances in voxels), zero outside the grid.
//!
//! **Algorithm: row runs over prefix sums (exact).** A ball is not separable into three 1-D
//! filters, but it is a union of x-runs: for every `(dy, dz)` with `dy^2 + dz^2 <= r^2` the run
//! `|dx| <= w(dy, dz) = floor(sqrt(r^2 - dy^2 - dz^2))`. With the prefix sums of every x-row
//! (`P[i+1] = P[i] + v[i]`, kept in `f64`), a run costs one subtraction, so a ball sum costs
//! about `pi r^2` operations instead of the `4/3 pi r^3` of the direct sum over the ball's
//! offsets. The answer is the same sum as the direct one (up to rounding; the tests compare them).
//!
//! **Why not an FFT.** A ball kernel has no exact separable form, and an FFT convolution
//! transforms the whole padded grid (forward, then inverse, every radius: the shape methods
//! convolve a different grid per radius). At the sizes of the voxel methods (grids of about
//! 10^5 to 10^6 voxels, radii up to about 7 voxels, values wanted at about 1.6 * 10^4 inner
//! voxels) that is roughly `2 * 5 N log2 N ~ 10^8` flops per radius against `pi r^2 ~ 150`
//! subtractions per wanted voxel plus `N` additions for the prefix sums, i.e. a few `10^6`
//! operations; the row-run sum wins by an order of magnitude or more, and it is exact in any
//! grid size with no padding to a fast FFT length. The `volume_bench` example measures the
//! row-run and direct sums against each other at those sizes: row runs, prefix sums included,
//! take a fifth to a quarter of the direct sum's time, with identical results. An FFT would pay off only for radii of tens of
//! voxels evaluated at every voxel.

use crate::grid::VoxelGrid;
use crate::VolumeError;

/// The voxel offsets within distance `radius` (in voxels) of a centre voxel, as x-runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Ball {
    /// The radius in voxels.
    pub radius: f64,
    /// `(dy, dz, w)`: the run `dx = -w..=w` at row offset `(dy, dz)`.
    pub runs: Vec<(i32, i32, i32)>,
}

impl Ball {
    /// The ball of `radius` voxels (offsets with `dx^2 + dy^2 + dz^2 <= radius^2`, ties within
    /// `1e-9` included); errors when the radius is negative or not finite.
    pub fn new(radius: f64) -> Result<Self, VolumeError> {
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(VolumeError::InvalidRadius(radius));
        }
        let r2 = radius * radius + 1e-9;
        // The tolerance applies to the reach too: a radius computed as 2.9999999999999996 must
        // still reach the rows at offset 3.
        let reach = r2.sqrt().floor() as i32;
        let mut runs = Vec::new();
        for dz in -reach..=reach {
            for dy in -reach..=reach {
                let rest = r2 - (dy * dy + dz * dz) as f64;
                if rest >= 0.0 {
                    runs.push((dy, dz, rest.sqrt().floor() as i32));
                }
            }
        }
        Ok(Ball { radius, runs })
    }

    /// Number of voxels in the ball.
    pub fn len(&self) -> usize {
        self.runs.iter().map(|r| 2 * r.2 as usize + 1).sum()
    }

    /// True for no voxels (never: the centre is always in).
    pub fn is_empty(&self) -> bool {
        self.runs.is_empty()
    }

    /// Every offset `(dx, dy, dz)` of the ball.
    pub fn offsets(&self) -> impl Iterator<Item = [i32; 3]> + '_ {
        self.runs
            .iter()
            .flat_map(|&(dy, dz, w)| (-w..=w).map(move |dx| [dx, dy, dz]))
    }
}

/// Prefix sums of every x-row of a grid, for repeated ball sums over it.
#[derive(Debug, Clone)]
pub struct RowPrefix {
    dims: [usize; 3],
    /// `(nx + 1)` sums per row, rows in the grid's order.
    sums: Vec<f64>,
}

impl RowPrefix {
    /// The prefix sums of `grid`'s rows.
    pub fn new(grid: &VoxelGrid) -> Self {
        let nx = grid.dims[0];
        let rows = grid.len() / nx;
        let mut sums = Vec::with_capacity(rows * (nx + 1));
        for row in grid.values.chunks_exact(nx) {
            let mut acc = 0.0f64;
            sums.push(0.0);
            for &v in row {
                acc += v as f64;
                sums.push(acc);
            }
        }
        RowPrefix {
            dims: grid.dims,
            sums,
        }
    }

    /// The ball sum centred on voxel `(i, j, k)`.
    pub fn ball_sum(&self, ball: &Ball, [i, j, k]: [usize; 3]) -> f64 {
        let [nx, ny, nz] = self.dims;
        let stride = nx + 1;
        let mut total = 0.0;
        for &(dy, dz, w) in &ball.runs {
            let y = j as i64 + dy as i64;
            let z = k as i64 + dz as i64;
            if y < 0 || z < 0 || y >= ny as i64 || z >= nz as i64 {
                continue;
            }
            let row = (y as usize + ny * z as usize) * stride;
            let lo = (i as i64 - w as i64).max(0) as usize;
            let hi = ((i as i64 + w as i64 + 1).min(nx as i64)) as usize;
            if lo < hi {
                total += self.sums[row + hi] - self.sums[row + lo];
            }
        }
        total
    }
}

/// Ball sums of `grid` at the voxels `at` (linear indices), by row runs.
pub fn ball_sums_at(grid: &VoxelGrid, ball: &Ball, at: &[usize]) -> Vec<f64> {
    let prefix = RowPrefix::new(grid);
    at.iter()
        .map(|&idx| prefix.ball_sum(ball, grid.coords(idx)))
        .collect()
}

/// Ball sums of `grid` at the voxels `at` by the direct sum over the ball's offsets (the
/// reference for [`ball_sums_at`]; slower for radii above about one voxel).
pub fn ball_sums_at_direct(grid: &VoxelGrid, ball: &Ball, at: &[usize]) -> Vec<f64> {
    let [nx, ny, nz] = grid.dims.map(|d| d as i64);
    let offsets: Vec<[i32; 3]> = ball.offsets().collect();
    at.iter()
        .map(|&idx| {
            let [i, j, k] = grid.coords(idx).map(|c| c as i64);
            let mut total = 0.0f64;
            for o in &offsets {
                let (x, y, z) = (i + o[0] as i64, j + o[1] as i64, k + o[2] as i64);
                if x >= 0 && y >= 0 && z >= 0 && x < nx && y < ny && z < nz {
                    total += grid.values[(x + nx * (y + ny * z)) as usize] as f64;
                }
            }
            total
        })
        .collect()
}

/// The full convolution of `grid` with `ball` (every voxel), zero padding outside the grid.
pub fn convolve_ball(grid: &VoxelGrid, ball: &Ball) -> VoxelGrid {
    let prefix = RowPrefix::new(grid);
    let mut out = grid.clone();
    for (idx, v) in out.values.iter_mut().enumerate() {
        *v = prefix.ball_sum(ball, grid.coords(idx)) as f32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ball_sizes_are_the_lattice_point_counts() {
        // Lattice points in balls of radius 0, 1, sqrt 2, sqrt 3, 2: 1, 7, 19, 27, 33.
        for (r, n) in [
            (0.0, 1),
            (1.0, 7),
            (2f64.sqrt(), 19),
            (3f64.sqrt(), 27),
            (2.0, 33),
        ] {
            assert_eq!(Ball::new(r).unwrap().len(), n, "radius {r}");
        }
        // Large balls approach 4/3 pi r^3.
        let b = Ball::new(20.0).unwrap();
        let ratio = b.len() as f64 / (4.0 / 3.0 * std::f64::consts::PI * 8000.0);
        assert!((ratio - 1.0).abs() < 0.01, "{ratio}");
        // A radius a rounding below an integer gives the same ball as the integer.
        let three = Ball::new(3.0).unwrap();
        assert_eq!(Ball::new(3.0 - 4e-16).unwrap().runs, three.runs);
        assert_eq!(three.len(), 123);
        assert!(Ball::new(-1.0).is_err());
        assert!(Ball::new(f64::NAN).is_err());
    }

    #[test]
    fn row_runs_equal_the_direct_sum() {
        let mut g = VoxelGrid::new([0.0; 3], 1.0, [13, 9, 7]).unwrap();
        for (n, v) in g.values.iter_mut().enumerate() {
            *v = ((n * 7919) % 101) as f32 / 10.0 - 3.0;
        }
        let all: Vec<usize> = (0..g.len()).collect();
        for r in [0.0, 1.0, 1.5, 2.5, 4.0, 6.5] {
            let ball = Ball::new(r).unwrap();
            let fast = ball_sums_at(&g, &ball, &all);
            let direct = ball_sums_at_direct(&g, &ball, &all);
            for (a, b) in fast.iter().zip(&direct) {
                assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "r {r}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn convolving_a_unit_impulse_paints_the_ball() {
        let mut g = VoxelGrid::new([0.0; 3], 1.0, [11, 11, 11]).unwrap();
        let centre = g.index(5, 5, 5);
        g.values[centre] = 1.0;
        let ball = Ball::new(3.2).unwrap();
        let out = convolve_ball(&g, &ball);
        assert!((out.sum() - ball.len() as f64).abs() < 1e-9);
        for idx in 0..out.len() {
            let [i, j, k] = out.coords(idx).map(|c| c as f64 - 5.0);
            let inside = i * i + j * j + k * k <= 3.2 * 3.2;
            assert_eq!(out.values[idx], if inside { 1.0 } else { 0.0 });
        }
    }
}
