//! Descriptor distances used by the SHREC'15 methods, in one place: L1 (FVF eq. 19, SPH, HAPT),
//! L2 and correlation (SNU), cosine (SV-LSF), chi-square and histogram intersection (bag of
//! features), Jeffreys divergence (HAPT, [Jef46]). All accumulate in f64.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Floor applied to histogram entries inside logarithms (Jeffreys), so empty bins stay finite.
pub const JEFFREYS_EPS: f64 = 1e-10;

/// A dissimilarity between two equal-length descriptors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Distance {
    /// `sum |a_i - b_i|`.
    L1,
    /// `sqrt(sum (a_i - b_i)^2)`.
    L2,
    /// `1 - a.b / (|a| |b|)`; 1 when either vector is zero.
    Cosine,
    /// `1/2 sum (a_i - b_i)^2 / (a_i + b_i)` over bins with `a_i + b_i > 0`.
    ChiSquare,
    /// Symmetric KL: `sum (a_i - b_i) (ln a_i - ln b_i)`, entries floored at [`JEFFREYS_EPS`].
    Jeffreys,
    /// `1 - Pearson correlation(a, b)`; 1 when either vector is constant.
    Correlation,
    /// `1 - sum min(a_i, b_i) / min(sum a, sum b)`: 0 for identical histograms, 1 for disjoint.
    HistogramIntersection,
}

impl Distance {
    /// Evaluate on two descriptors; pairs beyond the shorter length are ignored (callers check
    /// lengths once when building a descriptor set).
    pub fn eval(&self, a: &[f32], b: &[f32]) -> f64 {
        let it = a.iter().zip(b).map(|(&x, &y)| (x as f64, y as f64));
        match self {
            Distance::L1 => it.map(|(x, y)| (x - y).abs()).sum(),
            Distance::L2 => it.map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt(),
            Distance::Cosine => {
                let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
                for (x, y) in it {
                    ab += x * y;
                    aa += x * x;
                    bb += y * y;
                }
                if aa == 0.0 || bb == 0.0 {
                    1.0
                } else {
                    1.0 - ab / (aa.sqrt() * bb.sqrt())
                }
            }
            Distance::ChiSquare => {
                0.5 * it
                    .map(|(x, y)| {
                        let s = x + y;
                        if s > 0.0 {
                            (x - y) * (x - y) / s
                        } else {
                            0.0
                        }
                    })
                    .sum::<f64>()
            }
            Distance::Jeffreys => it
                .map(|(x, y)| {
                    let (x, y) = (x.max(JEFFREYS_EPS), y.max(JEFFREYS_EPS));
                    (x - y) * (x.ln() - y.ln())
                })
                .sum(),
            Distance::Correlation => {
                let n = a.len().min(b.len());
                if n == 0 {
                    return 1.0;
                }
                let ma = a[..n].iter().map(|&v| v as f64).sum::<f64>() / n as f64;
                let mb = b[..n].iter().map(|&v| v as f64).sum::<f64>() / n as f64;
                let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
                for (x, y) in it {
                    let (x, y) = (x - ma, y - mb);
                    ab += x * y;
                    aa += x * x;
                    bb += y * y;
                }
                if aa == 0.0 || bb == 0.0 {
                    1.0
                } else {
                    1.0 - ab / (aa.sqrt() * bb.sqrt())
                }
            }
            Distance::HistogramIntersection => {
                let (mut inter, mut sa, mut sb) = (0.0, 0.0, 0.0);
                for (x, y) in it {
                    inter += x.min(y);
                    sa += x;
                    sb += y;
                }
                let m = sa.min(sb);
                if m <= 0.0 {
                    if sa == sb {
                        0.0
                    } else {
                        1.0
                    }
                } else {
                    1.0 - inter / m
                }
            }
        }
    }
}

/// All pairwise distances as a row-major `n x n` matrix: symmetric with a zero diagonal, each
/// unordered pair evaluated once, rows in parallel.
pub fn pairwise(descriptors: &[Vec<f32>], d: Distance) -> Vec<f64> {
    let n = descriptors.len();
    // Upper triangle per row, computed in parallel, then mirrored.
    let upper: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|i| {
            ((i + 1)..n)
                .map(|j| d.eval(&descriptors[i], &descriptors[j]))
                .collect()
        })
        .collect();
    let mut out = vec![0.0f64; n * n];
    for (i, row) in upper.iter().enumerate() {
        for (off, &v) in row.iter().enumerate() {
            let j = i + 1 + off;
            out[i * n + j] = v;
            out[j * n + i] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn hand_computed_values() {
        let a = [1.0f32, 2.0, 3.0];
        let b = [2.0f32, 0.0, 3.0];
        assert!(close(Distance::L1.eval(&a, &b), 3.0));
        assert!(close(Distance::L2.eval(&a, &b), 5.0f64.sqrt()));
        // a.b = 11, |a| = sqrt 14, |b| = sqrt 13.
        assert!(close(
            Distance::Cosine.eval(&a, &b),
            1.0 - 11.0 / (14.0f64.sqrt() * 13.0f64.sqrt())
        ));
        // 0.5 * (1/3 + 4/2 + 0/6) = 7/6.
        assert!(close(Distance::ChiSquare.eval(&a, &b), 7.0 / 6.0));
        // centred a = (-1, 0, 1), centred b = (1/3, -5/3, 4/3): r = 1/sqrt(2 * 14/3).
        let r = (-1.0 / 3.0 + 4.0 / 3.0) / (2.0f64.sqrt() * (42.0f64 / 9.0).sqrt());
        assert!(close(Distance::Correlation.eval(&a, &b), 1.0 - r));
        // min sum = 1 + 0 + 3 = 4; min(6, 5) = 5.
        assert!(close(
            Distance::HistogramIntersection.eval(&a, &b),
            1.0 - 4.0 / 5.0
        ));
        let p = [0.5f32, 0.5];
        let q = [0.25f32, 0.75];
        let j = 0.25 * (2.0f64).ln() + (-0.25) * (0.5f64 / 0.75).ln();
        assert!(close(Distance::Jeffreys.eval(&p, &q), j));
    }

    #[test]
    fn identical_inputs_give_zero() {
        let a = [0.2f32, 0.3, 0.5];
        for d in [
            Distance::L1,
            Distance::L2,
            Distance::Cosine,
            Distance::ChiSquare,
            Distance::Jeffreys,
            Distance::Correlation,
            Distance::HistogramIntersection,
        ] {
            assert!(d.eval(&a, &a).abs() < 1e-7, "{d:?}");
        }
    }

    #[test]
    fn pairwise_symmetric_zero_diagonal() {
        let ds = vec![vec![0.0f32, 1.0], vec![3.0, 5.0], vec![-1.0, 1.0]];
        let m = pairwise(&ds, Distance::L1);
        assert_eq!(m.len(), 9);
        for i in 0..3 {
            assert_eq!(m[i * 3 + i], 0.0);
            for j in 0..3 {
                assert_eq!(m[i * 3 + j], m[j * 3 + i]);
                assert!(close(m[i * 3 + j], Distance::L1.eval(&ds[i], &ds[j])));
            }
        }
        assert!(close(m[1], 7.0));
    }
}
