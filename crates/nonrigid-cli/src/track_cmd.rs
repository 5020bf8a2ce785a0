//! `nonrigid runs|track|describe|matrix`: argument parsing and wiring to `nonrigid-track`.

use crate::error::bad_input;
use nonrigid_mesh::cache::DiskCache;
use nonrigid_methods::registry;
use nonrigid_track::{OperatorPolicy, RunSelection, TrackError, TrackOptions};
use std::path::PathBuf;

/// Arguments of `nonrigid runs`.
#[derive(clap::Args)]
pub struct RunsArgs {
    /// Only the implemented runs.
    #[arg(long)]
    implemented: bool,
}

/// Arguments of `nonrigid track`.
#[derive(clap::Args)]
pub struct TrackArgs {
    /// Database folder (SHREC layout or a folder per class). Default: the small synthetic
    /// benchmark in `nonrigid-data/synth-default`, generated if absent.
    #[arg(long)]
    db: Option<PathBuf>,
    /// `all` (every implemented run) or a comma-separated list of run names.
    #[arg(long, default_value = "all")]
    runs: String,
    /// Output folder: `<run>.matrix`, report.html, table.md, results.json, charts.
    #[arg(long, default_value = nonrigid_track::DEFAULT_OUT)]
    out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// No progress bars or stage lines.
    #[arg(long)]
    quiet: bool,
    /// Leave unusable meshes out of the database (and their classes) instead of stopping.
    #[arg(long)]
    skip_bad: bool,
    /// Warn about (and leave out) meshes the .cla does not list, instead of stopping.
    #[arg(long)]
    allow_unlisted: bool,
    /// Per-mesh cache folder (default: OUT/cache).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Seed of every random step.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Labelled reference benchmark for Multi-Feature's weights (default: a synthetic one in
    /// `nonrigid-data/synth-reference`, generated with another seed).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Make every mesh watertight first (`nonrigid mesh watertight`, cached in
    /// OUT/watertight-db) and run the track on those.
    #[arg(long)]
    watertight: bool,
    /// Voxels along the longest side for --watertight.
    #[arg(long, default_value_t = nonrigid_volume::watertight::DEFAULT_RESOLUTION)]
    watertight_resolution: usize,
    /// Laplace-Beltrami operator of the spectral runs: `default` (each run's own: intrinsic
    /// Delaunay for SNU, CompactBoFHKS and FVF, `auto` for the others), `auto` (cotangent, the
    /// robust intrinsic Delaunay one only where a triangle makes the cotangent one unsafe) or
    /// `intrinsic-delaunay` (the robust intrinsic Delaunay one on every mesh), for every run.
    #[arg(long, default_value = "default", value_parser = operator_parser())]
    operator: OperatorPolicy,
}

/// The `--operator` values (`default`, `auto`, `intrinsic-delaunay`); clap lists them on a bad
/// value.
pub(crate) fn operator_parser() -> impl clap::builder::TypedValueParser<Value = OperatorPolicy> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(OperatorPolicy::ALL.map(OperatorPolicy::name))
        .try_map(|s| s.parse::<OperatorPolicy>())
}

/// Arguments of `nonrigid describe`.
#[derive(clap::Args)]
pub struct DescribeArgs {
    /// The run (Table 1 or baseline name).
    #[arg(long)]
    run: String,
    /// Mesh files.
    #[arg(required = true)]
    meshes: Vec<PathBuf>,
    /// Output folder: one `<mesh stem>.npy` (f32 vector) per mesh.
    #[arg(long, default_value = ".")]
    out: PathBuf,
    /// Fit the run's database-level stage (codebook, PCA) on this database plus the meshes;
    /// without it the fit uses the given meshes alone.
    #[arg(long)]
    db: Option<PathBuf>,
    /// Per-mesh cache folder (default: none).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Seed of every random step.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Laplace-Beltrami operator of the spectral runs: `default` (each run's own: intrinsic
    /// Delaunay for SNU, CompactBoFHKS and FVF, `auto` for the others), `auto` (cotangent, the
    /// robust intrinsic Delaunay one only where a triangle makes the cotangent one unsafe) or
    /// `intrinsic-delaunay` (the robust intrinsic Delaunay one on every mesh), for every run.
    #[arg(long, default_value = "default", value_parser = operator_parser())]
    operator: OperatorPolicy,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Also print per-mesh diagnostics: for EDBCF_AV / EDBCF_NW, the canonical form's SMACOF
    /// stress after each iteration and whether it converged.
    #[arg(long)]
    verbose: bool,
}

/// Arguments of `nonrigid matrix`.
#[derive(clap::Args)]
pub struct MatrixArgs {
    /// The run (Table 1 or baseline name).
    #[arg(long)]
    run: String,
    /// Database folder.
    #[arg(long)]
    db: PathBuf,
    /// Output matrix file (SHREC text).
    #[arg(long)]
    out: PathBuf,
    /// Per-mesh cache folder (default: none).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Seed of every random step.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Laplace-Beltrami operator of the spectral runs: `default` (each run's own: intrinsic
    /// Delaunay for SNU, CompactBoFHKS and FVF, `auto` for the others), `auto` (cotangent, the
    /// robust intrinsic Delaunay one only where a triangle makes the cotangent one unsafe) or
    /// `intrinsic-delaunay` (the robust intrinsic Delaunay one on every mesh), for every run.
    #[arg(long, default_value = "default", value_parser = operator_parser())]
    operator: OperatorPolicy,
    /// No progress bars.
    #[arg(long)]
    quiet: bool,
    /// Leave unusable meshes out instead of stopping.
    #[arg(long)]
    skip_bad: bool,
}

