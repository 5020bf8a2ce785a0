//! Fisher vectors (Perronnin & Dance 2007; Perronnin, Sanchez & Mensink 2010, "Improving the
//! Fisher kernel for large-scale image classification"), in the form of SHREC'15 FVF eqs. 15-18:
//!
//! * eq. 15: `q_ik` = GMM posterior ([`Gmm::posteriors`], sparse);
//! * eq. 16: `u_jk = 1/(T sqrt(w_k)) sum_i q_ik (x_ji - mu_jk) / sigma_jk`;
//! * eq. 17: `v_jk = 1/(T sqrt(2 w_k)) sum_i q_ik [((x_ji - mu_jk) / sigma_jk)^2 - 1]`;
//! * eq. 18: `Gamma = [u_1 .. u_K, v_1 .. v_K]`, `2 K d` values (all mean blocks, then all
//!   variance blocks).
//!
//! FVF uses no normalisation \[seed\]; Perronnin 2010's power (p = 1/2) and L2 steps are optional.
//! Sums run in f64 over the stored posteriors of each point, per fixed block of `BLOCK` rows,
//! blocks added in row order.
//!
//! 1-D data (the FVF layers) takes [`Fisher1d`]: constants prepared once per mixture, then one
//! sequential pass per layer that scores every component for eight values at a time (one
//! register of lanes, [`crate::gmm`]'s value-batched E-step) and accumulates eqs. 16-17 per lane,
//! with no [`crate::gmm::Posteriors`], no log-density and no thread fan-out for a few thousand
//! values. Each value's posteriors are those of the general path up to the order of the
//! posterior sum, and the sums of eqs. 16-17 run per lane, so the vectors agree with
//! [`encode_sparse`] to rounding (tested to 1e-6 of the largest entry), not bit for bit.

use crate::error::{invalid, Result};
use crate::features::Features;
use crate::gmm::{batch_of, batch_rows_1d, check_encode_input, Dense1, Gmm, BATCH_1D};
use crate::linalg::{with_wide_simd, BLOCK};
use crate::normalize::{l2, power};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Post-processing of a Fisher vector.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FisherParams {
    /// Power normalisation exponent (Perronnin 2010 uses 0.5); `None` skips it.
    pub power: Option<f64>,
    /// L2-normalise after the power step.
    pub l2: bool,
}

impl FisherParams {
    /// Perronnin et al. 2010's "improved" Fisher vector: signed square root, then L2.
    pub fn improved() -> Self {
        Self {
            power: Some(0.5),
            l2: true,
        }
    }
}

/// Fisher vector of the features `x` (eqs. 15-18), `2 * k * dim` values.
pub fn encode(g: &Gmm, x: &Features, p: &FisherParams) -> Result<Vec<f32>> {
    check_encode_input(g, x, "Fisher vector features")?;
    if g.dim == 1 {
        let mut out = vec![0.0f32; 2 * g.k()];
        Fisher1d::new(g)?.encode_unchecked(&x.data, &mut out);
        normalise(&mut out, p);
        return Ok(out);
    }
    encode_sparse(g, x, p)
}

/// The factors `1 / (T sqrt(w))` and `1 / (T sqrt(2 w))` of eqs. 16-17 for weight `w` over `T`
/// points; a dead component (w = 0) has no posterior mass, so its blocks stay zero.
fn scales(w: f64, t: f64) -> (f64, f64) {
    if w > 0.0 {
        (1.0 / (t * w.sqrt()), 1.0 / (t * (2.0 * w).sqrt()))
    } else {
        (0.0, 0.0)
    }
}

fn normalise(out: &mut [f32], p: &FisherParams) {
    if let Some(e) = p.power {
        power(out, e);
    }
    if p.l2 {
        l2(out);
    }
}

