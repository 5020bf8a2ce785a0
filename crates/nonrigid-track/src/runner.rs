//! Running runs: options, run selection, the track itself, and the one-run `describe` and
//! `matrix` jobs.

use crate::error::{Result, TrackError};
use crate::progress::{timed, StageTime, TrackProgress};
use crate::validate::{validate, BadMesh};
use nonrigid_eval::{evaluate, Dataset, DistMatrix, Evaluation};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_methods::family::{OperatorChoice, OperatorPolicy};
use nonrigid_methods::registry::{self, RunInfo};
use nonrigid_methods::{Context, Family, RunResult, ShapeSet};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Which runs to compute.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RunSelection {
    /// Every implemented run.
    #[default]
    All,
    /// These runs, by their Table 1 (or baseline) names.
    Names(Vec<String>),
}

impl RunSelection {
    /// Parses `all` or a comma-separated list of names.
    pub fn parse(s: &str) -> RunSelection {
        if s.trim().eq_ignore_ascii_case("all") {
            RunSelection::All
        } else {
            RunSelection::Names(
                s.split(',')
                    .map(|n| n.trim().to_string())
                    .filter(|n| !n.is_empty())
                    .collect(),
            )
        }
    }
}

/// Everything `nonrigid track` takes.
#[derive(Debug, Clone)]
pub struct TrackOptions {
    /// The database; `None` uses [`crate::DEFAULT_DB`], generating it when absent.
    pub db: Option<PathBuf>,
    /// The runs to compute.
    pub runs: RunSelection,
    /// The output folder.
    pub out: PathBuf,
    /// Worker threads (`None`: rayon's default, one per core).
    pub jobs: Option<usize>,
    /// No progress bars or stage lines.
    pub quiet: bool,
    /// Leave unusable meshes out instead of stopping.
    pub skip_bad: bool,
    /// Warn (instead of failing) about meshes the `.cla` does not list.
    pub allow_unlisted: bool,
    /// The per-mesh cache folder (`None`: `OUT/cache`).
    pub cache: Option<PathBuf>,
    /// Seed of every random step.
    pub seed: u64,
    /// A labelled reference benchmark for runs that learn weights (Multi-Feature); `None`
    /// generates [`crate::DEFAULT_REFERENCE`] when such a run is selected.
    pub reference: Option<PathBuf>,
    /// Which Laplace-Beltrami operator each spectral run uses (default: each run's own).
    pub operator: OperatorPolicy,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            db: None,
            runs: RunSelection::All,
            out: PathBuf::from(crate::DEFAULT_OUT),
            jobs: None,
            quiet: false,
            skip_bad: false,
            allow_unlisted: false,
            cache: None,
            seed: 0,
            reference: None,
            operator: OperatorPolicy::RunDefault,
        }
    }
}

/// One computed run.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// The run's registry entry (name, participant, section, paper's figures).
    #[serde(skip)]
    pub info: RunInfo,
    /// The run's name.
    pub name: String,
    /// The family that computed it.
    pub family: String,
    /// The family's parameters.
    pub params: String,
    /// The matrix file written.
    pub matrix_path: PathBuf,
    /// The evaluation of the matrix.
    #[serde(skip)]
    pub evaluation: Evaluation,
    /// Seconds of the family's computation (shared by all runs of the family).
    pub family_seconds: f64,
    /// Seconds spent filling this run's matrix.
    pub matrix_seconds: f64,
    /// The family's notes.
    pub notes: Vec<String>,
}

/// What a track computed.
#[derive(Debug, Clone)]
pub struct TrackSummary {
    /// The database folder.
    pub db: PathBuf,
    /// The output folder.
    pub out: PathBuf,
    /// The dataset evaluated (after leaving out bad meshes).
    pub dataset: Dataset,
    /// The runs, in registry order.
    pub runs: Vec<RunSummary>,
    /// Meshes left out by `skip_bad`.
    pub skipped: Vec<BadMesh>,
    /// Loader and mesh-check warnings.
    pub warnings: Vec<String>,
    /// Every stage's time and cache use.
    pub stages: Vec<StageTime>,
    /// Per-mesh cache entries reused and computed.
    pub cache_hits: u64,
    /// Per-mesh cache entries computed.
    pub cache_misses: u64,
    /// Wall-clock seconds of the whole track.
    pub seconds: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// The selected runs, in registry order, checked: unknown names and names of runs not yet
/// implemented are errors.
pub fn resolve_runs(sel: &RunSelection) -> Result<Vec<&'static str>> {
    let all = registry::all_runs();
    match sel {
        RunSelection::All => {
            let v: Vec<&'static str> = all
                .iter()
                .filter(|r| registry::is_implemented(r.name))
                .map(|r| r.name)
                .collect();
            if v.is_empty() {
                return Err(TrackError::Nothing("no run is implemented yet".into()));
            }
            Ok(v)
        }
        RunSelection::Names(names) => {
            if names.is_empty() {
                return Err(TrackError::Nothing("no run named".into()));
            }
            for n in names {
                let Some(info) = all.iter().find(|r| r.name == n) else {
                    return Err(TrackError::UnknownRun(n.clone()));
                };
                if !registry::is_implemented(info.name) {
                    return Err(TrackError::NotImplemented(n.clone()));
                }
            }
            Ok(all
                .iter()
                .filter(|r| names.iter().any(|n| n == r.name))
                .map(|r| r.name)
                .collect())
        }
    }
}

