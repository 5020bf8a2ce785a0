//! `nonrigid.Mesh` and `nonrigid.load`: a triangle mesh exactly as given or read (no repair, no
//! reordering, no merging of vertices), immutable, shared with the Rust side without copies
//! between calls, and picklable as its two arrays.

use crate::arrays;
use crate::errors::{blocking, mesh_error, Failure};
use nonrigid_mesh::TriMesh;
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::path::PathBuf;
use std::sync::Arc;

/// A triangle mesh: ``vertices`` (n x 3 float64) and ``faces`` (m x 3 int64, 0-based).
///
/// ``Mesh(vertices, faces)`` accepts any real dtype and either memory order (converted, copied
/// once); face indices are checked (a negative or too large index, a non-finite coordinate is a
/// ``MeshError`` naming the face or vertex). The mesh is kept as given: no repair, no vertex
/// merging, no reordering. Meshes are immutable and pickle as their arrays, so they can be sent
/// to ``multiprocessing``, Ray or Dask workers.
#[pyclass(module = "nonrigid", name = "Mesh", frozen)]
pub struct Mesh {
    /// The mesh, shared with running computations.
    pub mesh: Arc<TriMesh>,
    /// The file it was read from, if any.
    source: Option<String>,
}

impl Mesh {
    /// Wraps a mesh that is already valid.
    pub fn wrap(mesh: TriMesh, source: Option<String>) -> Mesh {
        Mesh {
            mesh: Arc::new(mesh),
            source,
        }
    }
}

/// The first non-finite vertex of `mesh`, as a message.
fn non_finite(mesh: &TriMesh) -> Option<String> {
    mesh.positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
        .map(|v| {
            format!(
                "vertex {v} has a non-finite coordinate {:?}",
                mesh.positions[v]
            )
        })
}

/// A mesh from `(vertices, faces)` arrays, checked.
pub fn from_arrays(vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<TriMesh> {
    let positions = arrays::vertices(vertices)?;
    let triangles = arrays::faces(faces, positions.len())?;
    TriMesh::new(positions, triangles).map_err(|e| Failure::from(e).into_pyerr(vertices.py()))
}

/// The mesh behind `first` (a `Mesh`, with `faces` None) or `(first, faces)` arrays.
pub fn mesh_arg(
    first: &Bound<'_, PyAny>,
    faces: Option<&Bound<'_, PyAny>>,
) -> PyResult<Arc<TriMesh>> {
    if let Ok(m) = first.cast::<Mesh>() {
        if faces.is_some_and(|f| !f.is_none()) {
            return Err(PyValueError::new_err(
                "pass either a Mesh or (vertices, faces), not a Mesh and faces",
            ));
        }
        return Ok(m.get().mesh.clone());
    }
    match faces {
        Some(f) if !f.is_none() => Ok(Arc::new(from_arrays(first, f)?)),
        _ => Err(PyValueError::new_err(
            "expected a Mesh, or vertices (n x 3) and faces (m x 3)",
        )),
    }
}

/// Meshes from a sequence of `Mesh` objects or `(vertices, faces)` pairs (a single `Mesh` is a
/// sequence of one).
pub fn meshes_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Arc<TriMesh>>> {
    if let Ok(m) = obj.cast::<Mesh>() {
        return Ok(vec![m.get().mesh.clone()]);
    }
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        if let Ok(m) = item.cast::<Mesh>() {
            out.push(m.get().mesh.clone());
        } else if let Ok(pair) = item.cast::<PyTuple>() {
            if pair.len() != 2 {
                return Err(PyValueError::new_err(format!(
                    "meshes[{i}]: expected a Mesh or a (vertices, faces) pair"
                )));
            }
            out.push(Arc::new(from_arrays(
                &pair.get_item(0)?,
                &pair.get_item(1)?,
            )?));
        } else {
            return Err(PyValueError::new_err(format!(
                "meshes[{i}]: expected a Mesh or a (vertices, faces) pair, got {}",
                item.get_type().name()?
            )));
        }
    }
    Ok(out)
}

#[pymethods]
impl Mesh {
    #[new]
    fn new(vertices: &Bound<'_, PyAny>, faces: &Bound<'_, PyAny>) -> PyResult<Mesh> {
        Ok(Mesh::wrap(from_arrays(vertices, faces)?, None))
    }

