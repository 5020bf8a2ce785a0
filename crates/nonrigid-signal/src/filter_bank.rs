//! The Morlet filter bank of the 1-D scattering transform, sampled in the Fourier domain.
//!
//! A Morlet wavelet of centre frequency `xi` and bandwidth `sigma` (both in cycles per sample) is
//! a Gabor filter made zero-mean: `psi_hat(w) = g(w - xi) - kappa g(w)` with the Gaussian
//! `g(w) = exp(-w^2 / (2 sigma^2))` and `kappa = g(xi) / g(0)`, so `psi_hat(0) = 0` (Anden and Mallat
//! 2014, "Deep scattering spectrum", section II.B). The low-pass `phi` is the Gaussian alone. The
//! construction follows Kymatio 0.3 (`kymatio/scattering1d/filter_bank.py`) step for step, so that
//! our coefficients can be checked against it:
//!
//! * Sampling: the continuous Gaussians are evaluated on `P` periods of the frequency axis on each
//!   side of the origin and periodised (averaged over the `2P - 1` periods), with
//!   `P = min(ceil(sqrt(-2 sigma^2 ln 1e-7) + 1), 5)` ([`adaptive_periods`]), so that the sampled
//!   filter is the DFT of the sampled (aliased) continuous wavelet up to `1e-7`.
//! * Normalisation: every filter is scaled to unit `l1` norm in time. For a positive Gaussian
//!   envelope this puts the peak of `|psi_hat|` (and `phi_hat(0)`) at 1.
//! * Frequencies ([`wavelet_specs`]): the first wavelet is centred at
//!   `xi_max = max(1 / (1 + 2^(3/Q)), 0.35)` ([`xi_max`]); each next one is `2^(1/Q)` lower with a
//!   bandwidth `sigma = xi (1 - 2^(-1/Q)) / (1 + 2^(-1/Q)) / sqrt(2 ln(1/r))` ([`sigma_psi`], with
//!   `r = 1/sqrt(2)`: neighbouring filters cross at `r` of their peak), a constant-Q bank that stops
//!   when `sigma` would fall below `sigma_min = sigma0 / 2^J` (`sigma0 = 0.1`). Below that "elbow"
//!   `Q - 1` filters of bandwidth `sigma_min` are spaced linearly down to zero frequency, so the
//!   low frequencies are covered at the resolution of the window.
//! * The low-pass has bandwidth `sigma0 / T` for an averaging window of `T` samples.
//! * Subsampling ([`max_dyadic_subsampling`]): a wavelet output may be subsampled by `2^j` with
//!   `j = floor(-log2(min(xi + alpha sigma, 1/2))) - 1`, `alpha = 5`: the band `xi + 5 sigma` stays
//!   below the Nyquist frequency of the subsampled signal.
//!
//! Energy: the Littlewood-Paley sum `A(w) = |phi_hat(w)|^2 + 1/2 sum (|psi_hat(w)|^2 +
//! |psi_hat(-w)|^2)` ([`littlewood_paley`]) bounds the energy of the wavelet transform of a real
//! signal: `||x * phi||^2 + sum ||x * psi||^2 = sum_w A(w) |x_hat(w)|^2`. Anden and Mallat (eq. 9)
//! ask for `1 - a <= A(w) <= 1`; the upper bound (a non-expansive transform, hence a
//! non-expansive scattering) holds for this bank, while the lower bound is loose: with `r = 1/sqrt 2`
//! the sum dips to about 0.15 between the low-pass and the first linear filters and is small
//! above `xi_max`. Kymatio does not renormalise the bank to a tight frame; neither do we.
//!
//! Hand-written on `rustfft` because no maintained Rust crate builds this bank (Kymatio and
//! ScatNet are Python and MATLAB).

use crate::SignalError;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

/// Kymatio's `sigma0`: the low-pass of a window of `T` samples has bandwidth `SIGMA0 / T`.
pub const SIGMA0: f64 = 0.1;
/// Kymatio's `alpha`: how many bandwidths above its centre a wavelet's band is taken to end.
pub const ALPHA: f64 = 5.0;
/// Kymatio's `r_psi`: the height (relative to the peak) at which neighbouring wavelets cross.
pub const R_PSI: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// Truncation level of the Gaussian tails when choosing the number of periods to fold.
const PERIOD_EPS: f64 = 1e-7;
/// Most periods folded on each side of the origin.
const MAX_PERIODS: usize = 5;

