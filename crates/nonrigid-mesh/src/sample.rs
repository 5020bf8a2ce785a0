//! Surface sampling (Osada et al. 2002) and farthest-point subsampling.
//!
//! [`sample_surface`] draws points uniformly by area, as in R. Osada, T. Funkhouser, B. Chazelle,
//! D. Dobkin, "Shape distributions" (ACM TOG 2002), section 4.2: a face is picked with
//! probability proportional to its area (binary search in the cumulative areas), then a point in
//! it by `p = (1 - sqrt(r1)) a + sqrt(r1) (1 - r2) b + sqrt(r1) r2 c` with `r1, r2 ~ U[0, 1)`.
//! Each sample carries its face's unit normal and index.
//!
//! [`farthest_point_sampling`] is the greedy Euclidean farthest-point order over the vertices
//! (Gonzalez 1985): a seeded random first vertex, then repeatedly the vertex farthest from all
//! chosen ones. It is a 2-approximation of the k-centre problem, so the samples spread evenly.
//!
//! Both are seeded with `ChaCha8Rng::seed_from_u64(seed)`: same mesh and seed, same output.

use crate::trimesh::{dot, sub};
use crate::TriMesh;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Points on a surface with their faces' normals.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SurfaceSamples {
    /// Sample positions.
    pub points: Vec<[f64; 3]>,
    /// Unit normal of the face each sample lies on.
    pub normals: Vec<[f64; 3]>,
    /// Index of the face each sample lies on.
    pub faces: Vec<u32>,
}

/// `n` area-uniform random points on the surface; empty when the mesh has no positive finite
/// area.
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64) -> SurfaceSamples {
    let areas = mesh.face_areas();
    let mut cumulative = Vec::with_capacity(areas.len());
    let mut total = 0.0;
    for a in &areas {
        // Non-finite faces get no samples rather than poisoning the whole distribution.
        total += if a.is_finite() { *a } else { 0.0 };
        cumulative.push(total);
    }
    if !(total > 0.0 && total.is_finite()) {
        return SurfaceSamples::default();
    }
    let normals = mesh.face_normals();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = SurfaceSamples {
        points: Vec::with_capacity(n),
        normals: Vec::with_capacity(n),
        faces: Vec::with_capacity(n),
    };
    for _ in 0..n {
        let target = rng.random::<f64>() * total;
        // First face whose cumulative area exceeds the target: zero-area faces are never chosen.
        let f = cumulative
            .partition_point(|&c| c <= target)
            .min(areas.len() - 1);
        let (r1, r2): (f64, f64) = (rng.random(), rng.random());
        let s = r1.sqrt();
        let [a, b, c] = mesh.corners(f);
        let (wa, wb, wc) = (1.0 - s, s * (1.0 - r2), s * r2);
        out.points
            .push([0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k]));
        out.normals.push(normals[f]);
        out.faces.push(f as u32);
    }
    out
}

/// `n` vertex indices in farthest-point order (Euclidean), starting from a vertex chosen by
/// `seed`; all vertices `0..V` in index order when `n >= V`.
pub fn farthest_point_sampling(mesh: &TriMesh, n: usize, seed: u64) -> Vec<u32> {
    let nv = mesh.num_vertices();
    if n >= nv {
        return (0..nv as u32).collect();
    }
    if n == 0 {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let first = rng.random_range(0..nv);
    let mut chosen = Vec::with_capacity(n);
    let mut d2 = vec![f64::INFINITY; nv];
    let mut cur = first;
    for _ in 0..n {
        chosen.push(cur as u32);
        let c = mesh.positions[cur];
        let mut best = (0usize, -1.0f64);
        for (v, p) in mesh.positions.iter().enumerate() {
            let e = sub(*p, c);
            let d = dot(e, e);
            // NaN positions compare false and so are never picked as farthest.
            if d < d2[v] {
                d2[v] = d;
            }
            if d2[v] > best.1 {
                best = (v, d2[v]);
            }
        }
        cur = best.0;
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{grid, icosphere};
    use crate::trimesh::norm;

    #[test]
    fn uniform_on_a_rectangle() {
        // Two triangles of a 2 x 1 rectangle; a quadrant count test on a 4 x 2 raster.
        let m = grid(1, 1, 2.0, 1.0);
        let n = 40_000;
        let s = sample_surface(&m, n, 7);
        assert_eq!(s.points.len(), n);
        let mut cells = [0usize; 8];
        for p in &s.points {
            assert!(p[0] >= 0.0 && p[0] <= 2.0 && p[1] >= 0.0 && p[1] <= 1.0 && p[2] == 0.0);
            let (i, j) = (
                ((p[0] * 2.0) as usize).min(3),
                ((p[1] * 2.0) as usize).min(1),
            );
            cells[j * 4 + i] += 1;
        }
        // Each cell expects n/8 = 5000 with sd ~ 66; allow 5 sd.
        for c in cells {
            assert!((c as f64 - 5000.0).abs() < 330.0, "{cells:?}");
        }
        // Each triangle has half the area, so half the samples.
        let f0 = s.faces.iter().filter(|&&f| f == 0).count() as f64;
        assert!((f0 / n as f64 - 0.5).abs() < 0.015);
        assert!(s.normals.iter().all(|nrm| (nrm[2] - 1.0).abs() < 1e-12));
    }

    #[test]
    fn samples_lie_on_their_faces_and_are_deterministic() {
        let m = icosphere(2);
        let a = sample_surface(&m, 500, 3);
        assert_eq!(a, sample_surface(&m, 500, 3));
        assert_ne!(a.points, sample_surface(&m, 500, 4).points);
        for (p, &f) in a.points.iter().zip(&a.faces) {
            let [x, _, _] = m.corners(f as usize);
            // On the face's plane.
            assert!(dot(sub(*p, x), m.face_normals()[f as usize]).abs() < 1e-12);
        }
        assert!(sample_surface(&TriMesh::default(), 10, 0).points.is_empty());
    }

    #[test]
    fn fps_spreads_and_is_deterministic() {
        let m = icosphere(3);
        let a = farthest_point_sampling(&m, 2, 11);
        // The second point is the antipode of the first.
        let (p, q) = (m.positions[a[0] as usize], m.positions[a[1] as usize]);
        assert!((norm(sub(p, q)) - 2.0).abs() < 1e-12);
        let s = farthest_point_sampling(&m, 60, 11);
        assert_eq!(s, farthest_point_sampling(&m, 60, 11));
        let mut u = s.clone();
        u.sort_unstable();
        u.dedup();
        assert_eq!(u.len(), 60);
        // Covering radius: every vertex is near a sample; minimum separation is comparable.
        let dist = |a: usize, b: usize| norm(sub(m.positions[a], m.positions[b]));
        let cover = (0..m.num_vertices())
            .map(|v| {
                s.iter()
                    .map(|&c| dist(v, c as usize))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        let mut sep = f64::INFINITY;
        for i in 0..s.len() {
            for j in i + 1..s.len() {
                sep = sep.min(dist(s[i] as usize, s[j] as usize));
            }
        }
        // Greedy FPS guarantees separation >= covering radius of the chosen prefix.
        assert!(sep >= cover * 0.999, "sep {sep} cover {cover}");
        // 60 caps of radius `cover` must cover the sphere's area 4 pi.
        assert!(60.0 * std::f64::consts::PI * cover * cover > 4.0 * std::f64::consts::PI);
        assert_eq!(
            farthest_point_sampling(&m, 10_000, 0).len(),
            m.num_vertices()
        );
    }
}
