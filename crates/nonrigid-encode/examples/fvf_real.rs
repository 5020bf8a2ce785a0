//! Times the FVF Fisher encoding on real dictionaries and signatures from a `nonrigid track`
//! cache, and checks the one-pass 1-D encoder ([`Fisher1d`]) against the general one bit for bit:
//! `cargo run --release -p nonrigid-encode --example fvf_real [-- CACHE_DIR]`
//! (default `/tmp/pf/out/cache`; it reads `fvf-gmm/` and `spectral-sigs/`). `BENCH_SHAPES` caps the
//! number of shapes (default 30). Run with `RAYON_NUM_THREADS=1` to compare CPU time: the general
//! path fans each layer out over rayon, `Fisher1d` runs sequentially.
//!
//! The layer glue (HKS times the surface area, per-layer standardisation) repeats
//! `nonrigid_methods::fvf` so that the values are those the track encodes.

use nonrigid_encode::fisher::{encode_sparse, Fisher1d, FisherParams};
use nonrigid_encode::gmm::Gmm;
use nonrigid_encode::Features;
use std::path::Path;
use std::time::Instant;

/// `nonrigid_methods::fvf::Layer` as bincode stores it: shift, scale, GMM.
type Layer = (f64, f64, Gmm);
/// `SpectralSignatures` as bincode stores it: n, hks, sihks, wks, area, pairs.
type Sigs = (usize, Vec<f32>, Vec<f32>, Vec<f32>, f64, usize);

fn read<T: serde::de::DeserializeOwned>(p: &Path) -> Option<(String, T)> {
    bincode::deserialize(&std::fs::read(p).ok()?).ok()
}

fn files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.sort();
    v
}

fn main() {
    let cache = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "/tmp/pf/out/cache".into());
    let cache = Path::new(&cache);
    let max_shapes: usize = std::env::var("BENCH_SHAPES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30);
    // Dictionaries by signature tag (0 hks, 1 sihks, 2 wks).
    let mut dicts: [Option<Vec<Layer>>; 3] = [None, None, None];
    for f in files(&cache.join("fvf-gmm")) {
        let Some((key, layers)) = read::<Vec<Layer>>(&f) else {
            continue;
        };
        for (i, tag) in ["sig=hks;", "sig=sihks;", "sig=wks;"].iter().enumerate() {
            if key.contains(tag) {
                dicts[i] = Some(layers.clone());
            }
        }
    }
    let shapes: Vec<Sigs> = files(&cache.join("spectral-sigs"))
        .iter()
        .filter_map(|f| read::<Sigs>(f).map(|r| r.1))
        .take(max_shapes)
        .collect();
    println!(
        "{} shapes, dictionaries present: {:?}",
        shapes.len(),
        dicts.each_ref().map(|d| d.is_some())
    );
    let prepared: Vec<Option<Vec<Fisher1d>>> = dicts
        .iter()
        .map(|d| {
            d.as_ref()
                .map(|ls| ls.iter().map(|l| Fisher1d::new(&l.2).unwrap()).collect())
        })
        .collect();
    let (mut t_old, mut t_new, mut values, mut differ) = (0.0, 0.0, 0usize, 0usize);
    // Posteriors kept within LOG_MARGIN over all components, on the first few layer sets.
    let mut kept = (0usize, 0usize, 0usize);
    for s in &shapes {
        for (w, d) in dicts.iter().enumerate() {
            let Some(layers) = d else { continue };
            let raw = [&s.1, &s.2, &s.3][w];
            let dim = raw.len() / s.0.max(1);
            let vals: Vec<f32> = if w == 0 {
                raw.iter().map(|&x| (x as f64 * s.4) as f32).collect()
            } else {
                raw.clone()
            };
            let cols: Vec<Vec<f32>> = layers
                .iter()
                .enumerate()
                .map(|(j, l)| {
                    (0..s.0)
                        .map(|r| ((vals[r * dim + j] as f64 - l.0) / l.1) as f32)
                        .collect()
                })
                .collect();
            values += s.0 * dim;
            if kept.0 < 3 {
                for (c, l) in cols.iter().zip(layers) {
                    let x = Features::new(c.clone(), 1).unwrap();
                    let post = l.2.posteriors(&x).unwrap();
                    kept.1 += post.components.len();
                    kept.2 += c.len() * l.2.k();
                }
                kept.0 += 1;
            }
            let t = Instant::now();
            let mut old = Vec::new();
            for (c, l) in cols.iter().zip(layers) {
                let x = Features::new(c.clone(), 1).unwrap();
                old.extend(encode_sparse(&l.2, &x, &FisherParams::default()).unwrap());
            }
            t_old += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let pl = prepared[w].as_ref().unwrap();
            let mut new = vec![0.0f32; old.len()];
            let k2 = old.len() / layers.len();
            for ((c, p), o) in cols.iter().zip(pl).zip(new.chunks_mut(k2)) {
                p.encode_into(c, o).unwrap();
            }
            t_new += t.elapsed().as_secs_f64();
            differ += old
                .iter()
                .zip(&new)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
        }
    }
    let n = shapes.len().max(1) as f64;
    println!(
        "kept posteriors: {:.1}% of components",
        100.0 * kept.1 as f64 / kept.2.max(1) as f64
    );
    println!(
        "{values} layer values; general encode {:.4} s/shape, Fisher1d {:.4} s/shape ({:.2}x); \
         {differ} entries differ in bits",
        t_old / n,
        t_new / n,
        t_old / t_new.max(1e-12)
    );
}
