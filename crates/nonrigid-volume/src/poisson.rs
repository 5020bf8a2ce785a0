//! The interior of a mesh as a 6-connected voxel lattice, and the screened Poisson equation on it
//! solved by conjugate gradients in `f32`: the field of the screened Poisson hyperfield (SPH)
//! descriptor (Guler, Tari and Unal; SHREC'15 paper, section 5.5, eq. 7; card 4 of
//! `shared/methods/cards.md`).
//!
//! **Lattice** ([`InteriorLattice`]). The interior cells are the voxels whose centre has a
//! generalised winding number `|w| > 1/2` ([`crate::crossings::WindingNumbers`]: exact
//! crossings for a closed mesh, the hierarchy otherwise); every other voxel, and every
//! position outside the grid, is exterior. [`interior_lattice`] picks the voxel side so that the
//! interior holds about a target number of cells ("a fixed volume of 250,000 voxels", read as the
//! card does: the shape is scaled, not the grid): the side `cbrt(V / target)` from the enclosed
//! volume `V` ([`crate::enclosed_volume`]), then, when the count misses the target by more than
//! a tolerance (holes, thin parts, the staircase at the surface), the side rescaled by
//! `cbrt(count / target)` and the grid re-classified, up to [`MAX_LATTICE_ATTEMPTS`] times; the
//! attempt nearest the target is kept. Cells are numbered in the grid's linear order (x fastest).
//!
//! **Equation** (paper eq. 7, in voxel units: unit spacing, `rho` in voxels). `Delta v - v /
//! rho^2 = 0` in the interior, `v = 1` on the boundary. With the 7-point Laplacian and the
//! boundary value carried by the lattice edges to exterior cells (the card's reading of the
//! paper's `chi_BC`: the boundary sits at the exterior cells' centres, half a voxel beyond the
//! last interior centre), each interior cell `x` gives
//! `(6 + sigma) v_x - sum_{interior y ~ x} v_y = e_x`, `sigma = 1 / rho^2`, `e_x` its number of
//! exterior neighbours. The matrix `A = (6 + sigma) I - Adj` is symmetric and strictly diagonally
//! dominant, so positive definite. We solve for `u = 1 - v` instead: since `A 1 = sigma 1 + e`,
//! `A u = sigma 1` with `u = 0` on the boundary. That form has two advantages: the right-hand side
//! scales with `sigma`, and as `rho` grows `u -> sigma phi` with `Delta phi = -1`, so the previous
//! `rho`'s solution rescaled is an excellent start ([`WarmStart::Scaled`]: the multiple of it that
//! minimises the energy norm of the error, one extra product); and the relative residual bounds
//! the RMS error of `u` directly (the smallest eigenvalue of `A` is at least `sigma`, so
//! `||u - u*|| <= ||r|| / sigma = tol sqrt(n)`). The maximum principle puts the exact `v` in
//! `(0, 1)` and makes it increase with `rho`; the computed `v` is clamped into `[0, 1]` (an `f32`
//! `u` next to 1 cannot resolve `v = e^{-d/rho}` below about `1e-7`, deep inside at small `rho`).
//!
//! **Solver.** The paper's authors iterated `v <- v + tau P v` (explicit gradient descent) on a
//! GPU; conjugate gradients on the same system reach the same fixed point in far fewer
//! iterations. No preconditioner: the diagonal is constant, so Jacobi would change nothing, and
//! incomplete factorisations are sequential. Multigrid was not implemented: with the warm starts
//! CG needs few iterations per `rho` (the `sph_bench` example prints them), so a multigrid cycle
//! (several smoothing sweeps and transfers per level on an irregular domain) has little to win.
//! Vectors are `f32` (the lattice of 250,000 cells fits in cache); dot products are accumulated in
//! `f64` over fixed chunks combined in order, so results do not depend on the thread count.
//! Hand-written: the operator is a stencil on an irregular cell set, and a general sparse
//! library (faer) would store the matrix explicitly and work in `f64`.

use crate::crossings::WindingNumbers;
use crate::enclosed::enclosed_volume;
use crate::grid::VoxelGrid;
use crate::winding::is_inside;
use crate::VolumeError;
use nonrigid_mesh::TriMesh;
use rayon::prelude::*;

/// Cells per parallel chunk of the solver's passes (a fixed split, so sums do not depend on the
/// number of threads).
const CHUNK: usize = 4096;

