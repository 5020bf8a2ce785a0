//! Diagonal-covariance Gaussian mixture fitted by EM (Dempster, Laird & Rubin 1977), the
//! codebook of SV-LSF (card 1, step 5) and FVF (SHREC'15 eq. 15). linfa's GMM supports only full
//! covariances, so this is hand-written.
//!
//! * Initialisation: k-means ([`crate::kmeans`]); weights, means and variances of its clusters.
//! * Variance floor: `var_kj >= variance_floor * var_j(data)`. Clamping is the exact maximiser of
//!   the M-step objective under that constraint, so EM stays monotone.
//! * Posteriors by log-sum-exp. Fast path: the log-densities of all components are a single f32
//!   faer product `[x^2, x] * [-1/(2 var), mu/var]^T` on data centred by the training mean; every
//!   component within `LOG_MARGIN` (plus a rigorous f32 rounding bound,
//!   `|z|.|w| <= ||z|| ||w||` by Cauchy-Schwarz, so no second product) of the best is then
//!   re-scored exactly in f64. Components further below carry relative posterior `< e^-40` and are
//!   dropped, so posteriors are stored sparsely ([`Posteriors`]); in 64-D they are nearly hard.
//! * During EM the E-step is pruned instead: each point is scored exactly only against the
//!   components near its previous best one, with a rigorous bound (see
//!   `Gmm::posteriors_with_refs`) proving the rest more than `LOG_MARGIN` below the best; the kept
//!   posteriors equal those of the product path.
//!   Each pruned attempt first probes a fixed prefix of the rows: a failed full attempt costs
//!   several product passes, and on real LSF features the bounds rarely prune.
//! * 1-D data (the FVF layers) skips both: every component is scored exactly in f64, eight
//!   values at a time in the lanes of one register (`batch_rows_1d`, a branch-free `exp`), in
//!   a pass that also accumulates the M-step statistics, so EM stores no posteriors.
//! * Convergence on the mean per-point log-likelihood.
//!
//! Determinism: fixed row blocks, block-ordered reductions, seeded k-means.

use crate::error::{EncodeError, Result};
use crate::features::{check_fit_input, Features};
use crate::kmeans::{KMeans, KMeansParams};
use crate::linalg::{matmul_abt, weighted_sq_dist_f64, with_avx2, with_wide_simd, BLOCK, LANES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Components whose log-density is this far below the best one get posterior zero.
pub const LOG_MARGIN: f64 = 40.0;

/// Parameters of [`Gmm::fit`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GmmParams {
    /// Number of components.
    pub k: usize,
    /// Maximum EM iterations.
    pub max_iter: usize,
    /// Stop when the mean per-point log-likelihood improves by less than this.
    pub tol: f64,
    /// Variance floor, relative to each column's variance over the training data.
    pub variance_floor: f64,
    /// Lloyd iterations of the k-means initialisation.
    pub kmeans_iterations: usize,
    /// Seed of the k-means initialisation.
    pub seed: u64,
}

impl Default for GmmParams {
    fn default() -> Self {
        Self {
            k: 8,
            max_iter: 100,
            tol: 1e-6,
            variance_floor: 1e-3,
            kmeans_iterations: 10,
            seed: 0,
        }
    }
}

/// A fitted diagonal-covariance mixture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gmm {
    /// Dimension of the data.
    pub dim: usize,
    /// Mixing weights `w_k`, summing to 1.
    pub weights: Vec<f64>,
    /// Means, row-major `k x dim`.
    pub means: Vec<f64>,
    /// Diagonal variances `sigma_kj^2`, row-major `k x dim`.
    pub variances: Vec<f64>,
    /// Mean per-point log-likelihood of the training data before each M-step and after the last.
    pub log_likelihood: Vec<f64>,
    /// Training mean, the origin of the fast f32 pass (keeps its rounding bound small).
    pub centre: Vec<f64>,
}

/// Sparse per-point posteriors `gamma_ik` (CSR: point i owns `offsets[i]..offsets[i+1]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Posteriors {
    /// Row starts, `n + 1` entries.
    pub offsets: Vec<usize>,
    /// Component of each stored entry.
    pub components: Vec<u32>,
    /// Posterior of each stored entry; a row sums to 1.
    pub weights: Vec<f64>,
    /// `ln p(x_i)` per point.
    pub log_density: Vec<f64>,
}

impl Posteriors {
    /// The most probable stored component of each point (the lower index on ties).
    pub fn best_components(&self) -> Vec<u32> {
        (0..self.len())
            .map(|i| {
                let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
                let mut best = (0u32, f64::NEG_INFINITY);
                for (&c, &w) in self.components[lo..hi].iter().zip(&self.weights[lo..hi]) {
                    if w > best.1 || (w == best.1 && c < best.0) {
                        best = (c, w);
                    }
                }
                best.0
            })
            .collect()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Components and posteriors of point `i`.
    pub fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let r = self.offsets[i]..self.offsets[i + 1];
        (&self.components[r.clone()], &self.weights[r])
    }

    /// Dense row-major `n x k` posterior matrix.
    pub fn to_dense(&self, k: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.len() * k];
        for i in 0..self.len() {
            let (c, w) = self.row(i);
            for (&cj, &wj) in c.iter().zip(w) {
                out[i * k + cj as usize] = wj;
            }
        }
        out
    }

    /// Soft counts `sum_i gamma_ik` per component.
    pub fn soft_counts(&self, k: usize) -> Vec<f64> {
        let mut s = vec![0.0; k];
        for (&c, &w) in self.components.iter().zip(&self.weights) {
            s[c as usize] += w;
        }
        s
    }
}

/// Rows of the probe that decides whether a pruned E-step is worth a full pass.
const PROBE_ROWS: usize = 4 * BLOCK;

/// Lanes of the dense 1-D pass (f64; padded component count is a multiple of this).
const LANES_F64: usize = 8;

/// One row block's posteriors: per-row counts, components, weights, log-densities.
#[derive(Default)]
struct BlockPost {
    counts: Vec<usize>,
    comps: Vec<u32>,
    ws: Vec<f64>,
    ld: Vec<f64>,
}

