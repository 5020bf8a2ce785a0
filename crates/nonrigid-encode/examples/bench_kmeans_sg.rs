//! Times the SG family's vocabulary fit (paper 5.7, card 2: K = 100 on 300,000 5-D rows, 250
//! iterations, 5 restarts) and prints a checksum of the fitted bytes, so that a change can be
//! checked for both speed and identical output:
//! `cargo run --release -p nonrigid-encode --example bench_kmeans_sg [FILE.f32]`.
//!
//! `FILE.f32` is raw little-endian f32 rows of width `BENCH_D` (default 5), e.g. SGWS rows dumped
//! from the SG family; without it, seeded synthetic rows on the unit sphere (SGWS rows are
//! L2-normalised) clustered around a few hundred directions. `BENCH_N`, `BENCH_K`, `BENCH_ITER`
//! and `BENCH_RESTARTS` override the sizes; `BENCH_PARTS=1` also times seeding and one assignment.

use nonrigid_encode::kmeans::{nearest, plus_plus, KMeans, KMeansParams};
use nonrigid_encode::Features;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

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

/// Unit-norm rows around `blobs` random directions with per-blob spread (SGWS-like).
fn synthetic(n: usize, d: usize, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blobs = 300;
    let centres: Vec<f32> = (0..blobs * d).map(|_| rng.random::<f32>()).collect();
    let spread: Vec<f32> = (0..blobs)
        .map(|_| 0.02 + 0.2 * rng.random::<f32>())
        .collect();
    let mut data = Vec::with_capacity(n * d);
    for _ in 0..n {
        let b = rng.random_range(0..blobs);
        let start = data.len();
        for j in 0..d {
            let z: f32 = (0..4).map(|_| rng.random::<f32>() - 0.5).sum::<f32>();
            data.push(centres[b * d + j] + spread[b] * z);
        }
        let norm = data[start..].iter().map(|v| v * v).sum::<f32>().sqrt();
        data[start..].iter_mut().for_each(|v| *v /= norm.max(1e-12));
    }
    Features::new(data, d).expect("width d")
}

/// Order-sensitive FNV checksum of the fitted centres, inertia and iteration count.
fn checksum(km: &KMeans) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |v: u64| h = (h ^ v).wrapping_mul(0x0000_0100_0000_01b3);
    km.centroids
        .data
        .iter()
        .for_each(|v| eat(v.to_bits() as u64));
    eat(km.inertia.to_bits());
    eat(km.iterations_run as u64);
    h
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let d = env("BENCH_D", 5);
    let x = match std::env::args().nth(1) {
        Some(path) => {
            let bytes = std::fs::read(&path)?;
            let data: Vec<f32> = bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            let x = Features::new(data, d)?;
            let n = env("BENCH_N", x.rows()).min(x.rows());
            x.select(&(0..n).collect::<Vec<_>>())
        }
        None => synthetic(env("BENCH_N", 300_000), d, 42),
    };
    let p = KMeansParams {
        k: env("BENCH_K", 100),
        iterations: env("BENCH_ITER", 250),
        restarts: env("BENCH_RESTARTS", 5),
        seed: env("BENCH_SEED", 0) as u64,
        ..KMeansParams::default()
    };
    println!(
        "{} rows x {d}, K = {}, {} iterations, {} restarts, tolerance {}",
        x.rows(),
        p.k,
        p.iterations,
        p.restarts,
        p.tolerance
    );
    if env("BENCH_PARTS", 0) == 1 {
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let c = timed("plus_plus", || plus_plus(&x, p.k, &mut rng));
        timed("nearest (1 pass)", || nearest(&x, &c));
        for r in 0..p.restarts {
            let one = KMeansParams {
                restarts: 1,
                seed: p.seed.wrapping_add(1000 + r as u64),
                ..p.clone()
            };
            let km = timed("fit (1 restart)", || KMeans::fit(&x, &one))?;
            println!("  iterations {}", km.iterations_run);
        }
    }
    let km = timed("fit", || KMeans::fit(&x, &p))?;
    println!(
        "iterations {}  inertia {:.12e}  checksum {:016x}",
        km.iterations_run,
        km.inertia,
        checksum(&km)
    );
    Ok(())
}
