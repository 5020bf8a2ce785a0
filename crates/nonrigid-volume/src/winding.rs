//! Inside/outside by the generalised winding number (Jacobson, Kavan and Sorkine-Hornung 2013,
//! "Robust inside-outside segmentation using generalized winding numbers", SIGGRAPH), evaluated
//! fast by a bounding-volume hierarchy with a far-field expansion (Barill, Dickson, Schmidt,
//! Levin and Jacobson 2018, "Fast winding numbers for soups and clouds", SIGGRAPH).
//!
//! **What is computed.** `w(p) = (1/4 pi) sum_t Omega_t(p)`, the signed solid angles of the
//! triangles seen from `p` (Jacobson et al. eq. 4), each by the formula of Van Oosterom and
//! Strackee (1983): `tan(Omega/2) = a.(b x c) / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|)`
//! with `a, b, c` the corners relative to `p`. For a closed surface oriented outward `w` is 1
//! inside, 0 outside and 1/2 on a face. A small hole changes `w` only near the hole (by at most
//! the hole's solid angle over `4 pi`), and a flipped face only near that face, so thresholding
//! `|w|` at 1/2 classifies points of imperfect meshes that ray parity gets wrong; the absolute
//! value also accepts a mesh whose faces all point inward.
//!
//! **Hierarchy.** A binary tree over the triangles (split at the median centroid along the box's
//! longest axis, leaves of at most [`LEAF_SIZE`] triangles). Each node stores its area-weighted
//! centroid `c~`, the radius `r` of the ball about `c~` holding all its corners, the sum of its
//! area vectors `N = sum_t a_t n_t`, the first-moment matrix `M = sum_t a_t n_t (x_t - c~)^T`
//! (`x_t` the triangle's centroid) and the second-moment tensor `Q_ijk = sum_t a_t n_t,i` times
//! the triangle's mean of `(x - c~)_j (x - c~)_k`, which is exactly `d_j d_k + (1/12) sum_corners
//! e_j e_k` (`d = x_t - c~`, `e` the corners about `x_t`). A node with `|c~ - p| > beta r` is
//! replaced by the first three terms of the Taylor series of the dipole kernel
//! `g(x) = (x - p)/|x - p|^3` about `c~` (Barill et al. eq. 8 to order 2, their choice),
//! `Omega ~ N.g + sum_ij M_ij dg_i/dx_j + (1/2) sum_ijk Q_ijk d^2 g_i/dx_j dx_k`. With
//! `d = c~ - p`, `u_k = sum_i Q_iik` and `t_i = sum_j Q_ijj` that is
//! `(N.d + tr M)/|d|^3 - 3 d.M d/|d|^5 - (3/2)(2 u.d + t.d)/|d|^5 + (15/2) Q[d,d,d]/|d|^7`.
//! The order-2 term matters: without it the curvature of a surface biases every far node the
//! same way and the errors add up (0.066 at the centre of a sphere, measured). Nearer nodes are
//! opened and leaves summed exactly. Against the brute-force sum (the tests), the error is about
//! `5e-3` at worst for the default `beta = 2` (the tests bound it by `1e-2`), the worst cases
//! lying within 1% of the radius of the surface, and below `5e-4` for `beta = 4` at about 3.5
//! times the cost; inside/outside tests threshold at 1/2, so such errors matter only in a sliver
//! at the surface.
//!
//! **Grids.** [`WindingNumberTree::fill_grid`] evaluates only the voxel centres inside the mesh's
//! bounding box and writes 0 elsewhere: a point outside the box is outside the convex hull, where
//! all triangles lie in one half-space seen from it, so `|w|` is at most 1/2 and the point is
//! outside whatever the mesh's defects. Inside the box, blocks of voxels that no triangle comes
//! near take one value (see the method). For a closed mesh [`crate::crossings`] gives the exact
//! integer values much faster; [`crate::WindingNumbers`] picks between the two.
//!
//! Hand-written: no Rust crate offers generalised or fast winding numbers over a triangle mesh.

