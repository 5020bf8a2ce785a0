//! The discrete Laplace-Beltrami operator of a triangle mesh: cotangent stiffness `L` and mass `M`.
//!
//! `L` is the linear-FEM stiffness matrix (Pinkall and Polthier 1993; Meyer, Desbrun, Schroeder and
//! Barr 2003, eq. 8): `L_ij = -1/2 (cot alpha_ij + cot beta_ij)` for an edge `ij` with opposite
//! angles `alpha_ij`, `beta_ij`, and `L_ii = -sum_j L_ij`, so `L` is symmetric positive
//! semi-definite with the constants of each connected component in its kernel. On a boundary edge
//! only one angle exists, which gives the natural (Neumann) boundary condition. The mass is either
//! lumped (one third of each incident triangle's area, the "barycentric" lumping) or the full
//! linear-FEM mass (`A/6` on the diagonal, `A/12` off it, per triangle).
//!
//! Robustness on real meshes (deviations, documented): a cotangent is computed as
//! `dot / max(|cross|, 1e-14 |u||v|)` and clamped to `[-COT_CLAMP, COT_CLAMP]`, so a near-degenerate
//! (needle or cap) triangle gives a large but finite weight; a lumped mass is floored at
//! `1e-12` times the mean vertex mass so that `M` stays definite when every triangle around a vertex
//! has zero area. A vertex used by no triangle has an empty row and is reported as an error.
//!
//! [`intrinsic_delaunay`] builds the cotangent operator of the intrinsic Delaunay triangulation
//! (Bobenko and Springborn 2007; the edge-flip algorithm as used by Sharp and Crane 2020, "A Laplacian
//! for nonmanifold triangle meshes", section 4), whose weights are all non-negative, for
//! meshes with bad triangles. Everything here is hand-written: it is a few dozen lines over our
//! [`TriMesh`] and no crate builds faer matrices from it.

use crate::SpectralError;
use faer::sparse::{SparseColMat, Triplet};
use nonrigid_mesh::trimesh::{cross, dot, norm, sub};
use nonrigid_mesh::TriMesh;
use std::collections::HashMap;

/// Largest magnitude a cotangent weight may take (angles below about 1e-5 rad are clamped).
pub const COT_CLAMP: f64 = 1e5;

/// The stiffness matrix and lumped mass of a mesh: the generalized problem `L phi = lambda M phi`.
#[derive(Debug, Clone)]
pub struct LaplaceBeltrami {
    /// Cotangent stiffness `L` (n x n, symmetric, both triangles stored, positive semi-definite).
    pub stiffness: SparseColMat<usize, f64>,
    /// Lumped (diagonal) mass, one entry per vertex, all positive.
    pub mass: Vec<f64>,
}

impl LaplaceBeltrami {
    /// Number of vertices (the matrix order).
    pub fn n(&self) -> usize {
        self.mass.len()
    }

    /// Total surface area (sum of the lumped masses).
    pub fn total_area(&self) -> f64 {
        self.mass.iter().sum()
    }
}

/// The cotangent of the angle between `u` and `v`, finite for degenerate input.
fn cot(u: [f64; 3], v: [f64; 3]) -> f64 {
    let scale = norm(u) * norm(v);
    if !(scale > 0.0) {
        return 0.0;
    }
    let c = dot(u, v) / norm(cross(u, v)).max(1e-14 * scale);
    c.clamp(-COT_CLAMP, COT_CLAMP)
}

/// Checks coordinates and references; returns per-vertex "is referenced" flags.
fn validate(mesh: &TriMesh) -> Result<(), SpectralError> {
    let n = mesh.num_vertices();
    if n == 0 || mesh.num_faces() == 0 {
        return Err(SpectralError::InvalidMesh(format!(
            "{n} vertices and {} faces: need at least one triangle",
            mesh.num_faces()
        )));
    }
    if let Some(v) = mesh
        .positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(SpectralError::InvalidMesh(format!(
            "vertex {v} has a non-finite coordinate {:?}",
            mesh.positions[v]
        )));
    }
    let mut used = vec![false; n];
    for (f, t) in mesh.triangles.iter().enumerate() {
        for &v in t {
            let v = v as usize;
            if v >= n {
                return Err(SpectralError::InvalidMesh(format!(
                    "face {f} refers to vertex {v}, but there are only {n} vertices"
                )));
            }
            used[v] = true;
        }
    }
    if let Some(v) = used.iter().position(|u| !u) {
        return Err(SpectralError::UnreferencedVertex { vertex: v });
    }
    Ok(())
}

