//! Meshes built in code for tests, examples and benchmarks: icosphere, torus, grid, tetrahedron,
//! cube and cylinder.
//!
//! Every closed primitive is a 2-manifold with shared vertices and faces ordered counter-clockwise
//! seen from outside, so its signed volume is positive. Hand-written: each is a few lines and no
//! crate offers them over our [`TriMesh`].

use crate::TriMesh;
use std::collections::HashMap;
use std::f64::consts::TAU;

/// A unit-radius icosphere centred at the origin: the icosahedron subdivided `subdivisions` times
/// (each triangle into four), new vertices projected onto the sphere.
///
/// Vertex counts are `10 * 4^s + 2` (12, 42, 162, 642, 2562, 10242 for s = 0..5); face counts
/// `20 * 4^s`.
pub fn icosphere(subdivisions: u32) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .into_iter()
    .map(normalized)
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        // Midpoints are shared between the two faces of an edge, keyed by the sorted edge.
        let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 3 / 2);
        let mut next = Vec::with_capacity(triangles.len() * 4);
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<[f64; 3]>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                let (pa, pb) = (positions[a as usize], positions[b as usize]);
                positions.push(normalized([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                (positions.len() - 1) as u32
            })
        };
        for &[a, b, c] in &triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// A torus around the z axis with major radius `major` and tube radius `minor`, `nu` segments
