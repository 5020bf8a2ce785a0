//! What a method is: a [`Family`] of runs split, as every retrieval library splits it, into a
//! database-level **fit** (codebooks, GMMs, PCA, vocabularies, reference weights: a versioned,
//! serialisable [`Model`]) and a per-mesh **describe** that turns any mesh, in the database or
//! not, into one descriptor per run; the run's dissimilarity compares descriptors. A
//! [`Context`] carries the disk cache, the seed, the Laplace-Beltrami operator of the spectral
//! families ([`OperatorChoice`]) and progress reporting. Which operator a family gets is an
//! [`OperatorPolicy`]: by default each family's own [`Family::default_operator`], the one measured
//! to serve its runs better on decimated and coarse meshes (`docs/benchmarks.md`, "Which Laplacian
//! for which run"), or one operator for every family.
//!
//! [`Family::compute`] is fit + describe-all, the batch job of the track. A family whose
//! in-sample descriptors come from a transductive step (SV-LSF_kpca50's kernel PCA scores of the
//! fitted shapes) overrides [`Family::describe_all`] to give those in-sample values and keeps an
//! out-of-sample [`Family::describe`] that agrees with them to rounding (each such family tests
//! it).

use nonrigid_encode::Distance;
use nonrigid_mesh::{cache::DiskCache, TriMesh};
use rayon::prelude::*;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::any::Any;
use std::sync::Arc;

pub use nonrigid_spectral::OperatorChoice;

/// Which Laplace-Beltrami operator each family's [`Context`] gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum OperatorPolicy {
    /// Each family's [`Family::default_operator`].
    #[default]
    RunDefault,
    /// The same operator for every family.
    Every(OperatorChoice),
}

impl OperatorPolicy {
    /// Every policy, in the order the command line lists them.
    pub const ALL: [OperatorPolicy; 3] = [
        OperatorPolicy::RunDefault,
        OperatorPolicy::Every(OperatorChoice::Auto),
        OperatorPolicy::Every(OperatorChoice::IntrinsicDelaunay),
    ];

    /// The policy of indexes and models written before per-run defaults existed: the automatic
    /// (cotangent) operator everywhere.
    pub fn legacy() -> Self {
        OperatorPolicy::Every(OperatorChoice::Auto)
    }

    /// The stable name used on the command line and in index manifests: `default`, or the
    /// operator's [`OperatorChoice::name`].
    pub fn name(self) -> &'static str {
        match self {
            OperatorPolicy::RunDefault => "default",
            OperatorPolicy::Every(choice) => choice.name(),
        }
    }

    /// The operator `family` works with under this policy.
    pub fn resolve(self, family: &dyn Family) -> OperatorChoice {
        match self {
            OperatorPolicy::RunDefault => family.default_operator(),
            OperatorPolicy::Every(choice) => choice,
        }
    }

    /// `ctx` with the operator of `family` under this policy.
    pub fn context_for<'a>(self, ctx: &Context<'a>, family: &dyn Family) -> Context<'a> {
        Context {
            operator: self.resolve(family),
            ..*ctx
        }
    }
}

impl std::fmt::Display for OperatorPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for OperatorPolicy {
    type Err = String;

    /// Parses [`OperatorPolicy::name`]; anything else is an error listing the policies.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        OperatorPolicy::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown operator {s:?}: expected one of {}",
                    OperatorPolicy::ALL.map(OperatorPolicy::name).join(", ")
                )
            })
    }
}

impl From<OperatorPolicy> for String {
    fn from(p: OperatorPolicy) -> String {
        p.name().to_string()
    }
}

