//! `laplacian`, `eigs`, `hks`, `sihks`, `wks`: `nonrigid_spectral` on numpy arrays.
//!
//! The operator pair is the generalized problem `L phi = lambda M phi` with `L` the (positive
//! semi-definite) cotangent stiffness and `M` the lumped barycentric mass; eigenvectors are
//! `M`-orthonormal (`Phi^T M Phi = I`), not Euclidean-orthonormal.

use crate::arrays;
use crate::errors::{blocking, Failure};
use crate::mesh::mesh_arg;
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::eigen::{self, EigenOptions, EigenPairs};
use nonrigid_spectral::{laplacian as lap, signatures, LaplaceBeltrami};
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Which operator a call builds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Cotangent,
    IntrinsicDelaunay,
    Robust,
}

fn kind_arg(kind: &str) -> PyResult<Kind> {
    match kind {
        "cotangent" => Ok(Kind::Cotangent),
        "intrinsic_delaunay" => Ok(Kind::IntrinsicDelaunay),
        "robust" => Ok(Kind::Robust),
        other => Err(PyValueError::new_err(format!(
            "laplacian kind {other:?}: expected \"cotangent\", \"intrinsic_delaunay\" or \"robust\""
        ))),
    }
}

/// The operator of `kind`, with a note when `robust` did not keep the cotangent one.
fn operator(mesh: &TriMesh, kind: Kind) -> Result<(LaplaceBeltrami, Option<String>), Failure> {
    Ok(match kind {
        Kind::Cotangent => (lap::cotangent(mesh)?, None),
        Kind::IntrinsicDelaunay => (lap::intrinsic_delaunay(mesh)?, None),
        Kind::Robust => {
            let (lb, used, reason) = lap::robust_operator(mesh)?;
            (
                lb,
                reason.map(|r| format!("laplacian: {used} instead of cotangent ({r})")),
            )
        }
    })
}

/// Emits `message` as a Python `RuntimeWarning`.
fn warn(py: Python<'_>, message: &str) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyRuntimeWarning>();
    py.import("warnings")?
        .call_method1("warn", (message, category, 2))?;
    Ok(())
}

/// The raw operator: `(data, row, col, n, mass)` of `L` in COO form (both triangles) and the
/// lumped mass; the package's `laplacian` wraps it as scipy matrices.
#[pyfunction]
#[pyo3(signature = (vertices, faces=None, kind="cotangent"))]
#[allow(clippy::type_complexity)]
pub fn _laplacian<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: Option<&Bound<'py, PyAny>>,
    kind: &str,
) -> PyResult<(
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
    usize,
    Bound<'py, PyArray1<f64>>,
)> {
    let kind = kind_arg(kind)?;
    let mesh = mesh_arg(vertices, faces)?;
    let (lb, note) = blocking(py, move || operator(&mesh, kind))?;
    if let Some(n) = note {
        warn(py, &n)?;
    }
    let s = lb.stiffness.as_ref();
    let n = lb.n();
    let (cp, ri, val) = (s.symbolic().col_ptr(), s.symbolic().row_idx(), s.val());
    let nnz = val.len();
    let (mut rows, mut cols) = (Vec::with_capacity(nnz), Vec::with_capacity(nnz));
    for j in 0..n {
        for &i in &ri[cp[j]..cp[j + 1]] {
            rows.push(i as i64);
            cols.push(j as i64);
        }
    }
    Ok((
        arrays::vector_out(py, val.to_vec()),
        arrays::vector_out(py, rows),
        arrays::vector_out(py, cols),
        n,
        arrays::vector_out(py, lb.mass),
    ))
}

