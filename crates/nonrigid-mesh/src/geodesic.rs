//! Geodesic distances on triangle meshes by fast marching.
//!
//! The marching is R. Kimmel and J. A. Sethian, "Computing geodesic paths on manifolds" (PNAS 95,
//! 1998): Dijkstra's label-setting order over the vertices, where a vertex's tentative distance
//! comes from each incident triangle whose other two vertices `A`, `B` are final, not only from
//! its edges.
//!
//! Deviation in the triangle update: Kimmel and Sethian solve for a *planar* front through the
//! triangle (their eq. 4), a first-order scheme whose error from a point source decays only like
//! `h log(1/h)` (we measured 6% on a 40 x 40 grid). We use instead the point-source update of
//! M. Novotni and R. Klein, "Computing geodesic distances on triangular meshes" (WSCG 2002,
//! section 3): in the triangle's plane, place the virtual source `S` where the circles
//! `|SA| = T_A` and `|SB| = T_B` meet on the far side of `AB`, and take `T_C = |SC|` if the
//! segment `SC` crosses the edge `AB`. This is exact on flat meshes for a single source and
//! tends to the planar update far from it; on a unit icosphere the error is 1.3% (subdivision 4)
//! and 0.7% (subdivision 5) for pairs more than 0.3 apart.
//!
//! When the circles miss or the segment misses the edge (the front comes from beside the
//! triangle, and notably in obtuse triangles, which Kimmel and Sethian unfold instead), the
//! vertex takes the edge (Dijkstra) candidates `T_A + |AC|`, `T_B + |BC|`; some other triangle
//! at the vertex usually carries the better value. An update is not clamped to be causal
//! (`>= max(T_A, T_B)`): a value below an already final one only makes that vertex final sooner.
//!
//! The triangle frames are built once in [`GeodesicSolver::new`], stored per vertex as the list
//! of (neighbour, third vertex, frame) updates it performs when it becomes final, so the many
//! solves of a geodesic distance matrix share them;
//! [`GeodesicSolver::matrix`] runs one solve per point in parallel (rayon) and stops each solve
//! once all requested points are final. Hand-written: no maintained Rust crate offers fast
//! marching on triangle meshes.

use crate::TriMesh;
use rayon::prelude::*;

/// Precomputed geometry of a triangle `A, B, C` for updating `C` from `A`, `B`, in the
/// triangle's own frame: `A` at the origin, `B` at `(c, 0)`, `C` at `(cx, cy)` with `cy > 0`.
#[derive(Debug, Clone, Copy)]
struct Corner {
    /// `|AB|`; NaN when the triangle is too thin for a 2-D update.
    c: f64,
    /// `1 / (2 |AB|)`.
    inv_2c: f64,
    cx: f64,
    cy: f64,
    /// `|A - C|` and `|B - C|`.
    la: f64,
    lb: f64,
}

impl Corner {
    /// The frame of `C` over the edge `A B`.
    fn new(pa: [f64; 3], pb: [f64; 3], pc: [f64; 3]) -> Self {
        let len = |u: [f64; 3], v: [f64; 3]| {
            ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt()
        };
        let (la, lb, c) = (len(pa, pc), len(pb, pc), len(pa, pb));
        let cx = (la * la - lb * lb + c * c) / (2.0 * c);
        let cy2 = (la - cx) * (la + cx);
        // Thin triangles give an ill-posed frame; they only get edge updates.
        let ok = c > 0.0 && cy2 > 1e-12 * la.max(lb).max(c).powi(2) && cy2.is_finite();
        Corner {
            c: if ok { c } else { f64::NAN },
            inv_2c: 0.5 / c,
            cx,
            cy: cy2.max(0.0).sqrt(),
            la,
            lb,
        }
    }

    /// The angle at `C` is obtuse, so `C` can be final before `A` and `B` and improved later.
    #[inline]
    fn obtuse(&self) -> bool {
        self.la * self.la + self.lb * self.lb < self.c * self.c
    }
}

