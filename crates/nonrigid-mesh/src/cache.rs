//! A content-addressed disk cache for expensive per-mesh results (eigenpairs, signatures, LSFs).
//!
//! Entries are keyed by a string built from the mesh's content hash and the parameters that
//! produced the value; they are written to a temporary file and renamed, so a killed run never
//! leaves a half-written entry, and a later run resumes from whatever finished.

use serde::{de::DeserializeOwned, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed to disk,
/// then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_replacing(path, bytes, true)
}

/// [`write_atomic`] with the flush to disk optional. Without it, a process that is killed still
/// never leaves a half-written file (the rename is atomic), but a crash of the whole machine may;
/// the cache takes that risk, since a corrupt entry reads as absent and is recomputed, and the
/// flush held a worker thread idle for each of the 20 MB of eigenpairs and signatures that a
/// 10K-vertex mesh writes.
fn write_replacing(path: &Path, bytes: &[u8], sync: bool) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir)?;
    tmp.write_all(bytes)?;
    if sync {
        tmp.as_file().sync_data()?;
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// A folder of cached values, one file per key.
#[derive(Debug, Clone)]
pub struct DiskCache {
    dir: Option<PathBuf>,
}

impl DiskCache {
    /// A cache stored under `dir` (created on first write).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        DiskCache {
            dir: Some(dir.into()),
        }
    }

    /// A cache that stores nothing: every lookup computes.
    pub fn disabled() -> Self {
        DiskCache { dir: None }
    }

    /// The folder, if enabled.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The file holding `key` in namespace `kind` (e.g. "eigen").
    fn path_for(&self, kind: &str, key: &str) -> Option<PathBuf> {
        let digest = blake3::hash(key.as_bytes()).to_hex();
        self.dir
            .as_ref()
            .map(|d| d.join(kind).join(format!("{}.bin", &digest[..32])))
    }

    /// Loads the value for `key`, if present and readable (a corrupt entry counts as absent).
    pub fn get<T: DeserializeOwned>(&self, kind: &str, key: &str) -> Option<T> {
        let path = self.path_for(kind, key)?;
        let bytes = std::fs::read(path).ok()?;
        let (stored_key, value): (String, T) = bincode::deserialize(&bytes).ok()?;
        (stored_key == key).then_some(value)
    }

    /// Whether an entry for `key` exists (without reading it; a corrupt entry still counts).
    pub fn contains(&self, kind: &str, key: &str) -> bool {
        self.path_for(kind, key).is_some_and(|p| p.is_file())
    }

    /// Stores the value for `key` (atomically). Errors are returned, not swallowed.
    pub fn put<T: Serialize>(&self, kind: &str, key: &str, value: &T) -> std::io::Result<()> {
        let Some(path) = self.path_for(kind, key) else {
            return Ok(());
        };
        let bytes = bincode::serialize(&(key, value)).map_err(std::io::Error::other)?;
        write_replacing(&path, &bytes, false)
    }

    /// Returns the cached value for `key`, or computes, stores and returns it.
    pub fn get_or_compute<T, E, F>(&self, kind: &str, key: &str, compute: F) -> Result<T, E>
    where
        T: Serialize + DeserializeOwned,
        F: FnOnce() -> Result<T, E>,
        E: From<std::io::Error>,
    {
        if let Some(v) = self.get(kind, key) {
            return Ok(v);
        }
        let v = compute()?;
        self.put(kind, key, &v)?;
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_recompute_only_once() {
        let dir = tempfile::tempdir().unwrap();
        let cache = DiskCache::new(dir.path());
        let mut calls = 0;
        for _ in 0..2 {
            let v: Vec<f64> = cache
                .get_or_compute("t", "mesh=abc;k=3", || {
                    calls += 1;
                    Ok::<_, std::io::Error>(vec![1.0, 2.0, 3.0])
                })
                .unwrap();
            assert_eq!(v, vec![1.0, 2.0, 3.0]);
        }
        assert_eq!(calls, 1);
        // Another key is another entry.
        assert!(cache.get::<Vec<f64>>("t", "mesh=abc;k=4").is_none());
        assert!(cache.contains("t", "mesh=abc;k=3"));
        assert!(!cache.contains("t", "mesh=abc;k=4"));
        assert!(!DiskCache::disabled().contains("t", "mesh=abc;k=3"));
    }

    #[test]
    fn corrupt_entry_is_recomputed() {
        let dir = tempfile::tempdir().unwrap();
        let cache = DiskCache::new(dir.path());
        cache.put("t", "k", &vec![1u32]).unwrap();
        let p = cache.path_for("t", "k").unwrap();
        std::fs::write(&p, b"garbage").unwrap();
        assert!(cache.get::<Vec<u32>>("t", "k").is_none());
    }
}