/// Centre frequency, bandwidth and largest safe subsampling exponent of one wavelet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WaveletSpec {
    /// Centre frequency in cycles per sample.
    pub xi: f64,
    /// Gaussian bandwidth in cycles per sample.
    pub sigma: f64,
    /// The output may be subsampled by `2^j`.
    pub j: usize,
}

/// A filter sampled on the DFT grid at the full length and at coarser dyadic lengths.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledFilter {
    /// Centre frequency, bandwidth and subsampling exponent (`xi = 0` for the low-pass).
    pub spec: WaveletSpec,
    /// `levels[k]` is the filter at length `N / 2^k` (the full-length one periodised `2^k` times,
    /// i.e. the DFT of the filter subsampled by `2^k` in time).
    pub levels: Vec<Vec<f64>>,
}

/// The three filter families of a second-order scattering transform at one padded length.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterBank {
    /// Length of the (padded) signals the filters apply to.
    pub len: usize,
    /// The low-pass; `spec.j` is `floor(log2 T)`.
    pub phi: SampledFilter,
    /// First-order wavelets, high to low frequency (level 0 only).
    pub psi1: Vec<SampledFilter>,
    /// Second-order wavelets, high to low frequency, with the levels the transform needs.
    pub psi2: Vec<SampledFilter>,
}

/// Number of periods `P` folded on each side of the origin for bandwidth `sigma`.
pub fn adaptive_periods(sigma: f64) -> usize {
    let reach = (-2.0 * sigma * sigma * PERIOD_EPS.ln()).sqrt();
    ((reach + 1.0).ceil() as usize).min(MAX_PERIODS)
}

/// Averages `h` over `nperiods` consecutive blocks: the DFT of the signal subsampled by
/// `nperiods` in time, when `h` is a DFT. `h.len()` must be a multiple of `nperiods`.
pub fn periodize(h: &[f64], nperiods: usize) -> Vec<f64> {
    let n = h.len() / nperiods;
    let mut out = vec![0.0; n];
    for block in h.chunks_exact(n) {
        out.iter_mut().zip(block).for_each(|(o, &v)| *o += v);
    }
    out.iter_mut().for_each(|o| *o /= nperiods as f64);
    out
}

/// `sum_t |h(t)|` for the inverse DFT `h` (normalised by `1/N`) of the real spectrum `h_f`.
fn time_l1_norm(h_f: &[f64], planner: &mut FftPlanner<f64>) -> f64 {
    let mut buf: Vec<Complex64> = h_f.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    planner.plan_fft_inverse(buf.len()).process(&mut buf);
    buf.iter().map(|c| c.norm()).sum::<f64>() / h_f.len() as f64
}

/// The periodised Gaussian `exp(-(w - centre)^2 / (2 sigma^2))` on the length-`n` DFT grid,
/// folded over `2 periods - 1` periods.
fn folded_gaussian(n: usize, centre: f64, sigma: f64, periods: usize) -> Vec<f64> {
    let folds = 2 * periods - 1;
    let mut out = vec![0.0; n];
    let first = (1 - periods as i64) * n as i64;
    // Beyond this distance from the centre exp(-d^2 / (2 sigma^2)) underflows to exactly 0, so
    // skipping those samples changes no bit of the result.
    let reach = (2.0 * 746.0f64).sqrt() * sigma;
    for fold in 0..folds as i64 {
        let offset = first + fold * n as i64;
        let lo = ((centre - reach) * n as f64).floor() as i64 - offset;
        let hi = ((centre + reach) * n as f64).ceil() as i64 - offset;
        let (lo, hi) = (
            lo.clamp(0, n as i64) as usize,
            hi.clamp(0, n as i64 - 1) as usize,
        );
        for (i, o) in out.iter_mut().enumerate().take(hi + 1).skip(lo) {
            let w = (offset + i as i64) as f64 / n as f64;
            *o += (-(w - centre) * (w - centre) / (2.0 * sigma * sigma)).exp();
        }
    }
    out.iter_mut().for_each(|o| *o /= folds as f64);
    out
}

