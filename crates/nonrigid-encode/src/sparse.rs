//! Sparse coding with an elastic-net penalty in SPAMS conventions (Mairal, Bach, Ponce & Sapiro
//! 2010, "Online learning for matrix factorization and sparse coding", JMLR 11, eq. 2 and Alg. 1-2),
//! as SPH-SparseCoding uses it (card 4, step 6):
//!
//! `min_a 1/2 ||y - D a||^2 + lambda1 ||a||_1 + lambda2/2 ||a||^2`, atoms (columns of D) in the
//! unit ball (`||d_j|| <= 1`, Mairal's constraint; the projection makes them unit-norm in practice).
//!
//! Codes (`lambda2 > 0`): semismooth Newton on the dual, whose variable is the residual
//! `r = y - D a` in the signal's own dimension `m`: `max_r y^T r - 1/2 |r|^2 - 1/(2 lambda2)
//! sum_j S(d_j^T r)^2` with `S` the soft threshold at `lambda1`, and `a_j = S(d_j^T r) / lambda2`.
//! The dual is concave and piecewise quadratic; each Newton step solves one `m x m` system
//! `(I + D_A D_A^T / lambda2) dr = grad` over the atoms `A` above the threshold, with an Armijo
//! line search, and ends exactly once `A` settles (a few steps). [`Dictionary::encode`] solves
//! the rows in chains of 64 along a boustrophedon over their first two principal coordinates,
//! each solve starting from its predecessor's optimal residual shifted by the change of signal,
//! and keeps `D_A D_A^T` from one step and one row to the next, adding and removing only the
//! atoms that enter or leave `A` (on SPH's curves: 7 instead of 11 Newton steps per row and a
//! third of the Hessian work; `docs/benchmarks.md`). The chains are fixed, so the codes do not
//! depend on the thread count. Cyclic coordinate descent on
//! the Gram matrix `G = D^T D` (Friedman, Hastie & Tibshirani 2010, "covariance updates") needs
//! hundreds of sweeps on a large, coherent dictionary (1024 atoms of smooth curves in 32
//! dimensions: `examples/bench_sparse.rs`); it stays for `lambda2 = 0`, for warm starts and as
//! the fallback should Newton not converge. Hand-written: no maintained Rust crate offers an
//! elastic-net solver over a fixed dictionary. Dictionary: Mairal's online algorithm with mini-batches, block
//! coordinate descent on the atoms (Alg. 2) and re-seeding of unused atoms from random samples.

use crate::error::{EncodeError, Result};
use crate::features::{check_fit_input, Features};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the elastic-net coding problem and its solver.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SparseParams {
    /// L1 weight `lambda1`.
    pub lambda1: f64,
    /// L2 weight `lambda2` (SPAMS writes `lambda2/2 ||a||^2`).
    pub lambda2: f64,
    /// Constrain codes to be non-negative.
    pub positive: bool,
    /// Maximum coordinate-descent sweeps.
    pub max_sweeps: usize,
    /// Stop when no coordinate moves by more than this in a sweep.
    pub tol: f64,
}

impl Default for SparseParams {
    fn default() -> Self {
        Self {
            lambda1: 0.15,
            lambda2: 0.01,
            positive: false,
            max_sweeps: 1000,
            tol: 1e-10,
        }
    }
}

/// A dictionary of `atoms` (one atom per row, so `D^T` row-major).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dictionary {
    /// Atoms, `p x dim`.
    pub atoms: Features,
}

/// Parameters of [`Dictionary::learn`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DictParams {
    /// Number of atoms.
    pub atoms: usize,
    /// Mini-batches drawn.
    pub iterations: usize,
    /// Samples per mini-batch.
    pub batch_size: usize,
    /// Coding problem used during learning.
    pub coding: SparseParams,
    /// Seed of the sampling.
    pub seed: u64,
}

impl Default for DictParams {
    fn default() -> Self {
        Self {
            atoms: 256,
            iterations: 200,
            batch_size: 256,
            coding: SparseParams::default(),
            seed: 0,
        }
    }
}

#[inline(always)]
fn soft_threshold(z: f64, l: f64, positive: bool) -> f64 {
    if z > l {
        z - l
    } else if z < -l && !positive {
        z + l
    } else {
        0.0
    }
}

impl Dictionary {
    /// Wrap atoms given as rows, rescaling each into the unit ball; fails on a zero atom.
    pub fn new(mut atoms: Features) -> Result<Self> {
        atoms.check_finite("dictionary atoms")?;
        for j in 0..atoms.rows() {
            let n = atoms
                .row(j)
                .iter()
                .map(|&v| (v as f64).powi(2))
                .sum::<f64>()
                .sqrt();
            if n == 0.0 {
                return Err(crate::error::invalid("atoms", format!("atom {j} is zero")));
            }
            if n > 1.0 {
                atoms
                    .row_mut(j)
                    .iter_mut()
                    .for_each(|v| *v = (*v as f64 / n) as f32);
            }
        }
        Ok(Self { atoms })
    }

