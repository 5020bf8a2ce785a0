//! `nonrigid index build|add|refit|merge` and `nonrigid query`: wiring to `nonrigid-index`
//! (the format and search) and `nonrigid-track` (loading and fitting a database).

use crate::error::bad_input;
use crate::track_cmd::operator_parser;
use nonrigid_index::search::AnnKind;
use nonrigid_index::{AnnChoice, Index, IndexError, Source};

/// The approximate structure of `index build --ann-kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AnnKindArg {
    /// The 4-bit quantised scan.
    Scan,
    /// The navigable small-world graph.
    Hnsw,
}
use nonrigid_track::{IndexBuildOptions, OperatorPolicy, RunSelection, TrackError};
use std::path::PathBuf;

/// `nonrigid index` subcommands.
#[derive(clap::Subcommand)]
pub enum IndexCommand {
    /// Fit every selected run on a database and write a self-contained index folder.
    Build(BuildArgs),
    /// Describe more meshes with the index's models (no refit) and append them.
    Add(AddArgs),
    /// Refit every run on all of the index's shapes and rewrite it.
    Refit(RefitArgs),
    /// Join the shards of a `build --shard i/n` job array into one index.
    Merge(MergeArgs),
}

/// Arguments of `nonrigid index build`.
#[derive(clap::Args)]
pub struct BuildArgs {
    /// Database folder (SHREC layout or a folder per class).
    #[arg(long)]
    db: PathBuf,
    /// `all` (every implemented run) or a comma-separated list of run names.
    #[arg(long, default_value = "all")]
    runs: String,
    /// The index folder to write.
    #[arg(long)]
    out: PathBuf,
    /// Per-mesh cache folder (default: OUT/cache); a killed build resumes from it.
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
    /// Worker threads (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// No progress bars or stage lines.
    #[arg(long)]
    quiet: bool,
    /// Leave unusable meshes out instead of stopping.
    #[arg(long)]
    skip_bad: bool,
    /// Warn about (and leave out) meshes the .cla does not list, instead of stopping.
    #[arg(long)]
    allow_unlisted: bool,
    /// Labelled reference benchmark for Multi-Feature's weights.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// `i/n`: describe only every n-th mesh from the i-th (0-based), for a job array; join the
    /// shards with `nonrigid index merge`.
    #[arg(long)]
    shard: Option<String>,
    /// Do not copy the mesh files into the index (no refit, no 3-D view in the service).
    #[arg(long)]
    no_meshes: bool,
    /// Approximate search structures for L1 / L2 / cosine runs: always (default: from 500,000
    /// shapes on).
    #[arg(long, conflicts_with = "no_ann")]
    ann: bool,
    /// No approximate search structure, whatever the size.
    #[arg(long)]
    no_ann: bool,
    /// Which approximate structure: `scan` (4-bit quantised scan, recall independent of the
    /// data) or `hnsw` (navigable graph, sublinear on structured data, slow to build).
    #[arg(long, value_enum, default_value_t = AnnKindArg::Scan)]
    ann_kind: AnnKindArg,
    /// A track report (report.html) of the same database, linked from the index.
    #[arg(long)]
    track_report: Option<String>,
}

/// Arguments of `nonrigid index add`.
#[derive(clap::Args)]
pub struct AddArgs {
    /// The index folder.
    index: PathBuf,
    /// Mesh files to add (any supported format).
    #[arg(required = true)]
    meshes: Vec<PathBuf>,
    /// The class of the added shapes.
    #[arg(long)]
    class: Option<String>,
    /// Do not copy the mesh files into the index.
    #[arg(long)]
    no_meshes: bool,
}

/// Arguments of `nonrigid index refit`.
#[derive(clap::Args)]
pub struct RefitArgs {
    /// The index folder.
    index: PathBuf,
    /// Per-mesh cache folder (default: INDEX/cache).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// No progress bars or stage lines.
    #[arg(long)]
    quiet: bool,
}

/// Arguments of `nonrigid index merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// The shard folders (in any order).
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// The merged index folder.
    #[arg(long)]
    out: PathBuf,
    /// Approximate search structures (4-bit quantised scans) always (default: from 500,000
    /// shapes on).
    #[arg(long)]
    ann: bool,
}

/// Arguments of `nonrigid query`.
#[derive(clap::Args)]
pub struct QueryArgs {
    /// The index folder.
    index: PathBuf,
    /// Query mesh files (any supported format); described in parallel.
    #[arg(required = true)]
    meshes: Vec<PathBuf>,
    /// The run (default: the index's best-ranked run, SV-LSF_kpca50 when present).
    #[arg(long)]
    run: Option<String>,
    /// How many shapes to list per query.
    #[arg(long, default_value_t = 10)]
    top: usize,
    /// JSON instead of a text table.
    #[arg(long)]
    json: bool,
    /// Search through the approximate structure (scan or graph) when the index has one for the
    /// run.
    #[arg(long)]
    ann: bool,
}

fn wrap_index(e: IndexError) -> anyhow::Error {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        anyhow::Error::new(e)
    }
}

fn wrap_track(e: TrackError) -> anyhow::Error {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        anyhow::Error::new(e)
    }
}

/// Parses `i/n`.
fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let parsed = s
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((i, n)) if n > 0 && i < n => Ok((i, n)),
        _ => Err(bad_input(format!(
            "--shard {s:?}: expected i/n with 0 <= i < n (e.g. 0/4)"
        ))),
    }
}

