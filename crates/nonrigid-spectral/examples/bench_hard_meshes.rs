//! Times the eigensolver on the meshes of `tests/hard_meshes` (coiled spring, zero-area faces,
//! needles, noisy sphere, non-manifold book) and prints the operator chosen, the restarts, the
//! converged count and the largest residual.
//!
//! `--helix SEGMENTS,RINGS,TURNS,COIL,PITCH,R` builds another tube; `--block`, `--basis`,
//! `--power`, `--sigma`, `--locking true|false`, `--solver lanczos|subspace` override the solver defaults; `--check A.off,B.off` only prints the
//! operator choice ([`nonrigid_spectral::laplacian::cotangent_hazard`]) of each file.
//!
//! ```text
//! cargo run --release -p nonrigid-spectral --example bench_hard_meshes -- [--k 300] [--case spring]
//! ```

#[path = "../tests/hard_meshes/mod.rs"]
mod hard_meshes;

use nonrigid_spectral::eigen::{robust_eigenpairs, EigenOptions, Solver};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut k = 300;
    let mut case = "spring".to_string();
    let mut helix: Vec<f64> = Vec::new();
    let mut opts = EigenOptions::default();
    let mut dump: Option<std::path::PathBuf> = None;
    let mut i = 0;
    while i < args.len() {
        let v = args.get(i + 1).cloned().unwrap_or_default();
        match args[i].as_str() {
            "--k" => k = v.parse().expect("--k"),
            "--case" => case = v,
            "--check" => {
                // Only report the operator choice for each listed mesh file.
                for path in v.split(',') {
                    let mesh = nonrigid_mesh::io::read_mesh(std::path::Path::new(path))
                        .expect("read mesh");
                    let hazard =
                        nonrigid_spectral::laplacian::cotangent_hazard(&mesh).expect("valid mesh");
                    println!(
                        "{path}: {}",
                        hazard.as_deref().unwrap_or("cotangent is safe")
                    );
                }
                return;
            }
            "--block" => opts.block_size = v.parse().expect("--block"),
            "--basis" => opts.max_basis = v.parse().expect("--basis"),
            "--power" => opts.power = v.parse().expect("--power"),
            "--sigma" => opts.sigma = Some(v.parse().expect("--sigma")),
            "--dump" => dump = Some(v.into()),
            "--locking" => opts.locking = v.parse().expect("--locking true|false"),
            "--solver" => {
                opts.solver = match v.as_str() {
                    "lanczos" => Solver::Lanczos,
                    "subspace" => Solver::Subspace,
                    other => panic!("unknown solver {other}"),
                }
            }
            "--helix" => {
                helix = v.split(',').map(|x| x.parse().expect("--helix")).collect();
                case = "helix".into();
            }
            other => panic!("unknown argument {other}"),
        }
        i += 2;
    }
    let mesh = match case.as_str() {
        "spring" => hard_meshes::spring(),
        "helix" => hard_meshes::helix_tube(
            helix[0] as usize,
            helix[1] as usize,
            helix[2],
            helix[3],
            helix[4],
            helix[5],
        ),
        "zero-area" => hard_meshes::sphere_with_zero_area_faces(5),
        "needles" => hard_meshes::sphere_with_needles(),
        "noisy" => hard_meshes::noisy_sphere(1e-9),
        "book" => hard_meshes::book(5, 20, 40),
        other => panic!("unknown case {other}"),
    };
    println!(
        "{case}: {} vertices, {} faces",
        mesh.num_vertices(),
        mesh.num_faces()
    );
    if let Some(dir) = &dump {
        // L and M of the cotangent operator as raw little-endian files (the layout of
        // `bench_eigen --out`, read by `benches/scipy_eigsh.py`).
        let lb = nonrigid_spectral::laplacian::cotangent(&mesh).expect("laplacian");
        lb.write_raw_pencil(dir).expect("write the pencil");
    }
    let t = Instant::now();
    let r = robust_eigenpairs(&mesh, &EigenOptions { k, ..opts });
    let secs = t.elapsed().as_secs_f64();
    match r {
        Ok((p, kind)) => {
            // The spectrum around the cut: value, relative gap to the next.
            let from = p.k().saturating_sub(6);
            let around: Vec<String> = (from..p.k())
                .map(|i| {
                    let gap = p
                        .values
                        .get(i + 1)
                        .map_or(f64::NAN, |&b| (b - p.values[i]) / b);
                    format!("{i}: {:.8e} (gap {gap:.1e})", p.values[i])
                })
                .collect();
            println!("last pairs: {}", around.join(", "));
            println!(
            "k={k}: {secs:.3} s, operator {kind}, method {}, restarts {}, converged {} of {}, max residual {:.2e}, lambda 1..k {:.4e} .. {:.4e}; warnings {:?}",
            p.method,
            p.restarts,
            p.num_converged(opts.tol),
            p.k(),
            p.max_residual,
            p.values[0],
            p.values[p.k() - 1],
            p.warnings
        )
        }
        Err(e) => println!("k={k}: {secs:.3} s, error: {e}"),
    }
}
