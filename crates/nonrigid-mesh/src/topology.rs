//! Edges, adjacency, boundary loops, connected components, Euler characteristic and genus.
//!
//! [`Topology`] is built once from a [`TriMesh`]'s triangles (a sort of the 3F half-edges, so
//! O(F log F) and no hashing) and answers every combinatorial question the rest of the crate asks:
//! undirected edges with their incident faces, vertex -> faces and face -> faces adjacency,
//! boundary edges and ordered boundary loops, non-manifold edges and vertices, connected
//! components, orientability, the Euler characteristic and the genus.
//!
//! Conventions:
//! * Edge `k` of face `f` joins `triangles[f][k]` and `triangles[f][(k + 1) % 3]`.
//! * Only vertices referenced by some face count in `V` of `chi = V - E + F`.
//! * A *non-manifold vertex* is one whose incident faces form more than one fan, i.e. more than
//!   one group when faces are joined across the edges that contain the vertex (the bow-tie).
//! * Components are face sets joined through shared **vertices** (union-find over the vertices),
//!   so the two halves of a bow-tie are one component.
//! * Genus: for a manifold, orientable mesh with `c` components, `b` boundary loops and Euler
//!   characteristic `chi`, each component satisfies `chi_i = 2 - 2 g_i - b_i`; summing gives
//!   `g = (2c - chi - b) / 2`, the total genus (sum of the components' genera). It is `None` for
//!   non-manifold or non-orientable meshes, where the formula does not hold.
//!
//! Hand-written: the structures are small, and the crates that offer half-edge meshes reject the
//! non-manifold input that `check` must describe.

use crate::TriMesh;

/// Adjacency and incidence of a triangle mesh, borrowed from it.
#[derive(Debug, Clone)]
pub struct Topology<'a> {
    mesh: &'a TriMesh,
    edges: Vec<[u32; 2]>,
    edge_face_offsets: Vec<u32>,
    edge_face_list: Vec<u32>,
    face_edges: Vec<[u32; 3]>,
    vertex_face_offsets: Vec<u32>,
    vertex_face_list: Vec<u32>,
}

/// Connected components of the faces.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Components {
    /// Component of each face, numbered `0..count` in order of first appearance.
    pub face_labels: Vec<u32>,
    /// Number of components.
    pub count: usize,
}

impl Components {
    /// Number of faces in each component.
    pub fn sizes(&self) -> Vec<usize> {
        let mut s = vec![0; self.count];
        for &l in &self.face_labels {
            s[l as usize] += 1;
        }
        s
    }
}

/// Whether the faces can be, and are, oriented consistently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Orientation {
    /// Every interior manifold edge is traversed in opposite directions by its two faces.
    pub consistent: bool,
    /// Some flipping of faces makes the mesh consistent (false for a Moebius strip).
    pub orientable: bool,
}

/// A minimal union-find with path halving.
pub(crate) struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub(crate) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }

    /// The representative of `x`.
    pub(crate) fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let g = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = g;
            x = g;
        }
        x
    }

    /// Joins the sets of `a` and `b`.
    pub(crate) fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            // Smaller index as root keeps labels deterministic.
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi as usize] = lo;
        }
    }
}

