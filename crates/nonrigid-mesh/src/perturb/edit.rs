//! An editable triangle mesh for local operations: edge collapse (with the link condition and a
//! no-flip test), edge split and edge flip, each keeping a closed oriented 2-manifold closed,
//! oriented and manifold (and a manifold with boundary manifold, its boundary kept).
//!
//! Faces are stored with an alive flag and every vertex keeps the list of its alive faces, so a
//! local operation costs the size of the neighbourhood; [`EditMesh::to_mesh`] compacts the result,
//! keeping the order of the surviving vertices and faces (so the output is deterministic).
//!
//! **Link condition** (Dey, Edelsbrunner, Guha and Nekhayev 1999, "Topology preserving edge
//! contraction"): contracting edge `uv` of a 2-manifold keeps it a 2-manifold iff the vertices
//! adjacent to both `u` and `v` are exactly the third vertices of the faces on `uv`. A collapse
//! joining two boundary vertices across the interior would pinch the surface, so it is refused
//! as well.

use crate::trimesh::{cross, dot, norm, sub};
use crate::TriMesh;

/// A mesh under local edits (see the module doc).
#[derive(Debug, Clone)]
pub(crate) struct EditMesh {
    pub pos: Vec<[f64; 3]>,
    pub tris: Vec<[u32; 3]>,
    pub face_alive: Vec<bool>,
    pub vertex_alive: Vec<bool>,
    pub vfaces: Vec<Vec<u32>>,
    pub alive_faces: usize,
    pub alive_vertices: usize,
}

impl EditMesh {
    /// Wraps a mesh; vertices used by no face count as dead.
    pub fn new(mesh: &TriMesh) -> Self {
        let mut vfaces = vec![Vec::new(); mesh.num_vertices()];
        for (f, t) in mesh.triangles.iter().enumerate() {
            for &v in t {
                if !vfaces[v as usize].contains(&(f as u32)) {
                    vfaces[v as usize].push(f as u32);
                }
            }
        }
        let vertex_alive: Vec<bool> = vfaces.iter().map(|f| !f.is_empty()).collect();
        let alive_vertices = vertex_alive.iter().filter(|&&a| a).count();
        EditMesh {
            pos: mesh.positions.clone(),
            tris: mesh.triangles.clone(),
            face_alive: vec![true; mesh.num_faces()],
            vertex_alive,
            vfaces,
            alive_faces: mesh.num_faces(),
            alive_vertices,
        }
    }

    /// The alive faces and referenced vertices as a compact mesh (order kept).
    pub fn to_mesh(&self) -> TriMesh {
        let mut map = vec![u32::MAX; self.pos.len()];
        let mut positions = Vec::with_capacity(self.alive_vertices);
        for (v, p) in self.pos.iter().enumerate() {
            if self.vertex_alive[v] && !self.vfaces[v].is_empty() {
                map[v] = positions.len() as u32;
                positions.push(*p);
            }
        }
        let triangles = self
            .tris
            .iter()
            .zip(&self.face_alive)
            .filter(|(_, &a)| a)
            .map(|(t, _)| t.map(|v| map[v as usize]))
            .collect();
        TriMesh {
            positions,
            triangles,
        }
    }

