//! Bag of features (Sivic & Zisserman 2003; Csurka et al. 2004): a histogram of codeword
//! assignments. Hard assignment is vector quantisation to the nearest codeword (CompactBoFHKS,
//! card 8, eq. 3); soft assignment is van Gemert et al. 2010's kernel codebook "codeword
//! uncertainty": each feature spreads unit mass over codewords with weights
//! `exp(-||x - c||^2 / (2 sigma^2))` normalised per feature. Normalisation (L1, L2) last.

use crate::error::{EncodeError, Result};
use crate::features::Features;
use crate::kmeans::nearest;
use crate::linalg::{sq_dist_f64, BLOCK};
pub use crate::normalize::Norm;
use rayon::prelude::*;

fn check(codebook: &Features, x: &Features) -> Result<()> {
    if codebook.rows() == 0 {
        return Err(EncodeError::TooFewRows {
            what: "BoF codebook",
            needed: 1,
            got: 0,
        });
    }
    x.check_dim("BoF features", codebook.dim)?;
    x.check_finite("BoF features")
}

/// Hard-assignment histogram of `x` over `codebook` (length `k`), then `norm`.
pub fn hard(codebook: &Features, x: &Features, norm: Norm) -> Result<Vec<f32>> {
    check(codebook, x)?;
    let (labels, _) = nearest(x, codebook);
    let mut h = vec![0.0f64; codebook.rows()];
    for l in labels {
        h[l as usize] += 1.0;
    }
    let mut out: Vec<f32> = h.into_iter().map(|v| v as f32).collect();
    norm.apply(&mut out);
    Ok(out)
}

/// Soft (Gaussian kernel, bandwidth `sigma`) histogram, then `norm`.
pub fn soft(codebook: &Features, x: &Features, sigma: f64, norm: Norm) -> Result<Vec<f32>> {
    check(codebook, x)?;
    if sigma.is_nan() || sigma <= 0.0 {
        return Err(crate::error::invalid("sigma", "must be > 0"));
    }
    let k = codebook.rows();
    let s2 = 2.0 * sigma * sigma;
    let parts: Vec<Vec<f64>> = (0..x.rows().div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut h = vec![0.0f64; k];
            let mut e = vec![0.0f64; k];
            for i in b * BLOCK..((b + 1) * BLOCK).min(x.rows()) {
                for (j, ej) in e.iter_mut().enumerate() {
                    *ej = sq_dist_f64(x.row(i), codebook.row(j)) / s2;
                }
                // Shift by the minimum so the nearest codeword has weight 1 (no underflow).
                let m = e.iter().cloned().fold(f64::INFINITY, f64::min);
                let z: f64 = e.iter().map(|v| (m - v).exp()).sum();
                for (hj, ej) in h.iter_mut().zip(&e) {
                    *hj += (m - ej).exp() / z;
                }
            }
            h
        })
        .collect();
    let mut h = vec![0.0f64; k];
    for p in parts {
        h.iter_mut().zip(p).for_each(|(a, b)| *a += b);
    }
    let mut out: Vec<f32> = h.into_iter().map(|v| v as f32).collect();
    norm.apply(&mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hard_counts_by_hand() {
        let cb = Features::from_rows(&[vec![0.0f32], vec![10.0]]).unwrap();
        let x = Features::from_rows(&[vec![1.0f32], vec![9.0], vec![-2.0], vec![4.0]]).unwrap();
        assert_eq!(hard(&cb, &x, Norm::None).unwrap(), vec![3.0, 1.0]);
        assert_eq!(hard(&cb, &x, Norm::L1).unwrap(), vec![0.75, 0.25]);
        let l2 = hard(&cb, &x, Norm::L2).unwrap();
        assert!((l2[0] - 3.0 / 10f32.sqrt()).abs() < 1e-6);
    }

    #[test]
    fn soft_by_hand() {
        let cb = Features::from_rows(&[vec![0.0f32], vec![2.0]]).unwrap();
        let x = Features::from_rows(&[vec![1.0f32]]).unwrap();
        // Equidistant: half each.
        assert_eq!(soft(&cb, &x, 1.0, Norm::None).unwrap(), vec![0.5, 0.5]);
        let y = Features::from_rows(&[vec![0.0f32]]).unwrap();
        // Weights 1 and exp(-2) (sigma = 1, squared distance 4).
        let h = soft(&cb, &y, 1.0, Norm::None).unwrap();
        let e = (-2.0f64).exp();
        assert!((h[0] as f64 - 1.0 / (1.0 + e)).abs() < 1e-7);
        assert!((h[1] as f64 - e / (1.0 + e)).abs() < 1e-7);
        assert!(soft(&cb, &y, 0.0, Norm::None).is_err());
    }
}
