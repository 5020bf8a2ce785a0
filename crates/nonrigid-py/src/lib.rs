//! Python bindings of nonrigid: `import nonrigid` reads meshes, builds Laplace-Beltrami
//! operators, solves for eigenpairs, computes spectral signatures, describes meshes with any
//! SHREC'15 run, evaluates dissimilarity matrices exactly as `nonrigid eval`, and queries
//! retrieval indexes, with numpy arrays in and out.
//!
//! This crate is the extension module `nonrigid._nonrigid` (PyO3, the stable ABI of CPython
//! 3.9+); the Python package around it (`python/nonrigid/`, with its type stubs) adds the
//! exception classes, scipy matrices and the list types, and is built by maturin
//! (`pip install crates/nonrigid-py`). Every long call runs on a worker thread with the GIL
//! released and returns early on Ctrl-C ([`errors::blocking`]); every Rust error becomes a
//! Python exception and no panic crosses the boundary.
//!
//! ```python
//! import nonrigid
//! mesh = nonrigid.load("bunny.off")
//! evals, evecs = nonrigid.eigs(mesh, k=100)
//! hks = nonrigid.hks(evals, evecs)
//! ```

pub mod arrays;
pub mod errors;
pub mod mesh;
pub mod retrieval;
pub mod spectral;

use pyo3::prelude::*;

/// A JSON value as the equal Python object (through `json.loads`, so numbers, `null` and
/// nesting come out exactly as `json` would read the CLI's files).
pub fn json_to_py<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The extension module.
#[pymodule]
fn _nonrigid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<mesh::Mesh>()?;
    m.add_class::<retrieval::Index>()?;
    m.add_function(wrap_pyfunction!(mesh::load, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::_mesh_with_source, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::_laplacian, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::eigs, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::hks, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::sihks, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::wks, m)?)?;
    m.add_function(wrap_pyfunction!(retrieval::runs, m)?)?;
    m.add_function(wrap_pyfunction!(retrieval::_describe, m)?)?;
    m.add_function(wrap_pyfunction!(retrieval::_dissimilarity, m)?)?;
    m.add_function(wrap_pyfunction!(retrieval::_evaluate, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
