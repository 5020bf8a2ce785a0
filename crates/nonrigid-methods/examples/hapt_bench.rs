//! Time of the three HAPT runs (one MAPT computation, sliced three ways) on synthetic 10K-vertex
//! meshes from `nonrigid_synth`, one mesh at a time with the whole rayon pool.
//!
//! ```text
//! cargo run --release -p nonrigid-methods --example hapt_bench -- [meshes] [vertices] [repeats]
//! ```

use nonrigid_methods::hapt::{hapt_descriptor, surface_samples, HaptParams};
use nonrigid_synth::{generate_model, model_seed};
use nonrigid_volume::{enclosed_volume, VoxelGrid, WindingNumberTree};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: usize| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (meshes, vertices, repeats) = (arg(0, 4), arg(1, 10_000), arg(2, 3));
    let params = HaptParams::default();
    let mut all = Vec::new();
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
        let mut times = Vec::new();
        let mut inner = 0;
        for _ in 0..repeats {
            let t = Instant::now();
            let d = hapt_descriptor(&model.mesh, &params).expect("descriptor");
            times.push(t.elapsed().as_secs_f64());
            inner = d.inner_voxels;
        }
        times.sort_by(f64::total_cmp);
        // Stage split of one more run: inside test, samples, the 12 radii.
        let volume = enclosed_volume(&model.mesh);
        let side = volume.abs().cbrt() / params.voxels_per_cube_root;
        let t = Instant::now();
        let tree = WindingNumberTree::new(&model.mesh).expect("tree");
        let (lo, hi) = model.mesh.bounding_box().expect("box");
        let mut grid = VoxelGrid::covering(lo, hi, side, 9).expect("grid");
        tree.fill_grid(&mut grid);
        let inside = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let samples = surface_samples(&model.mesh, 0.5 * side, volume.signum()).expect("samples");
        let sampling = t.elapsed().as_secs_f64();
        println!(
            "  grid {:?}; hierarchy + winding numbers {:.3} s, {} samples {:.3} s, the rest (splats, \
             ball sums, histograms) about {:.3} s",
            grid.dims,
            inside,
            samples.len(),
            sampling,
            times[0] - inside - sampling
        );
        println!(
            "class {class} ({}): {} vertices, {inner} inner voxels, all three runs: best {:.3} s, median {:.3} s",
            model.meta.class_name,
            model.mesh.num_vertices(),
            times[0],
            times[times.len() / 2]
        );
        all.push(times[times.len() / 2]);
    }
    if !all.is_empty() {
        println!(
            "mean of medians over {} meshes: {:.3} s ({} rayon threads)",
            all.len(),
            all.iter().sum::<f64>() / all.len() as f64,
            rayon::current_num_threads()
        );
    }
}
