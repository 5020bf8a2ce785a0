//! The 1-D wavelet scattering transform up to order 2 (Mallat 2012, "Group invariant scattering";
//! Anden and Mallat 2014, "Deep scattering spectrum", eqs. 6, 10 and 18).
//!
//! With the Morlet bank of [`crate::filter_bank`] and the low-pass `phi_T` of a window of `T`
//! samples, the coefficients of a signal `x` are
//!
//! * order 0: `S0 x = x * phi_T`,
//! * order 1: `S1 x(l1) = |x * psi_l1| * phi_T` for every first-order wavelet `l1` (Q1 per octave),
//! * order 2: `S2 x(l1, l2) = ||x * psi_l1| * psi_l2| * phi_T` for the second-order wavelets `l2`
//!   (Q2 per octave) with `j(l2) > j(l1)`: a second wavelet whose band lies above the first
//!   modulus's carries almost no energy, so those paths are skipped.
//!
//! each sampled every `2^(floor(log2 T) - oversampling)` samples. The computation is Kymatio 0.3's
//! (`kymatio/scattering1d/core/scattering1d.py` with its frontend's padding), reproduced so that
//! the two agree to rounding:
//!
//! * the signal is padded by reflection (mirror without repeating the edge sample) to
//!   `2^J_pad` samples, `J_pad = min(ceil(log2(N + 6 s)), floor(log2(3N - 2)))` with `s` the
//!   half-support of `phi_T` ([`crate::filter_bank::temporal_support`] at `1e-3`); the output is
//!   cut back to the frames of the original signal;
//! * every convolution is a product of DFTs; after a wavelet `psi` the product is folded to length
//!   `N / 2^k` (subsampling by `2^k` in time, `k = min(j, log2 T) - oversampling`) before the inverse
//!   DFT, so the deeper paths run on short signals;
//! * the low-pass of a signal already subsampled by `2^k` uses `phi` periodised `2^k` times.
//!
//! The output is a [`Scattering`]: a `paths x frames` array in Kymatio's order (order 0, then
//! all first-order paths high to low frequency, then the second-order ones by `l1` then `l2`).

use crate::filter_bank::{floor_log2, scattering_filter_bank, temporal_support, FilterBank};
use crate::SignalError;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Parameters of a [`Scattering1d`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ScatteringOptions {
    /// Octaves `J` of the wavelet banks: the lowest constant-Q wavelet has bandwidth
    /// `0.1 / 2^J` cycles per sample.
    pub j: usize,
    /// First-order wavelets per octave `Q1`.
    pub q1: usize,
    /// Second-order wavelets per octave `Q2`.
    pub q2: usize,
    /// Averaging window `T` in samples (the low-pass has bandwidth `0.1 / T`).
    pub t: usize,
    /// 1 or 2.
    pub max_order: usize,
    /// Frames every `2^(floor(log2 T) - oversampling)` samples.
    pub oversampling: usize,
}

impl ScatteringOptions {
    /// The audio defaults for a window of `t` samples: `Q = (8, 1)`, `J = floor(log2 T)`
    /// (wavelets down to the bandwidth of the window, Kymatio's default), order 2, frames every
    /// `T` samples.
    pub fn for_window(t: usize) -> Self {
        ScatteringOptions {
            j: floor_log2(t.max(1)),
            q1: 8,
            q2: 1,
            t,
            max_order: 2,
            oversampling: 0,
        }
    }
}

/// One scattering path: which wavelets were applied, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Path {
    /// `x * phi`.
    Zeroth,
    /// `|x * psi1[n1]| * phi`.
    First(usize),
    /// `||x * psi1[n1]| * psi2[n2]| * phi`.
    Second(usize, usize),
}

impl Path {
    /// 0, 1 or 2.
    pub fn order(&self) -> usize {
        match self {
            Path::Zeroth => 0,
            Path::First(_) => 1,
            Path::Second(..) => 2,
        }
    }
}

