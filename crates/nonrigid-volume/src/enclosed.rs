//! Volumes: the volume a triangle mesh encloses, by the divergence theorem, and the volume of the
//! voxels a winding-number grid classifies as inside.
//!
//! **Divergence theorem.** For a closed surface oriented outward,
//! `V = (1/3) \int_S x . n dA = (1/6) sum_t (a_t - o) . ((b_t - o) x (c_t - o))`, a sum of signed
//! tetrahedra from any reference point `o`. The sum is exact for a closed mesh whatever `o`; for a
//! mesh with holes it depends on `o` (it is the volume of the mesh closed by the cones from `o`
//! over the holes), so `o` is the mean vertex, which keeps those cones small for small holes. The
//! sign says the orientation: negative when the faces point inward.

use crate::crossings::WindingNumbers;
use crate::grid::VoxelGrid;
use crate::winding::is_inside;
use crate::VolumeError;
use nonrigid_mesh::trimesh::{cross, dot, sub};
use nonrigid_mesh::TriMesh;

/// The signed volume enclosed by `mesh` (positive for outward faces), by the divergence theorem
/// about the mean vertex; 0 for a mesh with no faces.
pub fn enclosed_volume(mesh: &TriMesh) -> f64 {
    if mesh.num_faces() == 0 || mesh.positions.is_empty() {
        return 0.0;
    }
    let n = mesh.positions.len() as f64;
    let mut o = [0.0; 3];
    for p in &mesh.positions {
        for k in 0..3 {
            o[k] += p[k] / n;
        }
    }
    let sum: f64 = (0..mesh.num_faces())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            dot(sub(a, o), cross(sub(b, o), sub(c, o)))
        })
        .sum();
    sum / 6.0
}

/// The winding numbers of `mesh` at the centres of a grid of voxel side `side` covering its
/// bounding box with `margin` voxels to spare on every side.
pub fn winding_grid(mesh: &TriMesh, side: f64, margin: usize) -> Result<VoxelGrid, VolumeError> {
    let winding = WindingNumbers::new(mesh)?;
    let (lo, hi) = mesh.bounding_box().ok_or(VolumeError::NoFaces)?;
    let mut grid = VoxelGrid::covering(lo, hi, side, margin)?;
    winding.fill_grid(&mut grid)?;
    Ok(grid)
}

/// The total volume of the voxels of a winding-number grid whose centres are inside
/// (`|w| > 1/2`).
pub fn inside_volume(winding: &VoxelGrid) -> f64 {
    winding.values.iter().filter(|&&w| is_inside(w)).count() as f64 * winding.voxel_volume()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::primitives::{cube, icosphere, torus};
    use std::f64::consts::PI;

    /// The box `size` scaled from the unit cube, rotated by a generic rotation (an axis-aligned
    /// box would count whole layers of voxels at once) and shifted.
    fn boxed(size: [f64; 3], shift: [f64; 3]) -> TriMesh {
        let mut m = cube();
        // Rotation about the unit axis (2, 3, 6)/7 by 0.7 rad (Rodrigues).
        let axis = [2.0 / 7.0, 3.0 / 7.0, 6.0 / 7.0];
        let (sin, cos) = 0.7f64.sin_cos();
        for p in &mut m.positions {
            let q = [p[0] * size[0], p[1] * size[1], p[2] * size[2]];
            let kxq = cross(axis, q);
            let kq = dot(axis, q);
            for k in 0..3 {
                p[k] = q[k] * cos + kxq[k] * sin + axis[k] * kq * (1.0 - cos) + shift[k];
            }
        }
        m
    }

    #[test]
    fn divergence_theorem_volumes() {
        let b = boxed([1.0, 0.6, 0.4], [3.0, -2.0, 7.0]);
        assert!((enclosed_volume(&b) - 0.24).abs() < 1e-12);
        let s = icosphere(5);
        assert!((enclosed_volume(&s) / (4.0 / 3.0 * PI) - 1.0).abs() < 2e-3);
        let t = torus(1.0, 0.3, 256, 128);
        let analytic = 2.0 * PI * PI * 1.0 * 0.09;
        assert!((enclosed_volume(&t) / analytic - 1.0).abs() < 1e-3);
        // Inward faces: the same volume, negative.
        let mut inv = b.clone();
        for t in &mut inv.triangles {
            t.swap(1, 2);
        }
        assert!((enclosed_volume(&inv) + 0.24).abs() < 1e-12);
        assert_eq!(enclosed_volume(&TriMesh::default()), 0.0);
    }

    #[test]
    fn voxel_volumes_are_within_two_percent_of_the_analytic_ones() {
        let cases: Vec<(&str, TriMesh, f64, f64)> = vec![
            ("sphere", icosphere(4), 4.0 / 3.0 * PI, 0.06),
            (
                "torus",
                torus(1.0, 0.35, 96, 48),
                2.0 * PI * PI * 0.35 * 0.35,
                0.04,
            ),
            (
                "box",
                boxed([1.0, 0.6, 0.4], [0.013, 0.021, -0.017]),
                0.24,
                0.037,
            ),
        ];
        for (name, mesh, analytic, side) in cases {
            let grid = winding_grid(&mesh, side, 1).unwrap();
            let v = inside_volume(&grid);
            assert!(
                (v / analytic - 1.0).abs() < 0.02,
                "{name}: voxels {v}, analytic {analytic}"
            );
        }
    }

    #[test]
    fn voxel_volume_survives_a_hole_and_flipped_faces() {
        let mut mesh = icosphere(4);
        let v0 = mesh.triangles[100];
        mesh.triangles.retain(|t| !t.iter().any(|x| v0.contains(x)));
        for t in mesh.triangles.iter_mut().step_by(20) {
            t.swap(1, 2);
        }
        let grid = winding_grid(&mesh, 0.06, 1).unwrap();
        let v = inside_volume(&grid);
        assert!((v / (4.0 / 3.0 * PI) - 1.0).abs() < 0.02, "{v}");
    }
}
