//! The SNU workload: a 1,600 x 1,600 geodesic distance matrix (1,600 fast-marching solves) on a
//! 10,242-vertex icosphere, plus one single-source solve. Run with
//! `cargo bench -p nonrigid-mesh --bench geodesic`; with `GEODESIC_ONESHOT=1` in the environment
//! it instead times, on icosphere(5) (10,242 vertices) and icosphere(4) (2,562 vertices, the
//! size of the small benchmark's meshes), one 1,600-point matrix and 200 single-thread solves,
//! and exits (the criterion run takes minutes); `GEODESIC_MESH=FILE` adds the same timings on
//! that mesh first.

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_mesh::geodesic::GeodesicSolver;
use nonrigid_mesh::io::read_mesh;
use nonrigid_mesh::primitives::icosphere;
use nonrigid_mesh::sample::farthest_point_sampling;
use nonrigid_mesh::TriMesh;
use std::hint::black_box;

/// CPU time of the calling thread in seconds (Linux `schedstat`), robust to a loaded machine
/// where wall time is not; `None` elsewhere.
fn thread_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

/// CPU time of the whole process (all threads) in seconds, at 10 ms resolution (Linux).
fn process_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let f: Vec<&str> = s.rsplit(')').next()?.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// One timing of each kind on `mesh`, printed to stderr.
fn oneshot(name: &str, mesh: &TriMesh) {
    let points = farthest_point_sampling(mesh, 1600, 0);
    let t = std::time::Instant::now();
    let solver = GeodesicSolver::new(mesh);
    let built = t.elapsed();
    let (t, c0) = (std::time::Instant::now(), process_cpu());
    let m = solver.matrix(&points);
    let wall = t.elapsed();
    let matrix_cpu = c0.zip(process_cpu()).map(|(a, b)| b - a);
    // The matrix solves stop early; single solves run to the end, one thread.
    let (t, c0) = (std::time::Instant::now(), thread_cpu());
    for &s in points.iter().take(200) {
        black_box(solver.distances_from(&[s]));
    }
    let single = t.elapsed() / 200;
    let single_cpu = c0.zip(thread_cpu()).map(|(a, b)| (b - a) / 200.0 * 1e3);
    eprintln!(
        "{name} {} vertices: new {built:?}; matrix 1600: {wall:?} wall, \
         {matrix_cpu:?} s CPU (checksum {:.6}); single solve: {single:?} wall, {single_cpu:?} ms CPU",
        mesh.num_vertices(),
        m.iter().sum::<f64>(),
    );
}

fn bench(c: &mut Criterion) {
    if std::env::var_os("GEODESIC_ONESHOT").is_some() {
        if let Some(path) = std::env::var_os("GEODESIC_MESH") {
            let mesh = read_mesh(std::path::Path::new(&path)).expect("GEODESIC_MESH");
            oneshot(&path.to_string_lossy(), &mesh);
        }
        oneshot("icosphere(5)", &icosphere(5));
        oneshot("icosphere(4)", &icosphere(4));
        return;
    }
    let mesh = icosphere(5);
    let points = farthest_point_sampling(&mesh, 1600, 0);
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