/// Lumped barycentric mass with the definiteness floor; errors when the whole mesh has no area.
fn lumped_mass(mesh: &TriMesh) -> Result<Vec<f64>, SpectralError> {
    let mut mass = mesh.vertex_areas();
    let total: f64 = mass.iter().sum();
    if !(total > 0.0) || !total.is_finite() {
        return Err(SpectralError::InvalidMesh(format!(
            "total area is {total}: every triangle is degenerate"
        )));
    }
    let floor = 1e-12 * total / mass.len() as f64;
    for m in &mut mass {
        *m = m.max(floor);
    }
    Ok(mass)
}

/// Assembles a symmetric stiffness matrix from per-edge weights `(i, j, w)` (summed on repeats).
fn stiffness_from_edge_weights(
    n: usize,
    weights: impl Iterator<Item = (usize, usize, f64)>,
) -> Result<SparseColMat<usize, f64>, SpectralError> {
    let mut trip = Vec::new();
    for (i, j, w) in weights {
        trip.push(Triplet::new(i, j, -w));
        trip.push(Triplet::new(j, i, -w));
        trip.push(Triplet::new(i, i, w));
        trip.push(Triplet::new(j, j, w));
    }
    SparseColMat::try_new_from_triplets(n, n, &trip)
        .map_err(|e| SpectralError::InvalidMesh(format!("assembling L: {e:?}")))
}

/// The cotangent Laplace-Beltrami operator with lumped barycentric mass.
///
/// Errors: no triangles, a non-finite coordinate, an unreferenced vertex, zero total area.
pub fn cotangent(mesh: &TriMesh) -> Result<LaplaceBeltrami, SpectralError> {
    validate(mesh)?;
    let n = mesh.num_vertices();
    let mass = lumped_mass(mesh)?;
    let weights = (0..mesh.num_faces()).flat_map(|f| {
        let t = mesh.triangles[f];
        let p = mesh.corners(f);
        (0..3).map(move |c| {
            // The angle at corner c is opposite the edge (c+1, c+2).
            let (a, b) = ((c + 1) % 3, (c + 2) % 3);
            let w = 0.5 * cot(sub(p[a], p[c]), sub(p[b], p[c]));
            (t[a] as usize, t[b] as usize, w)
        })
    });
    let stiffness = stiffness_from_edge_weights(n, weights)?;
    Ok(LaplaceBeltrami { stiffness, mass })
}

/// The full linear-FEM mass matrix (`A/6` diagonal, `A/12` off-diagonal per triangle).
pub fn fem_mass(mesh: &TriMesh) -> Result<SparseColMat<usize, f64>, SpectralError> {
    validate(mesh)?;
    let areas = mesh.face_areas();
    let mut trip = Vec::with_capacity(9 * mesh.num_faces());
    for (t, a) in mesh.triangles.iter().zip(areas) {
        for i in 0..3 {
            for j in 0..3 {
                let v = if i == j { a / 6.0 } else { a / 12.0 };
                trip.push(Triplet::new(t[i] as usize, t[j] as usize, v));
            }
        }
    }
    SparseColMat::try_new_from_triplets(mesh.num_vertices(), mesh.num_vertices(), &trip)
        .map_err(|e| SpectralError::InvalidMesh(format!("assembling M: {e:?}")))
}

/// The angle at the corner opposite side `a` of a triangle with side lengths `a, b, c`, as its
/// cotangent (law of cosines; clamped like [`cot`]).
fn cot_from_lengths(a: f64, b: f64, c: f64) -> f64 {
    // 16 area^2 by Heron's formula in the numerically stable form.
    let s = (a + b + c) * (-a + b + c) * (a - b + c) * (a + b - c);
    let four_area = s.max(0.0).sqrt();
    let num = b * b + c * c - a * a;
    let scale = b * c;
    if !(scale > 0.0) {
        return 0.0;
    }
    (num / four_area.max(1e-14 * 2.0 * scale)).clamp(-COT_CLAMP, COT_CLAMP)
}

