//! A content-addressed disk cache for expensive per-mesh results (eigenpairs, signatures, LSFs).
//!
//! Entries are keyed by a string built from the mesh's content hash and the parameters that
//! produced the value; they are written to a temporary file and renamed, so a killed run never
//! leaves a half-written entry, and a later run resumes from whatever finished.
//!
//! Layout: `DIR/<kind>/<32 hex digits of blake3(key)>.bin`, one folder per kind ("eigen",
//! "spectral-sigs", ...). [`usage`] sums the entries of each kind and [`clean`] removes entries
//! by kind, age and a size bound (oldest first), for `nonrigid cache du` and `clean`. Age is the
//! file's modification time, i.e. when the entry was written: reads do not touch it (access
//! times are unreliable, often disabled by `noatime`), so a size bound removes the oldest
//! written entries, not the least recently read.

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

/// One cache entry on disk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entry {
    /// The kind (the entry's folder name).
    pub kind: String,
    /// The entry's file.
    pub path: PathBuf,
    /// Size in bytes.
    pub bytes: u64,
    /// When it was written (modification time).
    pub modified: std::time::SystemTime,
}

/// Every entry (`<kind>/<name>.bin`) under `dir`, sorted by kind then path; a missing `dir` has
/// none. Other files (a writer's temporary file) are not entries.
pub fn entries(dir: &Path) -> std::io::Result<Vec<Entry>> {
    let mut out = Vec::new();
    let top = match std::fs::read_dir(dir) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(e),
    };
    for kind in top {
        let kind = kind?;
        if !kind.file_type()?.is_dir() {
            continue;
        }
        let name = kind.file_name().to_string_lossy().into_owned();
        for f in std::fs::read_dir(kind.path())? {
            let f = f?;
            let path = f.path();
            let meta = f.metadata()?;
            if !meta.is_file() || path.extension().is_none_or(|e| e != "bin") {
                continue;
            }
            out.push(Entry {
                kind: name.clone(),
                path,
                bytes: meta.len(),
                modified: meta.modified()?,
            });
        }
    }
    out.sort_by(|a, b| (&a.kind, &a.path).cmp(&(&b.kind, &b.path)));
    Ok(out)
}

/// Entries and bytes of one kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KindUsage {
    /// The kind.
    pub kind: String,
    /// Number of entries.
    pub entries: u64,
    /// Their total size in bytes.
    pub bytes: u64,
}

/// The entries and bytes of each kind under `dir`, sorted by kind.
pub fn usage(dir: &Path) -> std::io::Result<Vec<KindUsage>> {
    let mut out: Vec<KindUsage> = Vec::new();
    for e in entries(dir)? {
        match out.last_mut() {
            Some(u) if u.kind == e.kind => {
                u.entries += 1;
                u.bytes += e.bytes;
            }
            _ => out.push(KindUsage {
                kind: e.kind,
                entries: 1,
                bytes: e.bytes,
            }),
        }
    }
    Ok(out)
}

/// Which entries [`clean`] removes; with no field set, every entry.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanRule {
    /// Only entries of this kind are considered (others are kept).
    pub kind: Option<String>,
    /// Remove the considered entries written longer ago than this.
    pub older_than: Option<std::time::Duration>,
    /// Then remove the oldest considered entries until the considered ones total at most this
    /// many bytes.
    pub max_bytes: Option<u64>,
}

/// What [`clean`] removed and kept.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CleanReport {
    /// Entries removed.
    pub removed: u64,
    /// Their bytes.
    pub removed_bytes: u64,
    /// Entries left (of every kind).
    pub kept: u64,
    /// Their bytes.
    pub kept_bytes: u64,
}

