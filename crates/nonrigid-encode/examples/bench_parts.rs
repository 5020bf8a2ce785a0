//! Times the parts of the k-means and GMM fits separately (seeding, one assignment pass, one
//! posterior pass) to locate hot spots: `cargo run --release -p nonrigid-encode --example
//! bench_parts`. `BENCH_N` and `BENCH_K` set the size (defaults 50,000 and 1000).

use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::kmeans::{nearest, plus_plus};
use nonrigid_encode::Features;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Same synthetic data as `bench_encode`: 250 Gaussian-like blobs in [0, 1]^64.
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
    let n = env("BENCH_N", 50_000);
    let k = env("BENCH_K", 1000);
    let x = synthetic(n, 64, 42);
    let t = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let c = plus_plus(&x, k, &mut rng);
    println!("plus_plus      : {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let (_, dist) = nearest(&x, &c);
    println!(
        "nearest        : {:.3} s (inertia {:.6e})",
        t.elapsed().as_secs_f64(),
        dist.iter().sum::<f64>()
    );
    let t = Instant::now();
    let g = Gmm::fit(
        &x,
        &GmmParams {
            k,
            max_iter: 1,
            tol: 0.0,
            kmeans_iterations: 1,
            ..Default::default()
        },
    )?;
    println!("gmm fit (1+1)  : {:.3} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let p = g.posteriors(&x)?;
    println!(
        "posteriors     : {:.3} s ({:.2} kept per point, ll {:.6})",
        t.elapsed().as_secs_f64(),
        p.components.len() as f64 / n as f64,
        p.log_density.iter().sum::<f64>() / n as f64
    );
    Ok(())
}
