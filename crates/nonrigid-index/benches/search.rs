//! Search speed: exact top 10 over 1,200 and 1,000,000 random 50-D descriptors, and the
//! approximate graph over the million with its recall@10 against exact search.
//!
//! `cargo bench -p nonrigid-index --bench search`. Environment:
//! - `NONRIGID_BENCH_N`: the large collection's size (default 1,000,000);
//! - `NONRIGID_BENCH_DATA`: `uniform` (default: i.i.d. uniform values, the worst case for any
//!   graph, since distances concentrate and nothing is low-dimensional) or `clustered` (a model
//!   of a shape collection: classes of 50 shapes whose centres are Gaussian with the decaying
//!   per-axis spread of a PCA projection, `sigma_j = (j + 1)^-1/2`, and members spread about their
//!   centre by half of that; queries are new members of random classes);
//! - `NONRIGID_BENCH_M`, `NONRIGID_BENCH_EFC`: the graph's links per node and build beam width;
//! - `NONRIGID_BENCH_GRAPH`: a file to keep the graph in (read when it exists, else built and
//!   written), so that query times can be measured again without the build;
//! - `NONRIGID_BENCH_SKIP_ANN`: skip both approximate structures;
//! - `NONRIGID_BENCH_SKIP_GRAPH`: skip the graph only (its build over a million uniform rows
//!   takes over an hour on two cores).
//!
//! It prints recall@10 and time per query (all threads) of the 4-bit quantised scan for several
//! rescoring depths and of the graph for several beam widths.

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_encode::Distance;
use nonrigid_index::fastscan::ScanParams;
use nonrigid_index::search::{exact_top_k, prefiltered_top_k, recall, Ann, AnnParams};
use nonrigid_index::store::Descriptors;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::time::Instant;

/// Members per class in the clustered model.
const CLASS_SIZE: usize = 50;
/// Within-class spread relative to the spread of the class centres.
const WITHIN: f32 = 0.5;

fn uniform(n: usize, d: usize, seed: u64) -> Descriptors {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut data = Descriptors::default();
    let mut row = vec![0.0f32; d];
    for _ in 0..n {
        row.iter_mut().for_each(|v| *v = rng.random::<f32>());
        data.push(&row);
    }
    data
}

/// The class centres of the clustered model.
fn centres(classes: usize, d: usize, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..classes)
        .map(|_| {
            (0..d)
                .map(|j| {
                    let g: f32 = StandardNormal.sample(&mut rng);
                    g / ((j + 1) as f32).sqrt()
                })
                .collect()
        })
        .collect()
}