/// The cotangent operator of the intrinsic Delaunay triangulation of `mesh` (same vertices, same
/// lumped mass, intrinsic edge flips until every interior edge is locally Delaunay).
///
/// Works on manifold edges; an edge with more than two incident triangles is never flipped.
/// The flip loop is bounded (at most `50 * edges` flips), so it always terminates.
pub fn intrinsic_delaunay(mesh: &TriMesh) -> Result<LaplaceBeltrami, SpectralError> {
    validate(mesh)?;
    let n = mesh.num_vertices();
    let mass = lumped_mass(mesh)?;
    // Intrinsic triangulation: faces as vertex triples plus an edge-length table.
    let mut faces: Vec<[usize; 3]> = mesh
        .triangles
        .iter()
        .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
        .collect();
    let key = |a: usize, b: usize| (a.min(b), a.max(b));
    let mut len: HashMap<(usize, usize), f64> = HashMap::new();
    let mut edge_faces: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (f, t) in faces.iter().enumerate() {
        for c in 0..3 {
            let (a, b) = (t[c], t[(c + 1) % 3]);
            len.insert(key(a, b), norm(sub(mesh.positions[a], mesh.positions[b])));
            edge_faces.entry(key(a, b)).or_default().push(f);
        }
    }
    let l = |len: &HashMap<(usize, usize), f64>, a: usize, b: usize| len[&key(a, b)];
    // The vertex of face f opposite edge (a, b).
    let opposite = |t: &[usize; 3], a: usize, b: usize| -> Option<usize> {
        t.iter().copied().find(|&v| v != a && v != b)
    };
    let mut stack: Vec<(usize, usize)> = edge_faces.keys().copied().collect();
    stack.sort_unstable();
    let max_flips = 50 * stack.len();
    let mut flips = 0;
    while let Some(e) = stack.pop() {
        if flips >= max_flips {
            break;
        }
        let Some(fs) = edge_faces.get(&e) else {
            continue;
        };
        if fs.len() != 2 {
            continue;
        }
        let (f0, f1) = (fs[0], fs[1]);
        let (a, b) = e;
        let (Some(c), Some(d)) = (opposite(&faces[f0], a, b), opposite(&faces[f1], a, b)) else {
            continue;
        };
        if c == d || edge_faces.contains_key(&key(c, d)) {
            continue;
        }
        let lab = l(&len, a, b);
        if !(lab > 0.0) {
            continue;
        }
        let cot0 = cot_from_lengths(lab, l(&len, a, c), l(&len, b, c));
        let cot1 = cot_from_lengths(lab, l(&len, a, d), l(&len, b, d));
        if cot0 + cot1 >= -1e-12 {
            continue; // locally Delaunay
        }
        // New diagonal length: unfold the two triangles into the plane around edge ab.
        let place = |la: f64, lb: f64| -> [f64; 2] {
            // Point at distance la from a=(0,0) and lb from b=(lab,0), above the axis.
            let x = (la * la - lb * lb + lab * lab) / (2.0 * lab);
            [x, (la * la - x * x).max(0.0).sqrt()]
        };
        let pc = place(l(&len, a, c), l(&len, b, c));
        let pd = place(l(&len, a, d), l(&len, b, d));
        let lcd = ((pc[0] - pd[0]).powi(2) + (pc[1] + pd[1]).powi(2)).sqrt();
        // Orientation-preserving rewrite: f0 = (a, d, c)-ordered like the original around a.
        let orient = |t: &[usize; 3], x: usize, y: usize| -> bool {
            // true if x is followed by y in t
            (0..3).any(|i| t[i] == x && t[(i + 1) % 3] == y)
        };
        let ab_in_f0 = orient(&faces[f0], a, b);
        let (na, nb) = if ab_in_f0 {
            ([a, d, c], [b, c, d])
        } else {
            ([a, c, d], [b, d, c])
        };
        faces[f0] = na;
        faces[f1] = nb;
        edge_faces.remove(&e);
        len.remove(&e);
        len.insert(key(c, d), lcd);
        edge_faces.insert(key(c, d), vec![f0, f1]);
        // Edges ad (was in f1, now in f0) and bc (was in f0, now in f1) change faces.
        for (x, y, from, to) in [(a, d, f1, f0), (b, c, f0, f1)] {
            if let Some(v) = edge_faces.get_mut(&key(x, y)) {
                for f in v.iter_mut() {
                    if *f == from {
                        *f = to;
                    }
                }
            }
        }
        for (x, y) in [(a, c), (b, c), (a, d), (b, d)] {
            stack.push(key(x, y));
        }
        flips += 1;
    }
    let weights = faces.iter().flat_map(|t| {
        let t = *t;
        let ls = [
            l(&len, t[1], t[2]),
            l(&len, t[2], t[0]),
            l(&len, t[0], t[1]),
        ];
        (0..3).map(move |c| {
            let (a, b) = ((c + 1) % 3, (c + 2) % 3);
            (t[a], t[b], 0.5 * cot_from_lengths(ls[c], ls[a], ls[b]))
        })
    });
    let weights: Vec<_> = weights.collect();
    let stiffness = stiffness_from_edge_weights(n, weights.into_iter())?;
    // Mass from the intrinsic triangles (Heron), lumped barycentrically like `cotangent`.
    let mut imass = vec![0.0; n];
    for t in &faces {
        let (x, y, z) = (
            l(&len, t[1], t[2]),
            l(&len, t[2], t[0]),
            l(&len, t[0], t[1]),
        );
        let s = (x + y + z) * (-x + y + z) * (x - y + z) * (x + y - z);
        let area = 0.25 * s.max(0.0).sqrt();
        for &v in t {
            imass[v] += area / 3.0;
        }
    }
    let floor = 1e-12 * mass.iter().sum::<f64>() / n as f64;
    for m in &mut imass {
        *m = m.max(floor);
    }
    Ok(LaplaceBeltrami {
        stiffness,
        mass: imass,
    })
}
