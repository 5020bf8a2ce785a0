//! Soft super-vector coding (Zhou, Yu, Zhang & Huang 2010, "Image classification using
//! super-vector coding of local image descriptors"; soft-assignment variant of Furuya & Ohbuchi,
//! method card 1, step 6). For a shape's N features with GMM posteriors `gamma_ik` and
//! `p_k = (1/N) sum_i gamma_ik`, block k is
//! `[ s sqrt(p_k), (1/(N sqrt(p_k))) sum_i gamma_ik (x_i - mu_k) ]`, `(d + 1) K` values in all.
//! `p_k` under the square root of the denominator is guarded by `eps`. SV-LSF then applies
//! `sign(z)|z|^0.3` and L2 (card 1, step 7): [`SuperVectorParams::sv_lsf`].

use crate::error::Result;
use crate::features::Features;
use crate::gmm::{check_encode_input, Gmm};
use crate::linalg::BLOCK;
use crate::normalize::{l2, power};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of [`encode`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuperVectorParams {
    /// Weight `s >= 0` of the zeroth-order entry of each block.
    pub s: f64,
    /// Guard for `p_k -> 0` in `1 / sqrt(p_k)`.
    pub eps: f64,
    /// Power normalisation exponent; `None` skips it.
    pub power: Option<f64>,
    /// L2-normalise after the power step.
    pub l2: bool,
}

impl Default for SuperVectorParams {
    fn default() -> Self {
        Self {
            s: 1.0,
            eps: 1e-12,
            power: None,
            l2: false,
        }
    }
}

impl SuperVectorParams {
    /// SV-LSF's settings: s = 1, power 0.3, then L2.
    pub fn sv_lsf() -> Self {
        Self {
            power: Some(0.3),
            l2: true,
            ..Self::default()
        }
    }
}

/// Soft super vector of `x`, `(dim + 1) * k` values (block k = `[s sqrt(p_k), residual_k]`).
pub fn encode(g: &Gmm, x: &Features, p: &SuperVectorParams) -> Result<Vec<f32>> {
    check_encode_input(g, x, "super-vector features")?;
    if p.s.is_nan() || p.eps.is_nan() || p.s < 0.0 || p.eps <= 0.0 {
        return Err(crate::error::invalid("s, eps", "need s >= 0 and eps > 0"));
    }
    let post = g.posteriors(x)?;
    let (d, k, n) = (g.dim, g.k(), x.rows());
    let stride = d + 1;
    let parts: Vec<Vec<f64>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut acc = vec![0.0f64; k * stride];
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let xr = x.row(i);
                let (cs, ws) = post.row(i);
                for (&c, &q) in cs.iter().zip(ws) {
                    let c = c as usize;
                    let mu = g.mean(c);
                    let a = &mut acc[c * stride..(c + 1) * stride];
                    a[0] += q;
                    for t in 0..d {
                        a[1 + t] += q * (xr[t] as f64 - mu[t]);
                    }
                }
            }
            acc
        })
        .collect();
    let mut acc = vec![0.0f64; k * stride];
    for part in parts {
        acc.iter_mut().zip(part).for_each(|(a, b)| *a += b);
    }
    let nf = n as f64;
    let mut out = vec![0.0f32; k * stride];
    for c in 0..k {
        let pk = acc[c * stride] / nf;
        out[c * stride] = (p.s * pk.sqrt()) as f32;
        let scale = 1.0 / (nf * pk.max(p.eps).sqrt());
        for t in 0..d {
            out[c * stride + 1 + t] = (acc[c * stride + 1 + t] * scale) as f32;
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

    #[test]
    fn worked_by_hand() {
        // Two 2-D components far apart: hard posteriors.
        let g = Gmm {
            dim: 2,
            weights: vec![0.5, 0.5],
            means: vec![0.0, 0.0, 100.0, 100.0],
            variances: vec![1.0; 4],
            log_likelihood: vec![],
            centre: vec![50.0, 50.0],
        };
        let x = Features::from_rows(&[
            vec![1.0f32, 0.0],
            vec![0.0, 3.0],
            vec![1.0, -2.0],
            vec![99.0, 100.0],
        ])
        .unwrap();
        let v = encode(
            &g,
            &x,
            &SuperVectorParams {
                s: 2.0,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(v.len(), 6);
        // p_0 = 3/4: block 0 = [2 sqrt(.75), (1/(4 sqrt .75)) (2, 1)].
        let r = 1.0 / (4.0 * 0.75f64.sqrt());
        let want = [2.0 * 0.75f64.sqrt(), 2.0 * r, r, 2.0 * 0.5, -2.0, 0.0];
        // p_1 = 1/4: 1/(4 sqrt .25) = 1/2, residual (-1, 0).
        let want = [want[0], want[1], want[2], want[3], -0.5, 0.0];
        for (a, b) in v.iter().zip(want) {
            assert!((*a as f64 - b).abs() < 1e-6, "{v:?}");
        }
        let w = encode(&g, &x, &SuperVectorParams::sv_lsf()).unwrap();
        let n: f32 = w.iter().map(|z| z * z).sum();
        assert!((n - 1.0).abs() < 1e-5);
    }
}
