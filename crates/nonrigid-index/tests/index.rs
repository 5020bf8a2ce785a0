//! Index round trips on a small collection of primitives (3 classes x 3, 400-650 vertices) with
//! a stateless family (D2), a spectral one (ShapeDNA) and a fitted, transductive one (SV-LSF
//! with small parameters): build, reopen, self-retrieval, add, refit, shards and merge, refusals.

use nonrigid_index::{
    build, merge, AnnChoice, BuildOptions, Index, IndexError, Source, WriteOptions,
};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::{cylinder, icosphere, torus};
use nonrigid_mesh::TriMesh;
use nonrigid_methods::baselines::{ShapeDna, D2};
use nonrigid_methods::family::NoProgress;
use nonrigid_methods::sph::{Sph, SphParams};
use nonrigid_methods::sv_lsf::{SvLsf, SvLsfParams};
use nonrigid_methods::{Family, ShapeSet};
use std::path::{Path, PathBuf};

/// The tests run one at a time, so that a strict check does not depend on what else runs.
/// (Under heavy load, faer's dense eigensolver called from two threads once returned wrong
/// pairs, which showed here as a member re-described at a non-zero dissimilarity and as
/// merged shards that differed from the unsharded build; the solvers now check their results'
/// residuals and solve again, see `nonrigid_spectral::eigen`.)
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn families() -> Vec<Box<dyn Family>> {
    vec![
        Box::new(ShapeDna::default()),
        Box::new(D2::default()),
        Box::new(SvLsf {
            params: SvLsfParams::small(),
        }),
    ]
}

fn plan() -> Vec<(Box<dyn Family>, Vec<&'static str>)> {
    families()
        .into_iter()
        .map(|f| {
            let runs = f.runs().to_vec();
            (f, runs)
        })
        .collect()
}

fn mesh(c: usize, k: usize) -> TriMesh {
    let mut m = match c {
        0 => icosphere(3),
        1 => torus(1.0, 0.3, 30, 15),
        _ => cylinder(0.4, 2.0, 24, 16),
    };
    let sx = 1.0 + 0.05 * k as f64;
    for p in &mut m.positions {
        *p = [sx * p[1] + 0.3 * k as f64, p[2], p[0]];
    }
    m
}

/// Writes the collection's meshes to `dir`; returns the sources and the shapes.
fn collection(dir: &Path, per_class: usize) -> (Vec<Source>, ShapeSet) {
    let mut sources = Vec::new();
    let mut meshes = Vec::new();
    for c in 0..3 {
        for k in 0..per_class {
            let m = mesh(c, k);
            let path = dir.join(format!("T{}.off", c * per_class + k));
            nonrigid_mesh::io::write_mesh(&path, &m).unwrap();
            // The shape is the mesh as read back (what a database build sees).
            meshes.push(nonrigid_mesh::io::read_mesh(&path).unwrap());
            sources.push(Source {
                name: format!("T{}", c * per_class + k),
                path,
                class: Some(["sphere", "torus", "cylinder"][c].to_string()),
            });
        }
    }
    (sources, ShapeSet::new(meshes))
}

fn build_into(
    out: &Path,
    sources: &[Source],
    shapes: &ShapeSet,
    cache: &DiskCache,
    shard: Option<(usize, usize)>,
) {
    let opts = BuildOptions {
        write: WriteOptions {
            seed: 3,
            operator: Default::default(),
            source: Some("test".into()),
            track_report: None,
            keep_meshes: true,
            ann: AnnChoice::Never,
            ..Default::default()
        },
        cache,
        progress: &NoProgress,
        reference: None,
        shard,
    };
    build(out, sources, shapes, &plan(), &opts).unwrap();
}

/// Every file under `dir`, relative path and bytes, sorted.
fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

/// Asserts two index folders hold the same files with the same bytes; on a difference names
/// the file and the first differing byte (an assert_eq on the raw bytes prints megabytes).
fn assert_same_tree(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    let names = |f: &[(PathBuf, Vec<u8>)]| f.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>();
    assert_eq!(names(&fa), names(&fb), "{} vs {}", a.display(), b.display());
    for ((p, x), (_, y)) in fa.iter().zip(&fb) {
        if x != y {
            let at = x.iter().zip(y).position(|(u, v)| u != v);
            panic!(
                "{} differs between {} and {}: lengths {} and {}, first difference at byte {:?}",
                p.display(),
                a.display(),
                b.display(),
                x.len(),
                y.len(),
                at
            );
        }
    }
}