/// Edge of the voxel blocks the lattice's winding-number grid is filled from
/// ([`crate::WindingNumberTree::fill_grid_in_blocks`]) when the mesh is open.
pub const LATTICE_BLOCK: usize = 16;

/// The most voxelisations [`interior_lattice`] tries before keeping the nearest to the target.
pub const MAX_LATTICE_ATTEMPTS: usize = 4;

/// The interior cells of a voxel grid with their 6-neighbourhoods.
#[derive(Debug, Clone, PartialEq)]
pub struct InteriorLattice {
    /// Lower corner of voxel `(0, 0, 0)` of the grid the cells live in.
    pub origin: [f64; 3],
    /// Edge length of a voxel.
    pub side: f64,
    /// Dimensions of that grid.
    pub dims: [usize; 3],
    /// The grid's linear index of each interior cell, ascending.
    pub cells: Vec<usize>,
    /// For each cell, its neighbours along -x, +x, -y, +y, -z, +z as cell numbers, or
    /// `cells.len()` for an exterior neighbour (the solver's vectors carry one extra zero there).
    pub neighbours: Vec<[u32; 6]>,
}

impl InteriorLattice {
    /// The lattice of the cells of `winding` (a grid of winding numbers) with `|w| > 1/2`.
    /// Errors when no cell is interior or there are more than `u32::MAX - 1`.
    pub fn from_winding(winding: &VoxelGrid) -> Result<Self, VolumeError> {
        let inside: Vec<bool> = winding.values.iter().map(|&w| is_inside(w)).collect();
        Self::from_mask(winding, &inside)
    }

    /// The lattice of the cells of `grid`'s geometry where `inside` is true (one flag per voxel).
    pub fn from_mask(grid: &VoxelGrid, inside: &[bool]) -> Result<Self, VolumeError> {
        if inside.len() != grid.len() {
            return Err(VolumeError::InvalidGrid(format!(
                "{} inside flags for a grid of {} voxels",
                inside.len(),
                grid.len()
            )));
        }
        let cells: Vec<usize> = (0..grid.len()).filter(|&i| inside[i]).collect();
        if cells.is_empty() {
            return Err(VolumeError::NoInterior { side: grid.side });
        }
        if cells.len() >= u32::MAX as usize {
            return Err(VolumeError::InvalidGrid(format!(
                "{} interior cells exceed the u32 numbering",
                cells.len()
            )));
        }
        let n = cells.len() as u32;
        let mut number = vec![n; grid.len()];
        for (c, &idx) in cells.iter().enumerate() {
            number[idx] = c as u32;
        }
        let [nx, ny, nz] = grid.dims;
        let neighbours = cells
            .par_iter()
            .map(|&idx| {
                let [i, j, k] = grid.coords(idx);
                let at = |ok: bool, other: usize| if ok { number[other] } else { n };
                [
                    at(i > 0, idx.wrapping_sub(1)),
                    at(i + 1 < nx, idx + 1),
                    at(j > 0, idx.wrapping_sub(nx)),
                    at(j + 1 < ny, idx + nx),
                    at(k > 0, idx.wrapping_sub(nx * ny)),
                    at(k + 1 < nz, idx + nx * ny),
                ]
            })
            .collect();
        Ok(InteriorLattice {
            origin: grid.origin,
            side: grid.side,
            dims: grid.dims,
            cells,
            neighbours,
        })
    }

    /// Number of interior cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// True when there are no cells (never, for a lattice built here).
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Centre of cell `c`.
    pub fn centre(&self, c: usize) -> [f64; 3] {
        let [nx, ny, _] = self.dims;
        let idx = self.cells[c];
        let ijk = [idx % nx, (idx / nx) % ny, idx / (nx * ny)];
        [0, 1, 2].map(|a| self.origin[a] + (ijk[a] as f64 + 0.5) * self.side)
    }

    /// Number of exterior neighbours of each cell (the Dirichlet right-hand side of `v`).
    pub fn exterior_counts(&self) -> Vec<u8> {
        let n = self.len() as u32;
        self.neighbours
            .iter()
            .map(|nb| nb.iter().filter(|&&m| m == n).count() as u8)
            .collect()
    }