/// Morlet wavelet (`xi > 0`) or Gaussian low-pass (`xi = None`) on the length-`n` DFT grid,
/// `l1`-normalised in time.
fn morlet_or_gaussian(
    n: usize,
    xi: Option<f64>,
    sigma: f64,
    planner: &mut FftPlanner<f64>,
) -> Vec<f64> {
    let periods = adaptive_periods(sigma);
    let low = folded_gaussian(n, 0.0, sigma, periods);
    let mut filter = match xi {
        Some(xi) => {
            let gabor = folded_gaussian(n, xi, sigma, periods);
            let kappa = gabor[0] / low[0];
            gabor.iter().zip(&low).map(|(g, l)| g - kappa * l).collect()
        }
        None => low,
    };
    let l1 = time_l1_norm(&filter, planner);
    filter.iter_mut().for_each(|v| *v /= l1);
    filter
}

/// The Morlet wavelet of centre `xi` and bandwidth `sigma` on the length-`n` DFT grid
/// (zero mean, unit `l1` norm in time).
pub fn morlet(n: usize, xi: f64, sigma: f64) -> Vec<f64> {
    morlet_or_gaussian(n, Some(xi), sigma, &mut FftPlanner::new())
}

/// The Gaussian low-pass of bandwidth `sigma` on the length-`n` DFT grid (unit `l1` norm in time).
pub fn gaussian(n: usize, sigma: f64) -> Vec<f64> {
    morlet_or_gaussian(n, None, sigma, &mut FftPlanner::new())
}

/// Bandwidth of a wavelet centred at `xi` in a bank of `q` wavelets per octave whose
/// neighbours cross at height `r`.
pub fn sigma_psi(xi: f64, q: usize, r: f64) -> f64 {
    let factor = 1.0 / 2f64.powf(1.0 / q as f64);
    xi * (1.0 - factor) / (1.0 + factor) / (2.0 * (1.0 / r).ln()).sqrt()
}

/// Centre frequency of the highest wavelet of a bank with `q` wavelets per octave.
pub fn xi_max(q: usize) -> f64 {
    (1.0 / (1.0 + 2f64.powf(3.0 / q as f64))).max(0.35)
}

/// Largest `j` such that a wavelet `(xi, sigma)` may be subsampled by `2^j` without aliasing
/// its band `xi + alpha sigma`.
pub fn max_dyadic_subsampling(xi: f64, sigma: f64, alpha: f64) -> usize {
    let upper = (xi + alpha * sigma).min(0.5);
    ((-upper.log2()).floor() - 1.0).max(0.0) as usize
}

/// The wavelets of a bank with `q` per octave down to bandwidth `sigma_min`: constant-Q filters,
/// then `q - 1` linearly spaced ones of bandwidth `sigma_min` (see the module doc).
pub fn wavelet_specs(sigma_min: f64, q: usize, alpha: f64, r: f64) -> Vec<WaveletSpec> {
    let step = 2f64.powf(1.0 / q as f64);
    let top = xi_max(q);
    let top_sigma = sigma_psi(top, q, r);
    let mut xis = Vec::new();
    let mut sigmas = Vec::new();
    let elbow = if top_sigma <= sigma_min {
        top_sigma
    } else {
        xis.push(top);
        sigmas.push(top_sigma);
        while sigmas[sigmas.len() - 1] > sigma_min * step {
            let (x, s) = (xis[xis.len() - 1] / step, sigmas[sigmas.len() - 1] / step);
            xis.push(x);
            sigmas.push(s);
        }
        xis[xis.len() - 1]
    };
    for i in 1..q {
        xis.push(elbow - i as f64 / q as f64 * elbow);
        sigmas.push(sigma_min);
    }
    xis.into_iter()
        .zip(sigmas)
        .map(|(xi, sigma)| WaveletSpec {
            xi,
            sigma,
            j: max_dyadic_subsampling(xi, sigma, alpha),
        })
        .collect()
}

/// Half-width (in samples) beyond which the filter `h_f` keeps at most `criterion` of
/// `l1` mass in time on one side: the smallest `k` with `sum_{k <= t < N/2} |h(t)| <= criterion`,
/// plus one; `N/2` when no such `k` exists.
pub fn temporal_support(h_f: &[f64], criterion: f64) -> usize {
    let n = h_f.len();
    let mut buf: Vec<Complex64> = h_f.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    FftPlanner::new().plan_fft_inverse(n).process(&mut buf);
    let half = n / 2;
    let mut tail = 0.0;
    let mut residual = vec![0.0; half];
    for t in (0..half).rev() {
        tail += buf[t].norm() / n as f64;
        residual[t] = tail;
    }
    residual
        .iter()
        .position(|&r| r <= criterion)
        .map_or(half, |k| k + 1)
}