#[test]
fn build_reopen_search_add_refit() {
    let _one_at_a_time = serial();
    let db = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let (sources, shapes) = collection(db.path(), 3);
    let cache = DiskCache::new(work.path().join("cache"));
    let dir = work.path().join("index");
    build_into(&dir, &sources, &shapes, &cache, None);

    // The descriptors on disk are the track's: fit + describe_all of the same families.
    let ctx = nonrigid_methods::Context::plain(&cache, 3);
    let plan = plan();
    let fitted =
        nonrigid_index::fit_and_describe(&plan, &shapes, None, &ctx, Default::default()).unwrap();
    let index = Index::open_with(&dir, families()).unwrap();
    assert_eq!(index.len(), 9);
    assert_eq!(
        index.runs(),
        vec!["SV-LSF", "SV-LSF_kpca50", "ShapeDNA", "D2"]
    );
    assert_eq!(index.default_run(), Some("SV-LSF_kpca50"));
    for f in &fitted {
        for (j, run) in f.model.runs().iter().enumerate() {
            let rows = index.descriptors(run).unwrap();
            for (i, d) in f.described.iter().enumerate() {
                assert_eq!(rows.row(i), d.descriptors[j].as_slice(), "{run} row {i}");
            }
        }
    }
    let m = &index.manifest;
    assert_eq!(m.shapes[4].class.as_deref(), Some("torus"));
    assert!(m.shapes.iter().all(|s| s.watertight && s.mesh.is_some()));
    let sv = m.family("sv_lsf").unwrap();
    assert_eq!(sv.fitted_on, (0..9).collect::<Vec<_>>());
    assert!(m.family("d2").unwrap().fitted_on.is_empty());

    // Self-retrieval: every member, described again from its file, finds itself first.
    let meshes =
        nonrigid_index::read_meshes(&sources.iter().map(|s| s.path.clone()).collect::<Vec<_>>())
            .unwrap();
    for run in index.runs() {
        let hits = index.query(run, &meshes, 3, false).unwrap();
        for (i, h) in hits.iter().enumerate() {
            assert_eq!(h[0].shape, i, "{run}: shape {i} finds {:?}", h);
            assert!(
                h[0].dissimilarity.abs() < 1e-9,
                "{run}: {}",
                h[0].dissimilarity
            );
            assert!(h
                .windows(2)
                .all(|w| w[0].dissimilarity <= w[1].dissimilarity));
        }
    }

    // Add two shapes without refitting: the models stay, the new shapes are found.
    let mut index = index;
    let before = std::fs::read(dir.join(&index.manifest.families[2].model)).unwrap();
    let extra_dir = tempfile::tempdir().unwrap();
    let extra: Vec<Source> = [(1usize, 7usize), (2, 8)]
        .iter()
        .map(|&(c, k)| {
            let path = extra_dir.path().join(format!("new{c}.off"));
            nonrigid_mesh::io::write_mesh(&path, &mesh(c, k)).unwrap();
            Source {
                name: format!("new{c}"),
                path,
                class: None,
            }
        })
        .collect();
    let paths: Vec<PathBuf> = extra.iter().map(|s| s.path.clone()).collect();
    let new_meshes = nonrigid_index::read_meshes(&paths).unwrap();
    let ids = index.add(&extra, new_meshes.clone(), true).unwrap();
    assert_eq!(ids, vec![9, 10]);
    let reopened = Index::open_with(&dir, families()).unwrap();
    assert_eq!(reopened.len(), 11);
    assert_eq!(
        std::fs::read(dir.join(&reopened.manifest.families[2].model)).unwrap(),
        before
    );
    for run in reopened.runs() {
        let hits = reopened.query(run, &new_meshes, 1, false).unwrap();
        assert_eq!(hits[0][0].shape, 9, "{run}");
        assert_eq!(hits[1][0].shape, 10, "{run}");
    }
    // Only the files the manifest names are left.
    let named: usize = reopened.manifest.runs.len() + reopened.manifest.families.len() + 11;
    let on_disk = files(&dir).len() - 1; // less the manifest
    assert_eq!(on_disk, named);

    // Refit on all eleven shapes: the fitted model now lists them all.
    let mut index = reopened;
    index.refit(&cache, &NoProgress).unwrap();
    assert_eq!(
        index.manifest.family("sv_lsf").unwrap().fitted_on,
        (0..11).collect::<Vec<_>>()
    );
    let hits = index.query("SV-LSF_kpca50", &new_meshes, 1, false).unwrap();
    assert_eq!(hits[0][0].shape, 9);
}

