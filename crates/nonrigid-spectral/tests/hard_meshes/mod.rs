//! Meshes that break a naive cotangent Laplacian or eigensolver, built in code: a coiled tube
//! (clustered spectrum), an icosphere with zero-area faces and a collapsed edge, needles, a
//! noisy sphere and a non-manifold "book" of pages sharing one spine edge chain.
//! Shared by the tests and `examples/bench_hard_meshes.rs` (included with `#[path]`).
#![allow(dead_code)]

use nonrigid_mesh::primitives::{cylinder, icosphere};
use nonrigid_mesh::TriMesh;
use std::f64::consts::TAU;

/// A closed tube of radius `r` around a helix of radius `coil` and pitch `pitch` with `turns`
/// turns: the capped cylinder of `segments x (rings + 1)` vertices bent along the helix with its
/// Frenet frame (genus 0, `segments * (rings + 1) + 2` vertices).
pub fn helix_tube(
    segments: usize,
    rings: usize,
    turns: f64,
    coil: f64,
    pitch: f64,
    r: f64,
) -> TriMesh {
    let height = 1.0;
    let mut m = cylinder(r, height, segments, rings);
    let rise = pitch / TAU;
    let speed = (coil * coil + rise * rise).sqrt();
    for p in m.positions.iter_mut() {
        let t = (p[2] / height + 0.5) * TAU * turns;
        let (s, c) = t.sin_cos();
        let centre = [coil * c, coil * s, rise * t];
        let tangent = [-coil * s / speed, coil * c / speed, rise / speed];
        let normal = [-c, -s, 0.0];
        // binormal = tangent x normal
        let binormal = [
            tangent[1] * normal[2] - tangent[2] * normal[1],
            tangent[2] * normal[0] - tangent[0] * normal[2],
            tangent[0] * normal[1] - tangent[1] * normal[0],
        ];
        let (x, y) = (p[0], p[1]);
        for i in 0..3 {
            p[i] = centre[i] + x * normal[i] + y * binormal[i];
        }
    }
    m
}

/// The 3,842-vertex coiled spring of the second failure: 16 segments around, 240 rings,
/// 12 turns of a unit-radius coil with pitch 0.3 and tube radius 0.1.
pub fn spring() -> TriMesh {
    helix_tube(16, 239, 12.0, 1.0, 0.3, 0.1)
}

/// Icosphere(3) with `count` zero-area faces: vertices spread over the sphere each moved onto the
/// midpoint of the opposite edge of one of their faces (that face becomes a segment), and one
/// more vertex moved onto a neighbour (a duplicated position: two faces collapse to a point pair
/// and an edge of length zero).
pub fn sphere_with_zero_area_faces(count: usize) -> TriMesh {
    let mut m = icosphere(3);
    let n = m.num_vertices();
    let mut moved = vec![false; n];
    let mut done = 0;
    for f in 0..m.num_faces() {
        if done == count {
            break;
        }
        let [a, b, c] = m.triangles[f].map(|v| v as usize);
        if f % 37 != 0 || moved[a] || moved[b] || moved[c] {
            continue;
        }
        let mid = [0, 1, 2].map(|i| 0.5 * (m.positions[b][i] + m.positions[c][i]));
        m.positions[a] = mid;
        moved[a] = true;
        moved[b] = true;
        moved[c] = true;
        done += 1;
    }
    // A duplicated vertex: an unmoved vertex collapsed onto a neighbour.
    let f = (0..m.num_faces())
        .rev()
        .find(|&f| m.triangles[f].iter().all(|&v| !moved[v as usize]))
        .expect("an untouched face");
    let [a, b, _] = m.triangles[f].map(|v| v as usize);
    m.positions[a] = m.positions[b];
    m
}

/// Icosphere(3) with needles: a few vertices pushed to within `1e-9` of the line through two of
/// their neighbours, so their faces have angles near 0 and near pi but still positive area.
pub fn sphere_with_needles() -> TriMesh {
    let mut m = icosphere(3);
    for f in (0..m.num_faces()).step_by(53) {
        let [a, b, c] = m.triangles[f].map(|v| v as usize);
        let (pb, pc) = (m.positions[b], m.positions[c]);
        let t = 0.3;
        let mut p = [0, 1, 2].map(|i| pb[i] + t * (pc[i] - pb[i]));
        p[0] += 1e-9;
        m.positions[a] = p;
    }
    m
}

/// Icosphere(3) with every coordinate perturbed by at most `amplitude` (deterministic).
pub fn noisy_sphere(amplitude: f64) -> TriMesh {
    let mut m = icosphere(3);
    for (i, p) in m.positions.iter_mut().enumerate() {
        for (c, x) in p.iter_mut().enumerate() {
            let phase = (i * 3 + c) as f64;
            *x += amplitude * (phase * 12.9898).sin();
        }
    }
    m
}

/// A non-manifold "book": `pages` grids of `width x height` vertices around a common spine of
/// `height` vertices on the z axis (each spine edge is shared by `pages` triangles... one per page
/// side: `pages` faces in all), page `p` in the half-plane at angle `p * 2 pi / pages`.
pub fn book(pages: usize, width: usize, height: usize) -> TriMesh {
    let mut positions: Vec<[f64; 3]> = (0..height)
        .map(|j| [0.0, 0.0, j as f64 / (height - 1) as f64])
        .collect();
    let mut triangles = Vec::new();
    for p in 0..pages {
        let a = TAU * p as f64 / pages as f64;
        let base = positions.len();
        for i in 1..width {
            for j in 0..height {
                let r = i as f64 / (height - 1) as f64;
                positions.push([r * a.cos(), r * a.sin(), j as f64 / (height - 1) as f64]);
            }
        }
        let id = |i: usize, j: usize| -> u32 {
            if i == 0 {
                j as u32
            } else {
                (base + (i - 1) * height + j) as u32
            }
        };
        for i in 0..width - 1 {
            for j in 0..height - 1 {
                triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
    }
    TriMesh {
        positions,
        triangles,
    }
}
