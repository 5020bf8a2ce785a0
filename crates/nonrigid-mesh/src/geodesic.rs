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
//! The triangle frames are built once in [`GeodesicSolver::new`], stored per vertex as one
//! 64-byte record per incident triangle (edge lengths, the angle's cosine and sine), with the
//! vertices renumbered in breadth-first order for locality, so the many solves of a geodesic
//! distance matrix share them and recompute no geometry. The front is a 4-ary indexed heap
//! with decrease-key; a newly reached vertex's records are prefetched, as they are read when it
//! is popped and a large mesh's records do not fit the L2 cache. Per-solve buffers are reused
//! per thread (`benches/geodesic.rs`; figures in `docs/benchmarks.md`).
//! [`GeodesicSolver::matrix`] runs one solve per point in parallel (rayon) and stops each solve
//! once all requested points are final. Hand-written: no maintained Rust crate offers fast
//! marching on triangle meshes.

use crate::trimesh::{cross, dot, norm, sub};
use crate::TriMesh;
use rayon::prelude::*;

/// One triangle `A, B, C` seen from its corner `A`: what `A` does to `B` and `C` when it
/// becomes final. Stored per `A`, contiguously (64 bytes, one cache line), so a pop reads one
/// block of memory and no geometry is recomputed during a solve. Updating `C` over the edge
/// `AB` uses the frame `A = (0, 0)`, `B = (|AB|, 0)`, `C = |AC| (cos a, sin a)`; updating `B`
/// over `AC` is the same with `B` and `C` swapped, so both share the angle `a` at `A`.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Corner {
    b: u32,
    c: u32,
    /// `|AB|`, `|AC|`, `|BC|`.
    lab: f64,
    lac: f64,
    lbc: f64,
    /// Cosine and sine of the angle at `A`.
    cos_a: f64,
    sin_a: f64,
    /// `1 / (2 |AB|)` and `1 / (2 |AC|)`; NaN when the triangle is too thin for a 2-D update
    /// of `C` (resp. `B`), which then only gets edge updates.
    inv_2ab: f64,
    inv_2ac: f64,
}

impl Corner {
    /// The record of corner `pa` in triangle `pa, pb, pc` (vertex indices `b`, `c`).
    fn new(b: u32, c: u32, pa: [f64; 3], pb: [f64; 3], pc: [f64; 3]) -> Self {
        let (u, v) = (sub(pb, pa), sub(pc, pa));
        let (lab, lac, lbc) = (norm(u), norm(v), norm(sub(pc, pb)));
        // From the vectors rather than the law of cosines: exact for thin angles.
        let (cos_a, sin_a) = (dot(u, v) / (lab * lac), norm(cross(u, v)) / (lab * lac));
        let big = lab.max(lac).max(lbc).powi(2);
        // Thin triangles give an ill-posed frame (height over the edge ~ 0).
        let inv = |base: f64, side: f64| {
            let h2 = (side * sin_a).powi(2);
            if base > 0.0 && h2 > 1e-12 * big && h2.is_finite() && cos_a.is_finite() {
                0.5 / base
            } else {
                f64::NAN
            }
        };
        Corner {
            b,
            c,
            lab,
            lac,
            lbc,
            cos_a,
            sin_a,
            inv_2ab: inv(lab, lac),
            inv_2ac: inv(lac, lab),
        }
    }
}

/// A fast-marching geodesic distance solver with the mesh's adjacency precomputed.
#[derive(Debug, Clone)]
pub struct GeodesicSolver {
    num_vertices: usize,
    longest_edge: f64,
    /// `rank[v]` is the internal index of mesh vertex `v`: vertices are renumbered in
    /// breadth-first order so that the front's neighbours, and their records, lie close in
    /// memory. Everything below is in internal numbering.
    rank: Vec<u32>,
    /// Connected component of each vertex (internal numbering), numbered from 0.
    component: Vec<u32>,
    /// The corners of vertex `v` are `corners[corner_offsets[v]..corner_offsets[v + 1]]`.
    corner_offsets: Vec<u32>,
    corners: Vec<Corner>,
}

