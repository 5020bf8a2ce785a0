//! numpy in and out: any integer or float dtype, any memory order, any byte order.
//!
//! An input is taken with `numpy.asarray` (no copy for an array), converted with `astype` only
//! when its dtype is not already the one needed (a float64 C- or Fortran-ordered array is read in
//! place through its strides), and copied once into the Rust-owned mesh or matrix. Face indices
//! are checked before any narrowing: a negative, too large or non-integral index is an error
//! naming the face, never a wrapped value. Outputs are new numpy arrays that own the Rust
//! buffer (no copy): eigenvectors come out n x k in Fortran order, so each column (one
//! eigenvector) is contiguous.

use crate::errors::mesh_error;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// `numpy.asarray(obj)` with its dtype kind (`'f'`, `'i'`, `'u'`, ...).
fn asarray<'py>(obj: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, char)> {
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    Ok((arr, kind.chars().next().unwrap_or('?')))
}

/// The array as numpy dtype `dtype` (native byte order): itself when it already is, else a
/// converted copy.
fn as_dtype<'py>(arr: Bound<'py, PyAny>, dtype: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = arr.py().import("numpy")?;
    let want = np.getattr(dtype)?;
    if arr.getattr("dtype")?.eq(&want)? {
        Ok(arr)
    } else {
        arr.call_method1("astype", (want,))
    }
}

fn shape_of(arr: &Bound<'_, PyAny>) -> String {
    arr.getattr("shape")
        .and_then(|s| s.str())
        .map_or_else(|_| "?".to_string(), |s| s.to_string())
}

/// A 2-D float64 view of `obj`, which must have `cols` columns (`None`: any).
pub fn float_matrix<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    cols: Option<usize>,
) -> PyResult<PyReadonlyArray2<'py, f64>> {
    let (arr, kind) = asarray(obj)?;
    if !matches!(kind, 'f' | 'i' | 'u') {
        return Err(PyValueError::new_err(format!(
            "{what} must be a real numeric array, got dtype {}",
            arr.getattr("dtype")?.str()?
        )));
    }
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    let shape_ok = ndim == 2
        && cols.is_none_or(|c| {
            arr.getattr("shape")
                .and_then(|s| s.get_item(1))
                .and_then(|x| x.extract::<usize>())
                .ok()
                == Some(c)
        });
    if !shape_ok {
        let want = cols.map_or_else(|| "a 2-D".to_string(), |c| format!("an n x {c}"));
        return Err(PyValueError::new_err(format!(
            "{what} must be {want} array, got shape {}",
            shape_of(&arr)
        )));
    }
    Ok(as_dtype(arr, "float64")?.extract()?)
}

/// `obj` as a 1-D numpy array of a real dtype (not yet converted), or a `ValueError` naming
/// `what`.
fn real_vector<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyAny>> {
    let (arr, kind) = asarray(obj)?;
    if !matches!(kind, 'f' | 'i' | 'u') {
        return Err(PyValueError::new_err(format!(
            "{what} must be a real numeric array, got dtype {}",
            arr.getattr("dtype")?.str()?
        )));
    }
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 1 {
        return Err(PyValueError::new_err(format!(
            "{what} must be a 1-D array, got shape {}",
            shape_of(&arr)
        )));
    }
    Ok(arr)
}

/// A 1-D float64 vector from `obj` (copied).
pub fn float_vector(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let arr = as_dtype(real_vector(obj, what)?, "float64")?;
    let v = arr.cast::<numpy::PyArray1<f64>>()?.readonly();
    Ok(v.as_array().iter().copied().collect())
}

