//! A fill-reducing ordering for the sparse Cholesky factor of a mesh operator: nested dissection
//! by breadth-first level structures (George 1973, "Nested dissection of a regular finite element
//! mesh"; George and Liu 1981, "Computer Solution of Large Sparse Positive Definite Systems",
//! ch. 8, automatic nested dissection).
//!
//! Each connected piece of the graph is cut along one level of a breadth-first search from a
//! pseudo-peripheral vertex (George and Liu's search: restart from a vertex of least degree in the
//! last level until the eccentricity stops growing). The cut is the smallest of the levels that
//! hold the middle 40% of the piece (cumulative counts from 30% to 70%), thinned to those of its
//! vertices that touch the next level, which is all a separator needs. Both sides are ordered
//! first, recursively, and the separator after them, so its fill stays inside the dense trailing
//! block of the factor; pieces of at most [`LEAF`] vertices keep their breadth-first order.
//!
//! Why hand-written, and why this one: faer orders by approximate minimum degree only. On mesh
//! operators of two-dimensional extent, graphs with separators of about `sqrt n` vertices, nested
//! dissection leaves about a sixth fewer factor entries (irregular tori: 388K against 462K at 10K
//! vertices, 2.40M against 2.87M at 50K), and the triangular solves, most of an eigen-solve at
//! 50K vertices, are faster by about as much. METIS's multilevel nested dissection leaves
//! slightly fewer entries (360K, 2.24M) but took about 0.2 s at 50K vertices, as long as the
//! solves it saves. On meshes made of thin parts minimum degree is better (a tube's best order
//! is banded), so the caller keeps whichever leaves fewer entries (`crate::eigen::llt_factor`);
//! the measurements are in `docs/benchmarks.md`.

use std::sync::atomic::{AtomicBool, Ordering};

/// Pieces with at most this many vertices are not cut again.
const LEAF: usize = 8;

/// The cut is taken among the levels between these fractions of the piece's vertices.
const WINDOW: (f64, f64) = (0.3, 0.7);

/// The nested dissection order of the graph whose edges are the off-diagonal entries of the
/// `n x n` pattern `col_ptr`/`row_idx` (compressed columns, either triangle or both):
/// `order[p]` is the vertex eliminated at position `p`. `None` when `abandon` is set before the
/// order is complete (another thread found it not worth finishing).
pub(crate) fn nested_dissection(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
    abandon: &AtomicBool,
) -> Option<Vec<usize>> {
    let graph = Graph::from_pattern(n, col_ptr, row_idx);
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut work = Work::new(n);
    // Each task owns the range `lo..hi` of `order`, which ends up holding its vertices in
    // elimination order: the first side, the second side, then the separator.
    let mut tasks = vec![(0usize, n)];
    while let Some((lo, hi)) = tasks.pop() {
        if abandon.load(Ordering::Relaxed) {
            return None;
        }
        if hi - lo <= LEAF {
            continue;
        }
        work.claim(&order[lo..hi]);
        let component = work.search(&graph, order[lo]);
        if component < hi - lo {
            work.split_components(&graph, &mut order[lo..hi], lo, &mut tasks);
            continue;
        }
        let levels = work.pseudo_peripheral(&graph);
        if let Some((first, second)) = work.dissect(&graph, &levels, &mut order[lo..hi]) {
            tasks.push((lo, lo + first));
            tasks.push((lo + first, lo + first + second));
        }
    }
    Some(order.into_iter().map(|v| v as usize).collect())
}

/// A symmetric adjacency without self-loops, in compressed rows.
struct Graph {
    start: Vec<usize>,
    adj: Vec<u32>,
}

impl Graph {
    fn from_pattern(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Self {
        let mut degree = vec![0usize; n + 1];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                if i != j {
                    degree[i] += 1;
                    degree[j] += 1;
                }
            }
        }
        let mut start = vec![0usize; n + 1];
        for v in 0..n {
            start[v + 1] = start[v] + degree[v];
        }
        let mut fill = start.clone();
        let mut adj = vec![0u32; start[n]];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                if i != j {
                    adj[fill[i]] = j as u32;
                    fill[i] += 1;
                    adj[fill[j]] = i as u32;
                    fill[j] += 1;
                }
            }
        }
        // Both triangles of a symmetric pattern give every edge twice: sort and compact.
        let mut compact = Vec::with_capacity(adj.len() / 2 + n);
        let mut compact_start = Vec::with_capacity(n + 1);
        compact_start.push(0);
        for v in 0..n {
            let row = &mut adj[start[v]..start[v + 1]];
            row.sort_unstable();
            let mut last = None;
            for &u in row.iter() {
                if last != Some(u) {
                    compact.push(u);
                    last = Some(u);
                }
            }
            compact_start.push(compact.len());
        }
        Graph {
            start: compact_start,
            adj: compact,
        }
    }

    fn neighbours(&self, v: u32) -> &[u32] {
        &self.adj[self.start[v as usize]..self.start[v as usize + 1]]
    }

    fn degree(&self, v: u32) -> usize {
        self.start[v as usize + 1] - self.start[v as usize]
    }
}