/// What a vertex `A` that becomes final does to one neighbour `C` through one triangle
/// `A, B, C`: stored per `A`, contiguously, so a pop reads one block of memory.
#[derive(Debug, Clone, Copy)]
struct Link {
    /// `C`, the vertex to update.
    target: u32,
    /// `B`, the triangle's third vertex.
    other: u32,
    /// The frame with `A` the popped vertex and `B` the other.
    k: Corner,
}

/// A fast-marching geodesic distance solver with the mesh's adjacency precomputed.
#[derive(Debug, Clone)]
pub struct GeodesicSolver {
    num_vertices: usize,
    longest_edge: f64,
    link_offsets: Vec<u32>,
    links: Vec<Link>,
}

/// A binary min-heap of vertices keyed by tentative distance, with decrease-key: each vertex is
/// in it at most once, so it stays as small as the front (lazy deletion made pops a third of the
/// run time).
#[derive(Debug, Default)]
struct IndexedHeap {
    items: Vec<(f64, u32)>,
    /// Index of each vertex in `items`, or `NONE`.
    pos: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl IndexedHeap {
    /// Empties the heap for `n` vertices.
    fn reset(&mut self, n: usize) {
        self.items.clear();
        self.pos.clear();
        self.pos.resize(n, NONE);
    }

    /// Inserts `v` with key `d`, or lowers its key to `d` (callers only ever lower it).
    #[inline]
    fn push_or_decrease(&mut self, v: u32, d: f64) {
        let i = match self.pos[v as usize] {
            NONE => {
                self.items.push((d, v));
                self.items.len() - 1
            }
            i => {
                self.items[i as usize].0 = d;
                i as usize
            }
        };
        self.sift_up(i);
    }

    /// Removes and returns the vertex with the smallest key.
    #[inline]
    fn pop(&mut self) -> Option<(f64, u32)> {
        let top = *self.items.first()?;
        let last = self.items.pop()?;
        self.pos[top.1 as usize] = NONE;
        if !self.items.is_empty() {
            self.items[0] = last;
            self.sift_down(0);
        }
        Some(top)
    }

    #[inline]
    fn sift_up(&mut self, mut i: usize) {
        let item = self.items[i];
        while i > 0 {
            let parent = (i - 1) / 2;
            if self.items[parent].0 <= item.0 {
                break;
            }
            self.items[i] = self.items[parent];
            self.pos[self.items[i].1 as usize] = i as u32;
            i = parent;
        }
        self.items[i] = item;
        self.pos[item.1 as usize] = i as u32;
    }

    #[inline]
    fn sift_down(&mut self, mut i: usize) {
        let n = self.items.len();
        let item = self.items[i];
        loop {
            let l = 2 * i + 1;
            if l >= n {
                break;
            }
            let r = l + 1;
            let c = if r < n && self.items[r].0 < self.items[l].0 {
                r
            } else {
                l
            };
            if self.items[c].0 >= item.0 {
                break;
            }
            self.items[i] = self.items[c];
            self.pos[self.items[i].1 as usize] = i as u32;
            i = c;
        }
        self.items[i] = item;
        self.pos[item.1 as usize] = i as u32;
    }
}

/// Per-solve buffers, reused across solves on one thread.
#[derive(Debug, Default)]
struct Workspace {
    dist: Vec<f64>,
    alive: Vec<bool>,
    heap: IndexedHeap,
}

impl GeodesicSolver {
    /// Precomputes, for every vertex, the triangle frames it updates its neighbours through.
    pub fn new(mesh: &TriMesh) -> Self {
        let nv = mesh.num_vertices();
        let mut offsets = vec![0u32; nv + 1];
        for t in &mesh.triangles {
            for &v in t {
                offsets[v as usize + 1] += 2;
            }
        }
        for v in 0..nv {
            offsets[v + 1] += offsets[v];
        }
        let mut fill = offsets.clone();
        let placeholder = Link {
            target: 0,
            other: 0,
            k: Corner::new([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        };
        let mut links = vec![placeholder; 6 * mesh.num_faces()];
        let mut longest_edge: f64 = 0.0;
        for t in &mesh.triangles {
            for i in 0..3 {
                let a = t[i];
                for (c, b) in [
                    (t[(i + 1) % 3], t[(i + 2) % 3]),
                    (t[(i + 2) % 3], t[(i + 1) % 3]),
                ] {
                    let p = |v: u32| mesh.positions[v as usize];
                    let k = Corner::new(p(a), p(b), p(c));
                    if k.la.is_finite() {
                        longest_edge = longest_edge.max(k.la);
                    }
                    links[fill[a as usize] as usize] = Link {
                        target: c,
                        other: b,
                        k,
                    };
                    fill[a as usize] += 1;
                }
            }
        }
        GeodesicSolver {
            num_vertices: nv,
            longest_edge,
            link_offsets: offsets,
            links,
        }
    }

    /// Number of vertices of the mesh.
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// Geodesic distance from the nearest of `sources` to every vertex; `f64::INFINITY` where
    /// unreachable (other components, unreferenced vertices). Empty `sources` gives all infinity.
    ///
    /// # Panics
    /// If a source index is out of range (a caller's bug, like slice indexing).
    pub fn distances_from(&self, sources: &[u32]) -> Vec<f64> {
        let mut ws = Workspace::default();
        self.solve(sources, None, &mut ws);
        ws.dist
    }

    /// The symmetrised geodesic distance matrix between `points`, `points.len()^2` row-major:
    /// entry `(i, j)` is `(d_i(p_j) + d_j(p_i)) / 2` where `d_i` is the solve from `p_i`.
    /// One solve per point, in parallel.
    ///
    /// # Panics
    /// If a point index is out of range.
    pub fn matrix(&self, points: &[u32]) -> Vec<f64> {
        let m = points.len();
        let mut is_target = vec![false; self.num_vertices];
        for &p in points {
            is_target[p as usize] = true;
        }
        let rows: Vec<Vec<f64>> = points
            .par_iter()
            .map_init(Workspace::default, |ws, &p| {
                self.solve(&[p], Some(&is_target), ws);
                points.iter().map(|&q| ws.dist[q as usize]).collect()
            })
            .collect();
        let mut out = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                out[i * m + j] = 0.5 * (rows[i][j] + rows[j][i]);
            }
        }
        out
    }