impl TryFrom<String> for OperatorPolicy {
    type Error = String;

    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

/// Errors of a method run.
#[derive(Debug, thiserror::Error)]
pub enum MethodError {
    /// A mesh the method cannot handle (names the mesh and the reason).
    #[error("mesh {index}: {reason}")]
    BadMesh {
        /// Index of the mesh in the shape set.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A failure in a lower crate (eigensolver, encoder) with context.
    #[error("{0}")]
    Failed(String),
    /// A cache or output I/O failure.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl MethodError {
    /// The error as one about shape `index` of a database (a plain failure becomes
    /// [`MethodError::BadMesh`]; other errors are kept).
    pub fn at(self, index: usize) -> MethodError {
        match self {
            MethodError::Failed(reason) => MethodError::BadMesh { index, reason },
            MethodError::BadMesh { reason, .. } => MethodError::BadMesh { index, reason },
            other => other,
        }
    }
}

/// The database a family runs on: meshes and their content hashes (cache keys).
#[derive(Debug, Clone, Default)]
pub struct ShapeSet {
    /// The meshes, in database (row) order.
    pub meshes: Vec<TriMesh>,
    /// `meshes[i].content_hash()`, computed once.
    pub hashes: Vec<String>,
}

impl ShapeSet {
    /// Wraps meshes, hashing each (in parallel).
    pub fn new(meshes: Vec<TriMesh>) -> Self {
        let hashes = meshes.par_iter().map(|m| m.content_hash()).collect();
        ShapeSet { meshes, hashes }
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.meshes.len()
    }

    /// True when there are no shapes.
    pub fn is_empty(&self) -> bool {
        self.meshes.is_empty()
    }
}

/// Progress and timing of a family's stages; the track runner shows bars and records times.
pub trait Progress: Sync {
    /// A stage named `name` with `total` steps begins.
    fn start_stage(&self, name: &str, total: usize);
    /// One step of the current stage is done.
    fn tick(&self);
    /// The current stage is finished.
    fn finish_stage(&self);
    /// A per-mesh cache lookup made through [`Context::cached`] hit (`true`) or missed.
    /// Defaults to ignoring it, so existing implementations need not change.
    fn cache_event(&self, _hit: bool) {}
}

/// Progress that shows and records nothing (tests, library use).
pub struct NoProgress;

impl Progress for NoProgress {
    fn start_stage(&self, _name: &str, _total: usize) {}
    fn tick(&self) {}
    fn finish_stage(&self) {}
}

/// Everything a family needs besides the shapes.
pub struct Context<'a> {
    /// Cache of per-mesh results, keyed by content hash and parameters.
    pub cache: &'a DiskCache,
    /// Seed of every random step.
    pub seed: u64,
    /// Stage progress.
    pub progress: &'a dyn Progress,
    /// A labelled reference benchmark (shapes, class of each) for methods that learn weights
    /// (Lai et al.'s Multi-Feature); never the database being evaluated.
    pub reference: Option<(&'a ShapeSet, &'a [usize])>,
    /// Which Laplace-Beltrami operator every eigensolve and heat-method solve of the family
    /// being computed uses ([`nonrigid_spectral::eigen`]'s module doc; set per family by
    /// [`OperatorPolicy::context_for`]); recorded in each model's header.
    pub operator: OperatorChoice,
}

impl<'a> Context<'a> {
    /// A context with no cache, no progress, no reference and the automatic operator, for tests.
    pub fn plain(cache: &'a DiskCache, seed: u64) -> Self {
        Context {
            cache,
            seed,
            progress: &NoProgress,
            reference: None,
            operator: OperatorChoice::Auto,
        }
    }

    /// The cached value of `key` in namespace `kind`, or `compute()` stored under it; reports the
    /// hit or miss to [`Progress::cache_event`] so the runner can show how much was reused.
    /// A value is stored as soon as it is computed, so a killed run resumes from there.
    pub fn cached<T, F>(&self, kind: &str, key: &str, compute: F) -> Result<T, MethodError>
    where
        T: serde::Serialize + serde::de::DeserializeOwned,
        F: FnOnce() -> Result<T, MethodError>,
    {
        if let Some(v) = self.cache.get(kind, key) {
            self.progress.cache_event(true);
            return Ok(v);
        }
        self.progress.cache_event(false);
        let v = compute()?;
        self.cache.put(kind, key, &v)?;
        Ok(v)
    }

    /// Runs `f` as a one-step progress stage (a database-level fit such as a codebook).
    pub fn one_step<T>(&self, stage: &str, f: impl FnOnce() -> T) -> T {
        self.progress.start_stage(stage, 1);
        let out = f();
        self.progress.tick();
        self.progress.finish_stage();
        out
    }

