//! `nonrigid perturb`: a perturbed copy of a database (same file names, same `.cla`), by one of
//! `nonrigid_mesh::perturb`'s kinds at one level.
//!
//! Every mesh file under the database folder (recursively, so both layouts work) is read,
//! perturbed with a seed derived from `--seed` and its path inside the database, and written
//! to the same path under `--out` in the same format; every `.cla` is copied. A mesh that
//! cannot be read or perturbed is named on stderr and not written (a stale copy at its output
//! path is removed, so the output never mixes levels); the others are still written, and the
//! command then exits with status 2. `perturb.json` in the output records the kind, level, seed,
//! a key of the source files' contents, and the failures.

use crate::error::bad_input;
use nonrigid_mesh::io::{read_mesh, write_mesh};
use nonrigid_mesh::perturb::{seed_for, Perturbation, DEFAULT_HOLE_AREA, KINDS};
use nonrigid_mesh::TriMesh;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the record written into a perturbed database.
pub const RECORD: &str = "perturb.json";

/// Arguments of `nonrigid perturb`.
#[derive(clap::Args)]
pub struct PerturbArgs {
    /// Database folder (SHREC layout or a folder per class).
    #[arg(long)]
    db: PathBuf,
    /// Output folder (created; may not be the database or inside it).
    #[arg(long)]
    out: PathBuf,
    /// Kind: noise (isotropic), noise-normal, remesh, decimate, holes, partial, resolution,
    /// rigid.
    #[arg(long)]
    kind: String,
    /// Level. noise, noise-normal: sigma as a fraction of the bounding-box diagonal; remesh:
    /// target edge length over the mean edge length; decimate: fraction of the faces kept;
    /// holes: number of holes; partial: fraction of the area kept; resolution: vertex count;
    /// rigid: largest relative scale change.
    #[arg(long)]
    level: f64,
    /// Area of each hole as a fraction of the surface (kind holes).
    #[arg(long, default_value_t = DEFAULT_HOLE_AREA)]
    hole_area: f64,
    /// Seed of every random step.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// No summary line.
    #[arg(long)]
    quiet: bool,
}

/// The record of one perturbed database (`perturb.json`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PerturbRecord {
    /// Kind name.
    pub kind: String,
    /// Level.
    pub level: f64,
    /// Area of each hole (kind holes).
    pub hole_area: f64,
    /// Batch seed.
    pub seed: u64,
    /// The source database.
    pub source: PathBuf,
    /// Hash of the kind, level, seed and every source file's path and bytes.
    pub key: String,
    /// Mesh files written.
    pub written: usize,
    /// `path: reason` of every mesh not written.
    pub failed: Vec<String>,
}

/// Mesh files and `.cla` files under `root`, as paths relative to it, sorted.
fn walk(root: &Path) -> anyhow::Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let mut meshes = Vec::new();
    let mut clas = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let dir = root.join(&rel);
        let rd =
            std::fs::read_dir(&dir).map_err(|e| bad_input(format!("{}: {e}", dir.display())))?;
        for entry in rd {
            let entry = entry.map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = rel.join(&name);
            let ft = entry.file_type()?;
            if ft.is_dir() {
                stack.push(path);
            } else if nonrigid_eval::dataset::mesh_stem(&name).is_some() {
                meshes.push(path);
            } else if name.to_ascii_lowercase().ends_with(".cla") {
                clas.push(path);
            }
        }
    }
    meshes.sort();
    clas.sort();
    Ok((meshes, clas))
}

/// The cache key of a perturbation of `db`: kind, level, hole area, seed and each file's
/// relative path and bytes.
pub fn perturb_key(
    db: &Path,
    kind: &str,
    level: f64,
    hole_area: f64,
    seed: u64,
) -> anyhow::Result<String> {
    database_key(db, &format!("{kind}|{level:?}|{hole_area:?}|{seed}"))
}

/// A key of `header` and every mesh and `.cla` file's relative path and bytes under `db`.
pub fn database_key(db: &Path, header: &str) -> anyhow::Result<String> {
    let (meshes, clas) = walk(db)?;
    let mut h = nonrigid_mesh::perturb::BatchKey::new();
    h.update(header.as_bytes());
    for rel in meshes.iter().chain(&clas) {
        let bytes = std::fs::read(db.join(rel))
            .map_err(|e| bad_input(format!("{}: {e}", db.join(rel).display())))?;
        h.update(rel.to_string_lossy().as_bytes());
        h.update(&bytes);
    }
    Ok(h.finish())
}