    /// The cell containing `p`, if that voxel is interior.
    pub fn cell_containing(&self, p: [f64; 3]) -> Option<usize> {
        let mut ijk = [0usize; 3];
        for a in 0..3 {
            let t = ((p[a] - self.origin[a]) / self.side).floor();
            if !(t >= 0.0 && t < self.dims[a] as f64) {
                return None;
            }
            ijk[a] = t as usize;
        }
        let idx = ijk[0] + self.dims[0] * (ijk[1] + self.dims[1] * ijk[2]);
        self.cells.binary_search(&idx).ok()
    }
}

/// How [`interior_lattice`] met its target.
#[derive(Debug, Clone, PartialEq)]
pub struct LatticeReport {
    /// The signed enclosed volume (negative: faces point inward).
    pub volume: f64,
    /// Interior cell counts of the attempts, in order.
    pub attempts: Vec<usize>,
}

/// The interior of `mesh` as a lattice of about `target` cells, within `tolerance` (relative)
/// when [`MAX_LATTICE_ATTEMPTS`] voxelisations can reach it (module doc). The grid covers the
/// bounding box with one exterior voxel to spare on every side. Errors on a mesh with no faces,
/// a non-finite vertex, no enclosed volume or no interior cell.
pub fn interior_lattice(
    mesh: &TriMesh,
    target: usize,
    tolerance: f64,
) -> Result<(InteriorLattice, LatticeReport), VolumeError> {
    if target == 0 {
        return Err(VolumeError::InvalidGrid(
            "the target interior cell count is zero".into(),
        ));
    }
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(VolumeError::InvalidGrid(format!(
            "the lattice tolerance {tolerance} is not a finite number >= 0"
        )));
    }
    let winding = WindingNumbers::new(mesh)?;
    let (lo, hi) = mesh.bounding_box().ok_or(VolumeError::NoFaces)?;
    let volume = enclosed_volume(mesh);
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f64, f64::max);
    // Below 1e-9 of the bounding box's cube the volume is rounding, not content.
    if !(volume.is_finite() && volume.abs() > 1e-9 * extent.powi(3)) {
        return Err(VolumeError::NoVolume(volume));
    }
    let mut side = (volume.abs() / target as f64).cbrt();
    let mut best: Option<InteriorLattice> = None;
    let mut attempts = Vec::new();
    for _ in 0..MAX_LATTICE_ATTEMPTS {
        let mut grid = VoxelGrid::covering(lo, hi, side, 1)?;
        winding.fill_grid_in_blocks(&mut grid, LATTICE_BLOCK)?;
        let count = grid.values.iter().filter(|&&w| is_inside(w)).count();
        attempts.push(count);
        let miss = |c: usize| (c as f64 / target as f64 - 1.0).abs();
        if count > 0 && best.as_ref().is_none_or(|b| miss(count) < miss(b.len())) {
            best = Some(InteriorLattice::from_winding(&grid)?);
        }
        if count > 0 && miss(count) <= tolerance {
            break;
        }
        // No interior at this side: the shape is thinner than a voxel; halve the side.
        let ratio = if count == 0 {
            0.125
        } else {
            count as f64 / target as f64
        };
        side *= ratio.cbrt();
    }
    let lattice = best.ok_or(VolumeError::NoInterior { side })?;
    Ok((lattice, LatticeReport { volume, attempts }))
}

/// How a solve starts from the previous `rho`'s solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WarmStart {
    /// From zero (`v = 1` everywhere) every time.
    Cold,
    /// From the previous solution as it is.
    Previous,
    /// From the multiple of the previous solution nearest the new one in the energy norm.
    Scaled,
    /// From the Galerkin projection of the new solution onto the span of all previous ones
    /// (Fischer 1998): the start nearest the solution in the energy norm within that span.
    Projected,
}

/// Stopping rule of the conjugate gradients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgParams {
    /// Stop when `||r|| <= tolerance ||b||` (bounds the RMS error of `u`, module doc).
    pub tolerance: f64,
    /// Give up after this many iterations.
    pub max_iterations: usize,
}

impl Default for CgParams {
    fn default() -> Self {
        CgParams {
            tolerance: 1e-4,
            max_iterations: 5000,
        }
    }
}

/// What one solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CgReport {
    /// The screening radius solved for.
    pub rho: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Final `||r|| / ||b||` (the recursively updated residual).
    pub relative_residual: f64,
    /// Whether the tolerance was met.
    pub converged: bool,
}