    /// Maps `f` over the shapes in parallel inside a progress stage, stopping at the first error.
    pub fn per_shape<T, F>(
        &self,
        stage: &str,
        shapes: &ShapeSet,
        f: F,
    ) -> Result<Vec<T>, MethodError>
    where
        T: Send,
        F: Fn(usize, &TriMesh, &str) -> Result<T, MethodError> + Sync,
    {
        self.progress.start_stage(stage, shapes.len());
        let out = one_shape_per_thread(shapes.len(), |i| {
            let r = f(i, &shapes.meshes[i], &shapes.hashes[i]);
            self.progress.tick();
            r
        });
        self.progress.finish_stage();
        out
    }
}

/// `f` over `0..n` on up to as many workers as the current rayon pool has threads, each shape
/// whole on one worker whose own rayon calls run sequentially (a one-thread pool per worker),
/// results in index order, stopping at the first error.
///
/// With as many shapes in flight as cores, splitting one shape's products and solves across
/// threads only adds scheduling and lets a worker pick up pieces of another shape (cold caches):
/// the eigensolver took about 8% more CPU split over two threads than on one. A one-thread
/// pool also makes each shape's sums independent of the thread count, so a mesh described
/// alone (a query) gets the same bytes as in a database of any size: a parallel eigensolve
/// rounds differently, and on a symmetric mesh (degenerate eigenspaces) that changes the
/// signatures visibly. So even fewer shapes than threads run sequentially inside.
pub fn one_shape_per_thread<T, F>(n: usize, f: F) -> Result<Vec<T>, MethodError>
where
    T: Send,
    F: Fn(usize) -> Result<T, MethodError> + Sync,
{
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let threads = rayon::current_num_threads().min(n);
    if threads <= 1 {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build();
        return (0..n)
            .map(|i| match &pool {
                Ok(pool) => pool.install(|| f(i)),
                Err(_) => f(i),
            })
            .collect();
    }
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let parts: Vec<Vec<(usize, Result<T, MethodError>)>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build();
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n || failed.load(Ordering::Relaxed) {
                            break;
                        }
                        let r = match &pool {
                            Ok(pool) => pool.install(|| f(i)),
                            Err(_) => f(i),
                        };
                        if r.is_err() {
                            failed.store(true, Ordering::Relaxed);
                        }
                        done.push((i, r));
                    }
                    done
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut slots: Vec<Option<Result<T, MethodError>>> = (0..n).map(|_| None).collect();
    for (i, r) in parts.into_iter().flatten() {
        slots[i] = Some(r);
    }
    // The first error in index order among the shapes that ran.
    let mut out = Vec::with_capacity(n);
    for slot in slots {
        match slot {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => return Err(e),
            None => {}
        }
    }
    if out.len() < n {
        return Err(MethodError::Failed("a shape was not processed".into()));
    }
    Ok(out)
}

/// A dissimilarity between two descriptors of the same run.
pub type Dissimilarity = Arc<dyn Fn(&[f32], &[f32]) -> f64 + Send + Sync>;

/// One run's output: a descriptor per shape and the dissimilarity that compares them.
pub struct RunResult {
    /// The run's Table 1 name.
    pub name: String,
    /// One descriptor per shape, in shape order.
    pub descriptors: Vec<Vec<f32>>,
    /// How two descriptors are compared.
    pub dissimilarity: Dissimilarity,
    /// Notes for the report (deviations, clamped weights, ...).
    pub notes: Vec<String>,
}

impl RunResult {
    /// The N x N dissimilarity matrix, row-major, rows in parallel. Every run's dissimilarity
    /// is symmetric (each family's tests assert it), so each unordered pair is evaluated once
    /// and mirrored; the diagonal is evaluated too, so a non-metric shows itself there.
    pub fn matrix(&self) -> Vec<f64> {
        let n = self.descriptors.len();
        let d = &self.descriptors;
        let upper: Vec<Vec<f64>> = (0..n)
            .into_par_iter()
            .map(|i| (i..n).map(|j| (self.dissimilarity)(&d[i], &d[j])).collect())
            .collect();
        let mut m = vec![0.0; n * n];
        for (i, row) in upper.into_iter().enumerate() {
            for (off, v) in row.into_iter().enumerate() {
                let j = i + off;
                m[i * n + j] = v;
                m[j * n + i] = v;
            }
        }
        m
    }
}

