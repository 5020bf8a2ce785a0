//! A regular grid of cubic voxels holding one `f32` per voxel.
//!
//! Voxel `(i, j, k)` is the cube `origin + [i, i+1) x [j, j+1) x [k, k+1)` times `side`; its value
//! sits at the cube's centre. Values are stored with `i` (x) fastest, then `j`, then `k`, so one
//! x-row is contiguous (the ball sums of [`crate::ball`] walk rows).

use crate::VolumeError;

/// The most voxels a grid may hold (2^27, 512 MiB of `f32`): larger requests are errors, not
/// allocation failures.
pub const MAX_VOXELS: usize = 1 << 27;

/// A regular grid of cubic voxels with one `f32` per voxel.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGrid {
    /// Lower corner of voxel `(0, 0, 0)`.
    pub origin: [f64; 3],
    /// Edge length of a voxel.
    pub side: f64,
    /// Number of voxels along x, y and z.
    pub dims: [usize; 3],
    /// One value per voxel, x fastest: index `i + nx * (j + ny * k)`.
    pub values: Vec<f32>,
}

impl VoxelGrid {
    /// A grid of zeros; errors when `side` is not a positive finite number, `origin` is not
    /// finite, a dimension is zero or the grid exceeds [`MAX_VOXELS`].
    pub fn new(origin: [f64; 3], side: f64, dims: [usize; 3]) -> Result<Self, VolumeError> {
        if !(side.is_finite() && side > 0.0) {
            return Err(VolumeError::InvalidGrid(format!(
                "side {side} is not a positive finite number"
            )));
        }
        if let Some(axis) = origin.iter().position(|c| !c.is_finite()) {
            return Err(VolumeError::InvalidGrid(format!(
                "origin coordinate {axis} is {}",
                origin[axis]
            )));
        }
        if let Some(axis) = dims.iter().position(|&d| d == 0) {
            return Err(VolumeError::InvalidGrid(format!(
                "dimension {axis} is zero"
            )));
        }
        let voxels = dims.iter().map(|&d| d as u128).product::<u128>();
        if voxels > MAX_VOXELS as u128 {
            return Err(VolumeError::TooLarge {
                dims,
                voxels,
                limit: MAX_VOXELS,
            });
        }
        Ok(VoxelGrid {
            origin,
            side,
            dims,
            values: vec![0.0; voxels as usize],
        })
    }

