//! Timing of the screened Poisson hyperfield at the SPH descriptor's size: the interior of one
//! mesh voxelised at about 250,000 cells, then the field at 32 radii log-spaced from 1 to 64
//! voxels (SPH's defaults), solved by conjugate gradients with each warm start; prints the
//! iterations per radius.
//!
//! ```text
//! cargo run --release -p nonrigid-volume --example sph_bench [MESH] [TARGET_CELLS]
//! ```
//!
//! Without a mesh it uses a 20,000-vertex torus.

use nonrigid_mesh::primitives::torus;
use nonrigid_volume::poisson::log_spaced;
use nonrigid_volume::{hyperfield, interior_lattice, CgParams, WarmStart};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mesh = match args.get(1) {
        Some(path) => nonrigid_mesh::io::read_mesh(std::path::Path::new(path)).expect("mesh"),
        None => torus(1.0, 0.3, 200, 100),
    };
    let target: usize = args.get(2).map_or(250_000, |s| s.parse().expect("target"));
    println!(
        "{} vertices, {} faces, threads {}",
        mesh.num_vertices(),
        mesh.num_faces(),
        rayon::current_num_threads()
    );
    let t = Instant::now();
    let (lattice, report) = interior_lattice(&mesh, target, 0.02).expect("lattice");
    println!(
        "lattice: {} cells (attempts {:?}), grid {:?}, {:.0} ms",
        lattice.len(),
        report.attempts,
        lattice.dims,
        t.elapsed().as_secs_f64() * 1e3
    );
    let rhos = log_spaced(1.0, 64.0, 32);
    let params = CgParams::default();
    let mut fields = Vec::new();
    for warm in [
        WarmStart::Projected,
        WarmStart::Scaled,
        WarmStart::Previous,
        WarmStart::Cold,
    ] {
        let t = Instant::now();
        let f = hyperfield(&lattice, &rhos, &params, warm).expect("field");
        let secs = t.elapsed().as_secs_f64();
        let its: Vec<usize> = f.reports.iter().map(|r| r.iterations).collect();
        println!(
            "{warm:?}: {secs:.3} s, {} iterations in all, all converged: {}",
            its.iter().sum::<usize>(),
            f.reports.iter().all(|r| r.converged)
        );
        println!("  iterations per rho: {its:?}");
        fields.push(f);
    }
    let diff = fields[0]
        .values
        .iter()
        .zip(&fields[3].values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    println!("largest difference between the projected-warm and the cold field: {diff:.2e}");
    println!(
        "rho: {:?}",
        rhos.iter()
            .map(|r| (r * 100.0).round() / 100.0)
            .collect::<Vec<_>>()
    );
}