/// The ``k`` smallest eigenpairs of ``L phi = lambda M phi`` (cotangent ``L``, lumped ``M``).
///
/// ``eigs(vertices, faces, k=300)`` or ``eigs(mesh, k=300)``. Returns ``(evals, evecs)``:
/// ``evals`` ascending (k,), ``evecs`` (n x k, float64, Fortran order) **M-orthonormal**
/// (``evecs.T @ M @ evecs = I``), each with its largest-magnitude entry positive. ``laplacian``
/// is ``"cotangent"`` (default), ``"intrinsic_delaunay"`` or ``"robust"`` (the CLI's choice:
/// cotangent unless a triangle makes it unsafe, with a warning then). ``sigma`` is the shift
/// (negative; None picks one), ``tol`` the relative residual, ``seed`` the start block's seed
/// (same input and seed give the same bytes). ``return_info=True`` adds a dict (residuals,
/// method, restarts, sigma, warnings). A solve that did not reach ``tol`` warns
/// (``RuntimeWarning``) and returns the best pairs; the GIL is released and Ctrl-C honoured.
#[pyfunction]
#[pyo3(signature = (vertices, faces=None, k=None, *, laplacian="cotangent", sigma=None, tol=1e-8, seed=0, return_info=false))]
#[allow(clippy::too_many_arguments)]
pub fn eigs<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: Option<&Bound<'py, PyAny>>,
    k: Option<usize>,
    laplacian: &str,
    sigma: Option<f64>,
    tol: f64,
    seed: u64,
    return_info: bool,
) -> PyResult<Bound<'py, PyAny>> {
    // `eigs(mesh, 300)`: the second positional argument is `k`.
    let (faces, k) = match faces {
        Some(f) if vertices.cast::<crate::mesh::Mesh>().is_ok() && f.extract::<usize>().is_ok() => {
            if k.is_some() {
                return Err(PyValueError::new_err("k given twice"));
            }
            (None, Some(f.extract::<usize>()?))
        }
        other => (other, k),
    };
    let k = k.unwrap_or(300);
    if k == 0 {
        return Err(PyValueError::new_err("k must be at least 1"));
    }
    if !(tol > 0.0 && tol < 1.0) {
        return Err(PyValueError::new_err(format!(
            "tol {tol} must be in (0, 1)"
        )));
    }
    if sigma.is_some_and(|s| !(s < 0.0 && s.is_finite())) {
        return Err(PyValueError::new_err(format!(
            "sigma {} must be negative and finite (L - sigma M must be definite)",
            sigma.unwrap_or_default()
        )));
    }
    let kind = kind_arg(laplacian)?;
    let mesh = mesh_arg(vertices, faces)?;
    let opts = EigenOptions {
        k,
        sigma,
        tol,
        seed,
        ..Default::default()
    };
    let (pairs, note) = blocking(py, move || solve(&mesh, kind, &opts))?;
    if let Some(n) = &note {
        warn(py, n)?;
    }
    for w in &pairs.warnings {
        warn(py, w)?;
    }
    let (n, kk) = (pairs.n, pairs.k());
    let values = arrays::vector_out(py, pairs.values.clone());
    let vectors = arrays::matrix_out(py, pairs.vectors.clone(), kk, n)?.getattr("T")?;
    let out = if return_info {
        let info = PyDict::new(py);
        info.set_item("residuals", arrays::vector_out(py, pairs.residuals.clone()))?;
        info.set_item("max_residual", pairs.max_residual)?;
        info.set_item("sigma", pairs.sigma)?;
        info.set_item("restarts", pairs.restarts)?;
        info.set_item("method", pairs.method.clone())?;
        let mut warnings = pairs.warnings.clone();
        if let Some(n) = note {
            warnings.insert(0, n);
        }
        info.set_item("warnings", warnings)?;
        (values, vectors, info).into_pyobject(py)?.into_any()
    } else {
        (values, vectors).into_pyobject(py)?.into_any()
    };
    Ok(out)
}

/// The pairs of `mesh` on the operator `kind` (`robust` is the CLI's `robust_eigenpairs`).
fn solve(
    mesh: &TriMesh,
    kind: Kind,
    opts: &EigenOptions,
) -> Result<(EigenPairs, Option<String>), Failure> {
    match kind {
        Kind::Robust => Ok((eigen::robust_eigenpairs(mesh, opts)?.0, None)),
        _ => {
            let (lb, note) = operator(mesh, kind)?;
            Ok((eigen::smallest_eigenpairs(&lb, opts)?, note))
        }
    }
}

