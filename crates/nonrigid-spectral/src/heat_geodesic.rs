//! Geodesic distances by the heat method (K. Crane, C. Weischedel and M. Wardetzky, "Geodesics in
//! heat: a new approach to computing distance based on heat flow", ACM TOG 32(5), 2013), batched
//! over sources so that each factorisation serves many right-hand sides at once.
//!
//! The equations are those of the paper's section 3 (Algorithm 1 and its triangle-mesh
//! discretisation); per mesh, once:
//! - `L` the cotangent stiffness and `M` the lumped barycentric mass of [`crate::laplacian`]
//!   (our `L` is the paper's `-L_C`, positive semi-definite);
//! - `t = h^2` with `h` the mean edge length (the paper's `t = m h^2` with `m = 1`);
//! - sparse Cholesky factors of `M + t L` (the backward-Euler heat step `(A - t L_C) u = u_0`
//!   with `A = M`) and of `L + eps M`, where `eps = 1e-10 tr(L) / tr(M)` regularises the constant
//!   mode of every connected component at once. The divergence below sums to zero on each
//!   component, so the regularisation only moves each component's solution by a constant, which
//!   the final shift removes; on the lowest non-constant mode it changes the solution by a
//!   relative `eps / lambda_1` (estimated `1e-6` on a 10K-vertex mesh).
//!
//! On a mesh where the cotangent operator is unsafe (zero-area faces, needles; see
//! [`crate::laplacian::cotangent_hazard`]) or a factorisation fails, the same steps run on the
//! mollified intrinsic Delaunay triangulation of [`crate::laplacian::robust_intrinsic_delaunay`],
//! with gradients and divergence on its intrinsic triangles, each laid out in the plane from its
//! three side lengths (Sharp and Crane 2020, section 5, do the same);
//! [`HeatGeodesics::with_operator`] with [`crate::laplacian::OperatorChoice::IntrinsicDelaunay`]
//! runs them there on every mesh.
//!
//! Per block of sources (one dense right-hand side, vertex-major, solved in place by faer's
//! multi-column triangular solves; blocks in parallel over rayon):
//! 1. `(M + t L) u = delta_s` (Algorithm 1, step I, `u_0` the Kronecker delta);
//! 2. per face `X = -grad u / |grad u|` with `grad u = sum_i u_i (N x e_i) / (2 A_f)`
//!    (step II), `X = 0` where the gradient vanishes;
//! 3. the integrated divergence `b_i = sum_f A_f grad(phi_i) . X_f`, the weak form of the
//!    paper's cotangent divergence formula (the same numbers, with our sign of `L`);
//! 4. `(L + eps M) phi = b` (step III, the paper's `L_C phi = b`), then `phi - phi(s)` on the
//!    source's component, clamped at 0, and `f64::INFINITY` on the other components.
//!
//! Accuracy: the heat method's error is `O(h)` at `t = h^2` (the paper's convergence
//! discussion; larger within a few rings of the source, where the smoothed distance is rounded,
//! and near a boundary, where the Neumann condition bends the isolines). It is not exactly
//! symmetric: `d(i, j)` and `d(j, i)` come from different solves;
//! [`HeatGeodesics::symmetric_matrix`] averages the two.
//!
//! Sources go in blocks of 16 (the `n x 16` right-hand side stays in cache; larger blocks were
//! slower). Cost and accuracy against fast marching and great-circle distances (example
//! `bench_heat`) are in `docs/benchmarks.md`.

use crate::laplacian::{self, OperatorKind};
use crate::SpectralError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky};
use faer::sparse::{SparseColMat, SparseColMatRef};
use faer::{Conj, MatMut, Par};
use nonrigid_mesh::trimesh::{cross, norm, sub};
use nonrigid_mesh::TriMesh;
use rayon::prelude::*;

/// Default number of sources solved together in one dense right-hand side.
pub const DEFAULT_BLOCK: usize = 16;

/// A sparse Cholesky factor (faer, supernodal or simplicial as faer chooses, ordered as the
/// eigensolver's factor: minimum degree or nested dissection, whichever leaves fewer entries).
struct Factor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

