//! What `nonrigid track` with no arguments does, as a timed example: generate the default small
//! synthetic benchmark into `nonrigid-data/synth-default` (unless present) and run every
//! implemented run on it into `nonrigid-out/`, relative to the current folder.
//!
//! `cargo run --release -p nonrigid-track --example default_track [-- --quiet] [--runs A,B]`

use std::time::Instant;

fn main() {
    let quiet = std::env::args().any(|a| a == "--quiet");
    let args: Vec<String> = std::env::args().collect();
    let runs = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .map_or(nonrigid_track::RunSelection::All, |s| {
            nonrigid_track::RunSelection::parse(s)
        });
    let opts = nonrigid_track::TrackOptions {
        quiet,
        runs,
        ..Default::default()
    };
    let t = Instant::now();
    match nonrigid_track::run_track(&opts) {
        Ok(s) => {
            println!(
                "{} runs on {} models in {:.1} s (cache: {} reused, {} computed)",
                s.runs.len(),
                s.dataset.len(),
                t.elapsed().as_secs_f64(),
                s.cache_hits,
                s.cache_misses
            );
            for st in &s.stages {
                println!("  {:<16} {:<32} {:>8.2} s", st.family, st.stage, st.seconds);
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(if e.is_bad_input() { 2 } else { 1 });
        }
    }
}
