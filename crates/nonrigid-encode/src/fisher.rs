//! Fisher vectors (Perronnin & Dance 2007; Perronnin, Sanchez & Mensink 2010, "Improving the
//! Fisher kernel for large-scale image classification"), in the form of SHREC'15 FVF eqs. 15-18:
//!
//! * eq. 15: `q_ik` = GMM posterior ([`Gmm::posteriors`], sparse);
//! * eq. 16: `u_jk = 1/(T sqrt(w_k)) sum_i q_ik (x_ji - mu_jk) / sigma_jk`;
//! * eq. 17: `v_jk = 1/(T sqrt(2 w_k)) sum_i q_ik [((x_ji - mu_jk) / sigma_jk)^2 - 1]`;
//! * eq. 18: `Gamma = [u_1 .. u_K, v_1 .. v_K]`, `2 K d` values (all mean blocks, then all
//!   variance blocks).
//!
//! FVF uses no normalisation [seed]; Perronnin 2010's power (p = 1/2) and L2 steps are optional.
//! Sums run in f64 over the stored posteriors of each point.

use crate::error::Result;
use crate::features::Features;
use crate::gmm::{check_encode_input, Gmm};
use crate::linalg::BLOCK;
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
        let w = g.weights[c];
        // A dead component (w = 0) has no posterior mass: its blocks stay zero.
        let (su, sv) = if w > 0.0 {
            (1.0 / (t * w.sqrt()), 1.0 / (t * (2.0 * w).sqrt()))
        } else {
            (0.0, 0.0)
        };
        for j in 0..d {
            out[c * d + j] = (acc[c * d + j] * su) as f32;
            out[k * d + c * d + j] = (acc[k * d + c * d + j] * sv) as f32;
        }
    }
    if let Some(e) = p.power {
        power(&mut out, e);
    }
    if p.l2 {
        l2(&mut out);
    }
    Ok(out)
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
}
