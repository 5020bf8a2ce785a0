//! Heat-method geodesics against fast marching, as SNU uses them: the `1600 x 1600` distance
//! matrix between farthest-point samples of a mesh, CPU and wall time for each, the relative
//! error of heat vs fast marching (mean, 95th percentile) and the L1 difference of the two
//! 200-bin SNU histograms over `[0, max]`.
//!
//! ```text
//! cargo run --release -p nonrigid-spectral --example bench_heat -- \
//!     [--mesh FILE] [--ico LEVEL] [--samples 1600] [--block 32,64,128] [--threads 2]
//! ```
//!
//! Without `--mesh`, it measures an icosphere of level `--ico` (default 5: 10,242 vertices) and
//! also reports both solvers' relative errors against the exact great-circle distances.

use nonrigid_mesh::geodesic::GeodesicSolver;
use nonrigid_mesh::sample::farthest_point_sampling;
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::heat_geodesic::HeatGeodesics;
use std::time::Instant;

/// Process CPU time (user + system) in seconds, from /proc/self/stat (Linux; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name: utime and stime are fields 14 and 15.
    let rest = s.rsplit_once(')').map_or("", |r| r.1);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = 100.0; // USER_HZ on Linux
    let u: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    let k: f64 = f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    (u + k) / tick
}

/// The SNU histogram of the upper triangle of a symmetric `n x n` matrix (sums to 1).
fn histogram(d: &[f64], n: usize, bins: usize) -> Vec<f64> {
    let vals: Vec<f64> = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| d[i * n + j]))
        .filter(|v| v.is_finite())
        .collect();
    let max = vals.iter().copied().fold(0.0f64, f64::max);
    let mut h = vec![0.0; bins];
    for v in &vals {
        let b = ((v / max * bins as f64) as usize).min(bins - 1);
        h[b] += 1.0 / vals.len() as f64;
    }
    h
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let samples: usize = arg(&args, "--samples").map_or(1600, |v| v.parse().expect("--samples"));
    let threads: usize = arg(&args, "--threads").map_or(2, |v| v.parse().expect("--threads"));
    let blocks: Vec<usize> = arg(&args, "--block")
        .unwrap_or_else(|| "64".into())
        .split(',')
        .map(|v| v.parse().expect("--block"))
        .collect();
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("rayon pool");
    let is_sphere = arg(&args, "--mesh").is_none();
    let (name, mesh): (String, TriMesh) = match arg(&args, "--mesh") {
        Some(p) => (
            p.clone(),
            nonrigid_mesh::io::read_mesh(std::path::Path::new(&p)).expect("reading the mesh"),
        ),
        None => {
            let level: u32 = arg(&args, "--ico").map_or(5, |v| v.parse().expect("--ico"));
            (
                format!("icosphere({level})"),
                nonrigid_mesh::primitives::icosphere(level),
            )
        }
    };
    println!(
        "{name}: {} vertices, {} faces, {samples} samples, {threads} threads",
        mesh.num_vertices(),
        mesh.num_faces()
    );
    let pts = farthest_point_sampling(&mesh, samples, 0);
    let m = pts.len();
    let pts_us: Vec<usize> = pts.iter().map(|&p| p as usize).collect();

    let (c0, w0) = (cpu_seconds(), Instant::now());
    let fmm = GeodesicSolver::new(&mesh).matrix(&pts);
    let (fmm_cpu, fmm_wall) = (cpu_seconds() - c0, w0.elapsed().as_secs_f64());
    println!("fast marching: cpu {fmm_cpu:.2} s, wall {fmm_wall:.2} s");
    let h_fmm = histogram(&fmm, m, 200);
    // On the unit icosphere the exact distance is the great-circle angle.
    let exact_error = |d: &[f64]| -> (f64, f64) {
        let p = &mesh.positions;
        let mut rel: Vec<f64> = (0..m)
            .flat_map(|i| (i + 1..m).map(move |j| (i, j)))
            .map(|(i, j)| {
                let (a, b) = (p[pts_us[i]], p[pts_us[j]]);
                let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                let nb = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
                let c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb);
                let e = c.clamp(-1.0, 1.0).acos();
                (d[i * m + j] - e).abs() / e
            })
            .collect();
        rel.sort_by(f64::total_cmp);
        let mean = rel.iter().sum::<f64>() / rel.len() as f64;
        (mean, rel[(0.95 * (rel.len() - 1) as f64) as usize])
    };
    if is_sphere {
        let (mean, p95) = exact_error(&fmm);
        println!("fast marching vs great circle: mean {mean:.4} p95 {p95:.4}");
    }

    for &b in &blocks {
        let (c0, w0) = (cpu_seconds(), Instant::now());
        let hg = HeatGeodesics::new(&mesh)
            .expect("heat operators")
            .with_block(b);
        let (fac_cpu, fac_wall) = (cpu_seconds() - c0, w0.elapsed().as_secs_f64());
        let heat = hg.symmetric_matrix(&pts_us).expect("heat distances");
        let (cpu, wall) = (cpu_seconds() - c0, w0.elapsed().as_secs_f64());
        let mut rel: Vec<f64> = (0..m)
            .flat_map(|i| (i + 1..m).map(move |j| (i, j)))
            .filter(|&(i, j)| fmm[i * m + j].is_finite() && fmm[i * m + j] > 0.0)
            .map(|(i, j)| (heat[i * m + j] - fmm[i * m + j]).abs() / fmm[i * m + j])
            .collect();
        rel.sort_by(f64::total_cmp);
        let mean = rel.iter().sum::<f64>() / rel.len() as f64;
        let p95 = rel[(0.95 * (rel.len() - 1) as f64) as usize];
        let h_heat = histogram(&heat, m, 200);
        let l1: f64 = h_fmm.iter().zip(&h_heat).map(|(a, b)| (a - b).abs()).sum();
        println!(
            "heat block {b}: cpu {cpu:.2} s (factor {fac_cpu:.2}), wall {wall:.2} s (factor \
             {fac_wall:.2}); cpu ratio fmm/heat {:.2}; rel. error vs fmm mean {:.4} p95 {:.4}; \
             histogram L1 {l1:.4}",
            fmm_cpu / cpu,
            mean,
            p95
        );
        if is_sphere {
            let (mean, p95) = exact_error(&heat);
            println!("heat block {b} vs great circle: mean {mean:.4} p95 {p95:.4}");
        }
    }
}
