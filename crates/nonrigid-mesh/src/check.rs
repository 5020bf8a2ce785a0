//! The `check` report: what is wrong with a mesh, and whether it is watertight.
//!
//! [`check`] counts every defect that real benchmark meshes show (holes, pinched vertices,
//! duplicate vertices and faces, degenerate triangles, several components, unused or non-finite
//! vertices) and gives the verdict *watertight*: a closed, consistently oriented 2-manifold.
//! Topological counts come from [`crate::topology::Topology`].

use crate::topology::Topology;
use crate::trimesh::{norm, sub};
use crate::TriMesh;
use serde::Serialize;
use std::collections::HashSet;

/// What `check` found in a mesh. Counts are of elements (faces, vertices, edges, loops).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct CheckReport {
    /// Number of vertices (all, referenced or not).
    pub vertices: usize,
    /// Number of faces.
    pub faces: usize,
    /// Number of undirected edges.
    pub edges: usize,
    /// Edges with exactly one incident face.
    pub boundary_edges: usize,
    /// Closed boundary curves (holes and open rims).
    pub boundary_loops: usize,
    /// Edges with more than two incident faces.
    pub non_manifold_edges: usize,
    /// Vertices whose faces form more than one fan (bow-tie pinch points).
    pub non_manifold_vertices: usize,
    /// Connected components (faces joined through shared vertices).
    pub components: usize,
    /// Faces with a repeated vertex index or (numerically) zero area; see [`is_degenerate`].
    pub zero_area_faces: usize,
    /// Faces with the same vertex set as an earlier face, in any order.
    pub duplicate_faces: usize,
    /// Vertices whose position equals an earlier vertex's exactly.
    pub duplicate_vertex_positions: usize,
    /// Vertices used by no face.
    pub unreferenced_vertices: usize,
    /// Vertices with a NaN or infinite coordinate.
    pub non_finite_coordinates: usize,
    /// `V - E + F`, counting only referenced vertices.
    pub euler_characteristic: i64,
    /// Total genus for a manifold orientable mesh (see [`crate::topology`]); `None` otherwise.
    pub genus: Option<i64>,
    /// Whether every shared edge is traversed in opposite directions by its two faces.
    pub consistently_oriented: bool,
    /// Closed 2-manifold: faces exist, no boundary, no non-manifold edge or vertex, consistently
    /// oriented.
    pub watertight: bool,
}

/// A face is degenerate when two of its indices are equal or its area is below `1e-12` times
/// the square of its longest edge (so the test does not depend on the mesh's scale), or is not
/// finite.
pub fn is_degenerate(mesh: &TriMesh, f: usize) -> bool {
    let t = mesh.triangles[f];
    if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
        return true;
    }
    let [a, b, c] = mesh.corners(f);
    let twice_area = norm(mesh.face_cross(f));
    let longest = norm(sub(b, a)).max(norm(sub(c, b))).max(norm(sub(a, c)));
    !(twice_area.is_finite() && twice_area > 2e-12 * longest * longest)
}

/// Bit pattern of a position with `-0.0` read as `0.0`, for exact-duplicate detection.
pub(crate) fn position_key(p: [f64; 3]) -> [u64; 3] {
    p.map(|c| if c == 0.0 { 0u64 } else { c.to_bits() })
}