    /// Vertex positions, n x 3 float64 (a new array on each access).
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.mesh.positions.iter().flatten().copied().collect();
        arrays::matrix_out(py, flat, self.mesh.num_vertices(), 3)
    }

    /// Faces, m x 3 int64 vertex indices from 0 (a new array on each access).
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let flat: Vec<i64> = self
            .mesh
            .triangles
            .iter()
            .flatten()
            .map(|&v| i64::from(v))
            .collect();
        arrays::matrix_out(py, flat, self.mesh.num_faces(), 3)
    }

    /// Number of vertices.
    #[getter]
    fn n_vertices(&self) -> usize {
        self.mesh.num_vertices()
    }

    /// Number of faces.
    #[getter]
    fn n_faces(&self) -> usize {
        self.mesh.num_faces()
    }

    /// Total surface area (sum of the triangle areas).
    #[getter]
    fn area(&self) -> f64 {
        self.mesh.total_area()
    }

    /// The file the mesh was read from (None for a mesh made from arrays).
    #[getter]
    fn source(&self) -> Option<String> {
        self.source.clone()
    }

    /// The content hash (blake3 of vertices and faces) that caches and indexes key meshes by.
    fn content_hash(&self) -> String {
        self.mesh.content_hash()
    }

    /// The ``nonrigid mesh info`` report as a dict: counts of vertices, faces, edges, boundary
    /// edges and loops, non-manifold edges and vertices, components, degenerate and duplicate
    /// faces, duplicate and unreferenced vertices, non-finite coordinates, Euler characteristic,
    /// genus, orientation and the ``watertight`` verdict; ``file`` is the source file or None.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let report = nonrigid_mesh::check::check(&self.mesh);
        let mut value = serde_json::to_value(&report)
            .map_err(|e| PyValueError::new_err(format!("mesh report: {e}")))?;
        if let serde_json::Value::Object(map) = &mut value {
            let mut out = serde_json::Map::new();
            out.insert(
                "file".into(),
                self.source
                    .clone()
                    .map_or(serde_json::Value::Null, Into::into),
            );
            out.extend(std::mem::take(map));
            value = serde_json::Value::Object(out);
        }
        crate::json_to_py(py, &value)
    }

    /// Writes the mesh to ``path``; the format comes from the extension (.off, .obj, .ply,
    /// .stl, optionally .gz).
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let mesh = self.mesh.clone();
        blocking(py, move || {
            nonrigid_mesh::io::write_mesh(&path, &mesh).map_err(Failure::from)
        })
    }

    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.import("nonrigid")?.getattr("_restore_mesh")?;
        let args = PyTuple::new(
            py,
            [
                self.vertices(py)?.into_any(),
                self.faces(py)?.into_any(),
                self.source.clone().into_pyobject(py)?.into_any(),
            ],
        )?;
        Ok((restore, args))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Mesh>()
            .is_ok_and(|o| *o.get().mesh == *self.mesh)
    }

    fn __hash__(&self) -> u64 {
        let h = self.mesh.content_hash();
        u64::from_str_radix(h.get(..16).unwrap_or("0"), 16).unwrap_or(0)
    }

    fn __repr__(&self) -> String {
        match &self.source {
            Some(s) => format!(
                "Mesh({} vertices, {} faces, from {s:?})",
                self.mesh.num_vertices(),
                self.mesh.num_faces()
            ),
            None => format!(
                "Mesh({} vertices, {} faces)",
                self.mesh.num_vertices(),
                self.mesh.num_faces()
            ),
        }
    }
}

/// Reads a mesh file (.off, .obj, .ply, .stl, optionally gzipped) as it is, no repair.
///
/// Raises ``MeshError`` (with ``.path`` and ``.line``) for a malformed file or a non-finite
/// coordinate, ``FileNotFoundError`` / ``OSError`` when it cannot be read.
#[pyfunction]
pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Mesh> {
    let shown = path.display().to_string();
    let p = path.clone();
    let mesh = blocking(py, move || {
        nonrigid_mesh::io::read_mesh(&p).map_err(Failure::from)
    })?;
    if let Some(why) = non_finite(&mesh) {
        return Err(mesh_error(py, format!("{shown}: invalid mesh: {why}")));
    }
    Ok(Mesh::wrap(mesh, Some(shown)))
}

/// A mesh from arrays that remembers the file it was read from (what unpickling a loaded mesh
/// calls).
#[pyfunction]
#[pyo3(signature = (vertices, faces, source=None))]
pub fn _mesh_with_source(
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    source: Option<String>,
) -> PyResult<Mesh> {
    Ok(Mesh::wrap(from_arrays(vertices, faces)?, source))
}
