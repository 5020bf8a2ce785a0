//! The index folder's `manifest.json`: what the index holds and where, readable without the tool.
//!
//! ```text
//! INDEX/
//!   manifest.json             this file (written last: a folder without it is not an index)
//!   models/<family>.model     each family's fitted model (NRMODEL1 magic, JSON header, state)
//!   descriptors/<run>.npy     N x d float32, rows in shape-id order (numpy.load reads it);
//!                             a run whose descriptors vary in length stores them flat (1-D)
//!                             with descriptors/<run>.offsets.npy (int64, N + 1 row starts)
//!   ann/<run>.hnsw            the approximate search graph of an L1 / L2 / cosine run, if built
//!   meshes/<id>-<file>        a byte copy of each shape's mesh file (refit, 3-D view)
//! ```

use nonrigid_encode::Distance;
use serde::{Deserialize, Serialize};

/// The `format` field of every nonrigid index manifest.
pub const FORMAT: &str = "nonrigid-index";
/// The index layout version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// One shape of the index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeEntry {
    /// Row of the shape in every descriptor file (0-based, dense).
    pub id: usize,
    /// The model name (the file stem, or the `.cla` model id).
    pub name: String,
    /// The source file's name.
    pub file: String,
    /// The mesh's content hash (blake3 of its vertices and faces).
    pub hash: String,
    /// The shape's class, where the database has a classification.
    pub class: Option<String>,
    /// Vertex count.
    pub vertices: usize,
    /// Face count.
    pub faces: usize,
    /// Whether the mesh is a closed, consistently oriented 2-manifold.
    pub watertight: bool,
    /// The copy of the mesh file inside the index (relative path), if one was kept.
    pub mesh: Option<String>,
}

/// One family's fitted model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FamilyEntry {
    /// The family id ([`nonrigid_methods::Family::id`]).
    pub id: String,
    /// Its parameters when fitted; an index is refused by a build whose family differs.
    pub params: String,
    /// The model file (relative path).
    pub model: String,
    /// The model's format version.
    pub model_version: u32,
    /// The runs of this family in the index.
    pub runs: Vec<String>,
    /// Ids of the shapes the model was fitted on (empty when the family fits nothing).
    pub fitted_on: Vec<usize>,
    /// Notes on the fit.
    pub notes: Vec<String>,
}

/// One run of the index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEntry {
    /// The Table 1 (or baseline) name.
    pub name: String,
    /// The family that computes it.
    pub family: String,
    /// The standard distance it is compared by, when it is one (else the run's own
    /// dissimilarity, which only the tool computes).
    pub distance: Option<Distance>,
    /// Descriptor length, when every shape's has the same length.
    pub dim: Option<usize>,
    /// The descriptor file (relative path).
    pub descriptors: String,
    /// The row-start file of varying-length descriptors (relative path).
    pub offsets: Option<String>,
    /// The approximate search graph (relative path), if built.
    pub ann: Option<String>,
}

/// Which part of a sharded build a folder holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard's number, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
    /// Shapes in the whole database.
    pub total: usize,
}

/// The whole manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// The layout version ([`FORMAT_VERSION`] when written by this build).
    pub format_version: u32,
    /// The nonrigid version that wrote the index.
    pub nonrigid_version: String,
    /// The seed of every random step of the fits and of describing.
    pub seed: u64,
    /// Which Laplace-Beltrami operator each family was fitted with and describes with
    /// (`default`: each family's own; absent, and read as `auto` everywhere, in indexes built
    /// before per-run defaults existed).
    #[serde(default = "nonrigid_methods::family::OperatorPolicy::legacy")]
    pub operator: nonrigid_methods::family::OperatorPolicy,
    /// The database the index was built from, as given.
    pub source: Option<String>,
    /// The track report made alongside, if any (relative to the index or absolute).
    pub track_report: Option<String>,
    /// Set in a shard of a sharded build (`nonrigid index merge` joins them).
    pub shard: Option<Shard>,
    /// The fitted families.
    pub families: Vec<FamilyEntry>,
    /// The runs, in registry order.
    pub runs: Vec<RunEntry>,
    /// The shapes, by id (a shard lists only its own).
    pub shapes: Vec<ShapeEntry>,
}

impl Manifest {
    /// The run entry named `name`.
    pub fn run(&self, name: &str) -> Option<&RunEntry> {
        self.runs.iter().find(|r| r.name == name)
    }

    /// The family entry with id `id`.
    pub fn family(&self, id: &str) -> Option<&FamilyEntry> {
        self.families.iter().find(|f| f.id == id)
    }
}
