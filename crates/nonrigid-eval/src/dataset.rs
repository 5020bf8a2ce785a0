//! A database of meshes with its classification, loaded from one of two layouts:
//!
//! - the SHREC layout (as the SHREC'11 and SHREC'15 non-rigid tracks ship it): files
//!   `T<i>.<off|obj|ply|stl>[.gz]` in one folder with a `.cla` (`test.cla`, or the only `.cla`
//!   there) whose model ids are the `<i>`;
//! - a folder per class: `<root>/<class>/[sub/]*.<ext>`; models get the ids `0 .. N-1` in
//!   class-then-path order and the classification is written to `<root>/dataset.cla`.
//!
//! Rows follow the SHREC convention ([`crate::RowOrder::Id`]), so row k of a matrix computed
//! over `mesh_paths` is model `names[k]`. A listed model without a file, or a mesh file that the
//! `.cla` does not list, is an error, or a warning (and the model is left out) when unlisted
//! files are allowed. Only paths are gathered here; reading the meshes is the mesh crate's job.

use crate::cla::Classification;
use crate::error::{EvalError, Result};
use crate::order::RowOrder;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

/// Mesh file extensions recognised (each also with a trailing `.gz`).
pub const MESH_EXTENSIONS: [&str; 4] = ["off", "obj", "ply", "stl"];
/// Name of the classification written for a folder-per-class database.
pub const WRITTEN_CLA: &str = "dataset.cla";

/// An ordered database: mesh paths, their ids and classes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dataset {
    /// The folder it was loaded from.
    pub root: PathBuf,
    /// The `.cla` read (SHREC layout) or written (folder per class).
    pub cla_path: PathBuf,
    /// Mesh file of each model, in row order.
    pub mesh_paths: Vec<PathBuf>,
    /// Model id of each model, in row order.
    pub names: Vec<String>,
    /// Class index of each model, in row order.
    pub class_of: Vec<usize>,
    /// Class names, in `.cla` order.
    pub class_names: Vec<String>,
}