impl Factor {
    /// Factors `k`; the error is faer's, prefixed with `what`.
    fn new(k: SparseColMatRef<'_, usize, f64>, what: &str) -> Result<Self, String> {
        // faer picks simplicial for these meshes; forcing supernodal measured no faster.
        // Sequential: SNU calls this from a per-mesh parallel loop already.
        let (symbolic, values) = crate::eigen::llt_factor(k, Par::Seq, Default::default())
            .map_err(|e| format!("sparse Cholesky of {what}: {e}"))?;
        Ok(Factor { symbolic, values })
    }

    /// Solves `K x = rhs` in place, sequentially (the caller parallelises over blocks).
    fn solve(&self, rhs: MatMut<'_, f64>) {
        let llt = LltRef::new(&self.symbolic, &self.values);
        let mut buf = MemBuffer::new(
            self.symbolic
                .solve_in_place_scratch::<f64>(rhs.ncols(), Par::Seq),
        );
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut buf));
    }
}

/// `stiffness * a + diag(mass) * b`, same pattern as the stiffness (its diagonal is stored).
fn combine(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    a: f64,
    b: f64,
) -> SparseColMat<usize, f64> {
    let mut k = stiffness.clone();
    let cp = k.symbolic().col_ptr().to_vec();
    let ri = k.symbolic().row_idx().to_vec();
    let vals = k.val_mut();
    for j in 0..mass.len() {
        for p in cp[j]..cp[j + 1] {
            vals[p] *= a;
            if ri[p] == j {
                vals[p] += b * mass[j];
            }
        }
    }
    k
}

/// The heat method on one mesh: both factorisations and the per-face gradient operators,
/// ready to answer any number of source/target queries.
pub struct HeatGeodesics {
    n: usize,
    t: f64,
    heat: Factor,
    poisson: Factor,
    faces: Vec<[u32; 3]>,
    /// Per face, `grad phi_i = (N x e_i) / (2 A)` for its three corners.
    grad: Vec<[[f64; 3]; 3]>,
    /// Per face, `A grad phi_i`: the divergence weights.
    div: Vec<[[f64; 3]; 3]>,
    /// Connected component of each vertex.
    component: Vec<u32>,
    block: usize,
    /// The operator used and why (see [`HeatGeodesics::operator_kind`]).
    operator: OperatorKind,
    reason: Option<String>,
}

/// An operator with the faces its gradients live on.
struct Parts {
    lb: laplacian::LaplaceBeltrami,
    faces: Vec<[u32; 3]>,
    grad: Vec<[[f64; 3]; 3]>,
    div: Vec<[[f64; 3]; 3]>,
}

impl std::fmt::Debug for HeatGeodesics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HeatGeodesics")
            .field("n", &self.n)
            .field("t", &self.t)
            .field("block", &self.block)
            .field("operator", &self.operator)
            .finish_non_exhaustive()
    }
}

impl HeatGeodesics {
    /// Builds the operators and factors `M + t L` and `L + eps M` for `mesh`, on the operator
    /// [`laplacian::robust_operator`] would choose: the cotangent one with the extrinsic
    /// gradients when [`laplacian::cotangent_hazard`] finds nothing and both factorisations
    /// succeed, else the mollified intrinsic Delaunay triangulation of
    /// [`laplacian::robust_intrinsic_delaunay`] with gradients and divergence on its intrinsic
    /// triangles (each laid out in the plane from its side lengths), as Sharp and Crane (2020,
    /// section 5) use it for the heat method. [`HeatGeodesics::operator_kind`] says which.
    ///
    /// Errors as [`laplacian::cotangent`] (no triangles, non-finite coordinates, an unreferenced
    /// vertex, zero area) or when a factorisation of the robust operator fails.
    pub fn new(mesh: &TriMesh) -> Result<Self, SpectralError> {
        Self::with_operator(mesh, laplacian::OperatorChoice::Auto)
    }

    /// [`HeatGeodesics::new`] for [`laplacian::OperatorChoice::Auto`]; for
    /// [`laplacian::OperatorChoice::IntrinsicDelaunay`], the mollified intrinsic Delaunay
    /// triangulation and its intrinsic gradients on every mesh (with no
    /// [`HeatGeodesics::operator_reason`]: it was asked for).
    pub fn with_operator(
        mesh: &TriMesh,
        choice: laplacian::OperatorChoice,
    ) -> Result<Self, SpectralError> {
        if choice == laplacian::OperatorChoice::IntrinsicDelaunay {
            return Self::robust(mesh, None);
        }
        let reason = match laplacian::cotangent_hazard(mesh)? {
            None => match Self::cotangent_based(mesh)? {
                Ok(hg) => return Ok(hg),
                Err(failed) => failed,
            },
            Some(reason) => reason,
        };
        Self::robust(mesh, Some(reason))
    }