    /// Number of atoms.
    pub fn len(&self) -> usize {
        self.atoms.rows()
    }

    /// True when there are no atoms.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Gram matrix `D^T D`, row-major `p x p`, f64.
    pub fn gram(&self) -> Vec<f64> {
        let p = self.len();
        let mut g = vec![0.0; p * p];
        for i in 0..p {
            for j in i..p {
                let v: f64 = self
                    .atoms
                    .row(i)
                    .iter()
                    .zip(self.atoms.row(j))
                    .map(|(&a, &b)| a as f64 * b as f64)
                    .sum();
                g[i * p + j] = v;
                g[j * p + i] = v;
            }
        }
        g
    }

    /// `D^T y` in f64.
    fn correlations(&self, y: &[f32]) -> Vec<f64> {
        self.atoms
            .iter_rows()
            .map(|a| a.iter().zip(y).map(|(&u, &v)| u as f64 * v as f64).sum())
            .collect()
    }

    /// Elastic-net codes of every row of `x` (`n x p`), rows in parallel.
    pub fn encode(&self, x: &Features, p: &SparseParams) -> Result<Features> {
        x.check_dim("sparse-coding input", self.atoms.dim)?;
        x.check_finite("sparse-coding input")?;
        check_sparse_params(p)?;
        let k = self.len();
        let gram = std::sync::OnceLock::new();
        let atoms: Vec<f64> = self.atoms.data.iter().map(|&v| v as f64).collect();
        let columns = transpose(&atoms, self.atoms.dim);
        let order = similarity_order(x);
        let chains: Vec<Vec<(usize, Vec<f64>)>> = order
            .par_chunks(WARM_CHAIN)
            .map(|chain| {
                let mut solver =
                    (p.lambda2 > 0.0).then(|| DualSolver::new(&atoms, &columns, self.atoms.dim, p));
                let mut previous: Option<(Vec<f64>, Vec<f64>)> = None;
                chain
                    .iter()
                    .map(|&i| {
                        let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
                        let start = previous.as_ref().map(|(py, pr)| {
                            y.iter()
                                .zip(py)
                                .zip(pr)
                                .map(|((a, b), c)| a - b + c)
                                .collect()
                        });
                        // A warm start that Newton cannot finish from is retried cold.
                        let warm = start.is_some();
                        let solved = solver.as_mut().and_then(|s| {
                            s.solve(&y, start)
                                .or_else(|| if warm { s.solve(&y, None) } else { None })
                        });
                        let a = match solved {
                            Some((a, r)) => {
                                previous = Some((y, r));
                                a
                            }
                            None => {
                                previous = None;
                                let g = gram.get_or_init(|| self.gram());
                                solve(g, &self.correlations(x.row(i)), p, None)
                            }
                        };
                        (i, a)
                    })
                    .collect()
            })
            .collect();
        let mut out = Features::zeros(x.rows(), k);
        for (i, a) in chains.into_iter().flatten() {
            out.row_mut(i)
                .iter_mut()
                .zip(a)
                .for_each(|(o, v)| *o = v as f32);
        }
        Ok(out)
    }

