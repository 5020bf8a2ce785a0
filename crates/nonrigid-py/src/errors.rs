//! Rust errors as Python exceptions, and the worker thread every long call runs on.
//!
//! Each lower crate's error maps to the exception a Python user would catch: a malformed file or
//! an invalid mesh is `nonrigid.MeshError` (a `ValueError`, with the file and line where there is
//! one), a bad argument `ValueError`, a failed solve `nonrigid.SpectralError`, a failed method
//! `nonrigid.MethodError`, an unreadable index `nonrigid.IndexFormatError`, an I/O failure
//! `OSError` (`FileNotFoundError` for a missing file, with `.filename`). The exception classes
//! live in the pure-Python module `nonrigid._errors` (they need multiple inheritance, e.g.
//! `MeshError(NonrigidError, ValueError)`), looked up when an error is raised.
//!
//! [`blocking`] runs a computation on its own thread with the GIL released, waking every 50 ms to
//! let Python handle signals: Ctrl-C raises `KeyboardInterrupt` at once. Rust code cannot be
//! stopped safely in the middle, so the abandoned computation finishes on its thread and its
//! result is dropped. A panic in the computation is caught on that thread and comes back as a
//! `RuntimeError`, so none crosses into Python.

use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyType;
use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::sync::mpsc::{sync_channel, RecvTimeoutError};
use std::time::Duration;

/// Everything a computation can fail with, converted to a Python exception once the GIL is back.
#[derive(Debug)]
pub enum Failure {
    /// A mesh file or mesh.
    Mesh(nonrigid_mesh::MeshError),
    /// An operator, solve or signature.
    Spectral(nonrigid_spectral::SpectralError),
    /// A method's fit or describe.
    Method(nonrigid_methods::MethodError),
    /// An index.
    Index(nonrigid_index::IndexError),
    /// The track runner (index builds).
    Track(nonrigid_track::TrackError),
    /// The evaluation.
    Eval(nonrigid_eval::EvalError),
    /// A bad argument (`ValueError`).
    Value(String),
    /// A mesh that a method cannot use (`MeshError`).
    BadMesh(String),
    /// A panic: a bug, reported instead of crossing the boundary.
    Panic(String),
}

macro_rules! failure_from {
    ($($variant:ident($ty:ty)),*) => {
        $(impl From<$ty> for Failure {
            fn from(e: $ty) -> Self {
                Failure::$variant(e)
            }
        })*
    };
}

failure_from!(
    Mesh(nonrigid_mesh::MeshError),
    Spectral(nonrigid_spectral::SpectralError),
    Method(nonrigid_methods::MethodError),
    Index(nonrigid_index::IndexError),
    Track(nonrigid_track::TrackError),
    Eval(nonrigid_eval::EvalError)
);

/// The exception class `name` of `nonrigid._errors` (a `RuntimeError` stand-in if the module
/// cannot be imported, which only happens when the extension is loaded outside its package).
fn class<'py>(py: Python<'py>, name: &str) -> Bound<'py, PyType> {
    py.import("nonrigid._errors")
        .and_then(|m| m.getattr(name))
        .and_then(|c| c.cast_into::<PyType>().map_err(PyErr::from))
        .unwrap_or_else(|_| py.get_type::<PyRuntimeError>())
}

/// An instance of `nonrigid._errors.<name>(message, *extra)` as a `PyErr`.
fn raise(
    py: Python<'_>,
    name: &str,
    message: String,
    path: Option<&Path>,
    line: Option<usize>,
) -> PyErr {
    let cls = class(py, name);
    let path = path.map(|p| p.display().to_string());
    match cls.call1((message.clone(), path, line)) {
        Ok(obj) => PyErr::from_value(obj),
        Err(_) => PyRuntimeError::new_err(message),
    }
}

/// `nonrigid.MeshError(message)`.
pub fn mesh_error(py: Python<'_>, message: String) -> PyErr {
    raise(py, "MeshError", message, None, None)
}

/// An I/O error as `OSError` (or `FileNotFoundError`) with its file name.
fn os_error(path: &Path, source: &std::io::Error) -> PyErr {
    let args = (
        source.raw_os_error().unwrap_or(0),
        source.to_string(),
        path.display().to_string(),
    );
    if source.kind() == std::io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err(args)
    } else {
        PyOSError::new_err(args)
    }
}

fn from_mesh(py: Python<'_>, e: nonrigid_mesh::MeshError) -> PyErr {
    use nonrigid_mesh::MeshError as E;
    match &e {
        E::Parse { path, line, .. } => {
            let line = (*line > 0).then_some(*line);
            raise(py, "MeshError", e.to_string(), Some(path), line)
        }
        E::Invalid(_) => raise(py, "MeshError", e.to_string(), None, None),
        E::Io { path, source } => os_error(path, source),
    }
}

