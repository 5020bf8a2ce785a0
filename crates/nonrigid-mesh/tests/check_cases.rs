//! `check` on the built cases of issue 2: tetrahedron, torus, cube with a missing face, two
//! spheres, bow-tie; plus the defect counters on hand-made meshes.

use nonrigid_mesh::check::check;
use nonrigid_mesh::primitives::{cube, icosphere, tetrahedron, torus};
use nonrigid_mesh::topology::Topology;
use nonrigid_mesh::TriMesh;

/// `b` appended to `a`, shifted by `dx` along x.
fn union(a: &TriMesh, b: &TriMesh, dx: f64) -> TriMesh {
    let mut m = a.clone();
    let off = a.num_vertices() as u32;
    m.positions
        .extend(b.positions.iter().map(|p| [p[0] + dx, p[1], p[2]]));
    m.triangles
        .extend(b.triangles.iter().map(|t| t.map(|v| v + off)));
    m
}

#[test]
fn tetrahedron_is_closed_genus_zero() {
    let r = check(&tetrahedron());
    assert_eq!((r.vertices, r.faces, r.edges), (4, 4, 6));
    assert_eq!(r.euler_characteristic, 2);
    assert_eq!(r.genus, Some(0));
    assert_eq!(r.components, 1);
    assert_eq!(
        r.boundary_edges + r.non_manifold_edges + r.non_manifold_vertices,
        0
    );
    assert!(r.watertight && r.consistently_oriented);
    assert!(r.summary_problems().is_empty());
}

#[test]
fn torus_is_genus_one() {
    let r = check(&torus(3.0, 1.0, 24, 12));
    assert_eq!(r.euler_characteristic, 0);
    assert_eq!(r.genus, Some(1));
    assert!(r.watertight);
}

#[test]
fn double_torus_by_connected_sum_is_genus_two() {
    // Two tori, each with one face removed, glued along the two triangular holes.
    let a = torus(3.0, 1.0, 12, 6);
    let mut m = union(&a, &a, 10.0);
    let n = a.num_vertices() as u32;
    let ta = m.triangles[0];
    let tb = m.triangles[a.num_faces()];
    m.triangles.remove(a.num_faces());
    m.triangles.remove(0);
    // Tube of 6 triangles joining hole (ta reversed orientation) to hole tb.
    let (p, q) = (ta, [tb[0], tb[2], tb[1]]);
    for k in 0..3 {
        let (a0, a1) = (p[k], p[(k + 1) % 3]);
        let (b0, b1) = (q[k], q[(k + 1) % 3]);
        m.triangles.push([a1, a0, b0]);
        m.triangles.push([a1, b0, b1]);
    }
    assert!(tb.iter().all(|&v| v >= n));
    let r = check(&m);
    assert_eq!(r.boundary_edges, 0);
    assert_eq!(r.components, 1);
    assert_eq!(r.genus, Some(2));
    assert_eq!(r.euler_characteristic, -2);
}

#[test]
fn cube_with_a_missing_face_has_one_boundary_loop() {
    let mut m = cube();
    m.triangles.truncate(10); // drops the two triangles of the x = +1/2 side
    let r = check(&m);
    assert_eq!(r.boundary_edges, 4);
    assert_eq!(r.boundary_loops, 1);
    assert!(!r.watertight);
    assert_eq!(r.genus, Some(0)); // a disc
    let loops = Topology::new(&m).boundary_loops();
    let mut l = loops[0].clone();
    l.sort_unstable();
    assert_eq!(l, vec![1, 3, 5, 7]); // the x = +1/2 corners
    assert!(r.summary_problems().iter().any(|p| p.contains("boundary")));
}

#[test]
fn two_spheres_are_two_components() {
    let s = icosphere(1);
    let r = check(&union(&s, &s, 3.0));
    assert_eq!(r.components, 2);
    assert_eq!(r.euler_characteristic, 4);
    assert_eq!(r.genus, Some(0));
    assert!(r.watertight);
    assert!(r.summary_problems().iter().any(|p| p == "2 components"));
}

#[test]
fn bow_tie_has_a_non_manifold_vertex() {
    // Two triangles sharing only vertex 0.
    let m = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-1.0, -1.0, 0.0],
        ],
        vec![[0, 1, 2], [0, 3, 4]],
    )
    .unwrap();
    let r = check(&m);
    assert_eq!(r.non_manifold_vertices, 1);
    assert_eq!(Topology::new(&m).non_manifold_vertices(), vec![0]);
    assert_eq!(r.non_manifold_edges, 0);
    assert_eq!(r.components, 1);
    assert_eq!(r.genus, None);
    assert!(!r.watertight);
    // Two tetrahedra touching at a vertex: closed, but still pinched.
    let t = tetrahedron();
    let mut u = union(&t, &t, -1.0); // vertex 5 of the copy = (0,0,0) = vertex 0
    for tri in &mut u.triangles {
        for v in tri.iter_mut() {
            if *v == 5 {
                *v = 0;
            }
        }
    }
    let r = check(&u);
    assert_eq!((r.non_manifold_vertices, r.boundary_edges), (1, 0));
    assert_eq!(r.unreferenced_vertices, 1);
    assert!(!r.watertight);
}

#[test]
fn non_manifold_edge_and_defect_counters() {
    // Three triangles on one edge (0, 1), one duplicated in reverse order, a degenerate face,
    // a duplicated position, an unused vertex and a NaN.
    let m = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
            [0.5, 0.0, 1.0],
            [0.5, 1.0, 0.0],
            [2.0, 0.0, 0.0],
            [f64::NAN, 0.0, 0.0],
        ],
        vec![[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 0], [0, 1, 6]],
    )
    .unwrap();
    let r = check(&m);
    assert_eq!(r.non_manifold_edges, 1);
    assert_eq!(r.duplicate_faces, 1);
    assert_eq!(r.zero_area_faces, 1); // (0, 1, 6) is collinear
    assert_eq!(r.duplicate_vertex_positions, 1);
    assert_eq!(r.unreferenced_vertices, 2);
    assert_eq!(r.non_finite_coordinates, 1);
    assert_eq!(r.genus, None);
    assert!(!r.watertight);
    assert!(check(&TriMesh::default())
        .summary_problems()
        .contains(&"no faces".to_string()));
}

#[test]
fn inconsistent_orientation_is_not_watertight() {
    let mut m = icosphere(1);
    m.triangles[7].swap(1, 2);
    let r = check(&m);
    assert!(!r.consistently_oriented && !r.watertight);
    assert_eq!(r.genus, Some(0));
}