/// [`encode`] through the sparse posteriors of [`Gmm::posteriors`], for any dimension (`encode`
/// takes it for `dim > 1`; kept public as the reference of [`Fisher1d`]).
pub fn encode_sparse(g: &Gmm, x: &Features, p: &FisherParams) -> Result<Vec<f32>> {
    check_encode_input(g, x, "Fisher vector features")?;
    let post = g.posteriors(x)?;
    let (d, k, n) = (g.dim, g.k(), x.rows());
    let inv_sd: Vec<f64> = g.variances.iter().map(|v| 1.0 / v.sqrt()).collect();
    let parts: Vec<Vec<f64>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut acc = vec![0.0f64; 2 * k * d];
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let xr = x.row(i);
                let (cs, ws) = post.row(i);
                for (&c, &q) in cs.iter().zip(ws) {
                    let c = c as usize;
                    let mu = g.mean(c);
                    let isd = &inv_sd[c * d..(c + 1) * d];
                    let (u, v) = acc.split_at_mut(k * d);
                    let u = &mut u[c * d..(c + 1) * d];
                    let v = &mut v[c * d..(c + 1) * d];
                    for t in 0..d {
                        let z = (xr[t] as f64 - mu[t]) * isd[t];
                        u[t] += q * z;
                        v[t] += q * (z * z - 1.0);
                    }
                }
            }
            acc
        })
        .collect();
    let mut acc = vec![0.0f64; 2 * k * d];
    for part in parts {
        acc.iter_mut().zip(part).for_each(|(a, b)| *a += b);
    }
    let t = n as f64;
    let mut out = vec![0.0f32; 2 * k * d];
    for c in 0..k {
        let (su, sv) = scales(g.weights[c], t);
        for j in 0..d {
            out[c * d + j] = (acc[c * d + j] * su) as f32;
            out[k * d + c * d + j] = (acc[k * d + c * d + j] * sv) as f32;
        }
    }
    normalise(&mut out, p);
    Ok(out)
}

/// Fisher vectors of 1-D data against one mixture, its constants prepared once (FVF encodes
/// every shape's layer against the same GMM): eqs. 16-17 accumulated per lane of
/// `batch_rows_1d`, lanes summed in order at the end.
pub struct Fisher1d {
    k: usize,
    dense: Dense1,
    inv_sd: Vec<f64>,
    weights: Vec<f64>,
}

impl Fisher1d {
    /// Prepares `g`, which must be one-dimensional.
    pub fn new(g: &Gmm) -> Result<Fisher1d> {
        if g.dim != 1 {
            return Err(invalid("gmm", "Fisher1d needs a one-dimensional mixture"));
        }
        Ok(Fisher1d {
            k: g.k(),
            dense: g.dense1(),
            inv_sd: g.variances.iter().map(|v| 1.0 / v.sqrt()).collect(),
            weights: g.weights.clone(),
        })
    }

    /// Number of components (the vector has `2 k` values).
    pub fn k(&self) -> usize {
        self.k
    }

