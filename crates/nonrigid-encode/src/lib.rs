//! Encoding layer of the SHREC'15 non-rigid track reproduction: turn a set of local features into
//! one global descriptor with a codebook learned on the database.
//!
//! * [`kmeans`]: k-means++ seeding, Lloyd iterations, restarts, mini-batch variant (the codebooks of
//!   CompactBoFHKS, SG, SPH-VLAD, EDBCF).
//! * [`gmm`]: diagonal-covariance Gaussian mixture by EM (SV-LSF, FVF).
//! * [`bof`], [`vlad`], [`fisher`], [`supervector`], [`sparse`]: the encoders.
//! * [`pca`]: PCA and kernel PCA (SV-LSF's LSF-64 and KPCA-50).
//! * [`normalize`], [`distance`]: the normalisers and distances every method reuses.
//!
//! Features are stored as f32 ([`Features`], row-major) because codebook samples are large
//! (250,000 x 64); every sum is accumulated in f64. Every learned model derives serde so that a
//! fitted codebook can encode a new query with exactly the database's codebook.
//!
//! ```
//! use nonrigid_encode::{Features, kmeans::{KMeans, KMeansParams}, bof};
//! let x = Features::from_rows(&[vec![0.0f32, 0.0], vec![0.1, 0.0], vec![5.0, 5.0], vec![5.1, 5.0]]).unwrap();
//! let km = KMeans::fit(&x, &KMeansParams { k: 2, ..KMeansParams::default() }).unwrap();
//! let h = bof::hard(&km.centroids, &x, bof::Norm::L1).unwrap();
//! assert!((h.iter().sum::<f32>() - 1.0).abs() < 1e-6);
//! ```

pub mod bof;
pub mod distance;
pub mod error;
pub mod features;
pub mod fisher;
pub mod gmm;
pub mod kmeans;
pub mod normalize;
pub mod pca;
pub mod sparse;
pub mod supervector;
pub mod vlad;

mod linalg;

pub use distance::Distance;
pub use error::EncodeError;
pub use features::Features;
