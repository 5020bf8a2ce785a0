//! CompactBoFHKS, FVF and Lai et al.: feature points on bumps, invariance of the HKS-based
//! descriptors under rigid motion and renumbering, FVF's dictionary rows, the runs' matrices on a
//! tiny synthetic benchmark, and the Multi-Feature weights.

use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::icosphere;
use nonrigid_mesh::TriMesh;
use nonrigid_methods::compact_bof_hks::{
    compact_descriptor, compact_indices, feature_points, CompactBofHks, CompactParams,
};
use nonrigid_methods::fvf::{dictionary_rows, Fvf, FvfParams};
use nonrigid_methods::lai::{entropy_weights, lai_descriptor, retrieval_entropy, Lai};
use nonrigid_methods::{Context, Family, ShapeSet};
use nonrigid_spectral::eigen::{smallest_eigenpairs, EigenOptions};
use nonrigid_spectral::laplacian::cotangent;
use nonrigid_spectral::signatures::{hks, wks, HksParams, WksParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BUMPS: [[f64; 3]; 4] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [-0.577_350_269, -0.577_350_269, -0.577_350_269],
];

fn unit(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n]
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (a, b) = (unit(a), unit(b));
    (a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        .clamp(-1.0, 1.0)
        .acos()
}

/// An icosphere with four Gaussian bumps and a little seeded radial noise (breaks symmetry).
fn bumpy(sub: u32, noise: f64, seed: u64) -> TriMesh {
    let mut m = icosphere(sub);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for p in &mut m.positions {
        let mut r = 1.0 + noise * rng.random::<f64>();
        for b in BUMPS {
            let a = angle(*p, b);
            r += 0.6 * (-(a * a) / (2.0 * 0.2 * 0.2)).exp();
        }
        *p = p.map(|x| x * r);
    }
    m
}

fn pairs_of(mesh: &TriMesh, k: usize) -> nonrigid_spectral::EigenPairs {
    smallest_eigenpairs(&cotangent(mesh).unwrap(), &EigenOptions::with_k(k)).unwrap()
}

#[test]
fn feature_points_land_on_the_bumps() {
    let mesh = bumpy(3, 0.002, 1);
    let pairs = pairs_of(&mesh, 100);
    let h = hks(&pairs, &HksParams::default()).unwrap();
    let fps = feature_points(&mesh, &h, 100, &CompactParams::default());
    assert!(!fps.is_empty());
    for b in BUMPS {
        let near = fps
            .iter()
            .any(|f| angle(mesh.positions[f.vertex as usize], b) < 0.25);
        assert!(near, "no feature point near bump {b:?}: {fps:?}");
    }
    // The four most persistent points are the four bump tips, one per bump, each a maximum at
    // more scales than any other point (the others are saddle-ring leftovers between bumps).
    assert!(fps.len() >= 4);
    let mut hit = [false; 4];
    for f in &fps[..4] {
        let (b, d) = BUMPS
            .iter()
            .map(|&b| angle(mesh.positions[f.vertex as usize], b))
            .enumerate()
            .fold((0, f64::MAX), |a, (i, d)| if d < a.1 { (i, d) } else { a });
        assert!(d < 0.25, "feature point {f:?} is {d} rad from every bump");
        hit[b] = true;
    }
    assert_eq!(hit, [true; 4]);
    let least_top = fps[..4].iter().map(|f| f.scales).min().unwrap();
    assert!(fps[4..].iter().all(|f| f.scales < least_top), "{fps:?}");
}

