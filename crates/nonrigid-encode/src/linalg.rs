//! Thin wrappers over faer's matrix product for row-major f32 blocks (the fast path of the
//! k-means assignment and the GMM E-step), plus the hand-unrolled scans that follow it. The
//! product is always sequential: callers parallelise over fixed row blocks with rayon (one block
//! per core keeps both cores on a 1024 x K product), so results do not depend on the thread count.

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

/// Squared Euclidean distance in f64, summed in eight interleaved partial sums: a single running
/// sum is a serial chain of f64 adds (about 4 cycles each) that the compiler may not reorder.
#[inline(always)]
pub(crate) fn sq_dist_f64(a: &[f32], b: &[f32]) -> f64 {
    let mut acc = [0.0f64; 8];
    let mut ac = a.chunks_exact(8);
    let mut bc = b.chunks_exact(8);
    for (x, y) in ac.by_ref().zip(bc.by_ref()) {
        for l in 0..8 {
            let d = x[l] as f64 - y[l] as f64;
            acc[l] += d * d;
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (&x, &y) in ac.remainder().iter().zip(bc.remainder()) {
        let d = x as f64 - y as f64;
        s += d * d;
    }
    s
}

/// `sum_t (x_t - mu_t)^2 w_t` in f64 with eight interleaved partial sums (see [`sq_dist_f64`]).
#[inline(always)]
pub(crate) fn weighted_sq_dist_f64(x: &[f32], mu: &[f64], w: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let mut xc = x.chunks_exact(8);
    let mut mc = mu.chunks_exact(8);
    let mut wc = w.chunks_exact(8);
    for ((xv, mv), wv) in xc.by_ref().zip(mc.by_ref()).zip(wc.by_ref()) {
        for l in 0..8 {
            let d = xv[l] as f64 - mv[l];
            acc[l] += d * d * wv[l];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for ((&xv, &mv), &wv) in xc
        .remainder()
        .iter()
        .zip(mc.remainder())
        .zip(wc.remainder())
    {
        let d = xv as f64 - mv;
        s += d * d * wv;
    }
    s
}

/// Squared norm in f32 (for the approximate pass only).
#[inline(always)]
pub(crate) fn sq_norm_f32(a: &[f32]) -> f32 {
    a.iter().map(|v| v * v).sum()
}

/// Rows per block of the blocked passes: large enough for an efficient product, small enough that
/// a `BLOCK x K` f32 score block stays in cache-friendly sizes (4 MB at K = 1000).
pub(crate) const BLOCK: usize = 1024;

/// Lanes of the hand-unrolled scans below: independent accumulators that LLVM turns into SIMD
/// registers (a single running min/max is a serial dependency it may not reorder).
pub(crate) const LANES: usize = 16;

/// Overwrite `s[j]` with `cn[j] - 2 s[j]` (approximate squared distance less `||x||^2`) and
/// return the minimum. Exact min is order-independent, so lanes do not change the result.
#[inline(always)]
pub(crate) fn approx_dist_min(cn: &[f32], s: &mut [f32]) -> f32 {
    debug_assert_eq!(cn.len(), s.len());
    let mut lanes = [f32::INFINITY; LANES];
    let mut sc = s.chunks_exact_mut(LANES);
    let mut cc = cn.chunks_exact(LANES);
    for (sv, cv) in sc.by_ref().zip(cc.by_ref()) {
        for l in 0..LANES {
            let a = cv[l] - 2.0 * sv[l];
            sv[l] = a;
            lanes[l] = if a < lanes[l] { a } else { lanes[l] };
        }
    }
    let mut m = lanes.iter().cloned().fold(f32::INFINITY, f32::min);
    for (sv, &cv) in sc.into_remainder().iter_mut().zip(cc.remainder()) {
        let a = cv - 2.0 * *sv;
        *sv = a;
        if a < m {
            m = a;
        }
    }
    m
}

/// Indices `j` with `s[j] <= thr`, appended to `out` in increasing order. Whole lane chunks are
/// tested first with a branch-free OR so that the (rare) hits cost the only scalar work.
#[inline(always)]
pub(crate) fn indices_at_most(s: &[f32], thr: f32, out: &mut Vec<u32>) {
    for (b, ch) in s.chunks(LANES).enumerate() {
        let hit = ch.iter().fold(false, |h, &v| h | (v <= thr));
        if hit {
            for (l, &v) in ch.iter().enumerate() {
                if v <= thr {
                    out.push((b * LANES + l) as u32);
                }
            }
        }
    }
}

// The run-time AVX2 / AVX-512 contexts live in the lowest crate, shared with the spectral core.
pub(crate) use nonrigid_mesh::simd::{with_avx2, with_wide_simd};