/// The fitted state of a family, type-erased so that every family's model travels as one type;
/// any `Serialize + Send + Sync + 'static` value is one (bincode bytes on disk).
pub trait ModelState: Any + Send + Sync {
    /// The state's bincode bytes.
    fn to_bytes(&self) -> Result<Vec<u8>, MethodError>;
    /// The state as `Any`, for [`Model::state`].
    fn as_any(&self) -> &dyn Any;
}

impl<T: Serialize + Any + Send + Sync> ModelState for T {
    fn to_bytes(&self) -> Result<Vec<u8>, MethodError> {
        bincode::serialize(self)
            .map_err(|e| MethodError::Failed(format!("model state does not serialise: {e}")))
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Decodes a family's state from [`ModelState::to_bytes`]' output (what
/// [`Family::decode_state`] implementations call with their state type).
pub fn decode_state<T: DeserializeOwned + Serialize + Send + Sync + 'static>(
    bytes: &[u8],
) -> Result<Arc<dyn ModelState>, MethodError> {
    let v: T = bincode::deserialize(bytes).map_err(|e| {
        MethodError::Failed(format!(
            "model state of type {} does not decode: {e}",
            std::any::type_name::<T>()
        ))
    })?;
    Ok(Arc::new(v))
}

/// What a fitted model is and was fitted on: the readable part of a [`Model`], stored as JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelHeader {
    /// The family's [`Family::id`].
    pub family: String,
    /// The family's [`Family::model_version`] when fitted; a different version is refused.
    pub version: u32,
    /// The runs the model describes, in the family's order; descriptors come in this order.
    pub runs: Vec<String>,
    /// The family's [`Family::params`] when fitted.
    pub params: String,
    /// The seed of every random step of the fit and of describing.
    pub seed: u64,
    /// Content hashes of the shapes the model was fitted on (empty when nothing is fitted).
    pub fitted_on: Vec<String>,
    /// Notes on the fit shared by every run (for the report).
    pub notes: Vec<String>,
    /// Notes on the fit for one run each, aligned with `runs`.
    pub run_notes: Vec<Vec<String>>,
    /// The operator of the context the model was fitted in (absent from the file when
    /// [`OperatorChoice::Auto`], so models from before the choice read as such).
    #[serde(default, skip_serializing_if = "OperatorChoice::is_auto")]
    pub operator: OperatorChoice,
}

/// A family's fitted model: its header and its typed state.
#[derive(Clone)]
pub struct Model {
    /// What the model is and was fitted on.
    pub header: ModelHeader,
    state: Arc<dyn ModelState>,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("header", &self.header)
            .finish_non_exhaustive()
    }
}

/// The first bytes of a model file.
const MODEL_MAGIC: &[u8; 8] = b"NRMODEL1";

impl Model {
    /// A model of `family` for the runs `wanted` (put in the family's order), fitted in `ctx` on
    /// the shapes with content hashes `fitted_on`.
    pub fn new<F: Family + ?Sized, T: ModelState>(
        family: &F,
        wanted: &[&str],
        ctx: &Context,
        fitted_on: Vec<String>,
        notes: Vec<String>,
        state: T,
    ) -> Model {
        let runs = ordered_runs(family, wanted);
        let run_notes = vec![Vec::new(); runs.len()];
        Model {
            header: ModelHeader {
                family: family.id().to_string(),
                version: family.model_version(),
                runs,
                params: family.params(),
                seed: ctx.seed,
                fitted_on,
                notes,
                run_notes,
                operator: ctx.operator,
            },
            state: Arc::new(state),
        }
    }

    /// A model with nothing fitted (families whose descriptors need no database).
    pub fn stateless<F: Family + ?Sized>(family: &F, wanted: &[&str], ctx: &Context) -> Model {
        Model::new(family, wanted, ctx, Vec::new(), Vec::new(), ())
    }

    /// Adds a note on the fit for run `run` (ignored when the model does not describe it).
    pub fn note_run(&mut self, run: &str, note: String) {
        if let Some(i) = self.header.runs.iter().position(|r| r == run) {
            self.header.run_notes[i].push(note);
        }
    }