fn rigid_and_renumbered(mesh: &TriMesh, seed: u64) -> (TriMesh, Vec<usize>) {
    // perm[old] = new.
    let n = mesh.num_vertices();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        perm.swap(i, rng.random_range(0..=i));
    }
    let (a, b) = (0.7f64, -1.1f64);
    let rot = |p: [f64; 3]| {
        let (x, y, z) = (p[0], p[1], p[2]);
        let (x, y) = (a.cos() * x - a.sin() * y, a.sin() * x + a.cos() * y);
        let (y, z) = (b.cos() * y - b.sin() * z, b.sin() * y + b.cos() * z);
        [x + 3.0, y - 2.0, z + 0.5]
    };
    let mut pos = vec![[0.0; 3]; n];
    for (old, p) in mesh.positions.iter().enumerate() {
        pos[perm[old]] = rot(*p);
    }
    let tris = mesh
        .triangles
        .iter()
        .map(|t| t.map(|v| perm[v as usize] as u32))
        .collect();
    (TriMesh::new(pos, tris).unwrap(), perm)
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())))
}

#[test]
fn hks_descriptors_invariant_under_rigid_motion_and_renumbering() {
    let mesh = bumpy(2, 0.05, 2);
    let (moved, perm) = rigid_and_renumbered(&mesh, 3);
    let k = 60;
    let (p1, p2) = (pairs_of(&mesh, k), pairs_of(&moved, k));
    let m = 100;
    let (h1, h2) = (
        hks(&p1, &HksParams::default()).unwrap(),
        hks(&p2, &HksParams::default()).unwrap(),
    );
    for d in [4, 5, 10, 19] {
        let idx = compact_indices(d, m);
        for (v, &pv) in perm.iter().enumerate() {
            let a = compact_descriptor(&h1, m, v, &idx);
            let b = compact_descriptor(&h2, m, pv, &idx);
            assert!(close(&a, &b, 1e-9), "d = {d}, vertex {v}: {a:?} vs {b:?}");
        }
    }
    let f1 = feature_points(&mesh, &h1, m, &CompactParams::default());
    let mut f2: Vec<u32> = feature_points(&moved, &h2, m, &CompactParams::default())
        .iter()
        .map(|f| f.vertex)
        .collect();
    let mut f1m: Vec<u32> = f1.iter().map(|f| perm[f.vertex as usize] as u32).collect();
    f1m.sort_unstable();
    f2.sort_unstable();
    assert_eq!(f1m, f2);
    let (w1, w2) = (
        wks(&p1, &WksParams::default()).unwrap(),
        wks(&p2, &WksParams::default()).unwrap(),
    );
    let l1 = lai_descriptor(&mesh, &h1, &w1, p1.total_area());
    let l2 = lai_descriptor(&moved, &h2, &w2, p2.total_area());
    assert!(close(&l1.hks, &l2.hks, 1e-9));
    assert!(close(&l1.wks, &l2.wks, 1e-9));
    assert!(close(&[l1.sa], &[l2.sa], 1e-9));
}

#[test]
fn compact_indices_are_evenly_spaced_and_include_both_ends() {
    assert_eq!(compact_indices(4, 100), vec![0, 33, 66, 99]);
    assert_eq!(
        compact_indices(10, 100),
        (0..10).map(|i| 11 * i).collect::<Vec<_>>()
    );
    let i19 = compact_indices(19, 100);
    assert_eq!((i19[0], i19[18], i19.len()), (0, 99, 19));
    assert!(i19.windows(2).all(|w| w[1] > w[0]));
}

fn perturbed_spheres(count: usize, seed: u64) -> Vec<TriMesh> {
    (0..count)
        .map(|i| {
            let mut m = icosphere(1);
            let mut rng = ChaCha8Rng::seed_from_u64(seed + i as u64);
            let s = 1.0 + 0.5 * rng.random::<f64>();
            for p in &mut m.positions {
                let r = 1.0 + 0.2 * rng.random::<f64>();
                *p = [p[0] * r * s, p[1] * r, p[2] * r];
            }
            m
        })
        .collect()
}

