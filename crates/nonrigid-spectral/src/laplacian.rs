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
//!
//! The clamping above keeps the weights finite but not the operator semi-definite: a clamped
//! triangle's element matrix is indefinite (see [`cotangent_hazard`]), and five zero-area faces
//! on a sphere gave an eigenvalue near `-4e6` and a failed Cholesky of `L - sigma M`.
//! [`robust_operator`] therefore checks each face and, only when one is unsafe, builds
//! [`robust_intrinsic_delaunay`]: the intrinsic mollification of Sharp and Crane (2020, "A
//! Laplacian for Nonmanifold Triangle Meshes", section 4.5: every edge length grows by one
//! `epsilon` so that each face satisfies the triangle inequality by `delta = 1e-5` mean edge
//! lengths) followed by the intrinsic Delaunay flips and exact, unclamped cotangents. Clean meshes
//! keep [`cotangent`] bit for bit, so earlier results and cache entries stay valid; the choice is
//! returned as an [`OperatorKind`]. [`OperatorChoice`] is the caller's policy: `Auto` is that
//! automatic choice, `IntrinsicDelaunay` builds [`robust_intrinsic_delaunay`] for every mesh
//! ([`operator_for`]).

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

    /// Writes the pencil into the folder `dir` (created if absent) as the raw little-endian
    /// files that `benches/scipy_eigsh.py` reads: `L` as COO triplets (`rows.i64`, `cols.i64`,
    /// `vals.f64`, every stored entry) and the lumped mass (`mass.f64`).
    pub fn write_raw_pencil(&self, dir: &std::path::Path) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let l = self.stiffness.as_ref();
        let (cp, ri) = (l.symbolic().col_ptr(), l.symbolic().row_idx());
        let (mut rows, mut cols) = (Vec::new(), Vec::new());
        for j in 0..self.n() {
            for &r in &ri[cp[j]..cp[j + 1]] {
                rows.extend_from_slice(&(r as i64).to_le_bytes());
                cols.extend_from_slice(&(j as i64).to_le_bytes());
            }
        }
        let f64s = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        std::fs::write(dir.join("rows.i64"), rows)?;
        std::fs::write(dir.join("cols.i64"), cols)?;
        std::fs::write(dir.join("vals.f64"), f64s(l.val()))?;
        std::fs::write(dir.join("mass.f64"), f64s(&self.mass))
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
    let mass = lumped_mass(mesh)?;
    let tri = IntrinsicTriangulation::flipped(mesh, 0.0, cot_from_lengths);
    Ok(tri
        .operator(mesh.num_vertices(), &mass, cot_from_lengths)?
        .0)
}

/// An intrinsic triangulation: faces as vertex triples over the mesh's vertices and one length
/// per edge (the extrinsic lengths, possibly mollified, then changed by flips).
struct IntrinsicTriangulation {
    faces: Vec<[usize; 3]>,
    len: HashMap<(usize, usize), f64>,
}

