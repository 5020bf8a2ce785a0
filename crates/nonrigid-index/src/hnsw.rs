//! A hierarchical navigable small world graph (Malkov and Yashunin, "Efficient and robust
//! approximate nearest neighbor search using hierarchical navigable small world graphs",
//! IEEE TPAMI 2020), built in parallel and yet deterministically.
//!
//! The graph is the paper's: node `i` lives on layers `0..=level(i)`, with
//! `level = floor(-ln U * mL)`, `mL = 1 / ln M`, `U` drawn from ChaCha8 with the seed; search
//! descends greedily through the upper layers and runs the beam search of the paper's
//! Algorithm 2 (width `ef`) on layer 0; links are chosen by the neighbour-selection heuristic
//! of Algorithm 4 (a candidate is kept when it is closer to the new node than to every link
//! kept so far), at most `M` per node on the upper layers and `2M` on layer 0.
//!
//! Why not a crate: the HNSW crates build either on one thread (instant-distance took 100 s
//! for 20,000 50-D points, so hours for a million) or in parallel with an insertion order set
//! by thread timing, so the same descriptors give a different graph each time. Here nodes are
//! inserted in batches: every node of a batch searches the graph as it stood before the batch
//! (in parallel, read-only) and also sees the other nodes of its batch by exact distance; its
//! links are then set, and the reverse links are merged per target node in id order and
//! pruned by the same heuristic. Every step is a pure function of the data, the seed and the
//! batch boundaries (which depend only on the node count), so the graph's bytes do not depend
//! on the number of threads or on timing. Batches start at one node and grow with the graph
//! (an eighth of it, at most 512), so the early graph, which every later search goes through,
//! is built almost one node at a time.
//!
//! Distances: squared L2, L1, or for cosine `1 - a.b / (|a| |b|)`; each is accumulated in
//! eight fixed lanes, so it vectorises and its rounding does not depend on the machine.

use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// "No link" in a fixed-size link list.
const NONE: u32 = u32::MAX;
/// The highest layer a node may get.
const MAX_LEVEL: u8 = 16;
/// The largest insertion batch.
const MAX_BATCH: usize = 512;

/// The metric a graph is built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Metric {
    /// Squared Euclidean distance (ranks as L2).
    SquaredL2,
    /// Sum of absolute differences.
    L1,
    /// `1 - cos`, on rows scaled by their stored inverse norms.
    Cosine,
}

/// Rows the graph is built over, row `i` at `data[i * dim..(i + 1) * dim]`.
#[derive(Clone, Copy)]
pub struct Rows<'a> {
    /// The values, row after row.
    pub data: &'a [f32],
    /// The number of values per row.
    pub dim: usize,
}

impl<'a> Rows<'a> {
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn row(&self, i: u32) -> &'a [f32] {
        let i = i as usize;
        &self.data[i * self.dim..(i + 1) * self.dim]
    }
}

/// Build and search parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HnswParams {
    /// Links per node on the upper layers (`2 m` on layer 0).
    pub m: usize,
    /// Beam width while building.
    pub ef_construction: usize,
    /// Seed of the level draw.
    pub seed: u64,
}

/// The graph: levels and links; the rows themselves stay with the caller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hnsw {
    /// The metric it was built for.
    pub metric: Metric,
    /// The parameters it was built with.
    pub params: HnswParams,
    n: u32,
    dim: u32,
    entry: u32,
    levels: Vec<u8>,
    /// Layer 0: `2 m` slots per node, unused ones [`NONE`].
    layer0: Vec<u32>,
    /// For a node of level `L >= 1`, the start of its `L * m` upper slots in `upper`
    /// (layer `l` at `start + (l - 1) * m`); [`NONE`] for level 0.
    upper_start: Vec<u32>,
    upper: Vec<u32>,
    /// `1 / |row|` per row for [`Metric::Cosine`] (0 for a zero row); empty otherwise.
    inv_norms: Vec<f32>,
}