#[test]
fn fvf_dictionary_uses_only_the_first_29_models() {
    assert_eq!(
        dictionary_rows(31, &FvfParams::default()),
        (0..29).collect::<Vec<_>>()
    );
    assert_eq!(
        dictionary_rows(5, &FvfParams::default()),
        (0..5).collect::<Vec<_>>()
    );
    let fam = Fvf {
        params: FvfParams {
            k: 40,
            max_training_points: 1500,
            gmm_max_iter: 10,
            ..FvfParams::default()
        },
    };
    let base = perturbed_spheres(31, 10);
    let mut other = base.clone();
    other[29] = perturbed_spheres(1, 99)[0].clone();
    other[30] = perturbed_spheres(1, 98)[0].clone();
    let mut first_changed = base.clone();
    first_changed[0] = perturbed_spheres(1, 97)[0].clone();
    let dir = tempfile::tempdir().unwrap();
    let cache = DiskCache::new(dir.path());
    let ctx = Context::plain(&cache, 5);
    let run = |meshes: Vec<TriMesh>| {
        fam.compute(&ShapeSet::new(meshes), &["FVF-SIHKS"], &ctx)
            .unwrap()
            .remove(0)
            .descriptors
    };
    let (a, b, c) = (run(base), run(other), run(first_changed));
    assert_eq!(a[0].len(), 2 * 38 * 6);
    // Models 29 and 30 do not enter the dictionary: the other rows' vectors are unchanged.
    assert_eq!(a[..29], b[..29]);
    assert_ne!(a[29], b[29]);
    // Model 0 does: changing it changes every other row's encoding.
    assert_ne!(a[1], c[1]);
}

/// Three classes (bumpy sphere, torus, cylinder) of `per` randomly stretched and jittered
/// members, a few hundred vertices each, and the class of each.
fn tiny_benchmark(per: usize, seed: u64) -> (ShapeSet, Vec<usize>) {
    let mut meshes = Vec::new();
    let mut labels = Vec::new();
    for c in 0..3 {
        for i in 0..per {
            let mut m = match c {
                0 => bumpy(3, 0.0, 0),
                1 => nonrigid_mesh::primitives::torus(1.0, 0.35, 32, 12),
                _ => nonrigid_mesh::primitives::cylinder(0.5, 2.0, 24, 14),
            };
            let mut rng = ChaCha8Rng::seed_from_u64(seed * 100 + (c * per + i) as u64);
            let s = [
                1.0 + 0.3 * rng.random::<f64>(),
                1.0,
                1.0 + 0.3 * rng.random::<f64>(),
            ];
            for p in &mut m.positions {
                let j = 1.0 + 0.02 * rng.random::<f64>();
                *p = [p[0] * s[0] * j, p[1] * s[1] * j, p[2] * s[2] * j];
            }
            meshes.push(m);
            labels.push(c);
        }
    }
    (ShapeSet::new(meshes), labels)
}

fn check_metric_matrix(name: &str, m: &[f64], n: usize) {
    for i in 0..n {
        assert_eq!(m[i * n + i], 0.0, "{name}: diagonal {i}");
        for j in 0..n {
            let v = m[i * n + j];
            assert!(v.is_finite() && v >= 0.0, "{name}: ({i}, {j}) = {v}");
            assert_eq!(v, m[j * n + i], "{name}: asymmetric at ({i}, {j})");
        }
    }
    assert!(m.iter().any(|&v| v > 0.0), "{name}: all zero");
}

