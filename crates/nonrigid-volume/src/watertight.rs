//! Any triangle soup to a closed, oriented, 2-manifold mesh of one component: the automatic
//! watertight preprocessing SHREC'15 asks for as future work (Lian et al. 2015, section 7).
//!
//! 0. **Orientation:** vertices at exactly the same position are welded and face orientation is
//!    made consistent, closed patches outward ([`nonrigid_mesh::repair`]'s `weld` and `orient`
//!    steps), so that many flipped faces (a fifth of them, say, where a few would only disturb
//!    the winding number near themselves) do not cancel each other's contribution.
//! 1. **Inside/outside** by the generalised winding number (Jacobson, Kavan and Sorkine-Hornung
//!    2013; [`crate::WindingNumbers`]: exact ray crossings when the oriented soup is closed,
//!    the fast hierarchy otherwise) at the centres of a grid of `resolution` voxels
//!    along the bounding box's longest side and two voxels of margin. The winding number
//!    ignores what breaks the other tests: holes (it varies smoothly across a gap, so the 1/2
//!    level closes it with a cap), flipped faces (a few change it only near themselves), all
//!    faces inward (its absolute value is used), duplicated faces and intersecting parts (the
//!    inside of a union has `|w| >= 1`), and inner structures (a shell inside the solid raises
//!    `w` to 2 there, still inside).
//! 2. **Surface** of `|w| = 1/2` by marching tetrahedra ([`crate::surface`]): closed and
//!    manifold by construction, oriented outward.
//! 3. **One component:** the component enclosing the largest volume is kept; separate
//!    fragments and inner cavity surfaces go.
//! 4. **Simplified** by quadric-error decimation
//!    ([`nonrigid_mesh::perturb::decimate`], link condition and no-flip test, so it stays closed
//!    and manifold) to the input's number of referenced vertices, or left as extracted when it
//!    has fewer.
//!
//! **Accuracy.** Where the input is closed, `|w|` jumps from about 0 to about 1 across the
//! surface, so the interpolated 1/2 crossing lies in a lattice cell the surface passes
//! through: within a cell diagonal, `sqrt(3) h` for voxel side `h`, and in practice within
//! about `h/2`. Decimation then adds its own quadric error. The tests bound the two-sided
//! Hausdorff distance by `2 h` on closed and defective inputs (holes up to a few voxels across,
//! flipped faces, duplicates); across a hole the cap is the winding number's minimal-like
//! surface, within the hole's radius of the rim. Features thinner than about one voxel can
//! vanish or break off (and then go with step 3): raise `resolution` for thin parts.

use crate::surface::extract_isosurface;
use crate::{enclosed_volume, winding_grid, VolumeError};
use nonrigid_mesh::check::check;
use nonrigid_mesh::perturb::decimate::{decimate, Target};
use nonrigid_mesh::topology::Topology;
use nonrigid_mesh::TriMesh;

/// Default voxels along the longest side of the bounding box.
pub const DEFAULT_RESOLUTION: usize = 100;

/// Margin of outside voxels around the bounding box.
const MARGIN: usize = 2;

/// What [`make_watertight`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct WatertightLog {
    /// Voxel side used.
    pub voxel_side: f64,
    /// Vertices of the extracted surface, before simplification.
    pub extracted_vertices: usize,
    /// Components of the extracted surface (all but one dropped).
    pub extracted_components: usize,
    /// Vertices asked of the simplification.
    pub target_vertices: usize,
    /// Faces the orientation step flipped.
    pub faces_flipped: usize,
}