/// The screened Poisson operator `A = (6 + 1/rho^2) I - Adj` of a lattice and its solver.
pub struct ScreenedPoisson<'a> {
    lattice: &'a InteriorLattice,
}

/// `sum_i a_i b_i` over fixed chunks in f64, combined in order.
fn dot(a: &[f32], b: &[f32]) -> f64 {
    let parts: Vec<f64> = a
        .par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(x, y)| x.iter().zip(y).map(|(&p, &q)| p as f64 * q as f64).sum())
        .collect();
    parts.iter().sum()
}

impl<'a> ScreenedPoisson<'a> {
    /// The operator of `lattice`.
    pub fn new(lattice: &'a InteriorLattice) -> Self {
        ScreenedPoisson { lattice }
    }

    /// `y = A x` with `sigma = 1/rho^2`; `x` has one extra trailing zero (length `n + 1`);
    /// returns `x . y` (f64, fixed chunks).
    pub fn apply(&self, sigma: f32, x: &[f32], y: &mut [f32]) -> f64 {
        let n = self.lattice.len();
        debug_assert!(x.len() == n + 1 && x[n] == 0.0 && y.len() >= n);
        let diag = 6.0 + sigma;
        let parts: Vec<f64> = y[..n]
            .par_chunks_mut(CHUNK)
            .zip(self.lattice.neighbours.par_chunks(CHUNK))
            .enumerate()
            .map(|(c, (out, nbs))| {
                let base = c * CHUNK;
                let mut acc = 0.0f64;
                for (o, (nb, &xi)) in out.iter_mut().zip(nbs.iter().zip(&x[base..])) {
                    let s = (x[nb[0] as usize] + x[nb[1] as usize])
                        + (x[nb[2] as usize] + x[nb[3] as usize])
                        + (x[nb[4] as usize] + x[nb[5] as usize]);
                    *o = diag * xi - s;
                    acc += xi as f64 * *o as f64;
                }
                acc
            })
            .collect();
        parts.iter().sum()
    }

    /// Solves `A u = sigma 1` (`sigma = 1/rho^2`) by conjugate gradients from the start in `u`
    /// (length `n + 1`, last entry 0, overwritten by the solution).
    pub fn solve_u(&self, rho: f64, u: &mut [f32], p: &CgParams) -> Result<CgReport, VolumeError> {
        let n = self.lattice.len();
        if !(rho.is_finite() && rho > 0.0) {
            return Err(VolumeError::InvalidRadius(rho));
        }
        if u.len() != n + 1 {
            return Err(VolumeError::InvalidGrid(format!(
                "solution vector of length {} for {n} cells (needs n + 1)",
                u.len()
            )));
        }
        u[n] = 0.0;
        let sigma = (1.0 / (rho * rho)) as f32;
        let b_norm = (sigma as f64) * (n as f64).sqrt();
        // r = b - A u.
        let mut q = vec![0.0f32; n + 1];
        self.apply(sigma, u, &mut q);
        let mut r: Vec<f32> = q[..n].iter().map(|&aq| sigma - aq).collect();
        let mut d = r.clone();
        d.push(0.0);
        let mut rr = dot(&r, &r);
        let target = p.tolerance * b_norm;
        let mut iterations = 0;
        while rr.sqrt() > target && iterations < p.max_iterations {
            let dq = self.apply(sigma, &d, &mut q);
            if dq.is_nan() || dq <= 0.0 {
                break;
            }
            let alpha = (rr / dq) as f32;
            let parts: Vec<f64> = u[..n]
                .par_chunks_mut(CHUNK)
                .zip(r.par_chunks_mut(CHUNK))
                .zip(d[..n].par_chunks(CHUNK).zip(q[..n].par_chunks(CHUNK)))
                .map(|((uc, rc), (dc, qc))| {
                    let mut acc = 0.0f64;
                    for ((ui, ri), (&di, &qi)) in
                        uc.iter_mut().zip(rc.iter_mut()).zip(dc.iter().zip(qc))
                    {
                        *ui += alpha * di;
                        *ri -= alpha * qi;
                        acc += *ri as f64 * *ri as f64;
                    }
                    acc
                })
                .collect();
            let rr_new: f64 = parts.iter().sum();
            let beta = (rr_new / rr) as f32;
            d[..n]
                .par_chunks_mut(CHUNK)
                .zip(r.par_chunks(CHUNK))
                .for_each(|(dc, rc)| {
                    for (di, &ri) in dc.iter_mut().zip(rc) {
                        *di = ri + beta * *di;
                    }
                });
            rr = rr_new;
            iterations += 1;
        }
        let relative_residual = rr.sqrt() / b_norm;
        Ok(CgReport {
            rho,
            iterations,
            relative_residual,
            converged: relative_residual <= p.tolerance,
        })
    }