    /// Fast marching from `sources`; with `targets`, stops once every target vertex is final
    /// (the other distances are then only upper bounds).
    fn solve(&self, sources: &[u32], targets: Option<&[bool]>, ws: &mut Workspace) {
        let n = self.num_vertices;
        ws.dist.clear();
        ws.dist.resize(n, f64::INFINITY);
        ws.alive.clear();
        ws.alive.resize(n, false);
        ws.heap.reset(n);
        let mut remaining = targets.map_or(usize::MAX, |t| t.iter().filter(|&&x| x).count());
        let mut seen_target = vec![false; if targets.is_some() { n } else { 0 }];
        let mut farthest_target: f64 = 0.0;
        for &s in sources {
            ws.dist[s as usize] = 0.0;
            ws.heap.push_or_decrease(s, 0.0);
        }
        let (dist, alive) = (&mut ws.dist, &mut ws.alive);
        while let Some((d, v)) = ws.heap.pop() {
            let vi = v as usize;
            // Every target has been reached and nothing left can improve one: values only
            // decrease, and an update is at least `min(T_A, T_B) - |AC|` (triangle inequality).
            if remaining == 0 && d > farthest_target + self.longest_edge {
                break;
            }
            alive[vi] = true;
            if let Some(t) = targets {
                if t[vi] {
                    if !seen_target[vi] {
                        seen_target[vi] = true;
                        remaining -= 1;
                    }
                    farthest_target = farthest_target.max(d);
                }
            }
            let (s, e) = (
                self.link_offsets[vi] as usize,
                self.link_offsets[vi + 1] as usize,
            );
            for link in &self.links[s..e] {
                let tc = link.target as usize;
                // Only an obtuse corner can be improved after it is final: elsewhere the
                // update from two later-final vertices is no shorter.
                if alive[tc] && !link.k.obtuse() {
                    continue;
                }
                let b = link.other as usize;
                let db = if alive[b] { dist[b] } else { f64::INFINITY };
                let cand = update(&link.k, d, db);
                // A final vertex is reopened when a triangle whose corners became final
                // after it gives a clearly shorter path (obtuse triangles), so the result is
                // the fixed point of the updates rather than an early edge path.
                let better = if alive[tc] {
                    cand < dist[tc] * (1.0 - REOPEN_TOLERANCE)
                } else {
                    cand < dist[tc]
                };
                if better {
                    dist[tc] = cand;
                    alive[tc] = false;
                    ws.heap.push_or_decrease(tc as u32, cand);
                }
            }
        }
    }
}

/// Relative improvement for which a final vertex is reopened; small enough to matter, large
/// enough that round-off cannot cycle.
const REOPEN_TOLERANCE: f64 = 1e-9;

/// The candidate distance of corner `C` from final distances `da`, `db` at `A`, `B` (infinite
/// when not final): the distance to the virtual point source consistent with `da` and `db`
/// when the straight path from it to `C` crosses the edge `AB`, else the better edge path.
#[inline]
fn update(k: &Corner, da: f64, db: f64) -> f64 {
    let edge = (da + k.la).min(db + k.lb);
    if !(da.is_finite() && db.is_finite()) || k.c.is_nan() {
        return edge;
    }
    // The source S is where the circles |SA| = da and |SB| = db meet, on the far side of AB.
    let sx = ((da - db) * (da + db) + k.c * k.c) * k.inv_2c;
    let h2 = (da - sx) * (da + sx);
    if h2.is_nan() || h2 < 0.0 {
        return edge; // the circles miss: the values are not those of one point source
    }
    let sy = -h2.sqrt();
    // The segment S -> C crosses the line of AB at x0 = sx + (cx - sx) (-sy) / (cy - sy); it
    // must lie on the edge. Multiplied out by cy - sy > 0 to avoid the division.
    let den = k.cy - sy;
    let num = sx * den - (k.cx - sx) * sy;
    if num.is_nan() || num < 0.0 || num > k.c * den {
        return edge;
    }
    let t = ((k.cx - sx).powi(2) + (k.cy - sy).powi(2)).sqrt();
    t.min(edge)
}

/// Geodesic distance from the nearest of `sources` to every vertex (see
/// [`GeodesicSolver::distances_from`]).
pub fn geodesic_from(mesh: &TriMesh, sources: &[u32]) -> Vec<f64> {
    GeodesicSolver::new(mesh).distances_from(sources)
}

/// The symmetrised geodesic distance matrix between `points` (see [`GeodesicSolver::matrix`]).
pub fn geodesic_matrix(mesh: &TriMesh, points: &[u32]) -> Vec<f64> {
    GeodesicSolver::new(mesh).matrix(points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{grid, icosphere, tetrahedron};
    use crate::trimesh::{dot, norm, sub};

    #[test]
    fn single_triangle_point_source_is_exact() {
        // Source at A; B is reached by its edge; C through the triangle equals its edge too.
        // The interesting value is on the fourth vertex, reached only through triangle (A', B, C)
        // where the straight path from the source crosses edge BC.
        let m = TriMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, -0.2, 0.0],
                [0.9, 0.5, 0.0],
                [2.0, 0.3, 0.0],
            ],
            vec![[0, 1, 2], [1, 3, 2]],
        )
        .unwrap();
        let d = geodesic_from(&m, &[0]);
        let exact = norm([2.0, 0.3, 0.0]);
        assert!((d[3] - exact).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn tetrahedron_edges_and_unreachable() {
        let mut m = tetrahedron();
        m.positions.push([9.0, 9.0, 9.0]); // unreferenced
        let d = geodesic_from(&m, &[0]);
        assert_eq!(d[0], 0.0);
        for dv in &d[1..4] {
            assert!((dv - 1.0).abs() < 1e-12);
        }
        assert!(d[4].is_infinite());
        assert!(geodesic_from(&m, &[]).iter().all(|x| x.is_infinite()));
    }

    #[test]
    fn flat_grid_matches_euclidean() {
        let m = grid(40, 40, 1.0, 1.0);
        let src = 20 * 41 + 20; // the centre vertex
        let d = geodesic_from(&m, &[src as u32]);
        let c = m.positions[src];
        let mut worst: f64 = 0.0;
        for (v, p) in m.positions.iter().enumerate() {
            let e = norm(sub(*p, c));
            if e > 0.3 {
                worst = worst.max((d[v] - e).abs() / e);
            }
        }
        // The point-source update is exact on flat meshes.
        assert!(worst < 1e-9, "worst relative error {worst}");
    }

    #[test]
    fn jittered_flat_mesh_with_obtuse_triangles_is_close_to_euclidean() {
        use rand::{Rng, SeedableRng};
        let mut m = grid(30, 30, 1.0, 1.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let h = 1.0 / 30.0;
        for p in &mut m.positions {
            p[0] += rng.random_range(-0.35..0.35) * h;
            p[1] += rng.random_range(-0.35..0.35) * h;
        }
        let mut obtuse = 0;
        for f in 0..m.num_faces() {
            let [a, b, c] = m.corners(f);
            for (x, y, z) in [(a, b, c), (b, c, a), (c, a, b)] {
                if dot(sub(y, x), sub(z, x)) < 0.0 {
                    obtuse += 1;
                }
            }
        }
        assert!(obtuse > 100, "the test needs obtuse triangles ({obtuse})");
        let src = 15 * 31 + 15;
        let d = geodesic_from(&m, &[src as u32]);
        let c = m.positions[src];
        let mut worst: f64 = 0.0;
        for (v, p) in m.positions.iter().enumerate() {
            let e = norm(sub(*p, c));
            assert!(
                d[v] >= e * (1.0 - 1e-9),
                "shorter than a straight line at {v}"
            );
            if e > 0.3 {
                worst = worst.max((d[v] - e) / e);
            }
        }
        assert!(worst < 0.02, "worst relative error {worst}");
    }

    #[test]
    fn icosphere_matches_great_circle() {
        let m = icosphere(4);
        let s = GeodesicSolver::new(&m);
        let mut worst: f64 = 0.0;
        for src in [0u32, 100, 2000] {
            let d = s.distances_from(&[src]);
            let c = m.positions[src as usize];
            for (v, p) in m.positions.iter().enumerate() {
                let g = dot(*p, c).clamp(-1.0, 1.0).acos();
                if g > 0.3 {
                    worst = worst.max((d[v] - g).abs() / g);
                }
            }
        }
        assert!(worst < 0.02, "worst relative error {worst}");
    }

    #[test]
    fn matrix_is_symmetric_and_matches_single_solves() {
        let m = icosphere(2);
        let pts = [0u32, 5, 17, 99, 150];
        let s = GeodesicSolver::new(&m);
        let d = s.matrix(&pts);
        let n = pts.len();
        for i in 0..n {
            assert_eq!(d[i * n + i], 0.0);
            let row = s.distances_from(&[pts[i]]);
            for j in 0..n {
                assert_eq!(d[i * n + j], d[j * n + i]);
                let other = s.distances_from(&[pts[j]])[pts[i] as usize];
                assert!((d[i * n + j] - 0.5 * (row[pts[j] as usize] + other)).abs() < 1e-12);
            }
        }
        assert_eq!(geodesic_matrix(&m, &pts), d);
    }
}