impl BlockPost {
    /// Log-sum-exp of one row's candidates `(j, ln w_j N_j(x))`, sorted by component; keeps
    /// those within `LOG_MARGIN` of the best and returns the best (the lower index on ties).
    /// Shared by the pruned and the product E-steps so that both give the same posteriors.
    #[inline(always)]
    fn push_row(&mut self, cand: &[(u32, f64)]) -> u32 {
        let (mut bj, mut mx) = (0u32, f64::NEG_INFINITY);
        for &(j, lp) in cand {
            if lp > mx {
                bj = j;
                mx = lp;
            }
        }
        let mut sum = 0.0;
        let mut cnt = 0;
        // One exp per candidate: the kept posteriors reuse exp(lp - mx).
        let first = self.ws.len();
        for &(j, lp) in cand {
            let e = (lp - mx).exp();
            sum += e;
            if lp >= mx - LOG_MARGIN {
                self.comps.push(j);
                self.ws.push(e);
                cnt += 1;
            }
        }
        let inv = 1.0 / sum;
        self.ws[first..].iter_mut().for_each(|w| *w *= inv);
        self.counts.push(cnt);
        self.ld.push(mx + sum.ln());
        bj
    }
}

/// Concatenate row blocks (in row order) into one [`Posteriors`].
fn assemble(blocks: impl IntoIterator<Item = BlockPost>, n: usize) -> Posteriors {
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0);
    let (mut components, mut weights) = (Vec::new(), Vec::new());
    let mut log_density = Vec::with_capacity(n);
    for b in blocks {
        for cnt in b.counts {
            offsets.push(offsets.last().unwrap() + cnt);
        }
        components.extend(b.comps);
        weights.extend(b.ws);
        log_density.extend(b.ld);
    }
    Posteriors {
        offsets,
        components,
        weights,
        log_density,
    }
}

/// Per-component constants of the dense 1-D E-step, padded with dead components (`c0 = -inf`)
/// to a multiple of `LANES_F64` so that every loop runs on whole lanes.
pub(crate) struct Dense1 {
    /// Means (padding 0).
    pub(crate) mu: Vec<f64>,
    /// `1 / var` (padding 1).
    pub(crate) iv: Vec<f64>,
    /// `ln w - 1/2 ln(2 pi var)` (padding and dead components `-inf`).
    pub(crate) c0: Vec<f64>,
}

