//! Each repair step on a mesh built to need it, and the steps together.

use nonrigid_mesh::check::check;
use nonrigid_mesh::primitives::{icosphere, tetrahedron};
use nonrigid_mesh::repair::{repair, RepairLog, RepairSteps};
use nonrigid_mesh::TriMesh;

fn only(f: impl Fn(&mut RepairSteps)) -> RepairSteps {
    let mut s = RepairSteps::default();
    f(&mut s);
    s
}

/// An icosphere with every face given its own three vertices (a "triangle soup", as STL gives).
fn soup(m: &TriMesh) -> TriMesh {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for t in &m.triangles {
        let base = positions.len() as u32;
        positions.extend(t.iter().map(|&v| m.positions[v as usize]));
        triangles.push([base, base + 1, base + 2]);
    }
    TriMesh::new(positions, triangles).unwrap()
}

#[test]
fn weld_then_unreferenced_restores_a_soup() {
    let s = icosphere(1);
    let m = soup(&s);
    assert_eq!(check(&m).components, s.num_faces());
    let (w, log) = repair(&m, &only(|s| s.weld_duplicates = true));
    assert_eq!(log.vertices_welded, m.num_vertices() - s.num_vertices());
    assert_eq!(w.num_vertices(), m.num_vertices()); // weld alone keeps the array
    let (r, log) = repair(&m, &RepairSteps::parse("weld,unreferenced").unwrap());
    assert_eq!(
        log.unreferenced_vertices_dropped,
        m.num_vertices() - s.num_vertices()
    );
    assert_eq!(r.num_vertices(), s.num_vertices());
    let c = check(&r);
    assert!(c.watertight && c.genus == Some(0) && c.duplicate_vertex_positions == 0);
}

#[test]
fn degenerate_and_duplicate_faces() {
    let mut m = tetrahedron();
    m.triangles.push([0, 0, 1]); // repeated index
    m.positions.push([0.5, 0.0, 0.0]); // on edge (0, 1)
    m.triangles.push([0, 4, 1]); // zero area
    m.triangles.push([2, 1, 0]); // same set as face 0, other order
    m.triangles.push([0, 2, 1]); // exact repeat of face 0
    let (r, log) = repair(&m, &only(|s| s.drop_degenerate = true));
    assert_eq!(log.degenerate_faces_dropped, 2);
    assert_eq!(r.num_faces(), 6);
    let (r, log) = repair(&r, &only(|s| s.drop_duplicate_faces = true));
    assert_eq!(log.duplicate_faces_dropped, 2);
    assert_eq!(r.triangles, tetrahedron().triangles); // first occurrences kept, in order
}

#[test]
fn largest_component_and_unreferenced() {
    let small = tetrahedron();
    let big = icosphere(1);
    let mut m = small.clone();
    let off = m.num_vertices() as u32;
    m.positions
        .extend(big.positions.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
    m.triangles
        .extend(big.triangles.iter().map(|t| t.map(|v| v + off)));
    let (r, log) = repair(
        &m,
        &RepairSteps::parse("largest-component,unreferenced").unwrap(),
    );
    assert_eq!(log.components_dropped, 1);
    assert_eq!(log.component_faces_dropped, 4);
    assert_eq!(log.unreferenced_vertices_dropped, 4);
    assert_eq!(r.num_faces(), big.num_faces());
    assert_eq!(r.triangles, big.triangles); // compacted indices, order kept
    assert!((r.positions[0][0] - big.positions[0][0] - 5.0).abs() < 1e-12);
}

#[test]
fn all_steps_on_a_clean_mesh_change_nothing() {
    let m = icosphere(2);
    let (r, log) = repair(&m, &RepairSteps::all());
    assert_eq!(r, m);
    assert_eq!(log, RepairLog::default());
}

#[test]
fn repair_is_idempotent() {
    let mut m = soup(&icosphere(1));
    m.triangles.push([0, 0, 3]);
    m.positions.push([7.0, 7.0, 7.0]);
    let (once, _) = repair(&m, &RepairSteps::all());
    let (twice, log) = repair(&once, &RepairSteps::all());
    assert_eq!(once, twice);
    assert_eq!(log, RepairLog::default());
}