/// Builds the report.
pub fn check(mesh: &TriMesh) -> CheckReport {
    let topo = Topology::new(mesh);
    let non_manifold_edges = topo.non_manifold_edges().len();
    let non_manifold_vertices = topo.non_manifold_vertices().len();
    let boundary_edges = topo.boundary_edges().len();
    let orientation = topo.orientation();
    let zero_area_faces = (0..mesh.num_faces())
        .filter(|&f| is_degenerate(mesh, f))
        .count();
    let mut seen_faces = HashSet::with_capacity(mesh.num_faces());
    let duplicate_faces = mesh
        .triangles
        .iter()
        .filter(|t| {
            let mut s = **t;
            s.sort_unstable();
            !seen_faces.insert(s)
        })
        .count();
    let mut seen_pos = HashSet::with_capacity(mesh.num_vertices());
    let duplicate_vertex_positions = mesh
        .positions
        .iter()
        .filter(|p| !seen_pos.insert(position_key(**p)))
        .count();
    let unreferenced_vertices = mesh.num_vertices() - topo.num_referenced_vertices();
    let non_finite_coordinates = mesh
        .positions
        .iter()
        .filter(|p| p.iter().any(|c| !c.is_finite()))
        .count();
    let watertight = mesh.num_faces() > 0
        && boundary_edges == 0
        && non_manifold_edges == 0
        && non_manifold_vertices == 0
        && orientation.consistent;
    CheckReport {
        vertices: mesh.num_vertices(),
        faces: mesh.num_faces(),
        edges: topo.num_edges(),
        boundary_edges,
        boundary_loops: topo.boundary_loops().len(),
        non_manifold_edges,
        non_manifold_vertices,
        components: topo.components().count,
        zero_area_faces,
        duplicate_faces,
        duplicate_vertex_positions,
        unreferenced_vertices,
        non_finite_coordinates,
        euler_characteristic: topo.euler_characteristic(),
        genus: topo.genus(),
        consistently_oriented: orientation.consistent,
        watertight,
    }
}

impl CheckReport {
    /// One human-readable line per problem found; empty for a clean watertight mesh.
    pub fn summary_problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut add = |n: usize, what: &str| {
            if n > 0 {
                out.push(format!("{n} {what}"));
            }
        };
        add(
            self.non_finite_coordinates,
            "vertices with non-finite coordinates",
        );
        add(self.boundary_edges, "boundary edges");
        add(self.boundary_loops, "boundary loops");
        add(self.non_manifold_edges, "non-manifold edges");
        add(self.non_manifold_vertices, "non-manifold vertices");
        add(self.zero_area_faces, "zero-area faces");
        add(self.duplicate_faces, "duplicate faces");
        add(
            self.duplicate_vertex_positions,
            "duplicate vertex positions",
        );
        add(self.unreferenced_vertices, "unreferenced vertices");
        if self.components > 1 {
            out.push(format!("{} components", self.components));
        }
        if self.faces == 0 {
            out.push("no faces".to_string());
        }
        if self.faces > 0 && !self.consistently_oriented {
            out.push("inconsistent face orientation".to_string());
        }
        out
    }
}

/// Whether the methods can work on `mesh`: at least one face, finite coordinates, positive
/// finite area and 4 vertices. Defects the methods cope with (holes, several components,
/// unreferenced vertices) are not reasons; [`check`] reports them.
pub fn usable(mesh: &TriMesh) -> Result<(), String> {
    if mesh.num_faces() == 0 {
        return Err("the mesh has no faces".into());
    }
    if mesh.num_vertices() < 4 {
        return Err(format!(
            "the mesh has only {} vertices",
            mesh.num_vertices()
        ));
    }
    if let Some(v) = mesh
        .positions
        .iter()
        .position(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(format!("vertex {v} has a non-finite coordinate"));
    }
    let area = mesh.total_area();
    if !(area > 0.0 && area.is_finite()) {
        return Err(format!("the surface area is {area}"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{cube, icosphere, tetrahedron, torus};

    #[test]
    fn clean_tetrahedron() {
        let r = check(&tetrahedron());
        assert!(r.watertight);
        assert_eq!(r.genus, Some(0));
        assert_eq!(r.euler_characteristic, 2);
        assert!(r.summary_problems().is_empty());
    }

    #[test]
    fn degenerate_is_scale_independent() {
        let mut m = TriMesh::new(
            vec![[0.0, 0.0, 0.0], [1e-6, 0.0, 0.0], [2e-6, 0.0, 0.0]],
            vec![[0, 1, 2]],
        )
        .unwrap();
        assert!(is_degenerate(&m, 0));
        m.positions[2] = [0.0, 1e-6, 0.0];
        assert!(!is_degenerate(&m, 0));
        m.triangles[0] = [0, 1, 1];
        assert!(is_degenerate(&m, 0));
    }

    #[test]
    fn report_serialises() {
        let j = serde_json::to_value(check(&cube())).unwrap();
        assert_eq!(j["faces"], 12);
        assert_eq!(j["watertight"], true);
        let r = check(&torus(1.0, 0.3, 8, 6));
        assert_eq!(r.genus, Some(1));
        assert_eq!(check(&icosphere(2)).genus, Some(0));
    }
}
