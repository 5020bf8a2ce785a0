//! Per-vertex spectral signatures from Laplace-Beltrami eigenpairs, and Shape-DNA.
//!
//! Every signature here is a spectral filter: `S(x, c) = sum_i f_c(lambda_i) phi_i(x)^2` over the
//! computed pairs, evaluated as one matrix product `Phi.^2 * F`. Outputs are `n x m` row-major
//! (`out[v * m + c]`).
//!
//! - [`hks`]: heat kernel signature, Sun, Ovsjanikov and Guibas 2009, eq. 3 (SHREC'15 eq. 1):
//!   `f_t(lambda) = exp(-lambda t)`, default 100 log-spaced `t` in
//!   `[4 ln 10 / lambda_k, 4 ln 10 / lambda_2]` (section 4 of the SOG09 paper), where `lambda_2` is
//!   the first non-zero eigenvalue (on a mesh with several components, the one after all zeros).
//! - [`sihks`]: scale-invariant HKS, Bronstein and Kokkinos 2010, section 3: HKS on a grid
//!   `t = alpha^tau`, then `log`, a forward difference in `tau`, `|DFT|` along `tau`, and the
//!   first 6 frequencies including DC. Default grid: the HKS grid above (as SHREC'15's FVF used);
//!   [`bk10_times`] gives BK10's `alpha = 2, tau = 1..25` in steps of 1/16. SI-HKS uses only the
//!   lowest [`sihks_pair_count`] pairs (at most a quarter of the vertex count), see below.
//! - [`wks`]: wave kernel signature, Aubry, Schlickewei and Cremers 2011, eq. 9, following their
//!   public `compute_WKS.m`: eigenvalues of the area-normalised problem, `l_i = log(max(lambda_i,
//!   1e-6))`, 100 energies `e = linspace(l_2, max(l) / 1.02)`, `sigma = 6 (e_2 - e_1)`,
//!   each energy's column divided by `sum_i exp(-(e - l_i)^2 / 2 sigma^2)`.
//! - [`sgws`]: the spectral graph wavelet signature of C. Li (SHREC'15 SG, from Hammond,
//!   Vandergheynst and Gribonval 2011): abspline3 wavelet `g` and low-pass `h` of the SGWT
//!   toolbox, scales from `lambda_max` of the computed spectrum, resolution levels concatenated
//!   (level 2 gives 5 columns).
//! - [`shape_dna`]: Reuter, Wolter and Peinecke 2006: the first non-zero eigenvalues times the
//!   surface area (scale-invariant).
//!
//! **SI-HKS on coarse meshes.** When `k` reaches the vertex count `n` (a 250-vertex mesh with
//! `k = 300` gets all `n` pairs), the top of the computed spectrum is the mesh's discretisation,
//! not its shape: the largest eigenvalues of a decimated 253-vertex mesh lie 3 to 20 times above
//! Weyl's law `lambda_i ~ 4 pi i / A` (which the lower half follows to within about 30%), and
//! their eigenvectors oscillate from vertex to vertex. The default time grid starts at
//! `4 ln 10 / lambda_k`, so on such a mesh its small-time end (and the log-derivative there) is
//! set by the smallest triangles. The HKS keeps that damage in a few of its 100 columns; the
//! SI-HKS's DFT spreads it over all 6, and FVF-SIHKS on 252-vertex meshes fell to NN 0.30-0.39
//! where FVF-HKS held 0.6-0.9. SI-HKS therefore uses the lowest `min(k, n / 4)` pairs (each kept
//! eigenfunction, with at most `n / 4` nodal domains by Courant's theorem, then spans at least
//! four vertices per domain). For `n >= 4k` (every mesh of 1,200 vertices or more at `k = 300`)
//! nothing changes. The HKS, WKS and SGWS keep every computed pair.
//!
//! Zero eigenvalues (one per component) are skipped where a formula needs `lambda_2`; they are
//! kept in the sums, where they contribute the constant `1 / area`.
//!
//! Hand-written: these are short closed forms; no crate computes them over our eigenpairs.

use crate::{EigenPairs, SpectralError};
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};

/// `out[v, c] = sum_i f[i, c] phi_i(v)^2` for a `k x m` filter matrix; `n x m` row-major.
pub fn spectral_filter(pairs: &EigenPairs, filter: &Mat<f64>) -> Vec<f64> {
    let (n, k, m) = (pairs.n, pairs.k(), filter.ncols());
    let sq = Mat::<f64>::from_fn(n, k, |v, i| pairs.vectors[i * n + v].powi(2));
    let mut out = Mat::<f64>::zeros(n, m);
    matmul(
        out.as_mut(),
        Accum::Replace,
        sq.as_ref(),
        filter.as_ref().subrows(0, k),
        1.0,
        Par::rayon(0),
    );
    let mut flat = Vec::with_capacity(n * m);
    for v in 0..n {
        for c in 0..m {
            flat.push(out[(v, c)]);
        }
    }
    flat
}

