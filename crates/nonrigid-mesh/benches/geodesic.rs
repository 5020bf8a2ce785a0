//! The SNU workload: a 1,600 x 1,600 geodesic distance matrix (1,600 fast-marching solves) on a
//! 10,242-vertex icosphere, plus one single-source solve. Run with
//! `cargo bench -p nonrigid-mesh --bench geodesic`; with `GEODESIC_ONESHOT=1` in the environment
//! it instead times one matrix and 100 single solves and exits (the criterion run takes minutes).

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_mesh::geodesic::GeodesicSolver;
use nonrigid_mesh::primitives::icosphere;
use nonrigid_mesh::sample::farthest_point_sampling;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mesh = icosphere(5);
    let points = farthest_point_sampling(&mesh, 1600, 0);
    if std::env::var_os("GEODESIC_ONESHOT").is_some() {
        let solver = GeodesicSolver::new(&mesh);
        let t = std::time::Instant::now();
        let m = solver.matrix(&points);
        eprintln!(
            "oneshot matrix: {:?} (checksum {})",
            t.elapsed(),
            m.iter().sum::<f64>()
        );
        let t = std::time::Instant::now();
        for s in 0..100 {
            black_box(solver.distances_from(&[s]));
        }
        eprintln!("oneshot 100 single solves: {:?}", t.elapsed());
        return;
    }
    let mut g = c.benchmark_group("geodesic");
    g.sample_size(10);
    g.bench_function("solver_new_icosphere5", |b| {
        b.iter(|| GeodesicSolver::new(black_box(&mesh)))
    });
    let solver = GeodesicSolver::new(&mesh);
    g.bench_function("single_source_icosphere5", |b| {
        b.iter(|| solver.distances_from(black_box(&[0])))
    });
    g.bench_function("matrix_1600_icosphere5", |b| {
        b.iter(|| solver.matrix(black_box(&points)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