    /// The scale `s` minimising the energy norm of `s w - u*` for the solution `u*` at `rho`:
    /// `s = (w . b) / (w . A w)`; 0 when `w` is zero.
    pub fn galerkin_scale(&self, rho: f64, w: &[f32]) -> f64 {
        let n = self.lattice.len();
        let sigma = (1.0 / (rho * rho)) as f32;
        let mut q = vec![0.0f32; n];
        let waw = self.apply(sigma, w, &mut q);
        let wb: f64 = sigma as f64 * dot(&w[..n], &vec![1.0; n]);
        if waw > 0.0 {
            wb / waw
        } else {
            0.0
        }
    }
}

/// An orthonormal basis `Q` of the previous solutions with `Q^T L Q` (`L = A - sigma I`, the
/// unscreened operator) and `Q^T 1`, for Galerkin starts: the new solution's best
/// approximation in the span solves `(Q^T L Q + sigma I) y = sigma Q^T 1` (k x k, by Cholesky
/// in f64) and is `Q y`. Each solution added costs one product with `L` and two
/// Gram-Schmidt passes against the basis.
#[derive(Default)]
struct Projection {
    /// Basis vectors (each of length n).
    q: Vec<Vec<f32>>,
    /// `Q^T L Q`, row-major, `k x k`.
    lq: Vec<f64>,
    /// `Q^T 1`.
    q_ones: Vec<f64>,
}

impl Projection {
    fn start(&self, rho: f64, u: &mut [f32]) {
        let k = self.q.len();
        u.fill(0.0);
        if k == 0 {
            return;
        }
        let sigma = 1.0 / (rho * rho);
        let mut g = self.lq.clone();
        for i in 0..k {
            g[i * k + i] += sigma;
        }
        let rhs: Vec<f64> = self.q_ones.iter().map(|v| sigma * v).collect();
        let Some(y) = cholesky_solve(&mut g, k, rhs) else {
            return;
        };
        u.par_chunks_mut(CHUNK).enumerate().for_each(|(c, uc)| {
            let base = c * CHUNK;
            for (qi, &yi) in self.q.iter().zip(&y) {
                let yi = yi as f32;
                for (o, &qv) in uc.iter_mut().zip(&qi[base..]) {
                    *o += yi * qv;
                }
            }
        });
    }

    fn add(&mut self, op: &ScreenedPoisson, u: &[f32]) {
        let n = op.lattice.len();
        let mut w: Vec<f32> = u[..n].to_vec();
        let norm0 = dot(&w, &w).sqrt();
        if norm0.is_nan() || norm0 <= 0.0 {
            return;
        }
        for _ in 0..2 {
            for qi in &self.q {
                let c = dot(qi, &w) as f32;
                w.par_chunks_mut(CHUNK)
                    .zip(qi.par_chunks(CHUNK))
                    .for_each(|(wc, qc)| wc.iter_mut().zip(qc).for_each(|(a, &b)| *a -= c * b));
            }
        }
        let norm = dot(&w, &w).sqrt();
        // Nothing new (to f32 rounding): the span already holds this solution.
        if norm < 1e-4 * norm0 {
            return;
        }
        let inv = (1.0 / norm) as f32;
        w.iter_mut().for_each(|x| *x *= inv);
        w.push(0.0);
        let mut lw = vec![0.0f32; n];
        op.apply(0.0, &w, &mut lw);
        w.pop();
        let k = self.q.len();
        let mut lq = vec![0.0f64; (k + 1) * (k + 1)];
        for i in 0..k {
            for j in 0..k {
                lq[i * (k + 1) + j] = self.lq[i * k + j];
            }
            let v = dot(&self.q[i], &lw);
            lq[i * (k + 1) + k] = v;
            lq[k * (k + 1) + i] = v;
        }
        lq[k * (k + 1) + k] = dot(&w, &lw);
        self.lq = lq;
        self.q_ones.push(w.iter().map(|&x| x as f64).sum());
        self.q.push(w);
    }
}