use crate::grid::VoxelGrid;
use crate::VolumeError;
use nonrigid_mesh::trimesh::{cross, dot, norm, sub};
use nonrigid_mesh::TriMesh;
use rayon::prelude::*;
use std::f64::consts::PI;
use std::ops::Range;

/// Most triangles in a leaf of the hierarchy.
pub const LEAF_SIZE: usize = 8;

/// Edge of the voxel blocks [`WindingNumberTree::fill_grid`] tries to fill from one value.
pub const BLOCK: usize = 4;

/// Default far-field acceptance ratio: a node is expanded when `|c~ - p| > beta * r`.
pub const DEFAULT_BETA: f64 = 2.0;

/// Whether a winding number classifies its point as inside (`|w| > 1/2`).
#[inline]
pub fn is_inside(w: f32) -> bool {
    w.abs() > 0.5
}

/// Signed solid angle of the triangle `(a, b, c)` seen from `p` (positive when the triangle is
/// counter-clockwise seen from `p`), in `(-2 pi, 2 pi)`; 0 when `p` lies in the triangle's plane
/// (to rounding), the mean of the two one-sided limits `+-2 pi` on the triangle itself, so that
/// a closed surface's winding number is 1/2 on its faces.
#[inline]
pub fn solid_angle(a: [f64; 3], b: [f64; 3], c: [f64; 3], p: [f64; 3]) -> f64 {
    let (a, b, c) = (sub(a, p), sub(b, p), sub(c, p));
    let (la, lb, lc) = (norm(a), norm(b), norm(c));
    let det = dot(a, cross(b, c));
    if det.abs() <= 1e-12 * la * lb * lc {
        return 0.0;
    }
    let den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
    2.0 * det.atan2(den)
}

/// The winding number of `mesh` at `p` by the direct sum over all triangles (the reference the
/// hierarchy is tested against).
pub fn winding_number_brute_force(mesh: &TriMesh, p: [f64; 3]) -> f64 {
    let sum: f64 = (0..mesh.num_faces())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            solid_angle(a, b, c, p)
        })
        .sum();
    sum / (4.0 * PI)
}

/// One node of the hierarchy.
#[derive(Debug, Clone)]
struct Node {
    /// Area-weighted centroid of the node's triangles (expansion centre).
    centre: [f64; 3],
    /// Squared acceptance distance `(beta r)^2`.
    accept2: f64,
    /// Radius `r` of the ball about `centre` holding the node's triangles.
    radius: f64,
    /// Sum of area vectors.
    area_vector: [f64; 3],
    /// `sum_t a_t n_t (x_t - centre)^T`, row-major.
    moment: [[f64; 3]; 3],
    /// `u_k = sum_i Q[i][i][k]` and `t_i = sum_j Q[i][j][j]` (precomputed contractions).
    contractions: [[f64; 3]; 2],
    /// `Q[i][j][k] = sum_t a_t n_t,i \int_t (x - centre)_j (x - centre)_k dA / a_t`.
    quadratic: [[[f64; 3]; 3]; 3],
    /// Triangles `start..end` of the reordered list.
    start: u32,
    /// End of the triangle range.
    end: u32,
    /// Children (0 for a leaf: the root is never a child).
    children: [u32; 2],
}

/// The fast winding-number evaluator of a mesh: the hierarchy and the reordered triangles.
#[derive(Debug, Clone)]
pub struct WindingNumberTree {
    nodes: Vec<Node>,
    triangles: Vec<[[f64; 3]; 3]>,
    bbox: ([f64; 3], [f64; 3]),
}

impl WindingNumberTree {
    /// Builds the hierarchy with the default `beta` ([`DEFAULT_BETA`]).
    pub fn new(mesh: &TriMesh) -> Result<Self, VolumeError> {
        Self::with_beta(mesh, DEFAULT_BETA)
    }