/// `e^t` for `t <= 0` (inputs below -700 are clamped), branch-free so that LLVM vectorises it:
/// Cody-Waite reduction `t = n ln2 + r`, `|r| <= ln2 / 2`, degree-13 Taylor polynomial (truncation
/// `< 5e-18` relative), and `2^n` assembled from its bits. Within 2 ulp of `f64::exp`.
#[inline(always)]
fn exp_nonpos(t: f64) -> f64 {
    // 1.5 * 2^52: adding it rounds to an integer.
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    // ln 2 split so that `n * LN2_HI` is exact for |n| < 2^11 (fdlibm's constants).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    let t = t.max(-700.0);
    let kf = t * std::f64::consts::LOG2_E + MAGIC;
    let nf = kf - MAGIC;
    let r = (t - nf * LN2_HI) - nf * LN2_LO;
    // Horner with 1/i! coefficients.
    let mut p = 1.0 / 6_227_020_800.0;
    for c in [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        p = p * r + c;
    }
    // The low bits of kf hold n (two's complement); the shift drops the rest.
    let scale = f64::from_bits(kf.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// Log-scores `c0 - (x - mu)^2 iv / 2` of one chunk of `N` components, with the running lane
/// maxima updated; the expression of the dense 1-D pass and of [`batch_rows_1d`] (and, in 1-D, of
/// `weighted_sq_dist_f64`), so that both give the same bits.
#[inline(always)]
fn score_chunk<const N: usize>(
    x: f64,
    mu: &[f64],
    iv: &[f64],
    c0: &[f64],
    lanes: &mut [f64; N],
) -> [f64; N] {
    // Fixed-size views so that LLVM emits whole-register loads (no per-lane bounds checks).
    let mv: &[f64; N] = mu.try_into().unwrap();
    let iv: &[f64; N] = iv.try_into().unwrap();
    let cv: &[f64; N] = c0.try_into().unwrap();
    let mut lp = [0.0f64; N];
    for l in 0..N {
        let q = x - mv[l];
        lp[l] = cv[l] - 0.5 * (q * q * iv[l]);
    }
    for l in 0..N {
        lanes[l] = if lp[l] > lanes[l] { lp[l] } else { lanes[l] };
    }
    lp
}

/// The dense E-step row (every component gets an `exp`; [`Gmm::posteriors`] and the reference
/// of [`batch_rows_1d`]): fill `e[j]` with `exp(lp_j - max)` for the components within
/// `LOG_MARGIN` of the best (0 for the rest) at the value `x`, and return `(sum_j e[j], max)`.
#[inline(always)]
pub(crate) fn dense_row_1d(dn: &Dense1, x: f64, e: &mut [f64]) -> (f64, f64) {
    let mut lanes = [f64::NEG_INFINITY; LANES_F64];
    for (c, ev) in e.chunks_exact_mut(LANES_F64).enumerate() {
        // Fixed-size views so that LLVM emits whole-register loads (no per-lane bounds checks).
        let r = c * LANES_F64..(c + 1) * LANES_F64;
        *<&mut [f64; LANES_F64]>::try_from(ev).unwrap() = score_chunk(
            x,
            &dn.mu[r.clone()],
            &dn.iv[r.clone()],
            &dn.c0[r],
            &mut lanes,
        );
    }
    let mx = lanes.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let thr = mx - LOG_MARGIN;
    let mut sums = [0.0f64; LANES_F64];
    for ev in e.chunks_exact_mut(LANES_F64) {
        for l in 0..LANES_F64 {
            let lp = ev[l];
            let v = exp_nonpos(lp - mx);
            let v = if lp >= thr { v } else { 0.0 };
            ev[l] = v;
            sums[l] += v;
        }
    }
    let sum =
        ((sums[0] + sums[4]) + (sums[1] + sums[5])) + ((sums[2] + sums[6]) + (sums[3] + sums[7]));
    (sum, mx)
}

/// Values per batch of [`batch_rows_1d`] (one AVX-512 register of f64, two of AVX2).
pub(crate) const BATCH_1D: usize = 8;

/// The 1-D E-step of a batch of values, vectorised across the values instead of across the
/// components: `e[j][l] = exp(lp_j(x_l) - max_j lp_j(x_l))` for the components within
/// `LOG_MARGIN` of the best at `x_l` (0 for the rest, as on every other path), with the lane's
/// `(sum_j e[j][l], max)`. Each value's arithmetic is [`dense_row_1d`]'s (same score and `exp`);
/// only the posterior sum runs over the components in order instead of in eight partial sums.
/// Across values every operation is a whole register, and no component needs sorting, packing
/// or a scatter back; a component below the margin at all eight values skips its `exp`. Against
/// the component-vectorised kernels it replaced (a sorted, pruned one for Fisher vectors, the
/// dense row for EM), FVF's Fisher stage on 60 meshes of 10K vertices went from 16.3 s to 8.0 s
/// and its dictionary fits from 29.6 s to 16.5 s (2 threads, back to back). Sorting each layer's
/// values first (so that a batch holds near-equal values) did not pay for the sort.
#[inline(always)]
pub(crate) fn batch_rows_1d(
    dn: &Dense1,
    k: usize,
    x: &[f64; BATCH_1D],
    e: &mut [[f64; BATCH_1D]],
) -> ([f64; BATCH_1D], [f64; BATCH_1D]) {
    const B: usize = BATCH_1D;
    let mut mx = [f64::NEG_INFINITY; B];
    for (j, ej) in e[..k].iter_mut().enumerate() {
        let (mu, iv, c0) = (dn.mu[j], dn.iv[j], dn.c0[j]);
        for l in 0..B {
            let q = x[l] - mu;
            let lp = c0 - 0.5 * (q * q * iv);
            ej[l] = lp;
            mx[l] = if lp > mx[l] { lp } else { mx[l] };
        }
    }
    let mut thr = [0.0f64; B];
    for l in 0..B {
        thr[l] = mx[l] - LOG_MARGIN;
    }
    let mut sum = [0.0f64; B];
    for ej in e[..k].iter_mut() {
        // A component far below the best at every value of the batch (most of them: a batch is
        // eight neighbouring vertices) needs no `exp`.
        if (0..B).all(|l| ej[l] < thr[l]) {
            *ej = [0.0; B];
            continue;
        }
        for l in 0..B {
            let lp = ej[l];
            let v = exp_nonpos(lp - mx[l]);
            let v = if lp >= thr[l] { v } else { 0.0 };
            ej[l] = v;
            sum[l] += v;
        }
    }
    (sum, mx)
}

/// `x` widened to a full batch: the values, then copies of the first (their lanes get weight
/// 0 in the returned mask).
#[inline(always)]
pub(crate) fn batch_of(xs: &[f32]) -> ([f64; BATCH_1D], [f64; BATCH_1D]) {
    let mut x = [xs[0] as f64; BATCH_1D];
    let mut live = [0.0f64; BATCH_1D];
    for (l, &v) in xs.iter().take(BATCH_1D).enumerate() {
        x[l] = v as f64;
        live[l] = 1.0;
    }
    (x, live)
}

/// Per-model constants of the E-step, derived from the parameters (not serialised).
struct Prepared {
    /// Row-major `k x 2d`: `[-1/(2 var), (mu - centre)/var]` in f32.
    w: Vec<f32>,
    /// f32 constant of the centred expansion per component (`-inf` for a dead component).
    c32: Vec<f32>,
    /// Exact constant `ln w_k - 1/2 sum ln(2 pi var)` per component.
    c0: Vec<f64>,
    /// `1 / var` row-major `k x d`.
    inv_var: Vec<f64>,
    /// `||w_k||_2` per component, for the Cauchy-Schwarz rounding bound.
    wnorm: Vec<f32>,
    /// `|c32|` per component (0 for a dead one).
    cabs: Vec<f32>,
}

impl Gmm {
    /// Number of components.
    pub fn k(&self) -> usize {
        self.weights.len()
    }

    /// Mean of component `k`.
    pub fn mean(&self, k: usize) -> &[f64] {
        &self.means[k * self.dim..(k + 1) * self.dim]
    }

    /// Variances of component `k`.
    pub fn variance(&self, k: usize) -> &[f64] {
        &self.variances[k * self.dim..(k + 1) * self.dim]
    }

    /// Fit by EM from a k-means initialisation.
    pub fn fit(x: &Features, p: &GmmParams) -> Result<Gmm> {
        if p.k == 0 {
            return Err(crate::error::invalid("k", "must be positive"));
        }
        if p.variance_floor.is_nan() || p.variance_floor <= 0.0 {
            return Err(crate::error::invalid("variance_floor", "must be > 0"));
        }
        check_fit_input(x, "GMM training data", p.k.max(2))?;
        let d = x.dim;
        let n = x.rows();
        let centre = x.mean();
        let mut colvar = vec![0.0f64; d];
        for r in x.iter_rows() {
            for ((v, &a), &m) in colvar.iter_mut().zip(r).zip(&centre) {
                *v += (a as f64 - m) * (a as f64 - m);
            }
        }
        // A constant column gets an absolute floor so that variances stay positive.
        let floor: Vec<f64> = colvar
            .iter()
            .map(|v| (p.variance_floor * v / n as f64).max(1e-12))
            .collect();
        let (km, labels) = KMeans::fit_with_labels(
            x,
            &KMeansParams {
                k: p.k,
                iterations: p.kmeans_iterations,
                restarts: 1,
                seed: p.seed,
                tolerance: 0.0,
            },
        )?;
        // Hard posteriors of the k-means partition give the initial M-step.
        let post = Posteriors {
            offsets: (0..=n).collect(),
            components: labels,
            weights: vec![1.0; n],
            log_density: vec![0.0; n],
        };
        let mut g = Gmm {
            dim: d,
            weights: vec![1.0 / p.k as f64; p.k],
            means: km.centroids.data.iter().map(|&v| v as f64).collect(),
            variances: floor.iter().cycle().take(p.k * d).cloned().collect(),
            log_likelihood: Vec::new(),
            centre,
        };
        g.m_step(x, &post, &floor);
        let mut prev = f64::NEG_INFINITY;
        if d == 1 {
            // 1-D (FVF layers): one fused dense pass per iteration gives the log-likelihood and the
            // M-step statistics; no posteriors are stored and no pruning is attempted.
            for it in 0..=p.max_iter {
                let (ll_sum, acc) = g.em_pass_1d(x);
                let ll = ll_sum / n as f64;
                g.log_likelihood.push(ll);
                if it == p.max_iter || (it > 0 && ll - prev < p.tol) {
                    break;
                }
                prev = ll;
                g.update_from_stats(&acc, n, &floor);
            }
            return Ok(g);
        }
        // Reference component per point (the k-means label, then the previous E-step's best).
        let mut refs = post.components;
        // On data without cluster structure (real local features) the bounds rarely prune, and
        // the scalar fallback costs far more than the matrix-product path: switch for good. A
        // failed pruning pass costs several product passes, so each attempt first probes a fixed
        // prefix of the rows (deterministic: the decision never depends on thread timing).
        let probe = n.min(PROBE_ROWS);
        let mut use_product = false;
        for it in 0..=p.max_iter {
            let mut post = None;
            if !use_product {
                let (pp, best, unpruned) = g.posteriors_with_refs(x, &refs, probe);
                if unpruned * 4 > probe {
                    use_product = true;
                } else if probe == n {
                    post = Some(pp);
                    refs = best;
                } else {
                    let (pp, best, unpruned) = g.posteriors_with_refs(x, &refs, n);
                    use_product = unpruned * 4 > n;
                    post = Some(pp);
                    refs = best;
                }
            }
            let post = post.unwrap_or_else(|| g.posteriors_unchecked(x));
            let ll = post.log_density.iter().sum::<f64>() / n as f64;
            g.log_likelihood.push(ll);
            if it == p.max_iter || (it > 0 && ll - prev < p.tol) {
                break;
            }
            prev = ll;
            g.m_step(x, &post, &floor);
        }
        Ok(g)
    }

    /// Posteriors of every row of `x` (checked for width and finiteness).
    pub fn posteriors(&self, x: &Features) -> Result<Posteriors> {
        x.check_dim("GMM input", self.dim)?;
        x.check_finite("GMM input")?;
        Ok(self.posteriors_unchecked(x))
    }

    /// Mean per-point log-likelihood of `x`.
    pub fn mean_log_likelihood(&self, x: &Features) -> Result<f64> {
        let p = self.posteriors(x)?;
        Ok(p.log_density.iter().sum::<f64>() / x.rows().max(1) as f64)
    }

    /// Draw `n` points from the mixture (seeded).
    pub fn sample(&self, n: usize, seed: u64) -> Features {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cum = Vec::with_capacity(self.k());
        let mut s = 0.0;
        for &w in &self.weights {
            s += w;
            cum.push(s);
        }
        let mut data = Vec::with_capacity(n * self.dim);
        for _ in 0..n {
            let u = rng.random::<f64>() * s;
            let k = cum.partition_point(|&c| c <= u).min(self.k() - 1);
            for (m, v) in self.mean(k).iter().zip(self.variance(k)) {
                let z: f64 = StandardNormal.sample(&mut rng);
                data.push((m + v.sqrt() * z) as f32);
            }
        }
        Features {
            data,
            dim: self.dim,
        }
    }

    fn prepare(&self) -> Prepared {
        let d = self.dim;
        let k = self.k();
        let mut w = vec![0.0f32; k * 2 * d];
        let mut c32 = vec![0.0f32; k];
        let mut c0 = vec![0.0f64; k];
        let mut inv_var = vec![0.0f64; k * d];
        let mut wnorm = vec![0.0f32; k];
        let mut cabs = vec![0.0f32; k];
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        for j in 0..k {
            let lw = self.weights[j].ln();
            let mut cst = lw;
            let mut quad = 0.0;
            let mut wn2 = 0.0f64;
            for t in 0..d {
                let var = self.variances[j * d + t];
                let iv = 1.0 / var;
                let mc = self.means[j * d + t] - self.centre[t];
                inv_var[j * d + t] = iv;
                cst -= 0.5 * (ln2pi + var.ln());
                quad += mc * mc * iv;
                w[j * 2 * d + t] = (-0.5 * iv) as f32;
                w[j * 2 * d + d + t] = (mc * iv) as f32;
                wn2 += 0.25 * iv * iv + (mc * iv) * (mc * iv);
            }
            // Rounded up by 1e-6 relative so the f32 norm never understates the true one.
            wnorm[j] = (wn2.sqrt() * (1.0 + 1e-6)) as f32;
            c0[j] = cst;
            let c = cst - 0.5 * quad;
            c32[j] = c as f32;
            if c.is_finite() {
                cabs[j] = c.abs() as f32;
            } else {
                c32[j] = f32::NEG_INFINITY;
            }
        }
        Prepared {
            w,
            c32,
            c0,
            inv_var,
            wnorm,
            cabs,
        }
    }

    /// Posteriors of the training rows during EM, pruned around a reference component per row,
    /// and each row's best component (the next iteration's reference).
    ///
    /// With `r = ||x - mu_a||` for the reference a and `L = ln N_a(x) + ln w_a` (a lower bound of
    /// the best), every component j has `ln w_j N_j(x) <= C - ||x - mu_j||^2 / (2 V)` with `C`
    /// the largest constant and `V` the largest variance, and `||x - mu_j|| >= ||mu_a - mu_j|| - r`;
    /// so j lies more than `LOG_MARGIN` below the best unless
    /// `||mu_a - mu_j|| <= r + sqrt(2 V (C - L + LOG_MARGIN))`. Those few come from a's sorted
    /// neighbour list and are scored exactly in f64; a row whose radius runs past the list is
    /// scored against every component. The kept posteriors are those of
    /// [`Gmm::posteriors`]; the log-density differs only by dropped terms `< e^-40` each.
    /// Also returns how many points fell back to scoring every component. Only the first `rows`
    /// rows are scored (a probe when `rows < x.rows()`).
    fn posteriors_with_refs(
        &self,
        x: &Features,
        refs: &[u32],
        rows: usize,
    ) -> (Posteriors, Vec<u32>, usize) {
        const NB: usize = 48;
        let pr = self.prepare();
        let d = self.dim;
        let k = self.k();
        let n = rows.min(x.rows());
        let live: Vec<bool> = pr.c0.iter().map(|c| c.is_finite()).collect();
        let cmax = pr
            .c0
            .iter()
            .cloned()
            .filter(|c| c.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let vmax = (0..k)
            .filter(|&j| live[j])
            .flat_map(|j| self.variance(j).iter().cloned())
            .fold(0.0f64, f64::max);
        // Sorted neighbour lists of the live means, and the distance beyond each list.
        let nbs: Vec<(Vec<(f64, u32)>, f64)> = (0..k)
            .into_par_iter()
            .map(|a| {
                let ma = self.mean(a);
                let mut all: Vec<(f64, u32)> = (0..k)
                    .filter(|&j| j != a && live[j])
                    .map(|j| {
                        let mj = self.mean(j);
                        let e: f64 = (0..d).map(|t| (ma[t] - mj[t]).powi(2)).sum();
                        (e.sqrt(), j as u32)
                    })
                    .collect();
                let cmp = |p: &(f64, u32), q: &(f64, u32)| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1));
                let beyond = if all.len() > NB {
                    all.select_nth_unstable_by(NB, cmp);
                    let b = all[NB].0;
                    all.truncate(NB);
                    b
                } else {
                    f64::INFINITY
                };
                all.sort_unstable_by(cmp);
                (all, beyond)
            })
            .collect();
        let score = |xr: &[f32], j: usize| {
            pr.c0[j] - 0.5 * weighted_sq_dist_f64(xr, self.mean(j), &pr.inv_var[j * d..(j + 1) * d])
        };
        type Block = (BlockPost, Vec<u32>, usize);
        let blocks: Vec<Block> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                with_avx2(
                    #[inline(always)]
                    || {
                        let lo = b * BLOCK;
                        let hi = (lo + BLOCK).min(n);
                        let mut out = BlockPost::default();
                        let mut best = Vec::with_capacity(hi - lo);
                        let mut cand: Vec<(u32, f64)> = Vec::new();
                        let mut unpruned = 0usize;
                        for (i, &a) in refs.iter().enumerate().take(hi).skip(lo) {
                            let xr = x.row(i);
                            let a = a as usize;
                            cand.clear();
                            let mut pruned = false;
                            if a < k && live[a] {
                                let la = score(xr, a);
                                let ma = self.mean(a);
                                let r2: f64 = xr
                                    .iter()
                                    .zip(ma)
                                    .map(|(&v, &m)| (v as f64 - m).powi(2))
                                    .sum();
                                let r = r2.sqrt() * (1.0 + 1e-12);
                                let gap = (cmax - la + LOG_MARGIN).max(0.0);
                                let rad = (r + (2.0 * vmax * gap).sqrt()) * (1.0 + 1e-9);
                                let (list, beyond) = &nbs[a];
                                let mut next = *beyond;
                                cand.push((a as u32, la));
                                for &(dj, j) in list {
                                    if dj > rad {
                                        next = dj;
                                        break;
                                    }
                                    cand.push((j, score(xr, j as usize)));
                                }
                                pruned = next > rad;
                            }
                            if !pruned {
                                // Radius past the stored neighbours (or no usable reference).
                                unpruned += 1;
                                cand.clear();
                                cand.extend(
                                    (0..k)
                                        .filter(|&j| live[j])
                                        .map(|j| (j as u32, score(xr, j))),
                                );
                            }
                            // Kept components in increasing index order, as in the product path.
                            cand.sort_unstable_by_key(|c| c.0);
                            best.push(out.push_row(&cand));
                        }
                        (out, best, unpruned)
                    },
                )
            })
            .collect();
        let mut best = Vec::with_capacity(n);
        let mut unpruned = 0;
        let mut parts = Vec::with_capacity(blocks.len());
        for (bp, bb, u) in blocks {
            unpruned += u;
            best.extend(bb);
            parts.push(bp);
        }
        (assemble(parts, n), best, unpruned)
    }

    fn posteriors_unchecked(&self, x: &Features) -> Posteriors {
        if self.dim == 1 {
            return self.posteriors_1d(x);
        }
        let pr = self.prepare();
        let d = self.dim;
        let k = self.k();
        let n = x.rows();
        let centre32: Vec<f32> = self.centre.iter().map(|&v| v as f32).collect();
        let unit = 4.0 * (2.0 * d as f32 + 3.0) * f32::EPSILON;
        let blocks: Vec<BlockPost> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map_init(
                // Scratch reused across blocks (a fresh 4 MB score block per call page-faults).
                || (Vec::new(), Vec::new(), Vec::new()),
                |(z, s, cand): &mut (Vec<f32>, Vec<f32>, Vec<(u32, f64)>), b| {
                    with_avx2(
                        #[inline(always)]
                        || {
                            let lo = b * BLOCK;
                            let m = (lo + BLOCK).min(n) - lo;
                            z.clear();
                            z.resize(m * 2 * d, 0.0);
                            let mut znorm = Vec::with_capacity(m);
                            for r in 0..m {
                                let xr = x.row(lo + r);
                                let zr = &mut z[r * 2 * d..(r + 1) * 2 * d];
                                let mut n2 = 0.0f64;
                                for t in 0..d {
                                    let xc = xr[t] - centre32[t];
                                    zr[t] = xc * xc;
                                    zr[d + t] = xc;
                                    n2 += (zr[t] as f64).powi(2) + (xc as f64).powi(2);
                                }
                                znorm.push((n2.sqrt() * (1.0 + 1e-6)) as f32);
                            }
                            s.resize(m * k, 0.0);
                            matmul_abt(z, m, 2 * d, &pr.w, k, &mut s[..m * k]);
                            let mut out = BlockPost::default();
                            for r in 0..m {
                                let sr = &mut s[r * k..(r + 1) * k];
                                // Per-entry rounding bound eb = unit * (|z|.|w| + |c|), with |z|.|w|
                                // bounded by ||z|| ||w|| (Cauchy-Schwarz) so no second product is needed.
                                // sr becomes the upper bound v + eb; `lower` bounds the best from below.
                                let lower = upper_and_lower_max(sr, &pr, znorm[r], unit);
                                let thr = lower as f64 - LOG_MARGIN;
                                // A looser f32 threshold for the vectorised pre-filter; the exact test
                                // follows per hit.
                                let thr32 = (thr as f32) - (thr.abs() as f32) * 1e-6 - 1e-30;
                                let xr = x.row(lo + r);
                                cand.clear();
                                for (bi, ch) in sr.chunks(LANES).enumerate() {
                                    if !ch.iter().fold(false, |h, &u| h | (u >= thr32)) {
                                        continue;
                                    }
                                    for (l, &u) in ch.iter().enumerate() {
                                        let j = bi * LANES + l;
                                        if u as f64 >= thr && pr.c32[j] > f32::NEG_INFINITY {
                                            let iv = &pr.inv_var[j * d..(j + 1) * d];
                                            let mu = &self.means[j * d..(j + 1) * d];
                                            let q = weighted_sq_dist_f64(xr, mu, iv);
                                            cand.push((j as u32, pr.c0[j] - 0.5 * q));
                                        }
                                    }
                                }
                                out.push_row(cand);
                            }
                            out
                        },
                    )
                },
            )
            .collect();
        assemble(blocks, n)
    }

    /// Constants of the dense 1-D pass.
    pub(crate) fn dense1(&self) -> Dense1 {
        let pr = self.prepare();
        let kp = self.k().div_ceil(LANES_F64) * LANES_F64;
        let mut dn = Dense1 {
            mu: vec![0.0; kp],
            iv: vec![1.0; kp],
            c0: vec![f64::NEG_INFINITY; kp],
        };
        dn.mu[..self.k()].copy_from_slice(&self.means);
        dn.iv[..self.k()].copy_from_slice(&pr.inv_var);
        dn.c0[..self.k()].copy_from_slice(&pr.c0);
        dn
    }

    /// Posteriors of 1-D data: every component scored exactly in f64 (38 components cost less
    /// than any pruning), kept when within `LOG_MARGIN` of the best as on the other paths.
    fn posteriors_1d(&self, x: &Features) -> Posteriors {
        let dn = self.dense1();
        let n = x.rows();
        let kp = dn.c0.len();
        let blocks: Vec<BlockPost> = x
            .data
            .par_chunks(BLOCK)
            .map(|xs| {
                with_avx2(
                    #[inline(always)]
                    || {
                        let mut out = BlockPost::default();
                        let mut e = vec![0.0f64; kp];
                        for &v in xs {
                            let (sum, mx) = dense_row_1d(&dn, v as f64, &mut e);
                            let inv = 1.0 / sum;
                            let first = out.comps.len();
                            for (j, &ej) in e.iter().enumerate() {
                                // exp_nonpos is positive on [-LOG_MARGIN, 0]: zero means dropped.
                                if ej > 0.0 {
                                    out.comps.push(j as u32);
                                    out.ws.push(ej * inv);
                                }
                            }
                            out.counts.push(out.comps.len() - first);
                            out.ld.push(mx + sum.ln());
                        }
                        out
                    },
                )
            })
            .collect();
        assemble(blocks, n)
    }

    /// One fused EM pass over 1-D data: the summed log-likelihood and the M-step statistics
    /// `[s0, s1, s2]` per component (row-major `k x 3`, moments about the training centre),
    /// accumulated per lane of [`batch_rows_1d`] within each fixed row block, lanes summed in
    /// order, blocks reduced in block order.
    fn em_pass_1d(&self, x: &Features) -> (f64, Vec<f64>) {
        const B: usize = BATCH_1D;
        let dn = self.dense1();
        let k = self.k();
        let c = self.centre[0];
        let parts: Vec<(f64, Vec<f64>)> = x
            .data
            .par_chunks(BLOCK)
            .map(|xs| {
                with_wide_simd(
                    #[inline(always)]
                    || {
                        let mut e = vec![[0.0f64; B]; k];
                        // Per component: the lanes of s0, s1 and s2.
                        let mut acc = vec![[[0.0f64; B]; 3]; k];
                        let mut ll = 0.0;
                        for vs in xs.chunks(B) {
                            let (xv, live) = batch_of(vs);
                            let (sum, mx) = batch_rows_1d(&dn, k, &xv, &mut e);
                            let mut inv = [0.0f64; B];
                            let mut xc = [0.0f64; B];
                            for l in 0..vs.len() {
                                ll += mx[l] + sum[l].ln();
                            }
                            for l in 0..B {
                                inv[l] = live[l] / sum[l];
                                xc[l] = xv[l] - c;
                            }
                            for (j, ej) in e.iter().enumerate() {
                                if *ej == [0.0; B] {
                                    continue;
                                }
                                let [s0, s1, s2] = &mut acc[j];
                                for l in 0..B {
                                    let g = ej[l] * inv[l];
                                    let gx = g * xc[l];
                                    s0[l] += g;
                                    s1[l] += gx;
                                    s2[l] += gx * xc[l];
                                }
                            }
                        }
                        let acc = acc
                            .iter()
                            .flatten()
                            .map(|lanes| lanes.iter().sum::<f64>())
                            .collect();
                        (ll, acc)
                    },
                )
            })
            .collect();
        let mut ll = 0.0;
        let mut acc = vec![0.0f64; 3 * k];
        for (l, p) in parts {
            ll += l;
            acc.iter_mut().zip(&p).for_each(|(a, b)| *a += b);
        }
        (ll, acc)
    }

    /// M-step from sufficient statistics accumulated in f64 about the training centre.
    fn m_step(&mut self, x: &Features, post: &Posteriors, floor: &[f64]) {
        let d = self.dim;
        let k = self.k();
        let n = x.rows();
        let stride = 1 + 2 * d;
        const SUPER: usize = 16 * BLOCK;
        let partials: Vec<Vec<f64>> = (0..n.div_ceil(SUPER))
            .into_par_iter()
            .map(|b| {
                let mut acc = vec![0.0f64; k * stride];
                let mut xc = vec![0.0f64; d];
                for i in b * SUPER..((b + 1) * SUPER).min(n) {
                    for ((o, &v), &c) in xc.iter_mut().zip(x.row(i)).zip(&self.centre) {
                        *o = v as f64 - c;
                    }
                    let (cs, ws) = post.row(i);
                    for (&c, &g) in cs.iter().zip(ws) {
                        let a = &mut acc[c as usize * stride..(c as usize + 1) * stride];
                        a[0] += g;
                        for t in 0..d {
                            let gx = g * xc[t];
                            a[1 + t] += gx;
                            a[1 + d + t] += gx * xc[t];
                        }
                    }
                }
                acc
            })
            .collect();
        let mut acc = vec![0.0f64; k * stride];
        for p in partials {
            acc.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
        self.update_from_stats(&acc, n, floor);
    }

    /// M-step from the statistics `[s0, s1 (d), s2 (d)]` per component (row-major), moments
    /// about the training centre.
    fn update_from_stats(&mut self, acc: &[f64], n: usize, floor: &[f64]) {
        let d = self.dim;
        let stride = 1 + 2 * d;
        for j in 0..self.k() {
            let a = &acc[j * stride..(j + 1) * stride];
            let s0 = a[0];
            self.weights[j] = s0 / n as f64;
            if s0 <= 0.0 {
                // A dead component keeps its parameters; weight 0 removes it from the E-step.
                continue;
            }
            for t in 0..d {
                let m = a[1 + t] / s0;
                let v = (a[1 + d + t] / s0 - m * m).max(floor[t]);
                self.means[j * d + t] = m + self.centre[t];
                self.variances[j * d + t] = v;
            }
        }
    }
}

