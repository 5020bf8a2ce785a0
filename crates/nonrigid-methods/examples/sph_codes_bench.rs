//! Times SPH_SparseCoding's per-shape work, the elastic-net codes of a shape's sampled
//! `rho`-curves against the fitted dictionaries, on the fields and dictionaries a track run
//! left in its cache, and checks the codes' optimality (KKT):
//! `cargo run --release -p nonrigid-methods --example sph_codes_bench -- CACHE_DIR [SHAPES] [--kkt]`.

use nonrigid_encode::sparse::{kkt_violation, pool_mean, Dictionary, SparseParams};
use nonrigid_encode::Features;
use nonrigid_methods::sph::{SphField, SphParams};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A cache entry: bincode of `(key, value)` (`nonrigid_mesh::cache`).
fn read_entry<T: serde::de::DeserializeOwned>(path: &Path) -> Result<(String, T), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    bincode::deserialize(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cache = PathBuf::from(
        args.first()
            .ok_or("usage: sph_codes_bench CACHE_DIR [SHAPES] [--kkt]")?,
    );
    let shapes: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(8);
    let kkt = args.iter().any(|a| a == "--kkt");
    let list = |kind: &str| -> Result<Vec<PathBuf>, String> {
        let dir = cache.join(kind);
        let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        paths.sort();
        Ok(paths)
    };
    // The newest fit's dictionaries (the key's version tag names it).
    let mut dicts: Vec<(String, Dictionary)> = Vec::new();
    for path in list("sph-dict")? {
        dicts.push(read_entry(&path)?);
    }
    let newest = dicts
        .iter()
        .map(|(k, _)| k.split(';').next().unwrap_or("").to_string())
        .max();
    let mut dicts: Vec<Dictionary> = dicts
        .into_iter()
        .filter(|(k, _)| Some(k.split(';').next().unwrap_or("").to_string()) == newest)
        .map(|(_, d)| d)
        .collect();
    dicts.sort_by_key(|d| d.len());
    let fields: Vec<SphField> = list("sph-field")?
        .iter()
        .take(shapes)
        .map(|p| read_entry(p).map(|(_, f)| f))
        .collect::<Result<_, _>>()?;
    if dicts.is_empty() || fields.is_empty() {
        return Err("the cache holds no SPH dictionary or field".into());
    }
    let m = SphParams::default().rho_count;
    let p = SphParams::default().coding();
    for dict in &dicts {
        let atoms: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let mut seconds = 0.0;
        let mut worst = 0.0f64;
        for f in &fields {
            let x = Features::new(f.curves.clone(), m).map_err(|e| e.to_string())?;
            let t = Instant::now();
            let codes = dict.encode(&x, &p).map_err(|e| e.to_string())?;
            std::hint::black_box(pool_mean(&codes));
            seconds += t.elapsed().as_secs_f64();
            if kkt {
                worst = worst.max(largest_violation(&atoms, &x, &codes, &p));
            }
        }
        print!(
            "{} atoms: {:.3} s per shape ({} shapes of {} curves)",
            dict.len(),
            seconds / fields.len() as f64,
            fields.len(),
            fields[0].curves.len() / m
        );
        if kkt {
            print!(", largest KKT violation {worst:.1e}");
        }
        println!();
    }
    Ok(())
}

fn largest_violation(atoms: &[f64], x: &Features, codes: &Features, p: &SparseParams) -> f64 {
    (0..x.rows())
        .map(|i| {
            let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
            let a: Vec<f64> = codes.row(i).iter().map(|&v| v as f64).collect();
            kkt_violation(atoms, &y, &a, p)
        })
        .fold(0.0, f64::max)
}
