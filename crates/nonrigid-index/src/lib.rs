//! A retrieval index: every run's fitted model and every shape's descriptor, persisted in one
//! folder, so that any new mesh can be described with the same models and searched against the
//! collection without recomputing anything (fit once, describe any mesh, search; the split of
//! scikit-learn's `fit` / `transform` and Faiss's `train` / `add` / `search`).
//!
//! The folder's layout is in [`manifest`]; it is plain JSON, `.npy` and model files, so an index
//! can be used from numpy without this crate. [`build`] writes one from fitted families,
//! [`Index::open`] reads it back, [`Index::describe`] and [`Index::query`] describe and search,
//! [`Index::add`] appends shapes without refitting, [`Index::refit`] refits on every shape, and
//! [`merge`] joins the shards of a sharded build. Every write goes to new files first and the
//! manifest, written last and atomically, switches to them: a killed command leaves the index as
//! it was.
//!
//! ```
//! use nonrigid_index::store::Descriptors;
//! use nonrigid_index::search::exact_top_k;
//! let rows = Descriptors::from_rows(&[vec![0.0, 0.0], vec![1.0, 0.0], vec![0.0, 3.0]]);
//! let l1 = |a: &[f32], b: &[f32]| nonrigid_encode::Distance::L1.eval(a, b);
//! let hits = exact_top_k(&rows, &[0.9, 0.0], &l1, 2);
//! assert_eq!(hits[0].shape, 1);
//! assert_eq!(hits[1].shape, 0);
//! ```

pub mod fastscan;
pub mod hnsw;
pub mod manifest;
pub mod search;
pub mod store;

use manifest::{FamilyEntry, Manifest, RunEntry, ShapeEntry, Shard, FORMAT, FORMAT_VERSION};
use nonrigid_mesh::{cache::DiskCache, TriMesh};
use nonrigid_methods::family::{one_shape_per_thread, NoProgress, OperatorChoice, OperatorPolicy};
use nonrigid_methods::{Context, Description, Family, MethodError, Model, Progress, ShapeSet};
use search::{Ann, AnnKind, AnnParams, Hit};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use store::Descriptors;

/// Collections at least this large get an approximate search structure by default: below it
/// the exact scan takes a few milliseconds and needs nothing built (measured in
/// `docs/benchmarks.md`).
pub const ANN_AUTO_SHAPES: usize = 500_000;

/// What went wrong with an index; each names the file, run or shape.
#[derive(Debug, thiserror::Error)]
pub enum IndexError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The folder is not an index this build can read (no manifest, another format version,
    /// inconsistent files).
    #[error("{0}")]
    Format(String),
    /// A run the index does not hold.
    #[error("the index has no run {0:?} (it has {1})")]
    UnknownRun(String, String),
    /// A mesh that cannot be described.
    #[error("{}: {reason}", path.display())]
    BadMesh {
        /// The mesh file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A family failed.
    #[error("family {family}: {source}")]
    Method {
        /// The family's id.
        family: String,
        /// What failed.
        source: MethodError,
    },
    /// Shards that do not belong together, or arguments that do not fit the index.
    #[error("{0}")]
    Invalid(String),
}

impl IndexError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        IndexError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// True when the user's input is at fault (a bad mesh, an unknown run, a folder that is not
    /// a usable index): the CLI exits with 2.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, IndexError::Io { .. })
            && !matches!(
                self,
                IndexError::Method {
                    source: MethodError::Io(_),
                    ..
                }
            )
    }
}

fn method(family: &str) -> impl Fn(MethodError) -> IndexError + '_ {
    move |source| IndexError::Method {
        family: family.to_string(),
        source,
    }
}

/// One shape given to [`build`] or [`Index::add`]: where its mesh came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// The model name.
    pub name: String,
    /// The mesh file (copied into the index when meshes are kept).
    pub path: PathBuf,
    /// Its class, if known.
    pub class: Option<String>,
}

/// When to build approximate search graphs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AnnChoice {
    /// Never.
    Never,
    /// For every L1 / L2 / cosine run.
    Always,
    /// For those runs when the collection has at least [`ANN_AUTO_SHAPES`] shapes.
    #[default]
    Auto,
}

impl AnnChoice {
    fn wanted(self, shapes: usize) -> bool {
        match self {
            AnnChoice::Never => false,
            AnnChoice::Always => true,
            AnnChoice::Auto => shapes >= ANN_AUTO_SHAPES,
        }
    }
}

/// How an index is written.
#[derive(Debug, Clone, Default)]
pub struct WriteOptions {
    /// Seed of the fits (recorded; describing uses it).
    pub seed: u64,
    /// Operator policy of the spectral fits (recorded; describing uses each model's operator).
    pub operator: OperatorPolicy,
    /// The database, as given (recorded).
    pub source: Option<String>,
    /// A track report made alongside (recorded, linked by the service).
    pub track_report: Option<String>,
    /// Copy each mesh file into the index (needed by `refit` and the 3-D view).
    pub keep_meshes: bool,
    /// When to build approximate search structures.
    pub ann: AnnChoice,
    /// Which structure: the quantised scan (default) or the graph.
    pub ann_kind: AnnKind,
}

