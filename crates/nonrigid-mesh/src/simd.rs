//! Run-time choice of a VEX-encoded (AVX2) context for scalar and auto-vectorised hot loops.
//!
//! The workspace builds for baseline x86-64, whose SSE encodings pay a state penalty once faer's
//! AVX-512 kernels have left the upper register halves dirty (they use `zmm16-31`, which
//! `vzeroupper` does not clear): SI-HKS's `ln` took 270 ns instead of 8 ns, and the eigensolver's
//! in-block Gram-Schmidt and the feature-point detector were about 1.5x and 2x slower than the
//! same code in an `x86-64-v3` build (perf, 60 meshes of 10K vertices). The baseline build also
//! halves the width of hand-written scans. Rust never contracts `a * b + c` into an FMA, so
//! every path gives the same bits. Shared by `nonrigid-spectral` and `nonrigid-encode`.

/// Runs `f` (best an `#[inline(always)]` closure, so that its body is compiled in the AVX2
/// context) with AVX2 enabled when the CPU has it, else as is.
#[inline(always)]
pub fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            #[target_feature(enable = "avx2")]
            unsafe fn run<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { run(f) };
        }
    }
    f()
}

/// [`with_avx2`], preferring AVX-512F when the CPU has it: for kernels whose eight-lane f64
/// arrays are one AVX-512 register (the interleaved sparse solves, the value-batched 1-D
/// E-step).
#[inline(always)]
pub fn with_wide_simd<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            #[target_feature(enable = "avx512f")]
            unsafe fn run<R>(f: impl FnOnce() -> R) -> R {
                f()
            }
            // SAFETY: the CPU supports AVX-512F (checked just above).
            return unsafe { run(f) };
        }
    }
    with_avx2(f)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_closure_runs_once_and_returns_its_value() {
        let mut calls = 0;
        let v = super::with_avx2(|| {
            calls += 1;
            (0..100).map(|i| i as f64 * 0.5).sum::<f64>()
        });
        assert_eq!(v, 2475.0);
        assert_eq!(calls, 1);
        assert_eq!(super::with_wide_simd(|| v + 1.0), 2476.0);
    }
}
