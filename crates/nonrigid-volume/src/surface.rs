//! Iso-surface extraction from a voxel grid by marching tetrahedra (Doi and Koide 1991, "An
//! efficient method of triangulating equi-valued surfaces by using tetrahedral cells").
//!
//! The lattice of voxel centres is cut into cubes, each cube into the six tetrahedra of the
//! Kuhn (Freudenthal) subdivision around its main diagonal, which match face to face between
//! neighbouring cubes. In each tetrahedron the field is interpolated linearly, so its level set
//! is one triangle (one corner on the other side) or one planar quad (two and two), with corners
//! on the edges where the field changes sign, placed by linear interpolation. A crossing point
//! is created once per lattice edge and shared by every tetrahedron on that edge. The result is
//! the level set of a piecewise-linear function that never equals the level at a lattice point
//! (values equal to the level count as inside), hence a closed 2-manifold whenever the grid's
//! outer layer is outside, with no ambiguous cases (the reason to prefer tetrahedra to the cube
//! tables of marching cubes, whose face ambiguities need extra rules to stay manifold).
//! Triangles are oriented so their normals point from the inside corners towards the outside
//! ones. Crossings are kept at least [`MIN_FRACTION`] of an edge from its ends, so no triangle
//! collapses to zero area.
//!
//! Hand-written: the marching-cubes crates on crates.io produce triangle soups (no shared
//! vertices) or depend on large geometry stacks.

use crate::VoxelGrid;
use nonrigid_mesh::TriMesh;
use std::collections::HashMap;

/// Smallest distance of a crossing point from an edge's end, as a fraction of the edge.
pub const MIN_FRACTION: f64 = 1e-3;

