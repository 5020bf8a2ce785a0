//! Resolution change to a target vertex count: above the input's count the mesh is subdivided
//! (each triangle into four at its edge midpoints, which keeps the surface exactly) until it has
//! at least the target, then, as below the input's count, decimated by quadric error
//! ([`super::decimate`]) to exactly the target: one collapse removes one vertex, so the count is
//! met whenever the surface allows that many collapses.

use super::decimate::{decimate, Target};
use crate::{MeshError, TriMesh};
use std::collections::HashMap;

/// One 1-to-4 midpoint subdivision (orientation kept, shared edges split once).
pub fn subdivide_midpoint(mesh: &TriMesh) -> TriMesh {
    let mut positions = mesh.positions.clone();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut midpoint = |a: u32, b: u32, positions: &mut Vec<[f64; 3]>| {
        let key = (a.min(b), a.max(b));
        *mid.entry(key).or_insert_with(|| {
            let (pa, pb) = (positions[a as usize], positions[b as usize]);
            positions.push([0, 1, 2].map(|k| 0.5 * (pa[k] + pb[k])));
            positions.len() as u32 - 1
        })
    };
    let mut triangles = Vec::with_capacity(4 * mesh.num_faces());
    for t in &mesh.triangles {
        let [a, b, c] = *t;
        let ab = midpoint(a, b, &mut positions);
        let bc = midpoint(b, c, &mut positions);
        let ca = midpoint(c, a, &mut positions);
        triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// The mesh at `vertices` vertices (see the module doc).
pub fn to_vertex_count(mesh: &TriMesh, vertices: usize) -> Result<TriMesh, MeshError> {
    if vertices < 4 {
        return Err(MeshError::Invalid(format!(
            "target vertex count {vertices} is below 4"
        )));
    }
    if mesh.num_faces() == 0 {
        return Err(MeshError::Invalid("the mesh has no faces".into()));
    }
    let mut m = mesh.clone();
    while m.num_vertices() < vertices {
        m = subdivide_midpoint(&m);
    }
    decimate(&m, Target::Vertices(vertices))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check;
    use crate::distance::hausdorff;
    use crate::primitives::icosphere;

    #[test]
    fn up_and_down_to_the_count() {
        let m = icosphere(2); // 162 vertices
        let up = to_vertex_count(&m, 500).unwrap();
        assert_eq!(up.num_vertices(), 500);
        assert!(check(&up).watertight);
        // Subdivision is flat, so the refined mesh is the same polyhedron.
        assert!(hausdorff(&m, &up, 2000, 0) < 1e-3);
        let down = to_vertex_count(&m, 60).unwrap();
        assert_eq!(down.num_vertices(), 60);
        assert!(check(&down).watertight);
        let s = subdivide_midpoint(&m);
        assert_eq!(s.num_faces(), 4 * m.num_faces());
        assert!((s.total_area() - m.total_area()).abs() < 1e-12);
        assert!(check(&s).watertight);
        assert!(to_vertex_count(&m, 3).is_err());
    }
}