    /// Builds the hierarchy with far-field ratio `beta` (larger: more exact, slower; must be
    /// at least 1). Errors on a mesh with no faces or a non-finite vertex.
    pub fn with_beta(mesh: &TriMesh, beta: f64) -> Result<Self, VolumeError> {
        check_mesh(mesh)?;
        let beta = if beta.is_finite() { beta.max(1.0) } else { 1.0 };
        let mut triangles: Vec<[[f64; 3]; 3]> =
            (0..mesh.num_faces()).map(|f| mesh.corners(f)).collect();
        let bbox = mesh.bounding_box().expect("a mesh with faces has vertices");
        let mut nodes = Vec::with_capacity(2 * triangles.len() / LEAF_SIZE + 1);
        build(&mut triangles, 0, beta, &mut nodes);
        Ok(WindingNumberTree {
            nodes,
            triangles,
            bbox,
        })
    }

    /// The winding number at `p`.
    pub fn at(&self, p: [f64; 3]) -> f64 {
        let mut sum = 0.0;
        let mut stack = [0u32; 128];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            let d = sub(node.centre, p);
            let d2 = dot(d, d);
            if d2 > node.accept2 {
                let dist = d2.sqrt();
                let inv3 = 1.0 / (d2 * dist);
                let m = &node.moment;
                let trace = m[0][0] + m[1][1] + m[2][2];
                let mut dmd = 0.0;
                for (i, row) in m.iter().enumerate() {
                    dmd += d[i] * dot(*row, d);
                }
                let q = &node.quadratic;
                let u_dot = dot(node.contractions[0], d);
                let t_dot = dot(node.contractions[1], d);
                let mut cubic = 0.0;
                for i in 0..3 {
                    for j in 0..3 {
                        cubic += d[i] * d[j] * dot(q[i][j], d);
                    }
                }
                let inv5 = inv3 / d2;
                sum += (dot(node.area_vector, d) + trace) * inv3 - 3.0 * dmd * inv5
                    + 0.5 * (-3.0 * (2.0 * u_dot + t_dot) * inv5 + 15.0 * cubic * inv5 / d2);
            } else if node.children[0] == 0 {
                for t in &self.triangles[node.start as usize..node.end as usize] {
                    sum += solid_angle(t[0], t[1], t[2], p);
                }
            } else {
                stack[top] = node.children[0];
                stack[top + 1] = node.children[1];
                top += 2;
            }
        }
        sum / (4.0 * PI)
    }

    /// True when no triangle comes within `reach` of `p` (tested on bounding balls, so a
    /// `false` may be a near miss).
    pub fn clear_of_surface(&self, p: [f64; 3], reach: f64) -> bool {
        let mut stack = [0u32; 128];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            let d = sub(node.centre, p);
            let gap = node.radius + reach;
            if dot(d, d) > gap * gap {
                continue;
            }
            if node.children[0] == 0 {
                for t in &self.triangles[node.start as usize..node.end as usize] {
                    let c = [0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0);
                    let r2 = t
                        .iter()
                        .map(|v| dot(sub(*v, c), sub(*v, c)))
                        .fold(0.0f64, f64::max);
                    let e = sub(c, p);
                    let gap = r2.sqrt() + reach;
                    if dot(e, e) <= gap * gap {
                        return false;
                    }
                }
            } else {
                stack[top] = node.children[0];
                stack[top + 1] = node.children[1];
                top += 2;
            }
        }
        true
    }

    /// Writes the winding number at every voxel centre inside the mesh's bounding box into
    /// `grid.values`, and 0 at the others (outside the convex hull, see the module doc).
    ///
    /// The box is visited in blocks of [`BLOCK`]^3 voxels, in parallel over z-slabs of blocks. A
    /// block that no triangle comes near (within the ball around the block's centre holding its
    /// voxel centres, by [`WindingNumberTree::clear_of_surface`]) and whose centre has
    /// `|w| < 0.1` or `|w| > 0.9` gets its centre's value at every voxel: `w` is harmonic off the
    /// surface and, for a closed mesh, constant on that ball, so only the hierarchy's own error
    /// (module doc) separates the two. For a mesh with holes `w` varies smoothly there, and the
    /// 0.4 margin to the threshold keeps the classification. Other blocks are split in eight
    /// and tried again, down to single voxels, which are evaluated. Far inside and far outside
    /// this evaluates one point per 64 voxels, and next to the surface one per 8 where it can.
    pub fn fill_grid(&self, grid: &mut VoxelGrid) {
        self.fill_grid_in_blocks(grid, BLOCK);
    }

    /// [`WindingNumberTree::fill_grid`] starting from blocks of `block`^3 voxels (at least 1)
    /// instead of [`BLOCK`]^3: large grids (SPH's 250,000 interior cells) fill their far inside
    /// and outside from fewer points. The classification is the same; the values in blocks
    /// filled from one point differ from point-wise ones by the hierarchy's error.
    pub fn fill_grid_in_blocks(&self, grid: &mut VoxelGrid, block: usize) {
        let block = block.max(1);
        let [nx, ny, nz] = grid.dims;
        let (origin, side) = (grid.origin, grid.side);
        let (lo, hi) = self.bbox;
        let range = |a: usize, n: usize| {
            // Voxels whose centre lies in [lo, hi] along axis a.
            let first = ((lo[a] - origin[a]) / side - 0.5).ceil().max(0.0) as usize;
            let last = (((hi[a] - origin[a]) / side - 0.5).floor() + 1.0).clamp(0.0, n as f64);
            first.min(n)..(last as usize).max(first.min(n))
        };
        let (xs, ys, zs) = (range(0, nx), range(1, ny), range(2, nz));
        grid.values.fill(0.0);
        if xs.is_empty() || ys.is_empty() || zs.is_empty() {
            return;
        }
        let slab = nx * ny;
        let lattice = Lattice {
            origin,
            side,
            nx,
            slab,
        };
        grid.values[zs.start * slab..zs.end * slab]
            .par_chunks_mut(block * slab)
            .enumerate()
            .for_each(|(b, slabs)| {
                let k0 = zs.start + b * block;
                let k1 = (k0 + block).min(zs.end);
                for j0 in ys.clone().step_by(block) {
                    let j1 = (j0 + block).min(ys.end);
                    for i0 in xs.clone().step_by(block) {
                        let i1 = (i0 + block).min(xs.end);
                        self.fill_block(&lattice, slabs, k0, [i0..i1, j0..j1, k0..k1]);
                    }
                }
            });
    }

    /// Fills the voxels `block` (x, y, z ranges) of the z-slabs `slabs` that begin at slice
    /// `first_slice` (see [`WindingNumberTree::fill_grid`]).
    fn fill_block(
        &self,
        lattice: &Lattice,
        slabs: &mut [f32],
        first_slice: usize,
        block: [Range<usize>; 3],
    ) {
        let centre = |i: usize, a: usize| lattice.origin[a] + (i as f64 + 0.5) * lattice.side;
        let [xs, ys, zs] = &block;
        let spans = [xs.len(), ys.len(), zs.len()];
        let at =
            |i: usize, j: usize, k: usize| (k - first_slice) * lattice.slab + j * lattice.nx + i;
        if spans.iter().all(|&n| n <= 1) {
            let p = [
                centre(xs.start, 0),
                centre(ys.start, 1),
                centre(zs.start, 2),
            ];
            slabs[at(xs.start, ys.start, zs.start)] = self.at(p) as f32;
            return;
        }
        let mid =
            [0, 1, 2].map(|a| 0.5 * (centre(block[a].start, a) + centre(block[a].end - 1, a)));
        let extent = spans.map(|n| (n - 1) as f64 * lattice.side);
        if self.clear_of_surface(mid, 0.5 * dot(extent, extent).sqrt()) {
            let w = self.at(mid);
            if !(0.1..=0.9).contains(&w.abs()) {
                for k in zs.clone() {
                    for j in ys.clone() {
                        slabs[at(xs.start, j, k)..at(xs.end, j, k)].fill(w as f32);
                    }
                }
                return;
            }
        }
        let halves = |r: &Range<usize>| {
            let m = r.start + r.len().div_ceil(2);
            [r.start..m, m..r.end]
        };
        for z in halves(zs) {
            for y in halves(ys) {
                for x in halves(xs) {
                    if !(x.is_empty() || y.is_empty() || z.is_empty()) {
                        self.fill_block(
                            lattice,
                            slabs,
                            first_slice,
                            [x.clone(), y.clone(), z.clone()],
                        );
                    }
                }
            }
        }
    }
}