    /// Learn a dictionary from the rows of `x` by Mairal et al.'s online algorithm.
    pub fn learn(x: &Features, p: &DictParams) -> Result<Self> {
        if p.atoms == 0 || p.batch_size == 0 {
            return Err(crate::error::invalid(
                "atoms, batch_size",
                "must be positive",
            ));
        }
        check_sparse_params(&p.coding)?;
        check_fit_input(x, "dictionary training data", p.atoms)?;
        let (n, m, k) = (x.rows(), x.dim, p.atoms);
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        // Initial atoms: distinct random non-zero samples, normalised.
        let mut init = Features::zeros(k, m);
        let order = rand::seq::index::sample(&mut rng, n, n.min(k.max(4 * k))).into_vec();
        let mut filled = 0;
        for &i in &order {
            if filled == k {
                break;
            }
            if set_unit(init.row_mut(filled), x.row(i)) {
                filled += 1;
            }
        }
        if filled < k {
            return Err(EncodeError::TooFewRows {
                what: "dictionary training data (non-zero rows)",
                needed: k,
                got: filled,
            });
        }
        let mut dict = Dictionary { atoms: init };
        let mut a_mat = vec![0.0f64; k * k];
        let mut b_mat = vec![0.0f64; k * m];
        let mut d64: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        for t in 0..p.iterations {
            let idx: Vec<usize> = (0..p.batch_size).map(|_| rng.random_range(0..n)).collect();
            let batch = x.select(&idx);
            let codes = dict.encode(&batch, &p.coding)?;
            // Mairal sec. 3.4.3: down-weight the past so early, poor codes are forgotten.
            let beta = if t == 0 {
                0.0
            } else {
                (1.0 - 1.0 / (t as f64 + 1.0)).powi(1)
            };
            a_mat.iter_mut().for_each(|v| *v *= beta);
            b_mat.iter_mut().for_each(|v| *v *= beta);
            let w = 1.0 / p.batch_size as f64;
            for (y, a) in batch.iter_rows().zip(codes.iter_rows()) {
                let nz: Vec<(usize, f64)> = a
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v != 0.0)
                    .map(|(j, &v)| (j, v as f64))
                    .collect();
                for &(i, ai) in &nz {
                    for &(j, aj) in &nz {
                        a_mat[i * k + j] += w * ai * aj;
                    }
                    for (b, &yv) in b_mat[i * m..(i + 1) * m].iter_mut().zip(y) {
                        *b += w * ai * yv as f64;
                    }
                }
            }
            // Alg. 2: one pass of block coordinate descent over the atoms.
            for j in 0..k {
                let ajj = a_mat[j * k + j];
                if ajj < 1e-12 {
                    // Unused atom: re-seed from a random sample.
                    let i = rng.random_range(0..n);
                    let mut tmp = vec![0.0f32; m];
                    if set_unit(&mut tmp, x.row(i)) {
                        d64[j * m..(j + 1) * m]
                            .iter_mut()
                            .zip(&tmp)
                            .for_each(|(d, &v)| *d = v as f64);
                    }
                    continue;
                }
                let mut u: Vec<f64> = (0..m)
                    .map(|r| {
                        let da: f64 = (0..k).map(|l| d64[l * m + r] * a_mat[l * k + j]).sum();
                        (b_mat[j * m + r] - da) / ajj + d64[j * m + r]
                    })
                    .collect();
                let nu = u.iter().map(|v| v * v).sum::<f64>().sqrt();
                if nu > 1.0 {
                    u.iter_mut().for_each(|v| *v /= nu);
                }
                d64[j * m..(j + 1) * m].copy_from_slice(&u);
            }
            for (o, &v) in dict.atoms.data.iter_mut().zip(&d64) {
                *o = v as f32;
            }
        }
        Ok(dict)
    }
}

fn set_unit(dst: &mut [f32], src: &[f32]) -> bool {
    let n = src.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
    if n == 0.0 {
        return false;
    }
    dst.iter_mut()
        .zip(src)
        .for_each(|(d, &s)| *d = (s as f64 / n) as f32);
    true
}

fn check_sparse_params(p: &SparseParams) -> Result<()> {
    if p.lambda1.is_nan() || p.lambda2.is_nan() || p.lambda1 < 0.0 || p.lambda2 < 0.0 {
        return Err(crate::error::invalid("lambda1, lambda2", "must be >= 0"));
    }
    if p.lambda2 == 0.0 && p.lambda1 == 0.0 {
        return Err(crate::error::invalid(
            "lambda1, lambda2",
            "need one positive (else ill-posed)",
        ));
    }
    Ok(())
}

/// Coordinate descent for `min 1/2 a^T G a - c^T a + lambda1 |a|_1 + lambda2/2 |a|^2`
/// (the coding problem with `G = D^T D`, `c = D^T y`), optionally warm-started.
pub fn solve(g: &[f64], c: &[f64], p: &SparseParams, warm: Option<&[f64]>) -> Vec<f64> {
    let k = c.len();
    let mut a = warm.map(|w| w.to_vec()).unwrap_or_else(|| vec![0.0; k]);
    // grad = c - G a, kept up to date ("covariance updates").
    let mut grad = c.to_vec();
    for j in 0..k {
        if a[j] != 0.0 {
            for (gr, &gv) in grad.iter_mut().zip(&g[j * k..(j + 1) * k]) {
                *gr -= gv * a[j];
            }
        }
    }
    for _ in 0..p.max_sweeps {
        let mut moved = 0.0f64;
        for j in 0..k {
            let gjj = g[j * k + j];
            let denom = gjj + p.lambda2;
            if denom <= 0.0 {
                continue;
            }
            let z = grad[j] + gjj * a[j];
            let new = soft_threshold(z, p.lambda1, p.positive) / denom;
            let delta = new - a[j];
            if delta != 0.0 {
                for (gr, &gv) in grad.iter_mut().zip(&g[j * k..(j + 1) * k]) {
                    *gr -= gv * delta;
                }
                a[j] = new;
                moved = moved.max(delta.abs());
            }
        }
        if moved <= p.tol {
            break;
        }
    }
    a
}