/// The sorted key of edge `ab`.
fn edge_key(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl IntrinsicTriangulation {
    /// The mesh's triangulation with every edge length increased by `epsilon`, flipped to
    /// intrinsic Delaunay, the flip test using `cot_of` (the cotangent opposite the first side).
    fn flipped(mesh: &TriMesh, epsilon: f64, cot_of: fn(f64, f64, f64) -> f64) -> Self {
        let mut faces: Vec<[usize; 3]> = mesh
            .triangles
            .iter()
            .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
            .collect();
        let key = edge_key;
        let mut len: HashMap<(usize, usize), f64> = HashMap::new();
        let mut edge_faces: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        for (f, t) in faces.iter().enumerate() {
            for c in 0..3 {
                let (a, b) = (t[c], t[(c + 1) % 3]);
                len.insert(
                    key(a, b),
                    norm(sub(mesh.positions[a], mesh.positions[b])) + epsilon,
                );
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
            let (Some(c), Some(d)) = (opposite(&faces[f0], a, b), opposite(&faces[f1], a, b))
            else {
                continue;
            };
            if c == d || edge_faces.contains_key(&key(c, d)) {
                continue;
            }
            let lab = l(&len, a, b);
            if !(lab > 0.0) {
                continue;
            }
            let cot0 = cot_of(lab, l(&len, a, c), l(&len, b, c));
            let cot1 = cot_of(lab, l(&len, a, d), l(&len, b, d));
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
        IntrinsicTriangulation { faces, len }
    }

    /// Length of edge `ab`.
    fn l(&self, a: usize, b: usize) -> f64 {
        self.len[&edge_key(a, b)]
    }

    /// The side lengths of face `t`, each opposite its corner.
    fn sides(&self, t: &[usize; 3]) -> [f64; 3] {
        [self.l(t[1], t[2]), self.l(t[2], t[0]), self.l(t[0], t[1])]
    }

    /// The cotangent stiffness (cotangents by `cot_of`) and the lumped mass of the intrinsic
    /// triangles (Heron), floored like [`lumped_mass`] at `1e-12` times the mean of `mesh_mass`;
    /// also the per-face intrinsic areas.
    fn operator(
        &self,
        n: usize,
        mesh_mass: &[f64],
        cot_of: fn(f64, f64, f64) -> f64,
    ) -> Result<(LaplaceBeltrami, Vec<f64>), SpectralError> {
        let weights = self.faces.iter().flat_map(|t| {
            let ls = self.sides(t);
            let t = *t;
            (0..3).map(move |c| {
                let (a, b) = ((c + 1) % 3, (c + 2) % 3);
                (t[a], t[b], 0.5 * cot_of(ls[c], ls[a], ls[b]))
            })
        });
        let weights: Vec<_> = weights.collect();
        let stiffness = stiffness_from_edge_weights(n, weights.into_iter())?;
        // Mass from the intrinsic triangles (Heron), lumped barycentrically like `cotangent`.
        let mut imass = vec![0.0; n];
        let mut areas = Vec::with_capacity(self.faces.len());
        for t in &self.faces {
            let [x, y, z] = self.sides(t);
            let s = (x + y + z) * (-x + y + z) * (x - y + z) * (x + y - z);
            let area = 0.25 * s.max(0.0).sqrt();
            for &v in t {
                imass[v] += area / 3.0;
            }
            areas.push(area);
        }
        let floor = 1e-12 * mesh_mass.iter().sum::<f64>() / n as f64;
        for m in &mut imass {
            *m = m.max(floor);
        }
        Ok((
            LaplaceBeltrami {
                stiffness,
                mass: imass,
            },
            areas,
        ))
    }
}

/// Which discrete Laplace-Beltrami operator [`robust_operator`] built for a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum OperatorKind {
    /// The cotangent operator of [`cotangent`], exactly (the mesh passed [`cotangent_hazard`]).
    Cotangent,
    /// Intrinsic mollification plus the intrinsic Delaunay operator of
    /// [`robust_intrinsic_delaunay`] (Sharp and Crane 2020).
    RobustIntrinsicDelaunay,
}

impl OperatorKind {
    /// A short stable name for notes, reports and cache keys.
    pub fn name(self) -> &'static str {
        match self {
            OperatorKind::Cotangent => "cotangent",
            OperatorKind::RobustIntrinsicDelaunay => "robust-intrinsic-delaunay",
        }
    }
}

impl std::fmt::Display for OperatorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which operator a spectral computation asks for: the policy of [`operator_for`], of
/// [`crate::eigen::robust_eigenpairs`] (through [`crate::EigenOptions::operator`]) and of the
/// heat method ([`crate::heat_geodesic::HeatGeodesics::with_operator`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorChoice {
    /// [`cotangent`] exactly, unless [`cotangent_hazard`] finds an unsafe face or a Cholesky
    /// factorisation fails; then [`robust_intrinsic_delaunay`] (the behaviour before this choice
    /// existed, with the same cache keys).
    #[default]
    Auto,
    /// [`robust_intrinsic_delaunay`] with [`MOLLIFY_FACTOR`] on every mesh, clean or not.
    IntrinsicDelaunay,
}

impl OperatorChoice {
    /// Every choice, in the order the command line lists them.
    pub const ALL: [OperatorChoice; 2] = [OperatorChoice::Auto, OperatorChoice::IntrinsicDelaunay];

    /// The stable name used on the command line, in notes and in cache keys.
    pub fn name(self) -> &'static str {
        match self {
            OperatorChoice::Auto => "auto",
            OperatorChoice::IntrinsicDelaunay => "intrinsic-delaunay",
        }
    }

    /// Whether this is [`OperatorChoice::Auto`] (for `skip_serializing_if`).
    pub fn is_auto(&self) -> bool {
        *self == OperatorChoice::Auto
    }
}

impl std::fmt::Display for OperatorChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for OperatorChoice {
    type Err = SpectralError;

    /// Parses [`OperatorChoice::name`]; anything else is an error listing the choices.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        OperatorChoice::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                SpectralError::InvalidParameter(format!(
                    "unknown operator {s:?}: expected one of {}",
                    OperatorChoice::ALL.map(OperatorChoice::name).join(", ")
                ))
            })
    }
}

/// Default mollification margin of [`robust_intrinsic_delaunay`], in mean edge lengths (Sharp
/// and Crane's `delta = 1e-5 h`).
pub const MOLLIFY_FACTOR: f64 = 1e-5;

