//! Times the per-mesh descriptors of SNU (1,600 FPS samples, 1,600 fast-marching solves, the
//! 200-bin histogram) and D2 on a 10,242-vertex icosphere.
//!
//! `cargo run --release -p nonrigid-track --example snu_10k`

use nonrigid_methods::baselines::{d2_descriptor, D2Params};
use nonrigid_methods::snu::{snu_descriptor, SnuParams};
use std::time::Instant;

fn main() {
    let mesh = nonrigid_mesh::primitives::icosphere(5);
    println!(
        "mesh: {} vertices, {} threads",
        mesh.num_vertices(),
        rayon::current_num_threads()
    );
    for _ in 0..2 {
        let t = Instant::now();
        let d = snu_descriptor(&mesh, &SnuParams::default(), 0).expect("SNU");
        println!(
            "SNU: {:.3} s ({} bins, {} unreachable pairs)",
            t.elapsed().as_secs_f64(),
            d.histogram.len(),
            d.unreachable_pairs
        );
    }
    let t = Instant::now();
    let d = d2_descriptor(&mesh, &D2Params::default(), 0).expect("D2");
    println!("D2: {:.3} s ({} bins)", t.elapsed().as_secs_f64(), d.len());
}
