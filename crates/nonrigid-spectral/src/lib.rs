//! The spectral core of nonrigid: the Laplace-Beltrami operator of a triangle mesh, the `k`
//! smallest eigenpairs of the generalized problem `L phi = lambda M phi`, and the per-vertex
//! spectral signatures built on them (HKS, SI-HKS, WKS, SGWS) plus Shape-DNA.
//!
//! ```
//! use nonrigid_spectral::{eigen, laplacian, signatures};
//! let mesh = nonrigid_mesh::primitives::icosphere(2);
//! let lb = laplacian::cotangent(&mesh).unwrap();
//! let pairs = eigen::smallest_eigenpairs(&lb, &eigen::EigenOptions::with_k(10)).unwrap();
//! assert!(pairs.values[0].abs() < 1e-8);
//! let hks = signatures::hks(&pairs, &signatures::HksParams::default()).unwrap();
//! assert_eq!(hks.len(), mesh.num_vertices() * 100);
//! ```
//!
//! Modules: [`laplacian`] (cotangent stiffness, lumped and FEM mass, intrinsic Delaunay, and the
//! mollified intrinsic Delaunay operator chosen automatically for degenerate meshes),
//! [`eigen`] (hand-written block shift-invert Lanczos, dense fallback, disk cache) and
//! [`signatures`].

// `!(x > 0.0)` is used on purpose: it rejects NaN as well as non-positive values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod eigen;
pub mod error;
pub mod heat_geodesic;
mod interleaved_llt;
pub mod laplacian;
mod ordering;
mod scratch;
pub mod signatures;
pub mod subspace;

pub use eigen::{EigenOptions, EigenPairs};
pub use error::SpectralError;
pub use laplacian::{LaplaceBeltrami, OperatorChoice, OperatorKind};
