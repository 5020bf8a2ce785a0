//! The validation pass: before any heavy work, every mesh of the database is read and checked
//! for what the methods need, so that a corrupt file stops the track at once with its name
//! (or, with `--skip-bad`, is left out of the database and of its class and named in the report).

use nonrigid_eval::Dataset;
use nonrigid_mesh::TriMesh;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;

/// A mesh that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BadMesh {
    /// The file.
    pub path: PathBuf,
    /// The model id.
    pub name: String,
    /// The model's class.
    pub class: String,
    /// Why it cannot be used.
    pub reason: String,
}

/// What the validation pass found.
pub struct Validated {
    /// The meshes that can be used, in row order (`None` where the mesh is bad).
    pub meshes: Vec<Option<TriMesh>>,
    /// The meshes that cannot be used.
    pub bad: Vec<(usize, BadMesh)>,
    /// Usable meshes with defects worth reporting (holes, several components, ...).
    pub warnings: Vec<String>,
}

pub use nonrigid_mesh::check::usable;

/// Reads and checks every mesh of `ds` in parallel, calling `tick` after each.
pub fn validate(ds: &Dataset, tick: &(dyn Fn() + Sync)) -> Validated {
    let results: Vec<Result<(TriMesh, Vec<String>), String>> = ds
        .mesh_paths
        .par_iter()
        .map(|p| {
            let r = nonrigid_mesh::io::read_mesh(p)
                .map_err(|e| e.to_string())
                .and_then(|m| {
                    usable(&m)?;
                    let problems = nonrigid_mesh::check::check(&m).summary_problems();
                    Ok((m, problems))
                });
            tick();
            r
        })
        .collect();
    let mut out = Validated {
        meshes: Vec::with_capacity(results.len()),
        bad: Vec::new(),
        warnings: Vec::new(),
    };
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok((m, problems)) => {
                if !problems.is_empty() {
                    out.warnings.push(format!(
                        "{} ({}): {}",
                        ds.names[i],
                        ds.mesh_paths[i].display(),
                        problems.join(", ")
                    ));
                }
                out.meshes.push(Some(m));
            }
            Err(reason) => {
                // The mesh crate's messages already name the file; keep only the reason part.
                let path = ds.mesh_paths[i].clone();
                let shown = path.display().to_string();
                let reason = reason
                    .strip_prefix(&shown)
                    .map(|r| r.trim_start_matches(':').trim().to_string())
                    .unwrap_or(reason);
                out.bad.push((
                    i,
                    BadMesh {
                        path,
                        name: ds.names[i].clone(),
                        class: ds.class_names[ds.class_of[i]].clone(),
                        reason,
                    },
                ));
                out.meshes.push(None);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usable_rejects_empty_flat_and_nan() {
        let tet = nonrigid_mesh::primitives::tetrahedron();
        assert!(usable(&tet).is_ok());
        let mut nan = tet.clone();
        nan.positions[2][1] = f64::NAN;
        assert!(usable(&nan).unwrap_err().contains("vertex 2"));
        let mut flat = tet.clone();
        for p in &mut flat.positions {
            *p = [0.0, 0.0, 0.0];
        }
        assert!(usable(&flat).unwrap_err().contains("area"));
        let none = TriMesh::new(tet.positions.clone(), vec![]).unwrap();
        assert!(usable(&none).unwrap_err().contains("no faces"));
    }
}
