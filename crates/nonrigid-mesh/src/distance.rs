//! Distances between surfaces: the closest point of a triangle mesh to a query point (through
//! a bounding-box hierarchy), and the sampled two-sided Hausdorff distance between two meshes.
//!
//! **Closest point on a triangle.** Ericson, *Real-Time Collision Detection* (2005), section
//! 5.1.5: the query is classified against the Voronoi regions of the triangle's vertices, edges
//! and face by barycentric tests, and projected onto the region's feature. Exact (up to rounding)
//! and branch-only, no iteration.
//!
//! **Hierarchy.** A binary tree of axis-aligned boxes over the triangles, split at the median
//! centroid along the longest axis, leaves of at most [`LEAF_SIZE`] triangles. A query descends
//! nearer child first and skips every box farther than the best distance found, so it visits
//! `O(log F)` nodes on a well-spread mesh.
//!
//! **Hausdorff distance.** `H(A, B) = max(sup_a d(a, B), sup_b d(b, A))`. The suprema are taken
//! over the vertices of each mesh plus `samples` area-uniform random points (seeded), so the
//! value is a lower bound of the true distance that converges as the samples grow; with the
//! vertices included it is exact for two meshes whose vertices lie on each other's surfaces
//! (the largest deviation of two such meshes lies inside faces only when they bend apart
//! between vertices, which the samples catch).
//!
//! Hand-written: the geometry crates (parry, kiddo) would bring a large dependency for two
//! hundred lines.

use crate::sample::sample_surface;
use crate::trimesh::{dot, sub};
use crate::TriMesh;
use rayon::prelude::*;

/// Most triangles in a leaf of [`ClosestPointTree`].
pub const LEAF_SIZE: usize = 8;

/// The point of triangle `(a, b, c)` closest to `p` (Ericson 2005, section 5.1.5).
pub fn closest_point_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [f64; 3] {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return add_scaled(a, ab, v);
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return add_scaled(a, ac, w);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return add_scaled(b, sub(c, b), w);
    }
    let denom = va + vb + vc;
    if !(denom.abs() > 0.0 && denom.is_finite()) {
        // A degenerate triangle: the nearest of its three edges.
        let cands = [
            closest_on_segment(p, a, b),
            closest_on_segment(p, b, c),
            closest_on_segment(p, c, a),
        ];
        return *cands
            .iter()
            .min_by(|x, y| dist2(p, **x).total_cmp(&dist2(p, **y)))
            .expect("three candidates");
    }
    let v = vb / denom;
    let w = vc / denom;
    [
        a[0] + ab[0] * v + ac[0] * w,
        a[1] + ab[1] * v + ac[1] * w,
        a[2] + ab[2] * v + ac[2] * w,
    ]
}

fn add_scaled(a: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [a[0] + d[0] * t, a[1] + d[1] * t, a[2] + d[2] * t]
}

fn closest_on_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let d = sub(b, a);
    let l = dot(d, d);
    if l <= 0.0 {
        return a;
    }
    add_scaled(a, d, (dot(sub(p, a), d) / l).clamp(0.0, 1.0))
}

/// Squared Euclidean distance.
#[inline]
pub fn dist2(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    dot(d, d)
}

#[derive(Debug, Clone)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: `start..end` into `order`; inner: children at `left` and `left + 1`... stored as
    /// explicit indices.
    start: u32,
    end: u32,
    left: u32,
    right: u32,
}

/// A bounding-box hierarchy over a mesh's triangles answering closest-point queries.
#[derive(Debug, Clone)]
pub struct ClosestPointTree {
    corners: Vec<[[f64; 3]; 3]>,
    order: Vec<u32>,
    nodes: Vec<Node>,
}

/// The answer of a closest-point query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoint {
    /// The closest point on the surface.
    pub point: [f64; 3],
    /// The face it lies on.
    pub face: u32,
    /// Its distance to the query.
    pub distance: f64,
}

impl ClosestPointTree {
    /// Builds the hierarchy; `None` when the mesh has no faces.
    pub fn new(mesh: &TriMesh) -> Option<Self> {
        if mesh.num_faces() == 0 {
            return None;
        }
        let corners: Vec<[[f64; 3]; 3]> = (0..mesh.num_faces()).map(|f| mesh.corners(f)).collect();
        let mut order: Vec<u32> = (0..corners.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * corners.len() / LEAF_SIZE + 1);
        build(&corners, &mut order, 0, corners.len(), &mut nodes);
        Some(ClosestPointTree {
            corners,
            order,
            nodes,
        })
    }