/// One family fitted and its shapes described: what [`write()`] stores.
pub struct Fitted<'f> {
    /// The family.
    pub family: &'f dyn Family,
    /// Its fitted model.
    pub model: Model,
    /// One description per shape written, in the order of the shapes given to [`write()`].
    pub described: Vec<Description>,
}

/// Fits every family of `plan` on `shapes` and describes the shapes at positions `rows`
/// (every shape when `None`), each family in `ctx` with its operator under `operator`; the
/// track and [`build`] share this path.
pub fn fit_and_describe<'f>(
    plan: &'f [(Box<dyn Family>, Vec<&'static str>)],
    shapes: &ShapeSet,
    rows: Option<&[usize]>,
    ctx: &Context,
    operator: OperatorPolicy,
) -> Result<Vec<Fitted<'f>>, IndexError> {
    let subset = rows.map(|r| {
        let meshes = r.iter().map(|&i| shapes.meshes[i].clone()).collect();
        let hashes = r.iter().map(|&i| shapes.hashes[i].clone()).collect();
        ShapeSet { meshes, hashes }
    });
    plan.iter()
        .map(|(family, wanted)| {
            let f: &dyn Family = family.as_ref();
            let ctx = &operator.context_for(ctx, f);
            let model = f.fit(shapes, wanted, ctx).map_err(method(f.id()))?;
            let described = f
                .describe_all(&model, subset.as_ref().unwrap_or(shapes), ctx)
                .map_err(method(f.id()))?;
            Ok(Fitted {
                family: f,
                model,
                described,
            })
        })
        .collect()
}

/// The shape entries of `sources` / `shapes`, with ids `ids`.
fn shape_entries(sources: &[Source], shapes: &ShapeSet, ids: &[usize]) -> Vec<ShapeEntry> {
    use rayon::prelude::*;
    ids.par_iter()
        .zip(sources.par_iter().zip(shapes.meshes.par_iter()))
        .zip(shapes.hashes.par_iter())
        .map(|((&id, (s, m)), h)| ShapeEntry {
            id,
            name: s.name.clone(),
            file: s
                .path
                .file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
            hash: h.clone(),
            class: s.class.clone(),
            vertices: m.num_vertices(),
            faces: m.num_faces(),
            watertight: nonrigid_mesh::check::check(m).watertight,
            mesh: None,
        })
        .collect()
}

/// A file name safe on every system, from a run or family name.
fn file_stem(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A fresh generation tag for files that replace earlier ones (`""` for a new index).
fn generation(dir: &Path) -> String {
    if !dir.join("manifest.json").exists() {
        return String::new();
    }
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!(".g{stamp:x}")
}

fn write_file(dir: &Path, rel: &str, bytes: &[u8]) -> Result<(), IndexError> {
    let path = dir.join(rel);
    nonrigid_mesh::cache::write_atomic(&path, bytes).map_err(|e| IndexError::io(&path, e))
}

/// The shapes an index file set holds: where each came from, the meshes, and their ids.
#[derive(Clone, Copy)]
pub struct Written<'a> {
    /// Where each shape came from.
    pub sources: &'a [Source],
    /// The shapes, in the order of their descriptions.
    pub shapes: &'a ShapeSet,
    /// Their ids (`0..N` for a whole database; a shard's every n-th).
    pub ids: &'a [usize],
}