fn derr(path: &Path, reason: impl Into<String>) -> EvalError {
    EvalError::Dataset {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// The stem of a mesh file name (`T12.off.gz` -> `T12`), or `None` if it is not a mesh file.
pub fn mesh_stem(file_name: &str) -> Option<&str> {
    let lower = file_name.to_ascii_lowercase();
    let base_len = if lower.ends_with(".gz") {
        file_name.len() - 3
    } else {
        file_name.len()
    };
    let base = &file_name[..base_len];
    let dot = base.rfind('.')?;
    let ext = base[dot + 1..].to_ascii_lowercase();
    (MESH_EXTENSIONS.contains(&ext.as_str()) && dot > 0).then(|| &base[..dot])
}

fn read_dir_sorted(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| EvalError::io(dir, e))? {
        let e = e.map_err(|e| EvalError::io(dir, e))?;
        v.push(e.path());
    }
    v.sort();
    Ok(v)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn list_preview(items: &[String]) -> String {
    let shown: Vec<&str> = items.iter().take(5).map(String::as_str).collect();
    if items.len() > 5 {
        format!("{}, ... ({} in all)", shown.join(", "), items.len())
    } else {
        shown.join(", ")
    }
}

impl Dataset {
    /// Loads a database folder in either layout; returns the dataset and the warnings (missing
    /// or unlisted files left out when `allow_unlisted`, empty class folders).
    pub fn load(dir: &Path, allow_unlisted: bool) -> Result<(Dataset, Vec<String>)> {
        if !dir.is_dir() {
            return Err(derr(dir, "not a folder"));
        }
        let entries = read_dir_sorted(dir)?;
        let has_meshes = entries
            .iter()
            .any(|p| p.is_file() && mesh_stem(&file_name(p)).is_some());
        if has_meshes {
            Dataset::load_shrec(dir, &entries, allow_unlisted)
        } else {
            Dataset::load_class_folders(dir, &entries)
        }
    }

    fn load_shrec(
        dir: &Path,
        entries: &[PathBuf],
        allow_unlisted: bool,
    ) -> Result<(Dataset, Vec<String>)> {
        let clas: Vec<&PathBuf> = entries
            .iter()
            .filter(|p| p.is_file() && file_name(p).to_ascii_lowercase().ends_with(".cla"))
            .collect();
        let cla_path = match clas.iter().find(|p| file_name(p) == "test.cla") {
            Some(p) => (*p).clone(),
            None => match clas.as_slice() {
                [one] => (*one).clone(),
                [] => return Err(derr(dir, "mesh files but no .cla classification")),
                many => {
                    let names: Vec<String> = many.iter().map(|p| file_name(p)).collect();
                    return Err(derr(
                        dir,
                        format!(
                            "several .cla files and no test.cla: {}",
                            list_preview(&names)
                        ),
                    ));
                }
            },
        };
        let cla = Classification::read(&cla_path)?;

        // Mesh files by stem; two files with one stem would make the model ambiguous.
        let mut by_stem: HashMap<String, PathBuf> = HashMap::new();
        for p in entries.iter().filter(|p| p.is_file()) {
            let name = file_name(p);
            if let Some(stem) = mesh_stem(&name) {
                if let Some(prev) = by_stem.insert(stem.to_string(), p.clone()) {
                    return Err(derr(
                        dir,
                        format!(
                            "two mesh files for one model: {} and {}",
                            file_name(&prev),
                            name
                        ),
                    ));
                }
            }
        }
        let labels = cla.labels(RowOrder::Id);
        let mut used: HashSet<String> = HashSet::new();
        let mut paths = Vec::with_capacity(labels.names.len());
        let mut missing_rows = Vec::new();
        let mut missing = Vec::new();
        for (k, id) in labels.names.iter().enumerate() {
            let t = format!("T{id}");
            let hit = [t.as_str(), id.as_str()]
                .into_iter()
                .find(|s| by_stem.contains_key(*s));
            match hit {
                Some(s) => {
                    used.insert(s.to_string());
                    paths.push(by_stem[s].clone());
                }
                None => {
                    missing.push(id.clone());
                    missing_rows.push(k);
                    paths.push(dir.join(format!("T{id}.off")));
                }
            }
        }
        let mut unlisted: Vec<String> = by_stem
            .iter()
            .filter(|(s, _)| !used.contains(*s))
            .map(|(_, p)| file_name(p))
            .collect();
        unlisted.sort();
        let cla_name = file_name(&cla_path);
        let mut warnings = Vec::new();
        if !missing.is_empty() {
            let msg = format!(
                "{} model(s) listed in {cla_name} have no mesh file (T<id>.<off|obj|ply|stl>[.gz]): {}",
                missing.len(),
                list_preview(&missing)
            );
            if !allow_unlisted {
                return Err(derr(dir, msg));
            }
            warnings.push(format!("{}: {msg}; left out", dir.display()));
        }
        if !unlisted.is_empty() {
            let msg = format!(
                "{} mesh file(s) not listed in {cla_name}: {}",
                unlisted.len(),
                list_preview(&unlisted)
            );
            if !allow_unlisted {
                return Err(derr(dir, msg));
            }
            warnings.push(format!("{}: {msg}; ignored", dir.display()));
        }
        let mut ds = Dataset {
            root: dir.to_path_buf(),
            cla_path,
            mesh_paths: paths,
            names: labels.names,
            class_of: labels.class_of,
            class_names: labels.class_names,
        };
        ds.remove(&missing_rows)?;
        Ok((ds, warnings))
    }

    fn load_class_folders(dir: &Path, entries: &[PathBuf]) -> Result<(Dataset, Vec<String>)> {
        let mut warnings = Vec::new();
        let mut classes: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
        for sub in entries.iter().filter(|p| p.is_dir()) {
            let raw = file_name(sub);
            if raw.starts_with('.') {
                continue;
            }
            let mut files = Vec::new();
            collect_meshes(sub, &mut files)?;
            if files.is_empty() {
                warnings.push(format!("{}: no mesh files; not a class", sub.display()));
                continue;
            }
            // .cla tokens cannot hold whitespace.
            let name: String = raw
                .chars()
                .map(|c| if c.is_whitespace() { '_' } else { c })
                .collect();
            if classes.insert(name.clone(), files).is_some() {
                return Err(derr(
                    sub,
                    format!("two class folders map to the class name '{name}'"),
                ));
            }
        }
        if classes.is_empty() {
            return Err(derr(
                dir,
                "no mesh files: expected T<i>.<off|obj|ply|stl> with a .cla, or a folder per class",
            ));
        }
        let mut ds = Dataset {
            root: dir.to_path_buf(),
            cla_path: dir.join(WRITTEN_CLA),
            mesh_paths: Vec::new(),
            names: Vec::new(),
            class_of: Vec::new(),
            class_names: Vec::new(),
        };
        for (ci, (name, files)) in classes.into_iter().enumerate() {
            ds.class_names.push(name);
            for f in files {
                ds.names.push(ds.mesh_paths.len().to_string());
                ds.mesh_paths.push(f);
                ds.class_of.push(ci);
            }
        }
        ds.to_classification().write(&ds.cla_path)?;
        Ok((ds, warnings))
    }

    /// Number of models.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True when there are no models.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Drops the models at the given rows (e.g. meshes that failed to load) and any class left
    /// empty, keeping the order of the rest.
    pub fn remove(&mut self, rows: &[usize]) -> Result<()> {
        if let Some(&bad) = rows.iter().find(|&&r| r >= self.len()) {
            return Err(EvalError::Input(format!(
                "row {bad} out of range: the dataset has {} models",
                self.len()
            )));
        }
        let drop: HashSet<usize> = rows.iter().copied().collect();
        let keep: Vec<usize> = (0..self.len()).filter(|i| !drop.contains(i)).collect();
        let mut used = vec![false; self.class_names.len()];
        for &i in &keep {
            used[self.class_of[i]] = true;
        }
        let mut new_index = vec![usize::MAX; self.class_names.len()];
        let mut names = Vec::new();
        for (c, n) in self.class_names.iter().enumerate() {
            if used[c] {
                new_index[c] = names.len();
                names.push(n.clone());
            }
        }
        self.mesh_paths = keep.iter().map(|&i| self.mesh_paths[i].clone()).collect();
        self.names = keep.iter().map(|&i| self.names[i].clone()).collect();
        self.class_of = keep.iter().map(|&i| new_index[self.class_of[i]]).collect();
        self.class_names = names;
        Ok(())
    }

    /// The classification of the (current) models: classes in order, models in row order.
    pub fn to_classification(&self) -> Classification {
        let mut classes: Vec<crate::ClassEntry> = self
            .class_names
            .iter()
            .map(|n| crate::ClassEntry {
                name: n.clone(),
                parent: "0".into(),
                models: Vec::new(),
            })
            .collect();
        for (name, &c) in self.names.iter().zip(&self.class_of) {
            classes[c].models.push(name.clone());
        }
        Classification { classes }
    }
}

fn collect_meshes(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for p in read_dir_sorted(dir)? {
        if file_name(&p).starts_with('.') {
            continue;
        }
        if p.is_dir() {
            collect_meshes(&p, out)?;
        } else if mesh_stem(&file_name(&p)).is_some() {
            out.push(p);
        }
    }
    Ok(())
}
