//! Normalisation: area-weighted centring, unit area or unit bounding sphere scaling, bounding
//! sphere.
//!
//! The area-weighted centroid is the centroid of the surface as a continuum,
//! `sum_f A_f (a_f + b_f + c_f) / 3 / sum_f A_f`, so it does not move when a region is remeshed
//! more finely (the vertex mean would). The bounding sphere is the exact minimum enclosing ball of
//! the vertices by Welzl's algorithm (E. Welzl, "Smallest enclosing disks (balls and
//! ellipsoids)", 1991) in its iterative move-to-front form (B. Gärtner, "Fast and robust smallest
//! enclosing balls", ESA 1999), run on the points in a fixed pseudo-random order so the expected
//! time is linear and the result deterministic. Hand-written: a few dozen lines, and no crate
//! offers it over our types.

use crate::trimesh::{cross, dot, norm, sub};
use crate::TriMesh;
use rand::seq::SliceRandom;
use rand::SeedableRng;

/// The area-weighted centroid of the surface; `None` when the total area is zero or not finite.
pub fn area_weighted_centroid(mesh: &TriMesh) -> Option<[f64; 3]> {
    let mut c = [0.0; 3];
    let mut total = 0.0;
    for f in 0..mesh.num_faces() {
        let [a, b, cc] = mesh.corners(f);
        let area = 0.5 * norm(mesh.face_cross(f));
        total += area;
        for k in 0..3 {
            c[k] += area * (a[k] + b[k] + cc[k]) / 3.0;
        }
    }
    (total > 0.0 && total.is_finite()).then(|| c.map(|x| x / total))
}

/// Translates the mesh so its area-weighted centroid is at the origin; returns the translation
/// applied (zero when the centroid is undefined).
pub fn center_area_weighted(mesh: &mut TriMesh) -> [f64; 3] {
    let Some(c) = area_weighted_centroid(mesh) else {
        return [0.0; 3];
    };
    for p in &mut mesh.positions {
        *p = sub(*p, c);
    }
    c.map(|x| -x)
}

/// Scales the mesh about the origin to total area 1; returns the factor applied (1 when the area
/// is zero or not finite).
pub fn scale_to_unit_area(mesh: &mut TriMesh) -> f64 {
    let area = mesh.total_area();
    if !(area > 0.0 && area.is_finite()) {
        return 1.0;
    }
    let s = 1.0 / area.sqrt();
    scale(mesh, s);
    s
}

/// Translates and scales the mesh so its bounding sphere is the unit sphere at the origin;
/// returns `(translation, factor)` with `p' = (p + translation) * factor`, or the identity when
/// the mesh has no vertices or all are at one point.
pub fn scale_to_unit_bounding_sphere(mesh: &mut TriMesh) -> ([f64; 3], f64) {
    let (c, r) = bounding_sphere(mesh);
    if !(r > 0.0 && r.is_finite()) {
        return ([0.0; 3], 1.0);
    }
    for p in &mut mesh.positions {
        *p = sub(*p, c);
    }
    scale(mesh, 1.0 / r);
    (c.map(|x| -x), 1.0 / r)
}

/// Multiplies every coordinate by `s`.
fn scale(mesh: &mut TriMesh, s: f64) {
    for p in &mut mesh.positions {
        *p = p.map(|x| x * s);
    }
}

/// The minimum enclosing ball of the finite vertex positions `(centre, radius)`; `([0; 3], 0)`
/// when there are none.
pub fn bounding_sphere(mesh: &TriMesh) -> ([f64; 3], f64) {
    let mut pts: Vec<[f64; 3]> = mesh
        .positions
        .iter()
        .copied()
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .collect();
    if pts.is_empty() {
        return ([0.0; 3], 0.0);
    }
    // A fixed shuffle defeats adversarial orders (sorted grids) without making output random.
    pts.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed));
    let mut support = Vec::with_capacity(4);
    let (c, r2) = mtf(&mut pts, usize::MAX, &mut support);
    (c, r2.sqrt())
}

/// Move-to-front Welzl on `pts[..n]` with the points of `support` on the boundary. Returns the
/// centre and the squared radius.
fn mtf(pts: &mut [[f64; 3]], n: usize, support: &mut Vec<[f64; 3]>) -> ([f64; 3], f64) {
    let n = n.min(pts.len());
    let (mut c, mut r2) = ball_on(support);
    if support.len() == 4 {
        return (c, r2);
    }
    for i in 0..n {
        let p = pts[i];
        let d2 = dot(sub(p, c), sub(p, c));
        // Relative slack so round-off on cospherical points does not recurse forever.
        if d2 > r2 * (1.0 + 1e-10) + 1e-300 {
            support.push(p);
            (c, r2) = mtf(pts, i, support);
            support.pop();
            pts[..=i].rotate_right(1);
        }
    }
    (c, r2)
}