    /// Sorted neighbours of `v`.
    pub fn neighbors(&self, v: u32) -> Vec<u32> {
        let mut n: Vec<u32> = self.vfaces[v as usize]
            .iter()
            .flat_map(|&f| self.tris[f as usize])
            .filter(|&w| w != v)
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    /// Alive faces containing both `u` and `v`.
    pub fn edge_faces(&self, u: u32, v: u32) -> Vec<u32> {
        self.vfaces[u as usize]
            .iter()
            .copied()
            .filter(|&f| self.tris[f as usize].contains(&v))
            .collect()
    }

    /// Whether `v` lies on an edge with a single face.
    pub fn is_boundary_vertex(&self, v: u32) -> bool {
        self.neighbors(v)
            .into_iter()
            .any(|w| self.edge_faces(v, w).len() == 1)
    }

    /// Unnormalised normal of a face with vertex `from` moved to `to_pos`.
    fn moved_cross(&self, f: u32, moved: &[u32], to_pos: [f64; 3]) -> [f64; 3] {
        let t = self.tris[f as usize];
        let p = |v: u32| {
            if moved.contains(&v) {
                to_pos
            } else {
                self.pos[v as usize]
            }
        };
        let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
        cross(sub(b, a), sub(c, a))
    }

    fn face_cross(&self, f: u32) -> [f64; 3] {
        let t = self.tris[f as usize];
        let (a, b, c) = (
            self.pos[t[0] as usize],
            self.pos[t[1] as usize],
            self.pos[t[2] as usize],
        );
        cross(sub(b, a), sub(c, a))
    }

    /// Whether collapsing `v` into `u` at `p` keeps the surface a manifold with no face flipped
    /// (new normal within 90 degrees of the old, hence `min_cos = 0`, or tighter) nor degenerate.
    pub fn can_collapse(&self, u: u32, v: u32, p: [f64; 3], min_cos: f64) -> bool {
        if u == v || !self.vertex_alive[u as usize] || !self.vertex_alive[v as usize] {
            return false;
        }
        let ef = self.edge_faces(u, v);
        if ef.is_empty() || ef.len() > 2 {
            return false;
        }
        let nu = self.neighbors(u);
        let nv = self.neighbors(v);
        let common = nu.iter().filter(|w| nv.binary_search(w).is_ok()).count();
        if common != ef.len() {
            return false;
        }
        if ef.len() == 2 && self.is_boundary_vertex(u) && self.is_boundary_vertex(v) {
            return false;
        }
        // A closed surface must keep at least a tetrahedron.
        if ef.len() == 2 && self.alive_vertices <= 4 {
            return false;
        }
        for w in [u, v] {
            for &f in &self.vfaces[w as usize] {
                if ef.contains(&f) {
                    continue;
                }
                let old = self.face_cross(f);
                let new = self.moved_cross(f, &[u, v], p);
                let (lo, ln) = (norm(old), norm(new));
                let t = self.tris[f as usize];
                let mut longest: f64 = 0.0;
                for k in 0..3 {
                    let a = if t[k] == u || t[k] == v {
                        p
                    } else {
                        self.pos[t[k] as usize]
                    };
                    let b = if t[(k + 1) % 3] == u || t[(k + 1) % 3] == v {
                        p
                    } else {
                        self.pos[t[(k + 1) % 3] as usize]
                    };
                    longest = longest.max(norm(sub(a, b)));
                }
                if ln <= 1e-10 * longest * longest || !ln.is_finite() {
                    return false;
                }
                if lo > 0.0 && dot(old, new) <= min_cos * lo * ln {
                    return false;
                }
            }
        }
        true
    }

    /// Collapses `v` into `u`, moved to `p` (call [`EditMesh::can_collapse`] first).
    pub fn collapse(&mut self, u: u32, v: u32, p: [f64; 3]) {
        let ef = self.edge_faces(u, v);
        for &f in &ef {
            self.face_alive[f as usize] = false;
            self.alive_faces -= 1;
            for w in self.tris[f as usize] {
                self.vfaces[w as usize].retain(|&g| g != f);
            }
        }
        let moved = std::mem::take(&mut self.vfaces[v as usize]);
        for &f in &moved {
            for w in self.tris[f as usize].iter_mut() {
                if *w == v {
                    *w = u;
                }
            }
        }
        self.vfaces[u as usize].extend(moved);
        self.pos[u as usize] = p;
        self.vertex_alive[v as usize] = false;
        self.alive_vertices -= 1;
    }

    fn add_face(&mut self, t: [u32; 3]) {
        let f = self.tris.len() as u32;
        self.tris.push(t);
        self.face_alive.push(true);
        self.alive_faces += 1;
        for v in t {
            self.vfaces[v as usize].push(f);
        }
    }

    fn kill_face(&mut self, f: u32) {
        self.face_alive[f as usize] = false;
        self.alive_faces -= 1;
        for w in self.tris[f as usize] {
            self.vfaces[w as usize].retain(|&g| g != f);
        }
    }

    /// Splits edge `ab` at point `m`, each face on it into two with the same orientation;
    /// returns the new vertex, `None` when `ab` is not an edge.
    pub fn split(&mut self, a: u32, b: u32, m: [f64; 3]) -> Option<u32> {
        let ef = self.edge_faces(a, b);
        if ef.is_empty() {
            return None;
        }
        let mid = self.pos.len() as u32;
        self.pos.push(m);
        self.vertex_alive.push(true);
        self.vfaces.push(Vec::new());
        self.alive_vertices += 1;
        for f in ef {
            let t = self.tris[f as usize];
            // Rotate so that the edge is t[0] -> t[1].
            let k = (0..3)
                .find(|&k| {
                    let (x, y) = (t[k], t[(k + 1) % 3]);
                    (x == a && y == b) || (x == b && y == a)
                })
                .expect("the face holds the edge");
            let (x, y, z) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            self.kill_face(f);
            self.add_face([x, mid, z]);
            self.add_face([mid, y, z]);
        }
        Some(mid)
    }

    /// The two faces on interior edge `ab` and their third vertices, as
    /// `(face with a -> b, c, face with b -> a, d)`; `None` otherwise.
    pub fn flip_quad(&self, a: u32, b: u32) -> Option<(u32, u32, u32, u32)> {
        let ef = self.edge_faces(a, b);
        if ef.len() != 2 {
            return None;
        }
        let third = |f: u32| {
            let t = self.tris[f as usize];
            let k = (0..3).find(|&k| t[k] == a).expect("a in face");
            (
                t[(k + 1) % 3] == b,
                t.iter().copied().find(|&w| w != a && w != b),
            )
        };
        let (f0_ab, c0) = third(ef[0]);
        let (f1_ab, c1) = third(ef[1]);
        if f0_ab == f1_ab {
            return None; // inconsistent orientation: leave it
        }
        let (f_ab, c, f_ba, d) = if f0_ab {
            (ef[0], c0?, ef[1], c1?)
        } else {
            (ef[1], c1?, ef[0], c0?)
        };
        Some((f_ab, c, f_ba, d))
    }

    /// Flips interior edge `ab` to `cd` when `cd` is not an edge yet and neither new face folds
    /// over (its normal within 90 degrees of the old faces'); returns whether it flipped.
    pub fn flip(&mut self, a: u32, b: u32) -> bool {
        let Some((f_ab, c, f_ba, d)) = self.flip_quad(a, b) else {
            return false;
        };
        if c == d || !self.edge_faces(c, d).is_empty() {
            return false;
        }
        let n_old = [self.face_cross(f_ab), self.face_cross(f_ba)];
        let p = |v: u32| self.pos[v as usize];
        let n1 = cross(sub(p(d), p(a)), sub(p(c), p(a)));
        let n2 = cross(sub(p(b), p(d)), sub(p(c), p(d)));
        for n in [n1, n2] {
            if norm(n) <= 0.0 || norm(n).is_nan() {
                return false;
            }
            for o in n_old {
                if dot(n, o) <= 0.0 {
                    return false;
                }
            }
        }
        self.kill_face(f_ab);
        self.kill_face(f_ba);
        self.add_face([a, d, c]);
        self.add_face([d, b, c]);
        true
    }

    /// Undirected edges of alive faces as `(min, max)`, sorted.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let mut e: Vec<(u32, u32)> = self
            .tris
            .iter()
            .zip(&self.face_alive)
            .filter(|(_, &a)| a)
            .flat_map(|(t, _)| {
                (0..3).map(move |k| {
                    let (x, y) = (t[k], t[(k + 1) % 3]);
                    (x.min(y), x.max(y))
                })
            })
            .collect();
        e.sort_unstable();
        e.dedup();
        e
    }

    /// Area-weighted unit normal at `v` (zero when undefined).
    pub fn vertex_normal(&self, v: u32) -> [f64; 3] {
        let mut n = [0.0; 3];
        for &f in &self.vfaces[v as usize] {
            let c = self.face_cross(f);
            for k in 0..3 {
                n[k] += c[k];
            }
        }
        let l = norm(n);
        if l > 0.0 {
            n.map(|x| x / l)
        } else {
            [0.0; 3]
        }
    }
}
