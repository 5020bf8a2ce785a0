//! Quadric-error decimation (Garland and Heckbert 1997, "Surface simplification using quadric
//! error metrics", SIGGRAPH).
//!
//! Every vertex carries the quadric `Q = sum_f area_f p_f p_f^T` of the planes `p_f = (n, -n.x)`
//! of its faces (area-weighted, so the error is a squared distance integrated over the surface);
//! a boundary edge adds the plane through it perpendicular to its face, weighted by
//! [`BOUNDARY_WEIGHT`] times its squared length, so holes and rims keep their shape. Edges are
//! collapsed cheapest first (a binary heap with lazy deletion: an entry is stale when either
//! endpoint changed since it was pushed), each to the point minimising `v^T (Q_u + Q_v) v`
//! (the 3 x 3 solve of section 4; the cheapest of the two ends and the midpoint when that
//! system is singular). A collapse is made only when the link condition holds and no face
//! flips (the shared `edit` module), so a closed 2-manifold stays closed and manifold. Ties in the cost
//! are broken by the vertex indices, and nothing is random: the output depends on the input
//! alone.

use super::edit::EditMesh;
use crate::trimesh::{cross, dot, norm, sub};
use crate::{MeshError, TriMesh};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Weight of a boundary edge's constraint plane, relative to its squared length.
pub const BOUNDARY_WEIGHT: f64 = 100.0;

/// When decimation stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// At most this many faces.
    Faces(usize),
    /// At most this many vertices.
    Vertices(usize),
}

/// A symmetric 4 x 4 quadric, upper triangle row by row.
#[derive(Debug, Clone, Copy, Default)]
struct Quadric([f64; 10]);

impl Quadric {
    fn plane(n: [f64; 3], d: f64, w: f64) -> Self {
        let p = [n[0], n[1], n[2], d];
        let mut q = [0.0; 10];
        let mut k = 0;
        for i in 0..4 {
            for j in i..4 {
                q[k] = w * p[i] * p[j];
                k += 1;
            }
        }
        Quadric(q)
    }

    fn add(&mut self, o: &Quadric) {
        for k in 0..10 {
            self.0[k] += o.0[k];
        }
    }

    fn sum(a: &Quadric, b: &Quadric) -> Quadric {
        let mut s = *a;
        s.add(b);
        s
    }

    fn eval(&self, v: [f64; 3]) -> f64 {
        let q = &self.0;
        let (x, y, z) = (v[0], v[1], v[2]);
        let e = q[0] * x * x
            + 2.0 * q[1] * x * y
            + 2.0 * q[2] * x * z
            + 2.0 * q[3] * x
            + q[4] * y * y
            + 2.0 * q[5] * y * z
            + 2.0 * q[6] * y
            + q[7] * z * z
            + 2.0 * q[8] * z
            + q[9];
        e.max(0.0)
    }