    /// The runs described, in descriptor order.
    pub fn runs(&self) -> &[String] {
        &self.header.runs
    }

    /// The position of `run` among [`Model::runs`].
    pub fn run_index(&self, run: &str) -> Result<usize, MethodError> {
        self.header
            .runs
            .iter()
            .position(|r| r == run)
            .ok_or_else(|| {
                MethodError::Failed(format!(
                    "the {} model does not describe run {run} (it has {:?})",
                    self.header.family, self.header.runs
                ))
            })
    }

    /// The family's state, if it is a `T`.
    pub fn state<T: 'static>(&self) -> Result<&T, MethodError> {
        self.state.as_any().downcast_ref::<T>().ok_or_else(|| {
            MethodError::Failed(format!(
                "the {} model's state is not a {}",
                self.header.family,
                std::any::type_name::<T>()
            ))
        })
    }

    /// The model as one file's bytes: a magic, the header as JSON, then the state's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, MethodError> {
        let header = serde_json::to_vec_pretty(&self.header)
            .map_err(|e| MethodError::Failed(format!("model header: {e}")))?;
        let state = self.state.to_bytes()?;
        let mut out = Vec::with_capacity(16 + header.len() + state.len());
        out.extend_from_slice(MODEL_MAGIC);
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&state);
        Ok(out)
    }

    /// Reads a model written by [`Model::to_bytes`] for `family`; refuses another family's model
    /// and a model of another format version, saying which.
    pub fn from_bytes(family: &dyn Family, bytes: &[u8]) -> Result<Model, MethodError> {
        let bad = |why: String| MethodError::Failed(format!("not a usable model file: {why}"));
        if bytes.len() < 16 || &bytes[..8] != MODEL_MAGIC {
            return Err(bad("it does not start with NRMODEL1".into()));
        }
        let len = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")) as usize;
        let Some(header_bytes) = bytes.get(16..16usize.saturating_add(len)) else {
            return Err(bad(format!("header of {len} bytes runs past the end")));
        };
        let header: ModelHeader =
            serde_json::from_slice(header_bytes).map_err(|e| bad(format!("header: {e}")))?;
        if header.family != family.id() {
            return Err(bad(format!(
                "it is a {} model, not {}",
                header.family,
                family.id()
            )));
        }
        if header.version != family.model_version() {
            return Err(MethodError::Failed(format!(
                "the {} model has format version {}, this nonrigid reads version {}: refit it \
                 (`nonrigid index refit`)",
                header.family,
                header.version,
                family.model_version()
            )));
        }
        if header.run_notes.len() != header.runs.len() {
            return Err(bad("run notes do not match the runs".into()));
        }
        let state = family.decode_state(&bytes[16 + len..])?;
        Ok(Model { header, state })
    }
}

/// One mesh described: a descriptor per run of the model (in [`Model::runs`] order) and
/// warnings about this mesh (fewer eigenpairs than asked, unreachable samples, ...), which the
/// track gathers into the run's notes.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Description {
    /// One descriptor per run.
    pub descriptors: Vec<Vec<f32>>,
    /// What was unusual about this mesh.
    pub warnings: Vec<String>,
}

impl From<Vec<Vec<f32>>> for Description {
    fn from(descriptors: Vec<Vec<f32>>) -> Self {
        Description {
            descriptors,
            warnings: Vec::new(),
        }
    }
}