/// Scattering coefficients of one signal: `values[p * frames + f]` is path `paths[p]` at frame `f`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scattering {
    /// The paths, in Kymatio's order (see the module doc).
    pub paths: Vec<Path>,
    /// Frames per path.
    pub frames: usize,
    /// `paths.len() x frames`, row-major.
    pub values: Vec<f64>,
}

impl Scattering {
    /// The frames of path index `p`.
    pub fn path(&self, p: usize) -> &[f64] {
        &self.values[p * self.frames..(p + 1) * self.frames]
    }
}

/// A scattering transform built once for signals of one length (filters and FFT plans).
pub struct Scattering1d {
    input_len: usize,
    options: ScatteringOptions,
    log2_t: usize,
    bank: FilterBank,
    pad_left: usize,
    /// `ind_start[k]..ind_end[k]`: the original signal's samples after subsampling by `2^k`.
    ind_start: Vec<usize>,
    ind_end: Vec<usize>,
    /// Forward and inverse plans at length `bank.len >> k`, indexed by `k`.
    forward: Vec<Arc<dyn Fft<f64>>>,
    inverse: Vec<Arc<dyn Fft<f64>>>,
    paths: Vec<Path>,
}

impl std::fmt::Debug for Scattering1d {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scattering1d")
            .field("input_len", &self.input_len)
            .field("options", &self.options)
            .field("padded_len", &self.bank.len)
            .field("paths", &self.paths.len())
            .finish()
    }
}

/// Smallest `p` with `2^p >= x` (`x >= 1`).
fn ceil_log2(x: usize) -> usize {
    floor_log2(x) + usize::from(!x.is_power_of_two())
}

impl Scattering1d {
    /// Builds the filters and plans for signals of `input_len` samples.
    pub fn new(input_len: usize, options: ScatteringOptions) -> Result<Self, SignalError> {
        let o = options;
        if input_len < 2 {
            return Err(SignalError::InvalidParameter(format!(
                "signal length {input_len} must be at least 2"
            )));
        }
        if o.t == 0 || o.t > input_len {
            return Err(SignalError::InvalidParameter(format!(
                "window T = {} must lie in 1..={input_len} (the signal length)",
                o.t
            )));
        }
        if !(1..=2).contains(&o.max_order) {
            return Err(SignalError::InvalidParameter(format!(
                "max_order = {} must be 1 or 2",
                o.max_order
            )));
        }
        if o.q1 == 0 || o.q2 == 0 {
            return Err(SignalError::InvalidParameter(format!(
                "wavelets per octave must be at least 1, got Q = ({}, {})",
                o.q1, o.q2
            )));
        }
        let log2_t = floor_log2(o.t);
        let phi_at_input =
            crate::filter_bank::gaussian(input_len, crate::filter_bank::SIGMA0 / o.t as f64);
        let min_to_pad = 3 * temporal_support(&phi_at_input, 1e-3);
        let j_pad = ceil_log2(input_len + 2 * min_to_pad).min(floor_log2(3 * input_len - 2));
        let padded = 1usize << j_pad;
        let pad_left = (padded - input_len) / 2;
        let bank = scattering_filter_bank(padded, o.j, (o.q1, o.q2), o.t)?;
        let levels = log2_t.max(o.j).max(j_pad);
        let mut ind_start = vec![pad_left];
        let mut ind_end = vec![pad_left + input_len];
        for k in 1..=levels {
            ind_start.push(ind_start[k - 1].div_ceil(2));
            ind_end.push(ind_end[k - 1].div_ceil(2));
        }
        let mut planner = FftPlanner::new();
        let forward = (0..=j_pad)
            .map(|k| planner.plan_fft_forward(padded >> k))
            .collect();
        let inverse = (0..=j_pad)
            .map(|k| planner.plan_fft_inverse(padded >> k))
            .collect();
        let mut paths = vec![Path::Zeroth];
        paths.extend((0..bank.psi1.len()).map(Path::First));
        if o.max_order == 2 {
            for (n1, p1) in bank.psi1.iter().enumerate() {
                for (n2, p2) in bank.psi2.iter().enumerate() {
                    if p2.spec.j > p1.spec.j {
                        paths.push(Path::Second(n1, n2));
                    }
                }
            }
        }
        Ok(Scattering1d {
            input_len,
            options,
            log2_t,
            bank,
            pad_left,
            ind_start,
            ind_end,
            forward,
            inverse,
            paths,
        })
    }

