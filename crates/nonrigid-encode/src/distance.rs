//! Descriptor distances used by the SHREC'15 methods, in one place: L1 (FVF eq. 19, SPH, HAPT),
//! L2 and correlation (SNU), cosine (SV-LSF), chi-square and histogram intersection (bag of
//! features), Jeffreys divergence (HAPT, \[Jef46\]). All accumulate in f64.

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
            Distance::L1 => lane_sums(a, b, |x, y| [(x - y).abs(), 0.0, 0.0])[0],
            Distance::L2 => lane_sums(a, b, |x, y| [(x - y) * (x - y), 0.0, 0.0])[0].sqrt(),
            Distance::Cosine => {
                let [ab, aa, bb] = lane_sums(a, b, |x, y| [x * y, x * x, y * y]);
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

/// Three sums of `term(a_i, b_i)` over the common length, in f64, with four independent
/// accumulators per sum: the compiler keeps strict order within each lane, so this is what lets
/// it use SIMD on long descriptors (SV-LSF's 65,000 values). Deterministic for given inputs.
#[inline]
fn lane_sums(a: &[f32], b: &[f32], term: impl Fn(f64, f64) -> [f64; 3]) -> [f64; 3] {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [[0.0f64; 4]; 3];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x4, y4) in ca.zip(cb) {
        for l in 0..4 {
            let t = term(x4[l] as f64, y4[l] as f64);
            for (s, v) in acc.iter_mut().zip(t) {
                s[l] += v;
            }
        }
    }
    let mut out = [0.0; 3];
    for (o, s) in out.iter_mut().zip(&acc) {
        *o = (s[0] + s[1]) + (s[2] + s[3]);
    }
    for (&x, &y) in ra.iter().zip(rb) {
        let t = term(x as f64, y as f64);
        for (o, v) in out.iter_mut().zip(t) {
            *o += v;
        }
    }
    out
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
    fn lane_sums_equal_the_plain_sums_on_long_odd_lengths() {
        let a: Vec<f32> = (0..1003)
            .map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0)
            .collect();
        let b: Vec<f32> = (0..1003)
            .map(|i| ((i * 53 % 89) as f32 - 40.0) / 3.0)
            .collect();
        let pairs = || a.iter().zip(&b).map(|(&x, &y)| (x as f64, y as f64));
        let l1: f64 = pairs().map(|(x, y)| (x - y).abs()).sum();
        let l2: f64 = pairs().map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
        let (ab, aa, bb) = pairs().fold((0.0, 0.0, 0.0), |(p, q, r), (x, y)| {
            (p + x * y, q + x * x, r + y * y)
        });
        let cos = 1.0 - ab / (aa.sqrt() * bb.sqrt());
        let rel = |got: f64, want: f64| (got - want).abs() <= 1e-12 * want.abs().max(1.0);
        assert!(rel(Distance::L1.eval(&a, &b), l1));
        assert!(rel(Distance::L2.eval(&a, &b), l2));
        assert!(rel(Distance::Cosine.eval(&a, &b), cos));
        // The shorter length rules; the lanes' tail is included.
        assert!(rel(
            Distance::L1.eval(&a[..7], &b),
            pairs().take(7).map(|(x, y)| (x - y).abs()).sum()
        ));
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