/// A 4-ary min-heap of vertices keyed by tentative distance, with decrease-key: each vertex is
/// in it at most once, so it stays as small as the front (lazy deletion made pops a third of the
/// run time).
#[derive(Debug, Default)]
struct IndexedHeap {
    items: Vec<(f64, u32)>,
    /// Index of each vertex in `items`, or `NONE`.
    pos: Vec<u32>,
}

const NONE: u32 = u32::MAX;

/// Children per heap node: a 4-ary heap is half as deep as a binary one, and its four
/// children share a cache line, so pops (the costly operation) touch fewer lines.
const ARITY: usize = 4;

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
            let parent = (i - 1) / ARITY;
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
            let l = ARITY * i + 1;
            if l >= n {
                break;
            }
            let key = |j: usize| self.items[j].0;
            let c = if l + 3 < n {
                // All four children: a two-round tournament, whose first round is two
                // independent comparisons (a scan is one dependent chain).
                let lo = if key(l + 1) < key(l) { l + 1 } else { l };
                let hi = if key(l + 3) < key(l + 2) {
                    l + 3
                } else {
                    l + 2
                };
                if key(hi) < key(lo) {
                    hi
                } else {
                    lo
                }
            } else {
                let mut c = l;
                for j in l + 1..n {
                    if key(j) < key(c) {
                        c = j;
                    }
                }
                c
            };
            // Bottom-up (Wegener): the moved item, the former last leaf, nearly always
            // belongs near the bottom again, so walk the hole down without comparing it and
            // sift it up from there.
            self.items[i] = self.items[c];
            self.pos[self.items[i].1 as usize] = i as u32;
            i = c;
        }
        self.items[i] = item;
        self.sift_up(i);
    }
}

/// The points a matrix solve must wait for: vertex `v` is needed by the solve of sweep rank
/// `k` when `key[v] > k + 1` (`key[v]` is one more than the highest rank of a point at `v`,
/// 0 for no point), and `count[k]` is how many vertices that is.
#[derive(Debug)]
struct Targets {
    key: Vec<u32>,
    count: Vec<usize>,
}

impl Targets {
    /// The targets of `points` (internal numbering) with sweep ranks `rank`.
    fn new(n: usize, points: &[u32], rank: &[u32]) -> Self {
        let mut key = vec![0u32; n];
        for (&p, &r) in points.iter().zip(rank) {
            key[p as usize] = key[p as usize].max(r + 1);
        }
        // count[k] = #{v : key[v] > k + 1}, a suffix sum over the keys.
        let mut count = vec![0usize; points.len() + 1];
        for &k in &key {
            if k > 0 {
                count[k as usize - 1] += 1;
            }
        }
        for k in (0..points.len()).rev() {
            count[k] += count[k + 1];
        }
        count.remove(0);
        Targets { key, count }
    }
}

/// Per-solve buffers, reused across solves on one thread.
#[derive(Debug, Default)]
struct Workspace {
    dist: Vec<f64>,
    alive: Vec<bool>,
    /// Targets already counted as reached (a reopened target is not counted twice).
    seen: Vec<bool>,
    heap: IndexedHeap,
}

