//! The track runner: runs SHREC'15's runs on a database and reports like the paper (Lian et al.,
//! "SHREC'15 Track: Non-rigid 3D Shape Retrieval", 3DOR 2015: Table 1, Figures 8 and 9).
//!
//! [`run_track`] does, in order:
//! 1. load the database ([`nonrigid_eval::Dataset`]; the default small synthetic benchmark is
//!    generated first when no database is given and [`DEFAULT_DB`] is absent);
//! 2. a **validation pass** ([`validate`]): every mesh is read and checked before any heavy
//!    work; a mesh that cannot be used stops the track naming the file, or with `skip_bad` is
//!    left out of the database and of its class and named in the report;
//! 3. each selected run through its [`nonrigid_methods::Family`], a family computed once for
//!    all its wanted runs; per-mesh work is parallel (rayon, in a pool of `jobs` threads) and
//!    cached on disk by content hash and parameters, stored as each mesh finishes, so a killed
//!    track resumes where it stopped;
//! 4. `OUT/<run>.matrix` (SHREC text) per run, the evaluation of all of them
//!    ([`nonrigid_eval::evaluate`]) with the eval crate's outputs (`table.md`, `table.csv`,
//!    `results.json`, `pr.svg|png`, `measures.svg|png`), `timings.json`, and `OUT/report.html`
//!    ([`report`]), one self-contained page.
//!
//! ```no_run
//! let opts = nonrigid_track::TrackOptions::default();
//! let summary = nonrigid_track::run_track(&opts).unwrap();
//! println!("{} runs in {:.1} s", summary.runs.len(), summary.seconds);
//! ```

pub mod error;
pub mod progress;
pub mod report;
pub mod runner;
pub mod validate;

pub use error::{Result, TrackError};
pub use nonrigid_methods::family::{OperatorChoice, OperatorPolicy};
pub use progress::{StageTime, TrackProgress};
pub use runner::{
    build_index, describe, ensure_default_db, matrix, resolve_runs, run_track, IndexBuildOptions,
    RunSelection, RunSummary, TrackOptions, TrackSummary,
};
pub use validate::BadMesh;

/// Where `nonrigid track` with no `--db` finds (or generates) its benchmark.
pub const DEFAULT_DB: &str = "nonrigid-data/synth-default";
/// Where the labelled reference benchmark for Lai et al.'s Multi-Feature weights is generated.
pub const DEFAULT_REFERENCE: &str = "nonrigid-data/synth-reference";
/// Where `nonrigid track` writes its outputs by default.
pub const DEFAULT_OUT: &str = "nonrigid-out";
/// The cache folder inside the output folder, unless one is given.
pub const CACHE_SUBDIR: &str = "cache";