/// Writes the perturbed copy of `db` into `out` (see the module doc); returns the record.
pub fn perturb_database(
    db: &Path,
    out: &Path,
    kind: &str,
    level: f64,
    hole_area: f64,
    seed: u64,
) -> anyhow::Result<PerturbRecord> {
    let p = Perturbation::parse(kind, level, hole_area).map_err(bad_input)?;
    let key = perturb_key(db, kind, level, hole_area, seed)?;
    let mut record = PerturbRecord {
        kind: kind.to_string(),
        level,
        hole_area,
        seed,
        source: db.to_path_buf(),
        key,
        written: 0,
        failed: Vec::new(),
    };
    transform_database(db, out, &mut record, &|mesh, rel| {
        p.apply(mesh, seed_for(seed, rel))
            .map_err(|e| e.to_string())
    })?;
    Ok(record)
}

/// A mesh-to-mesh step applied to a database file: the mesh and its path inside the database.
pub type MeshStep<'a> = dyn Fn(&TriMesh, &str) -> Result<TriMesh, String> + Sync + 'a;

/// Applies `step` to every mesh file of `db` (in parallel), writing the results to the same
/// relative paths under `out` with every `.cla`, and `record` (its `written` and `failed`
/// filled in) as `out/perturb.json`. A file that fails is named in `record.failed` and not
/// written.
pub fn transform_database(
    db: &Path,
    out: &Path,
    record: &mut PerturbRecord,
    step: &MeshStep<'_>,
) -> anyhow::Result<()> {
    if !db.is_dir() {
        return Err(bad_input(format!("{}: not a folder", db.display())));
    }
    std::fs::create_dir_all(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    let (db_abs, out_abs) = (db.canonicalize()?, out.canonicalize()?);
    if out_abs.starts_with(&db_abs) {
        return Err(bad_input(format!(
            "the output {} is the database {} or inside it",
            out.display(),
            db.display()
        )));
    }
    let (meshes, clas) = walk(db)?;
    if meshes.is_empty() {
        return Err(bad_input(format!("{}: no mesh files", db.display())));
    }
    for rel in &clas {
        let to = out.join(rel);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::copy(db.join(rel), &to).map_err(|e| anyhow::anyhow!("{}: {e}", to.display()))?;
    }
    let results: Vec<Result<(), String>> = meshes
        .par_iter()
        .map(|rel| {
            let src = db.join(rel);
            let dst = out.join(rel);
            let done = read_mesh(&src)
                .map_err(|e| e.to_string())
                .and_then(|m| {
                    step(&m, &rel.to_string_lossy()).map_err(|e| format!("{}: {e}", src.display()))
                })
                .and_then(|m| {
                    if let Some(parent) = dst.parent() {
                        std::fs::create_dir_all(parent)
                            .map_err(|e| format!("{}: {e}", parent.display()))?;
                    }
                    write_mesh(&dst, &m).map_err(|e| e.to_string())
                });
            if done.is_err() {
                let _ = std::fs::remove_file(&dst);
            }
            done
        })
        .collect();
    record.failed = results.into_iter().filter_map(Result::err).collect();
    record.written = meshes.len() - record.failed.len();
    nonrigid_mesh::cache::write_atomic(
        &out.join(RECORD),
        serde_json::to_string_pretty(&record)?.as_bytes(),
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", out.join(RECORD).display()))?;
    Ok(())
}

/// Runs `nonrigid perturb`.
pub fn run(a: PerturbArgs) -> anyhow::Result<()> {
    let r = perturb_database(&a.db, &a.out, &a.kind, a.level, a.hole_area, a.seed)?;
    for f in &r.failed {
        eprintln!("error: {f} (not written)");
    }
    if !a.quiet {
        eprintln!(
            "wrote {} perturbed meshes ({} {}) to {}",
            r.written,
            a.kind,
            a.level,
            a.out.display()
        );
    }
    if !r.failed.is_empty() {
        return Err(bad_input(format!(
            "{} of {} meshes could not be perturbed and were not written (kinds: {})",
            r.failed.len(),
            r.failed.len() + r.written,
            KINDS.join(", ")
        )));
    }
    Ok(())
}