    /// The closest point of the surface to `p`.
    pub fn closest(&self, p: [f64; 3]) -> ClosestPoint {
        let mut best = ClosestPoint {
            point: p,
            face: u32::MAX,
            distance: f64::INFINITY,
        };
        let mut best2 = f64::INFINITY;
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n as usize];
            if box_dist2(p, node.lo, node.hi) >= best2 {
                continue;
            }
            if node.left == u32::MAX {
                for &f in &self.order[node.start as usize..node.end as usize] {
                    let [a, b, c] = self.corners[f as usize];
                    let q = closest_point_on_triangle(p, a, b, c);
                    let d2 = dist2(p, q);
                    if d2 < best2 {
                        best2 = d2;
                        best = ClosestPoint {
                            point: q,
                            face: f,
                            distance: d2.sqrt(),
                        };
                    }
                }
            } else {
                let (l, r) = (node.left, node.right);
                let dl = box_dist2(p, self.nodes[l as usize].lo, self.nodes[l as usize].hi);
                let dr = box_dist2(p, self.nodes[r as usize].lo, self.nodes[r as usize].hi);
                // Push the farther child first so the nearer one is searched first.
                if dl < dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        best
    }

    /// Distance from `p` to the surface.
    pub fn distance(&self, p: [f64; 3]) -> f64 {
        self.closest(p).distance
    }
}

fn build(
    corners: &[[[f64; 3]; 3]],
    order: &mut [u32],
    start: usize,
    end: usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &f in &order[start..end] {
        for c in &corners[f as usize] {
            for k in 0..3 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
    }
    let id = nodes.len() as u32;
    nodes.push(Node {
        lo,
        hi,
        start: start as u32,
        end: end as u32,
        left: u32::MAX,
        right: u32::MAX,
    });
    if end - start <= LEAF_SIZE {
        return id;
    }
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    let centroid = |f: u32| {
        let t = &corners[f as usize];
        t[0][axis] + t[1][axis] + t[2][axis]
    };
    let mid = (start + end) / 2;
    order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
        centroid(a).total_cmp(&centroid(b)).then(a.cmp(&b))
    });
    let left = build(corners, order, start, mid, nodes);
    let right = build(corners, order, mid, end, nodes);
    nodes[id as usize].left = left;
    nodes[id as usize].right = right;
    id
}

fn box_dist2(p: [f64; 3], lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        let d = (lo[k] - p[k]).max(0.0).max(p[k] - hi[k]);
        s += d * d;
    }
    s
}

/// Largest distance from the vertices of `from` and `samples` seeded area-uniform points on it
/// to the surface of `to`; `f64::INFINITY` when `to` has no faces.
pub fn one_sided_hausdorff(from: &TriMesh, to: &TriMesh, samples: usize, seed: u64) -> f64 {
    let Some(tree) = ClosestPointTree::new(to) else {
        return f64::INFINITY;
    };
    let mut points = from.positions.clone();
    points.extend(sample_surface(from, samples, seed).points);
    let dists: Vec<f64> = points.par_iter().map(|&p| tree.distance(p)).collect();
    dists.into_iter().fold(0.0, f64::max)
}

/// The sampled two-sided Hausdorff distance between two surfaces (see the module doc).
pub fn hausdorff(a: &TriMesh, b: &TriMesh, samples: usize, seed: u64) -> f64 {
    one_sided_hausdorff(a, b, samples, seed).max(one_sided_hausdorff(b, a, samples, seed ^ 1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{cube, icosphere};

    #[test]
    fn closest_point_regions_of_a_right_triangle() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        // Above the face: straight down.
        let q = closest_point_on_triangle([0.2, 0.3, 5.0], a, b, c);
        assert!(dist2(q, [0.2, 0.3, 0.0]) < 1e-24);
        // Vertex regions.
        assert_eq!(closest_point_on_triangle([-1.0, -1.0, 1.0], a, b, c), a);
        assert_eq!(closest_point_on_triangle([2.0, -0.5, 0.0], a, b, c), b);
        assert_eq!(closest_point_on_triangle([-0.5, 3.0, 0.0], a, b, c), c);
        // Edge regions.
        assert_eq!(
            closest_point_on_triangle([0.5, -2.0, 0.0], a, b, c),
            [0.5, 0.0, 0.0]
        );
        let q = closest_point_on_triangle([1.0, 1.0, 0.0], a, b, c);
        assert!((q[0] - 0.5).abs() < 1e-12 && (q[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn tree_matches_brute_force() {
        let m = icosphere(2);
        let tree = ClosestPointTree::new(&m).unwrap();
        for i in 0..50 {
            let t = i as f64 * 0.37;
            let p = [1.7 * t.cos(), 0.9 * (2.0 * t).sin(), 0.3 * t - 2.0];
            let brute = (0..m.num_faces())
                .map(|f| {
                    let [a, b, c] = m.corners(f);
                    dist2(p, closest_point_on_triangle(p, a, b, c)).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            assert!((tree.distance(p) - brute).abs() < 1e-12);
        }
    }

    #[test]
    fn hausdorff_of_a_translated_cube_is_the_shift() {
        let a = cube();
        assert!(hausdorff(&a, &a, 200, 0) < 1e-12);
        let mut b = a.clone();
        for p in &mut b.positions {
            p[2] += 0.25;
        }
        // Every point moves by 0.25 along z; the top face of b lies 0.25 above a's.
        let h = hausdorff(&a, &b, 500, 1);
        assert!((h - 0.25).abs() < 1e-9, "{h}");
    }
}