/// The elastic-net code of `y` (length `m`) against the atoms (`k x m`, row-major) by
/// semismooth Newton on the dual (module doc), from the zero code; `None` when `lambda2 = 0`
/// (no dual of this form) or Newton has not converged in 100 steps, for the caller to fall back
/// on [`solve`]. [`Dictionary::encode`] chains warm-started solves instead.
pub fn solve_dual(atoms: &[f64], y: &[f64], p: &SparseParams) -> Option<Vec<f64>> {
    let m = y.len();
    if p.lambda2 <= 0.0 || m == 0 || !atoms.len().is_multiple_of(m) {
        return None;
    }
    let columns = transpose(atoms, m);
    DualSolver::new(atoms, &columns, m, p)
        .solve(y, None)
        .map(|(a, _)| a)
}

/// `atoms` (`k x m`, row-major) as `m x k`, so correlations are `m` vectorisable axpys.
fn transpose(atoms: &[f64], m: usize) -> Vec<f64> {
    let k = atoms.len() / m;
    let mut columns = vec![0.0; atoms.len()];
    for (j, d) in atoms.chunks_exact(m).enumerate() {
        for (u, &v) in d.iter().enumerate() {
            columns[u * k + j] = v;
        }
    }
    columns
}

/// The dual Newton solver and the state it keeps between the signals of one chain: the sum
/// `D_A D_A^T / lambda2` over the last active set `A`, updated by the atoms that enter or leave
/// `A` instead of rebuilt (a warm start changes few of them), and rebuilt after `4 k` updates
/// to bound rounding drift. Only the Newton direction uses it; convergence is judged on the
/// exact gradient.
struct DualSolver<'a> {
    atoms: &'a [f64],
    columns: &'a [f64],
    m: usize,
    k: usize,
    p: SparseParams,
    active: Vec<bool>,
    sum: Vec<f64>,
    updates: usize,
}

impl<'a> DualSolver<'a> {
    fn new(atoms: &'a [f64], columns: &'a [f64], m: usize, p: &SparseParams) -> Self {
        let k = atoms.len() / m;
        DualSolver {
            atoms,
            columns,
            m,
            k,
            p: *p,
            active: vec![false; k],
            sum: vec![0.0; m * m],
            updates: 0,
        }
    }

    #[inline(always)]
    fn threshold(&self, z: f64) -> f64 {
        soft_threshold(z, self.p.lambda1, self.p.positive)
    }

    /// `z = D^T r`.
    #[inline(always)]
    fn correlate(&self, r: &[f64], z: &mut [f64]) {
        z.iter_mut().for_each(|v| *v = 0.0);
        for (&ru, col) in r.iter().zip(self.columns.chunks_exact(self.k)) {
            z.iter_mut().zip(col).for_each(|(v, &c)| *v += ru * c);
        }
    }

    /// Adds `sign d_j d_j^T / lambda2` to the lower triangle of the sum.
    #[inline(always)]
    fn update(&mut self, j: usize, sign: f64) {
        let m = self.m;
        let d = &self.atoms[j * m..(j + 1) * m];
        for (u, &du) in d.iter().enumerate() {
            let w = sign * du / self.p.lambda2;
            for (hv, &dv) in self.sum[u * m..u * m + u + 1].iter_mut().zip(d) {
                *hv += w * dv;
            }
        }
    }

    /// Brings the sum to the active set of correlations `z`.
    #[inline(always)]
    fn track_active(&mut self, z: &[f64]) {
        if self.updates > 4 * self.k {
            self.sum.iter_mut().for_each(|v| *v = 0.0);
            self.active.iter_mut().for_each(|a| *a = false);
            self.updates = 0;
        }
        for (j, &zj) in z.iter().enumerate() {
            let on = self.threshold(zj) != 0.0;
            if on != self.active[j] {
                self.update(j, if on { 1.0 } else { -1.0 });
                self.active[j] = on;
                self.updates += 1;
            }
        }
    }

    #[inline(always)]
    fn dual(&self, y: &[f64], r: &[f64], z: &[f64]) -> f64 {
        let lin: f64 = y.iter().zip(r).map(|(a, b)| a * b - 0.5 * b * b).sum();
        lin - z.iter().map(|&v| self.threshold(v).powi(2)).sum::<f64>() / (2.0 * self.p.lambda2)
    }