/// Writes an index of the shapes of `written` (described by `fitted`, whose models were fitted
/// on the shapes with content hashes `fitted_ids`, in id order) into `dir`: models,
/// descriptors, approximate graphs, mesh copies, and the manifest last.
pub fn write(
    dir: &Path,
    written: &Written,
    fitted: &[Fitted],
    fitted_ids: &[String],
    shard: Option<Shard>,
    opts: &WriteOptions,
) -> Result<Manifest, IndexError> {
    let Written {
        sources,
        shapes,
        ids,
    } = *written;
    std::fs::create_dir_all(dir).map_err(|e| IndexError::io(dir, e))?;
    let gen = generation(dir);
    let id_of_hash = |h: &String| fitted_ids.iter().position(|x| x == h);
    let mut manifest = Manifest {
        format: FORMAT.to_string(),
        format_version: FORMAT_VERSION,
        nonrigid_version: env!("CARGO_PKG_VERSION").to_string(),
        seed: opts.seed,
        operator: opts.operator,
        source: opts.source.clone(),
        track_report: opts.track_report.clone(),
        shard,
        families: Vec::new(),
        runs: Vec::new(),
        shapes: shape_entries(sources, shapes, ids),
    };
    let total = shard.map_or(ids.len(), |s| s.total);
    for f in fitted {
        let fam = f.family;
        let model_rel = format!("models/{}{gen}.model", file_stem(fam.id()));
        write_file(
            dir,
            &model_rel,
            &f.model.to_bytes().map_err(method(fam.id()))?,
        )?;
        manifest.families.push(FamilyEntry {
            id: fam.id().to_string(),
            params: f.model.header.params.clone(),
            model: model_rel,
            model_version: f.model.header.version,
            runs: f.model.runs().to_vec(),
            fitted_on: f
                .model
                .header
                .fitted_on
                .iter()
                .filter_map(id_of_hash)
                .collect(),
            notes: f.model.header.notes.clone(),
        });
        for (j, run) in f.model.runs().iter().enumerate() {
            let rows: Vec<Vec<f32>> = f
                .described
                .iter()
                .map(|d| d.descriptors.get(j).cloned().unwrap_or_default())
                .collect();
            let desc = Descriptors::from_rows(&rows);
            let stem = file_stem(run);
            let rel = format!("descriptors/{stem}{gen}.npy");
            let off_rel = format!("descriptors/{stem}{gen}.offsets.npy");
            desc.write(&dir.join(&rel), &dir.join(&off_rel))?;
            let distance = fam.standard_distance(&f.model, run);
            let mut entry = RunEntry {
                name: run.clone(),
                family: fam.id().to_string(),
                distance,
                dim: desc.dim(),
                descriptors: rel,
                offsets: desc.dim().is_none().then_some(off_rel),
                ann: None,
            };
            if let Some(d) = distance.filter(|d| Ann::supports(*d) && shard.is_none()) {
                if opts.ann.wanted(total) && desc.dim().is_some() {
                    entry.ann = Some(write_ann(
                        dir,
                        &stem,
                        &gen,
                        &desc,
                        d,
                        opts.seed,
                        opts.ann_kind,
                    )?);
                }
            }
            manifest.runs.push(entry);
        }
    }
    if opts.keep_meshes {
        for (e, s) in manifest.shapes.iter_mut().zip(sources) {
            let rel = format!("meshes/{:06}-{}", e.id, file_stem(&e.file));
            let bytes = std::fs::read(&s.path).map_err(|err| IndexError::io(&s.path, err))?;
            write_file(dir, &rel, &bytes)?;
            e.mesh = Some(rel);
        }
    }
    sort_runs(&mut manifest);
    write_manifest(dir, &manifest)?;
    Ok(manifest)
}

fn write_ann(
    dir: &Path,
    stem: &str,
    gen: &str,
    desc: &Descriptors,
    d: nonrigid_encode::Distance,
    seed: u64,
    kind: AnnKind,
) -> Result<String, IndexError> {
    let params = AnnParams {
        seed,
        ..AnnParams::default()
    };
    let ann = Ann::build_kind(desc, d, kind, params)
        .ok_or_else(|| IndexError::Invalid(format!("no approximate search for {d:?} runs")))?;
    let rel = format!("ann/{stem}{gen}.{}", kind.extension());
    write_file(dir, &rel, &ann.to_bytes().map_err(IndexError::Format)?)?;
    Ok(rel)
}

/// Runs in registry order (the order `nonrigid runs` lists them).
fn sort_runs(m: &mut Manifest) {
    let all = nonrigid_methods::registry::all_runs();
    m.runs.sort_by_key(|r| {
        all.iter()
            .position(|x| x.name == r.name)
            .unwrap_or(usize::MAX)
    });
}

fn write_manifest(dir: &Path, m: &Manifest) -> Result<(), IndexError> {
    let json =
        serde_json::to_vec_pretty(m).map_err(|e| IndexError::Format(format!("manifest: {e}")))?;
    write_file(dir, "manifest.json", &json)
}