/// Eigenpairs from `(evals, evecs)` arrays: `evals` ascending, `evecs` n x k in any order.
fn pairs_arg(
    evals: &Bound<'_, PyAny>,
    evecs: &Bound<'_, PyAny>,
    area: Option<f64>,
) -> PyResult<EigenPairs> {
    let py = evals.py();
    let values = arrays::float_vector(evals, "evals")?;
    if values.is_empty() {
        return Err(PyValueError::new_err("evals is empty"));
    }
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("evals[{i}] is not finite")));
    }
    if let Some(i) = values.windows(2).position(|w| w[1] < w[0]) {
        return Err(PyValueError::new_err(format!(
            "evals must be ascending (evals[{}] < evals[{i}])",
            i + 1
        )));
    }
    let m = arrays::float_matrix(evecs, "evecs", None)?;
    let (n, k) = (m.as_array().nrows(), m.as_array().ncols());
    if k != values.len() {
        return Err(PyValueError::new_err(format!(
            "evecs has {k} columns for {} eigenvalues (expected n x k)",
            values.len()
        )));
    }
    if n == 0 {
        return Err(PyValueError::new_err("evecs has no rows"));
    }
    // Column-major n x k is the transpose of a C-ordered k x n: free for Fortran-ordered input.
    let np = py.import("numpy")?;
    let kn = np.call_method1("ascontiguousarray", (m.as_any().getattr("T")?,))?;
    let kn: PyReadonlyArray2<'_, f64> = kn.extract()?;
    let vectors = kn
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("evecs: {e}")))?
        .to_vec();
    if let Some(i) = vectors.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "evecs[{}, {}] is not finite",
            i % n,
            i / n
        )));
    }
    let area = match area {
        Some(a) if a > 0.0 && a.is_finite() => a,
        Some(a) => return Err(PyValueError::new_err(format!("area {a} must be positive"))),
        None => f64::INFINITY,
    };
    Ok(EigenPairs {
        residuals: vec![0.0; values.len()],
        values,
        vectors,
        n,
        mass: vec![area / n as f64; n],
        max_residual: 0.0,
        sigma: 0.0,
        restarts: 0,
        method: "given".into(),
        warnings: Vec::new(),
    })
}

fn times_arg(times: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vec<f64>>> {
    times
        .filter(|t| !t.is_none())
        .map(|t| arrays::float_vector(t, "times"))
        .transpose()
}

fn signature_out(py: Python<'_>, data: Vec<f64>, n: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let m = data.len().checked_div(n).unwrap_or(0);
    arrays::matrix_out(py, data, n, m)
}

/// Heat kernel signature (Sun, Ovsjanikov and Guibas 2009), n x len(times) float64.
///
/// ``hks(evals, evecs)`` on ``eigs``' output: ``sum_i exp(-lambda_i t) phi_i(x)^2``. ``times``
/// default to ``count`` log-spaced values in ``[4 ln 10 / lambda_k, 4 ln 10 / lambda_2]``.
/// ``area`` (the mesh's area, ``M.sum()``) only sharpens which eigenvalues count as zero.
#[pyfunction]
#[pyo3(signature = (evals, evecs, *, times=None, count=100, area=None))]
pub fn hks<'py>(
    py: Python<'py>,
    evals: &Bound<'py, PyAny>,
    evecs: &Bound<'py, PyAny>,
    times: Option<&Bound<'py, PyAny>>,
    count: usize,
    area: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pairs = pairs_arg(evals, evecs, area)?;
    let params = signatures::HksParams {
        times: times_arg(times)?,
        count,
    };
    let n = pairs.n;
    let out = blocking(py, move || Ok(signatures::hks(&pairs, &params)?))?;
    signature_out(py, out, n)
}

/// Scale-invariant HKS (Bronstein and Kokkinos 2010), n x frequencies float64.
///
/// HKS on log-spaced ``times`` (default as ``hks``), then log, difference and the magnitudes of
/// the first ``frequencies`` DFT coefficients.
#[pyfunction]
#[pyo3(signature = (evals, evecs, *, times=None, count=100, frequencies=6, area=None))]
pub fn sihks<'py>(
    py: Python<'py>,
    evals: &Bound<'py, PyAny>,
    evecs: &Bound<'py, PyAny>,
    times: Option<&Bound<'py, PyAny>>,
    count: usize,
    frequencies: usize,
    area: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pairs = pairs_arg(evals, evecs, area)?;
    let params = signatures::SihksParams {
        times: times_arg(times)?,
        count,
        frequencies,
    };
    let n = pairs.n;
    let out = blocking(py, move || Ok(signatures::sihks(&pairs, &params)?))?;
    signature_out(py, out, n)
}

/// Wave kernel signature (Aubry, Schlickewei and Cremers 2011), n x count float64.
///
/// On the area-normalised spectrum, so it needs the mesh's ``area`` (``mesh.area`` or
/// ``M.sum()``); ``count`` log-energies, ``sigma = variance * (e_2 - e_1)``.
#[pyfunction]
#[pyo3(signature = (evals, evecs, area, *, count=100, variance=6.0))]
pub fn wks<'py>(
    py: Python<'py>,
    evals: &Bound<'py, PyAny>,
    evecs: &Bound<'py, PyAny>,
    area: f64,
    count: usize,
    variance: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let pairs = pairs_arg(evals, evecs, Some(area))?;
    let params = signatures::WksParams { count, variance };
    let n = pairs.n;
    let out = blocking(py, move || Ok(signatures::wks(&pairs, &params)?))?;
    signature_out(py, out, n)
}