    /// The code of `y` and its residual, from `start` (`y` when `None`). On x86-64 with AVX2
    /// the same code is compiled for 256-bit vectors (the loops are lane-independent and Rust
    /// never fuses a multiply and an add, so the results are bit-identical).
    fn solve(&mut self, y: &[f64], start: Option<Vec<f64>>) -> Option<(Vec<f64>, Vec<f64>)> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was detected on this CPU just above.
            return unsafe { self.solve_avx2(y, start) };
        }
        self.solve_inline(y, start)
    }

    /// [`DualSolver::solve`] compiled for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn solve_avx2(
        &mut self,
        y: &[f64],
        start: Option<Vec<f64>>,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        self.solve_inline(y, start)
    }

    #[inline(always)]
    fn solve_inline(&mut self, y: &[f64], start: Option<Vec<f64>>) -> Option<(Vec<f64>, Vec<f64>)> {
        let (m, k, lambda2) = (self.m, self.k, self.p.lambda2);
        let scale = y.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        let mut r = match start {
            Some(r) if r.len() == m && r.iter().all(|v| v.is_finite()) => r,
            _ => y.to_vec(),
        };
        let mut z = vec![0.0; k];
        self.correlate(&r, &mut z);
        let mut value = self.dual(y, &r, &z);
        let mut h = vec![0.0f64; m * m];
        let (mut trial_r, mut trial_z) = (vec![0.0; m], vec![0.0; k]);
        for _ in 0..100 {
            // Gradient y - r - D a(r) and Hessian I + D_A D_A^T / lambda2.
            let mut grad: Vec<f64> = y.iter().zip(&r).map(|(a, b)| a - b).collect();
            for (zj, d) in z.iter().zip(self.atoms.chunks_exact(m)) {
                let s = self.threshold(*zj);
                if s != 0.0 {
                    let aj = s / lambda2;
                    grad.iter_mut().zip(d).for_each(|(g, dv)| *g -= aj * dv);
                }
            }
            if grad.iter().all(|g| g.abs() <= 1e-13 * scale) {
                let code = z.iter().map(|&v| self.threshold(v) / lambda2).collect();
                return Some((code, r));
            }
            self.track_active(&z);
            h.copy_from_slice(&self.sum);
            for u in 0..m {
                h[u * m + u] += 1.0;
            }
            let step = cholesky_solve(&mut h, &grad, m)?;
            let slope: f64 = step.iter().zip(&grad).map(|(a, b)| a * b).sum();
            let mut t = 1.0f64;
            loop {
                trial_r
                    .iter_mut()
                    .zip(&r)
                    .zip(&step)
                    .for_each(|((o, a), b)| *o = a + t * b);
                self.correlate(&trial_r, &mut trial_z);
                let v = self.dual(y, &trial_r, &trial_z);
                if v >= value + 1e-4 * t * slope || t < 1e-10 {
                    value = v;
                    break;
                }
                t *= 0.5;
            }
            std::mem::swap(&mut r, &mut trial_r);
            std::mem::swap(&mut z, &mut trial_z);
        }
        None
    }
}

/// Rows per warm-started chain in [`Dictionary::encode`]: fixed, so the codes do not depend on
/// the number of threads.
const WARM_CHAIN: usize = 64;

/// The rows of `x` in an order where consecutive rows are alike, so that each solve can start
/// from its predecessor's residual: sorted by the first principal coordinate ([`crate::pca::Pca`]) into about
/// `sqrt(n)` bands of equal count, each band by the second coordinate, alternating direction
/// (a boustrophedon over the principal plane). Ties broken by the row index.
fn similarity_order(x: &Features) -> Vec<usize> {
    let (n, m) = (x.rows(), x.dim);
    let mut order: Vec<usize> = (0..n).collect();
    if n < 3 || m < 2 {
        return order;
    }
    let Ok(pca) = crate::pca::Pca::fit(x, 2, false) else {
        return order;
    };
    let (first, second): (Vec<f32>, Vec<f32>) = (0..n)
        .map(|i| {
            let s = pca.transform_row(x.row(i));
            (s[0], s[1])
        })
        .unzip();
    order.sort_by(|&a, &b| first[a].total_cmp(&first[b]).then(a.cmp(&b)));
    let band = (n as f64).sqrt().ceil() as usize;
    for (b, rows) in order.chunks_mut(band).enumerate() {
        rows.sort_by(|&a, &c| {
            let o = second[a].total_cmp(&second[c]).then(a.cmp(&c));
            if b % 2 == 0 {
                o
            } else {
                o.reverse()
            }
        });
    }
    order
}

