//! Times the parts of the k-means and GMM fits separately to locate hot spots:
//! `cargo run --release -p nonrigid-encode --example bench_parts [-- CASE]`.
//!
//! * `parts` (default): seeding, one assignment pass, a 1+1 GMM fit and one posterior pass on
//!   250 blobs in [0, 1]^64; `BENCH_N` and `BENCH_K` set the size (defaults 50,000 and 1000).
//! * `svlsf`: the SV-LSF codebook (paper 5.3): K = 1000, d = 64, 20 EM iterations after 10 Lloyd
//!   iterations, on weakly clustered data (wide overlapping blobs, so the E-step bounds rarely
//!   prune, as on real LSF features); `BENCH_N` rows (default 250,000).
//! * `fvf`: the FVF dictionaries (paper 5.8): 206 one-dimensional layers of 20,000 skewed values
//!   each, K = 38, 50 EM iterations at most, layers in parallel as in `nonrigid-methods`.
//!
//! Every case prints a checksum of the fitted parameters so that runs can be compared bit for bit.

use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::kmeans::{nearest, plus_plus, KMeans, KMeansParams};
use nonrigid_encode::Features;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

/// 250 Gaussian-like blobs in [0, 1]^64 with spreads in `[lo, lo + 0.1]` (same as `bench_encode`
/// for `lo = 0.02`).
fn synthetic(n: usize, d: usize, lo: f32, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blobs = 250;
    let centres: Vec<f32> = (0..blobs * d).map(|_| rng.random::<f32>()).collect();
    let spread: Vec<f32> = (0..blobs).map(|_| lo + 0.1 * rng.random::<f32>()).collect();
    let mut data = Vec::with_capacity(n * d);
    for _ in 0..n {
        let b = rng.random_range(0..blobs);
        for j in 0..d {
            let z: f32 = (0..4).map(|_| rng.random::<f32>() - 0.5).sum::<f32>();
            data.push(centres[b * d + j] + spread[b] * z);
        }
    }
    Features::new(data, d).expect("width d")
}

/// One FVF-like layer: positive, right-skewed values (a few log-normal modes), seeded per layer.
fn layer(n: usize, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let modes = 5;
    let mu: Vec<f32> = (0..modes)
        .map(|_| -3.0 + 3.0 * rng.random::<f32>())
        .collect();
    let data = (0..n)
        .map(|_| {
            let m = rng.random_range(0..modes);
            let z: f32 = (0..4).map(|_| rng.random::<f32>() - 0.5).sum::<f32>();
            (mu[m] + 0.6 * z).exp()
        })
        .collect();
    Features::new(data, 1).expect("width 1")
}

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// CPU time (user + system) of this process so far, in seconds.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

/// Wall and CPU seconds of `f`, printed under `label`.
fn timed<R>(label: &str, f: impl FnOnce() -> R) -> R {
    let (t, c) = (Instant::now(), cpu_seconds());
    let r = f();
    println!(
        "{label:<22}: wall {:8.3} s  cpu {:8.3} s",
        t.elapsed().as_secs_f64(),
        cpu_seconds() - c
    );
    r
}

/// Order-sensitive checksum of the fitted parameters (bit patterns).
fn checksum(gs: &[Gmm]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for g in gs {
        for v in g.weights.iter().chain(&g.means).chain(&g.variances) {
            h = (h ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn svlsf() -> Result<(), Box<dyn std::error::Error>> {
    let n = env("BENCH_N", 250_000);
    let k = env("BENCH_K", 1000);
    let x = synthetic(n, 64, 0.3, 42);
    let kp = KMeansParams {
        k,
        iterations: 10,
        restarts: 1,
        seed: 7,
        tolerance: 0.0,
    };
    timed("k-means init (10 it)", || KMeans::fit(&x, &kp))?;
    let p = GmmParams {
        k,
        max_iter: env("BENCH_ITER", 20),
        kmeans_iterations: 10,
        seed: 7,
        ..GmmParams::default()
    };
    let g = timed("gmm fit (total)", || Gmm::fit(&x, &p))?;
    let post = timed("posteriors (1 pass)", || g.posteriors(&x))?;
    println!(
        "iterations {}  final ll {:.9}  kept/point {:.2}  checksum {:016x}",
        g.log_likelihood.len(),
        g.log_likelihood.last().copied().unwrap_or(f64::NAN),
        post.components.len() as f64 / n as f64,
        checksum(std::slice::from_ref(&g))
    );
    Ok(())
}

fn fvf() -> Result<(), Box<dyn std::error::Error>> {
    let layers = env("BENCH_LAYERS", 206);
    let n = env("BENCH_N", 20_000);
    let xs: Vec<Features> = (0..layers).map(|j| layer(n, 100 + j as u64)).collect();
    let params = |j: usize| GmmParams {
        k: 38,
        max_iter: 50,
        seed: 3 ^ (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        ..GmmParams::default()
    };
    timed("k-means init (all)", || {
        xs.par_iter()
            .enumerate()
            .map(|(j, x)| {
                KMeans::fit(
                    x,
                    &KMeansParams {
                        k: 38,
                        iterations: 10,
                        restarts: 1,
                        seed: params(j).seed,
                        tolerance: 0.0,
                    },
                )
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    let gs = timed("gmm fit (all layers)", || {
        xs.par_iter()
            .enumerate()
            .map(|(j, x)| Gmm::fit(x, &params(j)))
            .collect::<Result<Vec<_>, _>>()
    })?;
    let its: usize = gs.iter().map(|g| g.log_likelihood.len()).sum();
    let ll: f64 = gs
        .iter()
        .map(|g| g.log_likelihood.last().copied().unwrap_or(0.0))
        .sum();
    println!(
        "layers {layers}  mean iterations {:.1}  sum final ll {ll:.9}  checksum {:016x}",
        its as f64 / layers as f64,
        checksum(&gs)
    );
    Ok(())
}

fn parts() -> Result<(), Box<dyn std::error::Error>> {
    let n = env("BENCH_N", 50_000);
    let k = env("BENCH_K", 1000);
    let x = synthetic(n, 64, 0.02, 42);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let c = timed("plus_plus", || plus_plus(&x, k, &mut rng));
    let (_, dist) = timed("nearest", || nearest(&x, &c));
    println!("inertia {:.6e}", dist.iter().sum::<f64>());
    let p = GmmParams {
        k,
        max_iter: 1,
        tol: 0.0,
        kmeans_iterations: 1,
        ..Default::default()
    };
    let g = timed("gmm fit (1+1)", || Gmm::fit(&x, &p))?;
    let post = timed("posteriors", || g.posteriors(&x))?;
    println!(
        "{:.2} kept per point, ll {:.6}",
        post.components.len() as f64 / n as f64,
        post.log_density.iter().sum::<f64>() / n as f64
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    match std::env::args().nth(1).as_deref().unwrap_or("parts") {
        "svlsf" => svlsf(),
        "fvf" => fvf(),
        "parts" => parts(),
        other => Err(format!("unknown case {other:?} (parts, svlsf, fvf)").into()),
    }
}