    /// The options this transform was built with.
    pub fn options(&self) -> &ScatteringOptions {
        &self.options
    }

    /// The filter bank (at the padded length).
    pub fn filter_bank(&self) -> &FilterBank {
        &self.bank
    }

    /// Length of the signals this transform takes.
    pub fn input_len(&self) -> usize {
        self.input_len
    }

    /// Length after padding (a power of two).
    pub fn padded_len(&self) -> usize {
        self.bank.len
    }

    /// The output paths, in order.
    pub fn paths(&self) -> &[Path] {
        &self.paths
    }

    /// Frames per path in the output.
    pub fn frames(&self) -> usize {
        let k = self.log2_t.saturating_sub(self.options.oversampling);
        self.ind_end[k] - self.ind_start[k]
    }

    /// The scattering coefficients of `x` (`x.len()` must be [`Self::input_len`]).
    pub fn transform(&self, x: &[f64]) -> Result<Scattering, SignalError> {
        if x.len() != self.input_len {
            return Err(SignalError::WrongLength {
                expected: self.input_len,
                got: x.len(),
            });
        }
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SignalError::NonFinite { index, value });
        }
        let os = self.options.oversampling;
        let log2_t = self.log2_t;
        let phi = &self.bank.phi.levels;
        let frames = self.frames();
        let mut values = Vec::with_capacity(self.paths.len() * frames);

        let mut u0 = self.reflect_pad(x);
        self.forward[0].process(&mut u0);
        let k0 = log2_t.saturating_sub(os);
        let mut buf = Vec::new();
        self.low_pass(&u0, &phi[0], k0, 0, &mut buf, &mut values);

        let mut first = Vec::with_capacity(self.bank.psi1.len());
        for p1 in &self.bank.psi1 {
            let k1 = p1.spec.j.min(log2_t).saturating_sub(os);
            let mut u1 = Vec::new();
            self.filter_fold_inverse(&u0, &p1.levels[0], k1, &mut u1);
            u1.iter_mut()
                .for_each(|c| *c = Complex64::new(c.norm(), 0.0));
            self.forward[k1].process(&mut u1);
            let k1_t = log2_t.saturating_sub(k1 + os);
            self.low_pass(&u1, &phi[k1], k1_t, k1, &mut buf, &mut values);
            first.push((u1, k1));
        }
        if self.options.max_order == 2 {
            let mut u2 = Vec::new();
            for (p1, (u1, k1)) in self.bank.psi1.iter().zip(&first) {
                let k1 = *k1;
                for p2 in &self.bank.psi2 {
                    if p2.spec.j <= p1.spec.j {
                        continue;
                    }
                    let k2 = p2.spec.j.min(log2_t).saturating_sub(k1 + os);
                    self.filter_fold_inverse(u1, &p2.levels[k1], k2, &mut u2);
                    u2.iter_mut()
                        .for_each(|c| *c = Complex64::new(c.norm(), 0.0));
                    self.forward[k1 + k2].process(&mut u2);
                    let k2_t = log2_t.saturating_sub(k1 + k2 + os);
                    self.low_pass(&u2, &phi[k1 + k2], k2_t, k1 + k2, &mut buf, &mut values);
                }
            }
        }
        debug_assert_eq!(values.len(), self.paths.len() * frames);
        Ok(Scattering {
            paths: self.paths.clone(),
            frames,
            values,
        })
    }

    /// `x` padded by reflection to the padded length, as complex samples.
    fn reflect_pad(&self, x: &[f64]) -> Vec<Complex64> {
        let n = x.len() as isize;
        let left = self.pad_left as isize;
        (0..self.bank.len as isize)
            .map(|i| {
                let mut t = i - left;
                if t < 0 {
                    t = -t;
                } else if t >= n {
                    t = 2 * (n - 1) - t;
                }
                Complex64::new(x[t as usize], 0.0)
            })
            .collect()
    }

    /// `out = IDFT(fold_{2^k}(hat . filter))`: the filtered signal (at `hat`'s length) subsampled
    /// by `2^k` in time.
    fn filter_fold_inverse(
        &self,
        hat: &[Complex64],
        filter: &[f64],
        k: usize,
        out: &mut Vec<Complex64>,
    ) {
        let m = hat.len() >> k;
        out.clear();
        out.resize(m, Complex64::new(0.0, 0.0));
        for (block_hat, block_filter) in hat.chunks_exact(m).zip(filter.chunks_exact(m)) {
            for ((o, h), f) in out.iter_mut().zip(block_hat).zip(block_filter) {
                *o += h * *f;
            }
        }
        let level = floor_log2(self.bank.len / m);
        self.inverse[level].process(out);
        let scale = 1.0 / ((1usize << k) as f64 * m as f64);
        out.iter_mut().for_each(|c| *c *= scale);
    }

    /// Appends the frames of `(signal * phi)` subsampled by `2^k` to `values`, for a signal given
    /// by its DFT `hat` and already subsampled by `2^already`.
    fn low_pass(
        &self,
        hat: &[Complex64],
        phi: &[f64],
        k: usize,
        already: usize,
        buf: &mut Vec<Complex64>,
        values: &mut Vec<f64>,
    ) {
        self.filter_fold_inverse(hat, phi, k, buf);
        let level = already + k;
        values.extend(
            buf[self.ind_start[level]..self.ind_end[level]]
                .iter()
                .map(|c| c.re),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect_padding_mirrors_without_repeating_the_edge() {
        let s = Scattering1d::new(20, ScatteringOptions::for_window(4)).unwrap();
        let x: Vec<f64> = (0..20).map(|t| t as f64).collect();
        let padded = s.reflect_pad(&x);
        let left = s.pad_left;
        assert!(left >= 2);
        assert_eq!(padded[left].re, 0.0);
        assert_eq!(padded[left - 1].re, 1.0);
        assert_eq!(padded[left - 2].re, 2.0);
        assert_eq!(padded[left + 19].re, 19.0);
        assert_eq!(padded[left + 20].re, 18.0);
    }

    #[test]
    fn ceil_and_floor_log2() {
        assert_eq!(ceil_log2(1), 0);
        assert_eq!(ceil_log2(5), 3);
        assert_eq!(ceil_log2(8), 3);
        assert_eq!(floor_log2(8), 3);
        assert_eq!(floor_log2(9), 3);
    }

    #[test]
    fn errors_name_the_problem() {
        assert!(matches!(
            Scattering1d::new(1, ScatteringOptions::for_window(1)),
            Err(SignalError::InvalidParameter(_))
        ));
        assert!(Scattering1d::new(64, ScatteringOptions::for_window(128)).is_err());
        let s = Scattering1d::new(64, ScatteringOptions::for_window(16)).unwrap();
        assert_eq!(
            s.transform(&[0.0; 63]),
            Err(SignalError::WrongLength {
                expected: 64,
                got: 63
            })
        );
        let mut x = vec![0.0; 64];
        x[5] = f64::NAN;
        assert!(matches!(
            s.transform(&x),
            Err(SignalError::NonFinite { index: 5, .. })
        ));
    }
}
