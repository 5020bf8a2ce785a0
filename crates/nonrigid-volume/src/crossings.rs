//! Exact winding numbers of a closed triangle mesh at the voxel centres of a grid, by signed
//! ray crossings along the grid's x lines; and [`WindingNumbers`], which uses them when the
//! mesh is closed and the hierarchy of [`crate::winding`] when it is not.
//!
//! **What is computed.** A mesh is *closed* here when, as a 2-chain, it has no boundary: every
//! edge is used as often in one direction as in the other (any number of faces per edge, any
//! self-intersection). Off the surface its generalised winding number (Jacobson et al. 2013)
//! is then an integer, the signed number of times any ray from the point crosses the surface
//! (their section 3: the solid angles of a closed chain sum to `4 pi` times the degree). Here
//! the rays run along +x from `x = -inf` to each voxel centre of a line `(y_j, z_k)`: every
//! triangle whose projection on the (y, z) plane contains `(y_j, z_k)` contributes one crossing
//! at the x of its plane there, `+1` when it faces -x (the ray enters) and `-1` when it faces
//! +x, and a voxel's value is the sum over the crossings before it.
//!
//! **Exactness.** Whether a projected triangle contains a line's point is decided by exact
//! orientation predicates (Shewchuk's, from the `robust` crate), and a point on a projected edge
//! or vertex is moved symbolically to `(y + eps, z + eps^2)` (simulation of simplicity,
//! Edelsbrunner and Muecke 1990), so every line meets a closed chain in a consistent set of
//! crossings: none is counted twice or missed where two triangles share an edge, and the
//! crossings of each line sum to zero (checked, [`ClosedSurface::fill_grid`] returns the lines
//! that do not, and [`WindingNumbers`] then falls back to the hierarchy). Only the x of a
//! crossing is rounded, so only a voxel centre within rounding of the surface can differ from
//! the true winding number.
//!
//! **Why.** The hierarchy evaluates a point in `O(log n)` node visits when the surface is far
//! and in many exact solid angles when it is near. A noisy scan puts most of a thin shape's
//! voxels near some triangle: at 2% of the diagonal of vertex noise a 3,000-vertex mesh took
//! 13 s per grid of 250,000 interior voxels against 0.9 s clean. Crossings cost one exact test
//! per (triangle, covered line) and a sort per line, whatever the noise. On an open mesh
//! (holes, a partial scan) the generalised winding number is not an integer and ray counts are
//! wrong, so [`WindingNumbers`] keeps the hierarchy there.
//!
//! Hand-written: no Rust crate voxelises a mesh by exact crossings; `robust` supplies the
//! predicates.

use crate::grid::VoxelGrid;
use crate::winding::{check_mesh, WindingNumberTree};
use crate::VolumeError;
use nonrigid_mesh::TriMesh;
use rayon::prelude::*;
use robust::{orient2d, Coord};
use std::collections::HashMap;
use std::sync::OnceLock;

/// Whether `mesh` is a closed 2-chain: every edge `{a, b}` is used as often as `a -> b` as
/// `b -> a` (edges of a face with a repeated vertex are ignored).
pub fn is_closed(mesh: &TriMesh) -> bool {
    let mut balance: HashMap<(u32, u32), i32> = HashMap::with_capacity(3 * mesh.num_faces() / 2);
    for t in &mesh.triangles {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            if a == b {
                continue;
            }
            let (key, step) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
            *balance.entry(key).or_insert(0) += step;
        }
    }
    balance.values().all(|&n| n == 0)
}

/// The triangles of a closed mesh, ready to give exact winding numbers on grids.
#[derive(Debug, Clone)]
pub struct ClosedSurface {
    /// Corners of every face, in the mesh's order.
    triangles: Vec<[[f64; 3]; 3]>,
}

impl ClosedSurface {
    /// The surface of `mesh`, or `None` when the mesh is not closed ([`is_closed`]). Errors on
    /// a mesh with no faces or a non-finite vertex.
    pub fn new(mesh: &TriMesh) -> Result<Option<Self>, VolumeError> {
        check_mesh(mesh)?;
        if !is_closed(mesh) {
            return Ok(None);
        }
        let triangles = (0..mesh.num_faces()).map(|f| mesh.corners(f)).collect();
        Ok(Some(ClosedSurface { triangles }))
    }