/// Solves `H x = b` for a symmetric positive definite `m x m` matrix whose lower triangle is in
/// `h` (row-major; overwritten by its Cholesky factor); `None` when a pivot is not positive.
#[inline(always)]
fn cholesky_solve(h: &mut [f64], b: &[f64], m: usize) -> Option<Vec<f64>> {
    for r in 0..m {
        for q in 0..=r {
            let dot: f64 = (0..q).map(|t| h[r * m + t] * h[q * m + t]).sum();
            let v = h[r * m + q] - dot;
            if r == q {
                if v <= 0.0 || !v.is_finite() {
                    return None;
                }
                h[r * m + r] = v.sqrt();
            } else {
                h[r * m + q] = v / h[q * m + q];
            }
        }
    }
    let mut x = b.to_vec();
    for r in 0..m {
        let dot: f64 = (0..r).map(|t| h[r * m + t] * x[t]).sum();
        x[r] = (x[r] - dot) / h[r * m + r];
    }
    for r in (0..m).rev() {
        let dot: f64 = (r + 1..m).map(|t| h[t * m + r] * x[t]).sum();
        x[r] = (x[r] - dot) / h[r * m + r];
    }
    Some(x)
}

/// The largest violation of the elastic-net optimality (KKT) conditions by code `a` of `y`
/// against the atoms (`k x m`, row-major): with `r_j = d_j^T (y - D a) - lambda2 a_j`,
/// `|r_j - lambda1 sign(a_j)|` on the support and how far `|r_j|` (`r_j` when codes are
/// non-negative) exceeds `lambda1` off it. Zero exactly at the minimiser.
pub fn kkt_violation(atoms: &[f64], y: &[f64], a: &[f64], p: &SparseParams) -> f64 {
    let m = y.len();
    let mut res = y.to_vec();
    for (d, &aj) in atoms.chunks_exact(m).zip(a) {
        res.iter_mut().zip(d).for_each(|(r, dv)| *r -= aj * dv);
    }
    atoms
        .chunks_exact(m)
        .zip(a)
        .map(|(d, &aj)| {
            let r: f64 = d.iter().zip(&res).map(|(u, v)| u * v).sum::<f64>() - p.lambda2 * aj;
            if aj > 0.0 {
                (r - p.lambda1).abs()
            } else if aj < 0.0 {
                (r + p.lambda1).abs()
            } else if p.positive {
                (r - p.lambda1).max(0.0)
            } else {
                (r.abs() - p.lambda1).max(0.0)
            }
        })
        .fold(0.0, f64::max)
}

