//! The view set of CM-BOF (Z. Lian, A. Godil, X. Sun and J. Xiao, "CM-BOF: visual similarity-based
//! 3D shape retrieval using clock matching and bag-of-features", Machine Vision and Applications
//! 2013): 66 orthographic depth views from the vertices of an octahedron subdivided twice
//! (6 -> 18 -> 66 unit vectors), and the permutations of those views induced by the 24 rotations of
//! the octahedron, over which clock matching minimises.
//!
//! **Sphere.** Loop-style midpoint subdivision of the octahedron `(+-1, 0, 0), (0, +-1, 0),
//! (0, 0, +-1)`, each new vertex projected to the unit sphere; vertices are numbered in creation
//! order (the 6 corners, then edge midpoints in first-seen order), so the set is deterministic.
//! The set is invariant under the octahedral group because the construction is.
//!
//! **Rotations.** The 24 rotations of the octahedron are the signed permutation matrices of
//! determinant +1, enumerated in a fixed order (identity first). Each acts on the views as the
//! permutation `p(i) = j` with `v_j = R v_i` (exactly, up to rounding: found by nearest
//! neighbour, checked to be a bijection).
//!
//! **Depth views.** As in Pickup's CM-BOF code (`depthImages.m`): orthographic, the image spanning
//! `[-1, 1]^2`, the camera on the view vertex looking at the origin, near plane 0, far plane 2;
//! up vector `(0, 1, 0)`, or `(0, 0, 1)` for the two views along `+-y`. The stored value is the
//! depth buffer's `z / 2` (0 at the near plane, 1 at the far one) and the background is 1 (the
//! cleared depth buffer).

use crate::camera::Camera;
use crate::raster::render_depth_views;
use crate::RenderError;
use nonrigid_mesh::TriMesh;
use std::collections::HashMap;

/// A 3 x 3 rotation matrix, rows.
pub type Rotation = [[f64; 3]; 3];

/// The unit vertices of an octahedron subdivided `levels` times (6, 18, 66, 258, ...).
pub fn geodesic_sphere(levels: u32) -> Vec<[f64; 3]> {
    let mut vertices: Vec<[f64; 3]> = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    for _ in 0..levels {
        let mut midpoint: HashMap<(usize, usize), usize> = HashMap::new();
        let mut next = Vec::with_capacity(faces.len() * 4);
        for f in &faces {
            let mut m = [0usize; 3];
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[k] = *midpoint.entry(key).or_insert_with(|| {
                    let p = [0, 1, 2].map(|c| vertices[a][c] + vertices[b][c]);
                    let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                    vertices.push(p.map(|c| c / l));
                    vertices.len() - 1
                });
            }
            next.push([f[0], m[0], m[2]]);
            next.push([m[0], f[1], m[1]]);
            next.push([m[2], m[1], f[2]]);
            next.push([m[0], m[1], m[2]]);
        }
        faces = next;
    }
    vertices
}

/// The 66 view directions of CM-BOF (the octahedron subdivided twice).
pub fn cmbof_views() -> Vec<[f64; 3]> {
    geodesic_sphere(2)
}

/// The 24 rotations of the octahedron: signed permutation matrices with determinant +1, the
/// identity first.
pub fn octahedral_rotations() -> Vec<Rotation> {
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut out = Vec::with_capacity(24);
    for p in perms {
        for signs in 0..8u32 {
            let s = [0, 1, 2].map(|k| if signs >> k & 1 == 1 { -1.0 } else { 1.0 });
            let mut r = [[0.0; 3]; 3];
            for row in 0..3 {
                r[row][p[row]] = s[row];
            }
            if (determinant(&r) - 1.0).abs() < 1e-12 {
                out.push(r);
            }
        }
    }
    out
}

/// The determinant of a 3 x 3 matrix.
pub fn determinant(r: &Rotation) -> f64 {
    r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
}

/// `R p`.
pub fn rotate(r: &Rotation, p: [f64; 3]) -> [f64; 3] {
    r.map(|row| row[0] * p[0] + row[1] * p[1] + row[2] * p[2])
}