/// The six tetrahedra of a cube around its diagonal from corner 0 to corner 7 (corner `c` at
/// offset `(c & 1, (c >> 1) & 1, (c >> 2) & 1)`): the paths 0 -> 7 along the three axes in
/// every order.
const KUHN: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// The surface `{x : field(x) = level}` of the grid's values, inside being `value >= level`
/// (see the module doc). Empty when no cube changes sign.
pub fn extract_isosurface(grid: &VoxelGrid, level: f32) -> TriMesh {
    let [nx, ny, nz] = grid.dims;
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut crossing: HashMap<(usize, usize), u32> = HashMap::new();
    if nx < 2 || ny < 2 || nz < 2 {
        return TriMesh::default();
    }
    let inside = |i: usize| grid.values[i] >= level;
    let point = |i: usize| {
        let [a, b, c] = grid.coords(i);
        grid.centre(a, b, c)
    };
    for k in 0..nz - 1 {
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let corner: [usize; 8] = std::array::from_fn(|c| {
                    grid.index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1))
                });
                let ins: [bool; 8] = corner.map(inside);
                if ins.iter().all(|&x| x) || ins.iter().all(|&x| !x) {
                    continue;
                }
                for tet in KUHN {
                    let ids = tet.map(|c| corner[c]);
                    let (inn, out): (Vec<usize>, Vec<usize>) =
                        ids.iter().partition(|&&g| inside(g));
                    if inn.is_empty() || out.is_empty() {
                        continue;
                    }
                    let mut vert = |a: usize, b: usize| -> u32 {
                        // a inside, b outside.
                        *crossing.entry((a.min(b), a.max(b))).or_insert_with(|| {
                            let (fa, fb) = (
                                grid.values[a] as f64 - level as f64,
                                grid.values[b] as f64 - level as f64,
                            );
                            let t = (fa / (fa - fb)).clamp(MIN_FRACTION, 1.0 - MIN_FRACTION);
                            let (pa, pb) = (point(a), point(b));
                            positions.push([0, 1, 2].map(|q| pa[q] + t * (pb[q] - pa[q])));
                            positions.len() as u32 - 1
                        })
                    };
                    let polygon: Vec<u32> = match (inn.len(), out.len()) {
                        (1, 3) => out.iter().map(|&b| vert(inn[0], b)).collect(),
                        (3, 1) => inn.iter().map(|&a| vert(a, out[0])).collect(),
                        _ => {
                            let (a, b, c, d) = (inn[0], inn[1], out[0], out[1]);
                            vec![vert(a, c), vert(a, d), vert(b, d), vert(b, c)]
                        }
                    };
                    let centroid = |set: &[usize]| {
                        let mut s = [0.0; 3];
                        for &g in set {
                            let p = point(g);
                            for q in 0..3 {
                                s[q] += p[q] / set.len() as f64;
                            }
                        }
                        s
                    };
                    let (ci, co) = (centroid(&inn), centroid(&out));
                    let outward = [0, 1, 2].map(|q| co[q] - ci[q]);
                    let p = |v: u32| positions[v as usize];
                    let n = {
                        let (a, b, c) = (p(polygon[0]), p(polygon[1]), p(polygon[2]));
                        let e1 = [0, 1, 2].map(|q| b[q] - a[q]);
                        let e2 = [0, 1, 2].map(|q| c[q] - a[q]);
                        let mut n = nonrigid_mesh::trimesh::cross(e1, e2);
                        if polygon.len() == 4 {
                            let d = p(polygon[3]);
                            let e3 = [0, 1, 2].map(|q| d[q] - a[q]);
                            let m = nonrigid_mesh::trimesh::cross(e2, e3);
                            for q in 0..3 {
                                n[q] += m[q];
                            }
                        }
                        n
                    };
                    let flip = nonrigid_mesh::trimesh::dot(n, outward) < 0.0;
                    let mut emit = |a: u32, b: u32, c: u32| {
                        triangles.push(if flip { [a, c, b] } else { [a, b, c] });
                    };
                    emit(polygon[0], polygon[1], polygon[2]);
                    if polygon.len() == 4 {
                        emit(polygon[0], polygon[2], polygon[3]);
                    }
                }
            }
        }
    }
    TriMesh {
        positions,
        triangles,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::check::check;

    fn sphere_grid(n: usize, r: f64) -> VoxelGrid {
        let side = 2.0 / n as f64;
        let mut g = VoxelGrid::new([-1.0 - side; 3], side, [n + 2; 3]).unwrap();
        for idx in 0..g.len() {
            let [i, j, k] = g.coords(idx);
            let c = g.centre(i, j, k);
            g.values[idx] = (r - (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()) as f32;
        }
        g
    }

    #[test]
    fn sphere_is_a_closed_outward_sphere() {
        let g = sphere_grid(20, 0.7);
        let m = extract_isosurface(&g, 0.0);
        let r = check(&m);
        assert!(r.watertight, "{r:?}");
        assert_eq!(r.genus, Some(0));
        assert_eq!(r.components, 1);
        assert_eq!(r.zero_area_faces, 0);
        // Vertices on the sphere up to the linear interpolation's error on a cell of 0.1.
        for p in &m.positions {
            let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            assert!((d - 0.7).abs() < 0.01, "{d}");
        }
        // Outward: positive enclosed volume close to the ball's.
        let v = crate::enclosed_volume(&m);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.343;
        assert!((v / exact - 1.0).abs() < 0.03, "{v} vs {exact}");
    }

    #[test]
    fn two_balls_give_two_closed_components_and_nothing_gives_nothing() {
        let side = 0.1;
        let mut g = VoxelGrid::new([-1.5, -0.7, -0.7], side, [30, 14, 14]).unwrap();
        for idx in 0..g.len() {
            let [i, j, k] = g.coords(idx);
            let c = g.centre(i, j, k);
            let d1 = ((c[0] + 0.7).powi(2) + c[1] * c[1] + c[2] * c[2]).sqrt();
            let d2 = ((c[0] - 0.7).powi(2) + c[1] * c[1] + c[2] * c[2]).sqrt();
            g.values[idx] = (0.45 - d1.min(d2)) as f32;
        }
        let m = extract_isosurface(&g, 0.0);
        let r = check(&m);
        assert!(r.watertight && r.components == 2, "{r:?}");
        let empty = VoxelGrid::new([0.0; 3], 1.0, [4, 4, 4]).unwrap();
        assert_eq!(extract_isosurface(&empty, 0.5).num_faces(), 0);
    }
}
