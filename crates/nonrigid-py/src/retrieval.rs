//! Runs, descriptors, dissimilarities, evaluation and the index: `nonrigid_methods`,
//! `nonrigid_eval` and `nonrigid_index` on Python objects.
//!
//! `describe(run, meshes)` is the track's fit + describe for one run on exactly the meshes given
//! (a fitted run, such as a bag of features, fits its codebook on them): each mesh is described
//! whole on one thread, so a mesh gets the same bytes alone, in a batch, or in another process.
//! `evaluate` is `nonrigid eval`'s computation, returned as the run's entry of `results.json`.

use crate::arrays;
use crate::errors::{blocking, Failure};
use crate::mesh::meshes_arg;
use nonrigid_eval::{Classification, DistMatrix, RowOrder};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::TriMesh;
use nonrigid_methods::family::NoProgress;
use nonrigid_methods::{registry, Context, Family, Model, RunResult, ShapeSet};
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use std::path::PathBuf;
use std::sync::Arc;

/// Every run (the 37 of SHREC'15 Table 1 and our baselines) as dicts: ``name``,
/// ``participant``, ``section``, ``method``, ``implemented`` and ``paper`` (the paper's NN, FT,
/// ST, E, DCG as a dict, or None).
#[pyfunction]
pub fn runs(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let list: Vec<serde_json::Value> = registry::all_runs()
        .iter()
        .map(|r| {
            let paper = r.paper.map(
                |p| serde_json::json!({"NN": p[0], "FT": p[1], "ST": p[2], "E": p[3], "DCG": p[4]}),
            );
            serde_json::json!({
                "name": r.name,
                "participant": r.participant,
                "section": r.section,
                "method": r.method,
                "implemented": registry::is_implemented(r.name),
                "paper": paper,
            })
        })
        .collect();
    crate::json_to_py(py, &serde_json::Value::Array(list))
}

/// The family of `run`, or a `ValueError` naming the choices.
fn family_of(run: &str) -> Result<Box<dyn Family>, Failure> {
    if let Some(f) = registry::family_of(run) {
        return Ok(f);
    }
    let known = registry::all_runs();
    let implemented: Vec<&str> = known
        .iter()
        .filter(|r| registry::is_implemented(r.name))
        .map(|r| r.name)
        .collect();
    Err(Failure::Value(if known.iter().any(|r| r.name == run) {
        format!(
            "run {run} is not implemented yet (implemented: {})",
            implemented.join(", ")
        )
    } else {
        format!(
            "unknown run {run:?} (nonrigid.runs() lists them; implemented: {})",
            implemented.join(", ")
        )
    }))
}

fn pool(jobs: Option<usize>) -> Result<rayon::ThreadPool, Failure> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        b = b.num_threads(j.max(1));
    }
    b.build()
        .map_err(|e| Failure::Value(format!("thread pool: {e}")))
}

fn cache_of(cache: Option<PathBuf>) -> DiskCache {
    cache.map_or_else(DiskCache::disabled, DiskCache::new)
}

/// What `_describe` returns: descriptors, the model's bytes, warnings.
type Described = (Vec<Vec<f32>>, Vec<u8>, Vec<String>);

fn describe_work(
    run: &str,
    meshes: Vec<Arc<TriMesh>>,
    seed: u64,
    cache: DiskCache,
    reference: Option<(Vec<Arc<TriMesh>>, Vec<usize>)>,
    jobs: Option<usize>,
) -> Result<Described, Failure> {
    let family = family_of(run)?;
    if meshes.is_empty() {
        return Err(Failure::Value("no mesh to describe".into()));
    }
    for (i, m) in meshes.iter().enumerate() {
        nonrigid_mesh::check::usable(m)
            .map_err(|r| Failure::BadMesh(format!("meshes[{i}]: {r}")))?;
    }
    let shapes = ShapeSet::new(meshes.iter().map(|m| (**m).clone()).collect());
    let reference = reference.map(|(ms, labels)| {
        (
            ShapeSet::new(ms.iter().map(|m| (**m).clone()).collect()),
            labels,
        )
    });
    let ctx = Context {
        cache: &cache,
        seed,
        progress: &NoProgress,
        reference: reference.as_ref().map(|(s, l)| (s, l.as_slice())),
        // The run's own operator, as the command line's `--operator default` gives it.
        operator: family.default_operator(),
    };
    pool(jobs)?.install(|| {
        let model = family.fit(&shapes, &[run], &ctx)?;
        let j = model.run_index(run)?;
        let described = family.describe_all(&model, &shapes, &ctx)?;
        let mut warnings = model.header.notes.clone();
        for d in &described {
            for w in &d.warnings {
                if !warnings.contains(w) {
                    warnings.push(w.clone());
                }
            }
        }
        let descriptors = described
            .into_iter()
            .map(|mut d| std::mem::take(&mut d.descriptors[j]))
            .collect();
        Ok((descriptors, model.to_bytes()?, warnings))
    })
}

