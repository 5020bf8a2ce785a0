//! The triangle mesh type and its elementary geometry (face normals and areas, barycentric vertex
//! areas, bounding box).

use crate::MeshError;
use serde::{Deserialize, Serialize};

/// A triangle mesh: f64 vertex positions and u32 vertex-index triples.
///
/// Indices are checked on construction; geometry may still be degenerate (see `check`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TriMesh {
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// `a - b`.
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Cross product.
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Dot product.
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Euclidean norm.
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

impl TriMesh {
    /// Builds a mesh, checking that every index is in range.
    pub fn new(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        let n = positions.len();
        for (f, t) in triangles.iter().enumerate() {
            for &v in t {
                if v as usize >= n {
                    return Err(MeshError::Invalid(format!(
                        "face {f} refers to vertex {v}, but there are only {n} vertices"
                    )));
                }
            }
        }
        Ok(TriMesh {
            positions,
            triangles,
        })
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn num_faces(&self) -> usize {
        self.triangles.len()
    }

    /// The three corner positions of face `f`.
    #[inline]
    pub fn corners(&self, f: usize) -> [[f64; 3]; 3] {
        let t = self.triangles[f];
        [
            self.positions[t[0] as usize],
            self.positions[t[1] as usize],
            self.positions[t[2] as usize],
        ]
    }

    /// Twice-area vector (unnormalised normal) of face `f`.
    #[inline]
    pub fn face_cross(&self, f: usize) -> [f64; 3] {
        let [a, b, c] = self.corners(f);
        cross(sub(b, a), sub(c, a))
    }

    /// Area of each face.
    pub fn face_areas(&self) -> Vec<f64> {
        (0..self.num_faces())
            .map(|f| 0.5 * norm(self.face_cross(f)))
            .collect()
    }

    /// Unit normal of each face; zero for a degenerate face.
    pub fn face_normals(&self) -> Vec<[f64; 3]> {
        (0..self.num_faces())
            .map(|f| {
                let c = self.face_cross(f);
                let l = norm(c);
                if l > 0.0 && l.is_finite() {
                    [c[0] / l, c[1] / l, c[2] / l]
                } else {
                    [0.0; 3]
                }
            })
            .collect()
    }

    /// Total surface area.
    pub fn total_area(&self) -> f64 {
        self.face_areas().iter().sum()
    }

    /// Barycentric (one third of each incident face) vertex areas.
    pub fn vertex_areas(&self) -> Vec<f64> {
        let mut a = vec![0.0; self.num_vertices()];
        for (f, area) in self.face_areas().into_iter().enumerate() {
            for &v in &self.triangles[f] {
                a[v as usize] += area / 3.0;
            }
        }
        a
    }

    /// Axis-aligned bounding box `(min, max)`; `None` for a mesh with no vertices.
    pub fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        let first = *self.positions.first()?;
        let mut lo = first;
        let mut hi = first;
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        Some((lo, hi))
    }

    /// A content hash of positions and triangles (blake3, hex), stable across runs and platforms.
    pub fn content_hash(&self) -> String {
        let mut h = blake3::Hasher::new();
        h.update(&(self.positions.len() as u64).to_le_bytes());
        for p in &self.positions {
            for c in p {
                h.update(&c.to_le_bytes());
            }
        }
        h.update(&(self.triangles.len() as u64).to_le_bytes());
        for t in &self.triangles {
            for i in t {
                h.update(&i.to_le_bytes());
            }
        }
        h.finalize().to_hex().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tet() -> TriMesh {
        TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
        .unwrap()
    }

    #[test]
    fn areas_of_unit_tetrahedron() {
        let m = tet();
        let total = m.total_area();
        let expected = 1.5 + 3f64.sqrt() / 2.0;
        assert!((total - expected).abs() < 1e-12);
        let va: f64 = m.vertex_areas().iter().sum();
        assert!((va - expected).abs() < 1e-12);
    }

    #[test]
    fn index_out_of_range_is_an_error() {
        let e = TriMesh::new(vec![[0.0; 3]; 2], vec![[0, 1, 2]]).unwrap_err();
        assert!(e.to_string().contains("vertex 2"));
    }

    #[test]
    fn normals_point_outward_on_tetrahedron() {
        let m = tet();
        let n = m.face_normals();
        // face [0,2,1] lies in z = 0 and should point to -z.
        assert!((n[0][2] + 1.0).abs() < 1e-12);
    }
}
