//! Thin wrappers over faer's matrix product for row-major f32 blocks (the fast path of the
//! k-means assignment and the GMM E-step). Always sequential: callers parallelise over fixed row
//! blocks with rayon, so results do not depend on the thread count.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// `out (m x n) = a (m x k) * b^T` where `b` is `n x k`; all row-major.
pub(crate) fn matmul_abt(a: &[f32], m: usize, k: usize, b: &[f32], n: usize, out: &mut [f32]) {
    debug_assert_eq!(a.len(), m * k);
    debug_assert_eq!(b.len(), n * k);
    debug_assert_eq!(out.len(), m * n);
    let a = MatRef::from_row_major_slice(a, m, k);
    let bt = MatRef::from_row_major_slice(b, n, k).transpose();
    let out = MatMut::from_row_major_slice_mut(out, m, n);
    matmul(out, Accum::Replace, a, bt, 1.0f32, Par::Seq);
}

/// Squared Euclidean distance in f64.
pub(crate) fn sq_dist_f64(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let d = x as f64 - y as f64;
            d * d
        })
        .sum()
}

/// Squared norm in f32 (for the approximate pass only).
pub(crate) fn sq_norm_f32(a: &[f32]) -> f32 {
    a.iter().map(|v| v * v).sum()
}

/// Rows per block of the blocked passes: large enough for an efficient product, small enough that
/// a `BLOCK x K` f32 score block stays in cache-friendly sizes (4 MB at K = 1000).
pub(crate) const BLOCK: usize = 1024;
