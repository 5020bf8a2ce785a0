//! Triangle meshes for non-rigid shape retrieval: the [`TriMesh`] type, its derived geometry and
//! topology, file formats, checks and repair, normalisation, sampling, geodesics, surface
//! distances and the perturbations of robustness studies.
//!
//! ```
//! use nonrigid_mesh::TriMesh;
//! let tet = TriMesh::new(
//!     vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
//!     vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
//! )
//! .unwrap();
//! assert_eq!(tet.num_faces(), 4);
//! ```

pub mod cache;
pub mod check;
pub mod distance;
pub mod error;
pub mod geodesic;
pub mod io;
pub mod normalize;
pub mod perturb;
pub mod primitives;
pub mod repair;
pub mod sample;
pub mod simd;
pub mod topology;
pub mod trimesh;

pub use error::MeshError;
pub use trimesh::TriMesh;