impl<'a> Topology<'a> {
    /// Builds the edge list and the incidence tables.
    pub fn new(mesh: &'a TriMesh) -> Self {
        let nf = mesh.num_faces();
        let nv = mesh.num_vertices();
        // Half-edges keyed by their sorted endpoints; sorting groups each undirected edge.
        let mut half: Vec<(u64, u32)> = Vec::with_capacity(3 * nf);
        for (f, t) in mesh.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
                half.push((key, (3 * f + k) as u32));
            }
        }
        half.sort_unstable();
        let mut edges = Vec::with_capacity(3 * nf / 2 + 1);
        let mut edge_face_offsets = Vec::with_capacity(3 * nf / 2 + 2);
        let mut edge_face_list = Vec::with_capacity(3 * nf);
        let mut face_edges = vec![[0u32; 3]; nf];
        let mut i = 0;
        while i < half.len() {
            let key = half[i].0;
            let e = edges.len() as u32;
            edges.push([(key >> 32) as u32, key as u32]);
            edge_face_offsets.push(edge_face_list.len() as u32);
            while i < half.len() && half[i].0 == key {
                let h = half[i].1 as usize;
                face_edges[h / 3][h % 3] = e;
                edge_face_list.push((h / 3) as u32);
                i += 1;
            }
        }
        edge_face_offsets.push(edge_face_list.len() as u32);

        // Vertex -> faces by counting sort.
        let mut vertex_face_offsets = vec![0u32; nv + 1];
        for t in &mesh.triangles {
            for &v in t {
                vertex_face_offsets[v as usize + 1] += 1;
            }
        }
        for v in 0..nv {
            vertex_face_offsets[v + 1] += vertex_face_offsets[v];
        }
        let mut fill = vertex_face_offsets.clone();
        let mut vertex_face_list = vec![0u32; 3 * nf];
        for (f, t) in mesh.triangles.iter().enumerate() {
            for &v in t {
                vertex_face_list[fill[v as usize] as usize] = f as u32;
                fill[v as usize] += 1;
            }
        }
        Topology {
            mesh,
            edges,
            edge_face_offsets,
            edge_face_list,
            face_edges,
            vertex_face_offsets,
            vertex_face_list,
        }
    }

    /// The mesh this topology describes.
    pub fn mesh(&self) -> &'a TriMesh {
        self.mesh
    }

    /// Number of undirected edges.
    pub fn num_edges(&self) -> usize {
        self.edges.len()
    }

    /// Undirected edges as sorted vertex pairs `[a, b]` with `a <= b`, sorted.
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }

    /// Faces incident to edge `e` (one for a boundary edge, two inside, more if non-manifold).
    pub fn edge_faces(&self, e: usize) -> &[u32] {
        let (s, t) = (self.edge_face_offsets[e], self.edge_face_offsets[e + 1]);
        &self.edge_face_list[s as usize..t as usize]
    }

    /// The three edges of each face: entry `k` is the edge from corner `k` to corner `k + 1`.
    pub fn face_edges(&self) -> &[[u32; 3]] {
        &self.face_edges
    }

    /// Faces incident to vertex `v`, in increasing order (each once per corner, so a degenerate
    /// face using `v` twice appears twice).
    pub fn vertex_faces(&self, v: usize) -> &[u32] {
        let (s, t) = (self.vertex_face_offsets[v], self.vertex_face_offsets[v + 1]);
        &self.vertex_face_list[s as usize..t as usize]
    }

    /// Faces sharing an edge with face `f`, sorted and without repeats.
    pub fn face_neighbors(&self, f: usize) -> Vec<u32> {
        let mut out: Vec<u32> = self.face_edges[f]
            .iter()
            .flat_map(|&e| self.edge_faces(e as usize).iter().copied())
            .filter(|&g| g as usize != f)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Edges with exactly one incident face.
    pub fn boundary_edges(&self) -> Vec<u32> {
        (0..self.num_edges())
            .filter(|&e| self.edge_faces(e).len() == 1)
            .map(|e| e as u32)
            .collect()
    }

    /// Edges with more than two incident faces.
    pub fn non_manifold_edges(&self) -> Vec<u32> {
        (0..self.num_edges())
            .filter(|&e| self.edge_faces(e).len() > 2)
            .map(|e| e as u32)
            .collect()
    }

    /// Vertices whose incident faces form more than one fan (joined across edges through the
    /// vertex): the pinch point of a bow-tie.
    pub fn non_manifold_vertices(&self) -> Vec<u32> {
        let tris = &self.mesh.triangles;
        let mut out = Vec::new();
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for v in 0..self.mesh.num_vertices() {
            let faces = self.vertex_faces(v);
            if faces.len() < 2 {
                continue;
            }
            // (other vertex, local face index): faces sharing another vertex share an edge with v.
            pairs.clear();
            for (i, &f) in faces.iter().enumerate() {
                for &w in &tris[f as usize] {
                    if w as usize != v {
                        pairs.push((w, i as u32));
                    }
                }
            }
            pairs.sort_unstable();
            let mut uf = UnionFind::new(faces.len());
            for p in pairs.windows(2) {
                if p[0].0 == p[1].0 {
                    uf.union(p[0].1, p[1].1);
                }
            }
            let mut fans = 0;
            for i in 0..faces.len() as u32 {
                if uf.find(i) == i {
                    fans += 1;
                }
            }
            if fans > 1 {
                out.push(v as u32);
            }
        }
        out
    }

    /// Boundary loops as ordered vertex sequences (first vertex not repeated at the end).
    ///
    /// Each walk starts along a boundary edge in its face's direction and continues through any
    /// unused boundary edge at the current vertex, so a non-manifold boundary still has each
    /// boundary edge in exactly one loop; a chain that cannot close (only at non-manifold
    /// configurations) ends where it gets stuck.
    pub fn boundary_loops(&self) -> Vec<Vec<u32>> {
        let boundary = self.boundary_edges();
        if boundary.is_empty() {
            return Vec::new();
        }
        // Boundary edges incident to each vertex, as a sorted (vertex, edge) list.
        let mut inc: Vec<(u32, u32)> = Vec::with_capacity(2 * boundary.len());
        for &e in &boundary {
            let [a, b] = self.edges[e as usize];
            inc.push((a, e));
            inc.push((b, e));
        }
        inc.sort_unstable();
        let incident = |v: u32| -> &[(u32, u32)] {
            let s = inc.partition_point(|p| p.0 < v);
            let t = inc.partition_point(|p| p.0 <= v);
            &inc[s..t]
        };
        let mut used = vec![false; self.num_edges()];
        let mut loops = Vec::new();
        for &e0 in &boundary {
            if used[e0 as usize] {
                continue;
            }
            // Orient the first edge as its face does.
            let f = self.edge_faces(e0 as usize)[0] as usize;
            let k = self.face_edges[f]
                .iter()
                .position(|&e| e == e0)
                .unwrap_or(0);
            let t = self.mesh.triangles[f];
            let (start, mut cur) = (t[k], t[(k + 1) % 3]);
            used[e0 as usize] = true;
            let mut walk = vec![start];
            while cur != start {
                walk.push(cur);
                let next = incident(cur)
                    .iter()
                    .map(|p| p.1)
                    .find(|&e| !used[e as usize]);
                let Some(e) = next else { break };
                used[e as usize] = true;
                let [a, b] = self.edges[e as usize];
                cur = if a == cur { b } else { a };
            }
            loops.push(walk);
        }
        loops
    }

    /// Number of vertices used by at least one face.
    pub fn num_referenced_vertices(&self) -> usize {
        (0..self.mesh.num_vertices())
            .filter(|&v| !self.vertex_faces(v).is_empty())
            .count()
    }

    /// Euler characteristic `V - E + F`, counting only referenced vertices.
    pub fn euler_characteristic(&self) -> i64 {
        self.num_referenced_vertices() as i64 - self.num_edges() as i64
            + self.mesh.num_faces() as i64
    }

    /// Connected components of the faces, joined through shared vertices.
    pub fn components(&self) -> Components {
        let mut uf = UnionFind::new(self.mesh.num_vertices());
        for t in &self.mesh.triangles {
            uf.union(t[0], t[1]);
            uf.union(t[1], t[2]);
        }
        let mut label_of_root = vec![u32::MAX; self.mesh.num_vertices()];
        let mut count = 0u32;
        let face_labels = self
            .mesh
            .triangles
            .iter()
            .map(|t| {
                let r = uf.find(t[0]) as usize;
                if label_of_root[r] == u32::MAX {
                    label_of_root[r] = count;
                    count += 1;
                }
                label_of_root[r]
            })
            .collect();
        Components {
            face_labels,
            count: count as usize,
        }
    }

    /// Whether the faces are consistently oriented, and whether they could be.
    ///
    /// Only edges with exactly two faces constrain orientation; orientability is a breadth-first
    /// two-colouring ("flip or keep") of faces across those edges.
    pub fn orientation(&self) -> Orientation {
        let tris = &self.mesh.triangles;
        // +1 if face f traverses edge e as (a -> b) with [a, b] = edges[e], else -1.
        let dir = |f: usize, k: usize| -> i8 {
            let t = tris[f];
            if t[k] <= t[(k + 1) % 3] {
                1
            } else {
                -1
            }
        };
        let local = |f: usize, e: u32| self.face_edges[f].iter().position(|&x| x == e);
        let mut consistent = true;
        let nf = self.mesh.num_faces();
        let mut flip: Vec<i8> = vec![0; nf];
        let mut orientable = true;
        let mut queue = std::collections::VecDeque::new();
        for seed in 0..nf {
            if flip[seed] != 0 {
                continue;
            }
            flip[seed] = 1;
            queue.push_back(seed);
            while let Some(f) = queue.pop_front() {
                for k in 0..3 {
                    let e = self.face_edges[f][k];
                    let fs = self.edge_faces(e as usize);
                    if fs.len() != 2 {
                        continue;
                    }
                    let g = if fs[0] as usize == f { fs[1] } else { fs[0] } as usize;
                    if g == f {
                        continue;
                    }
                    let Some(kg) = local(g, e) else { continue };
                    let same = dir(f, k) == dir(g, kg);
                    if same {
                        consistent = false;
                    }
                    // Consistent neighbours traverse the shared edge in opposite directions.
                    let want = if same { -flip[f] } else { flip[f] };
                    if flip[g] == 0 {
                        flip[g] = want;
                        queue.push_back(g);
                    } else if flip[g] != want {
                        orientable = false;
                    }
                }
            }
        }
        Orientation {
            consistent,
            orientable,
        }
    }

    /// Total genus `(2c - chi - b) / 2` (see the module docs); `None` for an empty,
    /// non-manifold or non-orientable mesh.
    pub fn genus(&self) -> Option<i64> {
        if self.mesh.num_faces() == 0
            || !self.non_manifold_edges().is_empty()
            || !self.non_manifold_vertices().is_empty()
            || !self.orientation().orientable
        {
            return None;
        }
        let c = self.components().count as i64;
        let b = self.boundary_loops().len() as i64;
        let twice = 2 * c - self.euler_characteristic() - b;
        (twice >= 0 && twice % 2 == 0).then_some(twice / 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{cube, grid, icosphere, tetrahedron, torus};

    #[test]
    fn tetrahedron_counts() {
        let m = tetrahedron();
        let t = Topology::new(&m);
        assert_eq!(t.num_edges(), 6);
        assert!((0..6).all(|e| t.edge_faces(e).len() == 2));
        assert_eq!(t.euler_characteristic(), 2);
        assert_eq!(t.genus(), Some(0));
        assert_eq!(t.face_neighbors(0), vec![1, 2, 3]);
        assert_eq!(t.vertex_faces(0), &[0, 1, 2]);
        let o = t.orientation();
        assert!(o.consistent && o.orientable);
    }

    #[test]
    fn face_edges_match_edge_list() {
        let m = icosphere(1);
        let t = Topology::new(&m);
        for (f, fe) in t.face_edges().iter().enumerate() {
            let tri = m.triangles[f];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                assert_eq!(t.edges()[fe[k] as usize], [a.min(b), a.max(b)]);
                assert!(t.edge_faces(fe[k] as usize).contains(&(f as u32)));
            }
        }
    }

    #[test]
    fn torus_genus_one_and_grid_disc() {
        let m = torus(2.0, 0.5, 16, 8);
        let t = Topology::new(&m);
        assert_eq!(t.euler_characteristic(), 0);
        assert_eq!(t.genus(), Some(1));
        let g = grid(3, 2, 1.0, 1.0);
        let t = Topology::new(&g);
        let loops = t.boundary_loops();
        assert_eq!(loops.len(), 1);
        assert_eq!(loops[0].len(), 2 * (3 + 2));
        // Consecutive loop vertices are joined by boundary edges.
        let bset: std::collections::HashSet<[u32; 2]> = t
            .boundary_edges()
            .iter()
            .map(|&e| t.edges()[e as usize])
            .collect();
        for i in 0..loops[0].len() {
            let (a, b) = (loops[0][i], loops[0][(i + 1) % loops[0].len()]);
            assert!(bset.contains(&[a.min(b), a.max(b)]));
        }
        assert_eq!(t.genus(), Some(0));
    }

    #[test]
    fn flipped_face_is_inconsistent_but_orientable() {
        let mut m = cube();
        m.triangles[3].swap(0, 1);
        let o = Topology::new(&m).orientation();
        assert!(!o.consistent && o.orientable);
    }

    #[test]
    fn moebius_strip_is_not_orientable() {
        // A strip of n quads whose ends are glued with a half twist.
        let n = 8u32;
        let mut positions = Vec::new();
        for i in 0..n {
            let u = std::f64::consts::TAU * i as f64 / n as f64;
            for s in [-0.3, 0.3] {
                let r = 1.0 + s * (u / 2.0).cos();
                positions.push([r * u.cos(), r * u.sin(), s * (u / 2.0).sin()]);
            }
        }
        let mut triangles = Vec::new();
        for i in 0..n {
            let (a, b) = (2 * i, 2 * i + 1);
            let (c, d) = if i + 1 < n {
                (2 * i + 2, 2 * i + 3)
            } else {
                (1, 0) // the twist: the last column joins the first upside down
            };
            triangles.push([a, c, d]);
            triangles.push([a, d, b]);
        }
        let m = TriMesh::new(positions, triangles).unwrap();
        let t = Topology::new(&m);
        assert!(!t.orientation().orientable);
        assert_eq!(t.genus(), None);
        assert_eq!(t.boundary_loops().len(), 1);
    }

    #[test]
    fn components_of_two_tetrahedra() {
        let a = tetrahedron();
        let mut m = a.clone();
        m.positions
            .extend(a.positions.iter().map(|p| [p[0] + 5.0, p[1], p[2]]));
        m.triangles
            .extend(a.triangles.iter().map(|t| [t[0] + 4, t[1] + 4, t[2] + 4]));
        let c = Topology::new(&m).components();
        assert_eq!(c.count, 2);
        assert_eq!(c.face_labels, vec![0, 0, 0, 0, 1, 1, 1, 1]);
        assert_eq!(c.sizes(), vec![4, 4]);
        assert_eq!(Topology::new(&m).genus(), Some(0));
    }
}