/// Removes files of the index folder that the manifest no longer names (after an update).
fn remove_stale(dir: &Path, m: &Manifest) {
    let mut keep: Vec<String> = m.families.iter().map(|f| f.model.clone()).collect();
    for r in &m.runs {
        keep.push(r.descriptors.clone());
        keep.extend(r.offsets.clone());
        keep.extend(r.ann.clone());
    }
    keep.extend(m.shapes.iter().filter_map(|s| s.mesh.clone()));
    for sub in ["models", "descriptors", "ann"] {
        let Ok(entries) = std::fs::read_dir(dir.join(sub)) else {
            continue;
        };
        for e in entries.flatten() {
            let rel = format!("{sub}/{}", e.file_name().to_string_lossy());
            if !keep.contains(&rel) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// Everything [`build`] needs besides the shapes.
pub struct BuildOptions<'a> {
    /// How the index is written.
    pub write: WriteOptions,
    /// The per-mesh cache of the fits and descriptions (a killed build resumes from it).
    pub cache: &'a DiskCache,
    /// Stage progress.
    pub progress: &'a dyn Progress,
    /// The labelled reference for runs that learn weights (Multi-Feature).
    pub reference: Option<(&'a ShapeSet, &'a [usize])>,
    /// `Some((i, n))`: describe only every n-th shape from the i-th (one shard of a job array).
    pub shard: Option<(usize, usize)>,
}

/// Fits `plan` on `shapes` and writes the index to `dir` (one shard of it with
/// [`BuildOptions::shard`]; every shard fits the same models, so merged shards equal an
/// unsharded build bit for bit).
pub fn build(
    dir: &Path,
    sources: &[Source],
    shapes: &ShapeSet,
    plan: &[(Box<dyn Family>, Vec<&'static str>)],
    opts: &BuildOptions,
) -> Result<Manifest, IndexError> {
    if sources.len() != shapes.len() {
        return Err(IndexError::Invalid(format!(
            "{} sources for {} shapes",
            sources.len(),
            shapes.len()
        )));
    }
    if shapes.is_empty() {
        return Err(IndexError::Invalid("no shape to index".into()));
    }
    let n = shapes.len();
    let (ids, shard): (Vec<usize>, Option<Shard>) = match opts.shard {
        None => ((0..n).collect(), None),
        Some((i, count)) => {
            if count == 0 || i >= count {
                return Err(IndexError::Invalid(format!(
                    "shard {i}/{count}: need 0 <= i < n"
                )));
            }
            (
                (i..n).step_by(count).collect(),
                Some(Shard {
                    index: i,
                    count,
                    total: n,
                }),
            )
        }
    };
    let ctx = Context {
        cache: opts.cache,
        seed: opts.write.seed,
        progress: opts.progress,
        reference: opts.reference,
        // Set per family by `fit_and_describe`.
        operator: OperatorChoice::Auto,
    };
    let fitted = fit_and_describe(
        plan,
        shapes,
        shard.map(|_| ids.as_slice()),
        &ctx,
        opts.write.operator,
    )?;
    let sub_sources: Vec<Source> = ids.iter().map(|&i| sources[i].clone()).collect();
    let sub_shapes = ShapeSet {
        meshes: ids.iter().map(|&i| shapes.meshes[i].clone()).collect(),
        hashes: ids.iter().map(|&i| shapes.hashes[i].clone()).collect(),
    };
    let written = Written {
        sources: &sub_sources,
        shapes: &sub_shapes,
        ids: &ids,
    };
    write(dir, &written, &fitted, &shapes.hashes, shard, &opts.write)
}

/// Reads and checks a manifest.
pub fn read_manifest(dir: &Path) -> Result<Manifest, IndexError> {
    let path = dir.join("manifest.json");
    let bytes = std::fs::read(&path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            IndexError::Format(format!(
                "{}: not an index (no manifest.json; `nonrigid index build` makes one)",
                dir.display()
            ))
        } else {
            IndexError::io(&path, e)
        }
    })?;
    let v: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| IndexError::Format(format!("{}: {e}", path.display())))?;
    if v.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
        return Err(IndexError::Format(format!(
            "{}: not a nonrigid index manifest",
            path.display()
        )));
    }
    let version = v.get("format_version").and_then(|f| f.as_u64());
    if version != Some(FORMAT_VERSION as u64) {
        return Err(IndexError::Format(format!(
            "{}: index format version {}, this nonrigid reads version {FORMAT_VERSION}: \
             rebuild the index with `nonrigid index build`",
            dir.display(),
            version.map_or_else(|| "missing".to_string(), |v| v.to_string())
        )));
    }
    serde_json::from_value(v).map_err(|e| IndexError::Format(format!("{}: {e}", path.display())))
}

/// An index opened for describing and searching.
pub struct Index {
    dir: PathBuf,
    /// What the index holds.
    pub manifest: Manifest,
    families: Vec<Box<dyn Family>>,
    models: Vec<Model>,
    descriptors: Vec<OnceLock<Descriptors>>,
    anns: Vec<OnceLock<Option<Ann>>>,
}

impl Index {
    /// Opens the index in `dir` with the registry's families.
    pub fn open(dir: &Path) -> Result<Index, IndexError> {
        Index::open_with(dir, nonrigid_methods::registry::families())
    }

    /// Opens the index in `dir` with these families (tests and library use with other
    /// parameters); each of the index's families must be among them with the same parameters.
    pub fn open_with(dir: &Path, available: Vec<Box<dyn Family>>) -> Result<Index, IndexError> {
        let manifest = read_manifest(dir)?;
        let mut available: Vec<Option<Box<dyn Family>>> = available.into_iter().map(Some).collect();
        let mut families = Vec::new();
        let mut models = Vec::new();
        for fe in &manifest.families {
            let slot = available
                .iter_mut()
                .find(|f| f.as_ref().is_some_and(|f| f.id() == fe.id))
                .and_then(Option::take)
                .ok_or_else(|| {
                    IndexError::Format(format!(
                        "the index needs family {}, which this nonrigid does not have",
                        fe.id
                    ))
                })?;
            if slot.params() != fe.params {
                return Err(IndexError::Format(format!(
                    "family {} was fitted with other parameters than this nonrigid's \
                     ({:?} vs {:?}): refit the index (`nonrigid index refit`)",
                    fe.id,
                    fe.params,
                    slot.params()
                )));
            }
            let path = dir.join(&fe.model);
            let bytes = std::fs::read(&path).map_err(|e| IndexError::io(&path, e))?;
            let model = Model::from_bytes(slot.as_ref(), &bytes)
                .map_err(|e| IndexError::Format(format!("{}: {e}", path.display())))?;
            // Queries are described with the model's operator, which must be the one the
            // manifest's policy gives its family.
            let expected = manifest.operator.resolve(slot.as_ref());
            if model.header.operator != expected {
                return Err(IndexError::Format(format!(
                    "{}: the {} model was fitted with operator {}, the index's policy {} gives {}",
                    path.display(),
                    fe.id,
                    model.header.operator,
                    manifest.operator,
                    expected
                )));
            }
            families.push(slot);
            models.push(model);
        }
        let runs = manifest.runs.len();
        Ok(Index {
            dir: dir.to_path_buf(),
            manifest,
            families,
            models,
            descriptors: (0..runs).map(|_| OnceLock::new()).collect(),
            anns: (0..runs).map(|_| OnceLock::new()).collect(),
        })
    }

