//! What a method is: a [`Family`] of runs computed from one pass over a [`ShapeSet`], in a
//! [`Context`] that carries the disk cache, the seed and progress reporting.

use nonrigid_mesh::{cache::DiskCache, TriMesh};
use rayon::prelude::*;
use std::sync::Arc;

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
}

impl<'a> Context<'a> {
    /// A context with no cache, no progress and no reference, for tests.
    pub fn plain(cache: &'a DiskCache, seed: u64) -> Self {
        Context {
            cache,
            seed,
            progress: &NoProgress,
            reference: None,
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
        let out = (0..shapes.len())
            .into_par_iter()
            .map(|i| {
                let r = f(i, &shapes.meshes[i], &shapes.hashes[i]);
                self.progress.tick();
                r
            })
            .collect();
        self.progress.finish_stage();
        out
    }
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

/// A family of runs computed together from one pass over the shapes.
pub trait Family: Send + Sync {
    /// A short identifier (module name), used in cache keys and the report.
    fn id(&self) -> &'static str;
    /// The Table 1 names (or baseline names) of the runs this family produces.
    fn runs(&self) -> &'static [&'static str];
    /// Human-readable parameters, shown in the report.
    fn params(&self) -> String;
    /// Computes the runs named in `wanted` (a subset of `runs()`) on `shapes`.
    fn compute(
        &self,
        shapes: &ShapeSet,
        wanted: &[&str],
        ctx: &Context,
    ) -> Result<Vec<RunResult>, MethodError>;
}