    /// Writes the winding number at every voxel centre of `grid` into `grid.values` (an
    /// integer; 0 outside the surface). Returns the number of x lines whose crossings do not
    /// sum to zero, which is 0 for a closed surface (module doc): a non-zero count means the
    /// values of those lines are wrong.
    pub fn fill_grid(&self, grid: &mut VoxelGrid) -> usize {
        let [nx, ny, nz] = grid.dims;
        let (origin, side) = (grid.origin, grid.side);
        let slab = nx * ny;
        let centre = |i: usize, a: usize| origin[a] + (i as f64 + 0.5) * side;
        // Index range of the voxel centres along axis `a` that can lie in [lo, hi], one
        // spare on each side (the exact test decides).
        let covered = |lo: f64, hi: f64, a: usize, n: usize| -> Option<(usize, usize)> {
            let first = ((lo - origin[a]) / side - 0.5).floor() - 1.0;
            let last = ((hi - origin[a]) / side - 0.5).ceil() + 1.0;
            if last < 0.0 || first > (n - 1) as f64 {
                return None;
            }
            Some((first.max(0.0) as usize, (last as usize).min(n - 1)))
        };
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); nz];
        for (t, tri) in self.triangles.iter().enumerate() {
            let (lo, hi) = span(tri, 2);
            if let Some((k0, k1)) = covered(lo, hi, 2, nz) {
                for bucket in &mut buckets[k0..=k1] {
                    bucket.push(t as u32);
                }
            }
        }
        grid.values
            .par_chunks_mut(slab)
            .zip(buckets.par_iter())
            .enumerate()
            .map(|(k, (values, bucket))| {
                let z = centre(k, 2);
                let mut hits: Vec<(u32, f64, f32)> = Vec::new();
                for &t in bucket {
                    let tri = &self.triangles[t as usize];
                    let (lo, hi) = span(tri, 1);
                    let Some((j0, j1)) = covered(lo, hi, 1, ny) else {
                        continue;
                    };
                    let [a, b, c] = tri.map(|v| Coord { x: v[1], y: v[2] });
                    let orientation = orient2d(a, b, c);
                    if orientation == 0.0 {
                        continue;
                    }
                    let want = if orientation > 0.0 { 1 } else { -1 };
                    // The ray runs along +x; the face's normal has x component `orientation`,
                    // so a face seen clockwise in (y, z) faces -x and the ray enters there.
                    let step = -want as f32;
                    for j in j0..=j1 {
                        let p = Coord {
                            x: centre(j, 1),
                            y: z,
                        };
                        let (ea, eb, ec) =
                            (orient2d(b, c, p), orient2d(c, a, p), orient2d(a, b, p));
                        if perturbed_sign(ea, b, c) != want
                            || perturbed_sign(eb, c, a) != want
                            || perturbed_sign(ec, a, b) != want
                        {
                            continue;
                        }
                        let x = (ea * tri[0][0] + eb * tri[1][0] + ec * tri[2][0]) / (ea + eb + ec);
                        hits.push((j as u32, x, step));
                    }
                }
                hits.sort_unstable_by(|p, q| p.0.cmp(&q.0).then(p.1.total_cmp(&q.1)));
                values.fill(0.0);
                let mut broken = 0;
                for line in hits.chunk_by(|p, q| p.0 == q.0) {
                    let j = line[0].0 as usize;
                    let row = &mut values[j * nx..(j + 1) * nx];
                    let (mut w, mut next) = (0.0f32, 0);
                    for (i, value) in row.iter_mut().enumerate() {
                        let x = centre(i, 0);
                        while next < line.len() && line[next].1 < x {
                            w += line[next].2;
                            next += 1;
                        }
                        *value = w;
                    }
                    // The crossings past the last centre complete the line's sum.
                    let total = w + line[next..].iter().map(|h| h.2).sum::<f32>();
                    if total != 0.0 {
                        broken += 1;
                    }
                }
                broken
            })
            .sum()
    }
}

/// The sign of the edge function `e = orient2d(a, b, p)` at `p` moved to `p + (eps, eps^2)`:
/// the sign of `e`, else of `a.y - b.y`, else of `b.x - a.x` (0 only when `a = b`).
fn perturbed_sign(e: f64, a: Coord<f64>, b: Coord<f64>) -> i32 {
    let sign = |v: f64| (v > 0.0) as i32 - (v < 0.0) as i32;
    match sign(e) {
        0 => match sign(a.y - b.y) {
            0 => sign(b.x - a.x),
            s => s,
        },
        s => s,
    }
}

/// The smallest and largest coordinate `axis` of a triangle's corners.
fn span(tri: &[[f64; 3]; 3], axis: usize) -> (f64, f64) {
    let v = tri.map(|p| p[axis]);
    (v[0].min(v[1]).min(v[2]), v[0].max(v[1]).max(v[2]))
}

/// Winding numbers of a mesh on voxel grids: exact crossings ([`ClosedSurface`]) for a closed
/// mesh, the hierarchy ([`WindingNumberTree`]) for an open one or where crossings fail their
/// check (module doc).
#[derive(Debug)]
pub struct WindingNumbers {
    /// The closed surface, when the mesh is closed.
    closed: Option<ClosedSurface>,
    /// The hierarchy, built when first needed.
    tree: OnceLock<Result<WindingNumberTree, VolumeError>>,
    /// The mesh, to build the hierarchy from.
    mesh: TriMesh,
}

