//! Perturbations of a mesh for robustness studies: what scans and downloads do to the clean,
//! hand-made meshes of SHREC'15 (Lian et al. 2015, section 2).
//!
//! One module per kind, each a pure function of the mesh, its level and a seed (same input,
//! same bytes out):
//!
//! | kind | level | module |
//! |---|---|---|
//! | `noise` | Gaussian sigma, fraction of the bounding-box diagonal (isotropic) | [`noise`] |
//! | `noise-normal` | the same along vertex normals | [`noise`] |
//! | `remesh` | target edge length, multiple of the mesh's mean edge length | [`remesh`] |
//! | `decimate` | fraction of the faces kept (quadric error) | [`decimate`] |
//! | `holes` | number of geodesic holes, each [`Perturbation::Holes`]`::fraction` of the area | [`holes`] |
//! | `partial` | fraction of the area kept below a random plane | [`partial`] |
//! | `resolution` | target vertex count (subdivide or decimate) | [`resolution`] |
//! | `rigid` | largest relative scale change of a random similarity | [`rigid`] |
//!
//! [`Perturbation::parse`] reads a kind and level as the command line gives them;
//! [`Perturbation::apply`] runs it. A batch over files derives each file's seed from the
//! batch seed and the file's name ([`seed_for`]), so one file's result does not depend on which
//! other files are in the batch.

pub mod decimate;
mod edit;
pub mod holes;
pub mod noise;
pub mod partial;
pub mod remesh;
pub mod resolution;
pub mod rigid;

use crate::{MeshError, TriMesh};
pub use noise::NoiseDirection;

/// The kind names accepted by [`Perturbation::parse`].
pub const KINDS: [&str; 8] = [
    "noise",
    "noise-normal",
    "remesh",
    "decimate",
    "holes",
    "partial",
    "resolution",
    "rigid",
];

/// Default area fraction of each hole.
pub const DEFAULT_HOLE_AREA: f64 = 0.01;

/// One perturbation with its level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Perturbation {
    /// Gaussian vertex noise of `sigma` times the bounding-box diagonal.
    Noise {
        /// Standard deviation as a fraction of the diagonal.
        sigma: f64,
        /// Along normals or isotropic.
        direction: NoiseDirection,
    },
    /// Isotropic remeshing to `factor` times the mean edge length.
    Remesh {
        /// Target edge length relative to the input's mean edge length.
        factor: f64,
    },
    /// Quadric-error decimation to a fraction of the faces.
    Decimate {
        /// Fraction of the faces kept, in (0, 1].
        fraction: f64,
    },
    /// `count` geodesic holes of `fraction` of the area each.
    Holes {
        /// Number of holes.
        count: usize,
        /// Area fraction of each.
        fraction: f64,
    },
    /// The part below a random plane carrying `fraction` of the area.
    Partial {
        /// Area fraction kept, in (0, 1].
        fraction: f64,
    },
    /// Subdivision or decimation to a vertex count.
    Resolution {
        /// Target vertex count.
        vertices: usize,
    },
    /// A random similarity with scale changes up to `scale`.
    Rigid {
        /// Largest relative scale change.
        scale: f64,
    },
}

impl Perturbation {
    /// Reads a kind (see [`KINDS`]) and its level; `hole_area` is the area fraction of each hole
    /// for `holes`. A wrong kind or a level out of range is an error naming it.
    pub fn parse(kind: &str, level: f64, hole_area: f64) -> Result<Self, MeshError> {
        let bad = |what: &str| {
            Err(MeshError::Invalid(format!(
                "level {level} of perturbation '{kind}': {what}"
            )))
        };
        if !level.is_finite() {
            return bad("not a finite number");
        }
        let p = match kind {
            "noise" | "noise-normal" => {
                if level < 0.0 {
                    return bad("a noise sigma is a non-negative fraction of the diagonal");
                }
                Perturbation::Noise {
                    sigma: level,
                    direction: if kind == "noise" {
                        NoiseDirection::Isotropic
                    } else {
                        NoiseDirection::Normal
                    },
                }
            }
            "remesh" => {
                if level <= 0.0 {
                    return bad("the edge length factor must be positive");
                }
                Perturbation::Remesh { factor: level }
            }
            "decimate" => {
                if !(level > 0.0 && level <= 1.0) {
                    return bad("the face fraction must be in (0, 1]");
                }
                Perturbation::Decimate { fraction: level }
            }
            "holes" => {
                if level < 0.0 || level.fract() != 0.0 {
                    return bad("the number of holes must be a whole number");
                }
                if !(hole_area > 0.0 && hole_area * level < 1.0) {
                    return bad(&format!(
                        "{level} holes of {hole_area} of the area do not fit"
                    ));
                }
                Perturbation::Holes {
                    count: level as usize,
                    fraction: hole_area,
                }
            }
            "partial" => {
                if !(level > 0.0 && level <= 1.0) {
                    return bad("the area fraction must be in (0, 1]");
                }
                Perturbation::Partial { fraction: level }
            }
            "resolution" => {
                if level < 4.0 || level.fract() != 0.0 {
                    return bad("the vertex count must be a whole number of at least 4");
                }
                Perturbation::Resolution {
                    vertices: level as usize,
                }
            }
            "rigid" => {
                if level < 0.0 {
                    return bad("the scale change must be non-negative");
                }
                Perturbation::Rigid { scale: level }
            }
            other => {
                return Err(MeshError::Invalid(format!(
                    "unknown perturbation '{other}' (expected one of {})",
                    KINDS.join(", ")
                )))
            }
        };
        Ok(p)
    }