/// A (distance, node) pair ordered by distance, then node id (so ties are deterministic).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Near {
    d: f32,
    id: u32,
}

impl Eq for Near {}
impl PartialOrd for Near {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Near {
    fn cmp(&self, o: &Self) -> Ordering {
        self.d.total_cmp(&o.d).then(self.id.cmp(&o.id))
    }
}

/// Visited marks by generation, so clearing is O(1).
struct Visited {
    mark: Vec<u32>,
    gen: u32,
}

impl Visited {
    fn new(n: usize) -> Self {
        Visited {
            mark: vec![0; n],
            gen: 0,
        }
    }

    fn clear(&mut self) {
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.gen = 1;
        }
    }

    /// Marks `i`; true when it was not marked yet.
    fn insert(&mut self, i: u32) -> bool {
        let m = &mut self.mark[i as usize];
        if *m == self.gen {
            false
        } else {
            *m = self.gen;
            true
        }
    }
}

thread_local! {
    /// Each thread's visited marks for queries (allocating a million marks per query would
    /// cost more than the search).
    static QUERY_VISITED: std::cell::RefCell<Visited> =
        std::cell::RefCell::new(Visited::new(0));
}

/// `sum f(a_i, b_i)` over eight fixed lanes.
#[inline(always)]
fn lanes(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f32) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += f(x[l], y[l]);
        }
    }
    for (l, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[l] += f(*x, *y);
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

/// A query prepared for one graph: its values and, for cosine, its inverse norm.
struct Query<'q> {
    v: &'q [f32],
    inv_norm: f32,
}

impl Hnsw {
    /// The number of nodes.
    pub fn len(&self) -> usize {
        self.n as usize
    }