    /// The smallest grid of voxel side `side` that covers the box `[lo, hi]` with at least
    /// `margin` voxels to spare on every side, the box centred in it.
    pub fn covering(
        lo: [f64; 3],
        hi: [f64; 3],
        side: f64,
        margin: usize,
    ) -> Result<Self, VolumeError> {
        if !(side.is_finite() && side > 0.0) {
            return Err(VolumeError::InvalidGrid(format!(
                "side {side} is not a positive finite number"
            )));
        }
        let mut dims = [0usize; 3];
        let mut origin = [0.0; 3];
        for a in 0..3 {
            let extent = hi[a] - lo[a];
            if !(extent.is_finite() && extent >= 0.0 && lo[a].is_finite()) {
                return Err(VolumeError::InvalidGrid(format!(
                    "box axis {a} from {} to {} is empty or not finite",
                    lo[a], hi[a]
                )));
            }
            let cells = (extent / side).ceil().max(1.0);
            if cells > MAX_VOXELS as f64 {
                return Err(VolumeError::TooLarge {
                    dims: [usize::MAX; 3],
                    voxels: u128::MAX,
                    limit: MAX_VOXELS,
                });
            }
            dims[a] = cells as usize + 2 * margin;
            let spare = dims[a] as f64 * side - extent;
            origin[a] = lo[a] - 0.5 * spare;
        }
        VoxelGrid::new(origin, side, dims)
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// True when the grid has no voxels (never, for a grid built by [`VoxelGrid::new`]).
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Volume of one voxel, `side^3`.
    pub fn voxel_volume(&self) -> f64 {
        self.side * self.side * self.side
    }

    /// Linear index of voxel `(i, j, k)`.
    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    /// The `(i, j, k)` of a linear index.
    #[inline]
    pub fn coords(&self, index: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [index % nx, (index / nx) % ny, index / (nx * ny)]
    }

    /// Centre of voxel `(i, j, k)`.
    #[inline]
    pub fn centre(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        [
            self.origin[0] + (i as f64 + 0.5) * self.side,
            self.origin[1] + (j as f64 + 0.5) * self.side,
            self.origin[2] + (k as f64 + 0.5) * self.side,
        ]
    }

    /// The voxel whose cube contains `p`, or `None` outside the grid.
    pub fn voxel_containing(&self, p: [f64; 3]) -> Option<[usize; 3]> {
        let mut ijk = [0usize; 3];
        for a in 0..3 {
            let t = ((p[a] - self.origin[a]) / self.side).floor();
            if !(t >= 0.0 && t < self.dims[a] as f64) {
                return None;
            }
            ijk[a] = t as usize;
        }
        Some(ijk)
    }

    /// Adds `weight` at `p`, shared among the eight voxel centres around it by trilinear
    /// weights; shares that fall on centres outside the grid are dropped.
    pub fn splat_trilinear(&mut self, p: [f64; 3], weight: f32) {
        let mut base = [0i64; 3];
        let mut frac = [0f64; 3];
        for a in 0..3 {
            let t = (p[a] - self.origin[a]) / self.side - 0.5;
            if !t.is_finite() || t < -1.0 || t >= self.dims[a] as f64 {
                return;
            }
            let f = t.floor();
            base[a] = f as i64;
            frac[a] = t - f;
        }
        for corner in 0..8 {
            let mut w = weight as f64;
            let mut ijk = [0usize; 3];
            let mut inside = true;
            for a in 0..3 {
                let up = (corner >> a) & 1 == 1;
                let c = base[a] + up as i64;
                if c < 0 || c >= self.dims[a] as i64 {
                    inside = false;
                    break;
                }
                ijk[a] = c as usize;
                w *= if up { frac[a] } else { 1.0 - frac[a] };
            }
            if inside {
                let idx = self.index(ijk[0], ijk[1], ijk[2]);
                self.values[idx] += w as f32;
            }
        }
    }

    /// Sum of all values.
    pub fn sum(&self) -> f64 {
        self.values.iter().map(|&v| v as f64).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_and_coords_round_trip() {
        let g = VoxelGrid::new([0.0; 3], 1.0, [3, 4, 5]).unwrap();
        for idx in 0..g.len() {
            let [i, j, k] = g.coords(idx);
            assert_eq!(g.index(i, j, k), idx);
        }
        assert_eq!(g.index(1, 0, 0), 1);
        assert_eq!(g.index(0, 1, 0), 3);
        assert_eq!(g.index(0, 0, 1), 12);
    }

    #[test]
    fn centres_and_containing_voxel_agree() {
        let g = VoxelGrid::new([-1.0, 2.0, 0.5], 0.25, [4, 3, 2]).unwrap();
        assert_eq!(g.centre(0, 0, 0), [-0.875, 2.125, 0.625]);
        for idx in 0..g.len() {
            let [i, j, k] = g.coords(idx);
            assert_eq!(g.voxel_containing(g.centre(i, j, k)), Some([i, j, k]));
        }
        assert_eq!(g.voxel_containing([-1.01, 2.1, 0.6]), None);
        assert_eq!(g.voxel_containing([0.0, 2.1, 0.6]), None);
    }

    #[test]
    fn covering_centres_the_box_with_margin() {
        let g = VoxelGrid::covering([0.0, 0.0, 0.0], [1.0, 0.5, 0.05], 0.1, 2).unwrap();
        assert_eq!(g.dims, [14, 9, 5]);
        for a in 0..3 {
            let lo = g.origin[a];
            let hi = lo + g.dims[a] as f64 * g.side;
            let box_hi = [1.0, 0.5, 0.05][a];
            assert!((lo + hi - box_hi).abs() < 1e-12, "axis {a} not centred");
            assert!(-lo >= 2.0 * g.side - 1e-12);
        }
    }

    #[test]
    fn trilinear_splat_conserves_weight_and_centroid() {
        let mut g = VoxelGrid::new([0.0; 3], 1.0, [4, 4, 4]).unwrap();
        let p = [1.3, 2.9, 1.75];
        g.splat_trilinear(p, 2.0);
        assert!((g.sum() - 2.0).abs() < 1e-6);
        let mut centroid = [0.0; 3];
        for idx in 0..g.len() {
            let [i, j, k] = g.coords(idx);
            let c = g.centre(i, j, k);
            for a in 0..3 {
                centroid[a] += c[a] * g.values[idx] as f64 / 2.0;
            }
        }
        for a in 0..3 {
            assert!((centroid[a] - p[a]).abs() < 1e-6, "axis {a}: {centroid:?}");
        }
        // A point near the border loses the shares that fall outside.
        let mut g = VoxelGrid::new([0.0; 3], 1.0, [2, 2, 2]).unwrap();
        g.splat_trilinear([0.25, 1.0, 1.0], 1.0);
        assert!((g.sum() - 0.75).abs() < 1e-6);
        g.splat_trilinear([50.0, 1.0, 1.0], 1.0);
        assert!((g.sum() - 0.75).abs() < 1e-6);
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(matches!(
            VoxelGrid::new([0.0; 3], 0.0, [1, 1, 1]),
            Err(VolumeError::InvalidGrid(_))
        ));
        assert!(matches!(
            VoxelGrid::new([f64::NAN, 0.0, 0.0], 1.0, [1, 1, 1]),
            Err(VolumeError::InvalidGrid(_))
        ));
        assert!(matches!(
            VoxelGrid::new([0.0; 3], 1.0, [1, 0, 1]),
            Err(VolumeError::InvalidGrid(_))
        ));
        assert!(matches!(
            VoxelGrid::new([0.0; 3], 1.0, [1 << 10, 1 << 10, 1 << 10]),
            Err(VolumeError::TooLarge { .. })
        ));
        assert!(matches!(
            VoxelGrid::covering([0.0; 3], [1e9, 1.0, 1.0], 1e-3, 0),
            Err(VolumeError::TooLarge { .. })
        ));
        assert!(VoxelGrid::covering([0.0; 3], [-1.0, 1.0, 1.0], 0.1, 0).is_err());
    }
}
