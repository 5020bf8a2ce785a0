//! Survey of the catalogue: for each class, the base model, one random pose and one
//! topology-changed pose at a vertex count, with the attempts each took and the time.
//!
//! `cargo run --release -p nonrigid-synth --example survey -- [VERTICES] [FIRST] [LAST]`

use nonrigid_synth::{generate_model, model_seed, NUM_CLASSES};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let vertices: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3000);
    let first: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let last: usize = args
        .get(3)
        .and_then(|s| s.parse().ok())
        .unwrap_or(NUM_CLASSES - 1);
    for c in first..=last.min(NUM_CLASSES - 1) {
        let mut line = format!("{c:2} {:12}", nonrigid_synth::BodyPlan::class(c).name);
        for (member, topo) in [(0, false), (1, false), (2, true)] {
            let mut rng = ChaCha8Rng::seed_from_u64(model_seed(7, c * 100 + member));
            let t = Instant::now();
            match generate_model(c, member, topo, vertices, &mut rng) {
                Ok(m) => line.push_str(&format!(
                    " | g{} v{} a{} {:.2}s",
                    m.meta.genus,
                    m.meta.vertices,
                    m.meta.attempts,
                    t.elapsed().as_secs_f64()
                )),
                Err(e) => line.push_str(&format!(" | FAIL {:.1}s: {e}", t.elapsed().as_secs_f64())),
            }
        }
        println!("{line}");
    }
}
