//! SG (SGWS + ISPM): the wavelet kernel's closed form and C1 joins, rigid-motion invariance of
//! the signature, slab sizes, invariance of the ISPM distance to the sign of phi_2, and the
//! family's matrices on a tiny synthetic benchmark.

use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::torus;
use nonrigid_mesh::TriMesh;
use nonrigid_methods::sg::{
    ispm_distance, phi2_order, slab_ranges, slab_sizes, Ispm, Sg, SgFeatures, SgParams, RUNS,
    RUN_SLABS,
};
use nonrigid_methods::{Context, Family, ShapeSet};
use nonrigid_spectral::eigen::{smallest_eigenpairs, EigenOptions, EigenPairs};
use nonrigid_spectral::laplacian::cotangent;
use nonrigid_spectral::signatures::{sgws_g, SgwsParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A torus with seeded vertex noise, so no eigenvalue is degenerate.
fn bumpy_torus(seed: u64) -> TriMesh {
    let mut m = torus(1.0, 0.4, 24, 12);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for p in &mut m.positions {
        for c in p.iter_mut() {
            *c += 0.03 * (rng.random::<f64>() - 0.5);
        }
    }
    m
}

fn pairs_of(mesh: &TriMesh, k: usize) -> EigenPairs {
    let lb = cotangent(mesh).unwrap();
    smallest_eigenpairs(&lb, &EigenOptions::with_k(k)).unwrap()
}

#[test]
fn wavelet_kernel_is_the_cards_closed_form_and_c1() {
    // Card 2: g = x^2, -5 + 11x - 6x^2 + x^3, 4/x^2; g' = 2x, 11 - 12x + 3x^2, -8/x^3.
    let d = |x: f64| {
        if x < 1.0 {
            2.0 * x
        } else if x < 2.0 {
            11.0 - 12.0 * x + 3.0 * x * x
        } else {
            -8.0 / (x * x * x)
        }
    };
    assert_eq!(sgws_g(0.5), 0.25);
    assert_eq!(sgws_g(1.5), -5.0 + 16.5 - 13.5 + 3.375);
    assert_eq!(sgws_g(4.0), 0.25);
    let eps = 1e-7;
    for t in [1.0, 2.0] {
        // Values from both sides meet (g(1) = 1, g(2) = 1) and so do the analytic slopes.
        assert!((sgws_g(t - eps) - sgws_g(t)).abs() < 1e-6);
        assert!((sgws_g(t) - 1.0).abs() < 1e-12);
        assert!((d(t - eps) - d(t)).abs() < 1e-5, "slope jump at {t}");
        // Numerical slopes on each side agree with the analytic one.
        let left = (sgws_g(t - eps) - sgws_g(t - 2.0 * eps)) / eps;
        let right = (sgws_g(t + 2.0 * eps) - sgws_g(t + eps)) / eps;
        assert!((left - right).abs() < 1e-4, "{t}: {left} vs {right}");
    }
}

#[test]
fn signature_is_invariant_under_rigid_motion() {
    let mesh = bumpy_torus(3);
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let moved = TriMesh::new(
        mesh.positions
            .iter()
            .map(|p| {
                [
                    c * p[0] - s * p[2] + 2.0,
                    p[1] - 1.0,
                    s * p[0] + c * p[2] + 0.5,
                ]
            })
            .collect(),
        mesh.triangles.clone(),
    )
    .unwrap();
    let a = SgFeatures::from_pairs(&pairs_of(&mesh, 200), &SgwsParams::default()).unwrap();
    let b = SgFeatures::from_pairs(&pairs_of(&moved, 200), &SgwsParams::default()).unwrap();
    assert_eq!((a.dim, a.n, a.pairs), (5, mesh.num_vertices(), 200));
    for (v, (x, y)) in a.sgws.chunks(5).zip(b.sgws.chunks(5)).enumerate() {
        let norm: f32 = x.iter().map(|z| z * z).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "vertex {v} not unit: {norm}");
        for (p, q) in x.iter().zip(y) {
            assert!((p - q).abs() < 1e-4, "vertex {v}: {x:?} vs {y:?}");
        }
    }
    // phi_2 is defined up to sign: the order is the same or reversed.
    let rev: Vec<u32> = b.order.iter().rev().copied().collect();
    assert!(a.order == b.order || a.order == rev);
}

#[test]
fn slab_sizes_differ_by_at_most_one_and_mirror() {
    for n in 0..300 {
        for r in [1, 2, 4, 8, 16, 32, 64, 3, 5] {
            let s = slab_sizes(n, r);
            assert_eq!(s.len(), r);
            assert!(
                (s.iter().sum::<f64>() - n as f64).abs() < 1e-12,
                "n={n} r={r}"
            );
            let (lo, hi) = s
                .iter()
                .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            assert!(hi - lo <= 1.0, "n={n} r={r}: {s:?}");
            let ranges = slab_ranges(n, r);
            assert_eq!(ranges[0].start, 0);
            assert_eq!(ranges[r - 1].end, n);
            if r % 2 == 0 {
                // Mirror-symmetric: slab b reversed is slab r - 1 - b.
                for b in 0..r {
                    let m = &ranges[r - 1 - b];
                    assert_eq!(ranges[b].start, n - m.end, "n={n} r={r}");
                }
            }
        }
    }
}