/// Why [`cotangent`] would not be positive semi-definite on `mesh`, or `None` when it is safe.
///
/// Each triangle's element stiffness (edge weights `w_i = cot(theta_i) / 2`) is positive
/// semi-definite exactly when `w_0 + w_1 + w_2 >= 0` and `w_0 w_1 + w_1 w_2 + w_2 w_0 >= 0`
/// (its two non-zero eigenvalues have that sum and a positive multiple of that product), and for
/// the exact angles of a real triangle the cotangent identity makes the product sum exactly 1/4.
/// [`cotangent`] keeps this only while no cotangent is clamped: a zero-area face (its
/// cross-product floored), an edge of zero length, or an angle within about `1e-5` rad of 0 or pi
/// gives clamped weights such as `(1e5, 1e5, -1e5)`, whose element matrix is indefinite, and
/// `L` loses definiteness (a sphere with five collapsed faces had an eigenvalue near `-4e6`).
/// A face is therefore reported when one of its cotangents is clamped or floored, or when its
/// computed product sum falls below `1/8` (half the exact value, i.e. rounding has eaten it).
/// Negative weight sums on an edge (a non-Delaunay edge between obtuse angles) are *not* a
/// hazard: they are common on clean meshes and do not break semi-definiteness.
///
/// Errors as [`cotangent`] (no triangles, non-finite coordinates, unreferenced vertex).
pub fn cotangent_hazard(mesh: &TriMesh) -> Result<Option<String>, SpectralError> {
    validate(mesh)?;
    for f in 0..mesh.num_faces() {
        let p = mesh.corners(f);
        let mut c = [0.0f64; 3];
        for (corner, cc) in c.iter_mut().enumerate() {
            let (a, b) = ((corner + 1) % 3, (corner + 2) % 3);
            let (u, v) = (sub(p[a], p[corner]), sub(p[b], p[corner]));
            let scale = norm(u) * norm(v);
            if !(scale > 0.0) {
                return Ok(Some(format!("face {f} has an edge of zero length")));
            }
            let area2 = norm(cross(u, v));
            if !(area2 > 1e-14 * scale) {
                return Ok(Some(format!("face {f} has (near-)zero area")));
            }
            let raw = dot(u, v) / area2;
            if !(raw.abs() < COT_CLAMP) {
                return Ok(Some(format!(
                    "face {f} has an angle within 1e-5 rad of 0 or pi (cotangent {raw:.3e})"
                )));
            }
            *cc = raw;
        }
        let product_sum = c[0] * c[1] + c[1] * c[2] + c[2] * c[0];
        if !(product_sum > 0.5) {
            return Ok(Some(format!(
                "face {f}: cotangent identity lost to rounding (cot products sum to {product_sum:.3e}, not 1)"
            )));
        }
    }
    Ok(None)
}

/// The cotangent of the angle opposite side `a` of a triangle with sides `a, b, c`, unclamped
/// (law of cosines over four times Heron's area); falls back to [`cot_from_lengths`] only when
/// rounding makes the area vanish, which mollified triangles never do.
fn cot_exact_from_lengths(a: f64, b: f64, c: f64) -> f64 {
    let s = (a + b + c) * (-a + b + c) * (a - b + c) * (a + b - c);
    if !(s > 0.0) || !s.is_finite() {
        return cot_from_lengths(a, b, c);
    }
    (b * b + c * c - a * a) / s.sqrt()
}

/// The mollification constant of Sharp and Crane (2020, section 4.5): the smallest `epsilon >= 0`
/// such that, with every edge length increased by `epsilon`, each face satisfies the three
/// triangle inequalities by at least `delta`: `epsilon = max(0, max over faces and corners of
/// delta - l_ij - l_jk + l_ki)`.
fn mollification_epsilon(mesh: &TriMesh, delta: f64) -> f64 {
    let mut eps = 0.0f64;
    for f in 0..mesh.num_faces() {
        let p = mesh.corners(f);
        let l = [
            norm(sub(p[1], p[2])),
            norm(sub(p[2], p[0])),
            norm(sub(p[0], p[1])),
        ];
        for i in 0..3 {
            let (a, b) = (l[(i + 1) % 3], l[(i + 2) % 3]);
            eps = eps.max(delta - a - b + l[i]);
        }
    }
    eps
}

/// Mean length of the mesh's distinct edges.
fn mean_edge_length(mesh: &TriMesh) -> f64 {
    let mut seen = std::collections::HashSet::new();
    let (mut sum, mut count) = (0.0, 0usize);
    for t in &mesh.triangles {
        for c in 0..3 {
            let (a, b) = (t[c] as usize, t[(c + 1) % 3] as usize);
            if seen.insert(edge_key(a, b)) {
                sum += norm(sub(mesh.positions[a], mesh.positions[b]));
                count += 1;
            }
        }
    }
    sum / count.max(1) as f64
}

