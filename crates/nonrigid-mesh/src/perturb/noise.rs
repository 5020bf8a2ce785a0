//! Gaussian vertex noise: every vertex moves by `sigma` times a standard normal draw, either
//! along its area-weighted vertex normal (one draw per vertex, the displacement a range scanner
//! makes along its line of sight) or isotropically (three independent draws per vertex).
//! `sigma` is a fraction of the bounding-box diagonal, so the level means the same on meshes of
//! any scale. Normal draws come from the Box-Muller transform of a seeded ChaCha8 stream.

use crate::trimesh::norm;
use crate::{MeshError, TriMesh};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Direction of the noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoiseDirection {
    /// Along each vertex's normal.
    Normal,
    /// Independently in x, y and z.
    Isotropic,
}

/// A standard normal draw (Box-Muller; `1 - u` keeps the logarithm finite).
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Area-weighted unit vertex normals (zero where undefined).
pub fn vertex_normals(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let mut n = vec![[0.0; 3]; mesh.num_vertices()];
    for (f, t) in mesh.triangles.iter().enumerate() {
        let c = mesh.face_cross(f);
        for &v in t {
            for k in 0..3 {
                n[v as usize][k] += c[k];
            }
        }
    }
    for x in &mut n {
        let l = norm(*x);
        *x = if l > 0.0 && l.is_finite() {
            x.map(|c| c / l)
        } else {
            [0.0; 3]
        };
    }
    n
}

/// The length of the bounding-box diagonal (0 for an empty mesh).
pub fn diagonal(mesh: &TriMesh) -> f64 {
    mesh.bounding_box()
        .map_or(0.0, |(lo, hi)| norm(crate::trimesh::sub(hi, lo)))
}

/// Adds Gaussian noise of standard deviation `fraction` times the bounding-box diagonal.
pub fn add_noise(
    mesh: &TriMesh,
    fraction: f64,
    direction: NoiseDirection,
    seed: u64,
) -> Result<TriMesh, MeshError> {
    if !(fraction >= 0.0 && fraction.is_finite()) {
        return Err(MeshError::Invalid(format!(
            "noise level {fraction} is not a non-negative fraction of the diagonal"
        )));
    }
    let sigma = fraction * diagonal(mesh);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = mesh.clone();
    match direction {
        NoiseDirection::Normal => {
            let normals = vertex_normals(mesh);
            for (p, n) in out.positions.iter_mut().zip(normals) {
                let s = sigma * standard_normal(&mut rng);
                for k in 0..3 {
                    p[k] += s * n[k];
                }
            }
        }
        NoiseDirection::Isotropic => {
            for p in &mut out.positions {
                for c in p.iter_mut() {
                    *c += sigma * standard_normal(&mut rng);
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::icosphere;
    use crate::trimesh::{cross, dot, sub};

    fn displacement_std(a: &TriMesh, b: &TriMesh, per_vertex: usize) -> f64 {
        let s: f64 = a
            .positions
            .iter()
            .zip(&b.positions)
            .map(|(p, q)| dot(sub(*q, *p), sub(*q, *p)))
            .sum();
        (s / (a.num_vertices() * per_vertex) as f64).sqrt()
    }

    #[test]
    fn isotropic_noise_has_the_asked_sigma() {
        let m = icosphere(4); // 2562 vertices, diagonal 2 sqrt 3
        let d = diagonal(&m);
        let n = add_noise(&m, 0.01, NoiseDirection::Isotropic, 5).unwrap();
        let s = displacement_std(&m, &n, 3);
        // 7686 draws: the sample sd is within 3% of sigma with overwhelming probability.
        assert!((s / (0.01 * d) - 1.0).abs() < 0.03, "{s}");
        assert_eq!(
            n,
            add_noise(&m, 0.01, NoiseDirection::Isotropic, 5).unwrap()
        );
        assert_ne!(
            n,
            add_noise(&m, 0.01, NoiseDirection::Isotropic, 6).unwrap()
        );
        assert_eq!(n.triangles, m.triangles);
    }

    #[test]
    fn normal_noise_moves_along_normals() {
        let m = icosphere(4);
        let d = diagonal(&m);
        let n = add_noise(&m, 0.02, NoiseDirection::Normal, 1).unwrap();
        let normals = vertex_normals(&m);
        for ((p, q), nrm) in m.positions.iter().zip(&n.positions).zip(&normals) {
            let e = sub(*q, *p);
            assert!(norm(cross(e, *nrm)) < 1e-12);
        }
        let s = displacement_std(&m, &n, 1);
        assert!((s / (0.02 * d) - 1.0).abs() < 0.05, "{s}");
    }

    #[test]
    fn zero_noise_is_identity_and_bad_levels_are_errors() {
        let m = icosphere(1);
        assert_eq!(add_noise(&m, 0.0, NoiseDirection::Normal, 0).unwrap(), m);
        assert!(add_noise(&m, -0.1, NoiseDirection::Normal, 0).is_err());
        assert!(add_noise(&m, f64::NAN, NoiseDirection::Isotropic, 0).is_err());
    }
}
