//! Voxel grids of triangle meshes, for the volumetric shape descriptors (HAPT, SPH): a
//! [`VoxelGrid`] type, inside/outside classification of voxel centres by the generalised
//! winding number (fast, by a hierarchy), exact ball convolutions, and the enclosed volume by
//! the divergence theorem, iso-surfaces by marching tetrahedra, and watertight remeshing of any
//! triangle soup ([`watertight`]); the interior as a 6-connected lattice with the screened
//! Poisson equation solved on it by conjugate gradients ([`poisson`]).
//!
//! ```
//! use nonrigid_mesh::primitives::icosphere;
//! use nonrigid_volume::{enclosed_volume, inside_volume, winding_grid};
//! let sphere = icosphere(3);
//! let exact = enclosed_volume(&sphere);
//! assert!((exact / (4.0 / 3.0 * std::f64::consts::PI) - 1.0).abs() < 0.01);
//! let grid = winding_grid(&sphere, 0.1, 1).unwrap();
//! assert!((inside_volume(&grid) / exact - 1.0).abs() < 0.03);
//! ```

pub mod ball;
pub mod crossings;
pub mod enclosed;
pub mod error;
pub mod grid;
pub mod poisson;
pub mod surface;
pub mod watertight;
pub mod winding;

pub use ball::{ball_sums_at, Ball, RowPrefix};
pub use crossings::{is_closed, ClosedSurface, WindingNumbers};
pub use enclosed::{enclosed_volume, inside_volume, winding_grid};
pub use error::VolumeError;
pub use grid::VoxelGrid;
pub use poisson::{
    hyperfield, interior_lattice, CgParams, CgReport, Hyperfield, InteriorLattice, ScreenedPoisson,
    WarmStart,
};
pub use surface::extract_isosurface;
pub use watertight::{make_watertight, WatertightLog};
pub use winding::{is_inside, WindingNumberTree};