/// `n` members of the classes `pick(i)` of the clustered model.
fn members(
    centres: &[Vec<f32>],
    n: usize,
    seed: u64,
    pick: impl Fn(usize, &mut rand_chacha::ChaCha8Rng) -> usize,
) -> Descriptors {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut data = Descriptors::default();
    let d = centres[0].len();
    let mut row = vec![0.0f32; d];
    for i in 0..n {
        let c = &centres[pick(i, &mut rng)];
        for (j, v) in row.iter_mut().enumerate() {
            let g: f32 = StandardNormal.sample(&mut rng);
            *v = c[j] + WITHIN * g / ((j + 1) as f32).sqrt();
        }
        data.push(&row);
    }
    data
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn bench(c: &mut Criterion) {
    let l2 = |a: &[f32], b: &[f32]| Distance::L2.eval(a, b);
    let small = uniform(1200, 50, 1);
    let q = uniform(1, 50, 2).row(0).to_vec();
    c.bench_function("exact top 10 of 1,200 x 50-D (L2)", |b| {
        b.iter(|| exact_top_k(&small, &q, &l2, 10))
    });
    let n = env_usize("NONRIGID_BENCH_N", 1_000_000);
    let clustered = std::env::var("NONRIGID_BENCH_DATA").is_ok_and(|v| v == "clustered");
    let (big, queries, label) = if clustered {
        let classes = n.div_ceil(CLASS_SIZE);
        let cs = centres(classes, 50, 3);
        let big = members(&cs, n, 5, |i, _| i / CLASS_SIZE);
        let queries = members(&cs, 200, 4, |_, r| r.random_range(0..classes));
        (big, queries, "clustered")
    } else {
        (uniform(n, 50, 3), uniform(200, 50, 4), "uniform")
    };
    eprintln!("{n} x 50-D {label} descriptors");
    c.bench_function(
        &format!("exact top 10 of {n} x 50-D {label} (L2), plain scan"),
        |b| b.iter(|| exact_top_k(&big, &q, &l2, 10)),
    );
    c.bench_function(
        &format!("exact top 10 of {n} x 50-D {label} (L2), f32 prefilter"),
        |b| b.iter(|| prefiltered_top_k(&big, &q, Distance::L2, &l2, 10)),
    );
    if std::env::var("NONRIGID_BENCH_SKIP_ANN").is_ok() {
        return;
    }
    let exact: Vec<_> = (0..queries.len())
        .map(|i| exact_top_k(&big, queries.row(i), &l2, 10))
        .collect();
    let load = || {
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
            .to_string()
    };
    let sweep = |ann: &mut Ann, label: &str, efforts: &[usize]| {
        for &effort in efforts {
            ann.set_effort(effort);
            let t = Instant::now();
            let found: Vec<_> = (0..queries.len())
                .map(|i| ann.search(&big, queries.row(i), 10))
                .collect();
            let per_query = t.elapsed().as_secs_f64() * 1e3 / queries.len() as f64;
            let total: f64 = exact.iter().zip(&found).map(|(e, a)| recall(e, a)).sum();
            eprintln!(
                "{label} {effort:>4}: recall@10 {:.4} over {} queries, {per_query:.3} ms per query, load {}",
                total / queries.len() as f64,
                queries.len(),
                load()
            );
        }
    };
    let q0 = queries.row(0).to_vec();
    for bits in [4u8, 2] {
        let t0 = Instant::now();
        let p = ScanParams { bits, rerank: 256 };
        let mut scan = Ann::build_scan(&big, Distance::L2, p).expect("L2 has a scan");
        eprintln!(
            "{bits}-bit scan of {n} x 50-D built in {:.2} s on {} threads, load {}",
            t0.elapsed().as_secs_f64(),
            rayon::current_num_threads(),
            load()
        );
        sweep(
            &mut scan,
            &format!("{bits}-bit scan, rerank"),
            &[32, 64, 128, 256, 512, 1024, 2048],
        );
        let chosen = if bits == 4 { 64 } else { 256 };
        scan.set_effort(chosen);
        c.bench_function(
            &format!(
                "approximate top 10 of {n} x 50-D {label} (L2), {bits}-bit scan, rerank {chosen}"
            ),
            |b| b.iter(|| scan.search(&big, &q0, 10)),
        );
    }
    if std::env::var("NONRIGID_BENCH_SKIP_GRAPH").is_ok() {
        return;
    }
    let params = AnnParams {
        m: env_usize("NONRIGID_BENCH_M", AnnParams::default().m),
        ef_construction: env_usize("NONRIGID_BENCH_EFC", AnnParams::default().ef_construction),
        seed: 7,
        ..AnnParams::default()
    };
    let cached = std::env::var("NONRIGID_BENCH_GRAPH").ok();
    let from_file = cached
        .as_ref()
        .and_then(|p| std::fs::read(p).ok())
        .and_then(|b| Ann::from_bytes(&b).ok())
        .filter(|a| a.graph_params() == Some(params) && a.check(&big).is_ok());
    let mut ann = match from_file {
        Some(a) => {
            eprintln!("graph read from {}", cached.as_deref().unwrap_or(""));
            a
        }
        None => {
            let t0 = Instant::now();
            let a = Ann::build(&big, Distance::L2, params).expect("L2 has a graph");
            eprintln!(
                "graph of {n} x 50-D (M {}, efConstruction {}) built in {:.1} s on {} threads, load {}",
                params.m,
                params.ef_construction,
                t0.elapsed().as_secs_f64(),
                rayon::current_num_threads(),
                load()
            );
            if let Some(p) = &cached {
                if let Ok(bytes) = a.to_bytes() {
                    let _ = std::fs::write(p, bytes);
                }
            }
            a
        }
    };
    sweep(
        &mut ann,
        "graph ef",
        &[16, 32, 64, 96, 128, 192, 256, 384, 512],
    );
    ann.set_effort(params.ef_search);
    c.bench_function(
        &format!("approximate top 10 of {n} x 50-D {label} (L2), graph"),
        |b| b.iter(|| ann.search(&big, &q0, 10)),
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