    /// The level at which this kind leaves a mesh as it is, if there is one (the clean
    /// baseline of a robustness curve).
    pub fn identity_level(kind: &str) -> Option<f64> {
        match kind {
            "noise" | "noise-normal" | "holes" | "rigid" => Some(0.0),
            "decimate" | "partial" => Some(1.0),
            _ => None,
        }
    }

    /// Applies the perturbation with `seed`. The mesh must have faces of positive finite area.
    pub fn apply(&self, mesh: &TriMesh, seed: u64) -> Result<TriMesh, MeshError> {
        crate::check::usable(mesh).map_err(MeshError::Invalid)?;
        match *self {
            Perturbation::Noise { sigma, direction } => {
                noise::add_noise(mesh, sigma, direction, seed)
            }
            Perturbation::Remesh { factor } => {
                remesh::remesh(mesh, factor * remesh::mean_edge_length(mesh))
            }
            Perturbation::Decimate { fraction } => {
                let faces = (fraction * mesh.num_faces() as f64).round() as usize;
                decimate::decimate(mesh, decimate::Target::Faces(faces))
            }
            Perturbation::Holes { count, fraction } => {
                if count == 0 {
                    return Ok(mesh.clone());
                }
                holes::punch_holes(mesh, count, fraction, seed).map(|(m, _)| m)
            }
            Perturbation::Partial { fraction } => {
                partial::keep_partial(mesh, fraction, seed).map(|(m, _)| m)
            }
            Perturbation::Resolution { vertices } => resolution::to_vertex_count(mesh, vertices),
            Perturbation::Rigid { scale } => rigid::random_rigid(mesh, scale, seed),
        }
    }
}

/// The seed of one file in a batch: the batch seed mixed with the file's name (blake3), so a
/// file's perturbation does not depend on the other files.
pub fn seed_for(seed: u64, name: &str) -> u64 {
    let mut h = blake3::Hasher::new();
    h.update(&seed.to_le_bytes());
    h.update(name.as_bytes());
    let b = h.finalize();
    u64::from_le_bytes(b.as_bytes()[..8].try_into().expect("8 bytes"))
}

/// A content hash for cache keys of perturbed batches (blake3, hex).
#[derive(Debug, Clone, Default)]
pub struct BatchKey(blake3::Hasher);

impl BatchKey {
    /// An empty key.
    pub fn new() -> Self {
        BatchKey(blake3::Hasher::new())
    }

    /// Adds bytes, prefixed by their length (so concatenations cannot collide).
    pub fn update(&mut self, bytes: &[u8]) {
        self.0.update(&(bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
    }

    /// The key as hex.
    pub fn finish(&self) -> String {
        self.0.finalize().to_hex().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check;
    use crate::primitives::icosphere;

    #[test]
    fn parse_kinds_and_levels() {
        assert_eq!(
            Perturbation::parse("decimate", 0.25, 0.01).unwrap(),
            Perturbation::Decimate { fraction: 0.25 }
        );
        assert_eq!(
            Perturbation::parse("holes", 5.0, 0.01).unwrap(),
            Perturbation::Holes {
                count: 5,
                fraction: 0.01
            }
        );
        let e = Perturbation::parse("blur", 1.0, 0.01)
            .unwrap_err()
            .to_string();
        assert!(e.contains("blur") && e.contains("noise-normal"));
        assert!(Perturbation::parse("decimate", 1.5, 0.01).is_err());
        assert!(Perturbation::parse("holes", 2.5, 0.01).is_err());
        assert!(Perturbation::parse("resolution", 3.0, 0.01).is_err());
        assert!(Perturbation::parse("noise", f64::NAN, 0.01).is_err());
    }

    #[test]
    fn decimation_meets_the_face_fraction() {
        let m = icosphere(3);
        let d = Perturbation::Decimate { fraction: 0.25 }
            .apply(&m, 0)
            .unwrap();
        assert_eq!(d.num_faces(), 320);
        assert!(check(&d).watertight);
    }

    #[test]
    fn every_kind_is_deterministic_and_unusable_meshes_are_errors() {
        let m = icosphere(2);
        for (kind, level) in [
            ("noise", 0.01),
            ("noise-normal", 0.01),
            ("remesh", 1.2),
            ("decimate", 0.5),
            ("holes", 2.0),
            ("partial", 0.6),
            ("resolution", 100.0),
            ("rigid", 0.3),
        ] {
            let p = Perturbation::parse(kind, level, 0.02).unwrap();
            let a = p.apply(&m, 9).unwrap();
            assert_eq!(a, p.apply(&m, 9).unwrap(), "{kind}");
            assert_ne!(a, m, "{kind}");
        }
        let empty = TriMesh::default();
        let e = Perturbation::Rigid { scale: 0.1 }
            .apply(&empty, 0)
            .unwrap_err();
        assert!(e.to_string().contains("no faces"));
        assert_ne!(seed_for(0, "T1.off"), seed_for(0, "T2.off"));
        assert_eq!(seed_for(3, "T1.off"), seed_for(3, "T1.off"));
    }
}