/// Per-vertex scratch shared by all tasks: which task owns a vertex, which search reached it
/// and at what level, and the search queue.
struct Work {
    owner: Vec<u32>,
    task: u32,
    seen: Vec<u32>,
    search_id: u32,
    level: Vec<u32>,
    queue: Vec<u32>,
}

impl Work {
    fn new(n: usize) -> Self {
        Work {
            owner: vec![0; n],
            task: 0,
            seen: vec![0; n],
            search_id: 0,
            level: vec![0; n],
            queue: Vec::with_capacity(n),
        }
    }

    /// Starts a task on `verts`: searches see only them.
    fn claim(&mut self, verts: &[u32]) {
        self.task += 1;
        for &v in verts {
            self.owner[v as usize] = self.task;
        }
    }

    /// Breadth-first search from `root` inside the current task: fills `queue` in visiting order
    /// and `level`; returns how many vertices it reached.
    fn search(&mut self, graph: &Graph, root: u32) -> usize {
        self.search_id += 1;
        let (task, id) = (self.task, self.search_id);
        self.queue.clear();
        self.queue.push(root);
        self.seen[root as usize] = id;
        self.level[root as usize] = 0;
        let mut head = 0;
        while head < self.queue.len() {
            let v = self.queue[head];
            head += 1;
            let next = self.level[v as usize] + 1;
            for &u in graph.neighbours(v) {
                let ui = u as usize;
                if self.owner[ui] == task && self.seen[ui] != id {
                    self.seen[ui] = id;
                    self.level[ui] = next;
                    self.queue.push(u);
                }
            }
        }
        self.queue.len()
    }

    /// Reorders `verts` (the task's range, starting at position `offset`) component by
    /// component, in search order, and queues every component as a task of its own.
    fn split_components(
        &mut self,
        graph: &Graph,
        verts: &mut [u32],
        offset: usize,
        tasks: &mut Vec<(usize, usize)>,
    ) {
        let mut reordered = Vec::with_capacity(verts.len());
        // Search ids only grow: a vertex reached by one of this call's searches has seen > before.
        let before = self.search_id;
        for &v in verts.iter() {
            if self.seen[v as usize] > before {
                continue;
            }
            let reached = self.search(graph, v);
            let begin = offset + reordered.len();
            reordered.extend_from_slice(&self.queue[..reached]);
            tasks.push((begin, begin + reached));
        }
        verts.copy_from_slice(&reordered);
    }

    /// The level structure of a pseudo-peripheral vertex of the current task's (connected)
    /// vertices, continuing from the last search, which reached all of them: the number of
    /// vertices per level.
    fn pseudo_peripheral(&mut self, graph: &Graph) -> Vec<usize> {
        let mut eccentricity = self.level[*self.queue.last().expect("a root") as usize];
        loop {
            // A vertex of least degree in the last level (the first such in search order).
            let last = self
                .queue
                .iter()
                .rev()
                .take_while(|&&v| self.level[v as usize] == eccentricity);
            let far = last
                .min_by_key(|&&v| graph.degree(v))
                .copied()
                .expect("the last level is not empty");
            self.search(graph, far);
            let reached = self.level[*self.queue.last().expect("a root") as usize];
            if reached <= eccentricity {
                break;
            }
            eccentricity = reached;
        }
        let mut counts = vec![0usize; eccentricity as usize + 1];
        for &v in &self.queue {
            counts[self.level[v as usize] as usize] += 1;
        }
        counts
    }

