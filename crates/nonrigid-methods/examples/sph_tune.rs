//! SPH sparse-coding accuracy experiments on a SHREC-layout database (`T<i>.off` + `test.cla`)
//! whose fields a track run left in `CACHE` (`sph-field`, computed here when absent): for each
//! variant the dictionary is fitted as the family fits it, every shape's sampled `rho`-curves
//! are coded, and the codes are pooled several ways, each evaluated (NN, FT, ST, E, DCG) under
//! L1 and L2:
//!
//! ```text
//! cargo run --release -p nonrigid-methods --example sph_tune -- DB CACHE VARIANT...
//! ```
//!
//! Each `VARIANT` is comma-separated `key=value` overrides of [`SphParams`]: `atoms` (one
//! dictionary size), `lambda1`, `lambda2`, `positive` (`true`/`false`), `iterations` (of the
//! dictionary learning). Poolings: `mean` (the family's: mean code, signed square root),
//! `abs` (mean absolute code), `split` (means of the positive and the negative parts, twice the
//! length), each then under the signed square root, `mean-l2` (the family's, then L2
//! normalised), and the code means over half the sample, every other row as drawn
//! (`half-sample`) or every other along the SPEM plane (`stratified-half`). `vlad=K` compares
//! VLAD normalisations on the family's codebook; `vladfit=K` codebooks fitted here (restarts,
//! maps scaled by their spreads).

use nonrigid_eval::{evaluate, Classification, DistMatrix};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::io::read_mesh;
use nonrigid_methods::family::{Context, Family, ShapeSet};
use nonrigid_methods::sph::{scale_maps, Sph, SphModel, SphParams, RUN_SC_1024, RUN_SC_256};
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

/// One shape's code means: all, positive parts, negative parts, the independent half, the
/// stratified half.
type PooledCodes = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>);

fn signed_sqrt(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = x.signum() * x.abs().sqrt());
}

fn l1(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() as f64).sum()
}