fn from_spectral(py: Python<'_>, e: nonrigid_spectral::SpectralError) -> PyErr {
    use nonrigid_spectral::SpectralError as E;
    match &e {
        E::InvalidMesh(_) | E::UnreferencedVertex { .. } => mesh_error(py, e.to_string()),
        E::InvalidParameter(_) | E::TooFewPairs(_) => PyValueError::new_err(e.to_string()),
        E::Io(source) => PyOSError::new_err(source.to_string()),
        E::Factorization { .. } | E::DenseEigen(_) | E::NotConverged { .. } => {
            raise(py, "SpectralError", e.to_string(), None, None)
        }
    }
}

fn from_method(py: Python<'_>, e: nonrigid_methods::MethodError, context: &str) -> PyErr {
    use nonrigid_methods::MethodError as E;
    let message = format!("{context}{e}");
    match &e {
        E::BadMesh { .. } => mesh_error(py, message),
        E::Failed(_) => raise(py, "MethodError", message, None, None),
        E::Io(source) => PyOSError::new_err(format!("{context}{source}")),
    }
}

fn from_index(py: Python<'_>, e: nonrigid_index::IndexError) -> PyErr {
    use nonrigid_index::IndexError as E;
    match e {
        E::Io { path, source } => os_error(&path, &source),
        E::Format(m) => raise(py, "IndexFormatError", m, None, None),
        e @ (E::UnknownRun(..) | E::Invalid(_)) => PyValueError::new_err(e.to_string()),
        E::BadMesh { path, reason } => raise(
            py,
            "MeshError",
            format!("{}: {reason}", path.display()),
            Some(&path),
            None,
        ),
        E::Method { family, source } => from_method(py, source, &format!("family {family}: ")),
    }
}

fn from_eval(py: Python<'_>, e: nonrigid_eval::EvalError) -> PyErr {
    use nonrigid_eval::EvalError as E;
    match &e {
        E::Io { path, source } => os_error(path, source),
        E::Plot { .. } => raise(py, "NonrigidError", e.to_string(), None, None),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn from_track(py: Python<'_>, e: nonrigid_track::TrackError) -> PyErr {
    use nonrigid_track::TrackError as E;
    match e {
        E::BadMesh { path, reason } => raise(
            py,
            "MeshError",
            format!("{}: {reason}", path.display()),
            Some(&path),
            None,
        ),
        e @ (E::UnknownRun(_) | E::NotImplemented(_) | E::Nothing(_)) => {
            PyValueError::new_err(e.to_string())
        }
        E::Eval(e) => from_eval(py, e),
        E::Method { family, source } => from_method(py, source, &format!("family {family}: ")),
        E::Io { path, source } => os_error(&path, &source),
        E::Index(e) => from_index(py, e),
        e => raise(py, "NonrigidError", e.to_string(), None, None),
    }
}

impl Failure {
    /// The Python exception for this failure.
    pub fn into_pyerr(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Mesh(e) => from_mesh(py, e),
            Failure::Spectral(e) => from_spectral(py, e),
            Failure::Method(e) => from_method(py, e, ""),
            Failure::Index(e) => from_index(py, e),
            Failure::Track(e) => from_track(py, e),
            Failure::Eval(e) => from_eval(py, e),
            Failure::Value(m) => PyValueError::new_err(m),
            Failure::BadMesh(m) => mesh_error(py, m),
            Failure::Panic(m) => PyRuntimeError::new_err(format!(
                "internal error in nonrigid (a bug; please report it): {m}"
            )),
        }
    }
}

/// The message of a caught panic.
fn panic_message(payload: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".to_string()
    }
}

/// Runs `work` on a fresh thread with the GIL released and returns its result; Ctrl-C (any
/// pending signal whose handler raises) ends the wait with that exception (see the module doc).
pub fn blocking<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send + 'static,
    F: FnOnce() -> Result<T, Failure> + Send + 'static,
{
    let (tx, rx) = sync_channel(1);
    std::thread::Builder::new()
        .name("nonrigid-call".into())
        .spawn(move || {
            let r = std::panic::catch_unwind(AssertUnwindSafe(work))
                .unwrap_or_else(|p| Err(Failure::Panic(panic_message(p))));
            // The caller may have gone (Ctrl-C): then the result is dropped.
            let _ = tx.send(r);
        })
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start a worker thread: {e}")))?;
    // `detach` needs a `Sync` capture; the receiver is only ever used from this thread.
    let rx = std::sync::Mutex::new(rx);
    loop {
        let waited = py.detach(|| match rx.lock() {
            Ok(rx) => rx.recv_timeout(Duration::from_millis(50)),
            Err(_) => Err(RecvTimeoutError::Disconnected),
        });
        match waited {
            Ok(r) => return r.map_err(|e| e.into_pyerr(py)),
            Err(RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(RecvTimeoutError::Disconnected) => {
                return Err(PyRuntimeError::new_err(
                    "internal error in nonrigid: the worker thread ended without a result",
                ))
            }
        }
    }
}
