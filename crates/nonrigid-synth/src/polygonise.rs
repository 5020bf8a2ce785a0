//! Polygonisation: the zero set of a [`Field`] as a closed triangle mesh.
//!
//! Marching tetrahedra (Doi & Koide 1991, "An efficient method of triangulating equi-valued
//! surfaces by using tetrahedral cells") on the Kuhn (Freudenthal) subdivision of the cubic grid:
//! every cube is cut into the six tetrahedra around its main diagonal, and neighbouring cubes then
//! agree on every shared face diagonal. The field is linearly interpolated on each tetrahedron,
//! so the mesh is the zero level set of a piecewise-linear function on a triangulated box whose
//! boundary is outside the model; with grid values classified strictly (inside: `f < 0`), zero is
//! a regular value and that level set is a closed, oriented 2-manifold (possibly of several
//! components, which the generator rejects). Marching cubes' ambiguous cases, and surface nets'
//! non-manifold vertices, cannot occur. Hand-written: no crate offers marching tetrahedra with
//! this guarantee (fast-surface-nets' output can be non-manifold).
//!
//! Marching tetrahedra make many thin triangles, so the vertices are then relaxed: a damped
//! Laplacian step followed by Newton projection back onto the implicit surface, which moves
//! vertices but keeps the connectivity (and so the topology).
//!
//! The vertex count is about `4.49 A / h²` for surface area `A` and spacing `h` (the seven Kuhn
//! edge directions cross a plane of random normal `Σ|d|/2` times per cell area), so the target
//! count is hit by a few secant steps on `h`.

use crate::field::{prim_bounds, smin, Field, FAR};
use crate::geom::{add, dot, norm, scale, sub, V3};
use nonrigid_mesh::TriMesh;
use std::collections::HashMap;

/// A field sampled on a regular grid.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Position of grid point (0, 0, 0).
    pub origin: V3,
    /// Spacing.
    pub h: f64,
    /// Points per axis.
    pub n: [usize; 3],
    /// Values, x fastest.
    pub values: Vec<f64>,
}

impl Grid {
    #[inline]
    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }
}

/// Samples `field` with spacing `h` on a grid covering the model with a margin, so that every
/// boundary point is outside. Each primitive is evaluated only in its bounding box grown by the
/// blend radius and two cells; elsewhere its smooth-min contribution is exactly nil at every point
/// near the surface, so the values that shape the mesh equal [`Field::value`].
pub fn sample_grid(field: &Field, h: f64) -> Grid {
    let margin = field.blend + 2.0 * h;
    let (lo, hi) = field.bounds();
    let origin = [lo[0] - margin, lo[1] - margin, lo[2] - margin];
    let mut n = [0usize; 3];
    for k in 0..3 {
        n[k] = (((hi[k] + margin) - origin[k]) / h).ceil() as usize + 1;
    }
    let mut g = Grid {
        origin,
        h,
        n,
        values: vec![FAR; n[0] * n[1] * n[2]],
    };
    for prim in &field.prims {
        let (a, b) = prim_bounds(prim);
        let mut r0 = [0usize; 3];
        let mut r1 = [0usize; 3];
        for k in 0..3 {
            r0[k] = (((a[k] - margin - origin[k]) / h).floor().max(0.0)) as usize;
            r1[k] = ((((b[k] + margin - origin[k]) / h).ceil()) as usize).min(n[k] - 1);
        }
        for k in r0[2]..=r1[2] {
            let z = origin[2] + h * k as f64;
            for j in r0[1]..=r1[1] {
                let y = origin[1] + h * j as f64;
                let row = g.index(0, j, k);
                for i in r0[0]..=r1[0] {
                    let x = origin[0] + h * i as f64;
                    let v = &mut g.values[row + i];
                    *v = smin(*v, crate::field::prim_value(prim, [x, y, z]), field.blend);
                }
            }
        }
    }
    g
}

/// The six Kuhn tetrahedra of a cube, as cube-corner codes (bit 0: +x, bit 1: +y, bit 2: +z).
const KUHN: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

#[inline]
fn corner(c: usize) -> [f64; 3] {
    [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64]
}