/// `floor(log2 x)` for `x >= 1`.
pub(crate) fn floor_log2(x: usize) -> usize {
    (usize::BITS - 1 - x.leading_zeros()) as usize
}

/// The filter bank of a scattering transform on signals of (padded, power-of-two) length `len`
/// with `J` octaves, `q = (Q1, Q2)` wavelets per octave at the two orders and window `t`.
pub fn scattering_filter_bank(
    len: usize,
    j: usize,
    q: (usize, usize),
    t: usize,
) -> Result<FilterBank, SignalError> {
    if !len.is_power_of_two() {
        return Err(SignalError::InvalidParameter(format!(
            "filter length {len} must be a power of two"
        )));
    }
    if q.0 == 0 || q.1 == 0 {
        return Err(SignalError::InvalidParameter(format!(
            "wavelets per octave must be at least 1, got {q:?}"
        )));
    }
    if t == 0 || t > len {
        return Err(SignalError::InvalidParameter(format!(
            "window T = {t} must lie in 1..={len}"
        )));
    }
    if j > 62 {
        return Err(SignalError::InvalidParameter(format!(
            "J = {j} is too large"
        )));
    }
    let mut planner = FftPlanner::new();
    let sigma_min = SIGMA0 / 2f64.powi(j as i32);
    let specs1 = wavelet_specs(sigma_min, q.0, ALPHA, R_PSI);
    let specs2 = wavelet_specs(sigma_min, q.1, ALPHA, R_PSI);
    let log2_len = floor_log2(len);
    let psi2 = specs2
        .iter()
        .map(|s2| {
            let deepest = specs1
                .iter()
                .filter(|s1| s2.j > s1.j)
                .map(|s1| s1.j)
                .max()
                .unwrap_or(0)
                .min(log2_len);
            let base = morlet_or_gaussian(len, Some(s2.xi), s2.sigma, &mut planner);
            SampledFilter {
                spec: *s2,
                levels: dyadic_levels(base, deepest),
            }
        })
        .collect();
    let psi1 = specs1
        .iter()
        .map(|s1| SampledFilter {
            spec: *s1,
            levels: vec![morlet_or_gaussian(len, Some(s1.xi), s1.sigma, &mut planner)],
        })
        .collect();
    let log2_t = floor_log2(t);
    let deepest_phi = specs1
        .iter()
        .chain(&specs2)
        .map(|s| s.j)
        .max()
        .unwrap_or(0)
        .min(log2_t)
        .min(log2_len);
    let sigma_low = SIGMA0 / t as f64;
    let phi = SampledFilter {
        spec: WaveletSpec {
            xi: 0.0,
            sigma: sigma_low,
            j: log2_t,
        },
        levels: dyadic_levels(
            morlet_or_gaussian(len, None, sigma_low, &mut planner),
            deepest_phi,
        ),
    };
    Ok(FilterBank {
        len,
        phi,
        psi1,
        psi2,
    })
}

/// `[h, periodize(h, 2), ..., periodize(h, 2^deepest)]`.
fn dyadic_levels(h: Vec<f64>, deepest: usize) -> Vec<Vec<f64>> {
    let mut levels = Vec::with_capacity(deepest + 1);
    for level in 1..=deepest {
        let coarse = periodize(&h, 1 << level);
        levels.push(coarse);
    }
    levels.insert(0, h);
    levels
}

