//! Isotropic remeshing to a target edge length (Botsch and Kobbelt 2004, "A remeshing approach
//! to multiresolution modeling", SGP): the same surface with a different tessellation.
//!
//! Each of [`ITERATIONS`] rounds: (1) split every edge longer than `4/3 L` at its midpoint,
//! longest first; (2) collapse every edge shorter than `4/5 L` to its midpoint (to the boundary
//! vertex when one end is on the boundary), shortest first, unless that makes an edge longer
//! than `4/3 L`, breaks the link condition or flips a face; (3) flip edges that bring the
//! valences of the four vertices closer to 6 (4 on the boundary); (4) tangential smoothing:
//! every interior vertex moves half-way to its neighbours' centroid within its tangent plane;
//! (5) every vertex is projected back to the closest point of the input surface
//! ([`crate::distance::ClosestPointTree`]). The thresholds are the paper's: they make split and
//! collapse converge to edges of length about `L`. Splits, collapses and flips keep a closed
//! 2-manifold closed and manifold (the shared `edit` module); boundary vertices are never smoothed, so a
//! rim stays on the input's rim. Deterministic: edges are visited in sorted order.

use super::edit::EditMesh;
use crate::distance::ClosestPointTree;
use crate::trimesh::{dot, norm, sub};
use crate::{MeshError, TriMesh};

/// Rounds of split, collapse, flip, smooth and project.
pub const ITERATIONS: usize = 5;

/// Mean edge length of a mesh (0 for a mesh with no edges).
pub fn mean_edge_length(mesh: &TriMesh) -> f64 {
    let em = EditMesh::new(mesh);
    let edges = em.edges();
    if edges.is_empty() {
        return 0.0;
    }
    edges
        .iter()
        .map(|&(a, b)| norm(sub(mesh.positions[a as usize], mesh.positions[b as usize])))
        .sum::<f64>()
        / edges.len() as f64
}

fn len(em: &EditMesh, a: u32, b: u32) -> f64 {
    norm(sub(em.pos[a as usize], em.pos[b as usize]))
}

/// Remeshes `mesh` isotropically to edges of about `target` length (see the module doc).
pub fn remesh(mesh: &TriMesh, target: f64) -> Result<TriMesh, MeshError> {
    if !(target > 0.0 && target.is_finite()) {
        return Err(MeshError::Invalid(format!(
            "remeshing target edge length {target} is not positive"
        )));
    }
    let tree = ClosestPointTree::new(mesh)
        .ok_or_else(|| MeshError::Invalid("remeshing needs a mesh with faces".into()))?;
    let (hi, lo) = (4.0 / 3.0 * target, 4.0 / 5.0 * target);
    let mut em = EditMesh::new(mesh);
    for _ in 0..ITERATIONS {
        split_long(&mut em, hi);
        collapse_short(&mut em, lo, hi);
        flip_to_valence(&mut em);
        smooth_and_project(&mut em, &tree);
    }
    Ok(em.to_mesh())
}

fn split_long(em: &mut EditMesh, hi: f64) {
    for _ in 0..32 {
        let mut long: Vec<(f64, u32, u32)> = em
            .edges()
            .into_iter()
            .map(|(a, b)| (len(em, a, b), a, b))
            .filter(|e| e.0 > hi)
            .collect();
        if long.is_empty() {
            return;
        }
        long.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        for (_, a, b) in long {
            if len(em, a, b) > hi {
                let (pa, pb) = (em.pos[a as usize], em.pos[b as usize]);
                em.split(a, b, [0, 1, 2].map(|k| 0.5 * (pa[k] + pb[k])));
            }
        }
    }
}

fn collapse_short(em: &mut EditMesh, lo: f64, hi: f64) {
    let mut short: Vec<(f64, u32, u32)> = em
        .edges()
        .into_iter()
        .map(|(a, b)| (len(em, a, b), a, b))
        .filter(|e| e.0 < lo)
        .collect();
    short.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    for (_, a, b) in short {
        if !em.vertex_alive[a as usize] || !em.vertex_alive[b as usize] {
            continue;
        }
        if em.edge_faces(a, b).is_empty() || len(em, a, b) >= lo {
            continue;
        }
        let (ba, bb) = (em.is_boundary_vertex(a), em.is_boundary_vertex(b));
        let (u, v, p) = match (ba, bb) {
            (true, false) => (a, b, em.pos[a as usize]),
            (false, true) => (b, a, em.pos[b as usize]),
            _ => {
                let (pa, pb) = (em.pos[a as usize], em.pos[b as usize]);
                (a, b, [0, 1, 2].map(|k| 0.5 * (pa[k] + pb[k])))
            }
        };
        let too_long = em
            .neighbors(u)
            .into_iter()
            .chain(em.neighbors(v))
            .filter(|&w| w != u && w != v)
            .any(|w| norm(sub(em.pos[w as usize], p)) > hi);
        if too_long || !em.can_collapse(u, v, p, 0.2) {
            continue;
        }
        em.collapse(u, v, p);
    }
}