    /// Whether the graph has no node.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    fn m0(&self) -> usize {
        2 * self.params.m
    }

    fn inv_norm(v: &[f32]) -> f32 {
        let n = lanes(v, v, |a, b| a * b).sqrt();
        if n > 0.0 {
            1.0 / n
        } else {
            0.0
        }
    }

    fn query<'q>(&self, v: &'q [f32]) -> Query<'q> {
        let inv_norm = match self.metric {
            Metric::Cosine => Hnsw::inv_norm(v),
            _ => 1.0,
        };
        Query { v, inv_norm }
    }

    /// Node `i` as a query (its stored norm for cosine).
    fn node<'q>(&self, rows: Rows<'q>, i: u32) -> Query<'q> {
        let inv_norm = match self.metric {
            Metric::Cosine => self.inv_norms[i as usize],
            _ => 1.0,
        };
        Query {
            v: rows.row(i),
            inv_norm,
        }
    }

    #[inline(always)]
    fn dist(&self, q: &Query<'_>, rows: Rows<'_>, i: u32) -> f32 {
        let r = rows.row(i);
        match self.metric {
            Metric::SquaredL2 => lanes(q.v, r, |a, b| (a - b) * (a - b)),
            Metric::L1 => lanes(q.v, r, |a, b| (a - b).abs()),
            Metric::Cosine => {
                1.0 - lanes(q.v, r, |a, b| a * b) * q.inv_norm * self.inv_norms[i as usize]
            }
        }
    }

    fn links(&self, i: u32, layer: u8) -> &[u32] {
        let list = if layer == 0 {
            let m0 = self.m0();
            &self.layer0[i as usize * m0..(i as usize + 1) * m0]
        } else {
            let m = self.params.m;
            let s = self.upper_start[i as usize] as usize + (layer as usize - 1) * m;
            &self.upper[s..s + m]
        };
        let used = list.iter().position(|&x| x == NONE).unwrap_or(list.len());
        &list[..used]
    }

    fn set_links(&mut self, i: u32, layer: u8, new: &[u32]) {
        let list = if layer == 0 {
            let m0 = self.m0();
            &mut self.layer0[i as usize * m0..(i as usize + 1) * m0]
        } else {
            let m = self.params.m;
            let s = self.upper_start[i as usize] as usize + (layer as usize - 1) * m;
            &mut self.upper[s..s + m]
        };
        list.fill(NONE);
        list[..new.len()].copy_from_slice(new);
    }

    /// Greedy descent: the nearest node found on `layer` from `start`.
    fn greedy(&self, q: &Query<'_>, rows: Rows<'_>, start: Near, layer: u8) -> Near {
        let mut best = start;
        loop {
            let mut moved = false;
            for &e in self.links(best.id, layer) {
                let c = Near {
                    d: self.dist(q, rows, e),
                    id: e,
                };
                if c < best {
                    best = c;
                    moved = true;
                }
            }
            if !moved {
                return best;
            }
        }
    }

    /// The paper's Algorithm 2 on `layer` from `entry`, beam width `ef`, over nodes below
    /// `limit`: the best `ef` found, nearest first.
    fn beam(
        &self,
        q: &Query<'_>,
        rows: Rows<'_>,
        entry: &[Near],
        layer: u8,
        ef: usize,
        visited: &mut Visited,
    ) -> Vec<Near> {
        visited.clear();
        let mut frontier: BinaryHeap<std::cmp::Reverse<Near>> = BinaryHeap::new();
        let mut best: BinaryHeap<Near> = BinaryHeap::new();
        for &e in entry {
            if visited.insert(e.id) {
                frontier.push(std::cmp::Reverse(e));
                best.push(e);
            }
        }
        while best.len() > ef {
            best.pop();
        }
        while let Some(std::cmp::Reverse(c)) = frontier.pop() {
            if best.len() >= ef && c > *best.peek().expect("non-empty") {
                break;
            }
            for &e in self.links(c.id, layer) {
                if !visited.insert(e) {
                    continue;
                }
                let near = Near {
                    d: self.dist(q, rows, e),
                    id: e,
                };
                if best.len() < ef || near < *best.peek().expect("non-empty") {
                    frontier.push(std::cmp::Reverse(near));
                    best.push(near);
                    if best.len() > ef {
                        best.pop();
                    }
                }
            }
        }
        best.into_sorted_vec()
    }

    /// The paper's Algorithm 4 without extension: from `cands` (nearest first, distances to
    /// the node being linked), keep one when it is closer to the node than to every one kept.
    fn select(&self, rows: Rows<'_>, cands: &[Near], max: usize) -> Vec<u32> {
        let mut kept: Vec<u32> = Vec::with_capacity(max);
        for c in cands {
            if kept.len() >= max {
                break;
            }
            let q = self.node(rows, c.id);
            let ok = kept.iter().all(|&s| self.dist(&q, rows, s) > c.d);
            if ok {
                kept.push(c.id);
            }
        }
        kept
    }

    /// Builds the graph of `rows` (see the module doc).
    pub fn build(rows: Rows<'_>, metric: Metric, params: HnswParams) -> Hnsw {
        use rand::{Rng, SeedableRng};
        use rayon::prelude::*;
        let n = rows.len();
        let m = params.m.max(2);
        let params = HnswParams { m, ..params };
        let ml = 1.0 / (m as f64).ln();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(params.seed);
        let levels: Vec<u8> = (0..n)
            .map(|_| {
                let u: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
                ((-u.ln() * ml).floor() as u64).min(MAX_LEVEL as u64) as u8
            })
            .collect();
        let mut upper_start = vec![NONE; n];
        let mut total = 0usize;
        for (i, &l) in levels.iter().enumerate() {
            if l > 0 {
                upper_start[i] = total as u32;
                total += l as usize * m;
            }
        }
        let inv_norms = match metric {
            Metric::Cosine => (0..n as u32).map(|i| Hnsw::inv_norm(rows.row(i))).collect(),
            _ => Vec::new(),
        };
        let mut g = Hnsw {
            metric,
            params,
            n: n as u32,
            dim: rows.dim as u32,
            entry: 0,
            levels,
            layer0: vec![NONE; n * 2 * m],
            upper_start,
            upper: vec![NONE; total],
            inv_norms,
        };
        if n == 0 {
            return g;
        }
        let pool: std::sync::Mutex<Vec<Visited>> = std::sync::Mutex::new(Vec::new());
        let ef_c = params.ef_construction.max(m);
        let mut done = 1usize;
        while done < n {
            let size = (done / 8).clamp(1, MAX_BATCH).min(n - done);
            let batch: Vec<u32> = (done as u32..(done + size) as u32).collect();
            // Each new node's links from the graph as it stood, plus its batch mates.
            let chosen: Vec<Vec<Vec<u32>>> = batch
                .par_iter()
                .map(|&i| {
                    let mut vis = pool
                        .lock()
                        .map(|mut p| p.pop())
                        .ok()
                        .flatten()
                        .unwrap_or_else(|| Visited::new(n));
                    let out = g.links_for(rows, i, &batch, ef_c, &mut vis);
                    if let Ok(mut p) = pool.lock() {
                        p.push(vis);
                    }
                    out
                })
                .collect();
            // Reverse links, grouped by (layer, target), sources in id order.
            let mut reverse: Vec<(u8, u32, u32)> = Vec::new();
            for (&i, per_layer) in batch.iter().zip(&chosen) {
                for (l, links) in per_layer.iter().enumerate() {
                    g.set_links(i, l as u8, links);
                    reverse.extend(links.iter().map(|&e| (l as u8, e, i)));
                }
            }
            reverse.sort_unstable();
            let groups: Vec<&[(u8, u32, u32)]> =
                reverse.chunk_by(|a, b| a.0 == b.0 && a.1 == b.1).collect();
            let merged: Vec<(u8, u32, Vec<u32>)> = groups
                .par_iter()
                .map(|grp| {
                    let (l, e) = (grp[0].0, grp[0].1);
                    let mut list: Vec<u32> = g.links(e, l).to_vec();
                    for &(_, _, src) in grp.iter() {
                        if !list.contains(&src) && src != e {
                            list.push(src);
                        }
                    }
                    let max = if l == 0 { 2 * m } else { m };
                    if list.len() > max {
                        let q = g.node(rows, e);
                        let mut c: Vec<Near> = list
                            .iter()
                            .map(|&x| Near {
                                d: g.dist(&q, rows, x),
                                id: x,
                            })
                            .collect();
                        c.sort_unstable();
                        list = g.select(rows, &c, max);
                    }
                    (l, e, list)
                })
                .collect();
            for (l, e, list) in merged {
                g.set_links(e, l, &list);
            }
            // The first node of the highest level becomes the entry point.
            for &i in &batch {
                if g.levels[i as usize] > g.levels[g.entry as usize] {
                    g.entry = i;
                }
            }
            done += size;
        }
        g
    }

    /// The links node `i` gets on each of its layers: candidates from a search of the graph
    /// of the nodes before `batch[0]`, plus `batch`'s other nodes on that layer.
    fn links_for(
        &self,
        rows: Rows<'_>,
        i: u32,
        batch: &[u32],
        ef: usize,
        vis: &mut Visited,
    ) -> Vec<Vec<u32>> {
        let m = self.params.m;
        let q = self.node(rows, i);
        let level = self.levels[i as usize];
        let top = self.levels[self.entry as usize];
        let mut out: Vec<Vec<u32>> = vec![Vec::new(); level as usize + 1];
        let mut cur = Near {
            d: self.dist(&q, rows, self.entry),
            id: self.entry,
        };
        let mut l = top;
        while l > level {
            cur = self.greedy(&q, rows, cur, l);
            l -= 1;
        }
        // The other batch nodes that live on `layer`, at their distances to `i`.
        let mates = |layer: u8| {
            batch
                .iter()
                .filter(move |&&b| b != i && self.levels[b as usize] >= layer)
                .map(|&b| Near {
                    d: self.dist(&q, rows, b),
                    id: b,
                })
        };
        let mut entry = vec![cur];
        for layer in (0..=level.min(top)).rev() {
            let found = self.beam(&q, rows, &entry, layer, ef, vis);
            let mut cands = found.clone();
            cands.extend(mates(layer));
            cands.sort_unstable();
            let max = if layer == 0 { 2 * m } else { m };
            out[layer as usize] = self.select(rows, &cands, max);
            entry = found;
        }
        // Layers above the graph's top: only batch mates can be linked there.
        for layer in top.saturating_add(1)..=level {
            let mut cands: Vec<Near> = mates(layer).collect();
            cands.sort_unstable();
            out[layer as usize] = self.select(rows, &cands, m);
        }
        out
    }

    /// The approximate `k` nearest rows to `query` (beam width `ef`, at least `k`), nearest
    /// first, with the graph's distance (squared for L2).
    pub fn search(&self, rows: Rows<'_>, query: &[f32], k: usize, ef: usize) -> Vec<(u32, f32)> {
        if self.n == 0 || k == 0 {
            return Vec::new();
        }
        let q = self.query(query);
        let mut cur = Near {
            d: self.dist(&q, rows, self.entry),
            id: self.entry,
        };
        let mut l = self.levels[self.entry as usize];
        while l > 0 {
            cur = self.greedy(&q, rows, cur, l);
            l -= 1;
        }
        let found = QUERY_VISITED.with(|v| {
            let mut v = v.borrow_mut();
            if v.mark.len() != self.n as usize {
                *v = Visited::new(self.n as usize);
            }
            self.beam(&q, rows, &[cur], 0, ef.max(k), &mut v)
        });
        found.into_iter().take(k).map(|c| (c.id, c.d)).collect()
    }

    /// Checks that the graph is whole and fits `rows` (`n` rows of `dim` values): every link
    /// names a node, every level's slots exist. A graph read from a file is checked before use.
    pub fn check(&self, rows: Rows<'_>) -> Result<(), String> {
        let n = self.n as usize;
        let m = self.params.m;
        if rows.len() != n || (n > 0 && rows.dim != self.dim as usize) {
            return Err(format!(
                "the graph has {n} nodes of {} values; the descriptors are {} rows of {}",
                self.dim,
                rows.len(),
                rows.dim
            ));
        }
        if m < 2 || self.levels.len() != n || self.upper_start.len() != n {
            return Err("the graph's level tables do not match its node count".into());
        }
        if self.layer0.len() != n * 2 * m {
            return Err("the graph's layer 0 does not match its node count".into());
        }
        if n > 0 && self.entry as usize >= n {
            return Err(format!("entry point {} is not a node", self.entry));
        }
        if self.metric == Metric::Cosine && self.inv_norms.len() != n {
            return Err("the graph's norms do not match its node count".into());
        }
        let mut expected = 0usize;
        for i in 0..n {
            let l = self.levels[i];
            if l > MAX_LEVEL {
                return Err(format!("node {i} has level {l} above {MAX_LEVEL}"));
            }
            if n > 0 && l > self.levels[self.entry as usize] {
                return Err(format!("node {i} lies above the entry point"));
            }
            if l > 0 {
                if self.upper_start[i] as usize != expected {
                    return Err(format!("node {i}'s upper links are misplaced"));
                }
                expected += l as usize * m;
            } else if self.upper_start[i] != NONE {
                return Err(format!("node {i} has upper links but level 0"));
            }
        }
        if self.upper.len() != expected {
            return Err("the graph's upper layers do not match its levels".into());
        }
        if let Some(bad) = self
            .layer0
            .iter()
            .chain(&self.upper)
            .find(|&&x| x != NONE && x as usize >= n)
        {
            return Err(format!("a link names node {bad}, beyond the {n} nodes"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random(n: usize, d: usize, seed: u64) -> Vec<f32> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n * d).map(|_| rng.random::<f32>()).collect()
    }

    fn brute(rows: Rows<'_>, g: &Hnsw, q: &[f32], k: usize) -> Vec<u32> {
        let qq = g.query(q);
        let mut all: Vec<Near> = (0..rows.len() as u32)
            .map(|i| Near {
                d: g.dist(&qq, rows, i),
                id: i,
            })
            .collect();
        all.sort_unstable();
        all.iter().take(k).map(|c| c.id).collect()
    }

    fn params(seed: u64) -> HnswParams {
        HnswParams {
            m: 12,
            ef_construction: 64,
            seed,
        }
    }

    #[test]
    fn the_graph_does_not_depend_on_the_thread_count() {
        let data = random(3000, 12, 1);
        let rows = Rows {
            data: &data,
            dim: 12,
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| Hnsw::build(rows, Metric::SquaredL2, params(3)));
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap()
            .install(|| Hnsw::build(rows, Metric::SquaredL2, params(3)));
        assert_eq!(one, three);
        assert_ne!(one, Hnsw::build(rows, Metric::SquaredL2, params(4)));
        one.check(rows).unwrap();
    }

    #[test]
    fn search_finds_the_true_neighbours_for_each_metric() {
        let data = random(4000, 10, 2);
        let rows = Rows {
            data: &data,
            dim: 10,
        };
        for metric in [Metric::SquaredL2, Metric::L1, Metric::Cosine] {
            let g = Hnsw::build(rows, metric, params(5));
            g.check(rows).unwrap();
            let mut hit = 0;
            let queries = random(50, 10, 9);
            for q in queries.chunks(10) {
                let want = brute(rows, &g, q, 10);
                let got: Vec<u32> = g.search(rows, q, 10, 64).iter().map(|h| h.0).collect();
                hit += want.iter().filter(|w| got.contains(w)).count();
            }
            let recall = hit as f64 / 500.0;
            assert!(recall >= 0.95, "{metric:?}: recall@10 {recall}");
            // A member finds itself first.
            let got = g.search(rows, rows.row(1234), 1, 32);
            assert_eq!(got[0].0, 1234, "{metric:?}");
        }
    }

    #[test]
    fn links_are_symmetric_enough_and_within_bounds() {
        let data = random(2000, 6, 3);
        let rows = Rows {
            data: &data,
            dim: 6,
        };
        let g = Hnsw::build(rows, Metric::SquaredL2, params(1));
        // Every node is reachable from the entry point on layer 0.
        let mut seen = vec![false; 2000];
        let mut stack = vec![g.entry];
        seen[g.entry as usize] = true;
        while let Some(i) = stack.pop() {
            for &e in g.links(i, 0) {
                if !seen[e as usize] {
                    seen[e as usize] = true;
                    stack.push(e);
                }
            }
        }
        assert!(seen.iter().all(|&s| s));
        for i in 0..2000u32 {
            assert!(g.links(i, 0).len() <= 24);
            assert!(!g.links(i, 0).contains(&i));
        }
    }

    #[test]
    fn a_damaged_graph_is_refused() {
        let data = random(300, 4, 4);
        let rows = Rows {
            data: &data,
            dim: 4,
        };
        let g = Hnsw::build(rows, Metric::L1, params(2));
        g.check(rows).unwrap();
        let mut bad = g.clone();
        bad.layer0[5] = 10_000;
        assert!(bad.check(rows).unwrap_err().contains("beyond"));
        let mut bad = g.clone();
        bad.entry = 300;
        assert!(bad.check(rows).is_err());
        let short = Rows {
            data: &data[..4 * 299],
            dim: 4,
        };
        assert!(g.check(short).unwrap_err().contains("299 rows"));
        // Empty and tiny inputs.
        let empty = Rows { data: &[], dim: 4 };
        let e = Hnsw::build(empty, Metric::SquaredL2, params(0));
        assert!(e.search(empty, &[0.0; 4], 3, 10).is_empty());
        let one = Rows {
            data: &data[..4],
            dim: 4,
        };
        let g1 = Hnsw::build(one, Metric::SquaredL2, params(0));
        assert_eq!(g1.search(one, &data[..4], 3, 10), vec![(0, 0.0)]);
    }
}