    /// Which operator [`HeatGeodesics::new`] used.
    pub fn operator_kind(&self) -> OperatorKind {
        self.operator
    }

    /// Why the robust operator was used (`None` for the cotangent one, and when
    /// [`laplacian::OperatorChoice::IntrinsicDelaunay`] asked for it).
    pub fn operator_reason(&self) -> Option<&str> {
        self.reason.as_deref()
    }

    /// The cotangent operator with extrinsic gradients; `Ok(Err(message))` when a factorisation
    /// fails (the caller then goes robust).
    fn cotangent_based(mesh: &TriMesh) -> Result<Result<Self, String>, SpectralError> {
        let lb = laplacian::cotangent(mesh)?;
        let mut grad = Vec::with_capacity(mesh.num_faces());
        let mut div = Vec::with_capacity(mesh.num_faces());
        for f in 0..mesh.num_faces() {
            let p = mesh.corners(f);
            let c = cross(sub(p[1], p[0]), sub(p[2], p[0]));
            let twice_area = norm(c);
            let mut g = [[0.0; 3]; 3];
            let mut w = [[0.0; 3]; 3];
            for i in 0..3 {
                let e = sub(p[(i + 2) % 3], p[(i + 1) % 3]);
                // A degenerate face has no gradient; it contributes nothing.
                if twice_area > 0.0 && twice_area.is_finite() {
                    let nrm = c.map(|x| x / twice_area);
                    let r = cross(nrm, e);
                    g[i] = r.map(|x| x / twice_area);
                    w[i] = r.map(|x| 0.5 * x);
                }
            }
            grad.push(g);
            div.push(w);
        }
        let parts = Parts {
            lb,
            faces: mesh.triangles.clone(),
            grad,
            div,
        };
        Self::assemble(mesh, parts, OperatorKind::Cotangent, None)
    }

    /// The mollified intrinsic Delaunay operator with intrinsic gradients.
    fn robust(mesh: &TriMesh, reason: Option<String>) -> Result<Self, SpectralError> {
        let tri = laplacian::robust_triangulation(mesh, laplacian::MOLLIFY_FACTOR)?;
        let mut grad = Vec::with_capacity(tri.faces.len());
        let mut div = Vec::with_capacity(tri.faces.len());
        for (sides, &area) in tri.sides.iter().zip(&tri.areas) {
            // Corners 0, 1, 2 at (0, 0), (l2, 0) and above the axis, counter-clockwise.
            let [l0, l1, l2] = *sides;
            let mut g = [[0.0; 3]; 3];
            let mut w = [[0.0; 3]; 3];
            if area > 0.0 && area.is_finite() && l2 > 0.0 {
                let x = (l1 * l1 - l0 * l0 + l2 * l2) / (2.0 * l2);
                let q = [[0.0, 0.0], [l2, 0.0], [x, 2.0 * area / l2]];
                for i in 0..3 {
                    let (a, b) = (q[(i + 1) % 3], q[(i + 2) % 3]);
                    let e = [b[0] - a[0], b[1] - a[1]];
                    // N x e with N the +z normal of the layout.
                    let r = [-e[1], e[0], 0.0];
                    g[i] = r.map(|x| x / (2.0 * area));
                    w[i] = r.map(|x| 0.5 * x);
                }
            }
            grad.push(g);
            div.push(w);
        }
        let parts = Parts {
            lb: tri.lb,
            faces: tri.faces.iter().map(|t| t.map(|v| v as u32)).collect(),
            grad,
            div,
        };
        Self::assemble(mesh, parts, OperatorKind::RobustIntrinsicDelaunay, reason)?
            .map_err(SpectralError::InvalidMesh)
    }