    /// The index folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.manifest.shapes.len()
    }

    /// True when the index holds no shape.
    pub fn is_empty(&self) -> bool {
        self.manifest.shapes.is_empty()
    }

    /// The run names, in registry order.
    pub fn runs(&self) -> Vec<&str> {
        self.manifest.runs.iter().map(|r| r.name.as_str()).collect()
    }

    /// The run a query uses when none is named: the index's run with the best DCG in the
    /// paper's Table 1 (SV-LSF_kpca50 when present), else its first run in registry order.
    pub fn default_run(&self) -> Option<&str> {
        let dcg = |name: &str| {
            nonrigid_methods::registry::find(name)
                .and_then(|r| r.paper)
                .map_or(f64::NEG_INFINITY, |p| p[4])
        };
        // The first (in registry order) of the best: runs without paper figures rank last.
        let mut best: Option<(&RunEntry, f64)> = None;
        for r in &self.manifest.runs {
            let d = dcg(&r.name);
            if best.is_none_or(|(_, b)| d > b) {
                best = Some((r, d));
            }
        }
        best.map(|(r, _)| r.name.as_str())
    }

    fn run_pos(&self, run: &str) -> Result<usize, IndexError> {
        self.manifest
            .runs
            .iter()
            .position(|r| r.name == run)
            .ok_or_else(|| IndexError::UnknownRun(run.to_string(), self.runs().join(", ")))
    }

    fn family_pos(&self, run: &str) -> Result<usize, IndexError> {
        let r = &self.manifest.runs[self.run_pos(run)?];
        self.manifest
            .families
            .iter()
            .position(|f| f.id == r.family)
            .ok_or_else(|| IndexError::Format(format!("run {run}: family {} missing", r.family)))
    }

    /// The fitted model that describes `run`.
    pub fn model(&self, run: &str) -> Result<&Model, IndexError> {
        Ok(&self.models[self.family_pos(run)?])
    }

    /// Every shape's descriptor of `run` (read on first use).
    pub fn descriptors(&self, run: &str) -> Result<&Descriptors, IndexError> {
        let k = self.run_pos(run)?;
        if let Some(d) = self.descriptors[k].get() {
            return Ok(d);
        }
        let r = &self.manifest.runs[k];
        let off = r.offsets.as_ref().map(|o| self.dir.join(o));
        let d = Descriptors::read(&self.dir.join(&r.descriptors), off.as_deref())?;
        if d.len() != self.len() {
            return Err(IndexError::Format(format!(
                "{}: {} rows for {} shapes",
                r.descriptors,
                d.len(),
                self.len()
            )));
        }
        Ok(self.descriptors[k].get_or_init(|| d))
    }

    /// The approximate graph of `run`, if the index has one.
    pub fn ann(&self, run: &str) -> Result<Option<&Ann>, IndexError> {
        let k = self.run_pos(run)?;
        if let Some(a) = self.anns[k].get() {
            return Ok(a.as_ref());
        }
        let a = match &self.manifest.runs[k].ann {
            None => None,
            Some(rel) => {
                let path = self.dir.join(rel);
                let bytes = std::fs::read(&path).map_err(|e| IndexError::io(&path, e))?;
                let bad = |e: String| IndexError::Format(format!("{}: {e}", path.display()));
                let ann = Ann::from_bytes(&bytes).map_err(bad)?;
                ann.check(self.descriptors(run)?).map_err(bad)?;
                Some(ann)
            }
        };
        Ok(self.anns[k].get_or_init(|| a).as_ref())
    }

    /// A context for describing with the model of family `f`: the index's seed and the model's
    /// operator, no cache (nothing is written anywhere), no progress.
    fn context<'c>(&self, cache: &'c DiskCache, f: usize) -> Context<'c> {
        Context {
            cache,
            seed: self.manifest.seed,
            progress: &NoProgress,
            reference: None,
            operator: self.models[f].header.operator,
        }
    }

    /// Every run of family `f` for each mesh (meshes in parallel).
    fn describe_family(
        &self,
        f: usize,
        meshes: &[TriMesh],
    ) -> Result<Vec<Description>, IndexError> {
        let cache = DiskCache::disabled();
        let ctx = self.context(&cache, f);
        let fam = self.families[f].as_ref();
        let model = &self.models[f];
        one_shape_per_thread(meshes.len(), |i| {
            let hash = meshes[i].content_hash();
            fam.describe(model, &meshes[i], &hash, &ctx)
                .map_err(|e| e.at(i))
        })
        .map_err(method(fam.id()))
    }

    /// The descriptor of `run` for each mesh, described with the index's models.
    pub fn describe(&self, run: &str, meshes: &[TriMesh]) -> Result<Vec<Vec<f32>>, IndexError> {
        let f = self.family_pos(run)?;
        let j = self.models[f]
            .run_index(run)
            .map_err(method(&self.manifest.families[f].id))?;
        Ok(self
            .describe_family(f, meshes)?
            .into_iter()
            .map(|mut d| std::mem::take(&mut d.descriptors[j]))
            .collect())
    }

    /// The `top` shapes least dissimilar to `descriptor` under `run`: exact, or through the
    /// approximate graph when `ann` and the index has one for the run.
    pub fn search(
        &self,
        run: &str,
        descriptor: &[f32],
        top: usize,
        ann: bool,
    ) -> Result<Vec<Hit>, IndexError> {
        let rows = self.descriptors(run)?;
        if ann {
            if let Some(g) = self.ann(run)? {
                return Ok(g.search(rows, descriptor, top));
            }
        }
        let f = self.family_pos(run)?;
        let dis = self.families[f]
            .dissimilarity(&self.models[f], run)
            .map_err(method(&self.manifest.families[f].id))?;
        Ok(match self.manifest.runs[self.run_pos(run)?].distance {
            Some(d) => search::prefiltered_top_k(rows, descriptor, d, dis.as_ref(), top),
            None => search::exact_top_k(rows, descriptor, dis.as_ref(), top),
        })
    }

    /// Describes each mesh with `run` and searches for its `top` shapes.
    pub fn query(
        &self,
        run: &str,
        meshes: &[TriMesh],
        top: usize,
        ann: bool,
    ) -> Result<Vec<Vec<Hit>>, IndexError> {
        let descs = self.describe(run, meshes)?;
        descs
            .iter()
            .map(|d| self.search(run, d, top, ann))
            .collect()
    }

    /// Appends shapes described with the existing models (no refit) and rewrites the index;
    /// nothing is written unless every new mesh was described. Returns the new shapes' ids.
    pub fn add(
        &mut self,
        sources: &[Source],
        meshes: Vec<TriMesh>,
        keep_meshes: bool,
    ) -> Result<Vec<usize>, IndexError> {
        if self.manifest.shard.is_some() {
            return Err(IndexError::Invalid(
                "this is one shard of a build: merge the shards first".into(),
            ));
        }
        let shapes = ShapeSet::new(meshes);
        let described: Vec<Vec<Description>> = (0..self.families.len())
            .map(|f| {
                self.describe_family(f, &shapes.meshes)
                    .map_err(|e| match e {
                        IndexError::Method {
                            source: MethodError::BadMesh { index, reason },
                            ..
                        } => IndexError::BadMesh {
                            path: sources[index].path.clone(),
                            reason,
                        },
                        other => other,
                    })
            })
            .collect::<Result<_, _>>()?;
        let first = self.len();
        let ids: Vec<usize> = (first..first + shapes.len()).collect();
        let mut manifest = self.manifest.clone();
        let mut new_entries = shape_entries(sources, &shapes, &ids);
        let gen = generation(&self.dir);
        if keep_meshes {
            for (e, s) in new_entries.iter_mut().zip(sources) {
                let rel = format!("meshes/{:06}-{}", e.id, file_stem(&e.file));
                let bytes = std::fs::read(&s.path).map_err(|err| IndexError::io(&s.path, err))?;
                write_file(&self.dir, &rel, &bytes)?;
                e.mesh = Some(rel);
            }
        }
        manifest.shapes.extend(new_entries);
        let total = manifest.shapes.len();
        for k in 0..manifest.runs.len() {
            let name = manifest.runs[k].name.clone();
            let f = self.family_pos(&name)?;
            let j = self.models[f]
                .run_index(&name)
                .map_err(method(&manifest.families[f].id))?;
            let mut rows = self.descriptors(&name)?.clone();
            for d in &described[f] {
                rows.push(&d.descriptors[j]);
            }
            let stem = file_stem(&name);
            let rel = format!("descriptors/{stem}{gen}.npy");
            let off_rel = format!("descriptors/{stem}{gen}.offsets.npy");
            rows.write(&self.dir.join(&rel), &self.dir.join(&off_rel))?;
            let r = &mut manifest.runs[k];
            r.descriptors = rel;
            r.dim = rows.dim();
            r.offsets = rows.dim().is_none().then_some(off_rel);
            if r.ann.is_some() || (AnnChoice::Auto.wanted(total) && r.distance.is_some()) {
                // Keep the kind the index has; the default kind for a new structure.
                let kind = r
                    .ann
                    .as_deref()
                    .and_then(|p| Path::new(p).extension())
                    .and_then(|e| AnnKind::from_extension(&e.to_string_lossy()))
                    .unwrap_or_default();
                r.ann = match r
                    .distance
                    .filter(|d| Ann::supports(*d) && rows.dim().is_some())
                {
                    Some(d) => Some(write_ann(
                        &self.dir,
                        &stem,
                        &gen,
                        &rows,
                        d,
                        manifest.seed,
                        kind,
                    )?),
                    None => None,
                };
            }
        }
        write_manifest(&self.dir, &manifest)?;
        remove_stale(&self.dir, &manifest);
        *self = Index::open_with(&self.dir, std::mem::take(&mut self.families))?;
        Ok(ids)
    }

    /// Refits every family on all the index's shapes (read from the mesh copies) and rewrites
    /// the index; `cache` holds the per-mesh work.
    pub fn refit(&mut self, cache: &DiskCache, progress: &dyn Progress) -> Result<(), IndexError> {
        if self.manifest.shard.is_some() {
            return Err(IndexError::Invalid(
                "this is one shard of a build: merge the shards first".into(),
            ));
        }
        let mut sources = Vec::new();
        let mut meshes = Vec::new();
        for s in &self.manifest.shapes {
            let rel = s.mesh.as_ref().ok_or_else(|| {
                IndexError::Invalid(format!(
                    "shape {} ({}) has no mesh copy in the index (built without meshes): \
                     rebuild it from its database instead",
                    s.id, s.name
                ))
            })?;
            let path = self.dir.join(rel);
            let m = nonrigid_mesh::io::read_mesh(&path).map_err(|e| IndexError::BadMesh {
                path: path.clone(),
                reason: e.to_string(),
            })?;
            meshes.push(m);
            sources.push(Source {
                name: s.name.clone(),
                path,
                class: s.class.clone(),
            });
        }
        let shapes = ShapeSet::new(meshes);
        let plan: Vec<(Box<dyn Family>, Vec<&'static str>)> = std::mem::take(&mut self.families)
            .into_iter()
            .map(|f| {
                let runs: Vec<&'static str> = f
                    .runs()
                    .iter()
                    .copied()
                    .filter(|r| self.manifest.run(r).is_some())
                    .collect();
                (f, runs)
            })
            .collect();
        let ctx = Context {
            cache,
            seed: self.manifest.seed,
            progress,
            reference: None,
            // Set per family by `fit_and_describe`.
            operator: OperatorChoice::Auto,
        };
        let fitted = fit_and_describe(&plan, &shapes, None, &ctx, self.manifest.operator)?;
        let ids: Vec<usize> = (0..shapes.len()).collect();
        let opts = WriteOptions {
            seed: self.manifest.seed,
            operator: self.manifest.operator,
            source: self.manifest.source.clone(),
            track_report: self.manifest.track_report.clone(),
            keep_meshes: false,
            ann: if self.manifest.runs.iter().any(|r| r.ann.is_some()) {
                AnnChoice::Always
            } else {
                AnnChoice::Auto
            },
            ann_kind: self
                .manifest
                .runs
                .iter()
                .filter_map(|r| r.ann.as_deref())
                .find_map(|p| {
                    let ext = Path::new(p).extension()?.to_string_lossy().into_owned();
                    AnnKind::from_extension(&ext)
                })
                .unwrap_or_default(),
        };
        let written = Written {
            sources: &sources,
            shapes: &shapes,
            ids: &ids,
        };
        let mut m = write(&self.dir, &written, &fitted, &shapes.hashes, None, &opts)?;
        // The mesh copies are the index's own files: keep naming them.
        for (e, old) in m.shapes.iter_mut().zip(&self.manifest.shapes) {
            e.mesh = old.mesh.clone();
            e.file = old.file.clone();
        }
        write_manifest(&self.dir, &m)?;
        remove_stale(&self.dir, &m);
        drop(fitted);
        let families = plan.into_iter().map(|(f, _)| f).collect();
        *self = Index::open_with(&self.dir, families)?;
        Ok(())
    }
}