/// Families with the runs wanted from each, in registry order of their first run.
fn plan(runs: &[&'static str]) -> Vec<(Box<dyn Family>, Vec<&'static str>)> {
    let mut out: Vec<(Box<dyn Family>, Vec<&'static str>)> = Vec::new();
    for f in registry::families() {
        let wanted: Vec<&'static str> = runs
            .iter()
            .copied()
            .filter(|r| f.runs().contains(r))
            .collect();
        if !wanted.is_empty() {
            out.push((f, wanted));
        }
    }
    out.sort_by_key(|(_, w)| runs.iter().position(|r| *r == w[0]));
    out
}

fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        b = b.num_threads(j.max(1));
    }
    b.build().map_err(|e| TrackError::Pool(e.to_string()))
}

/// Generates the default small synthetic benchmark ([`nonrigid_synth::SynthParams::default`])
/// in `dir` unless it is complete there (the generator writes `meta.json` last, so a generation
/// that was killed is redone).
pub fn ensure_default_db(dir: &Path, progress: &TrackProgress) -> Result<()> {
    if dir.join("meta.json").is_file() {
        return Ok(());
    }
    progress.println(&format!(
        "generating the default synthetic benchmark in {}",
        dir.display()
    ));
    generate_synth(dir, nonrigid_synth::SynthParams::default(), progress)
}