/// Marching tetrahedra on the grid: a closed oriented mesh (normals pointing to increasing `f`).
pub fn marching_tetrahedra(g: &Grid) -> TriMesh {
    let [nx, ny, nz] = g.n;
    let mut positions: Vec<V3> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut edge_vertex: HashMap<u64, u32> = HashMap::new();
    let off: [usize; 8] =
        std::array::from_fn(|c| (c & 1) + nx * (((c >> 1) & 1) + ny * ((c >> 2) & 1)));
    for k in 0..nz.saturating_sub(1) {
        for j in 0..ny.saturating_sub(1) {
            for i in 0..nx.saturating_sub(1) {
                let base = g.index(i, j, k);
                let vals: [f64; 8] = std::array::from_fn(|c| g.values[base + off[c]]);
                let inside: [bool; 8] = std::array::from_fn(|c| vals[c] < 0.0);
                let count = inside.iter().filter(|&&b| b).count();
                if count == 0 || count == 8 {
                    continue;
                }
                let cell = [i as f64, j as f64, k as f64];
                // Vertex on the grid edge between cube corners ca ⊂ cb (as bit sets).
                let mut vertex = |ca: usize, cb: usize| -> u32 {
                    let (ca, cb) = if ca & cb == ca { (ca, cb) } else { (cb, ca) };
                    let key = ((base + off[ca]) as u64) * 8 + (cb - ca) as u64;
                    *edge_vertex.entry(key).or_insert_with(|| {
                        let (fa, fb) = (vals[ca], vals[cb]);
                        // Strict classification makes fa != fb; keep vertices off the grid
                        // points so that no two coincide.
                        let t = (fa / (fa - fb)).clamp(0.01, 0.99);
                        let pa = add(cell, corner(ca));
                        let pb = add(cell, corner(cb));
                        let p = add(pa, scale(sub(pb, pa), t));
                        positions.push(add(g.origin, scale(p, g.h)));
                        (positions.len() - 1) as u32
                    })
                };
                for tet in &KUHN {
                    let ins: Vec<usize> = tet.iter().copied().filter(|&c| inside[c]).collect();
                    let outs: Vec<usize> = tet.iter().copied().filter(|&c| !inside[c]).collect();
                    if ins.is_empty() || outs.is_empty() {
                        continue;
                    }
                    // Orientation from edge midpoints (exact in cube coordinates): the normal
                    // must point from the inside corners to the outside ones.
                    let centroid = |s: &[usize]| {
                        let mut c = [0.0; 3];
                        for &x in s {
                            c = add(c, corner(x));
                        }
                        scale(c, 1.0 / s.len() as f64)
                    };
                    let dir = sub(centroid(&outs), centroid(&ins));
                    let mid = |a: usize, b: usize| scale(add(corner(a), corner(b)), 0.5);
                    if ins.len() == 2 {
                        let (a, b, c, d) = (ins[0], ins[1], outs[0], outs[1]);
                        let quad = [(a, c), (a, d), (b, d), (b, c)];
                        let m: Vec<V3> = quad.iter().map(|&(x, y)| mid(x, y)).collect();
                        let area = crate::geom::cross(sub(m[2], m[0]), sub(m[3], m[1]));
                        let mut q: Vec<u32> = quad.iter().map(|&(x, y)| vertex(x, y)).collect();
                        if dot(area, dir) < 0.0 {
                            q.reverse();
                        }
                        triangles.push([q[0], q[1], q[2]]);
                        triangles.push([q[0], q[2], q[3]]);
                    } else {
                        let (apex, others) = if ins.len() == 1 {
                            (ins[0], outs)
                        } else {
                            (outs[0], ins)
                        };
                        let e = [(apex, others[0]), (apex, others[1]), (apex, others[2])];
                        let m: Vec<V3> = e.iter().map(|&(x, y)| mid(x, y)).collect();
                        let nrm = crate::geom::cross(sub(m[1], m[0]), sub(m[2], m[0]));
                        let mut t: Vec<u32> = e.iter().map(|&(x, y)| vertex(x, y)).collect();
                        if dot(nrm, dir) < 0.0 {
                            t.swap(1, 2);
                        }
                        triangles.push([t[0], t[1], t[2]]);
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

/// Samples and polygonises `field` at spacing `h` (no relaxation).
pub fn polygonise(field: &Field, h: f64) -> TriMesh {
    marching_tetrahedra(&sample_grid(field, h))
}

/// Moves each vertex onto the zero set of `field` along the field gradient (Newton steps).
fn project(field: &Field, p: V3, eps: f64) -> V3 {
    let mut p = p;
    for _ in 0..2 {
        let f = field.value(p);
        let g = [
            field.value([p[0] + eps, p[1], p[2]]) - f,
            field.value([p[0], p[1] + eps, p[2]]) - f,
            field.value([p[0], p[1], p[2] + eps]) - f,
        ];
        let g = scale(g, 1.0 / eps);
        let g2 = dot(g, g);
        if g2 < 1e-12 {
            break;
        }
        let step = scale(g, f / g2);
        // Never jump more than a cell: keeps vertices on their own sheet of the surface.
        let l = norm(step);
        let step = if l > 10.0 * eps {
            scale(step, 10.0 * eps / l)
        } else {
            step
        };
        p = sub(p, step);
    }
    p
}

/// Relaxes the vertex positions: `iterations` rounds of a half Laplacian step (towards the
/// neighbours' centroid) followed by projection onto the surface. Connectivity is unchanged.
pub fn relax(field: &Field, mesh: &mut TriMesh, iterations: usize, h: f64) {
    let n = mesh.num_vertices();
    let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in &mesh.triangles {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            nbrs[a as usize].push(b);
            nbrs[b as usize].push(a);
        }
    }
    for l in &mut nbrs {
        l.sort_unstable();
        l.dedup();
    }
    let eps = 0.1 * h;
    for _ in 0..iterations {
        let old = mesh.positions.clone();
        for (v, p) in mesh.positions.iter_mut().enumerate() {
            let nb = &nbrs[v];
            if nb.is_empty() {
                continue;
            }
            let mut c = [0.0; 3];
            for &u in nb {
                c = add(c, old[u as usize]);
            }
            let c = scale(c, 1.0 / nb.len() as f64);
            *p = project(field, scale(add(old[v], c), 0.5), eps);
        }
    }
}

/// Why a vertex count could not be reached.
#[derive(Debug, Clone, PartialEq)]
pub struct CountMiss {
    /// The closest count reached.
    pub got: usize,
    /// The spacing that gave it.
    pub h: f64,
}

/// Polygonises `field` with a spacing chosen so the vertex count is within `tol` (relative) of
/// `target`, never coarser than `h_max` (so thin parts stay resolved), then relaxes the mesh.
/// Returns the mesh and the spacing used.
pub fn polygonise_to_count(
    field: &Field,
    target: usize,
    tol: f64,
    h_max: f64,
    relax_iterations: usize,
) -> Result<(TriMesh, f64), CountMiss> {
    let target_f = target.max(4) as f64;
    let mut h = (4.49 * field.area_estimate() / target_f).sqrt().min(h_max);
    let mut best: Option<(TriMesh, f64, f64)> = None;
    for _ in 0..8 {
        let m = polygonise(field, h);
        let n = m.num_vertices().max(1) as f64;
        let miss = (n / target_f - 1.0).abs();
        let better = best.as_ref().is_none_or(|b| miss < b.2);
        if better {
            best = Some((m, h, miss));
        }
        // Stop early when well inside the tolerance.
        if miss <= tol * 0.4 {
            break;
        }
        let next = (h * (n / target_f).sqrt()).min(h_max);
        if (next - h).abs() < 1e-12 * h {
            break;
        }
        h = next;
    }
    let (mut m, h, miss) = best.expect("at least one iteration");
    if miss > tol {
        return Err(CountMiss {
            got: m.num_vertices(),
            h,
        });
    }
    relax(field, &mut m, relax_iterations, h);
    Ok((m, h))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Prim;

    fn sphere(r: f64) -> Field {
        Field {
            prims: vec![Prim::Cone {
                a: [0.1, 0.2, 0.3],
                b: [0.1, 0.2, 0.3],
                ra: r,
                rb: r,
            }],
            blend: 0.05,
        }
    }

    #[test]
    fn sphere_is_closed_with_euler_characteristic_two() {
        let m = polygonise(&sphere(1.0), 0.2);
        let r = nonrigid_mesh::check::check(&m);
        assert!(r.watertight && r.consistently_oriented);
        assert_eq!(r.components, 1);
        assert_eq!(r.genus, Some(0));
        // Vertices lie within a cell of the sphere.
        for p in &m.positions {
            let d = norm(sub(*p, [0.1, 0.2, 0.3]));
            assert!((d - 1.0).abs() < 0.2);
        }
        // Outward orientation: positive signed volume close to the ball's.
        let vol: f64 = m
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| m.positions[i as usize]);
                dot(a, crate::geom::cross(b, c)) / 6.0
            })
            .sum();
        let ball = 4.0 / 3.0 * std::f64::consts::PI;
        assert!((vol - ball).abs() < 0.15 * ball, "volume {vol}");
    }

    #[test]
    fn torus_has_genus_one() {
        let f = Field {
            prims: vec![Prim::Torus {
                center: [0.0; 3],
                axis: [0.3, 0.4, 0.8660254],
                major: 1.0,
                minor: 0.3,
            }],
            blend: 0.05,
        };
        let m = polygonise(&f, 0.1);
        let r = nonrigid_mesh::check::check(&m);
        assert!(r.watertight);
        assert_eq!((r.components, r.genus), (1, Some(1)));
    }

    #[test]
    fn vertex_count_hits_target_and_relaxed_vertices_lie_on_the_surface() {
        let f = sphere(1.0);
        for target in [500usize, 3000] {
            let (m, h) = polygonise_to_count(&f, target, 0.1, 1.0, 2).unwrap();
            let n = m.num_vertices() as f64;
            assert!((n / target as f64 - 1.0).abs() <= 0.1, "{n} for {target}");
            for p in &m.positions {
                let d = norm(sub(*p, [0.1, 0.2, 0.3]));
                assert!((d - 1.0).abs() < 0.05 * h.max(0.01) + 1e-3, "{d}");
            }
        }
    }

    #[test]
    fn too_coarse_a_cap_is_reported() {
        // 100 vertices need a spacing far above h_max = 0.05.
        let e = polygonise_to_count(&sphere(1.0), 100, 0.1, 0.05, 0).unwrap_err();
        assert!(e.got > 110);
    }
}