/// Solves the SPD system `g x = b` (`k x k`, row-major, overwritten by its Cholesky factor);
/// `None` when it is not numerically positive definite.
fn cholesky_solve(g: &mut [f64], k: usize, mut b: Vec<f64>) -> Option<Vec<f64>> {
    for j in 0..k {
        let mut d = g[j * k + j];
        for p in 0..j {
            d -= g[j * k + p] * g[j * k + p];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        g[j * k + j] = d;
        for i in j + 1..k {
            let mut s = g[i * k + j];
            for p in 0..j {
                s -= g[i * k + p] * g[j * k + p];
            }
            g[i * k + j] = s / d;
        }
    }
    for i in 0..k {
        let mut s = b[i];
        for p in 0..i {
            s -= g[i * k + p] * b[p];
        }
        b[i] = s / g[i * k + i];
    }
    for i in (0..k).rev() {
        let mut s = b[i];
        for p in i + 1..k {
            s -= g[p * k + i] * b[p];
        }
        b[i] = s / g[i * k + i];
    }
    Some(b)
}

/// The screened Poisson hyperfield of a lattice: `v` for each `rho`.
#[derive(Debug, Clone, PartialEq)]
pub struct Hyperfield {
    /// The screening radii, in voxels, in the order solved.
    pub rhos: Vec<f64>,
    /// `Y`, row-major `cells x rhos`: row `c` is the `rho`-curve of cell `c`, in `[0, 1]`.
    pub values: Vec<f32>,
    /// One report per `rho`.
    pub reports: Vec<CgReport>,
}

impl Hyperfield {
    /// The `rho`-curve of cell `c`.
    pub fn row(&self, c: usize) -> &[f32] {
        let m = self.rhos.len();
        &self.values[c * m..(c + 1) * m]
    }
}

/// The field `v = 1 - u` of `lattice` at every radius of `rhos` (voxel units, solved in the order
/// given; ascending makes the warm starts work), each solve started as `warm` says.
pub fn hyperfield(
    lattice: &InteriorLattice,
    rhos: &[f64],
    params: &CgParams,
    warm: WarmStart,
) -> Result<Hyperfield, VolumeError> {
    if rhos.is_empty() {
        return Err(VolumeError::InvalidGrid("no screening radius given".into()));
    }
    if let Some(&bad) = rhos.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        return Err(VolumeError::InvalidRadius(bad));
    }
    let n = lattice.len();
    let m = rhos.len();
    let op = ScreenedPoisson::new(lattice);
    let mut u = vec![0.0f32; n + 1];
    let mut values = vec![0.0f32; n * m];
    let mut reports = Vec::with_capacity(m);
    let mut basis = Projection::default();
    for (j, &rho) in rhos.iter().enumerate() {
        match warm {
            WarmStart::Cold => u.fill(0.0),
            WarmStart::Previous => {}
            WarmStart::Scaled => {
                if j > 0 {
                    let s = op.galerkin_scale(rho, &u) as f32;
                    u.iter_mut().for_each(|x| *x *= s);
                }
            }
            WarmStart::Projected => basis.start(rho, &mut u[..n]),
        }
        reports.push(op.solve_u(rho, &mut u, params)?);
        if warm == WarmStart::Projected {
            basis.add(&op, &u);
        }
        values
            .par_chunks_mut(CHUNK * m)
            .zip(u[..n].par_chunks(CHUNK))
            .for_each(|(rows, uc)| {
                for (row, &ui) in rows.chunks_mut(m).zip(uc) {
                    row[j] = (1.0 - ui).clamp(0.0, 1.0);
                }
            });
    }
    Ok(Hyperfield {
        rhos: rhos.to_vec(),
        values,
        reports,
    })
}