/// A track error as an anyhow error, marked as bad input where it is the user's.
fn wrap(e: TrackError) -> anyhow::Error {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        anyhow::Error::new(e)
    }
}

fn cache_of(dir: Option<PathBuf>) -> DiskCache {
    dir.map_or_else(DiskCache::disabled, DiskCache::new)
}

/// Runs `nonrigid runs`.
pub fn run_runs(a: RunsArgs) -> anyhow::Result<()> {
    println!(
        "{:<22} {:<10} {:<19} {:<19} method",
        "run", "group", "section", "state"
    );
    for r in registry::all_runs() {
        let done = registry::is_implemented(r.name);
        if a.implemented && !done {
            continue;
        }
        println!(
            "{:<22} {:<10} {:<19} {:<19} {}",
            r.name,
            r.participant,
            r.section,
            if done { "implemented" } else { "not yet" },
            r.method
        );
    }
    Ok(())
}

/// Runs `nonrigid track`.
pub fn run_track(a: TrackArgs) -> anyhow::Result<()> {
    let db = if a.watertight {
        let src = match a.db {
            Some(d) => d,
            None => {
                let d = PathBuf::from(nonrigid_track::DEFAULT_DB);
                nonrigid_track::ensure_default_db(&d, &nonrigid_track::TrackProgress::new(a.quiet))
                    .map_err(wrap)?;
                d
            }
        };
        let to = a.out.join("watertight-db");
        Some(crate::mesh_cmd::watertight_database(
            &src,
            &to,
            a.watertight_resolution,
        )?)
    } else {
        a.db
    };
    let opts = TrackOptions {
        db,
        runs: RunSelection::parse(&a.runs),
        out: a.out,
        jobs: a.jobs,
        quiet: a.quiet,
        skip_bad: a.skip_bad,
        allow_unlisted: a.allow_unlisted,
        cache: a.cache,
        seed: a.seed,
        reference: a.reference,
        operator: a.operator,
    };
    let s = nonrigid_track::run_track(&opts).map_err(wrap)?;
    if a.quiet {
        println!("{}", s.out.join("report.html").display());
    }
    Ok(())
}

/// Runs `nonrigid describe`.
pub fn run_describe(a: DescribeArgs) -> anyhow::Result<()> {
    let cache = cache_of(a.cache);
    let descs = nonrigid_track::describe(
        &a.run,
        &a.meshes,
        a.db.as_deref(),
        &cache,
        (a.seed, a.operator),
        a.quiet,
    )
    .map_err(wrap)?;
    std::fs::create_dir_all(&a.out).map_err(|e| anyhow::anyhow!("{}: {e}", a.out.display()))?;
    for (mesh, d) in a.meshes.iter().zip(descs) {
        let name = mesh
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "mesh".into());
        let stem = nonrigid_eval::dataset::mesh_stem(&name)
            .unwrap_or(name.as_str())
            .to_string();
        let path = a.out.join(format!("{stem}.npy"));
        let mut bytes = Vec::new();
        {
            use npyz::WriterBuilder;
            let mut w = npyz::WriteOptions::<f32>::new()
                .default_dtype()
                .shape(&[d.len() as u64])
                .writer(&mut bytes)
                .begin_nd()?;
            w.extend(d.iter().copied())?;
            w.finish()?;
        }
        nonrigid_mesh::cache::write_atomic(&path, &bytes)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        if a.verbose && a.run.starts_with("EDBCF_") {
            let m = nonrigid_mesh::io::read_mesh(mesh).map_err(|e| anyhow::anyhow!("{e}"))?;
            let ctx = nonrigid_methods::family::Context {
                cache: &cache,
                seed: a.seed,
                progress: &nonrigid_methods::family::NoProgress,
                reference: None,
                // EDBCF uses no Laplace-Beltrami operator.
                operator: Default::default(),
            };
            let (stress, converged) =
                nonrigid_methods::edbcf::stress_trace(&m, &m.content_hash(), &a.run, &ctx)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", mesh.display()))?;
            let trace: Vec<String> = stress.iter().map(|s| format!("{s:.6e}")).collect();
            println!(
                "{}: SMACOF stress {} ({} iterations, {})",
                mesh.display(),
                trace.join(" "),
                stress.len().saturating_sub(1),
                if converged {
                    "converged"
                } else {
                    "not converged"
                }
            );
        }
        if !a.quiet {
            eprintln!(
                "{} -> {} ({} values)",
                mesh.display(),
                path.display(),
                d.len()
            );
        }
    }
    Ok(())
}

/// Runs `nonrigid matrix`.
pub fn run_matrix(a: MatrixArgs) -> anyhow::Result<()> {
    let cache = cache_of(a.cache);
    let m = nonrigid_track::matrix(
        &a.run,
        &a.db,
        &a.out,
        &cache,
        (a.seed, a.operator),
        a.quiet,
        a.skip_bad,
    )
    .map_err(wrap)?;
    if !a.quiet {
        eprintln!("wrote {} ({} x {})", a.out.display(), m.n, m.n);
    }
    Ok(())
}