/// The Littlewood-Paley sum `|phi_hat(w)|^2 + 1/2 sum (|psi_hat(w)|^2 + |psi_hat(-w)|^2)` at
/// every DFT frequency `w`, for filters sampled on the same grid as `phi`.
pub fn littlewood_paley(phi: &[f64], wavelets: &[&[f64]]) -> Vec<f64> {
    let n = phi.len();
    (0..n)
        .map(|k| {
            let mirror = (n - k) % n;
            phi[k] * phi[k]
                + 0.5
                    * wavelets
                        .iter()
                        .map(|w| w[k] * w[k] + w[mirror] * w[mirror])
                        .sum::<f64>()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodize_is_subsampling_in_time() {
        let n = 64;
        let x: Vec<f64> = (0..n).map(|t| ((t * t) % 7) as f64 - 3.0).collect();
        let mut spec: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        FftPlanner::new().plan_fft_forward(n).process(&mut spec);
        for per in [2, 4, 8] {
            let m = n / per;
            let mut folded = vec![Complex64::new(0.0, 0.0); m];
            for (i, c) in spec.iter().enumerate() {
                folded[i % m] += c / per as f64;
            }
            FftPlanner::new().plan_fft_inverse(m).process(&mut folded);
            for (i, c) in folded.iter().enumerate() {
                assert!((c.re / m as f64 - x[i * per]).abs() < 1e-12);
            }
            // The real-valued periodize agrees with the complex fold on a real spectrum.
            let re: Vec<f64> = spec.iter().map(|c| c.re).collect();
            let p = periodize(&re, per);
            for i in 0..m {
                let expect: f64 = (0..per).map(|b| re[b * m + i]).sum::<f64>() / per as f64;
                assert!((p[i] - expect).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn morlet_has_zero_mean_unit_peak_and_peaks_at_xi() {
        let n = 4096;
        for q in [1, 8] {
            let xi = xi_max(q) / 4.0;
            let sigma = sigma_psi(xi, q, R_PSI);
            let psi = morlet(n, xi, sigma);
            assert!(psi[0].abs() < 1e-12, "psi_hat(0) = {}", psi[0]);
            let (k, peak) = psi.iter().enumerate().fold((0, 0.0f64), |a, (i, &v)| {
                if v.abs() > a.1 {
                    (i, v.abs())
                } else {
                    a
                }
            });
            assert!((k as f64 / n as f64 - xi).abs() < 2.0 / n as f64);
            // Unit l1 norm in time of a (nearly) positive envelope: peak 1.
            assert!((peak - 1.0).abs() < 1e-3, "peak {peak}");
        }
    }

    #[test]
    fn gaussian_is_symmetric_with_unit_dc() {
        let g = gaussian(1024, 0.1 / 64.0);
        assert!((g[0] - 1.0).abs() < 1e-9);
        for k in 1..512 {
            assert!((g[k] - g[1024 - k]).abs() < 1e-12);
        }
    }

    #[test]
    fn sigma_psi_makes_neighbours_cross_at_r() {
        // Two neighbouring Gaussians, centres a factor 2^(1/Q) apart, meet at height r.
        for q in [1, 2, 8, 16] {
            let xi = 0.2;
            let xi2 = xi / 2f64.powf(1.0 / q as f64);
            let (s, s2) = (sigma_psi(xi, q, R_PSI), sigma_psi(xi2, q, R_PSI));
            // Crossing point: (xi - w) / s = (w - xi2) / s2.
            let w = (xi * s2 + xi2 * s) / (s + s2);
            let height = (-(xi - w).powi(2) / (2.0 * s * s)).exp();
            assert!((height - R_PSI).abs() < 1e-12, "q {q}: {height}");
        }
    }

    #[test]
    fn specs_are_decreasing_and_respect_sigma_min() {
        let sigma_min = SIGMA0 / 256.0;
        let specs = wavelet_specs(sigma_min, 8, ALPHA, R_PSI);
        assert!(specs.windows(2).all(|w| w[1].xi < w[0].xi));
        assert!(specs.iter().all(|s| s.sigma >= sigma_min * (1.0 - 1e-12)));
        // The last q - 1 are the linear filters at sigma_min, ending one step above zero.
        let tail = &specs[specs.len() - 7..];
        assert!(tail.iter().all(|s| s.sigma == sigma_min));
        let elbow = specs[specs.len() - 8].xi;
        assert!((tail[6].xi - elbow / 8.0).abs() < 1e-15);
    }

    #[test]
    fn subsampling_exponent_keeps_the_band_below_nyquist() {
        for (xi, sigma) in [(0.35, 0.01), (0.05, 0.004), (0.001, 0.0004)] {
            let j = max_dyadic_subsampling(xi, sigma, ALPHA);
            let band = xi + ALPHA * sigma;
            // Below the Nyquist frequency after subsampling by 2^j, above it after 2^(j+1).
            assert!(band <= 0.5 / 2f64.powi(j as i32) + 1e-15);
            assert!(band > 0.5 / 2f64.powi(j as i32 + 1));
        }
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(scattering_filter_bank(1000, 4, (8, 1), 16).is_err());
        assert!(scattering_filter_bank(1024, 4, (0, 1), 16).is_err());
        assert!(scattering_filter_bank(1024, 4, (8, 1), 0).is_err());
        assert!(scattering_filter_bank(1024, 4, (8, 1), 2048).is_err());
    }
}