/// Generates a synthetic benchmark with `params` into `dir`, with a progress bar.
fn generate_synth(
    dir: &Path,
    params: nonrigid_synth::SynthParams,
    progress: &TrackProgress,
) -> Result<()> {
    let total = params.classes * params.per_class;
    timed(progress, "synth", "generate benchmark", total, || {
        nonrigid_synth::generate(&params, dir, |_, _| {
            nonrigid_methods::Progress::tick(progress)
        })
    })
    .map_err(|e| TrackError::Synth {
        path: dir.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(())
}

/// Reads a database's meshes after the validation pass; with `skip_bad` drops bad meshes from
/// the dataset, else stops at the first bad one (in row order).
fn load_validated(
    ds: &mut Dataset,
    skip_bad: bool,
    progress: &TrackProgress,
) -> Result<(ShapeSet, Vec<BadMesh>, Vec<String>)> {
    let v = timed(progress, "track", "validate meshes", ds.len(), || {
        validate(ds, &|| nonrigid_methods::Progress::tick(progress))
    });
    if let Some((_, first)) = v.bad.first() {
        if !skip_bad {
            return Err(TrackError::BadMesh {
                path: first.path.clone(),
                reason: first.reason.clone(),
            });
        }
    }
    let rows: Vec<usize> = v.bad.iter().map(|(i, _)| *i).collect();
    ds.remove(&rows)?;
    for (_, b) in &v.bad {
        progress.println(&format!(
            "left out {} ({}): {}",
            b.name,
            b.path.display(),
            b.reason
        ));
    }
    let meshes: Vec<_> = v.meshes.into_iter().flatten().collect();
    let shapes = timed(progress, "track", "hash meshes", 0, || {
        ShapeSet::new(meshes)
    });
    Ok((
        shapes,
        v.bad.into_iter().map(|(_, b)| b).collect(),
        v.warnings,
    ))
}

/// Loads the reference benchmark for runs that learn weights (only when one is selected).
fn load_reference(
    runs: &[&str],
    opts: &TrackOptions,
    progress: &TrackProgress,
) -> Result<Option<(ShapeSet, Vec<usize>)>> {
    if !runs.contains(&"Multi-Feature") {
        return Ok(None);
    }
    let dir = match &opts.reference {
        Some(d) => d.clone(),
        None => {
            let d = PathBuf::from(crate::DEFAULT_REFERENCE);
            if !d.join("meta.json").is_file() {
                progress.println(&format!(
                    "generating the reference benchmark in {}",
                    d.display()
                ));
                // A seed other than the database's, so the reference is never the database.
                // Half the default benchmark's size: enough models per class for the entropy
                // weights, at half the eigen-solves.
                let defaults = nonrigid_synth::SynthParams::default();
                let params = nonrigid_synth::SynthParams {
                    per_class: defaults.per_class / 2,
                    topology_changed: 1,
                    seed: defaults.seed.wrapping_add(1),
                    ..defaults
                };
                generate_synth(&d, params, progress)?;
            }
            d
        }
    };
    let (mut ds, _) = Dataset::load(&dir, false)?;
    let (shapes, _, _) = load_validated(&mut ds, true, progress)?;
    Ok(Some((shapes, ds.class_of.clone())))
}

/// Computes the wanted runs of every family on `shapes`, each in `ctx` with its operator under
/// `operator`, returning each result with its family's id, parameters and seconds.
fn compute_all(
    runs: &[&'static str],
    shapes: &ShapeSet,
    ctx: &Context,
    operator: OperatorPolicy,
    progress: &TrackProgress,
) -> Result<Vec<(RunResult, String, String, f64)>> {
    let mut out = Vec::new();
    for (family, wanted) in plan(runs) {
        progress.set_family(family.id());
        let t0 = Instant::now();
        let ctx = operator.context_for(ctx, family.as_ref());
        let results =
            family
                .compute(shapes, &wanted, &ctx)
                .map_err(|source| TrackError::Method {
                    family: family.id().to_string(),
                    source,
                })?;
        let secs = t0.elapsed().as_secs_f64();
        for r in results {
            out.push((r, family.id().to_string(), family.params(), secs));
        }
    }
    Ok(out)
}

/// Runs the track (see the crate doc).
pub fn run_track(opts: &TrackOptions) -> Result<TrackSummary> {
    let pool = pool(opts.jobs)?;
    let threads = pool.current_num_threads();
    pool.install(|| run_track_in_pool(opts, threads))
}

fn run_track_in_pool(opts: &TrackOptions, threads: usize) -> Result<TrackSummary> {
    let t_all = Instant::now();
    let progress = TrackProgress::new(opts.quiet);
    let runs = resolve_runs(&opts.runs)?;
    let db = match &opts.db {
        Some(d) => d.clone(),
        None => {
            let d = PathBuf::from(crate::DEFAULT_DB);
            ensure_default_db(&d, &progress)?;
            d
        }
    };
    let (mut ds, mut warnings) = Dataset::load(&db, opts.allow_unlisted)?;
    let (shapes, skipped, mesh_warnings) = load_validated(&mut ds, opts.skip_bad, &progress)?;
    warnings.extend(mesh_warnings);
    if shapes.is_empty() {
        return Err(TrackError::Nothing(format!(
            "no usable mesh in {}",
            db.display()
        )));
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| TrackError::io(&opts.out, e))?;
    let cache_dir = opts
        .cache
        .clone()
        .unwrap_or_else(|| opts.out.join(crate::CACHE_SUBDIR));
    let cache = DiskCache::new(&cache_dir);
    let reference = load_reference(&runs, opts, &progress)?;
    let ctx = Context {
        cache: &cache,
        seed: opts.seed,
        progress: &progress,
        reference: reference.as_ref().map(|(s, c)| (s, c.as_slice())),
        // Set per family by `compute_all`.
        operator: OperatorChoice::Auto,
    };
    progress.println(&format!(
        "{} models in {} classes from {}; runs: {}",
        ds.len(),
        ds.class_names.len(),
        db.display(),
        runs.join(", ")
    ));
    let computed = compute_all(&runs, &shapes, &ctx, opts.operator, &progress)?;
    let mut summaries = Vec::new();
    for (result, family, params, family_seconds) in computed {
        let t0 = Instant::now();
        let m = timed(
            &progress,
            &family,
            &format!("matrix {}", result.name),
            0,
            || result.matrix(),
        );
        let matrix = DistMatrix::new(shapes.len(), m).map_err(|e| TrackError::Method {
            family: family.clone(),
            source: nonrigid_methods::MethodError::Failed(format!("run {}: {e}", result.name)),
        })?;
        let path = opts.out.join(format!("{}.matrix", result.name));
        matrix.write_shrec(&path)?;
        let matrix_seconds = t0.elapsed().as_secs_f64();
        let evaluation = timed(
            &progress,
            "track",
            &format!("evaluate {}", result.name),
            0,
            || evaluate(&matrix, &ds.class_of, &ds.class_names),
        );
        let info = registry::find(&result.name)
            .ok_or_else(|| TrackError::UnknownRun(result.name.clone()))?;
        summaries.push(RunSummary {
            info,
            name: result.name.clone(),
            family,
            params,
            matrix_path: path,
            evaluation,
            family_seconds,
            matrix_seconds,
            notes: result.notes.clone(),
        });
    }
    summaries.sort_by_key(|s| runs.iter().position(|r| *r == s.name));
    let evals: Vec<(String, Evaluation)> = summaries
        .iter()
        .map(|s| (s.name.clone(), s.evaluation.clone()))
        .collect();
    timed(&progress, "track", "write tables and charts", 0, || {
        nonrigid_eval::write_outputs(&opts.out, &evals)
    })?;
    let (cache_hits, cache_misses) = progress.cache_counts();
    let mut summary = TrackSummary {
        db,
        out: opts.out.clone(),
        dataset: ds,
        runs: summaries,
        skipped,
        warnings,
        stages: progress.stages(),
        cache_hits,
        cache_misses,
        seconds: t_all.elapsed().as_secs_f64(),
        threads,
    };
    crate::report::write_report(&summary)?;
    summary.seconds = t_all.elapsed().as_secs_f64();
    if !opts.quiet {
        eprint!(
            "{}",
            nonrigid_eval::report::text_table(&evals, Default::default())
        );
        eprintln!(
            "wrote {} matrices, report.html and tables to {} in {:.1} s",
            summary.runs.len(),
            opts.out.display(),
            summary.seconds
        );
    }
    Ok(summary)
}

/// One run's descriptors of `meshes`. The database-level fit (codebooks, PCA) of a run is made
/// on the shape set computed: the given meshes alone, or, with `db`, the database's meshes
/// followed by the given ones (only the given meshes' descriptors are returned). `(seed,
/// operator)`: the seed of every random step and the operator policy of the spectral runs.
pub fn describe(
    run: &str,
    meshes: &[PathBuf],
    db: Option<&Path>,
    cache: &DiskCache,
    (seed, operator): (u64, OperatorPolicy),
    quiet: bool,
) -> Result<Vec<Vec<f32>>> {
    let runs = resolve_runs(&RunSelection::Names(vec![run.to_string()]))?;
    let progress = TrackProgress::new(quiet);
    let mut all = Vec::new();
    if let Some(db) = db {
        let (mut ds, _) = Dataset::load(db, false)?;
        let (shapes, _, _) = load_validated(&mut ds, true, &progress)?;
        all.extend(shapes.meshes);
    }
    let first = all.len();
    for p in meshes {
        let m = nonrigid_mesh::io::read_mesh(p).map_err(|e| TrackError::BadMesh {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        crate::validate::usable(&m).map_err(|reason| TrackError::BadMesh {
            path: p.clone(),
            reason,
        })?;
        all.push(m);
    }
    let shapes = ShapeSet::new(all);
    let (result, _) = compute_one(run, &runs, &shapes, cache, (seed, operator), &progress)?;
    Ok(result.descriptors[first..].to_vec())
}

/// Computes the single run `run` (resolved as `runs`) on `shapes`, with the default reference
/// benchmark where the run needs one; returns the result and its family's id.
fn compute_one(
    run: &str,
    runs: &[&'static str],
    shapes: &ShapeSet,
    cache: &DiskCache,
    (seed, operator): (u64, OperatorPolicy),
    progress: &TrackProgress,
) -> Result<(RunResult, String)> {
    let ref_opts = TrackOptions {
        seed,
        ..TrackOptions::default()
    };
    let reference = load_reference(runs, &ref_opts, progress)?;
    let ctx = Context {
        cache,
        seed,
        progress,
        reference: reference.as_ref().map(|(s, c)| (s, c.as_slice())),
        operator: OperatorChoice::Auto,
    };
    let (result, family, ..) = compute_all(runs, shapes, &ctx, operator, progress)?
        .pop()
        .ok_or_else(|| TrackError::NotImplemented(run.to_string()))?;
    Ok((result, family))
}

/// One run's dissimilarity matrix on a database, written to `out` (SHREC text); bad meshes
/// stop it unless `skip_bad`. `(seed, operator)` as for [`describe`].
pub fn matrix(
    run: &str,
    db: &Path,
    out: &Path,
    cache: &DiskCache,
    (seed, operator): (u64, OperatorPolicy),
    quiet: bool,
    skip_bad: bool,
) -> Result<DistMatrix> {
    let runs = resolve_runs(&RunSelection::Names(vec![run.to_string()]))?;
    let progress = TrackProgress::new(quiet);
    let (mut ds, _) = Dataset::load(db, false)?;
    let (shapes, _, _) = load_validated(&mut ds, skip_bad, &progress)?;
    let (result, family) = compute_one(run, &runs, &shapes, cache, (seed, operator), &progress)?;
    let m = DistMatrix::new(shapes.len(), result.matrix()).map_err(|e| TrackError::Method {
        family,
        source: nonrigid_methods::MethodError::Failed(format!("run {run}: {e}")),
    })?;
    m.write_shrec(out)?;
    Ok(m)
}

/// Everything `nonrigid index build` takes.
#[derive(Debug, Clone)]
pub struct IndexBuildOptions {
    /// The database folder.
    pub db: PathBuf,
    /// The runs to index.
    pub runs: RunSelection,
    /// The index folder.
    pub out: PathBuf,
    /// The per-mesh cache folder (`None`: `OUT/cache`).
    pub cache: Option<PathBuf>,
    /// Seed of every random step.
    pub seed: u64,
    /// Which Laplace-Beltrami operator each spectral run uses (recorded in the index).
    pub operator: OperatorPolicy,
    /// Worker threads (`None`: one per core).
    pub jobs: Option<usize>,
    /// No progress bars or stage lines.
    pub quiet: bool,
    /// Leave unusable meshes out instead of stopping.
    pub skip_bad: bool,
    /// Warn (instead of failing) about meshes the `.cla` does not list.
    pub allow_unlisted: bool,
    /// A labelled reference benchmark for Multi-Feature (`None`: the generated one).
    pub reference: Option<PathBuf>,
    /// `Some((i, n))`: only every n-th mesh from the i-th.
    pub shard: Option<(usize, usize)>,
    /// Copy the mesh files into the index (for refit and the 3-D view).
    pub keep_meshes: bool,
    /// When to build approximate search structures.
    pub ann: nonrigid_index::AnnChoice,
    /// Which approximate structure (quantised scan or graph).
    pub ann_kind: nonrigid_index::search::AnnKind,
    /// A track report to link from the index.
    pub track_report: Option<String>,
}

/// Builds an index of a database: the validation pass, every selected run's fit on the whole
/// database (the same fit/describe path as the track) and the index files.
pub fn build_index(opts: &IndexBuildOptions) -> Result<nonrigid_index::manifest::Manifest> {
    let pool = pool(opts.jobs)?;
    pool.install(|| {
        let progress = TrackProgress::new(opts.quiet);
        let runs = resolve_runs(&opts.runs)?;
        let (mut ds, _) = Dataset::load(&opts.db, opts.allow_unlisted)?;
        let (shapes, _, _) = load_validated(&mut ds, opts.skip_bad, &progress)?;
        if shapes.is_empty() {
            return Err(TrackError::Nothing(format!(
                "no usable mesh in {}",
                opts.db.display()
            )));
        }
        let ref_opts = TrackOptions {
            reference: opts.reference.clone(),
            seed: opts.seed,
            ..TrackOptions::default()
        };
        let reference = load_reference(&runs, &ref_opts, &progress)?;
        let sources: Vec<nonrigid_index::Source> = (0..ds.len())
            .map(|i| nonrigid_index::Source {
                name: ds.names[i].clone(),
                path: ds.mesh_paths[i].clone(),
                class: ds.class_names.get(ds.class_of[i]).cloned(),
            })
            .collect();
        let cache_dir = opts
            .cache
            .clone()
            .unwrap_or_else(|| opts.out.join(crate::CACHE_SUBDIR));
        let cache = DiskCache::new(&cache_dir);
        let plan = plan(&runs);
        progress.println(&format!(
            "indexing {} models from {}; runs: {}",
            ds.len(),
            opts.db.display(),
            runs.join(", ")
        ));
        let build = nonrigid_index::BuildOptions {
            write: nonrigid_index::WriteOptions {
                seed: opts.seed,
                operator: opts.operator,
                source: Some(opts.db.display().to_string()),
                track_report: opts.track_report.clone(),
                keep_meshes: opts.keep_meshes,
                ann: opts.ann,
                ann_kind: opts.ann_kind,
            },
            cache: &cache,
            progress: &progress,
            reference: reference.as_ref().map(|(s, c)| (s, c.as_slice())),
            shard: opts.shard,
        };
        Ok(nonrigid_index::build(
            &opts.out, &sources, &shapes, &plan, &build,
        )?)
    })
}
