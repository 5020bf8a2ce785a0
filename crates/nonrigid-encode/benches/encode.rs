//! Criterion benches of the issue-7 workloads, at full size (slow: sample_size 10):
//! `cargo bench -p nonrigid-encode --bench encode`. The one-shot timer
//! `examples/bench_encode.rs` measures the same workloads once each.

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_encode::fisher::{self, FisherParams};
use nonrigid_encode::gmm::{Gmm, GmmParams};
use nonrigid_encode::kmeans::{KMeans, KMeansParams};
use nonrigid_encode::supervector::{self, SuperVectorParams};
use nonrigid_encode::Features;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn synthetic(n: usize, d: usize, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blobs = 250;
    let centres: Vec<f32> = (0..blobs * d).map(|_| rng.random::<f32>()).collect();
    let mut data = Vec::with_capacity(n * d);
    for _ in 0..n {
        let b = rng.random_range(0..blobs);
        for j in 0..d {
            data.push(centres[b * d + j] + 0.05 * (rng.random::<f32>() - 0.5));
        }
    }
    Features::new(data, d).expect("width 64")
}

fn benches(c: &mut Criterion) {
    let x = synthetic(250_000, 64, 42);
    let mut g = c.benchmark_group("encode");
    g.sample_size(10);
    g.bench_function("kmeans_k1000_250k_x64_20it", |b| {
        b.iter(|| {
            KMeans::fit(
                &x,
                &KMeansParams {
                    k: 1000,
                    iterations: 20,
                    restarts: 1,
                    seed: 0,
                    tolerance: 0.0,
                },
            )
            .unwrap()
        })
    });
    let p = GmmParams {
        k: 1000,
        max_iter: 20,
        tol: 0.0,
        kmeans_iterations: 5,
        ..GmmParams::default()
    };
    g.bench_function("gmm_k1000_250k_x64_20em", |b| {
        b.iter(|| Gmm::fit(&x, &p).unwrap())
    });
    let gmm = Gmm::fit(&x, &p).unwrap();
    let shape = synthetic(5000, 64, 7);
    g.bench_function("fisher_5000x64_k1000", |b| {
        b.iter(|| fisher::encode(&gmm, &shape, &FisherParams::improved()).unwrap())
    });
    g.bench_function("supervector_5000x64_k1000", |b| {
        b.iter(|| supervector::encode(&gmm, &shape, &SuperVectorParams::sv_lsf()).unwrap())
    });
    g.finish();
}

criterion_group!(encode, benches);
criterion_main!(encode);