    /// Time step, both factorisations and components; `Ok(Err(message))` when a factorisation
    /// fails.
    fn assemble(
        mesh: &TriMesh,
        parts: Parts,
        operator: OperatorKind,
        reason: Option<String>,
    ) -> Result<Result<Self, String>, SpectralError> {
        let Parts {
            lb,
            faces,
            grad,
            div,
        } = parts;
        let n = lb.n();
        // Each face's three sides: on a closed mesh every edge twice, so exactly the mean.
        let (mut sum_len, mut edges) = (0.0, 0usize);
        for f in 0..mesh.num_faces() {
            let p = mesh.corners(f);
            for i in 0..3 {
                sum_len += norm(sub(p[(i + 2) % 3], p[(i + 1) % 3]));
                edges += 1;
            }
        }
        let h = sum_len / edges as f64;
        if !(h > 0.0) || !h.is_finite() {
            return Err(SpectralError::InvalidMesh(format!(
                "mean edge length is {h}"
            )));
        }
        let t = h * h;
        let heat = match Factor::new(combine(&lb.stiffness, &lb.mass, t, 1.0).as_ref(), "M + tL") {
            Ok(f) => f,
            Err(e) => return Ok(Err(e)),
        };
        let trace_l: f64 = {
            let s = lb.stiffness.symbolic();
            let (cp, ri) = (s.col_ptr(), s.row_idx());
            let v = lb.stiffness.val();
            (0..n)
                .flat_map(|j| (cp[j]..cp[j + 1]).filter(move |&p| ri[p] == j))
                .map(|p| v[p])
                .sum()
        };
        let eps = 1e-10 * trace_l / lb.total_area();
        let poisson = match Factor::new(
            combine(&lb.stiffness, &lb.mass, 1.0, eps).as_ref(),
            "L + eps M",
        ) {
            Ok(f) => f,
            Err(e) => return Ok(Err(e)),
        };
        let comps = nonrigid_mesh::topology::Topology::new(mesh).components();
        let mut component = vec![0u32; n];
        for (t, &c) in mesh.triangles.iter().zip(&comps.face_labels) {
            for &v in t {
                component[v as usize] = c;
            }
        }
        Ok(Ok(HeatGeodesics {
            n,
            t,
            heat,
            poisson,
            faces,
            grad,
            div,
            component,
            block: DEFAULT_BLOCK,
            operator,
            reason,
        }))
    }

    /// Sets how many sources share one dense right-hand side (at least 1).
    pub fn with_block(mut self, block: usize) -> Self {
        self.block = block.max(1);
        self
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.n
    }

    /// The time step `t = h^2`.
    pub fn time_step(&self) -> f64 {
        self.t
    }

    /// Distances from each of `sources` to each of `targets`, `sources.len() x targets.len()`
    /// row-major; `f64::INFINITY` across components, 0 at the source itself.
    ///
    /// Errors when an index is out of range.
    pub fn distances(
        &self,
        sources: &[usize],
        targets: &[usize],
    ) -> Result<Vec<f64>, SpectralError> {
        if let Some(&v) = sources.iter().chain(targets).find(|&&v| v >= self.n) {
            return Err(SpectralError::InvalidParameter(format!(
                "vertex {v} out of range (the mesh has {} vertices)",
                self.n
            )));
        }
        let nt = targets.len();
        let blocks: Vec<&[usize]> = sources.chunks(self.block).collect();
        let rows: Vec<Vec<f64>> = blocks
            .par_iter()
            .map(|block| self.solve_block(block, targets))
            .collect();
        let mut out = Vec::with_capacity(sources.len() * nt);
        for r in rows {
            out.extend_from_slice(&r);
        }
        Ok(out)
    }

    /// The symmetric distance matrix between `points`, row-major, `(D + D^T) / 2` of
    /// [`distances`](Self::distances)`(points, points)`.
    pub fn symmetric_matrix(&self, points: &[usize]) -> Result<Vec<f64>, SpectralError> {
        let m = points.len();
        let mut d = self.distances(points, points)?;
        for i in 0..m {
            for j in i + 1..m {
                let v = 0.5 * (d[i * m + j] + d[j * m + i]);
                d[i * m + j] = v;
                d[j * m + i] = v;
            }
        }
        Ok(d)
    }