    /// Writes the unnormalised Fisher vector of the values `x` into `out` (`2 k` values).
    pub fn encode_into(&self, x: &[f32], out: &mut [f32]) -> Result<()> {
        if out.len() != 2 * self.k {
            return Err(invalid("out", "length must be 2 k"));
        }
        if x.is_empty() {
            return Err(crate::error::EncodeError::TooFewRows {
                what: "Fisher vector features",
                needed: 1,
                got: 0,
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(invalid("x", "values must be finite"));
        }
        self.encode_unchecked(x, out);
        Ok(())
    }

    fn encode_unchecked(&self, x: &[f32], out: &mut [f32]) {
        const B: usize = BATCH_1D;
        let k = self.k;
        with_wide_simd(
            #[inline(always)]
            || {
                let mut e = vec![[0.0f64; B]; k];
                let mut u = vec![[0.0f64; B]; k];
                let mut v = vec![[0.0f64; B]; k];
                for xs in x.chunks(B) {
                    let (xv, live) = batch_of(xs);
                    let (sum, _) = batch_rows_1d(&self.dense, k, &xv, &mut e);
                    let mut inv = [0.0f64; B];
                    for l in 0..B {
                        inv[l] = live[l] / sum[l];
                    }
                    for j in 0..k {
                        if e[j] == [0.0; B] {
                            continue;
                        }
                        let (mu, is) = (self.dense.mu[j], self.inv_sd[j]);
                        let (ej, uj, vj) = (&e[j], &mut u[j], &mut v[j]);
                        for l in 0..B {
                            let q = ej[l] * inv[l];
                            let z = (xv[l] - mu) * is;
                            uj[l] += q * z;
                            vj[l] += q * (z * z - 1.0);
                        }
                    }
                }
                let t = x.len() as f64;
                for j in 0..k {
                    let (su, sv) = scales(self.weights[j], t);
                    out[j] = (u[j].iter().sum::<f64>() * su) as f32;
                    out[k + j] = (v[j].iter().sum::<f64>() * sv) as f32;
                }
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gmm::GmmParams;

    fn one_d() -> Gmm {
        Gmm {
            dim: 1,
            weights: vec![0.25, 0.75],
            means: vec![0.0, 100.0],
            variances: vec![4.0, 1.0],
            log_likelihood: vec![],
            centre: vec![0.0],
        }
    }

    #[test]
    fn worked_by_hand() {
        // Components are 50 sd apart: posteriors are exactly hard.
        let g = one_d();
        let x = Features::new(vec![2.0, -4.0, 101.0], 1).unwrap();
        let f = encode(&g, &x, &FisherParams::default()).unwrap();
        assert_eq!(f.len(), 4);
        // u_0 = 1/(3 * 0.5) * ((2 - 0)/2 + (-4)/2) = -2/3.
        assert!((f[0] as f64 + 2.0 / 3.0).abs() < 1e-6);
        // u_1 = 1/(3 sqrt .75) * 1.
        assert!((f[1] as f64 - 1.0 / (3.0 * 0.75f64.sqrt())).abs() < 1e-6);
        // v_0 = 1/(3 sqrt .5) * ((1 - 1) + (4 - 1)) = 3 / (3 sqrt .5).
        assert!((f[2] as f64 - 1.0 / 0.5f64.sqrt()).abs() < 1e-6);
        // v_1 = 1/(3 sqrt 1.5) * (1 - 1) = 0.
        assert!(f[3].abs() < 1e-7);
        let g2 = encode(&g, &x, &FisherParams::improved()).unwrap();
        let n: f32 = g2.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-5);
    }

    #[test]
    fn own_samples_have_near_zero_gradients() {
        let truth = Gmm {
            dim: 3,
            weights: vec![0.4, 0.6],
            means: vec![0.0, 0.0, 0.0, 8.0, -8.0, 8.0],
            variances: vec![1.0, 2.0, 0.5, 1.5, 1.0, 3.0],
            log_likelihood: vec![],
            centre: vec![4.0, -4.0, 4.0],
        };
        let t = 40_000;
        let x = truth.sample(t, 9);
        let f = encode(&truth, &x, &FisherParams::default()).unwrap();
        // Each entry is a mean of T unit-variance terms scaled by 1/sqrt(w): about 1/sqrt(T w)
        // in size; 5 standard errors bound it.
        let bound = 5.0 / (t as f64 * 0.4).sqrt();
        for (i, v) in f.iter().enumerate() {
            assert!((*v as f64).abs() < bound, "entry {i}: {v}");
        }
        // A shifted sample has a clearly non-zero mean gradient.
        let mut y = x.clone();
        y.data.iter_mut().step_by(3).for_each(|v| *v += 0.5);
        let f2 = encode(&truth, &y, &FisherParams::default()).unwrap();
        assert!(f2[0] > 0.1);
    }

    #[test]
    fn fitted_gmm_on_its_data() {
        let truth = one_d();
        let x = truth.sample(5000, 1);
        let g = Gmm::fit(
            &x,
            &GmmParams {
                k: 2,
                seed: 4,
                ..Default::default()
            },
        )
        .unwrap();
        // At the maximum-likelihood fit the mean gradient on the training data vanishes.
        let f = encode(&g, &x, &FisherParams::default()).unwrap();
        assert!(f[0].abs() < 1e-3 && f[1].abs() < 1e-3, "{f:?}");
    }

    #[test]
    fn fisher1d_matches_the_sparse_path() {
        use crate::gmm::tests::{random_1d, values_1d};
        for (k, seed, n) in [(38, 1, 3100), (7, 2, 1500), (13, 3, 1024), (40, 4, 17)] {
            let g = random_1d(k, seed);
            let x = Features::new(values_1d(n, seed + 20), 1).unwrap();
            let want = encode_sparse(&g, &x, &FisherParams::default()).unwrap();
            let f = Fisher1d::new(&g).unwrap();
            let mut got = vec![1.0f32; 2 * k];
            f.encode_into(&x.data, &mut got).unwrap();
            // Same posteriors up to the order of their sum, eqs. 16-17 summed per lane: equal to
            // rounding, relative to the largest entry.
            let close = |a: &[f32], b: &[f32]| {
                let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-6 * scale + 1e-30)
            };
            assert!(close(&got, &want), "k {k}: {got:?} vs {want:?}");
            // Dead components (every fifth) keep zero blocks; live ones are not all zero.
            assert!(got[0] == 0.0 && got[k] == 0.0);
            assert!(got.iter().any(|v| *v != 0.0));
            // `encode` takes the same path, normalisation included.
            let imp = FisherParams::improved();
            let a = encode(&g, &x, &imp).unwrap();
            assert!(close(&a, &encode_sparse(&g, &x, &imp).unwrap()));
        }
        let g = random_1d(6, 9);
        let f = Fisher1d::new(&g).unwrap();
        let mut out = vec![0.0f32; 12];
        assert!(f.encode_into(&[], &mut out).is_err());
        assert!(f.encode_into(&[f32::NAN], &mut out).is_err());
        assert!(f.encode_into(&[1.0], &mut out[..5]).is_err());
        assert!(Fisher1d::new(&Gmm {
            dim: 2,
            ..g.clone()
        })
        .is_err());
    }
}