/// A family of runs that share their per-mesh features and their fit.
pub trait Family: Send + Sync {
    /// A short identifier (module name), used in cache keys, model files and the report.
    fn id(&self) -> &'static str;
    /// The Table 1 names (or baseline names) of the runs this family produces.
    fn runs(&self) -> &'static [&'static str];
    /// Human-readable parameters, shown in the report.
    fn params(&self) -> String;
    /// The format version of this family's model; bumped whenever its state's layout or meaning
    /// changes, so that an old model is refused rather than misread.
    fn model_version(&self) -> u32 {
        1
    }
    /// The Laplace-Beltrami operator this family uses under [`OperatorPolicy::RunDefault`]:
    /// [`OperatorChoice::Auto`] (the cotangent operator, with its automatic fallback) unless the
    /// family's measurements favour another; families without an operator ignore it.
    fn default_operator(&self) -> OperatorChoice {
        OperatorChoice::Auto
    }
    /// Fits the database-level model for the runs `wanted` (a subset of `runs()`) on `shapes`.
    fn fit(&self, shapes: &ShapeSet, wanted: &[&str], ctx: &Context) -> Result<Model, MethodError>;
    /// Describes one mesh (content hash `hash`) with `model`: one descriptor per model run.
    fn describe(
        &self,
        model: &Model,
        mesh: &TriMesh,
        hash: &str,
        ctx: &Context,
    ) -> Result<Description, MethodError>;
    /// How two descriptors of `run` are compared under `model`.
    fn dissimilarity(&self, model: &Model, run: &str) -> Result<Dissimilarity, MethodError>;
    /// The standard distance `run` is compared by, when its dissimilarity is exactly one
    /// (the index builds an approximate search for L1, L2 and cosine runs).
    fn standard_distance(&self, _model: &Model, _run: &str) -> Option<Distance> {
        None
    }
    /// Rebuilds this family's model state from its bytes (`decode_state::<MyState>(bytes)`).
    fn decode_state(&self, bytes: &[u8]) -> Result<Arc<dyn ModelState>, MethodError>;
    /// The progress stage name of describing a database.
    fn describe_stage(&self) -> String {
        format!("{} descriptors", self.id())
    }
    /// Describes every shape of a database with `model` (rows in shape order), in parallel; a
    /// failure names the shape. Transductive families return their in-sample descriptors here.
    fn describe_all(
        &self,
        model: &Model,
        shapes: &ShapeSet,
        ctx: &Context,
    ) -> Result<Vec<Description>, MethodError> {
        ctx.per_shape(&self.describe_stage(), shapes, |i, mesh, hash| {
            self.describe(model, mesh, hash, ctx).map_err(|e| e.at(i))
        })
    }
    /// Fit on `shapes`, then describe them all: the runs `wanted` as a batch job.
    fn compute(
        &self,
        shapes: &ShapeSet,
        wanted: &[&str],
        ctx: &Context,
    ) -> Result<Vec<RunResult>, MethodError> {
        let model = self.fit(shapes, wanted, ctx)?;
        let described = self.describe_all(&model, shapes, ctx)?;
        run_results(self, &model, described)
    }
}

/// The runs of `model` from its database's descriptions, with the fit's notes and each shape's
/// warnings gathered into the notes ("N mesh(es) (rows ...): warning").
pub fn run_results<F: Family + ?Sized>(
    family: &F,
    model: &Model,
    described: Vec<Description>,
) -> Result<Vec<RunResult>, MethodError> {
    let mut warned: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, d) in described.iter().enumerate() {
        for w in &d.warnings {
            match warned.iter_mut().find(|(text, _)| text == w) {
                Some((_, rows)) => rows.push(i),
                None => warned.push((w.clone(), vec![i])),
            }
        }
    }
    let warnings: Vec<String> = warned
        .into_iter()
        .map(|(w, rows)| format!("{} mesh(es) (rows {rows:?}): {w}", rows.len()))
        .collect();
    let mut per_run: Vec<Vec<Vec<f32>>> =
        vec![Vec::with_capacity(described.len()); model.runs().len()];
    for (i, d) in described.into_iter().enumerate() {
        if d.descriptors.len() != per_run.len() {
            return Err(MethodError::BadMesh {
                index: i,
                reason: format!(
                    "family {} gave {} descriptors for {} runs",
                    family.id(),
                    d.descriptors.len(),
                    per_run.len()
                ),
            });
        }
        for (slot, v) in per_run.iter_mut().zip(d.descriptors) {
            slot.push(v);
        }
    }
    model
        .runs()
        .iter()
        .zip(per_run)
        .enumerate()
        .map(|(j, (name, descriptors))| {
            let mut notes = model.header.notes.clone();
            notes.extend(model.header.run_notes[j].iter().cloned());
            notes.extend(warnings.iter().cloned());
            Ok(RunResult {
                name: name.clone(),
                descriptors,
                dissimilarity: family.dissimilarity(model, name)?,
                notes,
            })
        })
        .collect()
}