    /// Cuts the current task's vertices along one level of the last search (`counts` vertices
    /// per level) and writes them into `verts` as first side, second side, separator, each in
    /// search order. Returns the sizes of the two sides, or `None` (order left as searched) when
    /// the piece is too shallow to cut.
    fn dissect(
        &mut self,
        graph: &Graph,
        counts: &[usize],
        verts: &mut [u32],
    ) -> Option<(usize, usize)> {
        let depth = counts.len() - 1;
        if depth < 2 {
            verts.copy_from_slice(&self.queue);
            return None;
        }
        let total = verts.len() as f64;
        let mut cumulative = 0usize;
        let (mut low, mut high, mut median) = (None, None, None);
        for (l, &c) in counts.iter().enumerate() {
            cumulative += c;
            let fraction = cumulative as f64 / total;
            if low.is_none() && fraction >= WINDOW.0 {
                low = Some(l);
            }
            if median.is_none() && fraction >= 0.5 {
                median = Some(l);
            }
            if high.is_none() && fraction >= WINDOW.1 {
                high = Some(l);
            }
        }
        let clamp = |l: Option<usize>| l.unwrap_or(depth).clamp(1, depth - 1);
        let (low, high) = (clamp(low), clamp(high));
        let cut = if low <= high {
            (low..=high).min_by_key(|&l| counts[l]).expect("a level")
        } else {
            clamp(median)
        } as u32;
        let id = self.search_id;
        let (mut first, mut second, mut separator) = (Vec::new(), Vec::new(), Vec::new());
        for &v in &self.queue {
            let level = self.level[v as usize];
            if level > cut {
                second.push(v);
            } else if level == cut
                && graph.neighbours(v).iter().any(|&u| {
                    let ui = u as usize;
                    self.seen[ui] == id && self.level[ui] == cut + 1
                })
            {
                separator.push(v);
            } else {
                first.push(v);
            }
        }
        let (a, b) = (first.len(), second.len());
        verts[..a].copy_from_slice(&first);
        // The second side reversed, so that its first vertex, where its own search starts, is
        // the farthest from the cut (nearly peripheral, like the first side's root).
        second.reverse();
        verts[a..a + b].copy_from_slice(&second);
        verts[a + b..].copy_from_slice(&separator);
        Some((a, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compressed-column pattern (both triangles and the diagonal) of an edge list.
    fn pattern(n: usize, edges: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>) {
        let mut cols = vec![vec![]; n];
        for (j, col) in cols.iter_mut().enumerate() {
            col.push(j);
        }
        for &(a, b) in edges {
            cols[a].push(b);
            cols[b].push(a);
        }
        let mut col_ptr = vec![0];
        let mut row_idx = vec![];
        for mut col in cols {
            col.sort_unstable();
            row_idx.extend(col);
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx)
    }

    fn grid_edges(m: usize) -> Vec<(usize, usize)> {
        let mut edges = vec![];
        for r in 0..m {
            for c in 0..m {
                let v = r * m + c;
                if c + 1 < m {
                    edges.push((v, v + 1));
                }
                if r + 1 < m {
                    edges.push((v, v + m));
                }
                // One diagonal per square: a triangulated grid, as on a mesh.
                if c + 1 < m && r + 1 < m {
                    edges.push((v, v + m + 1));
                }
            }
        }
        edges
    }

    fn dissect_all(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Vec<usize> {
        nested_dissection(n, col_ptr, row_idx, &AtomicBool::new(false)).expect("not abandoned")
    }

    #[test]
    fn an_abandoned_dissection_returns_nothing() {
        let (cp, ri) = pattern(225, &grid_edges(15));
        assert!(nested_dissection(225, &cp, &ri, &AtomicBool::new(true)).is_none());
    }

    fn assert_permutation(order: &[usize], n: usize) {
        assert_eq!(order.len(), n);
        let mut seen = vec![false; n];
        for &v in order {
            assert!(v < n && !seen[v], "vertex {v} out of range or repeated");
            seen[v] = true;
        }
    }

    #[test]
    fn the_order_is_a_permutation_on_awkward_graphs() {
        // Empty, one vertex, isolated vertices, a path, a star, a clique, and two grids apart.
        let star: Vec<_> = (1..40).map(|i| (0, i)).collect();
        let path: Vec<_> = (0..49).map(|i| (i, i + 1)).collect();
        let clique: Vec<_> = (0..12)
            .flat_map(|a| (a + 1..12).map(move |b| (a, b)))
            .collect();
        let mut two_grids = grid_edges(7);
        two_grids.extend(grid_edges(7).iter().map(|&(a, b)| (a + 49, b + 49)));
        let cases: Vec<(usize, Vec<(usize, usize)>)> = vec![
            (0, vec![]),
            (1, vec![]),
            (30, vec![]),
            (50, path),
            (40, star),
            (12, clique),
            (98, two_grids),
        ];
        for (n, edges) in cases {
            let (cp, ri) = pattern(n, &edges);
            assert_permutation(&dissect_all(n, &cp, &ri), n);
        }
    }

    #[test]
    fn a_path_is_cut_in_its_middle_and_each_side_is_ordered_in_one_block() {
        // A path of 31 vertices: every level holds one vertex, so the top cut is the first level
        // of the window, between 30% and 70% of the path from the search's end; the sides are
        // eliminated before it, one after the other.
        let edges: Vec<_> = (0..30).map(|i| (i, i + 1)).collect();
        let (cp, ri) = pattern(31, &edges);
        let order = dissect_all(31, &cp, &ri);
        assert_permutation(&order, 31);
        let top = *order.last().unwrap();
        assert!((9..=21).contains(&top), "top separator {top}");
        let side: Vec<bool> = order[..30].iter().map(|&v| v < top).collect();
        let changes = side.windows(2).filter(|w| w[0] != w[1]).count();
        assert_eq!(changes, 1, "sides interleaved: {order:?}");
    }

    #[test]
    fn separators_split_their_pieces() {
        // Eliminated last, the top separator must disconnect the rest of a triangulated grid.
        let m = 20;
        let edges = grid_edges(m);
        let n = m * m;
        let (cp, ri) = pattern(n, &edges);
        let order = dissect_all(n, &cp, &ri);
        // The separator: the trailing run of vertices whose removal disconnects the grid. Find
        // the smallest suffix whose removal leaves two components, and check it is short
        // (about one grid line, not a band).
        let components_without = |removed: &[usize]| {
            let mut gone = vec![false; n];
            removed.iter().for_each(|&v| gone[v] = true);
            let mut label = vec![usize::MAX; n];
            let mut count = 0;
            for s in 0..n {
                if gone[s] || label[s] != usize::MAX {
                    continue;
                }
                let mut stack = vec![s];
                label[s] = count;
                while let Some(v) = stack.pop() {
                    for &(a, b) in &edges {
                        for (x, y) in [(a, b), (b, a)] {
                            if x == v && !gone[y] && label[y] == usize::MAX {
                                label[y] = count;
                                stack.push(y);
                            }
                        }
                    }
                }
                count += 1;
            }
            count
        };
        let cut = (1..n)
            .find(|&s| components_without(&order[n - s..]) >= 2)
            .expect("some suffix separates");
        assert!(
            cut <= 2 * m,
            "top separator of {cut} vertices on a {m} x {m} grid"
        );
    }

    #[test]
    fn dissection_leaves_fewer_entries_than_minimum_degree_on_a_triangulated_torus() {
        // A 100 x 100 periodic triangulated grid (a torus of 10,000 vertices, the kind of
        // surface nested dissection is for): the factor's entries under faer's minimum degree
        // ordering and under this one, counted by faer's simplicial symbolic analysis.
        use faer::sparse::linalg::cholesky::{
            factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
        };
        use faer::sparse::linalg::SupernodalThreshold;
        let m = 100;
        let n = m * m;
        let mut edges = vec![];
        for r in 0..m {
            for c in 0..m {
                let v = r * m + c;
                let right = r * m + (c + 1) % m;
                let down = ((r + 1) % m) * m + c;
                let diagonal = ((r + 1) % m) * m + (c + 1) % m;
                edges.extend([(v, right), (v, down), (v, diagonal)]);
            }
        }
        let (cp, ri) = pattern(n, &edges);
        let order = dissect_all(n, &cp, &ri);
        assert_permutation(&order, n);
        let mut inverse = vec![0; n];
        for (p, &v) in order.iter().enumerate() {
            inverse[v] = p;
        }
        let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(n, n, cp, None, ri);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            ..Default::default()
        };
        let entries = |ordering| {
            factorize_symbolic_cholesky(symbolic.as_ref(), faer::Side::Lower, ordering, params)
                .unwrap()
                .len_val()
        };
        let perm = faer::perm::PermRef::new_checked(&order, &inverse, n);
        let dissection = entries(SymmetricOrdering::Custom(perm));
        let minimum_degree = entries(SymmetricOrdering::Amd);
        assert!(
            (dissection as f64) < 0.9 * minimum_degree as f64,
            "dissection {dissection} entries, minimum degree {minimum_degree}"
        );
    }

    #[test]
    fn the_order_depends_on_the_graph_only() {
        // The same pattern given by both triangles or by the lower one gives the same order.
        let edges = grid_edges(15);
        let n = 225;
        let (cp, ri) = pattern(n, &edges);
        let mut lower_cp = vec![0];
        let mut lower_ri = vec![];
        for j in 0..n {
            lower_ri.extend(ri[cp[j]..cp[j + 1]].iter().filter(|&&i| i >= j));
            lower_cp.push(lower_ri.len());
        }
        assert_eq!(
            dissect_all(n, &cp, &ri),
            dissect_all(n, &lower_cp, &lower_ri)
        );
    }
}