impl GeodesicSolver {
    /// Precomputes, for every vertex, the triangle frames it updates its neighbours through.
    pub fn new(mesh: &TriMesh) -> Self {
        let nv = mesh.num_vertices();
        let mut offsets = vec![0u32; nv + 1];
        for t in &mesh.triangles {
            for &v in t {
                offsets[v as usize + 1] += 1;
            }
        }
        for v in 0..nv {
            offsets[v + 1] += offsets[v];
        }
        let mut fill = offsets.clone();
        let mut corners = Vec::with_capacity(3 * mesh.num_faces());
        // Placeholder records, all overwritten below.
        corners.resize(
            3 * mesh.num_faces(),
            Corner::new(0, 0, [0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        );
        let mut longest_edge: f64 = 0.0;
        let p = |v: u32| mesh.positions[v as usize];
        for t in &mesh.triangles {
            for i in 0..3 {
                let (a, b, c) = (t[i], t[(i + 1) % 3], t[(i + 2) % 3]);
                let k = Corner::new(b, c, p(a), p(b), p(c));
                for l in [k.lab, k.lac] {
                    if l.is_finite() {
                        longest_edge = longest_edge.max(l);
                    }
                }
                corners[fill[a as usize] as usize] = k;
                fill[a as usize] += 1;
            }
        }
        let (order, component) = breadth_first_order(&offsets, &corners);
        let mut rank = vec![0u32; nv];
        for (i, &v) in order.iter().enumerate() {
            rank[v as usize] = i as u32;
        }
        let mut new_offsets = Vec::with_capacity(nv + 1);
        new_offsets.push(0u32);
        let mut new_corners = Vec::with_capacity(corners.len());
        for &v in &order {
            let (s, e) = (
                offsets[v as usize] as usize,
                offsets[v as usize + 1] as usize,
            );
            new_corners.extend(corners[s..e].iter().map(|k| Corner {
                b: rank[k.b as usize],
                c: rank[k.c as usize],
                ..*k
            }));
            new_offsets.push(new_corners.len() as u32);
        }
        GeodesicSolver {
            num_vertices: nv,
            longest_edge,
            rank,
            component,
            corner_offsets: new_offsets,
            corners: new_corners,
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
        let internal: Vec<u32> = sources.iter().map(|&s| self.rank[s as usize]).collect();
        self.solve(&internal, None, &mut ws);
        self.rank.iter().map(|&r| ws.dist[r as usize]).collect()
    }

    /// The geodesic distance matrix between `points`, `points.len()^2` row-major and symmetric,
    /// from one solve per point, in parallel; infinite between points of different components.
    ///
    /// Each pair comes from one solve only, which lets most solves stop early: the points are
    /// put in a sweep order, and the solve from the point of sweep rank `k` stops once the
    /// points of higher rank in its component are final; entry `(i, j)` is the value of the
    /// solve from whichever of `p_i`, `p_j` comes first in the sweep. In the component with the
    /// most points, the sweep is by increasing `d(o1, p) - d(o2, p)`, where `o1` is the point
    /// farthest from that component's first point and `o2` the point farthest from `o1` (three
    /// extra solves); the other components follow one after another, their points by index.
    /// On a sphere this needs 5/6 of the marching of running every solve to all points. The two estimates of a pair
    /// differ by the scheme's asymmetry (well under its 1-2% error), so using one is no less
    /// accurate than averaging them.
    ///
    /// # Panics
    /// If a point index is out of range.
    pub fn matrix(&self, points: &[u32]) -> Vec<f64> {
        let m = points.len();
        if m == 0 {
            return Vec::new();
        }
        let internal: Vec<u32> = points.iter().map(|&p| self.rank[p as usize]).collect();
        let comp = |i: usize| self.component[internal[i] as usize];
        let mut per_component = std::collections::BTreeMap::<u32, usize>::new();
        for i in 0..m {
            *per_component.entry(comp(i)).or_default() += 1;
        }
        // The largest component, the lowest id among equals.
        let main = per_component
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            .map_or(0, |(&c, _)| c);
        let first_in_main = (0..m).find(|&i| comp(i) == main).unwrap_or(0);
        let mut ws = Workspace::default();
        // Every point at the last rank, so that a solve of rank 0 waits for all of them (in
        // its component).
        let all = Targets::new(self.num_vertices, &internal, &vec![m as u32 - 1; m]);
        let mut in_main: Vec<u32> = (0..m)
            .filter(|&i| comp(i) == main)
            .map(|i| internal[i])
            .collect();
        in_main.sort_unstable();
        in_main.dedup();
        let needed_all = in_main.len();
        let dist_at = |ws: &Workspace, i: usize| ws.dist[internal[i] as usize];
        // The sweep runs from one extreme point `o1` to another `o2`: by `d(o1, p) - d(o2, p)`.
        // By distance from `o1` alone, a point in the middle of a shape with several limbs
        // would still need the far ends of all the others (measured: 98% of the full
        // marching on a synthetic articulated mesh, against 87% for this key).
        let farthest = |ws: &Workspace| {
            (0..m)
                .filter(|&i| comp(i) == main)
                .max_by(|&a, &b| dist_at(ws, a).total_cmp(&dist_at(ws, b)).then(b.cmp(&a)))
                .unwrap_or(0)
        };
        let full = |i: usize, ws: &mut Workspace| {
            self.solve(&[internal[i]], Some((&all.key, 0, needed_all)), ws);
        };
        full(first_in_main, &mut ws);
        let o1 = farthest(&ws);
        full(o1, &mut ws);
        let from_o1: Vec<f64> = (0..m).map(|i| dist_at(&ws, i)).collect();
        let o2 = farthest(&ws);
        full(o2, &mut ws);
        let key: Vec<f64> = (0..m).map(|i| from_o1[i] - dist_at(&ws, i)).collect();
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_by(|&a, &b| {
            let side = |i: usize| (comp(i) != main, comp(i));
            side(a).cmp(&side(b)).then_with(|| {
                if comp(a) == main {
                    key[a].total_cmp(&key[b])
                } else {
                    std::cmp::Ordering::Equal
                }
                .then(a.cmp(&b))
            })
        });
        let mut sweep_rank = vec![0u32; m];
        for (k, &i) in order.iter().enumerate() {
            sweep_rank[i] = k as u32;
        }
        let targets = Targets::new(self.num_vertices, &internal, &sweep_rank);
        // The components' points are contiguous in the sweep: `end[k]` is one past the last
        // rank in the component of rank `k`.
        let mut end = vec![m; m];
        for k in (0..m - 1).rev() {
            end[k] = if comp(order[k]) == comp(order[k + 1]) {
                end[k + 1]
            } else {
                k + 1
            };
        }
        // Targets of rank `k`: its component's vertices with a point of rank in (k, end[k]).
        let needed = |k: usize| targets.count[k] - targets.count[end[k] - 1];
        // Row `k`: the solve from the point of rank `k`, read at the points of rank > k.
        let read = |ws: &Workspace, k: usize| -> Vec<f64> {
            order[k + 1..].iter().map(|&j| dist_at(ws, j)).collect()
        };
        let rows: Vec<Vec<f64>> = (0..m)
            .into_par_iter()
            .map_init(Workspace::default, |ws, k| {
                let t = (&targets.key[..], k as u32, needed(k));
                self.solve(&[internal[order[k]]], Some(t), ws);
                read(ws, k)
            })
            .collect();
        let mut out = vec![0.0; m * m];
        for (k, row) in rows.iter().enumerate() {
            let i = order[k];
            for (&j, &d) in order[k + 1..].iter().zip(row) {
                out[i * m + j] = d;
                out[j * m + i] = d;
            }
        }
        out
    }

    /// Asks the CPU to fetch the corner records of `v`, which is just reached and will be
    /// popped some hundred pops later: the records of a large mesh do not fit the L2 cache, and
    /// waiting for them at the pop was the largest single cost of a solve.
    #[inline]
    fn prefetch_corners(&self, v: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let (s, e) = (
                self.corner_offsets[v] as usize,
                self.corner_offsets[v + 1] as usize,
            );
            for k in &self.corners[s..e] {
                // SAFETY: a prefetch is only a hint; it never faults and has no effect on
                // program state, and the pointer comes from a live reference.
                unsafe { _mm_prefetch::<_MM_HINT_T0>((k as *const Corner).cast::<i8>()) };
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = v;
    }

    /// Fast marching from `sources`; with `targets = (key, k, needed)`, stops once the
    /// `needed` vertices `v` with `key[v] > k + 1` (see [`Targets`]) that it can reach are
    /// final (the other distances are then only upper bounds).
    fn solve(&self, sources: &[u32], targets: Option<(&[u32], u32, usize)>, ws: &mut Workspace) {
        let n = self.num_vertices;
        ws.dist.clear();
        ws.dist.resize(n, f64::INFINITY);
        ws.alive.clear();
        ws.alive.resize(n, false);
        ws.heap.reset(n);
        let mut remaining = targets.map_or(usize::MAX, |t| t.2);
        if targets.is_some() {
            ws.seen.clear();
            ws.seen.resize(n, false);
        }
        let mut farthest_target: f64 = 0.0;
        for &s in sources {
            ws.dist[s as usize] = 0.0;
            ws.heap.push_or_decrease(s, 0.0);
        }
        let (dist, alive, seen) = (&mut ws.dist, &mut ws.alive, &mut ws.seen);
        let heap = &mut ws.heap;
        while let Some((d, v)) = heap.pop() {
            let vi = v as usize;
            // Every target has been reached and nothing left can improve one: values only
            // decrease, and an update is at least `min(T_A, T_B) - |AC|` (triangle inequality).
            if remaining == 0 && d > farthest_target + self.longest_edge {
                break;
            }
            alive[vi] = true;
            if let Some((key, k, _)) = targets {
                if key[vi] > k + 1 {
                    if !seen[vi] {
                        seen[vi] = true;
                        remaining -= 1;
                    }
                    farthest_target = farthest_target.max(d);
                }
            }
            let (s, e) = (
                self.corner_offsets[vi] as usize,
                self.corner_offsets[vi + 1] as usize,
            );
            for k in &self.corners[s..e] {
                let (b, c) = (k.b as usize, k.c as usize);
                // Only an obtuse corner can be improved after it is final: elsewhere the
                // update from two later-final vertices is no shorter.
                if !alive[c] || k.lac * k.lac + k.lbc * k.lbc < k.lab * k.lab {
                    let db = if alive[b] { dist[b] } else { f64::INFINITY };
                    let (cx, cy) = (k.lac * k.cos_a, k.lac * k.sin_a);
                    let cand = update(d, db, k.lab, k.inv_2ab, cx, cy, k.lac, k.lbc);
                    if dist[c] == f64::INFINITY {
                        self.prefetch_corners(c);
                    }
                    relax(heap, dist, alive, c, cand);
                }
                if !alive[b] || k.lab * k.lab + k.lbc * k.lbc < k.lac * k.lac {
                    let dc = if alive[c] { dist[c] } else { f64::INFINITY };
                    let (cx, cy) = (k.lab * k.cos_a, k.lab * k.sin_a);
                    let cand = update(d, dc, k.lac, k.inv_2ac, cx, cy, k.lab, k.lbc);
                    if dist[b] == f64::INFINITY {
                        self.prefetch_corners(b);
                    }
                    relax(heap, dist, alive, b, cand);
                }
            }
        }
    }
}

/// The vertices in breadth-first order over the corner records (`offsets`, `corners` as in
/// [`GeodesicSolver`]), one component after another: a cheap bandwidth-reducing order
/// (Cuthill-McKee without the degree sort); returned with the component of each vertex, in
/// the new numbering.
fn breadth_first_order(offsets: &[u32], corners: &[Corner]) -> (Vec<u32>, Vec<u32>) {
    let nv = offsets.len() - 1;
    let mut seen = vec![false; nv];
    let mut order = Vec::with_capacity(nv);
    // Component of each vertex in the new numbering (components are contiguous in it).
    let mut component = Vec::with_capacity(nv);
    for root in 0..nv {
        if seen[root] {
            continue;
        }
        let id = component.last().map_or(0, |&c: &u32| c + 1);
        seen[root] = true;
        let mut head = order.len();
        order.push(root as u32);
        while head < order.len() {
            let v = order[head] as usize;
            head += 1;
            component.push(id);
            for k in &corners[offsets[v] as usize..offsets[v + 1] as usize] {
                for w in [k.b, k.c] {
                    if !seen[w as usize] {
                        seen[w as usize] = true;
                        order.push(w);
                    }
                }
            }
        }
    }
    (order, component)
}

/// Lowers `v` to `cand` if that is better. A final vertex is reopened when a triangle whose
/// corners became final after it gives a clearly shorter path (obtuse triangles), so the
/// result is the fixed point of the updates rather than an early edge path.
#[inline]
fn relax(heap: &mut IndexedHeap, dist: &mut [f64], alive: &mut [bool], v: usize, cand: f64) {
    let better = if alive[v] {
        cand < dist[v] * (1.0 - REOPEN_TOLERANCE)
    } else {
        cand < dist[v]
    };
    if better {
        dist[v] = cand;
        alive[v] = false;
        heap.push_or_decrease(v as u32, cand);
    }
}

/// Relative improvement for which a final vertex is reopened; small enough to matter, large
/// enough that round-off cannot cycle.
const REOPEN_TOLERANCE: f64 = 1e-9;

/// The candidate distance of `C` from final distances `da`, `db` at `A`, `B` (infinite when
/// not final), in the frame `A = (0, 0)`, `B = (c, 0)`, `C = (cx, cy)` with `|AC| = la`,
/// `|BC| = lb` and `inv_2c = 1 / (2 c)` (NaN for a thin triangle): the distance to the virtual
/// point source consistent with `da` and `db` when the straight path from it to `C` crosses
/// the edge `AB`, else the better edge path.
#[allow(clippy::too_many_arguments)] // the fields of a `Corner` seen from one side
#[inline]
fn update(da: f64, db: f64, c: f64, inv_2c: f64, cx: f64, cy: f64, la: f64, lb: f64) -> f64 {
    let edge = (da + la).min(db + lb);
    // Branch-free: whether `B` is final and the triangle usable is unpredictable, and a
    // mispredicted branch costs more than the two square roots. An infinite `db` or a NaN
    // `inv_2c` makes `h2` infinite-negative or NaN, which fails the test below.
    // The source S is where the circles |SA| = da and |SB| = db meet, on the far side of AB.
    let sx = ((da - db) * (da + db) + c * c) * inv_2c;
    let h2 = (da - sx) * (da + sx);
    let sy = -h2.max(0.0).sqrt();
    // The segment S -> C crosses the line of AB at x0 = sx + (cx - sx) (-sy) / (cy - sy); it
    // must lie on the edge. Multiplied out by cy - sy > 0 to avoid the division.
    let den = cy - sy;
    let num = sx * den - (cx - sx) * sy;
    let t = ((cx - sx) * (cx - sx) + (cy - sy) * (cy - sy)).sqrt();
    // Comparisons with NaN are false: circles that miss, or a path beside the edge, give the
    // edge paths.
    let ok = (h2 >= 0.0) & (num >= 0.0) & (num <= c * den);
    if ok {
        t.min(edge)
    } else {
        edge
    }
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
    fn vertex_order_does_not_change_distances() {
        // The solver renumbers vertices internally; a relabelled mesh must give the same
        // distances at the relabelled vertices (up to round-off from the heap's tie order).
        use rand::seq::SliceRandom;
        use rand::SeedableRng;
        let m = icosphere(3);
        let n = m.num_vertices();
        let mut perm: Vec<u32> = (0..n as u32).collect(); // new index -> old index
        perm.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
        let mut inv = vec![0u32; n];
        for (new, &old) in perm.iter().enumerate() {
            inv[old as usize] = new as u32;
        }
        let positions = perm.iter().map(|&o| m.positions[o as usize]).collect();
        let triangles = m
            .triangles
            .iter()
            .map(|t| t.map(|v| inv[v as usize]))
            .collect();
        let p = TriMesh::new(positions, triangles).unwrap();
        let (d, dp) = (geodesic_from(&m, &[5]), geodesic_from(&p, &[inv[5]]));
        for v in 0..n {
            assert!((d[v] - dp[inv[v] as usize]).abs() < 1e-12, "vertex {v}");
        }
    }

    #[test]
    fn matrix_is_symmetric_and_matches_single_solves() {
        // Each pair is the full solve from the endpoint earlier in the sweep from o1 to o2,
        // ties by index: the early stops lose nothing.
        let m = icosphere(2);
        let pts = [0u32, 5, 17, 99, 150, 17];
        let s = GeodesicSolver::new(&m);
        let d = s.matrix(&pts);
        let n = pts.len();
        let rows: Vec<Vec<f64>> = pts.iter().map(|&p| s.distances_from(&[p])).collect();
        let farthest = |r: usize| {
            (0..n)
                .max_by(|&a, &b| {
                    let (da, db) = (rows[r][pts[a] as usize], rows[r][pts[b] as usize]);
                    da.total_cmp(&db).then(b.cmp(&a))
                })
                .unwrap()
        };
        let o1 = farthest(0);
        let o2 = farthest(o1);
        let key = |i: usize| (rows[o1][pts[i] as usize] - rows[o2][pts[i] as usize], i);
        let mut asymmetric = 0;
        for i in 0..n {
            assert_eq!(d[i * n + i], 0.0);
            for j in 0..n {
                assert_eq!(d[i * n + j], d[j * n + i]);
                if i == j {
                    continue;
                }
                let first = if key(i) < key(j) { i } else { j };
                let other = i + j - first;
                let want = rows[first][pts[other] as usize];
                assert!((d[i * n + j] - want).abs() < 1e-12, "pair {i} {j}");
                if (rows[i][pts[j] as usize] - rows[j][pts[i] as usize]).abs() > 1e-12 {
                    asymmetric += 1;
                }
            }
        }
        // The pairs' two estimates differ, so the test does tell which solve was used.
        assert!(asymmetric > 0);
        // Points 2 and 5 are the same vertex.
        assert_eq!(d[2 * n + 5], 0.0);
        assert_eq!(geodesic_matrix(&m, &pts), d);
        assert_eq!(s.matrix(&[]), Vec::<f64>::new());
        assert_eq!(s.matrix(&[7]), vec![0.0]);
    }

    #[test]
    fn matrix_over_two_components() {
        // A small sphere first (fewer points), then a larger one shifted away: the pairs
        // across are infinite, those within each are full single solves.
        let (a, b) = (icosphere(1), icosphere(2));
        let na = a.num_vertices() as u32;
        let mut positions = a.positions.clone();
        positions.extend(b.positions.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
        let mut triangles = a.triangles.clone();
        triangles.extend(b.triangles.iter().map(|t| t.map(|v| v + na)));
        let m = TriMesh::new(positions, triangles).unwrap();
        let pts = [3u32, na + 1, 9, na + 40, na + 100, na + 7];
        let s = GeodesicSolver::new(&m);
        let d = s.matrix(&pts);
        let n = pts.len();
        for i in 0..n {
            let row = s.distances_from(&[pts[i]]);
            for j in 0..n {
                let same = (pts[i] < na) == (pts[j] < na);
                let dij = d[i * n + j];
                assert_eq!(dij, d[j * n + i]);
                if !same {
                    assert!(dij.is_infinite());
                } else {
                    let other = s.distances_from(&[pts[j]])[pts[i] as usize];
                    let (lo, hi) = (
                        row[pts[j] as usize].min(other),
                        row[pts[j] as usize].max(other),
                    );
                    assert!(dij >= lo - 1e-12 && dij <= hi + 1e-12, "pair {i} {j}");
                    assert!(dij.is_finite());
                }
            }
        }
    }
}
