//! Precision-recall curves as psbPlot computes them (Princeton Shape Benchmark, Shilane et al.
//! 2004), with the query left out of its own result list.
//!
//! For a query whose class has m = |C| - 1 other members, the j-th relevant model found at rank
//! r_j gives the point (recall j/m, precision j/r_j). The curve is resampled at recall
//! 0.05, 0.10, ..., 1.00 by linear interpolation between neighbouring points. A sample below the
//! first point (recall < 1/m, possible when m < 20) is undefined, and averages skip it, as
//! psbPlot's "only average over real interpolated results" does. Integer arithmetic decides
//! where each sample falls, so no sample lands on the wrong side of a point through rounding.

/// Number of recall samples.
pub const SAMPLES: usize = 20;

/// The recall values of the samples: 0.05, 0.10, ..., 1.00.
pub fn recalls() -> [f64; SAMPLES] {
    std::array::from_fn(|j| (j + 1) as f64 / SAMPLES as f64)
}

/// Resamples one query's precision points `precision[k]` (at recall (k+1)/m, m =
/// `precision.len()`) to the [`SAMPLES`] recall levels; `None` where the level lies below the
/// first point.
pub fn resample(precision: &[f64]) -> [Option<f64>; SAMPLES] {
    let m = precision.len();
    std::array::from_fn(|j| {
        let j = j + 1;
        // Position of recall j/20 on the 0-based point axis: j*m/20 - 1 = (a - 1) + b/20.
        let jm = j * m;
        if m == 0 || jm < SAMPLES {
            return None;
        }
        let (a, b) = (jm / SAMPLES, jm % SAMPLES);
        let x1 = (a - 1).min(m - 1);
        let x2 = (x1 + 1).min(m - 1);
        let dx = b as f64 / SAMPLES as f64;
        Some(precision[x1] * (1.0 - dx) + precision[x2] * dx)
    })
}

/// The pointwise mean of curves, each sample over the curves defined there (`None` if none).
pub fn mean_curve<'a>(
    curves: impl IntoIterator<Item = &'a [Option<f64>; SAMPLES]>,
) -> [Option<f64>; SAMPLES] {
    let mut sum = [0.0; SAMPLES];
    let mut cnt = [0usize; SAMPLES];
    for c in curves {
        for j in 0..SAMPLES {
            if let Some(v) = c[j] {
                sum[j] += v;
                cnt[j] += 1;
            }
        }
    }
    std::array::from_fn(|j| (cnt[j] > 0).then(|| sum[j] / cnt[j] as f64))
}