impl WindingNumbers {
    /// Prepares `mesh`; errors on a mesh with no faces or a non-finite vertex.
    pub fn new(mesh: &TriMesh) -> Result<Self, VolumeError> {
        Ok(WindingNumbers {
            closed: ClosedSurface::new(mesh)?,
            tree: OnceLock::new(),
            mesh: mesh.clone(),
        })
    }

    /// Whether the grids come from exact crossings (the mesh is closed).
    pub fn is_exact(&self) -> bool {
        self.closed.is_some()
    }

    /// The winding numbers at `grid`'s voxel centres, as [`WindingNumberTree::fill_grid`]
    /// gives them for an open mesh and exactly for a closed one.
    pub fn fill_grid(&self, grid: &mut VoxelGrid) -> Result<(), VolumeError> {
        self.fill_grid_in_blocks(grid, crate::winding::BLOCK)
    }

    /// [`WindingNumbers::fill_grid`], with `block` passed to
    /// [`WindingNumberTree::fill_grid_in_blocks`] when the hierarchy is used.
    pub fn fill_grid_in_blocks(
        &self,
        grid: &mut VoxelGrid,
        block: usize,
    ) -> Result<(), VolumeError> {
        if let Some(closed) = &self.closed {
            if closed.fill_grid(grid) == 0 {
                return Ok(());
            }
        }
        let tree = self
            .tree
            .get_or_init(|| WindingNumberTree::new(&self.mesh))
            .as_ref()
            .map_err(Clone::clone)?;
        tree.fill_grid_in_blocks(grid, block);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives::{cube, icosphere, torus};

    /// The grid of side `side` covering `mesh` with one spare voxel.
    fn grid_over(mesh: &TriMesh, side: f64) -> VoxelGrid {
        let (lo, hi) = mesh.bounding_box().unwrap();
        VoxelGrid::covering(lo, hi, side, 1).unwrap()
    }

    /// `mesh` with every vertex moved by Gaussian noise of deviation `sigma` (isotropic).
    fn noisy(mesh: &TriMesh, sigma: f64, seed: u64) -> TriMesh {
        // SplitMix64 uniforms; the sum of 12 is a good enough Gaussian for a test.
        let mut state = seed;
        let mut uniform = move || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut out = mesh.clone();
        for p in &mut out.positions {
            for c in p.iter_mut() {
                let g: f64 = (0..12).map(|_| uniform()).sum::<f64>() - 6.0;
                *c += sigma * g;
            }
        }
        out
    }

    #[test]
    fn closedness_counts_edge_directions() {
        assert!(is_closed(&icosphere(2)));
        assert!(is_closed(&torus(1.0, 0.3, 16, 8)));
        let mut open = icosphere(2);
        open.triangles.pop();
        assert!(!is_closed(&open));
        // A face repeated with its orientation kept is a boundary; repeated reversed, not.
        let mut doubled = icosphere(1);
        let t = doubled.triangles[0];
        doubled.triangles.push(t);
        assert!(!is_closed(&doubled));
        doubled.triangles.push([t[0], t[2], t[1]]);
        assert!(is_closed(&doubled));
        assert!(ClosedSurface::new(&open).unwrap().is_none());
    }

    #[test]
    fn sphere_is_one_inside_and_zero_outside() {
        let sphere = icosphere(4);
        let mut grid = grid_over(&sphere, 0.05);
        assert_eq!(
            ClosedSurface::new(&sphere)
                .unwrap()
                .unwrap()
                .fill_grid(&mut grid),
            0
        );
        let [nx, ny, _] = grid.dims;
        for (idx, &w) in grid.values.iter().enumerate() {
            let ijk = [idx % nx, (idx / nx) % ny, idx / (nx * ny)];
            let r = (0..3)
                .map(|a| (grid.origin[a] + (ijk[a] as f64 + 0.5) * grid.side).powi(2))
                .sum::<f64>()
                .sqrt();
            // The icosphere lies between radius cos(its largest facet angle) and 1.
            if r < 0.99 {
                assert_eq!(w, 1.0, "r = {r}");
            } else if r > 1.0 {
                assert_eq!(w, 0.0, "r = {r}");
            }
        }
    }

    #[test]
    fn lines_through_vertices_and_edges_count_once() {
        // Voxel centres on the cube's vertices, edges, faces and diagonals: every line meets
        // projected edges and vertices exactly, which the perturbation must resolve.
        let mesh = cube();
        let (lo, hi) = mesh.bounding_box().unwrap();
        let side = (hi[0] - lo[0]) / 4.0;
        let origin = lo.map(|c| c - 1.5 * side);
        let mut grid = VoxelGrid::new(origin, side, [7, 7, 7]).unwrap();
        assert_eq!(
            ClosedSurface::new(&mesh)
                .unwrap()
                .unwrap()
                .fill_grid(&mut grid),
            0
        );
        for k in 0..7 {
            for j in 0..7 {
                for i in 0..7 {
                    let w = grid.values[i + 7 * (j + 7 * k)];
                    let strictly = [i, j, k].iter().all(|&n| (2..=4).contains(&n));
                    let outside = [i, j, k].iter().any(|&n| n == 0 || n == 6);
                    if strictly {
                        assert_eq!(w, 1.0, "({i}, {j}, {k})");
                    } else if outside {
                        assert_eq!(w, 0.0, "({i}, {j}, {k})");
                    } else {
                        // On the surface: one side or the other.
                        assert!(w == 0.0 || w == 1.0, "({i}, {j}, {k}): {w}");
                    }
                }
            }
        }
    }

    #[test]
    fn overlaps_add_and_inverted_faces_subtract() {
        let a = icosphere(3);
        let mut b = icosphere(3);
        for p in &mut b.positions {
            p[0] += 0.8;
        }
        let offset = a.num_vertices() as u32;
        let mut both = a.clone();
        both.positions.extend(b.positions.iter().copied());
        both.triangles
            .extend(b.triangles.iter().map(|t| t.map(|v| v + offset)));
        let surface = ClosedSurface::new(&both).unwrap().unwrap();
        let mut grid = VoxelGrid::new([0.3, -0.05, -0.05], 0.1, [1, 1, 1]).unwrap();
        surface.fill_grid(&mut grid);
        assert_eq!(grid.values[0], 2.0);
        let mut inverted = a.clone();
        for t in &mut inverted.triangles {
            t.swap(1, 2);
        }
        let mut grid = VoxelGrid::new([-0.05; 3], 0.1, [1, 1, 1]).unwrap();
        ClosedSurface::new(&inverted)
            .unwrap()
            .unwrap()
            .fill_grid(&mut grid);
        assert_eq!(grid.values[0], -1.0);
    }

    #[test]
    fn crossings_agree_with_the_hierarchy_on_self_intersecting_noise() {
        // Noise of the order of the edge length folds the surface through itself: winding
        // numbers of 2 and -1 appear, and most voxels lie near some triangle.
        for (mesh, sigma, side) in [
            (icosphere(3), 0.08, 0.04),
            (torus(1.0, 0.35, 40, 16), 0.06, 0.05),
        ] {
            let mesh = noisy(&mesh, sigma, 7);
            let tree = WindingNumberTree::with_beta(&mesh, 4.0).unwrap();
            let mut exact = grid_over(&mesh, side);
            assert_eq!(
                ClosedSurface::new(&mesh)
                    .unwrap()
                    .unwrap()
                    .fill_grid(&mut exact),
                0
            );
            let mut reference = exact.clone();
            tree.fill_grid(&mut reference);
            let (mut compared, mut unusual) = (0, 0);
            for (&w, &g) in exact.values.iter().zip(&reference.values) {
                if (g - g.round()).abs() < 0.05 {
                    assert_eq!(w, g.round(), "crossings {w}, hierarchy {g}");
                    compared += 1;
                    unusual += (w != 0.0 && w != 1.0) as usize;
                } else {
                    // Within the hierarchy's error of the surface: a neighbouring integer.
                    assert!((w - g).abs() < 1.0, "crossings {w}, hierarchy {g}");
                }
            }
            assert!(
                compared > exact.len() * 9 / 10,
                "{compared} of {}",
                exact.len()
            );
            assert!(unusual > 0, "the noise should fold the surface");
        }
    }

    #[test]
    fn winding_numbers_pick_crossings_for_closed_meshes_only() {
        let sphere = icosphere(3);
        let closed = WindingNumbers::new(&sphere).unwrap();
        assert!(closed.is_exact());
        let mut open_mesh = sphere.clone();
        open_mesh.triangles.truncate(open_mesh.num_faces() - 4);
        let open = WindingNumbers::new(&open_mesh).unwrap();
        assert!(!open.is_exact());
        let mut a = grid_over(&sphere, 0.1);
        let mut b = a.clone();
        open.fill_grid(&mut a).unwrap();
        WindingNumberTree::new(&open_mesh)
            .unwrap()
            .fill_grid(&mut b);
        assert_eq!(a.values, b.values);
        assert!(matches!(
            WindingNumbers::new(&TriMesh {
                positions: vec![[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                triangles: vec![[0, 1, 2]],
            }),
            Err(VolumeError::NonFiniteVertex { vertex: 0 })
        ));
    }
}
