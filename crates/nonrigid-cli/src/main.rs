//! `nonrigid`: the one binary. Argument parsing and wiring only; every algorithm lives in a
//! library crate. Each subcommand has its own module with an `Args` struct and a `run` function.

mod bench_cmd;
mod cache_cmd;
mod error;
mod eval_cmd;
mod index_cmd;
mod mesh_cmd;
mod perturb_cmd;
mod robustness_cmd;
mod serve_cmd;
mod spectral_cmd;
mod synth_cmd;
mod track_cmd;

use clap::{Parser, Subcommand};

/// Non-rigid 3D shape retrieval: the SHREC'15 track's methods, its evaluation and a benchmark
/// generator.
#[derive(Parser)]
#[command(name = "nonrigid", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect, convert and repair mesh files.
    #[command(subcommand)]
    Mesh(mesh_cmd::MeshCommand),
    /// Evaluate dissimilarity matrices against a .cla classification (NN, FT, ST, E, DCG, PR).
    Eval(eval_cmd::EvalArgs),
    /// The k smallest Laplace-Beltrami eigenpairs of a mesh.
    Spectrum(spectral_cmd::SpectrumArgs),
    /// Per-vertex spectral signatures (HKS, SI-HKS, WKS, SGWS) of a mesh.
    Signature(spectral_cmd::SignatureArgs),
    /// Generate a SHREC'15-like benchmark of articulated shapes.
    Synth(synth_cmd::SynthArgs),
    /// List the SHREC'15 runs and baselines and whether each is implemented.
    Runs(track_cmd::RunsArgs),
    /// Run the track: every run's matrix, the evaluation and report.html.
    Track(track_cmd::TrackArgs),
    /// Compute one run's descriptors of meshes (as .npy).
    Describe(track_cmd::DescribeArgs),
    /// Compute one run's dissimilarity matrix on a database.
    Matrix(track_cmd::MatrixArgs),
    /// Build, extend, refit or merge a retrieval index (fitted models + descriptors).
    #[command(subcommand)]
    Index(index_cmd::IndexCommand),
    /// The shapes of an index most similar to query meshes.
    Query(index_cmd::QueryArgs),
    /// Serve an index: a JSON API and a web page (drop a mesh, see the most similar shapes).
    Serve(serve_cmd::ServeArgs),
    /// See and bound the per-mesh cache: `du` (size per kind) and `clean`.
    #[command(subcommand)]
    Cache(cache_cmd::CacheCommand),
    /// Benchmarks against reference implementations: `spectrum` (our eigensolver vs scipy).
    #[command(subcommand)]
    Bench(bench_cmd::BenchCommand),
    /// Write a perturbed copy of a database (noise, remeshing, decimation, holes, ...).
    Perturb(perturb_cmd::PerturbArgs),
    /// Every run's NN, FT and DCG against perturbation levels: robustness.html with figures.
    Robustness(robustness_cmd::RobustnessArgs),
}

fn main() {
    // Like any Unix filter: a closed pipe (`nonrigid runs | head`) ends the process quietly
    // instead of making every print fail.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Mesh(c) => mesh_cmd::run(c),
        Command::Eval(a) => eval_cmd::run(a),
        Command::Spectrum(a) => spectral_cmd::run_spectrum(a),
        Command::Signature(a) => spectral_cmd::run_signature(a),
        Command::Synth(a) => synth_cmd::run(a),
        Command::Runs(a) => track_cmd::run_runs(a),
        Command::Track(a) => track_cmd::run_track(a),
        Command::Describe(a) => track_cmd::run_describe(a),
        Command::Matrix(a) => track_cmd::run_matrix(a),
        Command::Index(c) => index_cmd::run(c),
        Command::Query(a) => index_cmd::run_query(a),
        Command::Serve(a) => serve_cmd::run(a),
        Command::Cache(c) => cache_cmd::run(c),
        Command::Bench(c) => bench_cmd::run(c),
        Command::Perturb(a) => perturb_cmd::run(a),
        Command::Robustness(a) => robustness_cmd::run(a),
    };
    if let Err(err) = result {
        eprintln!("error: {}", error::message(&err));
        std::process::exit(error::exit_code(&err));
    }
}