/// The raw `describe`: `(descriptors, model_bytes, warnings)`; the package wraps it.
#[pyfunction]
#[pyo3(signature = (run, meshes, *, seed=0, cache=None, reference=None, labels=None, jobs=None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub fn _describe<'py>(
    py: Python<'py>,
    run: String,
    meshes: &Bound<'py, PyAny>,
    seed: u64,
    cache: Option<PathBuf>,
    reference: Option<&Bound<'py, PyAny>>,
    labels: Option<Vec<usize>>,
    jobs: Option<usize>,
) -> PyResult<(Bound<'py, PyList>, Vec<u8>, Vec<String>)> {
    let meshes = meshes_arg(meshes)?;
    let reference = match (reference.filter(|r| !r.is_none()), labels) {
        (Some(r), Some(l)) => {
            let ms = meshes_arg(r)?;
            if ms.len() != l.len() {
                return Err(PyValueError::new_err(format!(
                    "reference has {} meshes but {} labels",
                    ms.len(),
                    l.len()
                )));
            }
            Some((ms, l))
        }
        (None, None) => None,
        _ => {
            return Err(PyValueError::new_err(
                "reference needs both meshes and labels",
            ))
        }
    };
    let cache = cache_of(cache);
    let (descs, model, warnings) = blocking(py, move || {
        describe_work(&run, meshes, seed, cache, reference, jobs)
    })?;
    let list = PyList::empty(py);
    for d in descs {
        list.append(arrays::vector_out(py, d))?;
    }
    Ok((list, model, warnings))
}

/// The raw `dissimilarity`: the N x N matrix of `run`'s dissimilarity between `descriptors`,
/// under the model in `model` (bytes from `_describe`) or, when None, an unfitted one.
#[pyfunction]
#[pyo3(signature = (run, descriptors, model=None))]
pub fn _dissimilarity<'py>(
    py: Python<'py>,
    run: String,
    descriptors: &Bound<'py, PyAny>,
    model: Option<Vec<u8>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut rows = Vec::new();
    for (i, d) in descriptors.try_iter()?.enumerate() {
        rows.push(arrays::f32_vector(&d?, &format!("descriptors[{i}]"))?);
    }
    let n = rows.len();
    let m = blocking(py, move || {
        let family = family_of(&run)?;
        let cache = DiskCache::disabled();
        let fitted = model.is_some();
        let model = match model {
            Some(bytes) => Model::from_bytes(family.as_ref(), &bytes)?,
            None => Model::stateless(family.as_ref(), &[run.as_str()], &Context::plain(&cache, 0)),
        };
        let dissimilarity = family.dissimilarity(&model, &run).map_err(|e| {
            if fitted {
                Failure::Method(e)
            } else {
                Failure::Value(format!(
                    "run {run} compares descriptors under the model that describe() fitted: pass \
                     describe()'s result itself (it carries the model), not a plain list ({e})"
                ))
            }
        })?;
        let result = RunResult {
            name: run.clone(),
            descriptors: rows,
            dissimilarity,
            notes: Vec::new(),
        };
        Ok(result.matrix())
    })?;
    arrays::matrix_out(py, m, n, n)
}

