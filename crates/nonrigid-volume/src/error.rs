//! Errors of the volume crate: each names the element at fault and why.

/// Something wrong with a grid's parameters or a mesh handed to a volume computation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VolumeError {
    /// The grid's origin, side or dimensions are unusable.
    #[error("invalid voxel grid: {0}")]
    InvalidGrid(String),
    /// The grid would hold more voxels than [`crate::grid::MAX_VOXELS`].
    #[error("voxel grid of {dims:?} = {voxels} voxels exceeds the limit of {limit}")]
    TooLarge {
        /// Requested dimensions.
        dims: [usize; 3],
        /// Their product.
        voxels: u128,
        /// The limit.
        limit: usize,
    },
    /// The mesh has no faces.
    #[error("the mesh has no faces")]
    NoFaces,
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFiniteVertex {
        /// Index of the vertex.
        vertex: usize,
    },
    /// A ball radius that is negative or not finite.
    #[error("ball radius {0} (in voxels) must be finite and >= 0")]
    InvalidRadius(f64),
    /// The mesh encloses no volume (the divergence theorem's value is given).
    #[error("the mesh encloses no volume (divergence theorem gives {0})")]
    NoVolume(f64),
    /// No voxel centre of a grid lies inside the mesh.
    #[error("no voxel centre (side {side:.3e}) lies inside the mesh")]
    NoInterior {
        /// The voxel side of the last grid tried.
        side: f64,
    },
}