#[test]
fn all_eleven_runs_give_metric_matrices_on_a_tiny_benchmark() {
    let (shapes, _) = tiny_benchmark(3, 21);
    let (reference, ref_labels) = tiny_benchmark(3, 22);
    let n = shapes.len();
    let dir = tempfile::tempdir().unwrap();
    let cache = DiskCache::new(dir.path());
    let mut ctx = Context::plain(&cache, 1);
    ctx.reference = Some((&reference, &ref_labels));
    let k = 60;
    let fams: Vec<Box<dyn Family>> = vec![
        Box::new(CompactBofHks {
            params: CompactParams {
                k,
                ..CompactParams::default()
            },
        }),
        Box::new(Fvf {
            params: FvfParams {
                k,
                max_training_points: 1000,
                gmm_max_iter: 5,
                ..FvfParams::default()
            },
        }),
        Box::new(Lai {
            k,
            top: 3,
            reference_size: (3, 3, 3000),
        }),
    ];
    let mut names = Vec::new();
    for f in &fams {
        let runs = f.compute(&shapes, f.runs(), &ctx).unwrap();
        assert_eq!(runs.len(), f.runs().len());
        for r in runs {
            assert_eq!(r.descriptors.len(), n);
            check_metric_matrix(&r.name, &r.matrix(), n);
            if r.name == "Multi-Feature" {
                assert!(
                    r.notes.iter().any(|s| s.contains("weights")),
                    "{:?}",
                    r.notes
                );
            }
            names.push(r.name);
        }
    }
    assert_eq!(names.len(), 11);
    // Every eigenpair entry was computed once, shared by the three families.
    let eig = std::fs::read_dir(dir.path().join("eigen")).unwrap().count();
    assert_eq!(
        eig,
        2 * n,
        "database and synthetic reference meshes, one entry each"
    );
}

#[test]
fn multi_feature_weights_sum_to_one() {
    // Entropies below 1: eq. 12 as written, already summing to 1.
    let (w, note) = entropy_weights(&[0.2, 0.5, 0.8]);
    assert!(note.is_none());
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!((w[0] - 0.8 / 1.5).abs() < 1e-12);
    // One entropy above 1 gives a negative eq. 12 weight: clamped, renormalised, reported.
    let (w, note) = entropy_weights(&[0.5, 1.5, 0.25]);
    assert!(note.unwrap().contains("clamped"));
    assert_eq!(w[1], 0.0);
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert!(w[2] > w[0]);
    // All above 1: equal weights.
    let (w, _) = entropy_weights(&[2.0, 2.5, 3.0]);
    assert!(w.iter().all(|&x| (x - 1.0 / 3.0).abs() < 1e-12));
}

#[test]
fn retrieval_entropy_by_hand() {
    // 4 models, classes [0, 0, 1, 1]; distances on a line at 0, 1, 10, 11.
    let x = [0.0f64, 1.0, 10.0, 11.0];
    let d: Vec<f64> = (0..16).map(|k| (x[k / 4] - x[k % 4]).abs()).collect();
    let labels = [0, 0, 1, 1];
    // Query 1 against A = {0, 2}: top-1 is model 0 (same class): entropy 0.
    assert_eq!(retrieval_entropy(&d, 4, &labels, &[0, 2], &[1], 1), 0.0);
    // Top-2 holds one of each class: entropy 1 bit.
    assert!((retrieval_entropy(&d, 4, &labels, &[0, 2], &[1], 2) - 1.0).abs() < 1e-12);
}

#[test]
fn a_mesh_with_zero_area_faces_goes_through_with_a_note() {
    // An icosphere with one vertex moved onto the midpoint of an opposite edge of one of its
    // faces: that face has zero area, and the clamped cotangent operator is unsafe.
    let mut bad = icosphere(2);
    let [a, b, c] = bad.triangles[0];
    let (pa, pb) = (bad.positions[a as usize], bad.positions[b as usize]);
    bad.positions[c as usize] = [0.0, 1.0, 2.0].map(|i: f64| {
        let i = i as usize;
        0.5 * (pa[i] + pb[i])
    });
    let shapes = ShapeSet::new(vec![bad, icosphere(2), icosphere(3)]);
    let dir = tempfile::tempdir().unwrap();
    let cache = DiskCache::new(dir.path());
    let runs = Lai::default()
        .compute(&shapes, &["HKS", "WKS"], &Context::plain(&cache, 0))
        .unwrap();
    for r in &runs {
        assert!(
            r.notes
                .iter()
                .any(|n| n.starts_with("1 mesh(es) (rows [0])")
                    && n.contains("instead of cotangent")),
            "{}: {:?}",
            r.name,
            r.notes
        );
        assert!(r.descriptors[0].iter().all(|v| v.is_finite()));
    }
}