/// around the axis and `nv` around the tube (each at least 3): `nu * nv` vertices and
/// `2 * nu * nv` triangles, genus 1.
///
/// # Panics
/// If `nu < 3` or `nv < 3` (a programming error: the surface would not be a manifold).
pub fn torus(major: f64, minor: f64, nu: usize, nv: usize) -> TriMesh {
    assert!(nu >= 3 && nv >= 3, "torus needs nu, nv >= 3");
    let mut positions = Vec::with_capacity(nu * nv);
    for i in 0..nu {
        let u = TAU * i as f64 / nu as f64;
        for j in 0..nv {
            let v = TAU * j as f64 / nv as f64;
            let r = major + minor * v.cos();
            positions.push([r * u.cos(), r * u.sin(), minor * v.sin()]);
        }
    }
    let id = |i: usize, j: usize| ((i % nu) * nv + (j % nv)) as u32;
    let mut triangles = Vec::with_capacity(2 * nu * nv);
    for i in 0..nu {
        for j in 0..nv {
            // d/du x d/dv points outward for this parametrisation, so (i,j),(i+1,j),(i+1,j+1)
            // is counter-clockwise from outside.
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// A flat `width` x `height` rectangle in the plane z = 0 with its lower-left corner at the origin,
/// split into `nx` x `ny` cells of two triangles: `(nx+1)(ny+1)` vertices, normals towards +z,
/// one boundary loop.
///
/// # Panics
/// If `nx` or `ny` is zero.
pub fn grid(nx: usize, ny: usize, width: f64, height: f64) -> TriMesh {
    assert!(nx >= 1 && ny >= 1, "grid needs nx, ny >= 1");
    let mut positions = Vec::with_capacity((nx + 1) * (ny + 1));
    for j in 0..=ny {
        for i in 0..=nx {
            positions.push([
                width * i as f64 / nx as f64,
                height * j as f64 / ny as f64,
                0.0,
            ]);
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut triangles = Vec::with_capacity(2 * nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// The corner tetrahedron with vertices at the origin and the three unit points (area
/// `3/2 + sqrt(3)/2`, volume `1/6`).
pub fn tetrahedron() -> TriMesh {
    TriMesh {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    }
}

/// The unit cube `[-1/2, 1/2]^3` centred at the origin: 8 vertices, 12 triangles.
pub fn cube() -> TriMesh {
    let mut positions = Vec::with_capacity(8);
    // Vertex k has coordinates given by its bits: x = bit 0, y = bit 1, z = bit 2.
    for k in 0..8u32 {
        positions.push([
            (k & 1) as f64 - 0.5,
            ((k >> 1) & 1) as f64 - 0.5,
            ((k >> 2) & 1) as f64 - 0.5,
        ]);
    }
    // Quads counter-clockwise from outside, each split along its first diagonal.
    let quads: [[u32; 4]; 6] = [
        [0, 2, 3, 1], // z = -1/2
        [4, 5, 7, 6], // z = +1/2
        [0, 1, 5, 4], // y = -1/2
        [2, 6, 7, 3], // y = +1/2
        [0, 4, 6, 2], // x = -1/2
        [1, 3, 7, 5], // x = +1/2
    ];
    let triangles = quads
        .iter()
        .flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]])
        .collect();
    TriMesh {
        positions,
        triangles,
    }
}

/// A closed cylinder around the z axis, centred at the origin (z from `-height/2` to `height/2`),
/// with `segments` vertices around (at least 3) and `rings` bands along the axis (at least 1),
/// capped by a fan around a centre vertex at each end: `segments * (rings + 1) + 2` vertices and
/// `2 * segments * (rings + 1)` triangles.
///
/// # Panics
/// If `segments < 3` or `rings == 0`.
pub fn cylinder(radius: f64, height: f64, segments: usize, rings: usize) -> TriMesh {
    assert!(
        segments >= 3 && rings >= 1,
        "cylinder needs segments >= 3, rings >= 1"
    );
    let mut positions = Vec::with_capacity(segments * (rings + 1) + 2);
    for r in 0..=rings {
        let z = height * (r as f64 / rings as f64 - 0.5);
        for s in 0..segments {
            let a = TAU * s as f64 / segments as f64;
            positions.push([radius * a.cos(), radius * a.sin(), z]);
        }
    }
    let bottom = positions.len() as u32;
    positions.push([0.0, 0.0, -height / 2.0]);
    let top = positions.len() as u32;
    positions.push([0.0, 0.0, height / 2.0]);
    let id = |r: usize, s: usize| (r * segments + s % segments) as u32;
    let mut triangles = Vec::with_capacity(2 * segments * (rings + 1));
    for r in 0..rings {
        for s in 0..segments {
            // Around (+angle) then up (+z): the cross product points outward.
            let (a, b, c, d) = (id(r, s), id(r, s + 1), id(r + 1, s + 1), id(r + 1, s));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    for s in 0..segments {
        triangles.push([bottom, id(0, s + 1), id(0, s)]);
        triangles.push([top, id(rings, s), id(rings, s + 1)]);
    }
    TriMesh {
        positions,
        triangles,
    }
}

/// Normalises a vector to unit length.
fn normalized(p: [f64; 3]) -> [f64; 3] {
    let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / l, p[1] / l, p[2] / l]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trimesh::{cross, dot, norm};

    /// Signed volume by the divergence theorem: positive for outward-oriented closed meshes.
    fn signed_volume(m: &TriMesh) -> f64 {
        (0..m.num_faces())
            .map(|f| {
                let [a, b, c] = m.corners(f);
                dot(a, cross(b, c)) / 6.0
            })
            .sum()
    }

    /// Count of directed half-edges per undirected edge; closed and consistently oriented iff
    /// every edge appears exactly once in each direction.
    fn closed_and_oriented(m: &TriMesh) -> bool {
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                *directed.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        directed
            .iter()
            .all(|(&(a, b), &n)| n == 1 && directed.get(&(b, a)) == Some(&1))
    }

    fn boundary_edges(m: &TriMesh) -> usize {
        let mut undirected: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &m.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *undirected.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        undirected.values().filter(|&&n| n == 1).count()
    }

    fn euler(m: &TriMesh) -> i64 {
        let e = m.num_faces() * 3 / 2;
        m.num_vertices() as i64 - e as i64 + m.num_faces() as i64
    }

    #[test]
    fn icosphere_counts_closed_outward_and_on_unit_sphere() {
        let expected = [12, 42, 162, 642, 2562, 10242];
        for (s, &nv) in expected.iter().enumerate() {
            let m = icosphere(s as u32);
            assert_eq!(m.num_vertices(), nv);
            assert_eq!(m.num_faces(), 20 * 4usize.pow(s as u32));
            if s <= 3 {
                assert!(closed_and_oriented(&m), "s = {s}");
                assert_eq!(euler(&m), 2);
            }
            assert!(signed_volume(&m) > 0.0);
            for p in &m.positions {
                assert!((norm(*p) - 1.0).abs() < 1e-12);
            }
        }
        // Volume converges to 4/3 pi from below.
        let v = signed_volume(&icosphere(4));
        assert!(v < 4.0 / 3.0 * std::f64::consts::PI && v > 4.1);
    }

    #[test]
    fn torus_is_closed_genus_one_with_expected_area() {
        let m = torus(2.0, 0.5, 64, 32);
        assert_eq!(m.num_vertices(), 64 * 32);
        assert_eq!(m.num_faces(), 2 * 64 * 32);
        assert!(closed_and_oriented(&m));
        assert_eq!(euler(&m), 0);
        assert!(signed_volume(&m) > 0.0);
        // Area 4 pi^2 R r, volume 2 pi^2 R r^2, within discretisation error.
        let pi2 = std::f64::consts::PI.powi(2);
        assert!((m.total_area() / (4.0 * pi2 * 2.0 * 0.5) - 1.0).abs() < 0.01);
        assert!((signed_volume(&m) / (2.0 * pi2 * 2.0 * 0.25) - 1.0).abs() < 0.01);
    }

    #[test]
    fn grid_is_flat_with_one_boundary() {
        let m = grid(4, 3, 2.0, 1.5);
        assert_eq!(m.num_vertices(), 20);
        assert_eq!(m.num_faces(), 24);
        assert_eq!(boundary_edges(&m), 2 * (4 + 3));
        assert!((m.total_area() - 3.0).abs() < 1e-12);
        for n in m.face_normals() {
            assert!((n[2] - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn tetrahedron_and_cube_are_closed_and_outward() {
        let t = tetrahedron();
        assert!(closed_and_oriented(&t));
        assert!((signed_volume(&t) - 1.0 / 6.0).abs() < 1e-12);
        let c = cube();
        assert_eq!((c.num_vertices(), c.num_faces()), (8, 12));
        assert!(closed_and_oriented(&c));
        assert!((signed_volume(&c) - 1.0).abs() < 1e-12);
        assert!((c.total_area() - 6.0).abs() < 1e-12);
        // Every face normal points away from the centre.
        for f in 0..c.num_faces() {
            let [a, b, cc] = c.corners(f);
            let centroid = [
                (a[0] + b[0] + cc[0]) / 3.0,
                (a[1] + b[1] + cc[1]) / 3.0,
                (a[2] + b[2] + cc[2]) / 3.0,
            ];
            assert!(dot(c.face_cross(f), centroid) > 0.0);
        }
    }

    #[test]
    fn cylinder_is_closed_and_outward() {
        let m = cylinder(1.0, 2.0, 48, 4);
        assert_eq!(m.num_vertices(), 48 * 5 + 2);
        assert_eq!(m.num_faces(), 2 * 48 * 5);
        assert!(closed_and_oriented(&m));
        assert_eq!(euler(&m), 2);
        let v = signed_volume(&m);
        assert!(v > 0.0 && (v / (std::f64::consts::PI * 2.0) - 1.0).abs() < 0.01);
    }
}