/// The intrinsic triangulation behind [`robust_intrinsic_delaunay`], with its per-face side
/// lengths (each opposite its corner) and areas: for operators on the same triangles, such as
/// the heat method's gradients.
pub(crate) struct RobustTriangulation {
    /// The operator.
    pub lb: LaplaceBeltrami,
    /// The intrinsic faces (vertex triples).
    pub faces: Vec<[usize; 3]>,
    /// Side lengths of each face, `sides[f][c]` opposite corner `c`.
    pub sides: Vec<[f64; 3]>,
    /// Area of each face.
    pub areas: Vec<f64>,
}

/// [`robust_intrinsic_delaunay`] with its triangulation.
pub(crate) fn robust_triangulation(
    mesh: &TriMesh,
    delta_factor: f64,
) -> Result<RobustTriangulation, SpectralError> {
    validate(mesh)?;
    if !(delta_factor > 0.0 && delta_factor.is_finite()) {
        return Err(SpectralError::InvalidParameter(format!(
            "mollification factor {delta_factor} must be positive and finite"
        )));
    }
    let mass = lumped_mass(mesh)?;
    let h = mean_edge_length(mesh);
    if !(h > 0.0) || !h.is_finite() {
        return Err(SpectralError::InvalidMesh(format!(
            "mean edge length is {h}"
        )));
    }
    let epsilon = mollification_epsilon(mesh, delta_factor * h);
    let tri = IntrinsicTriangulation::flipped(mesh, epsilon, cot_exact_from_lengths);
    let (lb, areas) = tri.operator(mesh.num_vertices(), &mass, cot_exact_from_lengths)?;
    let sides = tri.faces.iter().map(|t| tri.sides(t)).collect();
    Ok(RobustTriangulation {
        lb,
        faces: tri.faces,
        sides,
        areas,
    })
}

/// A Laplace-Beltrami operator that is positive semi-definite for any triangle soup with some
/// area: intrinsic mollification then the intrinsic Delaunay cotangent operator (Sharp and Crane
/// 2020, "A Laplacian for Nonmanifold Triangle Meshes", sections 4.2 and 4.5).
///
/// Every edge length grows by the smallest `epsilon` that gives every face a triangle-inequality
/// margin of `delta = delta_factor * h`
/// (`h` the mean edge length; [`MOLLIFY_FACTOR`] is their default), so every face is a proper
/// triangle with a margin: zero-area faces, needles, collapsed edges and duplicated vertices all
/// get finite, exact (unclamped) cotangents, and each element matrix is positive semi-definite.
/// Edge flips to the intrinsic Delaunay triangulation then make the cotangent weights of every
/// manifold edge non-negative. The mass is lumped from the intrinsic triangles' areas. Unlike
/// Sharp and Crane, non-manifold edges are kept as they are rather than split by a tufted cover:
/// the mollified operator is still a sum of semi-definite elements there, only some of its
/// weights may stay negative.
///
/// Errors as [`cotangent`], or when `delta_factor` is not positive.
pub fn robust_intrinsic_delaunay(
    mesh: &TriMesh,
    delta_factor: f64,
) -> Result<LaplaceBeltrami, SpectralError> {
    Ok(robust_triangulation(mesh, delta_factor)?.lb)
}

/// The operator to use for `mesh`: exactly [`cotangent`] when [`cotangent_hazard`] finds nothing,
/// else [`robust_intrinsic_delaunay`] with [`MOLLIFY_FACTOR`]; with the kind chosen and, for the
/// robust one, the reason. (A Cholesky failure on a mesh that passed the test is handled by the
/// callers that factor: [`crate::eigen::robust_eigenpairs`] and the heat method retry robustly.)
pub fn robust_operator(
    mesh: &TriMesh,
) -> Result<(LaplaceBeltrami, OperatorKind, Option<String>), SpectralError> {
    operator_for(mesh, OperatorChoice::Auto)
}

/// The operator `choice` asks for on `mesh`: [`robust_operator`]'s choice for
/// [`OperatorChoice::Auto`], [`robust_intrinsic_delaunay`] with [`MOLLIFY_FACTOR`] (and no
/// reason: it was asked for) for [`OperatorChoice::IntrinsicDelaunay`].
pub fn operator_for(
    mesh: &TriMesh,
    choice: OperatorChoice,
) -> Result<(LaplaceBeltrami, OperatorKind, Option<String>), SpectralError> {
    if choice == OperatorChoice::IntrinsicDelaunay {
        return Ok((
            robust_intrinsic_delaunay(mesh, MOLLIFY_FACTOR)?,
            OperatorKind::RobustIntrinsicDelaunay,
            None,
        ));
    }
    match cotangent_hazard(mesh)? {
        None => Ok((cotangent(mesh)?, OperatorKind::Cotangent, None)),
        Some(reason) => Ok((
            robust_intrinsic_delaunay(mesh, MOLLIFY_FACTOR)?,
            OperatorKind::RobustIntrinsicDelaunay,
            Some(reason),
        )),
    }
}
