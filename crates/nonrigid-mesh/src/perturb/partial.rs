//! Partiality: the part of the surface on one side of a random plane, as a range scan or a cut
//! model shows it.
//!
//! The plane's normal `n` is uniform on the sphere (seeded); the plane starts through the
//! area-weighted centroid and moves along `n` until the faces whose centroid lies below it
//! carry the asked fraction of the area: faces are sorted by `n . centroid` and taken in order
//! while the kept area is under the target, so the kept area is the fraction plus less than one
//! face. Faces are kept whole (no cut through triangles), and every component that survives is
//! kept: a partial view may break a shape into pieces.

use super::noise::standard_normal;
use crate::trimesh::{dot, norm};
use crate::{MeshError, TriMesh};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Keeps `fraction` of the area below a random plane (see the module doc); returns the mesh
/// and the plane's unit normal.
pub fn keep_partial(
    mesh: &TriMesh,
    fraction: f64,
    seed: u64,
) -> Result<(TriMesh, [f64; 3]), MeshError> {
    if !(fraction > 0.0 && fraction <= 1.0) {
        return Err(MeshError::Invalid(format!(
            "partial fraction {fraction} is not in (0, 1]"
        )));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = loop {
        let v = [0, 1, 2].map(|_| standard_normal(&mut rng));
        let l = norm(v);
        if l > 1e-9 {
            break v.map(|c| c / l);
        }
    };
    let areas = mesh.face_areas();
    let total: f64 = areas.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(MeshError::Invalid(format!("the surface area is {total}")));
    }
    let mut order: Vec<(f64, usize)> = (0..mesh.num_faces())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            let centroid = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
            (dot(normal, centroid), f)
        })
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut keep = vec![false; mesh.num_faces()];
    let mut kept = 0.0;
    for (_, f) in order {
        if kept >= fraction * total {
            break;
        }
        keep[f] = true;
        kept += areas[f];
    }
    let triangles = mesh
        .triangles
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(t, _)| *t)
        .collect();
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
    Ok((out, normal))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::icosphere;

    #[test]
    fn keeps_the_fraction_below_a_plane() {
        let m = icosphere(4);
        let max_face = m.face_areas().into_iter().fold(0.0, f64::max);
        let (p, n) = keep_partial(&m, 0.7, 11).unwrap();
        let ratio = p.total_area() / m.total_area();
        assert!(ratio >= 0.7 && ratio <= 0.7 + max_face / m.total_area() + 1e-12);
        // Every kept face lies below every dropped one along n: the kept part is one side of a
        // plane. Check via the extreme kept centroid against the kept vertices' spread.
        let top_kept = (0..p.num_faces())
            .map(|f| {
                let [a, b, c] = p.corners(f);
                dot(n, [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0))
            })
            .fold(f64::NEG_INFINITY, f64::max);
        let dropped_min = (0..m.num_faces())
            .map(|f| {
                let [a, b, c] = m.corners(f);
                dot(n, [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0))
            })
            .filter(|&h| h > top_kept)
            .count();
        let dropped = m.num_faces() - p.num_faces();
        assert_eq!(dropped_min, dropped);
        assert_eq!(keep_partial(&m, 1.0, 0).unwrap().0, m);
        assert!(keep_partial(&m, 0.0, 0).is_err());
    }
}