/// The permutation of `views` induced by `r`: `p[i] = j` with `views[j] = R views[i]`; an error
/// when the set is not closed under `r` (no view within 1e-6, or two views sent to one).
pub fn view_permutation(views: &[[f64; 3]], r: &Rotation) -> Result<Vec<usize>, RenderError> {
    let mut out = Vec::with_capacity(views.len());
    let mut taken = vec![false; views.len()];
    for (i, &v) in views.iter().enumerate() {
        let q = rotate(r, v);
        let (j, d) = views
            .iter()
            .enumerate()
            .map(|(j, w)| (j, (0..3).map(|c| (w[c] - q[c]).powi(2)).sum::<f64>()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .ok_or_else(|| RenderError::Camera("no views".into()))?;
        if d > 1e-12 || taken[j] {
            return Err(RenderError::Camera(format!(
                "view {i} {v:?} rotated to {q:?} is not one of the views (nearest {j} at {})",
                d.sqrt()
            )));
        }
        taken[j] = true;
        out.push(j);
    }
    Ok(out)
}

/// The 24 view permutations of [`octahedral_rotations`] on `views` (identity first).
pub fn view_permutations(views: &[[f64; 3]]) -> Result<Vec<Vec<usize>>, RenderError> {
    octahedral_rotations()
        .iter()
        .map(|r| view_permutation(views, r))
        .collect()
}

/// The camera of the depth view from unit direction `v` (see the module doc).
pub fn view_camera(v: [f64; 3]) -> Result<Camera, RenderError> {
    let up = if v[0].abs() < 1e-9 && v[2].abs() < 1e-9 {
        [0.0, 0.0, 1.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    Camera::orthographic_view([-v[0], -v[1], -v[2]], up, [0.0; 3], 1.0)
}

/// The depth views of `mesh` (already centred and scaled into the unit ball) from each
/// direction, `side x side` pixels: `z / 2` on the surface, 1 on the background.
pub fn depth_views(
    mesh: &TriMesh,
    directions: &[[f64; 3]],
    side: u32,
) -> Result<Vec<Vec<f32>>, RenderError> {
    let cameras = directions
        .iter()
        .map(|&v| view_camera(v))
        .collect::<Result<Vec<_>, _>>()?;
    let images = render_depth_views(mesh, &cameras, side, side)?;
    Ok(images
        .into_iter()
        .map(|im| {
            im.depth
                .into_iter()
                .map(|z| {
                    if z.is_finite() {
                        (0.5 * z).clamp(0.0, 1.0)
                    } else {
                        1.0
                    }
                })
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sphere_has_66_unit_distinct_views() {
        assert_eq!(geodesic_sphere(0).len(), 6);
        assert_eq!(geodesic_sphere(1).len(), 18);
        let v = cmbof_views();
        assert_eq!(v.len(), 66);
        for (i, a) in v.iter().enumerate() {
            assert!((a.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12);
            for b in &v[..i] {
                assert!((0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f64>() > 1e-3);
            }
        }
    }

    #[test]
    fn the_24_permutations_form_a_group() {
        let views = cmbof_views();
        let perms = view_permutations(&views).unwrap();
        assert_eq!(perms.len(), 24);
        let id: Vec<usize> = (0..66).collect();
        assert_eq!(perms[0], id);
        let mut sorted = perms.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 24, "the permutations are distinct");
        for p in &perms {
            for q in &perms {
                // Closure: p after q is one of the 24.
                let pq: Vec<usize> = (0..66).map(|i| p[q[i]]).collect();
                assert!(perms.contains(&pq));
            }
            // Inverses.
            let mut inv = vec![0; 66];
            for (i, &j) in p.iter().enumerate() {
                inv[j] = i;
            }
            assert!(perms.contains(&inv));
        }
        // A rotation that is not octahedral does not permute the views.
        let t = 0.3f64;
        let r = [
            [t.cos(), -t.sin(), 0.0],
            [t.sin(), t.cos(), 0.0],
            [0.0, 0.0, 1.0],
        ];
        assert!(view_permutation(&views, &r).is_err());
    }

    #[test]
    fn a_unit_sphere_fills_a_disc_at_half_depth() {
        let sphere = nonrigid_mesh::primitives::icosphere(4);
        let views = depth_views(&sphere, &[[0.0, 1.0, 0.0], [0.6, 0.0, 0.8]], 64).unwrap();
        for img in &views {
            // The pole touches the near plane at the centre; the corners are background.
            assert!(img[32 * 64 + 32] < 0.02, "{}", img[32 * 64 + 32]);
            assert_eq!(img[0], 1.0);
            let fg = img.iter().filter(|&&v| v < 1.0).count() as f64;
            let want = std::f64::consts::PI / 4.0 * 64.0 * 64.0;
            assert!((fg / want - 1.0).abs() < 0.03, "{fg} vs {want}");
        }
    }
}
