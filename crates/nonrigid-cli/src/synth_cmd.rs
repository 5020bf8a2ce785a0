//! `nonrigid synth`: generate a SHREC'15-like benchmark (see the `nonrigid-synth` crate).
//!
//! With no arguments it makes the small default benchmark (10 classes x 8, about 3K vertices)
//! in `nonrigid-data/synth-default`; `--classes 50 --per-class 24 --topology-changed 4
//! --vertices 10000` gives SHREC'15's size.

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use nonrigid_synth::{generate, SynthParams};
use std::path::PathBuf;

/// The default output folder.
pub const DEFAULT_OUT: &str = "nonrigid-data/synth-default";

/// Arguments of `nonrigid synth`.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// Number of classes (the first ones of the catalogue, at most 50).
    #[arg(long, default_value_t = SynthParams::default().classes)]
    classes: usize,
    /// Models per class (the first is the base model).
    #[arg(long, default_value_t = SynthParams::default().per_class)]
    per_class: usize,
    /// Topology-changed models per class (parts touching and fused).
    #[arg(long, default_value_t = SynthParams::default().topology_changed)]
    topology_changed: usize,
    /// Target vertex count per mesh (each within 10%).
    #[arg(long, default_value_t = SynthParams::default().vertices)]
    vertices: usize,
    /// Seed of every random step (same arguments, same bytes).
    #[arg(long, default_value_t = SynthParams::default().seed)]
    seed: u64,
    /// Output folder (`T<i>.off`, `test.cla`, `meta.json`).
    #[arg(long, default_value = DEFAULT_OUT)]
    out: PathBuf,
    /// No progress bar or summary.
    #[arg(long)]
    quiet: bool,
}

/// Runs `nonrigid synth`.
pub fn run(args: SynthArgs) -> anyhow::Result<()> {
    let params = SynthParams {
        classes: args.classes,
        per_class: args.per_class,
        topology_changed: args.topology_changed,
        vertices: args.vertices,
        seed: args.seed,
    };
    let total = (params.classes * params.per_class) as u64;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(total);
        if let Ok(style) =
            ProgressStyle::with_template("{bar:40} {pos}/{len} meshes {elapsed} (eta {eta})")
        {
            b.set_style(style);
        }
        b
    };
    let start = std::time::Instant::now();
    let result = generate(&params, &args.out, |done, _| bar.set_position(done as u64));
    bar.finish_and_clear();
    let summary = match result {
        Ok(s) => s,
        Err(e) if e.is_bad_input() => return Err(crate::error::bad_input(e)),
        Err(e) => {
            return Err(anyhow::Error::new(e))
                .with_context(|| format!("generating into {}", args.out.display()))
        }
    };
    if !args.quiet {
        println!(
            "{} meshes ({} classes, {}-{} vertices, {} regenerated) in {} ({:.1} s)",
            summary.models,
            summary.classes,
            summary.vertex_range.0,
            summary.vertex_range.1,
            summary.retries,
            summary.out.display(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