/// Where a grid's voxels are, for [`WindingNumberTree::fill_block`].
struct Lattice {
    origin: [f64; 3],
    side: f64,
    nx: usize,
    slab: usize,
}

/// Errors on a mesh with no faces or a non-finite vertex (what every winding-number path needs).
pub(crate) fn check_mesh(mesh: &TriMesh) -> Result<(), VolumeError> {
    if mesh.num_faces() == 0 {
        return Err(VolumeError::NoFaces);
    }
    match mesh
        .positions
        .iter()
        .position(|p| p.iter().any(|c| !c.is_finite()))
    {
        Some(vertex) => Err(VolumeError::NonFiniteVertex { vertex }),
        None => Ok(()),
    }
}

/// Builds the subtree over `tris` (which it reorders), appending nodes; returns the node index.
fn build(tris: &mut [[[f64; 3]; 3]], offset: usize, beta: f64, nodes: &mut Vec<Node>) -> u32 {
    let me = nodes.len() as u32;
    let centroid = |t: &[[f64; 3]; 3]| {
        [
            (t[0][0] + t[1][0] + t[2][0]) / 3.0,
            (t[0][1] + t[1][1] + t[2][1]) / 3.0,
            (t[0][2] + t[1][2] + t[2][2]) / 3.0,
        ]
    };
    // Area vectors (half cross products) and the area-weighted centroid.
    let mut area_vector = [0.0; 3];
    let mut weighted = [0.0; 3];
    let mut area_sum = 0.0;
    let mut plain = [0.0; 3];
    for t in tris.iter() {
        let av = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let a = 0.5 * norm(av);
        let c = centroid(t);
        for k in 0..3 {
            area_vector[k] += 0.5 * av[k];
            weighted[k] += a * c[k];
            plain[k] += c[k];
        }
        area_sum += a;
    }
    let centre = if area_sum > 0.0 {
        weighted.map(|w| w / area_sum)
    } else {
        plain.map(|p| p / tris.len() as f64)
    };
    let mut moment = [[0.0; 3]; 3];
    let mut quadratic = [[[0.0; 3]; 3]; 3];
    let mut radius2: f64 = 0.0;
    for t in tris.iter() {
        let av = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        let c = centroid(t);
        let d = sub(c, centre);
        // The triangle's second moment about `centre` per unit area: d d^T plus its covariance
        // about its own centroid, (1/12) sum_k e_k e_k^T with e_k the corners from the centroid.
        let e = [sub(t[0], c), sub(t[1], c), sub(t[2], c)];
        let mut second = [[0.0; 3]; 3];
        for (j, row) in second.iter_mut().enumerate() {
            for (k, m) in row.iter_mut().enumerate() {
                *m = d[j] * d[k]
                    + (e[0][j] * e[0][k] + e[1][j] * e[1][k] + e[2][j] * e[2][k]) / 12.0;
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                moment[i][j] += 0.5 * av[i] * d[j];
                for k in 0..3 {
                    quadratic[i][j][k] += 0.5 * av[i] * second[j][k];
                }
            }
        }
        for corner in t {
            let e = sub(*corner, centre);
            radius2 = radius2.max(dot(e, e));
        }
    }
    nodes.push(Node {
        centre,
        accept2: beta * beta * radius2,
        radius: radius2.sqrt(),
        area_vector,
        moment,
        contractions: [
            [0, 1, 2].map(|k| (0..3).map(|i| quadratic[i][i][k]).sum()),
            [0, 1, 2].map(|i| (0..3).map(|j| quadratic[i][j][j]).sum()),
        ],
        quadratic,
        start: offset as u32,
        end: (offset + tris.len()) as u32,
        children: [0, 0],
    });
    if tris.len() > LEAF_SIZE {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in tris.iter() {
            let c = centroid(t);
            for k in 0..3 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
        let axis = (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0);
        let mid = tris.len() / 2;
        tris.select_nth_unstable_by(mid, |s, t| centroid(s)[axis].total_cmp(&centroid(t)[axis]));
        let (left, right) = tris.split_at_mut(mid);
        let l = build(left, offset, beta, nodes);
        let r = build(right, offset + mid, beta, nodes);
        nodes[me as usize].children = [l, r];
    }
    me
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives::{cube, icosphere, torus};

    /// A deterministic point cloud around and inside `[-s, s]^3` (a simple LCG: no seed needed
    /// beyond the constant, the points only have to be spread).
    fn points(n: usize, s: f64) -> Vec<[f64; 3]> {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * s
        };
        (0..n).map(|_| [next(), next(), next()]).collect()
    }

    #[test]
    fn solid_angle_of_a_cube_face_from_the_centre_is_a_sixth_of_the_sphere() {
        let m = cube();
        let total: f64 = (0..m.num_faces())
            .map(|f| {
                let [a, b, c] = m.corners(f);
                solid_angle(a, b, c, [0.0; 3])
            })
            .sum();
        assert!((total - 4.0 * PI).abs() < 1e-12);
        // Faces 0 and 1 make the z = -1/2 face: 4 pi / 6.
        let face: f64 = (0..2)
            .map(|f| {
                let [a, b, c] = m.corners(f);
                solid_angle(a, b, c, [0.0; 3])
            })
            .sum();
        assert!((face - 4.0 * PI / 6.0).abs() < 1e-12);
    }

    #[test]
    fn one_inside_zero_outside_half_on_the_surface() {
        let sphere = icosphere(3);
        let tree = WindingNumberTree::new(&sphere).unwrap();
        assert!((winding_number_brute_force(&sphere, [0.0; 3]) - 1.0).abs() < 1e-12);
        assert!((tree.at([0.0; 3]) - 1.0).abs() < 1e-2);
        assert!((tree.at([0.3, -0.2, 0.5]) - 1.0).abs() < 1e-2);
        assert!(tree.at([1.5, 0.0, 0.0]).abs() < 1e-2);
        assert!(tree.at([0.0, 9.0, -4.0]).abs() < 1e-6);
        // The centroid of a face is on the surface: 1/2.
        let [a, b, c] = sphere.corners(17);
        let centroid = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
        assert!((winding_number_brute_force(&sphere, centroid) - 0.5).abs() < 1e-9);
        assert!((tree.at(centroid) - 0.5).abs() < 1e-2);
        // A torus: inside the tube 1, in the hole 0.
        let t = torus(1.0, 0.4, 48, 24);
        let tree = WindingNumberTree::new(&t).unwrap();
        assert!((tree.at([1.0, 0.0, 0.0]) - 1.0).abs() < 1e-2);
        assert!(tree.at([0.0, 0.0, 0.0]).abs() < 1e-2);
    }

    #[test]
    fn hierarchy_matches_the_brute_force_sum() {
        for (mesh, s) in [(icosphere(4), 1.3), (torus(1.0, 0.35, 64, 32), 1.6)] {
            let tree = WindingNumberTree::new(&mesh).unwrap();
            let mut worst: f64 = 0.0;
            for p in points(400, s) {
                let err = (tree.at(p) - winding_number_brute_force(&mesh, p)).abs();
                worst = worst.max(err);
            }
            assert!(worst < 1e-2, "worst error {worst}");
            // A larger beta is more exact.
            let exact = WindingNumberTree::with_beta(&mesh, 4.0).unwrap();
            let mut worst6: f64 = 0.0;
            for p in points(400, s) {
                let err = (exact.at(p) - winding_number_brute_force(&mesh, p)).abs();
                worst6 = worst6.max(err);
            }
            assert!(
                worst6 < worst.max(1e-12) && worst6 < 5e-4,
                "beta 4: {worst6}"
            );
        }
    }

    #[test]
    fn a_small_hole_and_flipped_faces_leave_inside_points_inside() {
        let mut mesh = icosphere(4);
        // A hole: drop ten neighbouring faces around face 0 (faces sharing its corners).
        let hole: Vec<usize> = {
            let v = mesh.triangles[0];
            (0..mesh.num_faces())
                .filter(|&f| mesh.triangles[f].iter().any(|x| v.contains(x)))
                .collect()
        };
        assert!(hole.len() >= 8);
        let mut f = 0;
        mesh.triangles.retain(|_| {
            f += 1;
            !hole.contains(&(f - 1))
        });
        // Flip every 25th of the remaining faces.
        for t in mesh.triangles.iter_mut().step_by(25) {
            t.swap(1, 2);
        }
        let tree = WindingNumberTree::new(&mesh).unwrap();
        for p in points(300, 1.4) {
            let r = norm(p);
            // Away from the surface (beyond a face's size), inside and outside are right.
            if (r - 1.0).abs() > 0.12 {
                assert_eq!(is_inside(tree.at(p) as f32), r < 1.0, "{p:?} r={r}");
            }
        }
        // An inward-oriented sphere is still classified by |w|.
        let mut inverted = icosphere(2);
        for t in &mut inverted.triangles {
            t.swap(1, 2);
        }
        let tree = WindingNumberTree::new(&inverted).unwrap();
        assert!((tree.at([0.1, 0.0, 0.0]) + 1.0).abs() < 1e-2);
        assert!(is_inside(tree.at([0.1, 0.0, 0.0]) as f32));
    }

    #[test]
    fn fill_grid_matches_pointwise_evaluation() {
        let mut open = icosphere(4);
        let v0 = open.triangles[0];
        open.triangles.retain(|t| !t.iter().any(|x| v0.contains(x)));
        // Closed meshes: within the hierarchy's error. With a hole, w varies inside a block
        // (by about 0.05 here, near the hole), but the classification must not change.
        for (mesh, side, tolerance) in [
            (torus(1.0, 0.4, 32, 16), 0.1, 1e-2),
            (icosphere(3), 0.04, 1e-2),
            (open, 0.04, 0.1),
        ] {
            let tree = WindingNumberTree::new(&mesh).unwrap();
            let (lo, hi) = mesh.bounding_box().unwrap();
            let mut grid = VoxelGrid::covering(lo, hi, side, 2).unwrap();
            tree.fill_grid(&mut grid);
            for idx in 0..grid.len() {
                let [i, j, k] = grid.coords(idx);
                let c = grid.centre(i, j, k);
                let expect = tree.at(c);
                let got = grid.values[idx];
                // Block-filled voxels carry their block centre's value: within the hierarchy's
                // error; outside the box the grid holds 0 and the true value is below 1/2.
                assert!(
                    (got as f64 - expect).abs() < tolerance || (got == 0.0 && expect.abs() < 0.5),
                    "voxel {i},{j},{k}: {got} vs {expect}"
                );
                assert_eq!(
                    is_inside(got),
                    is_inside(expect as f32),
                    "voxel {i},{j},{k}"
                );
            }
        }
    }

    #[test]
    fn bad_meshes_are_errors() {
        let empty = TriMesh::default();
        assert_eq!(
            WindingNumberTree::new(&empty).unwrap_err(),
            VolumeError::NoFaces
        );
        let mut m = icosphere(1);
        m.positions[5][1] = f64::NAN;
        assert_eq!(
            WindingNumberTree::new(&m).unwrap_err(),
            VolumeError::NonFiniteVertex { vertex: 5 }
        );
    }
}