/// `count` log-spaced values from `lo` to `hi` (both included).
pub fn logspace(lo: f64, hi: f64, count: usize) -> Vec<f64> {
    if count == 1 {
        return vec![lo];
    }
    let (a, b) = (lo.ln(), hi.ln());
    (0..count)
        .map(|j| (a + (b - a) * j as f64 / (count - 1) as f64).exp())
        .collect()
}

/// The first non-zero eigenvalue and the last one; errors without a non-zero eigenvalue.
fn nonzero_range(pairs: &EigenPairs) -> Result<(f64, f64), SpectralError> {
    let z = pairs.num_zero();
    if z >= pairs.k() {
        return Err(SpectralError::TooFewPairs(format!(
            "{} eigenpairs, all zero: need at least one non-zero eigenvalue",
            pairs.k()
        )));
    }
    Ok((pairs.values[z], pairs.values[pairs.k() - 1]))
}

/// Parameters of [`hks`].
#[derive(Debug, Clone, PartialEq)]
pub struct HksParams {
    /// Explicit diffusion times; `None` uses `count` log-spaced times in
    /// `[4 ln 10 / lambda_k, 4 ln 10 / lambda_2]`.
    pub times: Option<Vec<f64>>,
    /// Number of default times (SHREC'15: 100).
    pub count: usize,
}

impl Default for HksParams {
    fn default() -> Self {
        HksParams {
            times: None,
            count: 100,
        }
    }
}

/// The diffusion times [`hks`] uses for these pairs.
pub fn hks_times(pairs: &EigenPairs, params: &HksParams) -> Result<Vec<f64>, SpectralError> {
    if let Some(t) = &params.times {
        if t.is_empty() || t.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
            return Err(SpectralError::InvalidParameter(
                "HKS times must be positive and finite".into(),
            ));
        }
        return Ok(t.clone());
    }
    if params.count == 0 {
        return Err(SpectralError::InvalidParameter(
            "HKS count must be at least 1".into(),
        ));
    }
    let (l2, lk) = nonzero_range(pairs)?;
    let c = 4.0 * std::f64::consts::LN_10;
    Ok(logspace(c / lk, c / l2, params.count))
}

/// Heat kernel signature, `n x m` row-major.
pub fn hks(pairs: &EigenPairs, params: &HksParams) -> Result<Vec<f64>, SpectralError> {
    let times = hks_times(pairs, params)?;
    let f = Mat::<f64>::from_fn(pairs.k(), times.len(), |i, c| {
        (-pairs.values[i].max(0.0) * times[c]).exp()
    });
    Ok(spectral_filter(pairs, &f))
}

/// Parameters of [`sihks`].
#[derive(Debug, Clone, PartialEq)]
pub struct SihksParams {
    /// Log-spaced diffusion times `alpha^tau`; `None` uses the default HKS grid with `count`.
    pub times: Option<Vec<f64>>,
    /// Number of default times.
    pub count: usize,
    /// Number of DFT magnitudes kept, from DC up (BK10 / SHREC'15: 6).
    pub frequencies: usize,
}

impl Default for SihksParams {
    fn default() -> Self {
        SihksParams {
            times: None,
            count: 100,
            frequencies: 6,
        }
    }
}

/// BK10's grid: `t = alpha^tau` for `tau = tau_min, tau_min + step, ..., tau_max`.
pub fn bk10_times(alpha: f64, tau_min: f64, tau_max: f64, step: f64) -> Vec<f64> {
    let count = ((tau_max - tau_min) / step).round().max(0.0) as usize + 1;
    (0..count)
        .map(|j| alpha.powf(tau_min + step * j as f64))
        .collect()
}

/// The number of the lowest pairs SI-HKS uses on an `n`-vertex mesh with `k` computed pairs:
/// `min(k, max(n / 4, 2))` (see the module doc).
pub fn sihks_pair_count(n: usize, k: usize) -> usize {
    k.min((n / 4).max(2))
}

/// `pairs` cut to their lowest [`sihks_pair_count`] pairs, borrowed when nothing is cut.
pub fn sihks_pairs(pairs: &EigenPairs) -> std::borrow::Cow<'_, EigenPairs> {
    let keep = sihks_pair_count(pairs.n, pairs.k());
    if keep >= pairs.k() {
        return std::borrow::Cow::Borrowed(pairs);
    }
    let mut cut = pairs.clone();
    cut.truncate(keep);
    std::borrow::Cow::Owned(cut)
}

