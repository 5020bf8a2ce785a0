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
        let out = one_shape_per_thread(shapes.len(), |i| {
            let r = f(i, &shapes.meshes[i], &shapes.hashes[i]);
            self.progress.tick();
            r
        });
        self.progress.finish_stage();
        out
    }
}

/// `f` over `0..n` on as many workers as the current rayon pool has threads, each shape whole
/// on one worker whose own rayon calls run sequentially (a one-thread pool per worker), results
/// in index order, stopping at the first error.
///
/// With as many shapes in flight as cores, splitting one shape's products and solves across
/// threads only adds scheduling and lets a worker pick up pieces of another shape (cold caches):
/// the eigensolver took about 8% more CPU split over two threads than on one. A one-thread
/// pool also makes each shape's sums independent of the thread count. Fewer shapes than
/// threads keep the nested parallelism.
pub fn one_shape_per_thread<T, F>(n: usize, f: F) -> Result<Vec<T>, MethodError>
where
    T: Send,
    F: Fn(usize) -> Result<T, MethodError> + Sync,
{
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let threads = rayon::current_num_threads();
    if threads <= 1 || n < threads {
        return (0..n).into_par_iter().map(&f).collect();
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

#[cfg(test)]
mod tests {
    use super::*;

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
                    // Inside a shape, nested rayon work sees one thread (when shapes run in
                    // parallel) and still gives the right answer.
                    let inner = rayon::current_num_threads();
                    let s: usize = (0..=i).into_par_iter().sum();
                    Ok((i, s, inner))
                })
            })
            .unwrap();
            assert_eq!(out.len(), 25);
            for (k, &(i, s, inner)) in out.iter().enumerate() {
                assert_eq!((i, s), (k, k * (k + 1) / 2));
                if threads > 1 {
                    assert_eq!(inner, 1);
                }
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
        // Fewer shapes than threads: the nested-parallel path, same contract.
        let r = in_pool(4, || one_shape_per_thread(3, |i| Ok(i * 2))).unwrap();
        assert_eq!(r, vec![0, 2, 4]);
    }
}