#[test]
fn rebuilds_from_the_cache_and_merged_shards_equal_the_unsharded_build() {
    let _one_at_a_time = serial();
    let db = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let (sources, shapes) = collection(db.path(), 3);
    let cache = DiskCache::new(work.path().join("cache"));
    let whole = work.path().join("whole");
    build_into(&whole, &sources, &shapes, &cache, None);
    // A second build from the now-warm cache gives the same bytes.
    let again = work.path().join("again");
    build_into(&again, &sources, &shapes, &cache, None);
    assert_same_tree(&whole, &again);

    let shard_dirs: Vec<PathBuf> = (0..2)
        .map(|i| work.path().join(format!("shard{i}")))
        .collect();
    // Shards fitted with a cold cache of their own: nothing is shared but the database.
    for (i, d) in shard_dirs.iter().enumerate() {
        let own = DiskCache::new(work.path().join(format!("cache{i}")));
        build_into(d, &sources, &shapes, &own, Some((i, 2)));
    }
    let shard0 = Index::open_with(&shard_dirs[0], families()).unwrap();
    assert_eq!(shard0.len(), 5);
    assert!(shard0.manifest.shard.is_some());
    let merged = work.path().join("merged");
    // Order of the arguments does not matter.
    merge(
        &[shard_dirs[1].clone(), shard_dirs[0].clone()],
        &merged,
        AnnChoice::Never,
    )
    .unwrap();
    assert_same_tree(&whole, &merged);

    // A shard missing, or given twice, is refused.
    let e = merge(
        &[shard_dirs[0].clone()],
        &work.path().join("m2"),
        AnnChoice::Never,
    )
    .unwrap_err();
    assert!(e.to_string().contains("shards given"), "{e}");
    let e = merge(
        &[shard_dirs[0].clone(), shard_dirs[0].clone()],
        &work.path().join("m3"),
        AnnChoice::Never,
    )
    .unwrap_err();
    assert!(e.to_string().contains("each shard given once"), "{e}");
}

#[test]
fn refusals_name_the_problem() {
    let _one_at_a_time = serial();
    let db = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let (sources, shapes) = collection(db.path(), 2);
    let cache = DiskCache::new(work.path().join("cache"));
    let dir = work.path().join("index");
    build_into(&dir, &sources, &shapes, &cache, None);
    let index = Index::open_with(&dir, families()).unwrap();

    // An unknown run.
    let e = index
        .query("NoSuchRun", &[mesh(0, 0)], 1, false)
        .unwrap_err();
    assert!(matches!(e, IndexError::UnknownRun(..)), "{e}");
    // A broken mesh file names the file; nothing is written.
    let bad = work.path().join("bad.off");
    std::fs::write(&bad, "OFF\n3 1 0\n0 0 0\n1 0 0\n").unwrap();
    let before = files(&dir);
    let e = nonrigid_index::read_meshes(std::slice::from_ref(&bad)).unwrap_err();
    assert!(e.to_string().contains("bad.off"), "{e}");
    assert!(e.is_bad_input());
    let empty = work.path().join("empty.off");
    std::fs::write(&empty, "").unwrap();
    assert!(nonrigid_index::read_meshes(&[empty]).is_err());
    assert_eq!(files(&dir), before);

    // Another format version is refused, saying so.
    let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let future = manifest.replace("\"format_version\": 1", "\"format_version\": 99");
    assert_ne!(future, manifest);
    std::fs::write(dir.join("manifest.json"), future).unwrap();
    let e = Index::open_with(&dir, families()).err().unwrap();
    assert!(e.to_string().contains("format version 99"), "{e}");
    std::fs::write(dir.join("manifest.json"), &manifest).unwrap();

    // A family fitted with other parameters is refused.
    let other: Vec<Box<dyn Family>> = vec![
        Box::new(ShapeDna::default()),
        Box::new(D2::default()),
        Box::new(SvLsf::default()),
    ];
    let e = Index::open_with(&dir, other).err().unwrap();
    assert!(e.to_string().contains("other parameters"), "{e}");
    // A folder that is not an index.
    let e = Index::open_with(work.path(), families()).err().unwrap();
    assert!(e.to_string().contains("not an index"), "{e}");
}

/// The registry's families, SV-LSF with small parameters (its defaults fit a 1,000-component
/// GMM, minutes in a test build).
fn registry_families() -> Vec<Box<dyn Family>> {
    nonrigid_methods::registry::families()
        .into_iter()
        .map(|f| -> Box<dyn Family> {
            // SV-LSF and SPH with small codebooks and lattices: their full settings fit
            // dictionaries of 1,024 atoms on 100,000 curves, minutes for six meshes.
            match f.id() {
                "sv_lsf" => Box::new(SvLsf {
                    params: SvLsfParams::small(),
                }),
                "sph" => Box::new(Sph {
                    params: SphParams::small(),
                }),
                _ => f,
            }
        })
        .collect()
}