/// The raw `evaluate`: `results.json`'s entry for one run as JSON text. `labels` is a `.cla`
/// path (rows in the SHREC id order, as `nonrigid eval`) or class indices with `class_names`.
#[pyfunction]
#[pyo3(signature = (matrix, cla=None, class_of=None, class_names=None, names=None))]
pub fn _evaluate(
    py: Python<'_>,
    matrix: &Bound<'_, PyAny>,
    cla: Option<PathBuf>,
    class_of: Option<Vec<usize>>,
    class_names: Option<Vec<String>>,
    names: Option<Vec<String>>,
) -> PyResult<String> {
    let m = arrays::float_matrix(matrix, "matrix", None)?;
    let view = m.as_array();
    let n = view.nrows();
    if view.ncols() != n {
        return Err(PyValueError::new_err(format!(
            "matrix must be square, got {} x {}",
            n,
            view.ncols()
        )));
    }
    let data: Vec<f64> = view.iter().copied().collect();
    blocking(py, move || {
        let (class_of, class_names, names) = match (cla, class_of, class_names) {
            (Some(path), None, None) => {
                let labels = Classification::read(&path)?.labels(RowOrder::Id);
                (labels.class_of, labels.class_names, Some(labels.names))
            }
            (None, Some(c), Some(k)) => (c, k, names),
            _ => return Err(Failure::Value("give a .cla path or class labels".into())),
        };
        let dm = DistMatrix::new(n, data)?;
        dm.validate(std::path::Path::new("matrix"))?;
        let mut ev = nonrigid_eval::measures::try_evaluate(&dm, &class_of, &class_names)?;
        if let Some(names) = names {
            if names.len() != n {
                return Err(Failure::Value(format!(
                    "{} names for a {n} x {n} matrix",
                    names.len()
                )));
            }
            ev.set_model_names(&names);
        }
        let mut value =
            serde_json::to_value(&ev).map_err(|e| Failure::Value(format!("evaluation: {e}")))?;
        if let serde_json::Value::Object(map) = &mut value {
            map.insert(
                "recall".into(),
                nonrigid_eval::pr::recalls().to_vec().into(),
            );
        }
        Ok(value.to_string())
    })
}

/// A retrieval index: every run's fitted model and every shape's descriptor, in a folder.
///
/// ``Index.open(path)`` reads one (``nonrigid index build`` or ``Index.build`` writes it);
/// ``index.query(mesh, top=10, run=None)`` describes the mesh with the index's models and
/// returns its ``top`` nearest shapes. An ``Index`` pickles as its path (workers reopen it from
/// the same file system).
#[pyclass(module = "nonrigid", name = "Index", frozen)]
pub struct Index {
    inner: Arc<nonrigid_index::Index>,
}

fn hits_to_py<'py>(
    py: Python<'py>,
    index: &nonrigid_index::Index,
    hits: &[nonrigid_index::search::Hit],
) -> PyResult<Bound<'py, PyAny>> {
    let list: Vec<serde_json::Value> = hits
        .iter()
        .enumerate()
        .map(|(rank, h)| {
            let s = &index.manifest.shapes[h.shape];
            serde_json::json!({
                "rank": rank + 1,
                "id": h.shape,
                "name": s.name,
                "class": s.class,
                "file": s.file,
                "dissimilarity": h.dissimilarity,
            })
        })
        .collect();
    crate::json_to_py(py, &serde_json::Value::Array(list))
}

impl Index {
    fn run_or_default(&self, run: Option<String>) -> PyResult<String> {
        match run {
            Some(r) => Ok(r),
            None => self
                .inner
                .default_run()
                .map(str::to_string)
                .ok_or_else(|| PyValueError::new_err("the index has no run")),
        }
    }
}

#[pymethods]
impl Index {
    /// Opens the index in folder ``path``.
    #[staticmethod]
    fn open(py: Python<'_>, path: PathBuf) -> PyResult<Index> {
        let inner = blocking(py, move || Ok(nonrigid_index::Index::open(&path)?))?;
        Ok(Index {
            inner: Arc::new(inner),
        })
    }

    /// Builds an index of the database folder ``db`` (meshes and a ``.cla``, as
    /// ``nonrigid index build``) into ``out`` and opens it. ``runs``: None for every implemented
    /// run, a name, or a list of names. ``cache``: per-mesh cache folder (default
    /// ``out/cache``); ``jobs``: worker threads; ``ann``: approximate search structures (None: for
    /// large collections only).
    #[staticmethod]
    #[pyo3(signature = (out, db, *, runs=None, seed=0, cache=None, jobs=None, keep_meshes=true, skip_bad=false, ann=None))]
    #[allow(clippy::too_many_arguments)]
    fn build(
        py: Python<'_>,
        out: PathBuf,
        db: PathBuf,
        runs: Option<&Bound<'_, PyAny>>,
        seed: u64,
        cache: Option<PathBuf>,
        jobs: Option<usize>,
        keep_meshes: bool,
        skip_bad: bool,
        ann: Option<bool>,
    ) -> PyResult<Index> {
        let runs = match runs.filter(|r| !r.is_none()) {
            None => nonrigid_track::RunSelection::All,
            Some(r) => match r.extract::<String>() {
                Ok(s) => nonrigid_track::RunSelection::parse(&s),
                Err(_) => nonrigid_track::RunSelection::Names(r.extract::<Vec<String>>()?),
            },
        };
        let opts = nonrigid_track::IndexBuildOptions {
            db,
            runs,
            out: out.clone(),
            cache,
            seed,
            operator: Default::default(),
            jobs,
            quiet: true,
            skip_bad,
            allow_unlisted: false,
            reference: None,
            shard: None,
            keep_meshes,
            ann: match ann {
                None => nonrigid_index::AnnChoice::Auto,
                Some(true) => nonrigid_index::AnnChoice::Always,
                Some(false) => nonrigid_index::AnnChoice::Never,
            },
            ann_kind: nonrigid_index::search::AnnKind::default(),
            track_report: None,
        };
        let inner = blocking(py, move || {
            nonrigid_track::build_index(&opts)?;
            Ok(nonrigid_index::Index::open(&out)?)
        })?;
        Ok(Index {
            inner: Arc::new(inner),
        })
    }

