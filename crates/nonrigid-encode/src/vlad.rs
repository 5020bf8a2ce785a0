//! VLAD, the vector of locally aggregated descriptors (Jegou, Douze, Schmid & Perez 2010,
//! "Aggregating local descriptors into a compact image representation", eq. 1): for each centre
//! `c_i` the sum of residuals `x - c_i` over the features hard-assigned to it, concatenated to
//! `k * d` values. Then signed square root and L2 normalisation; SPH (card 4, step 5) writes them
//! in the other order, so the order is a parameter.

use crate::error::{EncodeError, Result};
use crate::features::Features;
use crate::kmeans::nearest;
use crate::normalize::{l2, power};
use serde::{Deserialize, Serialize};

/// Post-processing of a VLAD vector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VladParams {
    /// Exponent of the power normalisation (0.5 = signed square root); `None` skips it.
    pub power: Option<f64>,
    /// L2-normalise.
    pub l2: bool,
    /// Apply L2 before the power step (SPH's order as written) instead of after.
    pub l2_first: bool,
}

impl Default for VladParams {
    fn default() -> Self {
        Self {
            power: Some(0.5),
            l2: true,
            l2_first: false,
        }
    }
}

impl VladParams {
    /// No normalisation: the raw residual sums.
    pub fn raw() -> Self {
        Self {
            power: None,
            l2: false,
            l2_first: false,
        }
    }
}

/// VLAD of `x` against `centroids` (length `k * d`, block `i` = residual sum of centre `i`).
pub fn encode(centroids: &Features, x: &Features, p: &VladParams) -> Result<Vec<f32>> {
    if centroids.rows() == 0 {
        return Err(EncodeError::TooFewRows {
            what: "VLAD centroids",
            needed: 1,
            got: 0,
        });
    }
    x.check_dim("VLAD features", centroids.dim)?;
    x.check_finite("VLAD features")?;
    let d = x.dim;
    let (labels, _) = nearest(x, centroids);
    let mut acc = vec![0.0f64; centroids.rows() * d];
    for (r, &l) in x.iter_rows().zip(&labels) {
        let l = l as usize;
        let c = centroids.row(l);
        for ((a, &v), &cv) in acc[l * d..(l + 1) * d].iter_mut().zip(r).zip(c) {
            *a += v as f64 - cv as f64;
        }
    }
    let mut out: Vec<f32> = acc.into_iter().map(|v| v as f32).collect();
    if p.l2 && p.l2_first {
        l2(&mut out);
    }
    if let Some(e) = p.power {
        power(&mut out, e);
    }
    if p.l2 && !p.l2_first {
        l2(&mut out);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worked_by_hand() {
        let c = Features::from_rows(&[vec![0.0f32, 0.0], vec![10.0, 0.0]]).unwrap();
        let x =
            Features::from_rows(&[vec![1.0f32, 2.0], vec![-1.0, 1.0], vec![9.0, -3.0]]).unwrap();
        let v = encode(&c, &x, &VladParams::raw()).unwrap();
        assert_eq!(v, vec![0.0, 3.0, -1.0, -3.0]);
        // sqrt: (0, sqrt3, -1, -sqrt3), norm sqrt(7).
        let w = encode(&c, &x, &VladParams::default()).unwrap();
        let s = 7f32.sqrt();
        let want = [0.0, 3f32.sqrt() / s, -1.0 / s, -(3f32.sqrt()) / s];
        for (a, b) in w.iter().zip(want) {
            assert!((a - b).abs() < 1e-6);
        }
        // L2 first: (0, 3, -1, -3)/sqrt19 then sqrt.
        let u = encode(
            &c,
            &x,
            &VladParams {
                l2_first: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert!((u[1] - (3.0 / 19f32.sqrt()).sqrt()).abs() < 1e-6);
        assert_eq!(u.len(), 4);
    }
}