/// Pyramids of random words along two orders, one the reverse of the other.
fn flipped_pair(n: usize, seed: u64) -> (Ispm, Ispm) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let k = 7;
    let labels: Vec<u32> = (0..n).map(|_| rng.random_range(0..k as u32)).collect();
    let phi: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by(|&a, &b| phi[a as usize].total_cmp(&phi[b as usize]));
    let rev: Vec<u32> = order.iter().rev().copied().collect();
    let levels = [1, 2, 4, 8, 16, 32];
    (
        Ispm::new(&labels, &order, k, &levels).unwrap(),
        Ispm::new(&labels, &rev, k, &levels).unwrap(),
    )
}

#[test]
fn ispm_is_invariant_to_the_sign_of_phi2() {
    for n in [100, 101, 37, 5] {
        let (a, b) = flipped_pair(n, n as u64);
        assert_eq!(a.forward, b.reversed, "n={n}");
        for r in RUN_SLABS {
            let (da, db) = (a.descriptor(r).unwrap(), b.descriptor(r).unwrap());
            assert_eq!(ispm_distance(&da, &db, r), 0.0, "n={n} r={r}");
            assert_eq!(ispm_distance(&db, &da, r), 0.0);
        }
        // Without the minimum the flip is visible.
        let d8 = a.descriptor(8).unwrap();
        let e8 = b.descriptor(8).unwrap();
        let direct: f64 = d8[..56]
            .iter()
            .zip(&e8[..56])
            .map(|(x, y)| ((x - y) as f64).powi(2))
            .sum();
        assert!(n < 10 || direct > 0.0, "n={n}");
    }
    // On a mesh: flipping phi_2's sign reverses the order, and the distance stays zero.
    let mesh = bumpy_torus(5);
    let pairs = pairs_of(&mesh, 20);
    let mut flipped = pairs.clone();
    let (z, n) = (pairs.num_zero(), pairs.n);
    flipped.vectors[z * n..(z + 1) * n]
        .iter_mut()
        .for_each(|x| *x = -*x);
    let (o1, o2) = (phi2_order(&pairs).unwrap(), phi2_order(&flipped).unwrap());
    let rev: Vec<u32> = o1.iter().rev().copied().collect();
    assert_eq!(o2, rev);
    let labels: Vec<u32> = (0..n as u32).map(|v| v % 9).collect();
    let (a, b) = (
        Ispm::new(&labels, &o1, 9, &[1, 2, 4, 8]).unwrap(),
        Ispm::new(&labels, &o2, 9, &[1, 2, 4, 8]).unwrap(),
    );
    for r in [2, 4, 8] {
        let d = ispm_distance(&a.descriptor(r).unwrap(), &b.descriptor(r).unwrap(), r);
        assert_eq!(d, 0.0);
    }
}

#[test]
fn ispm_levels_are_unit_l1_before_the_joint_l2() {
    let (a, _) = flipped_pair(64, 9);
    let norm: f64 = a
        .forward
        .iter()
        .map(|&x| (x as f64).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!((norm - 1.0).abs() < 1e-6);
    // All slabs carry the same L1 mass (each was L1-normalised before the common scaling).
    let masses: Vec<f64> = a
        .forward
        .chunks(7)
        .map(|s| s.iter().map(|&x| x as f64).sum())
        .collect();
    for m in &masses {
        assert!((m - masses[0]).abs() < 1e-5);
    }
    assert!(
        Ispm::new(&[0, 9], &[0, 1], 7, &[1]).is_err(),
        "word out of range"
    );
    assert!(
        Ispm::new(&[0], &[0, 1], 7, &[1]).is_err(),
        "length mismatch"
    );
    assert!(
        phi2_order(&pairs_of(&bumpy_torus(1), 1)).is_err(),
        "only the constant pair"
    );
}

#[test]
fn family_matrices_are_symmetric_with_zero_diagonal() {
    // 3 classes x 4: tori, bumpy in different ways, at three aspect ratios.
    let mut meshes = Vec::new();
    for class in 0..3 {
        for member in 0..4u64 {
            let mut m = torus(1.0, 0.25 + 0.15 * class as f64, 20 + 2 * class, 10);
            let mut rng = ChaCha8Rng::seed_from_u64(100 * class as u64 + member);
            for p in &mut m.positions {
                for c in p.iter_mut() {
                    *c += 0.02 * (rng.random::<f64>() - 0.5);
                }
            }
            meshes.push(m);
        }
    }
    let shapes = ShapeSet::new(meshes);
    let sg = Sg {
        params: SgParams {
            vocabulary: 12,
            samples: 1500,
            kmeans_restarts: 1,
            kmeans_iterations: 30,
            ..SgParams::default()
        },
    };
    let cache = DiskCache::disabled();
    let ctx = Context::plain(&cache, 11);
    let out = sg.compute(&shapes, &RUNS, &ctx).unwrap();
    assert_eq!(out.len(), 5);
    for (run, r) in out.iter().zip(RUN_SLABS) {
        assert_eq!(run.descriptors[0].len(), 2 * r * 12);
        let m = run.matrix();
        let n = shapes.len();
        for i in 0..n {
            assert_eq!(m[i * n + i], 0.0, "{}", run.name);
            for j in 0..n {
                assert_eq!(m[i * n + j], m[j * n + i], "{} ({i},{j})", run.name);
                assert!(m[i * n + j].is_finite() && m[i * n + j] >= 0.0);
            }
        }
        assert!(m.iter().any(|&x| x > 0.0), "{}: all shapes equal", run.name);
    }
    // Only the wanted runs come back; same seed, same bytes.
    let again = sg.compute(&shapes, &["SG_L3"], &ctx).unwrap();
    assert_eq!(again.len(), 1);
    assert_eq!(again[0].descriptors, out[2].descriptors);
}