/// The runs of `family` that are in `wanted`, in the family's order (the order of a model's
/// descriptors).
pub fn ordered_runs<F: Family + ?Sized>(family: &F, wanted: &[&str]) -> Vec<String> {
    family
        .runs()
        .iter()
        .filter(|r| wanted.contains(r))
        .map(|r| r.to_string())
        .collect()
}

/// Checks that every run in `wanted` is one of `family`'s, naming the first that is not.
pub fn check_wanted<F: Family + ?Sized>(family: &F, wanted: &[&str]) -> Result<(), MethodError> {
    match wanted.iter().find(|w| !family.runs().contains(w)) {
        Some(w) => Err(MethodError::Failed(format!(
            "family {} does not make run {w}",
            family.id()
        ))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operator_policies_resolve_per_family_and_round_trip() {
        let snu = crate::snu::family().unwrap();
        let shape_dna = crate::baselines::ShapeDna::default();
        let fvf = crate::fvf::family().unwrap();
        let id = OperatorChoice::IntrinsicDelaunay;
        assert_eq!(OperatorPolicy::default(), OperatorPolicy::RunDefault);
        assert_eq!(OperatorPolicy::RunDefault.resolve(snu.as_ref()), id);
        assert_eq!(OperatorPolicy::RunDefault.resolve(fvf.as_ref()), id);
        assert_eq!(
            OperatorPolicy::RunDefault.resolve(&shape_dna),
            OperatorChoice::Auto
        );
        for every in OperatorChoice::ALL {
            let p = OperatorPolicy::Every(every);
            assert_eq!(p.resolve(snu.as_ref()), every);
            assert_eq!(p.resolve(&shape_dna), every);
        }
        let cache = DiskCache::disabled();
        let ctx = Context::plain(&cache, 5);
        let for_snu = OperatorPolicy::RunDefault.context_for(&ctx, snu.as_ref());
        assert_eq!((for_snu.operator, for_snu.seed), (id, 5));
        for p in OperatorPolicy::ALL {
            assert_eq!(p.name().parse::<OperatorPolicy>(), Ok(p));
            let json = serde_json::to_string(&p).unwrap();
            assert_eq!(json, format!("\"{}\"", p.name()));
            assert_eq!(serde_json::from_str::<OperatorPolicy>(&json).unwrap(), p);
        }
        let err = "cotan".parse::<OperatorPolicy>().unwrap_err();
        assert!(err.contains("default, auto, intrinsic-delaunay"), "{err}");
        assert!(serde_json::from_str::<OperatorPolicy>("\"cotan\"").is_err());
        assert_eq!(OperatorPolicy::legacy().name(), "auto");
    }

    fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(f)
    }

    #[test]
    fn shapes_come_back_in_order_with_sequential_inner_work() {
        for threads in [1, 2, 3] {
            let out = in_pool(threads, || {
                one_shape_per_thread(25, |i| {
                    // Inside a shape, nested rayon work sees one thread and still gives the
                    // right answer.
                    let inner = rayon::current_num_threads();
                    let s: usize = (0..=i).into_par_iter().sum();
                    Ok((i, s, inner))
                })
            })
            .unwrap();
            assert_eq!(out.len(), 25);
            for (k, &(i, s, inner)) in out.iter().enumerate() {
                assert_eq!((i, s), (k, k * (k + 1) / 2));
                assert_eq!(inner, 1);
            }
        }
    }

    #[test]
    fn the_first_error_in_index_order_is_returned() {
        let r: Result<Vec<usize>, _> = in_pool(2, || {
            one_shape_per_thread(40, |i| {
                if i == 7 || i == 30 {
                    Err(MethodError::Failed(format!("shape {i}")))
                } else {
                    Ok(i)
                }
            })
        });
        match r {
            Err(MethodError::Failed(m)) => assert!(m == "shape 7" || m == "shape 30", "{m}"),
            other => panic!("expected an error, got {other:?}"),
        }
        // Fewer shapes than threads: still one thread inside each, same contract.
        let r = in_pool(4, || {
            one_shape_per_thread(3, |i| Ok((i * 2, rayon::current_num_threads())))
        })
        .unwrap();
        assert_eq!(r, vec![(0, 1), (2, 1), (4, 1)]);
    }
}
