//! Accuracy and timing of SV-LSF / SV-LSF_kpca50 on an in-memory synthetic benchmark
//! (nonrigid-synth's articulated classes), for the pair-rule comparison recorded in the
//! `sv_lsf` module doc and for the extrapolation to SHREC'15's 1,200 meshes.
//!
//! ```text
//! cargo run --release -p nonrigid-methods --example sv_lsf_bench -- \
//!     [classes] [per_class] [vertices] [all|centre|both] [paper|mid|small]
//! ```

use nonrigid_eval::{evaluate, DistMatrix};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_methods::sv_lsf::{PairRule, SvLsf, SvLsfParams, RUN_KPCA, RUN_SV};
use nonrigid_methods::{Context, Family, ShapeSet};
use nonrigid_synth::{generate_model, model_seed};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let classes: usize = arg(0, "10").parse().expect("classes");
    let per_class: usize = arg(1, "6").parse().expect("per_class");
    let vertices: usize = arg(2, "3000").parse().expect("vertices");
    let rules = match arg(3, "both").as_str() {
        "all" => vec![PairRule::AllPairs],
        "centre" => vec![PairRule::CentreNeighbour],
        _ => vec![PairRule::AllPairs, PairRule::CentreNeighbour],
    };
    let preset = arg(4, "mid");

    let t = Instant::now();
    let total = classes * per_class;
    let topo = per_class / 6;
    let models: Vec<_> = (0..total)
        .into_par_iter()
        .map(|m| {
            let (c, k) = (m / per_class, m % per_class);
            let mut rng = ChaCha8Rng::seed_from_u64(model_seed(7, m));
            // A model the generator cannot mesh at this size is left out (and counted).
            generate_model(c, k, k >= per_class - topo, vertices, &mut rng).ok()
        })
        .collect();
    let skipped = models.iter().filter(|m| m.is_none()).count();
    let models: Vec<_> = models.into_iter().flatten().collect();
    let total = models.len();
    let class_of: Vec<usize> = models.iter().map(|m| m.meta.class).collect();
    let names: Vec<String> = (0..classes).map(|c| format!("c{c}")).collect();
    let set = ShapeSet::new(models.into_iter().map(|m| m.mesh).collect());
    let nv: usize = set.meshes.iter().map(|m| m.num_vertices()).sum::<usize>() / total;
    println!(
        "benchmark: {classes} x {per_class} ({topo} topology-changed, {skipped} unmeshable left out), \
         mean {nv} vertices, made in {:.1}s",
        t.elapsed().as_secs_f64()
    );

    for rule in rules {
        let mut params = match preset.as_str() {
            "paper" => SvLsfParams::default(),
            "small" => SvLsfParams::small(),
            _ => SvLsfParams {
                gmm_k: 256,
                gmm_samples: 100_000,
                ..SvLsfParams::default()
            },
        };
        params.lsf.pair_rule = rule;
        let fam = SvLsf { params };
        let cache = DiskCache::disabled();
        let progress = Timer::default();
        let ctx = Context {
            cache: &cache,
            seed: 1,
            progress: &progress,
            reference: None,
        };
        let t = Instant::now();
        let runs = fam
            .compute(&set, &[RUN_SV, RUN_KPCA], &ctx)
            .expect("sv-lsf");
        let secs = t.elapsed().as_secs_f64();
        println!("\n{rule:?}: {}", fam.params());
        for (stage, s) in progress.stages.lock().unwrap().iter() {
            println!("  {stage:<24} {s:8.2}s");
        }
        println!(
            "  total {secs:.1}s = {:.3}s/shape -> {:.1} min for 1,200 shapes (same size)",
            secs / total as f64,
            secs / total as f64 * 1200.0 / 60.0
        );
        for r in &runs {
            let t = Instant::now();
            let m = DistMatrix::new(total, r.matrix()).expect("matrix");
            let dt = t.elapsed().as_secs_f64();
            let ev = evaluate(&m, &class_of, &names);
            let a = ev.micro.expect("measures");
            println!(
                "  {:<14} NN {:.4} FT {:.4} ST {:.4} E {:.4} DCG {:.4}  (matrix {dt:.2}s; {})",
                r.name,
                a.nn,
                a.ft,
                a.st,
                a.e,
                a.dcg,
                r.notes.join("; ")
            );
        }
    }
}

/// Records each stage's wall time.
#[derive(Default)]
struct Timer {
    current: std::sync::Mutex<Option<(String, Instant)>>,
    stages: std::sync::Mutex<Vec<(String, f64)>>,
}

impl nonrigid_methods::Progress for Timer {
    fn start_stage(&self, name: &str, _total: usize) {
        *self.current.lock().unwrap() = Some((name.to_string(), Instant::now()));
    }
    fn tick(&self) {}
    fn finish_stage(&self) {
        if let Some((n, t)) = self.current.lock().unwrap().take() {
            self.stages
                .lock()
                .unwrap()
                .push((n, t.elapsed().as_secs_f64()));
        }
    }
}