    /// The minimiser of the quadric, `None` when its 3 x 3 part is (nearly) singular.
    fn minimiser(&self) -> Option<[f64; 3]> {
        let q = &self.0;
        let a = [[q[0], q[1], q[2]], [q[1], q[4], q[5]], [q[2], q[5], q[7]]];
        let b = [-q[3], -q[6], -q[8]];
        let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
        let scale = (q[0] + q[4] + q[7]).powi(3);
        if det.abs() <= 1e-9 * scale || !det.is_finite() {
            return None;
        }
        let solve_col = |col: usize| {
            let mut m = a;
            for r in 0..3 {
                m[r][col] = b[r];
            }
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let x = [solve_col(0) / det, solve_col(1) / det, solve_col(2) / det];
        x.iter().all(|c| c.is_finite()).then_some(x)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Candidate {
    cost: f64,
    u: u32,
    v: u32,
    stamp_u: u32,
    stamp_v: u32,
    target: [f64; 3],
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on cost, then on the vertex pair.
        o.cost
            .total_cmp(&self.cost)
            .then(o.u.cmp(&self.u))
            .then(o.v.cmp(&self.v))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Decimates `mesh` by quadric-error edge collapses until `target` is met or no collapse is
/// allowed (see the module doc). Vertices used by no face are dropped.
pub fn decimate(mesh: &TriMesh, target: Target) -> Result<TriMesh, MeshError> {
    if mesh
        .positions
        .iter()
        .any(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(MeshError::Invalid(
            "decimation needs finite vertex coordinates".into(),
        ));
    }
    let mut em = EditMesh::new(mesh);
    let mut quadrics = vec![Quadric::default(); mesh.num_vertices()];
    for (f, t) in mesh.triangles.iter().enumerate() {
        let c = mesh.face_cross(f);
        let l = norm(c);
        if l <= 0.0 || l.is_nan() {
            continue;
        }
        let n = c.map(|x| x / l);
        let q = Quadric::plane(n, -dot(n, mesh.positions[t[0] as usize]), 0.5 * l);
        for &v in t {
            quadrics[v as usize].add(&q);
        }
    }
    for (u, v) in em.edges() {
        let ef = em.edge_faces(u, v);
        if ef.len() != 1 {
            continue;
        }
        let fc = em_face_normal(&em, ef[0]);
        let (a, b) = (em.pos[u as usize], em.pos[v as usize]);
        let e = sub(b, a);
        let n = cross(e, fc);
        let l = norm(n);
        if l <= 0.0 || l.is_nan() {
            continue;
        }
        let n = n.map(|x| x / l);
        let q = Quadric::plane(n, -dot(n, a), BOUNDARY_WEIGHT * dot(e, e));
        quadrics[u as usize].add(&q);
        quadrics[v as usize].add(&q);
    }
    let mut stamps = vec![0u32; mesh.num_vertices()];
    let mut heap = BinaryHeap::new();
    let candidate = |em: &EditMesh, q: &[Quadric], stamps: &[u32], u: u32, v: u32| {
        let (u, v) = (u.min(v), u.max(v));
        let qs = Quadric::sum(&q[u as usize], &q[v as usize]);
        let (a, b) = (em.pos[u as usize], em.pos[v as usize]);
        let mid = [0, 1, 2].map(|k| 0.5 * (a[k] + b[k]));
        let target = match qs.minimiser() {
            // A minimiser far off the edge (nearly flat regions) is not trusted.
            Some(x) if norm(sub(x, mid)) <= 2.0 * norm(sub(a, b)) => x,
            _ => [a, b, mid]
                .into_iter()
                .min_by(|x, y| qs.eval(*x).total_cmp(&qs.eval(*y)))
                .expect("three points"),
        };
        Candidate {
            cost: qs.eval(target),
            u,
            v,
            stamp_u: stamps[u as usize],
            stamp_v: stamps[v as usize],
            target,
        }
    };
    for (u, v) in em.edges() {
        heap.push(candidate(&em, &quadrics, &stamps, u, v));
    }
    let done = |em: &EditMesh| match target {
        Target::Faces(n) => em.alive_faces <= n,
        Target::Vertices(n) => em.alive_vertices <= n,
    };
    while !done(&em) {
        let Some(c) = heap.pop() else { break };
        if c.stamp_u != stamps[c.u as usize] || c.stamp_v != stamps[c.v as usize] {
            continue;
        }
        if !em.can_collapse(c.u, c.v, c.target, 0.0) {
            continue;
        }
        em.collapse(c.u, c.v, c.target);
        let qv = quadrics[c.v as usize];
        quadrics[c.u as usize].add(&qv);
        stamps[c.u as usize] += 1;
        stamps[c.v as usize] += 1;
        for w in em.neighbors(c.u) {
            heap.push(candidate(&em, &quadrics, &stamps, c.u, w));
        }
    }
    Ok(em.to_mesh())
}

fn em_face_normal(em: &EditMesh, f: u32) -> [f64; 3] {
    let t = em.tris[f as usize];
    let p = |v: u32| em.pos[v as usize];
    let c = cross(sub(p(t[1]), p(t[0])), sub(p(t[2]), p(t[0])));
    let l = norm(c);
    if l > 0.0 {
        c.map(|x| x / l)
    } else {
        [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check;
    use crate::distance::hausdorff;
    use crate::primitives::{cube, grid, icosphere, torus};

    #[test]
    fn reaches_the_face_target_and_stays_watertight() {
        let m = icosphere(3); // 1280 faces
        let d = decimate(&m, Target::Faces(320)).unwrap();
        assert!(
            d.num_faces() <= 320 && d.num_faces() >= 316,
            "{}",
            d.num_faces()
        );
        let r = check(&d);
        assert!(r.watertight, "{r:?}");
        assert_eq!(r.genus, Some(0));
        // A decimated sphere stays close to the sphere: every vertex within a few percent.
        for p in &d.positions {
            assert!((norm(*p) - 1.0).abs() < 0.03, "{}", norm(*p));
        }
        assert!(hausdorff(&m, &d, 2000, 0) < 0.05);
        // Deterministic.
        assert_eq!(d, decimate(&m, Target::Faces(320)).unwrap());
    }

    #[test]
    fn a_torus_keeps_its_genus() {
        let m = torus(1.0, 0.4, 40, 20);
        let d = decimate(&m, Target::Vertices(200)).unwrap();
        assert_eq!(d.num_vertices(), 200);
        let r = check(&d);
        assert!(r.watertight);
        assert_eq!(r.genus, Some(1));
    }

    #[test]
    fn a_subdivided_cube_collapses_back_without_error() {
        // The planar faces of a finely gridded plane cost nothing to collapse, so the rim is
        // all that stays: a flat grid keeps its outline exactly.
        let g = grid(10, 10, 1.0, 1.0);
        let d = decimate(&g, Target::Faces(2)).unwrap();
        assert!(d.num_faces() <= 8, "{}", d.num_faces());
        let (lo, hi) = d.bounding_box().unwrap();
        assert!(lo[0].abs() < 1e-9 && lo[1].abs() < 1e-9);
        assert!((hi[0] - 1.0).abs() < 1e-9 && (hi[1] - 1.0).abs() < 1e-9);
        assert!((d.total_area() - 1.0).abs() < 1e-9);
        // A cube cannot go below a tetrahedron's worth of faces.
        let c = decimate(&cube(), Target::Faces(0)).unwrap();
        assert!(c.num_faces() >= 4 && check(&c).watertight);
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let mut m = icosphere(1);
        m.positions[3][1] = f64::NAN;
        assert!(decimate(&m, Target::Faces(10))
            .unwrap_err()
            .to_string()
            .contains("finite"));
    }
}
