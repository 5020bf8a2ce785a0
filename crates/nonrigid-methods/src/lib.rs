//! The SHREC'15 non-rigid track's runs and our baselines (Lian et al. 2015, "SHREC'15 Track:
//! Non-rigid 3D Shape Retrieval", Eurographics Workshop on 3D Object Retrieval).
//!
//! A run turns a database of meshes into one descriptor per mesh and a dissimilarity between
//! descriptors: per-mesh features -> optional database-level fit (codebook, PCA; unsupervised,
//! on the database itself as the participants did) -> descriptor -> dissimilarity. Runs that
//! share their expensive stages (SG_L1..SG_L5, the four CompactBoFHKS runs) are computed together
//! by one [`Family`], so each mesh's features are computed once.
//!
//! One module per SHREC'15 group; [`registry`] lists all 37 runs of Table 1 and our baselines by
//! their Table 1 names, with the paper's figures.
//!
//! ```
//! let runs = nonrigid_methods::registry::all_runs();
//! assert!(runs.iter().any(|r| r.name == "SV-LSF_kpca50"));
//! ```

pub mod baselines;
pub mod compact_bof_hks;
pub mod edbcf;
pub mod family;
pub mod fvf;
pub mod hapt;
pub mod lai;
pub mod registry;
pub mod sg;
pub mod sid;
pub mod snu;
pub mod spectral_common;
pub mod sph;
pub mod sv_lsf;
pub mod tsasr;

pub use family::{
    Context, Description, Dissimilarity, Family, MethodError, Model, ModelHeader, Progress,
    RunResult, ShapeSet,
};
