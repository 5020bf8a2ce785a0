//! Time of SID's features (one detection loop and the five runs' images) on synthetic 10K-vertex
//! meshes from `nonrigid_synth`, one mesh at a time on one thread, and of a full N x N matching
//! matrix per run on the whole rayon pool. The matrix's rows are the described meshes repeated
//! up to N (the matching's cost depends only on the feature counts and image sizes), so the
//! matrix time does not need N meshes described.
//!
//! ```text
//! cargo run --release -p nonrigid-methods --example sid_bench -- [meshes] [vertices] [matrix N]
//! ```

use nonrigid_methods::sid::{sid_descriptors, SidParams, RUNS};
use nonrigid_methods::RunResult;
use nonrigid_synth::{generate_model, model_seed};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: usize| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (meshes, vertices, n) = (arg(0, 8), arg(1, 10_000), arg(2, 1200));
    let params = SidParams::default();
    let mut described = Vec::new();
    let mut times = Vec::new();
    for m in 0..meshes {
        let class = m * 7 % nonrigid_synth::NUM_CLASSES;
        let mut rng = ChaCha8Rng::seed_from_u64(model_seed(7, m));
        let model = match generate_model(class, 1, false, vertices, &mut rng) {
            Ok(model) => model,
            Err(e) => {
                println!("class {class}: not generated ({e})");
                continue;
            }
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        let t = Instant::now();
        let d = pool
            .install(|| sid_descriptors(&model.mesh, &params))
            .expect("descriptors");
        let s = t.elapsed().as_secs_f64();
        println!(
            "class {class:2}: {} vertices, features of the five runs {s:.3} s, keypoints {:?}",
            model.mesh.num_vertices(),
            d.keypoints
        );
        times.push(s);
        described.push(d);
    }
    if described.is_empty() {
        return;
    }
    times.sort_by(f64::total_cmp);
    println!(
        "features per mesh: median {:.3} s, max {:.3} s over {} meshes (one thread)",
        times[times.len() / 2],
        times[times.len() - 1],
        times.len()
    );
    let family = nonrigid_methods::sid::Sid::default();
    for (i, run) in RUNS.iter().enumerate() {
        let image_len = params.runs[i].image_len();
        let descriptors: Vec<Vec<f32>> = (0..n)
            .map(|k| described[k % described.len()].runs[i].clone())
            .collect();
        let result = RunResult {
            name: run.to_string(),
            descriptors,
            dissimilarity: Arc::new(move |a, b| {
                nonrigid_methods::sid::matching::matching_distance(a, b, image_len)
            }),
            notes: Vec::new(),
        };
        let _ = &family;
        let t = Instant::now();
        let m = result.matrix();
        let s = t.elapsed().as_secs_f64();
        let finite = m.iter().filter(|x| x.is_finite()).count();
        println!(
            "{run}: {n} x {n} matching matrix {s:.1} s on {} threads ({} finite entries)",
            rayon::current_num_threads(),
            finite
        );
    }
}
