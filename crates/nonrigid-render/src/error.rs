//! The error type of the rasteriser: every failure names the element and the reason.

use thiserror::Error;

/// What went wrong while rendering or encoding an image.
#[derive(Debug, Error)]
pub enum RenderError {
    /// The requested image (times the supersampling factor) is empty or too large.
    #[error(
        "image size {width} x {height} (x{supersample} supersampling) is not allowed: both sides \
         must be at least 1 and the sample count at most {max_samples}"
    )]
    ImageSize {
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
        /// Supersampling factor per side.
        supersample: u32,
        /// Largest number of samples (pixels times supersample squared) accepted.
        max_samples: u64,
    },
    /// A supersampling factor outside `1..=MAX_SUPERSAMPLE`.
    #[error("supersampling factor {0} is outside 1..={max}", max = crate::shade::MAX_SUPERSAMPLE)]
    Supersample(u32),
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {vertex}, but there are only {count} vertices")]
    FaceIndex {
        /// Face index.
        face: usize,
        /// The out-of-range vertex index.
        vertex: u32,
        /// Number of vertices in the mesh.
        count: usize,
    },
    /// A vertex position is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate: {position:?}")]
    NonFiniteVertex {
        /// Vertex index.
        vertex: usize,
        /// Its position.
        position: [f64; 3],
    },
    /// The camera cannot be built from the given parameters.
    #[error("camera: {0}")]
    Camera(String),
    /// The mesh has no triangle of positive area, so it cannot be aligned or framed.
    #[error("the mesh has no triangle with positive finite area ({faces} faces): nothing to align or frame")]
    NoSurface {
        /// Number of faces in the mesh.
        faces: usize,
    },
    /// An image given to an image operation (SIFT) is unusable: wrong size, a non-finite pixel,
    /// or parameters out of range.
    #[error("image: {0}")]
    Image(String),
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Png(#[from] png::EncodingError),
}