fn flip_to_valence(em: &mut EditMesh) {
    let mut valence: Vec<i64> = (0..em.pos.len() as u32)
        .map(|v| {
            if em.vertex_alive[v as usize] {
                em.neighbors(v).len() as i64
            } else {
                0
            }
        })
        .collect();
    let target: Vec<i64> = (0..em.pos.len() as u32)
        .map(|v| {
            if em.vertex_alive[v as usize] && em.is_boundary_vertex(v) {
                4
            } else {
                6
            }
        })
        .collect();
    for (a, b) in em.edges() {
        let Some((_, c, _, d)) = em.flip_quad(a, b) else {
            continue;
        };
        let dev = |v: u32, delta: i64| (valence[v as usize] + delta - target[v as usize]).abs();
        let before = dev(a, 0) + dev(b, 0) + dev(c, 0) + dev(d, 0);
        let after = dev(a, -1) + dev(b, -1) + dev(c, 1) + dev(d, 1);
        // Valence 3 vertices would become spikes of valence 2: never go below 3.
        if after < before && valence[a as usize] > 3 && valence[b as usize] > 3 && em.flip(a, b) {
            valence[a as usize] -= 1;
            valence[b as usize] -= 1;
            valence[c as usize] += 1;
            valence[d as usize] += 1;
        }
    }
}

fn smooth_and_project(em: &mut EditMesh, tree: &ClosestPointTree) {
    let n = em.pos.len();
    let mut next = em.pos.clone();
    for v in 0..n as u32 {
        if !em.vertex_alive[v as usize] || em.is_boundary_vertex(v) {
            continue;
        }
        let nb = em.neighbors(v);
        if nb.is_empty() {
            continue;
        }
        let mut q = [0.0; 3];
        for &w in &nb {
            let pw = em.pos[w as usize];
            for (qk, pk) in q.iter_mut().zip(pw) {
                *qk += pk / nb.len() as f64;
            }
        }
        let p = em.pos[v as usize];
        let nrm = em.vertex_normal(v);
        let d = sub(q, p);
        let dn = dot(d, nrm);
        next[v as usize] = [0, 1, 2].map(|k| p[k] + 0.5 * (d[k] - dn * nrm[k]));
    }
    for (v, p) in next.into_iter().enumerate() {
        if em.vertex_alive[v] {
            em.pos[v] = tree.closest(p).point;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check;
    use crate::distance::hausdorff;
    use crate::primitives::{grid, icosphere, torus};

    #[test]
    fn remeshed_sphere_is_the_same_surface_with_other_edges() {
        let m = icosphere(3);
        let l0 = mean_edge_length(&m);
        let r = remesh(&m, 1.5 * l0).unwrap();
        let c = check(&r);
        assert!(c.watertight && c.genus == Some(0), "{c:?}");
        let l = mean_edge_length(&r);
        assert!((l / (1.5 * l0) - 1.0).abs() < 0.2, "{l} vs {}", 1.5 * l0);
        // Fewer, longer edges: about (1/1.5)^2 of the vertices.
        assert!(r.num_vertices() < m.num_vertices() * 3 / 4);
        // Vertices on the input surface; faces within the sagitta of the longest edge
        // (about L^2 / 8R = 0.0045 here) of it.
        let h = hausdorff(&m, &r, 4000, 0);
        assert!(h < 0.02, "{h}");
        assert_eq!(r, remesh(&m, 1.5 * l0).unwrap());
    }

    #[test]
    fn refining_a_torus_and_a_plane() {
        let t = torus(1.0, 0.4, 24, 12);
        let l0 = mean_edge_length(&t);
        let r = remesh(&t, 0.7 * l0).unwrap();
        let c = check(&r);
        assert!(c.watertight && c.genus == Some(1));
        assert!(r.num_vertices() > t.num_vertices());
        assert!(hausdorff(&t, &r, 4000, 1) < 0.05);
        // A plane with a rim: the rim stays, the area is kept exactly.
        let g = grid(6, 6, 1.0, 1.0);
        let rg = remesh(&g, 0.08).unwrap();
        assert!((rg.total_area() - 1.0).abs() < 1e-9, "{}", rg.total_area());
        assert_eq!(check(&rg).boundary_loops, 1);
        assert!(rg.positions.iter().all(|p| p[2].abs() < 1e-12));
        assert!(remesh(&g, 0.0).is_err());
    }
}
