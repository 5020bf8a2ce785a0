//! Search speed: exact top 10 over 1,200 and 1,000,000 random 50-D descriptors, and the
//! approximate graph over the million with its recall@10 against exact search.
//!
//! `cargo bench -p nonrigid-index --bench search` (set `NONRIGID_BENCH_N` to change the large
//! collection's size, `NONRIGID_BENCH_SKIP_ANN` to skip the graph, whose build over a million
//! points takes minutes); it prints recall@10 and time per query for several beam widths.

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_encode::Distance;
use nonrigid_index::search::{exact_top_k, prefiltered_top_k, recall, Ann, AnnParams};
use nonrigid_index::store::Descriptors;
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn random(n: usize, d: usize, seed: u64) -> Descriptors {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut data = Descriptors::default();
    let mut row = vec![0.0f32; d];
    for _ in 0..n {
        row.iter_mut().for_each(|v| *v = rng.random::<f32>());
        data.push(&row);
    }
    data
}

fn bench(c: &mut Criterion) {
    let l2 = |a: &[f32], b: &[f32]| Distance::L2.eval(a, b);
    let small = random(1200, 50, 1);
    let q = random(1, 50, 2).row(0).to_vec();
    c.bench_function("exact top 10 of 1,200 x 50-D (L2)", |b| {
        b.iter(|| exact_top_k(&small, &q, &l2, 10))
    });
    let n: usize = std::env::var("NONRIGID_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let big = random(n, 50, 3);
    c.bench_function(
        &format!("exact top 10 of {n} x 50-D (L2), plain scan"),
        |b| b.iter(|| exact_top_k(&big, &q, &l2, 10)),
    );
    c.bench_function(
        &format!("exact top 10 of {n} x 50-D (L2), f32 prefilter"),
        |b| b.iter(|| prefiltered_top_k(&big, &q, Distance::L2, &l2, 10)),
    );
    if std::env::var("NONRIGID_BENCH_SKIP_ANN").is_ok() {
        return;
    }
    let t0 = Instant::now();
    let ann = Ann::build(
        &big,
        Distance::L2,
        AnnParams {
            seed: 7,
            ..AnnParams::default()
        },
    )
    .expect("L2 has a graph");
    eprintln!(
        "graph of {n} x 50-D built in {:.1} s on {} threads",
        t0.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let queries = random(200, 50, 4);
    let exact: Vec<_> = (0..queries.len())
        .map(|i| exact_top_k(&big, queries.row(i), &l2, 10))
        .collect();
    let mut ann = ann;
    let chosen = ann.params.ef_search;
    for ef in [32, 64, 96, 128, 192, 256, chosen] {
        ann.params.ef_search = ef;
        let t = Instant::now();
        let found: Vec<_> = (0..queries.len())
            .map(|i| ann.search(&big, queries.row(i), 10))
            .collect();
        let per_query = t.elapsed().as_secs_f64() * 1e3 / queries.len() as f64;
        let total: f64 = exact.iter().zip(&found).map(|(e, a)| recall(e, a)).sum();
        eprintln!(
            "ef {ef:>3}: recall@10 {:.4} over {} queries, {per_query:.3} ms per query",
            total / queries.len() as f64,
            queries.len()
        );
    }
    ann.params.ef_search = chosen;
    c.bench_function(&format!("approximate top 10 of {n} x 50-D (L2)"), |b| {
        b.iter(|| ann.search(&big, &q, 10))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
