//! Holes: `k` geodesic patches removed, each of a given fraction of the surface area.
//!
//! The centres are `k` vertices in farthest-point order from a seeded random start
//! ([`crate::sample::farthest_point_sampling`]), so the holes spread over the surface and do not
//! merge. Around each centre the faces are taken in order of the geodesic distance of their
//! farthest corner from it ([`crate::geodesic::GeodesicSolver`], the exact-window geodesics of
//! the crate), ties broken by face index, until the patch's area reaches the fraction: a patch is
//! a geodesic disk, its area at least the target and at most one face more. Faces already in an
//! earlier patch are skipped, so patches never count the same area twice. Where a patch's rim
//! touches itself at a vertex (a bow-tie of whole faces), the faces at that vertex are removed
//! too, so the rim is made of simple loops and the mesh stays a manifold with boundary.

use crate::geodesic::GeodesicSolver;
use crate::sample::farthest_point_sampling;
use crate::{MeshError, TriMesh};

/// Removes `count` geodesic patches of `fraction` of the area each; returns the mesh and the
/// area removed.
pub fn punch_holes(
    mesh: &TriMesh,
    count: usize,
    fraction: f64,
    seed: u64,
) -> Result<(TriMesh, f64), MeshError> {
    if !(fraction > 0.0 && fraction.is_finite()) || fraction * count as f64 >= 1.0 {
        return Err(MeshError::Invalid(format!(
            "{count} holes of {fraction} of the area each do not fit in the surface"
        )));
    }
    let areas = mesh.face_areas();
    let total: f64 = areas.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(MeshError::Invalid(format!(
            "the surface area is {total}, holes cannot be measured"
        )));
    }
    let centres = farthest_point_sampling(mesh, count, seed);
    let solver = GeodesicSolver::new(mesh);
    let mut removed = vec![false; mesh.num_faces()];
    let mut removed_area = 0.0;
    for c in centres {
        let d = solver.distances_from(&[c]);
        let mut order: Vec<(f64, usize)> = mesh
            .triangles
            .iter()
            .enumerate()
            .map(|(f, t)| (t.iter().map(|&v| d[v as usize]).fold(0.0, f64::max), f))
            .filter(|(r, _)| r.is_finite())
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut patch = 0.0;
        for (_, f) in order {
            if patch >= fraction * total {
                break;
            }
            if removed[f] {
                continue;
            }
            removed[f] = true;
            patch += areas[f];
        }
        removed_area += patch;
    }
    // A disk of whole faces can touch itself at a rim vertex (a bow-tie): the faces at such a
    // vertex go with the hole too, until the rim is a set of simple loops.
    for _ in 0..16 {
        let kept = TriMesh {
            positions: mesh.positions.clone(),
            triangles: kept_faces(mesh, &removed),
        };
        let index: Vec<usize> = (0..mesh.num_faces()).filter(|&f| !removed[f]).collect();
        let topo = crate::topology::Topology::new(&kept);
        let pinched = topo.non_manifold_vertices();
        if pinched.is_empty() {
            break;
        }
        for v in pinched {
            for &f in topo.vertex_faces(v as usize) {
                let g = index[f as usize];
                if !removed[g] {
                    removed[g] = true;
                    removed_area += areas[g];
                }
            }
        }
    }
    let triangles = kept_faces(mesh, &removed);
    let (out, _) = crate::repair::repair(
        &TriMesh {
            positions: mesh.positions.clone(),
            triangles,
        },
        &crate::repair::RepairSteps {
            drop_unreferenced: true,
            ..Default::default()
        },
    );
    Ok((out, removed_area))
}

fn kept_faces(mesh: &TriMesh, removed: &[bool]) -> Vec<[u32; 3]> {
    mesh.triangles
        .iter()
        .zip(removed)
        .filter(|(_, &r)| !r)
        .map(|(t, _)| *t)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check;
    use crate::primitives::icosphere;

    #[test]
    fn removes_the_asked_area_in_separate_holes() {
        let m = icosphere(4);
        let total = m.total_area();
        let max_face = m.face_areas().into_iter().fold(0.0, f64::max);
        let (h, removed) = punch_holes(&m, 5, 0.01, 3).unwrap();
        assert!((m.total_area() - h.total_area() - removed).abs() < 1e-9);
        // One face over per hole, and a few more where a rim pinch was opened.
        assert!(removed >= 0.05 * total && removed <= 0.05 * total + 20.0 * max_face);
        let r = check(&h);
        assert_eq!(r.non_manifold_vertices, 0);
        // Five separate disks: five boundary loops on a sphere with five holes (genus 0).
        assert_eq!(r.boundary_loops, 5, "{r:?}");
        assert_eq!(r.components, 1);
        assert_eq!(h, punch_holes(&m, 5, 0.01, 3).unwrap().0);
        assert_ne!(h, punch_holes(&m, 5, 0.01, 4).unwrap().0);
    }

    #[test]
    fn impossible_holes_are_errors() {
        let m = icosphere(2);
        assert!(punch_holes(&m, 5, 0.3, 0).is_err());
        assert!(punch_holes(&m, 1, 0.0, 0).is_err());
    }
}