/// Scale-invariant HKS, `n x frequencies` row-major, from the lowest [`sihks_pair_count`] pairs.
pub fn sihks(pairs: &EigenPairs, params: &SihksParams) -> Result<Vec<f64>, SpectralError> {
    let pairs = &*sihks_pairs(pairs);
    let hp = HksParams {
        times: params.times.clone(),
        count: params.count,
    };
    let times = hks_times(pairs, &hp)?;
    let m = times.len();
    if m < 2 || params.frequencies == 0 || params.frequencies > m - 1 {
        return Err(SpectralError::InvalidParameter(format!(
            "SI-HKS needs at least 2 times and 1..={} frequencies (got {m} times, {} frequencies)",
            m.saturating_sub(1),
            params.frequencies
        )));
    }
    let h = hks(pairs, &hp)?;
    Ok(sihks_from_hks(&h, m, params.frequencies))
}

/// SI-HKS from an HKS already computed on the log-spaced grid (`n x m` row-major), for callers
/// that need both signatures: `frequencies` must be in `1..m` ([`sihks`] checks it).
pub fn sihks_from_hks(h: &[f64], m: usize, frequencies: usize) -> Vec<f64> {
    // After faer's AVX-512 kernels (the HKS product) each legacy-SSE instruction of the default
    // build pays a dirty-upper-state penalty: `ln` took about 270 ns instead of 8 ns per call,
    // and SI-HKS 0.27 s instead of 0.016 s on a 10K-vertex mesh (see `nonrigid_mesh::simd`).
    nonrigid_mesh::simd::with_avx2(
        #[inline(always)]
        || sihks_from_hks_impl(h, m, frequencies),
    )
}

#[inline(always)]
fn sihks_from_hks_impl(h: &[f64], m: usize, frequencies: usize) -> Vec<f64> {
    let nf = frequencies;
    let d = m - 1;
    let mut out = Vec::with_capacity(h.len() / m * nf);
    let tiny = f64::MIN_POSITIVE;
    // The DFT's twiddle factors, once for all vertices: trigonometry per vertex was 95% of the
    // signature's cost.
    let (cos_table, sin_table): (Vec<f64>, Vec<f64>) = (0..nf * d)
        .map(|fj| {
            let (f, j) = (fj / d, fj % d);
            let a = -std::f64::consts::TAU * (f * j) as f64 / d as f64;
            (a.cos(), a.sin())
        })
        .unzip();
    let mut log_row = vec![0.0; m];
    let mut diff = vec![0.0; d];
    for row in h.chunks(m) {
        for (l, x) in log_row.iter_mut().zip(row) {
            *l = x.max(tiny).ln();
        }
        for (j, x) in diff.iter_mut().enumerate() {
            *x = log_row[j + 1] - log_row[j];
        }
        for f in 0..nf {
            let (cs, sn) = (&cos_table[f * d..][..d], &sin_table[f * d..][..d]);
            let (mut re, mut im) = (0.0, 0.0);
            for ((x, c), s) in diff.iter().zip(cs).zip(sn) {
                re += x * c;
                im += x * s;
            }
            out.push((re * re + im * im).sqrt());
        }
    }
    out
}

/// Parameters of [`wks`].
#[derive(Debug, Clone, PartialEq)]
pub struct WksParams {
    /// Number of energies (100).
    pub count: usize,
    /// The variance factor: `sigma = variance * (e_2 - e_1)` (Aubry's code: 6).
    pub variance: f64,
}

impl Default for WksParams {
    fn default() -> Self {
        WksParams {
            count: 100,
            variance: 6.0,
        }
    }
}

/// Wave kernel signature on the area-normalised spectrum, `n x count` row-major.
pub fn wks(pairs: &EigenPairs, params: &WksParams) -> Result<Vec<f64>, SpectralError> {
    if params.count < 2 || !(params.variance > 0.0) {
        return Err(SpectralError::InvalidParameter(format!(
            "WKS needs count >= 2 and variance > 0 (got {}, {})",
            params.count, params.variance
        )));
    }
    nonzero_range(pairs)?;
    let area = pairs.total_area();
    // Area normalisation (M / A): lambda' = A lambda, phi'^2 = A phi^2.
    let logl: Vec<f64> = pairs
        .values
        .iter()
        .map(|&l| (l.abs() * area).max(1e-6).ln())
        .collect();
    let z = pairs.num_zero();
    let lo = logl[z];
    let hi = logl.iter().copied().fold(f64::MIN, f64::max) / 1.02;
    let m = params.count;
    let e: Vec<f64> = (0..m)
        .map(|j| lo + (hi - lo) * j as f64 / (m - 1) as f64)
        .collect();
    let sigma = params.variance * (e[1] - e[0]).abs().max(1e-12);
    let mut f = Mat::<f64>::from_fn(pairs.k(), m, |i, c| {
        (-(e[c] - logl[i]).powi(2) / (2.0 * sigma * sigma)).exp()
    });
    for c in 0..m {
        let s: f64 = (0..pairs.k()).map(|i| f[(i, c)]).sum();
        let scale = if s > 0.0 { area / s } else { 0.0 };
        for i in 0..pairs.k() {
            f[(i, c)] *= scale;
        }
    }
    Ok(spectral_filter(pairs, &f))
}