    /// The index folder.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.dir().to_path_buf()
    }

    /// The run names the index holds.
    #[getter]
    fn runs(&self) -> Vec<String> {
        self.inner.runs().into_iter().map(str::to_string).collect()
    }

    /// The run a query uses when none is named (the best-ranked in SHREC'15 Table 1).
    #[getter]
    fn default_run(&self) -> Option<String> {
        self.inner.default_run().map(str::to_string)
    }

    /// Every shape as a dict (id, name, file, hash, class, vertices, faces, watertight, mesh).
    #[getter]
    fn shapes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(&self.inner.manifest.shapes)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        crate::json_to_py(py, &v)
    }

    /// Every shape's descriptor of ``run`` (float32 arrays, in shape-id order).
    fn descriptors<'py>(&self, py: Python<'py>, run: String) -> PyResult<Bound<'py, PyList>> {
        let inner = self.inner.clone();
        let rows = blocking(py, move || {
            let d = inner.descriptors(&run)?;
            Ok((0..d.len()).map(|i| d.row(i).to_vec()).collect::<Vec<_>>())
        })?;
        let list = PyList::empty(py);
        for r in rows {
            list.append(arrays::vector_out(py, r))?;
        }
        Ok(list)
    }

    /// Describes meshes with the index's fitted model of ``run`` (float32 arrays).
    #[pyo3(signature = (meshes, run=None))]
    fn describe<'py>(
        &self,
        py: Python<'py>,
        meshes: &Bound<'py, PyAny>,
        run: Option<String>,
    ) -> PyResult<Bound<'py, PyList>> {
        let run = self.run_or_default(run)?;
        let meshes: Vec<TriMesh> = meshes_arg(meshes)?.iter().map(|m| (**m).clone()).collect();
        let inner = self.inner.clone();
        let rows = blocking(py, move || Ok(inner.describe(&run, &meshes)?))?;
        let list = PyList::empty(py);
        for r in rows {
            list.append(arrays::vector_out(py, r))?;
        }
        Ok(list)
    }

    /// The ``top`` shapes nearest to ``mesh`` under ``run`` (default: ``default_run``): a list
    /// of dicts (rank, id, name, class, file, dissimilarity), nearest first. A list of meshes
    /// gives a list of such lists. ``ann=True`` searches the approximate structure when the index
    /// has one for the run.
    #[pyo3(signature = (mesh, top=10, run=None, *, ann=false))]
    fn query<'py>(
        &self,
        py: Python<'py>,
        mesh: &Bound<'py, PyAny>,
        top: usize,
        run: Option<String>,
        ann: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let single = mesh.cast::<crate::mesh::Mesh>().is_ok();
        let run = self.run_or_default(run)?;
        let meshes: Vec<TriMesh> = meshes_arg(mesh)?.iter().map(|m| (**m).clone()).collect();
        let inner = self.inner.clone();
        let hits = blocking(py, move || Ok(inner.query(&run, &meshes, top, ann)?))?;
        if single {
            return hits_to_py(py, &self.inner, &hits[0]);
        }
        let list = PyList::empty(py);
        for h in &hits {
            list.append(hits_to_py(py, &self.inner, h)?)?;
        }
        Ok(list.into_any())
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("nonrigid")?.getattr("_restore_index")?;
        let path = self.inner.dir().to_path_buf().into_pyobject(py)?.into_any();
        Ok((restore, PyTuple::new(py, [path])?))
    }

    fn __repr__(&self) -> String {
        format!(
            "Index({:?}: {} shapes, runs {})",
            self.inner.dir().display().to_string(),
            self.inner.len(),
            self.inner.runs().join(", ")
        )
    }
}