/// Removes the entries under `dir` that `rule` selects, with `now` as the present time: first
/// those older than `rule.older_than`, then, oldest first (ties by path), until what is left of
/// the considered entries fits `rule.max_bytes`. A rule with neither bound removes every
/// considered entry. With `dry_run`, reports the same without removing anything.
pub fn clean(
    dir: &Path,
    rule: &CleanRule,
    now: std::time::SystemTime,
    dry_run: bool,
) -> std::io::Result<CleanReport> {
    let all = entries(dir)?;
    let (mut considered, others): (Vec<Entry>, Vec<Entry>) = all
        .into_iter()
        .partition(|e| rule.kind.as_ref().is_none_or(|k| *k == e.kind));
    let age = |e: &Entry| now.duration_since(e.modified).unwrap_or_default();
    let mut remove = Vec::new();
    if rule.older_than.is_none() && rule.max_bytes.is_none() {
        remove = std::mem::take(&mut considered);
    }
    if let Some(limit) = rule.older_than {
        let (old, young): (Vec<Entry>, Vec<Entry>) =
            considered.into_iter().partition(|e| age(e) > limit);
        remove.extend(old);
        considered = young;
    }
    if let Some(max) = rule.max_bytes {
        considered.sort_by(|a, b| (a.modified, &a.path).cmp(&(b.modified, &b.path)));
        let mut total: u64 = considered.iter().map(|e| e.bytes).sum();
        let mut cut = 0;
        while total > max && cut < considered.len() {
            total -= considered[cut].bytes;
            cut += 1;
        }
        remove.extend(considered.drain(..cut));
    }
    let mut report = CleanReport::default();
    for e in &remove {
        if !dry_run {
            match std::fs::remove_file(&e.path) {
                Ok(()) => {}
                // Removed meanwhile by another process: still gone.
                Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
                Err(err) => return Err(err),
            }
        }
        report.removed += 1;
        report.removed_bytes += e.bytes;
    }
    for e in considered.iter().chain(&others) {
        report.kept += 1;
        report.kept_bytes += e.bytes;
    }
    Ok(report)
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

    /// A cache with entries of two kinds, of known sizes, with modification times `age` seconds
    /// before `now`.
    fn filled(dir: &Path, now: std::time::SystemTime) -> Vec<(String, String, u64)> {
        let cache = DiskCache::new(dir);
        let spec = [
            ("eigen", "a", 1000u64, 300u64),
            ("eigen", "b", 2000, 100),
            ("sigs", "c", 500, 200),
        ];
        for (kind, key, len, age) in spec {
            cache.put(kind, key, &vec![7u8; len as usize]).unwrap();
            let p = cache.path_for(kind, key).unwrap();
            let f = std::fs::File::options().write(true).open(&p).unwrap();
            f.set_modified(now - std::time::Duration::from_secs(age))
                .unwrap();
        }
        // A writer's leftover temporary file is not an entry.
        std::fs::write(dir.join("eigen").join(".tmpXYZ"), b"partial").unwrap();
        spec.iter()
            .map(|&(k, key, _, _)| {
                let p = cache.path_for(k, key).unwrap();
                (
                    k.to_string(),
                    key.to_string(),
                    std::fs::metadata(p).unwrap().len(),
                )
            })
            .collect()
    }

    #[test]
    fn usage_sums_each_kind() {
        let dir = tempfile::tempdir().unwrap();
        let now = std::time::SystemTime::now();
        let sizes = filled(dir.path(), now);
        // bincode: the key and the payload, each after a u64 length.
        let payload = [1000u64, 2000, 500];
        for ((_, key, len), p) in sizes.iter().zip(payload) {
            assert_eq!(*len, 16 + key.len() as u64 + p);
        }
        let u = usage(dir.path()).unwrap();
        assert_eq!(
            u,
            vec![
                KindUsage {
                    kind: "eigen".into(),
                    entries: 2,
                    bytes: sizes[0].2 + sizes[1].2
                },
                KindUsage {
                    kind: "sigs".into(),
                    entries: 1,
                    bytes: sizes[2].2
                },
            ]
        );
        assert!(usage(&dir.path().join("absent")).unwrap().is_empty());
    }

    #[test]
    fn clean_by_kind_age_and_size() {
        let now = std::time::SystemTime::now();
        let secs = std::time::Duration::from_secs;
        let run = |rule: CleanRule, dry: bool| {
            let dir = tempfile::tempdir().unwrap();
            let sizes = filled(dir.path(), now);
            let r = clean(dir.path(), &rule, now, dry).unwrap();
            let cache = DiskCache::new(dir.path());
            let left: Vec<String> = sizes
                .iter()
                .filter(|(k, key, _)| cache.contains(k, key))
                .map(|(_, key, _)| key.clone())
                .collect();
            (r, left, sizes)
        };
        // Everything of one kind.
        let (r, left, s) = run(
            CleanRule {
                kind: Some("eigen".into()),
                ..Default::default()
            },
            false,
        );
        assert_eq!(left, vec!["c"]);
        assert_eq!(
            (r.removed, r.removed_bytes, r.kept, r.kept_bytes),
            (2, s[0].2 + s[1].2, 1, s[2].2)
        );
        // Older than 150 s: a (300 s) and c (200 s).
        let (_, left, _) = run(
            CleanRule {
                older_than: Some(secs(150)),
                ..Default::default()
            },
            false,
        );
        assert_eq!(left, vec!["b"]);
        // At most the size of b: the oldest go first (a, then c), b stays.
        let (r, left, s) = run(
            CleanRule {
                max_bytes: Some(2100),
                ..Default::default()
            },
            false,
        );
        assert!(s[1].2 <= 2100 && s[1].2 + s[2].2 > 2100);
        assert_eq!(left, vec!["b"]);
        assert_eq!(r.removed, 2);
        // A bound that holds already removes nothing; a dry run removes nothing but reports.
        let (r, left, _) = run(
            CleanRule {
                max_bytes: Some(1 << 20),
                ..Default::default()
            },
            false,
        );
        assert_eq!((r.removed, left.len()), (0, 3));
        let (r, left, _) = run(CleanRule::default(), true);
        assert_eq!((r.removed, r.kept, left.len()), (3, 0, 3));
        // Every entry, and the temporary file is left alone.
        let dir = tempfile::tempdir().unwrap();
        filled(dir.path(), now);
        let r = clean(dir.path(), &CleanRule::default(), now, false).unwrap();
        assert_eq!((r.removed, r.kept), (3, 0));
        assert!(dir.path().join("eigen").join(".tmpXYZ").is_file());
        assert!(usage(dir.path()).unwrap().is_empty());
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