/// A 1-D float32 vector from `obj` (copied; float64 input is rounded).
pub fn f32_vector(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f32>> {
    let arr = as_dtype(real_vector(obj, what)?, "float32")?;
    let v = arr.cast::<numpy::PyArray1<f32>>()?.readonly();
    Ok(v.as_array().iter().copied().collect())
}

/// Vertex positions from an n x 3 array of any real dtype and order; a non-finite coordinate is
/// a `MeshError` naming the vertex.
pub fn vertices(obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 3]>> {
    let arr = float_matrix(obj, "vertices", Some(3))?;
    let view = arr.as_array();
    let mut out = Vec::with_capacity(view.nrows());
    for (i, row) in view.rows().into_iter().enumerate() {
        let p = [row[0], row[1], row[2]];
        if !p.iter().all(|c| c.is_finite()) {
            return Err(mesh_error(
                obj.py(),
                format!("invalid mesh: vertex {i} has a non-finite coordinate {p:?}"),
            ));
        }
        out.push(p);
    }
    Ok(out)
}

/// Faces from an m x 3 array of integers (any width, signed or not, any order) or of integral
/// floats, each index checked against `n` vertices; errors name the face.
pub fn faces(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<[u32; 3]>> {
    let py = obj.py();
    let (arr, kind) = asarray(obj)?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    let cols: Option<usize> = if ndim == 2 {
        arr.getattr("shape")?.get_item(1)?.extract().ok()
    } else {
        None
    };
    if cols != Some(3) {
        return Err(PyValueError::new_err(format!(
            "faces must be an m x 3 array of vertex indices, got shape {}",
            shape_of(&arr)
        )));
    }
    let size: usize = arr.getattr("size")?.extract()?;
    let arr = match kind {
        'i' => as_dtype(arr, "int64")?,
        'u' => {
            // uint64 indices above i64::MAX would wrap in a cast: check first.
            if size > 0 {
                let max: u128 = arr.call_method0("max")?.call_method0("item")?.extract()?;
                if max > i64::MAX as u128 {
                    return Err(mesh_error(
                        py,
                        format!("invalid mesh: a face refers to vertex {max}, but there are only {n} vertices"),
                    ));
                }
            }
            as_dtype(arr, "int64")?
        }
        'f' => {
            let np = py.import("numpy")?;
            let integral: bool = np
                .call_method1(
                    "all",
                    (np.call_method1("equal", (&arr, np.call_method1("round", (&arr,))?))?,),
                )?
                .extract()?;
            if !integral {
                return Err(mesh_error(
                    py,
                    "invalid mesh: faces hold non-integral (or non-finite) vertex indices".into(),
                ));
            }
            let lo: f64 = if size > 0 {
                arr.call_method0("min")?.extract()?
            } else {
                0.0
            };
            let hi: f64 = if size > 0 {
                arr.call_method0("max")?.extract()?
            } else {
                0.0
            };
            if lo < i64::MIN as f64 || hi > i64::MAX as f64 {
                return Err(mesh_error(
                    py,
                    format!("invalid mesh: a face index ({lo} .. {hi}) is out of range for {n} vertices"),
                ));
            }
            as_dtype(arr, "int64")?
        }
        _ => {
            return Err(PyValueError::new_err(format!(
                "faces must be an integer array, got dtype {}",
                arr.getattr("dtype")?.str()?
            )))
        }
    };
    let arr: PyReadonlyArray2<'_, i64> = arr.extract()?;
    let view = arr.as_array();
    let mut out = Vec::with_capacity(view.nrows());
    let mut min_index = i64::MAX;
    for row in view.rows() {
        for &v in row {
            min_index = min_index.min(v);
        }
    }
    for (f, row) in view.rows().into_iter().enumerate() {
        let mut t = [0u32; 3];
        for (slot, &v) in t.iter_mut().zip(row) {
            if v < 0 {
                return Err(mesh_error(
                    py,
                    format!("invalid mesh: face {f} refers to vertex {v} (negative index)"),
                ));
            }
            if v as u64 >= n as u64 || v > u32::MAX as i64 {
                let hint = if min_index == 1 && v as u64 == n as u64 {
                    " (1-based indices? nonrigid counts vertices from 0)"
                } else {
                    ""
                };
                return Err(mesh_error(
                    py,
                    format!(
                        "invalid mesh: face {f} refers to vertex {v}, but there are only {n} vertices{hint}"
                    ),
                ));
            }
            *slot = v as u32;
        }
        out.push(t);
    }
    Ok(out)
}

/// A new `rows x cols` C-ordered array owning `data`.
pub fn matrix_out<'py, T: numpy::Element>(
    py: Python<'py>,
    data: Vec<T>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

/// A new 1-D array owning `data`.
pub fn vector_out<T: numpy::Element>(py: Python<'_>, data: Vec<T>) -> Bound<'_, PyArray1<T>> {
    PyArray1::from_vec(py, data)
}