#[test]
fn every_implemented_run_finds_a_member_first_at_distance_zero() {
    let _one_at_a_time = serial();
    let db = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let (sources, shapes) = collection(db.path(), 2);
    // Multi-Feature learns its weights on a labelled reference: a second, differently stretched
    // collection (never the indexed one).
    let ref_dir = tempfile::tempdir().unwrap();
    let (_, mut reference) = collection(ref_dir.path(), 3);
    for m in &mut reference.meshes {
        for p in &mut m.positions {
            p[2] *= 1.1;
        }
    }
    let reference = ShapeSet::new(reference.meshes);
    let labels: Vec<usize> = (0..9).map(|i| i / 3).collect();
    let plan: Vec<(Box<dyn Family>, Vec<&'static str>)> = registry_families()
        .into_iter()
        .map(|f| {
            let runs = f.runs().to_vec();
            (f, runs)
        })
        .collect();
    let cache = DiskCache::new(work.path().join("cache"));
    let dir = work.path().join("index");
    let opts = BuildOptions {
        write: WriteOptions {
            seed: 0,
            keep_meshes: false,
            ann: AnnChoice::Always,
            ..WriteOptions::default()
        },
        cache: &cache,
        progress: &NoProgress,
        reference: Some((&reference, &labels)),
        shard: None,
    };
    let m = build(&dir, &sources, &shapes, &plan, &opts).unwrap();
    let implemented = nonrigid_methods::registry::all_runs()
        .into_iter()
        .filter(|r| nonrigid_methods::registry::is_implemented(r.name))
        .count();
    assert_eq!(m.runs.len(), implemented);
    let index = Index::open_with(&dir, registry_families()).unwrap();
    let meshes =
        nonrigid_index::read_meshes(&sources.iter().map(|s| s.path.clone()).collect::<Vec<_>>())
            .unwrap();
    for run in index.runs() {
        for ann in [false, true] {
            let hits = index.query(run, &meshes, 2, ann).unwrap();
            for (i, h) in hits.iter().enumerate() {
                assert_eq!(h[0].shape, i, "{run} (ann {ann}): shape {i} finds {h:?}");
                assert!(
                    h[0].dissimilarity.abs() < 1e-9,
                    "{run}: {}",
                    h[0].dissimilarity
                );
            }
        }
    }
}

#[test]
fn the_approximate_structure_is_the_kind_asked_for_and_add_keeps_it() {
    let _guard = serial();
    use nonrigid_index::search::AnnKind;
    let work = tempfile::tempdir().unwrap();
    let (sources, shapes) = collection(work.path(), 3);
    let cache = DiskCache::new(work.path().join("cache"));
    let d2_only = || -> Vec<(Box<dyn Family>, Vec<&'static str>)> {
        let f: Box<dyn Family> = Box::new(D2::default());
        let runs = f.runs().to_vec();
        vec![(f, runs)]
    };
    for (kind, ext) in [(AnnKind::Scan, ".q4"), (AnnKind::Hnsw, ".hnsw")] {
        let dir = work.path().join(format!("index-{ext}"));
        let opts = BuildOptions {
            write: WriteOptions {
                ann: AnnChoice::Always,
                ann_kind: kind,
                ..WriteOptions::default()
            },
            cache: &cache,
            progress: &NoProgress,
            reference: None,
            shard: None,
        };
        let m = build(&dir, &sources, &shapes, &d2_only(), &opts).unwrap();
        let ann = m.runs[0].ann.clone().expect("D2 is compared by a metric");
        assert!(ann.ends_with(ext), "{kind:?}: {ann}");
        let mut index = Index::open_with(&dir, vec![Box::new(D2::default())]).unwrap();
        assert_eq!(index.ann("D2").unwrap().unwrap().kind(), kind);
        // Added shapes get a structure of the same kind, and are found through it.
        let path = work.path().join(format!("extra{ext}.off"));
        nonrigid_mesh::io::write_mesh(&path, &mesh(1, 5)).unwrap();
        let extra = vec![Source {
            name: "extra".into(),
            path: path.clone(),
            class: None,
        }];
        let meshes = nonrigid_index::read_meshes(&[path]).unwrap();
        let ids = index.add(&extra, meshes.clone(), false).unwrap();
        let ann = index.manifest.runs[0].ann.clone().unwrap();
        assert!(ann.ends_with(ext), "after add, {kind:?}: {ann}");
        assert_eq!(index.ann("D2").unwrap().unwrap().kind(), kind);
        let hits = index.query("D2", &meshes, 1, true).unwrap();
        assert_eq!(hits[0][0].shape, ids[0]);
        assert!(hits[0][0].dissimilarity.abs() < 1e-9);
    }
}