/// Mean of the code rows (the sum-pooling of card 4, divided by the count).
pub fn pool_mean(codes: &Features) -> Vec<f32> {
    let mut acc = vec![0.0f64; codes.dim];
    for r in codes.iter_rows() {
        acc.iter_mut().zip(r).for_each(|(a, &v)| *a += v as f64);
    }
    let n = codes.rows().max(1) as f64;
    acc.into_iter().map(|v| (v / n) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random(n: usize, d: usize, seed: u64) -> Features {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Features::new(
            (0..n * d)
                .map(|_| rng.random::<f32>() * 2.0 - 1.0)
                .collect(),
            d,
        )
        .unwrap()
    }

    /// Elastic-net KKT: r_j = d_j^T (y - D a) - lambda2 a_j equals lambda1 sign(a_j) on the
    /// support and lies in [-lambda1, lambda1] off it.
    fn check_kkt(dict: &Dictionary, y: &[f32], a: &[f32], p: &SparseParams, tol: f64) {
        let mut res: Vec<f64> = y.iter().map(|&v| v as f64).collect();
        for (j, &aj) in a.iter().enumerate() {
            for (r, &dv) in res.iter_mut().zip(dict.atoms.row(j)) {
                *r -= aj as f64 * dv as f64;
            }
        }
        for (j, &aj) in a.iter().enumerate() {
            let r: f64 = dict
                .atoms
                .row(j)
                .iter()
                .zip(&res)
                .map(|(&d, &e)| d as f64 * e)
                .sum::<f64>()
                - p.lambda2 * aj as f64;
            if aj > 0.0 {
                assert!((r - p.lambda1).abs() < tol, "atom {j}: {r}");
            } else if aj < 0.0 {
                assert!((r + p.lambda1).abs() < tol, "atom {j}: {r}");
            } else if p.positive {
                assert!(r <= p.lambda1 + tol, "atom {j}: {r}");
            } else {
                assert!(r.abs() <= p.lambda1 + tol, "atom {j}: {r}");
            }
        }
    }

    #[test]
    fn codes_satisfy_kkt() {
        let dict = Dictionary::new(random(30, 10, 1)).unwrap();
        // Normalise so that atoms are exactly unit (SPAMS convention).
        let mut atoms = dict.atoms.clone();
        for j in 0..atoms.rows() {
            let r = atoms.row(j).to_vec();
            set_unit(atoms.row_mut(j), &r);
        }
        let dict = Dictionary { atoms };
        let x = random(20, 10, 2);
        for positive in [false, true] {
            let p = SparseParams {
                positive,
                ..Default::default()
            };
            let codes = dict.encode(&x, &p).unwrap();
            let mut nnz = 0;
            for i in 0..x.rows() {
                check_kkt(&dict, x.row(i), codes.row(i), &p, 1e-5);
                nnz += codes.row(i).iter().filter(|v| **v != 0.0).count();
                if positive {
                    assert!(codes.row(i).iter().all(|v| *v >= 0.0));
                }
            }
            // Sparse but not trivially zero.
            assert!(nnz > 0 && nnz < 20 * 30 / 2, "{nnz}");
        }
    }

    /// Plain cyclic coordinate descent, run far past [`SparseParams::max_sweeps`].
    fn solve_cyclic(g: &[f64], c: &[f64], p: &SparseParams) -> Vec<f64> {
        solve(
            g,
            c,
            &SparseParams {
                max_sweeps: 200_000,
                tol: 1e-15,
                ..*p
            },
            None,
        )
    }

    fn unit_rows(mut f: Features) -> Dictionary {
        for j in 0..f.rows() {
            let r = f.row(j).to_vec();
            set_unit(f.row_mut(j), &r);
        }
        Dictionary { atoms: f }
    }

    /// Smooth positive curves (sigmoids of random centre and slope) at 32 points: a large
    /// dictionary of them is as coherent as SPH's rho-curve atoms.
    fn smooth_curves(n: usize, seed: u64) -> Features {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut data = Vec::with_capacity(n * 32);
        for _ in 0..n {
            let (c, s) = (rng.random::<f64>(), 2.0 + 20.0 * rng.random::<f64>());
            data.extend((0..32).map(|t| {
                let x = t as f64 / 31.0;
                (1.0 / (1.0 + (-(x - c) * s).exp())) as f32
            }));
        }
        Features::new(data, 32).unwrap()
    }

    #[test]
    fn chained_warm_starts_give_each_row_its_cold_code_whatever_the_thread_count() {
        // 300 rows: five chains, the rows reordered; a coherent dictionary, many active atoms.
        let dict = Dictionary::new(smooth_curves(256, 5)).unwrap();
        let atoms: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let x = smooth_curves(300, 6);
        let p = SparseParams::default();
        let pool = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
        };
        let one = pool(1).install(|| dict.encode(&x, &p).unwrap());
        let three = pool(3).install(|| dict.encode(&x, &p).unwrap());
        assert_eq!(one.data, three.data, "codes depend on the thread count");
        let mut active = 0;
        for i in 0..x.rows() {
            let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
            let cold = solve_dual(&atoms, &y, &p).expect("converges");
            for (j, (&a, &b)) in one.row(i).iter().zip(&cold).enumerate() {
                assert!(
                    (a as f64 - b).abs() < 1e-5 * (1.0 + b.abs()),
                    "row {i} atom {j}: {a} vs {b}"
                );
            }
            active += cold.iter().filter(|v| **v != 0.0).count();
        }
        assert!(
            active > 300 * 5,
            "too few active atoms to test the Hessian updates: {active}"
        );
    }

    #[test]
    fn the_avx2_build_of_the_solver_is_bit_identical_to_the_portable_one() {
        let dict = Dictionary::new(smooth_curves(128, 7)).unwrap();
        let atoms: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let columns = transpose(&atoms, 32);
        let p = SparseParams::default();
        let x = smooth_curves(20, 8);
        let mut fast = DualSolver::new(&atoms, &columns, 32, &p);
        let mut plain = DualSolver::new(&atoms, &columns, 32, &p);
        for i in 0..x.rows() {
            let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
            let a = fast.solve(&y, None).expect("converges");
            let b = plain.solve_inline(&y, None).expect("converges");
            assert_eq!(a, b, "row {i}");
        }
    }

    #[test]
    fn similarity_order_is_a_permutation_that_keeps_neighbours_close() {
        let x = smooth_curves(400, 9);
        let order = similarity_order(&x);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..400).collect::<Vec<_>>());
        let step = |a: usize, b: usize| -> f64 {
            x.row(a)
                .iter()
                .zip(x.row(b))
                .map(|(u, v)| ((u - v) as f64).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let chained: f64 = order.windows(2).map(|w| step(w[0], w[1])).sum();
        let given: f64 = (1..400).map(|i| step(i - 1, i)).sum();
        assert!(
            chained < 0.3 * given,
            "ordered path {chained} vs given order {given}"
        );
    }

    #[test]
    fn dual_newton_equals_converged_coordinate_descent() {
        let dict = unit_rows(random(30, 10, 1));
        let g = dict.gram();
        let atoms: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let x = random(20, 10, 2);
        for positive in [false, true] {
            let p = SparseParams {
                positive,
                ..Default::default()
            };
            let mut nnz = 0;
            for i in 0..x.rows() {
                let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
                let newton = solve_dual(&atoms, &y, &p).expect("converges");
                let cd = solve_cyclic(&g, &dict.correlations(x.row(i)), &p);
                for (a, b) in newton.iter().zip(&cd) {
                    assert!((a - b).abs() < 1e-9, "row {i}: {a} vs {b}");
                }
                nnz += newton.iter().filter(|v| **v != 0.0).count();
            }
            assert!(nnz > 0, "all codes zero");
        }
    }

    #[test]
    fn dual_newton_meets_kkt_on_a_large_coherent_dictionary() {
        // Here cyclic descent stops at its sweep cap with KKT violations of about 5e-3
        // (`examples/bench_sparse.rs`).
        let dict = unit_rows(smooth_curves(1024, 11));
        let atoms: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let x = smooth_curves(8, 12);
        for positive in [false, true] {
            let p = SparseParams {
                positive,
                ..Default::default()
            };
            for i in 0..x.rows() {
                let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
                let a = solve_dual(&atoms, &y, &p).expect("converges");
                assert!(a.iter().filter(|v| **v != 0.0).count() > 3);
                let v = kkt_violation(&atoms, &y, &a, &p);
                assert!(
                    v < 1e-10,
                    "row {i}, positive {positive}: KKT violated by {v}"
                );
            }
        }
    }

    #[test]
    fn a_signal_below_every_threshold_codes_to_zero_and_lambda2_zero_has_no_dual() {
        let dict = unit_rows(random(16, 6, 3));
        let atoms: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let p = SparseParams::default();
        // |d_j^T y| <= |y| = 0.1 < lambda1 for unit atoms.
        let y = vec![0.1 / 6f64.sqrt(); 6];
        assert_eq!(solve_dual(&atoms, &y, &p), Some(vec![0.0; 16]));
        let lasso = SparseParams { lambda2: 0.0, ..p };
        assert_eq!(solve_dual(&atoms, &y, &lasso), None);
        // encode falls back on coordinate descent there and still meets KKT.
        let x = random(5, 6, 4);
        let codes = dict.encode(&x, &lasso).unwrap();
        for i in 0..x.rows() {
            check_kkt(&dict, x.row(i), codes.row(i), &lasso, 1e-5);
        }
    }

    #[test]
    fn orthonormal_dictionary_gives_soft_threshold() {
        let atoms = Features::from_rows(&[vec![1.0f32, 0.0], vec![0.0, 1.0]]).unwrap();
        let dict = Dictionary::new(atoms).unwrap();
        let x = Features::from_rows(&[vec![0.5f32, -0.1]]).unwrap();
        let p = SparseParams {
            lambda1: 0.2,
            lambda2: 0.5,
            ..Default::default()
        };
        let a = dict.encode(&x, &p).unwrap();
        // (0.5 - 0.2) / 1.5 = 0.2 and |-0.1| < 0.2 -> 0.
        assert!((a.row(0)[0] - 0.2).abs() < 1e-7 && a.row(0)[1] == 0.0);
    }

    #[test]
    fn learning_reduces_objective_and_keeps_atoms_in_ball() {
        let x = random(400, 8, 3);
        let p = DictParams {
            atoms: 12,
            iterations: 30,
            batch_size: 64,
            coding: SparseParams::default(),
            seed: 5,
        };
        let obj = |d: &Dictionary| -> f64 {
            let c = d.encode(&x, &p.coding).unwrap();
            let mut s = 0.0;
            for i in 0..x.rows() {
                let a = c.row(i);
                for t in 0..8 {
                    let rec: f64 = (0..12)
                        .map(|j| a[j] as f64 * d.atoms.row(j)[t] as f64)
                        .sum();
                    s += 0.5 * (x.row(i)[t] as f64 - rec).powi(2);
                }
                s += a
                    .iter()
                    .map(|v| {
                        p.coding.lambda1 * (*v as f64).abs()
                            + 0.5 * p.coding.lambda2 * (*v as f64).powi(2)
                    })
                    .sum::<f64>();
            }
            s
        };
        let d0 = Dictionary::learn(&x, &DictParams { iterations: 0, ..p }).unwrap();
        let d1 = Dictionary::learn(&x, &p).unwrap();
        assert!(obj(&d1) < obj(&d0));
        for a in d1.atoms.iter_rows() {
            let n: f64 = a.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
            assert!(n <= 1.0 + 1e-6);
        }
        let d2 = Dictionary::learn(&x, &p).unwrap();
        assert_eq!(d1, d2);
    }
}