fn l2(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn report(label: &str, descs: &[Vec<f32>], class_of: &[usize], names: &[String]) {
    let n = descs.len();
    for (dname, d) in [
        ("L1", l1 as fn(&[f32], &[f32]) -> f64),
        ("L2", l2 as fn(&[f32], &[f32]) -> f64),
    ] {
        let rows: Vec<Vec<f64>> = (0..n)
            .into_par_iter()
            .map(|i| (0..n).map(|j| d(&descs[i], &descs[j])).collect())
            .collect();
        let dm = DistMatrix::new(n, rows.concat()).expect("matrix");
        let a = evaluate(&dm, class_of, names).micro.expect("measures");
        println!(
            "{label:<48} {dname} NN {:.4} FT {:.4} ST {:.4} E {:.4} DCG {:.4}",
            a.nn, a.ft, a.st, a.e, a.dcg
        );
    }
}

fn l2_normalised(v: &mut [f32]) {
    let n = v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
    if n > 0.0 {
        v.iter_mut().for_each(|x| *x = (*x as f64 / n) as f32);
    }
}

/// VLAD of the family's fitted `k`-centre codebook under several normalisations: `l2-sqrt`
/// (the family's: L2, then signed square root), `sqrt-l2` (Jegou's order), `intra` (each
/// centre's block L2-normalised, then the whole; Arandjelovic and Zisserman 2013), `intra-sqrt`
/// (signed square root, intra, L2) and `count` (residual sums divided by the cell count, then
/// signed square root).
fn vlad_variants(k: usize, shapes: &ShapeSet, ctx: &Context, class_of: &[usize], names: &[String]) {
    let p = SphParams::default();
    let sph = Sph { params: p.clone() };
    let run = if k == p.vlad_k[0] {
        nonrigid_methods::sph::RUN_VLAD_32
    } else {
        nonrigid_methods::sph::RUN_VLAD_64
    };
    let model = sph.fit(shapes, &[run], ctx).expect("fit");
    let state: &SphModel = model.state().expect("SPH model");
    let centres = &state.codebooks[0].1;
    let t = Instant::now();
    let raw: Vec<(Vec<f32>, usize)> = (0..shapes.len())
        .map(|i| {
            let f = sph
                .field(&shapes.meshes[i], &shapes.hashes[i], ctx)
                .expect("field");
            let maps = nonrigid_methods::sph::aligned_maps(
                &f,
                &state.reference_axes,
                &state.spem_scales,
                p.rho_count,
            );
            let x = nonrigid_encode::Features::new(maps, p.spem_maps).expect("maps");
            let v = nonrigid_encode::vlad::encode(
                centres,
                &x,
                &nonrigid_encode::vlad::VladParams::raw(),
            )
            .expect("vlad");
            (v, f.cells)
        })
        .collect();
    println!("# vlad={k}: {:.1} s", t.elapsed().as_secs_f64());
    let d = p.spem_maps;
    let variant = |f: &dyn Fn(&mut Vec<f32>, usize)| -> Vec<Vec<f32>> {
        raw.iter()
            .map(|(v, cells)| {
                let mut v = v.clone();
                f(&mut v, *cells);
                v
            })
            .collect()
    };
    let intra = |v: &mut Vec<f32>| {
        for b in v.chunks_exact_mut(d) {
            l2_normalised(b);
        }
    };
    report(
        &format!("vlad={k} l2-sqrt"),
        &variant(&|v, _| {
            l2_normalised(v);
            signed_sqrt(v)
        }),
        class_of,
        names,
    );
    report(
        &format!("vlad={k} sqrt-l2"),
        &variant(&|v, _| {
            signed_sqrt(v);
            l2_normalised(v)
        }),
        class_of,
        names,
    );
    report(
        &format!("vlad={k} intra"),
        &variant(&|v, _| {
            intra(v);
            l2_normalised(v)
        }),
        class_of,
        names,
    );
    report(
        &format!("vlad={k} intra-sqrt"),
        &variant(&|v, _| {
            signed_sqrt(v);
            intra(v);
            l2_normalised(v)
        }),
        class_of,
        names,
    );
    report(
        &format!("vlad={k} count"),
        &variant(&|v, c| {
            v.iter_mut().for_each(|x| *x /= c as f32);
            signed_sqrt(v)
        }),
        class_of,
        names,
    );
}

/// Every other curve along a boustrophedon over the first two SPEM coordinates (`axes`, rows of
/// `m`): a half sample stratified in feature space.
fn stratified_even(curves: &[f32], axes: &[f64], m: usize) -> Vec<bool> {
    let n = curves.len() / m;
    let coord = |r: usize, a: usize| -> f64 {
        curves[r * m..(r + 1) * m]
            .iter()
            .zip(&axes[a * m..(a + 1) * m])
            .map(|(&y, &f)| y as f64 * f)
            .sum()
    };
    let first: Vec<f64> = (0..n).map(|r| coord(r, 0)).collect();
    let second: Vec<f64> = (0..n).map(|r| coord(r, 1)).collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| first[a].total_cmp(&first[b]).then(a.cmp(&b)));
    let band = (n as f64).sqrt().ceil().max(1.0) as usize;
    for (i, chunk) in order.chunks_mut(band).enumerate() {
        chunk.sort_by(|&a, &b| second[a].total_cmp(&second[b]).then(a.cmp(&b)));
        if i % 2 == 1 {
            chunk.reverse();
        }
    }
    let mut keep = vec![false; n];
    for (pos, &r) in order.iter().enumerate() {
        keep[r] = pos % 2 == 0;
    }
    keep
}