/// Makes `mesh` watertight (see the module doc) with `resolution` voxels along the longest
/// side of its bounding box (at least 8).
pub fn make_watertight(
    mesh: &TriMesh,
    resolution: usize,
) -> Result<(TriMesh, WatertightLog), VolumeError> {
    if resolution < 8 {
        return Err(VolumeError::InvalidGrid(format!(
            "resolution {resolution} is below 8 voxels along the longest side"
        )));
    }
    if mesh.num_faces() == 0 {
        return Err(VolumeError::NoFaces);
    }
    if let Some(v) = mesh
        .positions
        .iter()
        .position(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(VolumeError::NonFiniteVertex { vertex: v });
    }
    let (lo, hi) = mesh.bounding_box().ok_or(VolumeError::NoFaces)?;
    let longest = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    if longest <= 0.0 || longest.is_nan() {
        return Err(VolumeError::NoVolume(0.0));
    }
    let side = longest / resolution as f64;
    let (oriented, repaired) = nonrigid_mesh::repair::repair(
        mesh,
        &nonrigid_mesh::repair::RepairSteps {
            weld_duplicates: true,
            orient: true,
            ..Default::default()
        },
    );
    let mut grid = winding_grid(&oriented, side, MARGIN)?;
    for w in &mut grid.values {
        *w = w.abs();
    }
    let surface = extract_isosurface(&grid, 0.5);
    if surface.num_faces() == 0 {
        return Err(VolumeError::NoInterior { side });
    }
    let comps = Topology::new(&surface).components();
    let mut volume = vec![0.0; comps.count];
    for (f, &c) in comps.face_labels.iter().enumerate() {
        let [a, b, d] = surface.corners(f);
        volume[c as usize] +=
            nonrigid_mesh::trimesh::dot(a, nonrigid_mesh::trimesh::cross(b, d)) / 6.0;
    }
    let best = (0..comps.count)
        .max_by(|&a, &b| volume[a].total_cmp(&volume[b]).then(b.cmp(&a)))
        .unwrap_or(0);
    let kept: Vec<[u32; 3]> = surface
        .triangles
        .iter()
        .zip(&comps.face_labels)
        .filter(|(_, &c)| c as usize == best)
        .map(|(t, _)| *t)
        .collect();
    let (one, _) = nonrigid_mesh::repair::repair(
        &TriMesh {
            positions: surface.positions.clone(),
            triangles: kept,
        },
        &nonrigid_mesh::repair::RepairSteps {
            drop_unreferenced: true,
            ..Default::default()
        },
    );
    let referenced = Topology::new(mesh).num_referenced_vertices().max(4);
    let out = if one.num_vertices() > referenced {
        decimate(&one, Target::Vertices(referenced))
            .map_err(|e| VolumeError::InvalidGrid(e.to_string()))?
    } else {
        one.clone()
    };
    let log = WatertightLog {
        voxel_side: side,
        extracted_vertices: surface.num_vertices(),
        extracted_components: comps.count,
        target_vertices: referenced,
        faces_flipped: repaired.faces_flipped,
    };
    let r = check(&out);
    if !(r.watertight && r.components == 1) || enclosed_volume(&out) <= 0.0 {
        // Cannot happen by construction; reported rather than returned as a false success.
        return Err(VolumeError::NoVolume(enclosed_volume(&out)));
    }
    Ok((out, log))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonrigid_mesh::distance::{hausdorff, one_sided_hausdorff};
    use nonrigid_mesh::primitives::{icosphere, torus};

    fn assert_watertight(m: &TriMesh) {
        let r = check(m);
        assert!(r.watertight && r.components == 1, "{r:?}");
        assert!(enclosed_volume(m) > 0.0);
    }

    fn concat(a: &TriMesh, b: &TriMesh) -> TriMesh {
        let mut m = a.clone();
        let off = m.positions.len() as u32;
        m.positions.extend(&b.positions);
        m.triangles
            .extend(b.triangles.iter().map(|t| t.map(|v| v + off)));
        m
    }

    fn moved(m: &TriMesh, d: [f64; 3], s: f64) -> TriMesh {
        let mut m = m.clone();
        for p in &mut m.positions {
            *p = [0, 1, 2].map(|k| s * p[k] + d[k]);
        }
        m
    }

    const RES: usize = 24;

    #[test]
    fn holes_and_flipped_faces_are_closed_within_two_voxels() {
        let sphere = icosphere(2);
        let h = 2.0 / RES as f64;
        // Holes: every 23rd face removed (small holes a voxel or so across).
        let mut holed = sphere.clone();
        holed.triangles = sphere
            .triangles
            .iter()
            .enumerate()
            .filter(|(f, _)| f % 23 != 0)
            .map(|(_, t)| *t)
            .collect();
        assert!(!check(&holed).watertight);
        // Flipped faces: every 17th face reversed.
        let mut flipped = sphere.clone();
        for (f, t) in flipped.triangles.iter_mut().enumerate() {
            if f % 17 == 0 {
                t.swap(1, 2);
            }
        }
        assert!(!check(&flipped).watertight);
        // A fifth of the faces flipped.
        let mut fifth = sphere.clone();
        for (f, t) in fifth.triangles.iter_mut().enumerate() {
            if f % 5 == 1 {
                t.swap(1, 2);
            }
        }
        // All faces inward.
        let mut inward = sphere.clone();
        for t in &mut inward.triangles {
            t.swap(1, 2);
        }
        for (name, input) in [
            ("holes", &holed),
            ("flipped", &flipped),
            ("a fifth flipped", &fifth),
            ("inward", &inward),
        ] {
            let (out, log) = make_watertight(input, RES).unwrap();
            assert_watertight(&out);
            assert!(out.num_vertices() <= sphere.num_vertices());
            assert!((log.voxel_side - h).abs() < 1e-12);
            let d = hausdorff(&out, &sphere, 3000, 0);
            assert!(d < 2.0 * h, "{name}: {d} vs {}", 2.0 * h);
        }
    }

    #[test]
    fn duplicates_intersections_and_inner_parts_go() {
        let h = 2.0 / RES as f64;
        let sphere = icosphere(2);
        // Duplicated: the sphere twice (every face and vertex repeated).
        let twice = concat(&sphere, &sphere);
        let (out, _) = make_watertight(&twice, RES).unwrap();
        assert_watertight(&out);
        assert!(hausdorff(&out, &sphere, 3000, 1) < 2.0 * h);
        // Inner structure: a small sphere inside, and a fragment far outside, both dropped.
        let soup = concat(
            &concat(&sphere, &moved(&sphere, [0.1, 0.0, 0.0], 0.4)),
            &moved(&sphere, [3.0, 0.0, 0.0], 0.05),
        );
        let (out, log) = make_watertight(&soup, 3 * RES).unwrap();
        assert_watertight(&out);
        assert!(log.extracted_components >= 2);
        assert!(hausdorff(&out, &sphere, 3000, 2) < 2.0 * (4.1 / (3 * RES) as f64));
        // Intersecting: two overlapping spheres give their union, one component.
        let a = sphere.clone();
        let b = moved(&sphere, [1.0, 0.0, 0.0], 1.0);
        let (out, _) = make_watertight(&concat(&a, &b), RES).unwrap();
        assert_watertight(&out);
        let hu = 3.0 / RES as f64;
        // Every output point lies on the input; every input point on the union's boundary
        // (outside the other sphere) lies on the output.
        assert!(one_sided_hausdorff(&out, &concat(&a, &b), 3000, 3) < 2.0 * hu);
        let outer: Vec<[f64; 3]> = a
            .positions
            .iter()
            .filter(|p| ((p[0] - 1.0).powi(2) + p[1] * p[1] + p[2] * p[2]).sqrt() > 1.0)
            .copied()
            .collect();
        let tree = nonrigid_mesh::distance::ClosestPointTree::new(&out).unwrap();
        for p in outer {
            assert!(tree.distance(p) < 2.0 * hu);
        }
    }

    #[test]
    fn genus_is_kept_and_bad_input_is_an_error() {
        let t = torus(1.0, 0.4, 24, 12);
        let (out, _) = make_watertight(&t, 28).unwrap();
        assert_watertight(&out);
        assert_eq!(check(&out).genus, Some(1));
        assert_eq!(
            make_watertight(&TriMesh::default(), 32),
            Err(VolumeError::NoFaces)
        );
        assert!(make_watertight(&t, 4).is_err());
        let mut bad = t.clone();
        bad.positions[2][0] = f64::INFINITY;
        assert_eq!(
            make_watertight(&bad, 32),
            Err(VolumeError::NonFiniteVertex { vertex: 2 })
        );
    }
}