/// Turn the scores `s` into upper bounds `s_j + c_j + eb_j` of the log-densities and return
/// `max_j (s_j + c_j - eb_j)`, a lower bound of the best, where the rounding bound is
/// `eb_j = unit * (zn * wnorm_j + cabs_j) + MIN_POSITIVE`; lane-wise so that LLVM vectorises it.
#[inline(always)]
fn upper_and_lower_max(s: &mut [f32], pr: &Prepared, zn: f32, unit: f32) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let (c, wn, ca) = (
        &pr.c32[..s.len()],
        &pr.wnorm[..s.len()],
        &pr.cabs[..s.len()],
    );
    let mut sc = s.chunks_exact_mut(LANES);
    let mut it = c
        .chunks_exact(LANES)
        .zip(wn.chunks_exact(LANES))
        .zip(ca.chunks_exact(LANES));
    for (sv, ((cv, wv), av)) in sc.by_ref().zip(it.by_ref()) {
        for l in 0..LANES {
            let v = sv[l] + cv[l];
            let eb = unit * (zn * wv[l] + av[l]) + f32::MIN_POSITIVE;
            sv[l] = v + eb;
            let lo = v - eb;
            lanes[l] = if lo > lanes[l] { lo } else { lanes[l] };
        }
    }
    let mut m = lanes.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    let full = s.len() - s.len() % LANES;
    for j in full..s.len() {
        let v = s[j] + c[j];
        let eb = unit * (zn * wn[j] + ca[j]) + f32::MIN_POSITIVE;
        s[j] = v + eb;
        if v - eb > m {
            m = v - eb;
        }
    }
    m
}