/// VLAD (the family's normalisation) with codebooks fitted here on 200,000 sign-aligned SPEM
/// vectors: `restarts` (4 k-means++ restarts, 300 iterations instead of 1 and 100) and
/// `whitened` (every map divided by its standard deviation over the sample, before k-means
/// and VLAD), against the family's codebook (with its own map scales).
fn vlad_fits(k: usize, shapes: &ShapeSet, ctx: &Context, class_of: &[usize], names: &[String]) {
    use nonrigid_encode::kmeans::{KMeans, KMeansParams};
    use nonrigid_encode::vlad::{encode, VladParams};
    use nonrigid_encode::Features;
    use rand::{Rng, SeedableRng};
    let p = SphParams::default();
    let sph = Sph { params: p.clone() };
    let run = if k == p.vlad_k[0] {
        nonrigid_methods::sph::RUN_VLAD_32
    } else {
        nonrigid_methods::sph::RUN_VLAD_64
    };
    let model = sph.fit(shapes, &[run], ctx).expect("fit");
    let state: &SphModel = model.state().expect("SPH model");
    let d = p.spem_maps;
    let aligned = |i: usize| -> Vec<f32> {
        let f = sph
            .field(&shapes.meshes[i], &shapes.hashes[i], ctx)
            .expect("field");
        nonrigid_methods::sph::aligned_maps(&f, &state.reference_axes, &[], p.rho_count)
    };
    let per = 200_000usize.div_ceil(shapes.len());
    let mut sample = Vec::new();
    for i in 0..shapes.len() {
        let maps = aligned(i);
        let rows = maps.len() / d;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(i as u64);
        for _ in 0..per {
            let r = rng.random_range(0..rows);
            sample.extend_from_slice(&maps[r * d..(r + 1) * d]);
        }
    }
    let std = nonrigid_methods::sph::column_scales(&sample, d);
    println!("# vladfit={k}: map standard deviations {std:.3?}");
    let fit = |x: Vec<f32>, restarts: usize, iterations: usize| -> Features {
        KMeans::fit(
            &Features::new(x, d).unwrap(),
            &KMeansParams {
                k,
                iterations,
                restarts,
                seed: 7,
                tolerance: 1e-4,
            },
        )
        .unwrap()
        .centroids
    };
    let mut ws = sample.clone();
    scale_maps(&mut ws, &std);
    // Each codebook with the map scales its maps are divided by (none: sign-aligned only).
    let books: [(&str, Features, &[f64]); 4] = [
        ("family", state.codebooks[0].1.clone(), &state.spem_scales),
        ("restarts", fit(sample.clone(), 4, 300), &[]),
        ("whitened", fit(ws.clone(), 1, 100), &std),
        ("whitened-restarts", fit(ws, 4, 300), &std),
    ];
    let vp = VladParams {
        power: Some(0.5),
        l2: true,
        l2_first: true,
    };
    let mut descs: Vec<Vec<Vec<f32>>> = vec![Vec::new(); books.len()];
    for i in 0..shapes.len() {
        let maps = aligned(i);
        for (b, (_, c, scales)) in books.iter().enumerate() {
            let mut x = maps.clone();
            scale_maps(&mut x, scales);
            descs[b].push(encode(c, &Features::new(x, d).unwrap(), &vp).unwrap());
        }
    }
    for (b, (name, _, _)) in books.iter().enumerate() {
        report(&format!("vladfit={k} {name}"), &descs[b], class_of, names);
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (db, cache_dir) = (&args[0], &args[1]);
    let cla = Classification::read(&PathBuf::from(format!("{db}/test.cla"))).expect("cla");
    let names: Vec<String> = cla.classes.iter().map(|c| c.name.clone()).collect();
    let mut ids = Vec::new();
    let mut class_of = Vec::new();
    for (c, class) in cla.classes.iter().enumerate() {
        for m in &class.models {
            ids.push(m.parse::<usize>().expect("model id"));
            class_of.push(c);
        }
    }
    let t = Instant::now();
    let meshes: Vec<_> = ids
        .par_iter()
        .map(|i| read_mesh(&PathBuf::from(format!("{db}/T{i}.off"))).expect("mesh"))
        .collect();
    let shapes = ShapeSet::new(meshes);
    eprintln!(
        "{} meshes read in {:.1} s",
        shapes.len(),
        t.elapsed().as_secs_f64()
    );
    let cache = DiskCache::new(cache_dir);
    let ctx = Context::plain(&cache, 0);
    for variant in &args[2..] {
        if let Some(k) = variant.strip_prefix("vladfit=") {
            vlad_fits(
                k.parse().expect("vladfit=K"),
                &shapes,
                &ctx,
                &class_of,
                &names,
            );
            continue;
        }
        if let Some(k) = variant.strip_prefix("vlad=") {
            vlad_variants(k.parse().expect("vlad=K"), &shapes, &ctx, &class_of, &names);
            continue;
        }
        let mut p = SphParams::default();
        let mut atoms = 256usize;
        for kv in variant.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = kv.split_once('=').expect("key=value");
            match k {
                "atoms" => atoms = v.parse().expect("atoms"),
                "lambda1" => p.lambda1 = v.parse().expect("lambda1"),
                "lambda2" => p.lambda2 = v.parse().expect("lambda2"),
                "positive" => p.positive_codes = v.parse().expect("positive"),
                "iterations" => p.dict_iterations = v.parse().expect("iterations"),
                other => panic!("unknown key {other}"),
            }
        }
        let run = if atoms == p.atoms[1] {
            RUN_SC_1024
        } else {
            p.atoms[0] = atoms;
            RUN_SC_256
        };
        let sph = Sph { params: p.clone() };
        let t = Instant::now();
        let model = sph.fit(&shapes, &[run], &ctx).expect("fit");
        let state: &SphModel = model.state().expect("SPH model");
        let dict = &state.dictionaries[0].1;
        let fit_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let codes: Vec<PooledCodes> = (0..shapes.len())
            .map(|i| {
                let f = sph
                    .field(&shapes.meshes[i], &shapes.hashes[i], &ctx)
                    .expect("field");
                let m = p.rho_count;
                let strat = stratified_even(&f.curves, &f.axes, m);
                let x = nonrigid_encode::Features::new(f.curves, m).expect("curves");
                let c = dict.encode(&x, &p.coding()).expect("codes");
                let k = c.dim;
                let (mut mean, mut pos, mut neg) =
                    (vec![0.0f64; k], vec![0.0f64; k], vec![0.0f64; k]);
                let mut half = vec![0.0f64; k];
                let mut shalf = vec![0.0f64; k];
                for (r, row) in c.iter_rows().enumerate() {
                    for (j, &v) in row.iter().enumerate() {
                        mean[j] += v as f64;
                        if strat[r] {
                            shalf[j] += 2.0 * v as f64;
                        }
                        if r % 2 == 0 {
                            half[j] += 2.0 * v as f64;
                        }
                        if v > 0.0 {
                            pos[j] += v as f64;
                        } else {
                            neg[j] -= v as f64;
                        }
                    }
                }
                let r = c.rows().max(1) as f64;
                let f32s = |v: Vec<f64>| v.into_iter().map(|x| (x / r) as f32).collect::<Vec<_>>();
                (f32s(mean), f32s(pos), f32s(neg), f32s(half), f32s(shalf))
            })
            .collect();
        let code_s = t.elapsed().as_secs_f64();
        let active: f64 = codes
            .iter()
            .map(|(_, p, n, _, _)| p.iter().chain(n).filter(|v| **v > 0.0).count() as f64)
            .sum::<f64>()
            / codes.len() as f64;
        println!(
            "# {variant} ({run}): fit {fit_s:.1} s, codes {code_s:.1} s, {active:.0} atoms used per shape"
        );
        let mut mean: Vec<Vec<f32>> = codes.iter().map(|c| c.0.clone()).collect();
        mean.iter_mut().for_each(|v| signed_sqrt(v));
        report(&format!("{variant} mean"), &mean, &class_of, &names);
        let mean_l2: Vec<Vec<f32>> = mean
            .iter()
            .map(|v| {
                let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-30);
                v.iter().map(|x| x / n).collect()
            })
            .collect();
        report(&format!("{variant} mean-l2"), &mean_l2, &class_of, &names);
        let mut half: Vec<Vec<f32>> = codes.iter().map(|c| c.3.clone()).collect();
        half.iter_mut().for_each(|v| signed_sqrt(v));
        report(&format!("{variant} half-sample"), &half, &class_of, &names);
        let mut shalf: Vec<Vec<f32>> = codes.iter().map(|c| c.4.clone()).collect();
        shalf.iter_mut().for_each(|v| signed_sqrt(v));
        report(
            &format!("{variant} stratified-half"),
            &shalf,
            &class_of,
            &names,
        );
        if !p.positive_codes {
            let abs: Vec<Vec<f32>> = codes
                .iter()
                .map(|(_, p, n, _, _)| {
                    let mut v: Vec<f32> = p.iter().zip(n).map(|(a, b)| a + b).collect();
                    signed_sqrt(&mut v);
                    v
                })
                .collect();
            report(&format!("{variant} abs"), &abs, &class_of, &names);
            let split: Vec<Vec<f32>> = codes
                .iter()
                .map(|(_, p, n, _, _)| {
                    let mut v: Vec<f32> = p.iter().chain(n).copied().collect();
                    signed_sqrt(&mut v);
                    v
                })
                .collect();
            report(&format!("{variant} split"), &split, &class_of, &names);
        }
    }
}