/// The smallest ball with every point of `s` (at most 4) on its boundary; falls back to the
/// ball of the farthest pair when the points are affinely dependent.
fn ball_on(s: &[[f64; 3]]) -> ([f64; 3], f64) {
    match s.len() {
        0 => ([0.0; 3], -1.0),
        1 => (s[0], 0.0),
        2 => {
            let c = mid(s[0], s[1]);
            (c, dot(sub(s[0], c), sub(s[0], c)))
        }
        3 => {
            // Circumcentre of a triangle: a + (|ac|^2 (ab x ac) x ab + |ab|^2 ac x (ab x ac)) / 2|ab x ac|^2.
            let (ab, ac) = (sub(s[1], s[0]), sub(s[2], s[0]));
            let n = cross(ab, ac);
            let nn = dot(n, n);
            if nn <= 1e-24 * dot(ab, ab) * dot(ac, ac) {
                return farthest_pair_ball(s);
            }
            let t1 = cross(n, ab).map(|x| x * dot(ac, ac));
            let t2 = cross(ac, n).map(|x| x * dot(ab, ab));
            let off = [0, 1, 2].map(|k| (t1[k] + t2[k]) / (2.0 * nn));
            let c = [0, 1, 2].map(|k| s[0][k] + off[k]);
            (c, dot(off, off))
        }
        _ => {
            // Circumsphere: solve 2 [ab; ac; ad] x = [|ab|^2, |ac|^2, |ad|^2] by Cramer's rule.
            let (ab, ac, ad) = (sub(s[1], s[0]), sub(s[2], s[0]), sub(s[3], s[0]));
            let det = dot(ab, cross(ac, ad));
            let scale = norm(ab) * norm(ac) * norm(ad);
            if det.abs() <= 1e-12 * scale {
                return farthest_pair_ball(s);
            }
            let (b1, b2, b3) = (dot(ab, ab), dot(ac, ac), dot(ad, ad));
            let num = [0, 1, 2]
                .map(|k| b1 * cross(ac, ad)[k] + b2 * cross(ad, ab)[k] + b3 * cross(ab, ac)[k]);
            let off = num.map(|x| x / (2.0 * det));
            let c = [0, 1, 2].map(|k| s[0][k] + off[k]);
            (c, dot(off, off))
        }
    }
}

/// The ball whose diameter is the farthest pair of `s`.
fn farthest_pair_ball(s: &[[f64; 3]]) -> ([f64; 3], f64) {
    let mut best = (0, 0, -1.0);
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let d = dot(sub(s[i], s[j]), sub(s[i], s[j]));
            if d > best.2 {
                best = (i, j, d);
            }
        }
    }
    (mid(s[best.0], s[best.1]), best.2 / 4.0)
}

/// Midpoint.
fn mid(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|k| 0.5 * (a[k] + b[k]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{cube, grid, icosphere, tetrahedron};

    #[test]
    fn centroid_of_translated_cube() {
        let mut m = cube();
        for p in &mut m.positions {
            *p = [p[0] + 1.0, p[1] - 2.0, p[2] + 3.0];
        }
        let c = area_weighted_centroid(&m).unwrap();
        assert!(norm(sub(c, [1.0, -2.0, 3.0])) < 1e-12);
        let t = center_area_weighted(&mut m);
        assert!(norm(sub(t, [-1.0, 2.0, -3.0])) < 1e-12);
        assert!(norm(area_weighted_centroid(&m).unwrap()) < 1e-12);
    }

    #[test]
    fn centroid_is_area_weighted_not_vertex_mean() {
        // A rectangle refined only on its left half still has its centroid in the middle.
        let mut m = grid(1, 1, 1.0, 1.0);
        m.positions = vec![
            [0.0, 0.0, 0.0],
            [0.5, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.25, 0.5, 0.0],
        ];
        m.triangles = vec![
            [0, 1, 6],
            [1, 4, 6],
            [4, 3, 6],
            [3, 0, 6],
            [1, 2, 5],
            [1, 5, 4],
        ];
        let c = area_weighted_centroid(&m).unwrap();
        assert!(norm(sub(c, [0.5, 0.5, 0.0])) < 1e-12);
    }

    #[test]
    fn unit_area() {
        let mut m = cube();
        let s = scale_to_unit_area(&mut m);
        assert!((s - 1.0 / 6f64.sqrt()).abs() < 1e-12);
        assert!((m.total_area() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bounding_spheres() {
        // Cube: centre at the origin, radius half the space diagonal.
        let (c, r) = bounding_sphere(&cube());
        assert!(norm(c) < 1e-9 && (r - 3f64.sqrt() / 2.0).abs() < 1e-9);
        // Icosphere (all points cospherical): the unit sphere.
        let (c, r) = bounding_sphere(&icosphere(3));
        assert!(norm(c) < 1e-9 && (r - 1.0).abs() < 1e-9);
        // Flat grid: the circumcircle of the rectangle.
        let (c, r) = bounding_sphere(&grid(7, 5, 4.0, 3.0));
        assert!(norm(sub(c, [2.0, 1.5, 0.0])) < 1e-9 && (r - 2.5).abs() < 1e-9);
        // Corner tetrahedron: contains all points, and beats the ball around the box.
        let m = tetrahedron();
        let (c, r) = bounding_sphere(&m);
        for p in &m.positions {
            assert!(norm(sub(*p, c)) <= r * (1.0 + 1e-9));
        }
        assert!(r < 3f64.sqrt() / 2.0);
    }

    #[test]
    fn unit_bounding_sphere_is_invariant_to_similarity() {
        let mut a = icosphere(2);
        for p in &mut a.positions {
            *p = [3.0 * p[0] + 1.0, 3.0 * p[1], 3.0 * p[2] - 7.0];
        }
        let (t, s) = scale_to_unit_bounding_sphere(&mut a);
        assert!(norm(sub(t, [-1.0, 0.0, 7.0])) < 1e-9 && (s - 1.0 / 3.0).abs() < 1e-9);
        for (p, q) in a.positions.iter().zip(&icosphere(2).positions) {
            assert!(norm(sub(*p, *q)) < 1e-9);
        }
    }
}