    /// One block of sources: heat, normalised gradient, divergence, Poisson, shift.
    fn solve_block(&self, sources: &[usize], targets: &[usize]) -> Vec<f64> {
        let (n, b) = (self.n, sources.len());
        // Row-major (vertex-major, the block's sources contiguous): faer's triangular solves
        // take any strides, and the per-face work then runs over the sources in the innermost
        // loop, which vectorises, with no transposes.
        let mut u = vec![0.0f64; n * b];
        for (k, &s) in sources.iter().enumerate() {
            u[s * b + k] = 1.0;
        }
        self.heat
            .solve(MatMut::from_row_major_slice_mut(&mut u, n, b));
        let mut r = vec![0.0f64; n * b];
        let (mut xs, mut ys, mut zs) = (vec![0.0f64; b], vec![0.0f64; b], vec![0.0f64; b]);
        for ((tri, g), w) in self.faces.iter().zip(&self.grad).zip(&self.div) {
            let (a, bb, c) = (tri[0] as usize, tri[1] as usize, tri[2] as usize);
            let (ua, ub, uc) = (
                &u[a * b..(a + 1) * b],
                &u[bb * b..(bb + 1) * b],
                &u[c * b..(c + 1) * b],
            );
            let it = ua.iter().zip(ub).zip(uc);
            for ((((&pa, &pb), &pc), x), (y, z)) in it.zip(&mut xs).zip(ys.iter_mut().zip(&mut zs))
            {
                let gx = pa * g[0][0] + pb * g[1][0] + pc * g[2][0];
                let gy = pa * g[0][1] + pb * g[1][1] + pc * g[2][1];
                let gz = pa * g[0][2] + pb * g[1][2] + pc * g[2][2];
                let len2 = gx * gx + gy * gy + gz * gz;
                // X = -grad u / |grad u|; 0 where the gradient vanishes (or is not finite).
                let s = if len2 > 0.0 && len2 < f64::INFINITY {
                    -1.0 / len2.sqrt()
                } else {
                    0.0
                };
                *x = gx * s;
                *y = gy * s;
                *z = gz * s;
            }
            // b_i += A grad(phi_i) . X, for the three corners.
            for (corner, &v) in [a, bb, c].iter().enumerate() {
                let wc = w[corner];
                let rv = &mut r[v * b..(v + 1) * b];
                for (o, ((&x, &y), &z)) in rv.iter_mut().zip(xs.iter().zip(&ys).zip(&zs)) {
                    *o += wc[0] * x + wc[1] * y + wc[2] * z;
                }
            }
        }
        drop(u);
        self.poisson
            .solve(MatMut::from_row_major_slice_mut(&mut r, n, b));
        let nt = targets.len();
        let mut out = vec![0.0; b * nt];
        for (k, &s) in sources.iter().enumerate() {
            let (base, comp) = (r[s * b + k], self.component[s]);
            for (o, &v) in out[k * nt..(k + 1) * nt].iter_mut().zip(targets) {
                *o = if self.component[v] == comp {
                    (r[v * b + k] - base).max(0.0)
                } else {
                    f64::INFINITY
                };
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives;
    use nonrigid_mesh::trimesh::dot;

    /// The great-circle distance on the unit sphere between two points projected onto it.
    fn great_circle(p: [f64; 3], q: [f64; 3]) -> f64 {
        let c = dot(p, q) / (norm(p) * norm(q));
        c.clamp(-1.0, 1.0).acos()
    }

    /// Mean and maximum relative error of the heat distances from `sources` to every vertex at
    /// least `skip` away (exact distance), against `exact`.
    fn rel_errors(
        hg: &HeatGeodesics,
        sources: &[usize],
        skip: f64,
        exact: impl Fn(usize, usize) -> f64,
    ) -> (f64, f64) {
        let all: Vec<usize> = (0..hg.num_vertices()).collect();
        let d = hg.distances(sources, &all).unwrap();
        let (mut sum, mut max, mut cnt) = (0.0f64, 0.0f64, 0usize);
        for (k, &s) in sources.iter().enumerate() {
            for &v in &all {
                let e = exact(s, v);
                if e < skip {
                    continue;
                }
                let r = (d[k * all.len() + v] - e).abs() / e;
                sum += r;
                max = max.max(r);
                cnt += 1;
            }
        }
        (sum / cnt as f64, max)
    }

    #[test]
    fn sphere_matches_great_circles() {
        // Icosphere level 4: 2,562 vertices, h about 0.078. The heat method's error is O(h)
        // (about 1-3% here away from the source): we ask for a mean relative error under 3%
        // and a maximum under 8% beyond 0.3 rad, where the smoothing near the source is over.
        let m = primitives::icosphere(4);
        let hg = HeatGeodesics::new(&m).unwrap();
        let p = &m.positions;
        let (mean, max) = rel_errors(&hg, &[0, 100, 777, 2000], 0.3, |a, b| {
            great_circle(p[a], p[b])
        });
        assert!(mean < 0.03 && max < 0.08, "mean {mean} max {max}");
    }

    #[test]
    fn flat_grid_matches_euclidean() {
        // 41 x 41 grid on [0,1]^2, h about 0.027 (diagonals included): the same O(h) mean
        // bound; the maximum (about 12%, at a source in a corner) is looser because the Neumann
        // boundary condition bends the isolines near the boundary (paper section 3.4).
        let m = primitives::grid(40, 40, 1.0, 1.0);
        let hg = HeatGeodesics::new(&m).unwrap();
        let p = &m.positions;
        let centre = (0..m.num_vertices())
            .min_by(|&a, &b| {
                let da = norm(sub(p[a], [0.5, 0.5, 0.0]));
                let db = norm(sub(p[b], [0.5, 0.5, 0.0]));
                da.total_cmp(&db)
            })
            .unwrap();
        let (mean, max) = rel_errors(&hg, &[centre, 0, 300], 0.15, |a, b| norm(sub(p[a], p[b])));
        assert!(mean < 0.03 && max < 0.15, "mean {mean} max {max}");
    }

    #[test]
    fn zero_at_source_symmetric_and_rigid_invariant() {
        let m = primitives::torus(1.0, 0.4, 30, 12);
        let pts: Vec<usize> = (0..m.num_vertices()).step_by(7).collect();
        let hg = HeatGeodesics::new(&m).unwrap().with_block(5);
        let d = hg.symmetric_matrix(&pts).unwrap();
        let k = pts.len();
        for i in 0..k {
            assert_eq!(d[i * k + i], 0.0);
            for j in 0..k {
                assert_eq!(d[i * k + j], d[j * k + i]);
                assert!(d[i * k + j].is_finite());
                if i != j {
                    assert!(d[i * k + j] > 0.0);
                }
            }
        }
        // Rotation + translation: same distances up to rounding.
        let mut r = m.clone();
        let (c, s) = (0.6f64, 0.8f64);
        for p in &mut r.positions {
            let [x, y, z] = *p;
            *p = [c * x - s * z + 3.0, y - 1.0, s * x + c * z + 0.5];
        }
        let d2 = HeatGeodesics::new(&r)
            .unwrap()
            .symmetric_matrix(&pts)
            .unwrap();
        let worst = d
            .iter()
            .zip(&d2)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-8, "rigid motion changed a distance by {worst}");
        // The block size does not change the result.
        let d3 = HeatGeodesics::new(&m)
            .unwrap()
            .symmetric_matrix(&pts)
            .unwrap();
        let worst = d
            .iter()
            .zip(&d3)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-10, "block size changed a distance by {worst}");
    }

    #[test]
    fn two_components_are_infinitely_apart() {
        let a = primitives::icosphere(2);
        let na = a.num_vertices();
        let mut positions = a.positions.clone();
        positions.extend(a.positions.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
        let mut triangles = a.triangles.clone();
        triangles.extend(a.triangles.iter().map(|t| t.map(|v| v + na as u32)));
        let m = TriMesh::new(positions, triangles).unwrap();
        let hg = HeatGeodesics::new(&m).unwrap();
        let d = hg.distances(&[0, na + 3], &[0, 5, na, na + 3]).unwrap();
        assert_eq!(d[0], 0.0);
        assert!(d[1].is_finite() && d[1] > 0.0);
        assert!(d[2].is_infinite() && d[3].is_infinite());
        assert!(d[4].is_infinite() && d[5].is_infinite());
        assert!(d[6].is_finite() && d[7] == 0.0);
        // Within each component, the same as the component on its own.
        let single = HeatGeodesics::new(&a)
            .unwrap()
            .distances(&[0], &[5])
            .unwrap();
        assert!(
            (single[0] - d[1]).abs() < 1e-6 * single[0],
            "{} {}",
            single[0],
            d[1]
        );
        // Out of range is an error, not a panic.
        assert!(hg.distances(&[2 * na], &[0]).is_err());
    }

    #[test]
    fn bad_mesh_is_an_error() {
        let m = TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]).unwrap();
        assert!(HeatGeodesics::new(&m).is_err());
    }
}