/// `count` radii log-spaced from `min` to `max` (both included; one radius gives `min`).
pub fn log_spaced(min: f64, max: f64, count: usize) -> Vec<f64> {
    if count == 1 {
        return vec![min];
    }
    (0..count)
        .map(|i| min * (max / min).powf(i as f64 / (count - 1) as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives::{icosphere, torus};

    /// The lattice of the cells of a ball of radius `r` voxels about the grid centre.
    fn ball_lattice(r: f64) -> InteriorLattice {
        let n = (2.0 * r).ceil() as usize + 3;
        let grid = VoxelGrid::new([-(n as f64) / 2.0; 3], 1.0, [n; 3]).unwrap();
        let inside: Vec<bool> = (0..grid.len())
            .map(|idx| {
                let [i, j, k] = grid.coords(idx);
                let c = grid.centre(i, j, k);
                c.iter().map(|x| x * x).sum::<f64>() < r * r
            })
            .collect();
        InteriorLattice::from_mask(&grid, &inside).unwrap()
    }

    /// The analytic radial solution in a ball of radius `big_r` with `v = 1` on its surface:
    /// `v(r) = i0(r / rho) / i0(R / rho)`, `i0(x) = sinh(x) / x` the modified spherical Bessel
    /// function of the first kind of order 0.
    fn analytic(r: f64, big_r: f64, rho: f64) -> f64 {
        let i0 = |x: f64| if x < 1e-8 { 1.0 } else { x.sinh() / x };
        i0(r / rho) / i0(big_r / rho)
    }

    /// Max error of the field of a ball of `radius` voxels against the analytic solution whose
    /// boundary lies half a voxel beyond the ball (at the first exterior centres).
    fn ball_error(radius: f64, rho_in_radii: f64) -> f64 {
        let lat = ball_lattice(radius);
        let rho = rho_in_radii * radius;
        let f = hyperfield(
            &lat,
            &[rho],
            &CgParams {
                tolerance: 1e-6,
                max_iterations: 2000,
            },
            WarmStart::Cold,
        )
        .unwrap();
        let mut worst = 0.0f64;
        for c in 0..lat.len() {
            let p = lat.centre(c);
            let r = p.iter().map(|x| x * x).sum::<f64>().sqrt();
            let want = analytic(r, radius + 0.5, rho);
            worst = worst.max((f.values[c] as f64 - want).abs());
        }
        worst
    }

    #[test]
    fn ball_field_matches_the_modified_spherical_bessel_solution() {
        // rho from 1.8 voxels (0.3 R on the coarsest ball) up: below about 2 voxels the
        // exponential boundary layer is not resolved by the lattice at all.
        for rho_in_radii in [0.3, 0.6, 1.5] {
            let errors: Vec<f64> = [6.0, 12.0, 18.0]
                .iter()
                .map(|&radius| {
                    let e = ball_error(radius, rho_in_radii);
                    // The staircase boundary moves the surface by up to a voxel; the field's
                    // slope there is at most 1/rho (voxels), so the error is bounded by a
                    // fraction of h / rho: a quarter (measured up to 0.23).
                    let h_over_rho = 1.0 / (rho_in_radii * radius);
                    assert!(
                        e < 0.25 * h_over_rho,
                        "R = {radius}, rho = {rho_in_radii} R: error {e}"
                    );
                    e
                })
                .collect();
            // And it falls as the voxel shrinks relative to the ball.
            assert!(
                errors[0] > errors[1] && errors[1] > errors[2],
                "rho = {rho_in_radii} R: {errors:?}"
            );
        }
    }

    #[test]
    fn field_is_in_zero_one_and_increases_with_rho() {
        let lat = ball_lattice(7.0);
        let rhos = log_spaced(1.0, 40.0, 12);
        let f = hyperfield(
            &lat,
            &rhos,
            &CgParams {
                tolerance: 1e-6,
                ..CgParams::default()
            },
            WarmStart::Scaled,
        )
        .unwrap();
        assert_eq!(f.values.len(), lat.len() * 12);
        assert!(f.reports.iter().all(|r| r.converged));
        for c in 0..lat.len() {
            let row = f.row(c);
            // The exact v is above e^{-7.5} = 5e-4 here: strictly positive.
            assert!(row.iter().all(|&v| v > 0.0 && v <= 1.0), "{row:?}");
            for w in row.windows(2) {
                assert!(w[1] >= w[0] - 1e-5, "cell {c}: {row:?}");
            }
        }
        // A cell next to the boundary is near 1 already at small rho; the centre rises slowly.
        let centre = lat.cell_containing([0.5, 0.5, 0.5]).unwrap();
        // (The cell centred at (1, 1, 1): analytic 0.013 and 0.995.)
        assert!(f.row(centre)[0] < 0.03 && f.row(centre)[11] > 0.9);
    }

    #[test]
    fn warm_starts_give_the_same_field_in_fewer_iterations() {
        let lat = ball_lattice(9.0);
        let rhos = log_spaced(1.0, 60.0, 16);
        let p = CgParams {
            tolerance: 1e-5,
            ..CgParams::default()
        };
        let total = |w| {
            let f = hyperfield(&lat, &rhos, &p, w).unwrap();
            let its: usize = f.reports.iter().map(|r| r.iterations).sum();
            (f, its)
        };
        let (cold, cold_its) = total(WarmStart::Cold);
        let (scaled, scaled_its) = total(WarmStart::Scaled);
        let (prev, _) = total(WarmStart::Previous);
        for ((a, b), c) in cold.values.iter().zip(&scaled.values).zip(&prev.values) {
            assert!((a - b).abs() < 2e-4 && (a - c).abs() < 2e-4);
        }
        assert!(scaled_its < cold_its, "{scaled_its} vs {cold_its}");
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let lat = ball_lattice(14.0);
        assert!(lat.len() > 2 * CHUNK);
        let rhos = log_spaced(1.0, 30.0, 4);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| hyperfield(&lat, &rhos, &CgParams::default(), WarmStart::Scaled))
                .unwrap()
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn mesh_lattice_meets_its_target() {
        for (mesh, target) in [(icosphere(3), 3000), (torus(1.0, 0.35, 48, 24), 5000)] {
            let (lat, report) = interior_lattice(&mesh, target, 0.02).unwrap();
            let miss = (lat.len() as f64 / target as f64 - 1.0).abs();
            assert!(miss <= 0.02, "{} cells for {target}: {report:?}", lat.len());
            assert!(report.volume > 0.0);
            // Every cell's neighbours point back at it.
            let n = lat.len() as u32;
            for (c, nb) in lat.neighbours.iter().enumerate() {
                for (dir, &m) in nb.iter().enumerate() {
                    if m != n {
                        assert_eq!(lat.neighbours[m as usize][dir ^ 1], c as u32);
                    }
                }
            }
            // The margin leaves every grid-border voxel exterior.
            assert!(lat.exterior_counts().iter().all(|&e| e <= 6));
        }
    }

    #[test]
    fn large_blocks_classify_as_the_default_fill() {
        let mesh = torus(1.0, 0.35, 48, 24);
        let tree = crate::WindingNumberTree::new(&mesh).unwrap();
        let (lo, hi) = mesh.bounding_box().unwrap();
        let mut a = VoxelGrid::covering(lo, hi, 0.04, 1).unwrap();
        let mut b = a.clone();
        tree.fill_grid(&mut a);
        tree.fill_grid_in_blocks(&mut b, LATTICE_BLOCK);
        let inside = |g: &VoxelGrid| g.values.iter().map(|&w| is_inside(w)).collect::<Vec<_>>();
        assert_eq!(inside(&a), inside(&b));
        assert!(inside(&a).iter().any(|&x| x));
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(matches!(
            interior_lattice(&TriMesh::default(), 100, 0.02),
            Err(VolumeError::NoFaces)
        ));
        let sheet = nonrigid_mesh::primitives::grid(3, 3, 1.0, 1.0);
        assert!(matches!(
            interior_lattice(&sheet, 100, 0.02),
            Err(VolumeError::NoVolume(_))
        ));
        assert!(interior_lattice(&icosphere(1), 0, 0.02).is_err());
        assert!(interior_lattice(&icosphere(1), 10, f64::NAN).is_err());
        let lat = ball_lattice(3.0);
        assert!(matches!(
            hyperfield(&lat, &[1.0, -2.0], &CgParams::default(), WarmStart::Cold),
            Err(VolumeError::InvalidRadius(_))
        ));
        assert!(hyperfield(&lat, &[], &CgParams::default(), WarmStart::Cold).is_err());
        let op = ScreenedPoisson::new(&lat);
        let mut short = vec![0.0f32; 3];
        assert!(op.solve_u(1.0, &mut short, &CgParams::default()).is_err());
        let g = VoxelGrid::new([0.0; 3], 1.0, [2, 2, 2]).unwrap();
        assert!(matches!(
            InteriorLattice::from_mask(&g, &[false; 8]),
            Err(VolumeError::NoInterior { .. })
        ));
        assert!(InteriorLattice::from_mask(&g, &[true; 3]).is_err());
    }
}