/// Validate an encoder input against a fitted mixture.
pub(crate) fn check_encode_input(g: &Gmm, x: &Features, what: &'static str) -> Result<()> {
    x.check_dim(what, g.dim)?;
    x.check_finite(what)?;
    if x.rows() == 0 {
        return Err(EncodeError::TooFewRows {
            what,
            needed: 1,
            got: 0,
        });
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn known() -> Gmm {
        Gmm {
            dim: 2,
            weights: vec![0.5, 0.3, 0.2],
            means: vec![0.0, 0.0, 6.0, 1.0, -3.0, 7.0],
            variances: vec![1.0, 0.25, 0.5, 2.0, 0.1, 0.1],
            log_likelihood: vec![],
            centre: vec![0.0, 0.0],
        }
    }

    #[test]
    fn recovers_known_mixture() {
        let truth = known();
        let x = truth.sample(20_000, 3);
        let g = Gmm::fit(
            &x,
            &GmmParams {
                k: 3,
                seed: 1,
                ..Default::default()
            },
        )
        .unwrap();
        for k in 0..3 {
            // Match each true component to the nearest fitted mean.
            let j = (0..3)
                .min_by(|&a, &b| {
                    let da: f64 = (0..2)
                        .map(|t| (g.mean(a)[t] - truth.mean(k)[t]).powi(2))
                        .sum();
                    let db: f64 = (0..2)
                        .map(|t| (g.mean(b)[t] - truth.mean(k)[t]).powi(2))
                        .sum();
                    da.total_cmp(&db)
                })
                .unwrap();
            assert!((g.weights[j] - truth.weights[k]).abs() < 0.02);
            for t in 0..2 {
                assert!((g.mean(j)[t] - truth.mean(k)[t]).abs() < 0.05);
                let rel = g.variance(j)[t] / truth.variance(k)[t];
                assert!((rel - 1.0).abs() < 0.08, "var ratio {rel}");
            }
        }
    }

    #[test]
    fn log_likelihood_never_decreases() {
        // Overlapping components so that EM takes many small steps.
        let mut truth = known();
        truth.means = vec![0.0, 0.0, 1.5, 0.5, -1.0, 1.5];
        let x = truth.sample(3000, 5);
        let g = Gmm::fit(
            &x,
            &GmmParams {
                k: 4,
                max_iter: 60,
                tol: 0.0,
                kmeans_iterations: 2,
                seed: 2,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(g.log_likelihood.len(), 61);
        for w in g.log_likelihood.windows(2) {
            assert!(w[1] >= w[0] - 1e-12 * w[0].abs(), "{} -> {}", w[0], w[1]);
        }
        assert!(g.log_likelihood[60] > g.log_likelihood[0]);
    }

    #[test]
    fn posteriors_match_direct_formula() {
        let g = known();
        let x = Features::new(vec![0.5, 0.2, 3.0, 0.5, -2.0, 5.0, 40.0, -3.0], 2).unwrap();
        let post = g.posteriors(&x).unwrap();
        for i in 0..x.rows() {
            let lp: Vec<f64> = (0..3)
                .map(|k| {
                    let mut s = g.weights[k].ln();
                    for t in 0..2 {
                        let v = g.variance(k)[t];
                        let dx = x.row(i)[t] as f64 - g.mean(k)[t];
                        s -= 0.5 * ((2.0 * std::f64::consts::PI * v).ln() + dx * dx / v);
                    }
                    s
                })
                .collect();
            let mx = lp.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let lse = mx + lp.iter().map(|l| (l - mx).exp()).sum::<f64>().ln();
            assert!((post.log_density[i] - lse).abs() < 1e-9 * lse.abs().max(1.0));
            let dense = post.to_dense(3);
            for k in 0..3 {
                let want = (lp[k] - lse).exp();
                assert!((dense[i * 3 + k] - want).abs() < 1e-12, "{i} {k}");
            }
        }
    }

    #[test]
    fn pruned_posteriors_match_product_path() {
        // 70 components (more than the 48 stored neighbours) on a 3-D grid, some overlapping.
        let k = 70;
        let mut means = Vec::new();
        let mut variances = Vec::new();
        for j in 0..k {
            means.extend([
                (j % 5) as f64 * 1.5,
                ((j / 5) % 7) as f64 * 2.0,
                (j / 35) as f64,
            ]);
            variances.extend([0.2 + 0.01 * j as f64, 0.5, 0.3]);
        }
        let g = Gmm {
            dim: 3,
            weights: vec![1.0 / k as f64; k],
            means,
            variances,
            log_likelihood: vec![],
            centre: vec![3.0, 6.0, 0.5],
        };
        let x = g.sample(3000, 4);
        let want = g.posteriors(&x).unwrap();
        // Good references (the best component), poor ones (arbitrary), and out-of-range ones.
        let good: Vec<u32> = (0..x.rows())
            .map(|i| {
                let (c, w) = want.row(i);
                c[w.iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .unwrap()
                    .0]
            })
            .collect();
        let poor: Vec<u32> = (0..x.rows() as u32).map(|i| (i * 7) % k as u32).collect();
        let bad = vec![u32::MAX; x.rows()];
        // The product path's most probable components are the ones the pruned path reports.
        assert_eq!(want.best_components(), good);
        for refs in [good.clone(), poor, bad] {
            let (got, best, _) = g.posteriors_with_refs(&x, &refs, x.rows());
            assert_eq!(got.offsets, want.offsets);
            assert_eq!(got.components, want.components);
            for (a, b) in got.weights.iter().zip(&want.weights) {
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
            for (a, b) in got.log_density.iter().zip(&want.log_density) {
                assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{a} vs {b}");
            }
            assert_eq!(best, good);
        }
    }

    #[test]
    fn exp_nonpos_matches_libm() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let t = -45.0 * i as f64 / 200_000.0;
            let (a, b) = (exp_nonpos(t), t.exp());
            worst = worst.max((a - b).abs() / b);
        }
        assert!(worst < 5e-16, "relative error {worst}");
        assert_eq!(exp_nonpos(0.0), 1.0);
        assert!(exp_nonpos(-1e6) >= 0.0 && exp_nonpos(-1e6) < 1e-300);
    }

    /// Direct f64 log-densities `ln w_k N_k(x)` of one row.
    fn direct(g: &Gmm, xr: &[f32]) -> Vec<f64> {
        (0..g.k())
            .map(|k| {
                let mut s = g.weights[k].ln();
                for (t, &xv) in xr.iter().enumerate() {
                    let v = g.variance(k)[t];
                    let dx = xv as f64 - g.mean(k)[t];
                    s -= 0.5 * ((2.0 * std::f64::consts::PI * v).ln() + dx * dx / v);
                }
                s
            })
            .collect()
    }

    #[test]
    fn dense_1d_posteriors_and_em_pass_match_direct_formula() {
        // 11 overlapping 1-D components (not a multiple of the lane count), one of them dead.
        let k = 11;
        let mut g = Gmm {
            dim: 1,
            weights: (0..k).map(|j| 1.0 + j as f64).collect(),
            means: (0..k).map(|j| (j as f64 * 0.7).sin() * 3.0).collect(),
            variances: (0..k).map(|j| 0.05 + 0.1 * j as f64).collect(),
            log_likelihood: vec![],
            centre: vec![0.3],
        };
        g.weights[4] = 0.0;
        let s: f64 = g.weights.iter().sum();
        g.weights.iter_mut().for_each(|w| *w /= s);
        let x = g.sample(3000, 9);
        let post = g.posteriors(&x).unwrap();
        let dense = post.to_dense(k);
        let mut want_stats = vec![0.0f64; 3 * k];
        let mut want_ll = 0.0;
        for i in 0..x.rows() {
            let lp = direct(&g, x.row(i));
            let mx = lp.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let lse = mx + lp.iter().map(|l| (l - mx).exp()).sum::<f64>().ln();
            want_ll += lse;
            assert!((post.log_density[i] - lse).abs() < 1e-12 * lse.abs().max(1.0));
            let xc = x.row(i)[0] as f64 - 0.3;
            for j in 0..k {
                let want = if lp[j] >= mx - LOG_MARGIN {
                    (lp[j] - lse).exp()
                } else {
                    0.0
                };
                assert!((dense[i * k + j] - want).abs() < 1e-13, "{i} {j}");
                want_stats[3 * j] += want;
                want_stats[3 * j + 1] += want * xc;
                want_stats[3 * j + 2] += want * xc * xc;
            }
            assert_eq!(dense[i * k + 4], 0.0);
        }
        let (ll, stats) = g.em_pass_1d(&x);
        assert!((ll - want_ll).abs() < 1e-10 * want_ll.abs());
        for (a, b) in stats.iter().zip(&want_stats) {
            assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn fit_is_deterministic_in_1d_and_64d() {
        let one = known().sample(4000, 11);
        let col = Features::new(one.iter_rows().map(|r| r[0]).collect(), 1).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let wide =
            Features::new((0..3000 * 64).map(|_| rng.random::<f32>()).collect(), 64).unwrap();
        for (x, k) in [(&col, 5), (&wide, 12)] {
            let p = GmmParams {
                k,
                max_iter: 15,
                seed: 4,
                ..Default::default()
            };
            let a = Gmm::fit(x, &p).unwrap();
            let b = Gmm::fit(x, &p).unwrap();
            assert_eq!(
                bincode::serialize(&a).unwrap(),
                bincode::serialize(&b).unwrap()
            );
            for w in a.log_likelihood.windows(2) {
                assert!(w[1] >= w[0] - 1e-9 * w[0].abs(), "{} -> {}", w[0], w[1]);
            }
        }
    }

    #[test]
    fn serde_round_trip_and_dim_error() {
        let g = known();
        let bytes = bincode::serialize(&g).unwrap();
        let h: Gmm = bincode::deserialize(&bytes).unwrap();
        assert_eq!(g, h);
        let x = Features::new(vec![1.0, 2.0, 3.0], 3).unwrap();
        assert!(matches!(
            g.posteriors(&x),
            Err(EncodeError::DimMismatch {
                expected: 2,
                found: 3,
                ..
            })
        ));
    }

    /// A seeded 1-D mixture with `k` components, some dead (weight 0), one very narrow, one
    /// very wide, means spread so that most components fall outside a value's window.
    pub(crate) fn random_1d(k: usize, seed: u64) -> Gmm {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut weights: Vec<f64> = (0..k).map(|_| rng.random::<f64>() + 0.01).collect();
        for j in (0..k).step_by(5) {
            weights[j] = 0.0;
        }
        let s: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= s);
        let means = (0..k).map(|_| rng.random_range(-30.0..30.0)).collect();
        let mut variances: Vec<f64> = (0..k).map(|_| rng.random_range(1e-3..2.0)).collect();
        variances[k / 2] = 1e-6;
        variances[k - 1] = 50.0;
        Gmm {
            dim: 1,
            weights,
            means,
            variances,
            log_likelihood: vec![],
            centre: vec![0.5],
        }
    }

    /// Values over and beyond the mixture's range (some far outside every window).
    pub(crate) fn values_1d(n: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|i| match i % 50 {
                0 => rng.random_range(-400.0..400.0),
                _ => rng.random_range(-35.0f32..35.0),
            })
            .collect()
    }
}
