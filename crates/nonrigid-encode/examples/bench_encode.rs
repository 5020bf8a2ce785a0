//! Times each large encoding workload once (the issue-7 performance targets):
//! k-means K = 1000 on 250,000 x 64 points for 20 iterations, diagonal GMM K = 1000 for 20 EM
//! iterations, Fisher and super-vector encoding of 5,000 64-D features.
//!
//! `cargo run --release -p nonrigid-encode --example bench_encode [-- --npy PATH]`
//!
//! `--npy PATH` also writes the data (flat f32, reshape to (-1, 64)) for
//! `benches/sklearn_kmeans.py`. `BENCH_N`, `BENCH_K`, `BENCH_ITERS` shrink the workload for a
//! smoke run. Timings on a shared machine are noisy; each is measured once.

use nonrigid_encode::fisher::{self, FisherParams};
use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::kmeans::{KMeans, KMeansParams};
use nonrigid_encode::supervector::{self, SuperVectorParams};
use nonrigid_encode::Features;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// 250 Gaussian blobs of random spread in [0, 1]^64: clustered, like real local features.
fn synthetic(n: usize, d: usize, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blobs = 250;
    let centres: Vec<f32> = (0..blobs * d).map(|_| rng.random::<f32>()).collect();
    let spread: Vec<f32> = (0..blobs)
        .map(|_| 0.02 + 0.1 * rng.random::<f32>())
        .collect();
    let mut data = Vec::with_capacity(n * d);
    for _ in 0..n {
        let b = rng.random_range(0..blobs);
        for j in 0..d {
            // Sum of uniforms: cheap, roughly Gaussian noise.
            let z: f32 = (0..4).map(|_| rng.random::<f32>() - 0.5).sum::<f32>();
            data.push(centres[b * d + j] + spread[b] * z);
        }
    }
    Features::new(data, d).expect("width 64")
}

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n = env("BENCH_N", 250_000);
    let k = env("BENCH_K", 1000);
    let iters = env("BENCH_ITERS", 20);
    let d = 64;
    let args: Vec<String> = std::env::args().collect();
    let x = synthetic(n, d, 42);
    if let Some(i) = args.iter().position(|a| a == "--npy") {
        let path = args.get(i + 1).ok_or("--npy needs a path")?;
        npyz::to_file_1d(path, x.data.iter().copied())?;
        println!("wrote {path} ({n} x {d} f32, flat)");
    }
    println!("threads: {}", rayon::current_num_threads());

    let t = Instant::now();
    let km = KMeans::fit(
        &x,
        &KMeansParams {
            k,
            iterations: iters,
            restarts: 1,
            seed: 0,
            tolerance: 0.0,
        },
    )?;
    let tk = t.elapsed().as_secs_f64();
    println!(
        "kmeans  K={k} N={n} d={d} iters={} (max {iters}): {tk:.2} s, inertia {:.6e}",
        km.iterations_run, km.inertia
    );

    let t = Instant::now();
    let g = Gmm::fit(
        &x,
        &GmmParams {
            k,
            max_iter: iters,
            tol: 0.0,
            variance_floor: 1e-3,
            kmeans_iterations: 5,
            seed: 0,
        },
    )?;
    let tg = t.elapsed().as_secs_f64();
    println!(
        "gmm     K={k} N={n} EM iters={} (+ 5 k-means init iters): {tg:.2} s, mean ll {:.4}",
        g.log_likelihood.len() - 1,
        g.log_likelihood.last().copied().unwrap_or(f64::NAN)
    );

    let shape = synthetic(5000, d, 7);
    let post = g.posteriors(&shape)?;
    println!(
        "posteriors kept per point (of K={k}): {:.2}",
        post.components.len() as f64 / post.len() as f64
    );
    let reps = 5;
    // One warm-up call, then the mean of `reps` calls.
    let _ = fisher::encode(&g, &shape, &FisherParams::improved())?;
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(fisher::encode(&g, &shape, &FisherParams::improved())?);
    }
    let tf = t.elapsed().as_secs_f64() / reps as f64;
    let _ = supervector::encode(&g, &shape, &SuperVectorParams::sv_lsf())?;
    let t = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(supervector::encode(
            &g,
            &shape,
            &SuperVectorParams::sv_lsf(),
        )?);
    }
    let ts = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "encode  5000 x {d} vs K={k}: fisher {:.1} ms, super vector {:.1} ms",
        tf * 1e3,
        ts * 1e3
    );
    Ok(())
}