/// Joins the shards of a sharded build into one index in `out`; the result equals the
/// unsharded build's files bit for bit.
pub fn merge(shards: &[PathBuf], out: &Path, ann: AnnChoice) -> Result<Manifest, IndexError> {
    let mut ms: Vec<(PathBuf, Manifest)> = shards
        .iter()
        .map(|d| read_manifest(d).map(|m| (d.clone(), m)))
        .collect::<Result<_, _>>()?;
    ms.sort_by_key(|(_, m)| m.shard.map_or(usize::MAX, |s| s.index));
    let Some((first_dir, first)) = ms.first() else {
        return Err(IndexError::Invalid("no shard to merge".into()));
    };
    let Some(s0) = first.shard else {
        return Err(IndexError::Invalid(format!(
            "{} is not a shard of a build",
            first_dir.display()
        )));
    };
    for (k, (d, m)) in ms.iter().enumerate() {
        let Some(s) = m.shard else {
            return Err(IndexError::Invalid(format!(
                "{} is not a shard",
                d.display()
            )));
        };
        if s.count != s0.count || s.total != s0.total || s.index != k {
            return Err(IndexError::Invalid(format!(
                "{}: shard {}/{} of {} shapes does not fit shards 0..{} of {} (each shard \
                 given once)",
                d.display(),
                s.index,
                s.count,
                s.total,
                s0.count,
                s0.total
            )));
        }
        let same = m.seed == first.seed
            && m.operator == first.operator
            && m.families.len() == first.families.len()
            && m.families
                .iter()
                .zip(&first.families)
                .all(|(a, b)| a.id == b.id && a.params == b.params && a.runs == b.runs)
            && m.runs
                .iter()
                .map(|r| &r.name)
                .eq(first.runs.iter().map(|r| &r.name));
        if !same {
            return Err(IndexError::Invalid(format!(
                "{}: other runs, parameters, seed or operator than {}",
                d.display(),
                first_dir.display()
            )));
        }
        for (a, b) in m.families.iter().zip(&first.families) {
            let pa = d.join(&a.model);
            let pb = ms[0].0.join(&b.model);
            let ba = std::fs::read(&pa).map_err(|e| IndexError::io(&pa, e))?;
            let bb = std::fs::read(&pb).map_err(|e| IndexError::io(&pb, e))?;
            if ba != bb {
                return Err(IndexError::Invalid(format!(
                    "{}: the {} model differs from shard 0's (shards fitted on other data)",
                    d.display(),
                    a.id
                )));
            }
        }
    }
    if ms.len() != s0.count {
        return Err(IndexError::Invalid(format!(
            "{} shards given, the build has {}",
            ms.len(),
            s0.count
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| IndexError::io(out, e))?;
    let gen = generation(out);
    let mut merged = first.clone();
    merged.shard = None;
    let total = s0.total;
    let mut shapes: Vec<Option<ShapeEntry>> = vec![None; total];
    for (d, m) in &ms {
        for s in &m.shapes {
            let mut e = s.clone();
            if let Some(rel) = &s.mesh {
                let src = d.join(rel);
                let bytes = std::fs::read(&src).map_err(|err| IndexError::io(&src, err))?;
                write_file(out, rel, &bytes)?;
                e.mesh = Some(rel.clone());
            }
            let id = e.id;
            if id >= total {
                return Err(IndexError::Invalid(format!(
                    "{}: shape id {id} out of range",
                    d.display()
                )));
            }
            shapes[id] = Some(e);
        }
    }
    merged.shapes = shapes
        .into_iter()
        .enumerate()
        .map(|(i, s)| s.ok_or_else(|| IndexError::Invalid(format!("no shard holds shape {i}"))))
        .collect::<Result<_, _>>()?;
    for (fam, src) in merged.families.iter_mut().zip(&first.families) {
        let rel = format!("models/{}{gen}.model", file_stem(&fam.id));
        let p = ms[0].0.join(&src.model);
        let bytes = std::fs::read(&p).map_err(|e| IndexError::io(&p, e))?;
        write_file(out, &rel, &bytes)?;
        fam.model = rel;
    }
    for k in 0..merged.runs.len() {
        let mut rows: Vec<Vec<f32>> = vec![Vec::new(); total];
        for (d, m) in &ms {
            let r = &m.runs[k];
            let off = r.offsets.as_ref().map(|o| d.join(o));
            let desc = Descriptors::read(&d.join(&r.descriptors), off.as_deref())?;
            if desc.len() != m.shapes.len() {
                return Err(IndexError::Format(format!(
                    "{}: {} rows for {} shapes",
                    d.join(&r.descriptors).display(),
                    desc.len(),
                    m.shapes.len()
                )));
            }
            for (i, s) in m.shapes.iter().enumerate() {
                rows[s.id] = desc.row(i).to_vec();
            }
        }
        let desc = Descriptors::from_rows(&rows);
        let stem = file_stem(&merged.runs[k].name);
        let rel = format!("descriptors/{stem}{gen}.npy");
        let off_rel = format!("descriptors/{stem}{gen}.offsets.npy");
        desc.write(&out.join(&rel), &out.join(&off_rel))?;
        let r = &mut merged.runs[k];
        r.descriptors = rel;
        r.dim = desc.dim();
        r.offsets = desc.dim().is_none().then_some(off_rel);
        r.ann = None;
        if let Some(d) = r.distance.filter(|d| Ann::supports(*d)) {
            if ann.wanted(total) && desc.dim().is_some() {
                r.ann = Some(write_ann(
                    out,
                    &stem,
                    &gen,
                    &desc,
                    d,
                    merged.seed,
                    AnnKind::default(),
                )?);
            }
        }
    }
    write_manifest(out, &merged)?;
    remove_stale(out, &merged);
    Ok(merged)
}

/// Reads the meshes of `paths` for [`Index::add`] or a query, naming the file on failure.
pub fn read_meshes(paths: &[PathBuf]) -> Result<Vec<TriMesh>, IndexError> {
    use rayon::prelude::*;
    paths
        .par_iter()
        .map(|p| {
            let m = nonrigid_mesh::io::read_mesh(p).map_err(|e| IndexError::BadMesh {
                path: p.clone(),
                reason: e.to_string(),
            })?;
            nonrigid_mesh::check::usable(&m).map_err(|reason| IndexError::BadMesh {
                path: p.clone(),
                reason,
            })?;
            Ok(m)
        })
        .collect()
}
