//! Eigensolver benchmark: builds an irregular torus of about `--n` vertices (unit area, seeded
//! jitter so no eigenvalue is repeated), solves for the `k` smallest pairs with
//! [`smallest_eigenpairs`], prints the time, and writes `L`, `M` and the eigenvalues as raw
//! little-endian files under `--out` for `benches/scipy_eigsh.py`, which solves the same problem
//! with scipy's `eigsh(L, k, M=M, sigma=-0.01)` and compares.
//!
//! `--mesh FILE` solves a mesh file instead of the torus, `--write-mesh FILE` saves the mesh (for
//! `nonrigid bench spectrum`); `--sigma`, `--power`, `--tol`,
//! `--block` and `--basis` override the solver defaults; `--chebyshev DEGREE,CUT` runs on a
//! Chebyshev filter (`EigenOptions::chebyshev`); `--locking true|false`, `--solver lanczos,subspace` runs each
//! listed [`Solver`] in turn (default `lanczos`) and prints the largest relative eigenvalue
//! difference of each to the first. The first solver's eigenvalues and time go to
//! `evals_K.f64` and `time_K.txt`, every solver's also to `evals_K_NAME.f64` and `time_K_NAME.txt`.
//!
//! ```text
//! cargo run --release -p nonrigid-spectral --example bench_eigen -- --n 10000 --k 100,300 --out /tmp/eig10k
//! python3 crates/nonrigid-spectral/benches/scipy_eigsh.py /tmp/eig10k
//! ```

use nonrigid_mesh::TriMesh;
use nonrigid_spectral::eigen::{smallest_eigenpairs, EigenOptions, Solver};
use nonrigid_spectral::laplacian::cotangent;
use rand::{Rng, SeedableRng};
use std::io::Write;
use std::time::Instant;

fn irregular_torus(n: usize, seed: u64) -> TriMesh {
    let nv = ((n as f64 / 2.0).sqrt()).round().max(3.0) as usize;
    let nu = (n / nv).max(3);
    let mut m = nonrigid_mesh::primitives::torus(1.0, 0.4, nu, nv);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let h = 0.25 * std::f64::consts::TAU * 0.4 / nv as f64;
    for p in m.positions.iter_mut() {
        for c in p.iter_mut() {
            *c += h * (rng.random::<f64>() - 0.5);
        }
        // Break the rotational symmetry.
        p[0] *= 1.15;
        p[2] *= 0.9 + 0.1 * p[1];
    }
    let s = 1.0 / m.total_area().sqrt();
    for p in m.positions.iter_mut() {
        for c in p.iter_mut() {
            *c *= s;
        }
    }
    m
}

/// Process CPU time (user + system) in seconds from `/proc/self/stat` (Linux; NaN elsewhere),
/// so a solve's CPU cost is visible next to its wall time on a shared machine.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i)
            .and_then(|s| s.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (ticks(11) + ticks(12)) / 100.0
}

fn write_raw<T: Copy>(path: &std::path::Path, data: &[T], to_bytes: impl Fn(T) -> [u8; 8]) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
    for &x in data {
        f.write_all(&to_bytes(x)).expect("write");
    }
}

fn main() {
    let mut n = 10_000usize;
    let mut ks = vec![100usize, 300];
    let mut out: Option<std::path::PathBuf> = None;
    let mut mesh_path: Option<std::path::PathBuf> = None;
    let mut write_mesh: Option<std::path::PathBuf> = None;
    let mut opts = EigenOptions::default();
    let mut sigma_arg: Option<f64> = None;
    let mut solvers = vec![Solver::Lanczos];
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let v = args.get(i + 1).cloned().unwrap_or_default();
        match args[i].as_str() {
            "--n" => n = v.parse().expect("--n"),
            "--k" => ks = v.split(',').map(|s| s.parse().expect("--k")).collect(),
            "--out" => out = Some(v.into()),
            "--mesh" => mesh_path = Some(v.into()),
            "--write-mesh" => write_mesh = Some(std::path::PathBuf::from(v)),
            "--block" => opts.block_size = v.parse().expect("--block"),
            "--basis" => opts.max_basis = v.parse().expect("--basis"),
            "--tol" => opts.tol = v.parse().expect("--tol"),
            "--power" => opts.power = v.parse().expect("--power"),
            "--sigma" => sigma_arg = Some(v.parse().expect("--sigma")),
            "--locking" => opts.locking = v.parse().expect("--locking true|false"),
            "--chebyshev" => {
                let (d, c) = v.split_once(',').expect("--chebyshev DEGREE,CUT");
                opts.chebyshev = Some((d.parse().expect("degree"), c.parse().expect("cut")));
            }
            "--solver" => {
                solvers = v
                    .split(',')
                    .map(|s| match s {
                        "lanczos" => Solver::Lanczos,
                        "subspace" => Solver::Subspace,
                        other => panic!("unknown solver {other}"),
                    })
                    .collect()
            }
            other => panic!("unknown argument {other}"),
        }
        i += 2;
    }
    // Solved as the pipeline does (default shift and operator power) unless `--sigma` /
    // `--power` say otherwise; the eigenvalues do not depend on the shift.
    let mesh = match &mesh_path {
        Some(p) => nonrigid_mesh::io::read_mesh(p).expect("read mesh"),
        None => irregular_torus(n, 7),
    };
    if let Some(p) = &write_mesh {
        nonrigid_mesh::io::write_mesh(p, &mesh).expect("write mesh");
    }
    let t0 = Instant::now();
    let lb = cotangent(&mesh).expect("laplacian");
    println!(
        "mesh: {} vertices, {} faces, area {:.4}; L assembled in {:.3} s; threads {}",
        mesh.num_vertices(),
        mesh.num_faces(),
        lb.total_area(),
        t0.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    if let Some(dir) = &out {
        lb.write_raw_pencil(dir).expect("write the pencil");
    }
    for &k in &ks {
        let mut first: Option<Vec<f64>> = None;
        for &solver in &solvers {
            opts.k = k;
            opts.sigma = sigma_arg;
            opts.solver = solver;
            let name = format!("{solver:?}").to_lowercase();
            let t = Instant::now();
            let c0 = cpu_seconds();
            let p = smallest_eigenpairs(&lb, &opts).expect("eigensolver");
            let secs = t.elapsed().as_secs_f64();
            let cpu = cpu_seconds() - c0;
            let diff = first.as_ref().map_or(0.0, |f| {
                let top = f.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
                f.iter()
                    .zip(&p.values)
                    .map(|(a, b)| (a - b).abs() / a.abs().max(1e-8 * top))
                    .fold(0.0f64, f64::max)
            });
            println!(
                "{name} k={k}: {secs:.3} s wall, {cpu:.2} s cpu, method {}, restarts/steps {}, max residual {:.2e}, lambda_k {:.6}, max rel diff to {} {diff:.2e}; warnings {:?}",
                p.method,
                p.restarts,
                p.max_residual,
                p.values[p.k() - 1],
                format!("{:?}", solvers[0]).to_lowercase(),
                p.warnings
            );
            if let Some(dir) = &out {
                let mut names = vec![format!("{k}_{name}")];
                if first.is_none() {
                    names.push(format!("{k}"));
                }
                for stem in names {
                    write_raw(
                        &dir.join(format!("evals_{stem}.f64")),
                        &p.values,
                        f64::to_le_bytes,
                    );
                    std::fs::write(dir.join(format!("time_{stem}.txt")), format!("{secs}\n"))
                        .expect("time");
                }
            }
            if first.is_none() {
                first = Some(p.values.clone());
            }
        }
    }
}