/// Shape-DNA: the first `count` non-zero eigenvalues times the total area (fewer if fewer exist).
pub fn shape_dna(pairs: &EigenPairs, area: f64, count: usize) -> Vec<f64> {
    let z = pairs.num_zero();
    pairs.values[z..]
        .iter()
        .take(count)
        .map(|l| l * area)
        .collect()
}

/// The SGWT toolbox's abspline3 wavelet kernel (alpha = beta = 2, t1 = 1, t2 = 2).
pub fn sgws_g(x: f64) -> f64 {
    if x < 1.0 {
        x * x
    } else if x < 2.0 {
        -5.0 + 11.0 * x - 6.0 * x * x + x * x * x
    } else {
        4.0 / (x * x)
    }
}

/// `max over [1, 2] of g`, reached at `x = 2 - 1/sqrt(3)` (about 1.38490).
pub fn sgws_gamma() -> f64 {
    sgws_g(2.0 - 1.0 / 3f64.sqrt())
}

/// The scaling (low-pass) kernel `h(x) = gamma exp(-(x / (0.6 lambda_min))^4)`.
pub fn sgws_h(x: f64, lambda_min: f64) -> f64 {
    sgws_gamma() * (-(x / (0.6 * lambda_min)).powi(4)).exp()
}

/// The wavelet scales for `j` scales: `exp(linspace(log(2/lambda_min), log(1/lambda_max), j))`,
/// with MATLAB's `linspace` convention that one point is the end point.
pub fn sgws_scales(lambda_max: f64, lambda_min: f64, j: usize) -> Vec<f64> {
    let (a, b) = ((2.0 / lambda_min).ln(), (1.0 / lambda_max).ln());
    if j == 1 {
        return vec![b.exp()];
    }
    (0..j)
        .map(|i| (a + (b - a) * i as f64 / (j - 1) as f64).exp())
        .collect()
}

/// Parameters of [`sgws`].
#[derive(Debug, Clone, PartialEq)]
pub struct SgwsParams {
    /// Resolution level `R`: resolutions `J = 1..=R` are concatenated, `sum (J + 1)` columns
    /// (SHREC'15 SG: 2, giving 5).
    pub level: usize,
    /// `lambda_min = lambda_max / lowpass_factor` (the toolbox's `lpfactor`, 20).
    pub lowpass_factor: f64,
}

impl Default for SgwsParams {
    fn default() -> Self {
        SgwsParams {
            level: 2,
            lowpass_factor: 20.0,
        }
    }
}

/// Spectral graph wavelet signature, `n x D` row-major with `D = sum_{J=1..level} (J + 1)`.
pub fn sgws(pairs: &EigenPairs, params: &SgwsParams) -> Result<Vec<f64>, SpectralError> {
    if params.level == 0 || !(params.lowpass_factor > 1.0) {
        return Err(SpectralError::InvalidParameter(format!(
            "SGWS needs level >= 1 and lowpass_factor > 1 (got {}, {})",
            params.level, params.lowpass_factor
        )));
    }
    let (_, lmax) = nonzero_range(pairs)?;
    let lmin = lmax / params.lowpass_factor;
    // Column kernels: for each J, [h, g(s_1 .), ..., g(s_J .)].
    let mut kernels: Vec<Box<dyn Fn(f64) -> f64>> = Vec::new();
    for j in 1..=params.level {
        kernels.push(Box::new(move |x| sgws_h(x, lmin)));
        for s in sgws_scales(lmax, lmin, j) {
            kernels.push(Box::new(move |x| sgws_g(s * x)));
        }
    }
    let f = Mat::<f64>::from_fn(pairs.k(), kernels.len(), |i, c| {
        kernels[c](pairs.values[i].max(0.0))
    });
    Ok(spectral_filter(pairs, &f))
}