/// Runs `nonrigid index ...`.
pub fn run(cmd: IndexCommand) -> anyhow::Result<()> {
    match cmd {
        IndexCommand::Build(a) => {
            let opts = IndexBuildOptions {
                db: a.db,
                runs: RunSelection::parse(&a.runs),
                out: a.out.clone(),
                cache: a.cache,
                seed: a.seed,
                operator: a.operator,
                jobs: a.jobs,
                quiet: a.quiet,
                skip_bad: a.skip_bad,
                allow_unlisted: a.allow_unlisted,
                reference: a.reference,
                shard: a.shard.as_deref().map(parse_shard).transpose()?,
                keep_meshes: !a.no_meshes,
                ann: if a.ann {
                    AnnChoice::Always
                } else if a.no_ann {
                    AnnChoice::Never
                } else {
                    AnnChoice::Auto
                },
                ann_kind: match a.ann_kind {
                    AnnKindArg::Scan => AnnKind::Scan,
                    AnnKindArg::Hnsw => AnnKind::Hnsw,
                },
                track_report: a.track_report,
            };
            let m = nonrigid_track::build_index(&opts).map_err(wrap_track)?;
            if !a.quiet {
                eprintln!(
                    "wrote an index of {} shapes and {} runs to {}",
                    m.shapes.len(),
                    m.runs.len(),
                    a.out.display()
                );
            }
            Ok(())
        }
        IndexCommand::Add(a) => {
            let mut index = Index::open(&a.index).map_err(wrap_index)?;
            let meshes = nonrigid_index::read_meshes(&a.meshes).map_err(wrap_index)?;
            let sources: Vec<Source> = a
                .meshes
                .iter()
                .map(|p| Source {
                    name: p
                        .file_stem()
                        .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
                    path: p.clone(),
                    class: a.class.clone(),
                })
                .collect();
            let ids = index
                .add(&sources, meshes, !a.no_meshes)
                .map_err(wrap_index)?;
            eprintln!(
                "added {} shapes (ids {}..={}) to {}",
                ids.len(),
                ids.first().copied().unwrap_or(0),
                ids.last().copied().unwrap_or(0),
                a.index.display()
            );
            Ok(())
        }
        IndexCommand::Refit(a) => {
            let mut index = Index::open(&a.index).map_err(wrap_index)?;
            let cache = nonrigid_mesh::cache::DiskCache::new(
                a.cache.unwrap_or_else(|| a.index.join("cache")),
            );
            let progress = nonrigid_track::TrackProgress::new(a.quiet);
            index.refit(&cache, &progress).map_err(wrap_index)?;
            eprintln!(
                "refitted {} runs on {} shapes",
                index.runs().len(),
                index.len()
            );
            Ok(())
        }
        IndexCommand::Merge(a) => {
            let choice = if a.ann {
                AnnChoice::Always
            } else {
                AnnChoice::Auto
            };
            let m = nonrigid_index::merge(&a.shards, &a.out, choice).map_err(wrap_index)?;
            eprintln!(
                "merged {} shards: {} shapes in {}",
                a.shards.len(),
                m.shapes.len(),
                a.out.display()
            );
            Ok(())
        }
    }
}

/// Runs `nonrigid query`.
pub fn run_query(a: QueryArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let index = Index::open(&a.index).map_err(wrap_index)?;
    let run = match a.run {
        Some(r) => r,
        None => index
            .default_run()
            .ok_or_else(|| bad_input(format!("{}: the index has no run", a.index.display())))?
            .to_string(),
    };
    let meshes = nonrigid_index::read_meshes(&a.meshes).map_err(wrap_index)?;
    let t_read = t0.elapsed().as_secs_f64();
    let descs = index.describe(&run, &meshes).map_err(|e| match e {
        IndexError::Method {
            source: nonrigid_methods::MethodError::BadMesh { index: i, reason },
            ..
        } => bad_input(format!("{}: {reason}", a.meshes[i].display())),
        other => wrap_index(other),
    })?;
    let t_describe = t0.elapsed().as_secs_f64() - t_read;
    let results: Vec<Vec<nonrigid_index::search::Hit>> = descs
        .iter()
        .map(|d| index.search(&run, d, a.top, a.ann))
        .collect::<Result<_, _>>()
        .map_err(wrap_index)?;
    let total = t0.elapsed().as_secs_f64();
    let shapes = &index.manifest.shapes;
    if a.json {
        let queries: Vec<serde_json::Value> = a
            .meshes
            .iter()
            .zip(&results)
            .map(|(p, hits)| {
                serde_json::json!({
                    "query": p.display().to_string(),
                    "results": hits.iter().enumerate().map(|(rank, h)| {
                        let s = &shapes[h.shape];
                        serde_json::json!({
                            "rank": rank + 1,
                            "id": h.shape,
                            "name": s.name,
                            "class": s.class,
                            "dissimilarity": h.dissimilarity,
                        })
                    }).collect::<Vec<_>>(),
                })
            })
            .collect();
        let out = serde_json::json!({
            "run": run,
            "index": a.index.display().to_string(),
            "seconds": {"describe": t_describe, "total": total},
            "queries": queries,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    for (p, hits) in a.meshes.iter().zip(&results) {
        println!("query {} ({run})", p.display());
        println!(
            "{:>4}  {:>6}  {:<24} {:<20} {:>14}",
            "rank", "id", "name", "class", "dissimilarity"
        );
        for (rank, h) in hits.iter().enumerate() {
            let s = &shapes[h.shape];
            println!(
                "{:>4}  {:>6}  {:<24} {:<20} {:>14.6}",
                rank + 1,
                h.shape,
                s.name,
                s.class.as_deref().unwrap_or("-"),
                h.dissimilarity
            );
        }
    }
    eprintln!(
        "{} quer{} in {total:.2} s ({t_describe:.2} s describing)",
        a.meshes.len(),
        if a.meshes.len() == 1 { "y" } else { "ies" }
    );
    Ok(())
}
