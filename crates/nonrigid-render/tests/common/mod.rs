//! Meshes and motions shared by the integration tests.
#![allow(dead_code)]

use nonrigid_mesh::primitives::icosphere;
use nonrigid_mesh::TriMesh;

/// An asymmetric blob: an icosphere stretched to distinct principal variances and bent so that
/// the surface is skewed along its first two principal axes (the sign rule has a clear answer).
pub fn asymmetric_blob(subdivisions: u32) -> TriMesh {
    let mut mesh = icosphere(subdivisions);
    for p in &mut mesh.positions {
        let [x, y, z] = *p;
        *p = [
            2.0 * x + 0.5 * y * y,
            1.2 * y + 0.4 * z * z + 0.2 * x,
            0.6 * z,
        ];
    }
    mesh
}

/// The rotation matrix of `angle` radians about `axis` (Rodrigues).
pub fn rotation(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = axis.map(|c| c / l);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    [
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ]
}

/// `mesh` moved by `p -> R p + t`.
pub fn moved(mesh: &TriMesh, r: [[f64; 3]; 3], t: [f64; 3]) -> TriMesh {
    TriMesh {
        positions: mesh
            .positions
            .iter()
            .map(|p| [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i]))
            .collect(),
        triangles: mesh.triangles.clone(),
    }
}

/// `mesh` with every face's orientation reversed.
pub fn flipped(mesh: &TriMesh) -> TriMesh {
    TriMesh {
        positions: mesh.positions.clone(),
        triangles: mesh.triangles.iter().map(|t| [t[0], t[2], t[1]]).collect(),
    }
}

/// A tiny deterministic generator (64-bit LCG, top bits) for jittered test geometry.
pub struct Lcg(pub u64);

impl Lcg {
    /// A uniform value in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
