//! SV-LSF: surflet-pair features on hand-worked pairs, invariances and normalisation of the LSF,
//! shape discrimination, super-vector size and norm, determinism of the whole run.

use nonrigid_mesh::primitives::{cylinder, icosphere};
use nonrigid_methods::sv_lsf::lsf::{pair_bin, pair_features, soi_radii};
use nonrigid_methods::sv_lsf::{oriented_points, LsfExtractor, LsfParams, OrientedPoints, LSF_DIM};

fn params() -> LsfParams {
    LsfParams {
        n_points: 2000,
        ..LsfParams::default()
    }
}

fn all_lsfs(pts: &OrientedPoints, p: &LsfParams, seed: u64) -> Vec<Vec<f32>> {
    let ex = LsfExtractor::new(pts, p, seed);
    (0..ex.len()).map(|c| ex.lsf(c)).collect()
}

fn mean_hist(h: &[Vec<f32>]) -> Vec<f64> {
    let mut m = vec![0.0; LSF_DIM];
    for r in h {
        for (a, &b) in m.iter_mut().zip(r) {
            *a += b as f64 / h.len() as f64;
        }
    }
    m
}

fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

#[test]
fn coplanar_pair_has_zero_angles() {
    // n1 = n2 = z, d = x: u = z, v = x X z = -y, w = x; alpha = atan2(0, 1) = 0.
    let f = pair_features([0.0; 3], [0.0, 0.0, 1.0], [0.5, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
    assert_eq!(f, [0.0, 0.0, 0.0, 0.5]);
    // alpha bin 2, beta bin 2, gamma bin 2, delta 0.5 / 1 -> bin 2.
    let b = pair_bin(
        [0.0; 3],
        [0.0, 0.0, 1.0],
        [0.5, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        1.0,
    );
    assert_eq!(b, Some(((2 * 5 + 2) * 5 + 2) * 5 + 2));
}

#[test]
fn tilted_pair_by_hand() {
    // n1 = z, n2 = (0, -s, c) tilted about x: v = -y, so beta = v.n2 = s and w.n2 = 0.
    let t = 0.3f64;
    let n2 = [0.0, -t.sin(), t.cos()];
    let f = pair_features([0.0; 3], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], n2).unwrap();
    assert!((f[0] - 0.0).abs() < 1e-12);
    assert!((f[1] - t.sin()).abs() < 1e-12);
    assert!(f[2].abs() < 1e-12);
    assert!((f[3] - 1.0).abs() < 1e-12);
}

#[test]
fn origin_is_the_point_whose_normal_is_more_perpendicular_to_the_line() {
    // n2 along d: |n2.d| > |n1.d| = 0, so p1 stays the origin; swapping the arguments must give
    // the same features (the rule makes the pair unordered).
    let a = ([0.0; 3], [0.0, 0.0, 1.0]);
    let b = ([1.0, 0.0, 0.0], [0.6, 0.0, 0.8]);
    let f1 = pair_features(a.0, a.1, b.0, b.1).unwrap();
    let f2 = pair_features(b.0, b.1, a.0, a.1).unwrap();
    for k in 0..4 {
        assert!((f1[k] - f2[k]).abs() < 1e-12, "{f1:?} vs {f2:?}");
    }
    assert!(
        (f1[2] - 0.0).abs() < 1e-12,
        "gamma uses the origin's normal"
    );
}

#[test]
fn degenerate_pairs_are_skipped() {
    let n = [0.0, 0.0, 1.0];
    assert!(pair_features([0.0; 3], n, [0.0; 3], n).is_none());
    // The line is parallel to both normals.
    assert!(pair_features([0.0; 3], n, [0.0, 0.0, 1.0], n).is_none());
}

#[test]
fn radii_lie_in_range_and_follow_the_seed() {
    let p = LsfParams::default();
    let r = soi_radii(1000, &p, 3);
    assert!(r.iter().all(|&x| (0.01..=0.15).contains(&x)));
    assert_eq!(r, soi_radii(1000, &p, 3));
    assert_ne!(r, soi_radii(1000, &p, 4));
    let spread = r.iter().cloned().fold(0.0, f64::max) - r.iter().cloned().fold(1.0, f64::min);
    assert!(spread > 0.12, "radii span the range, got {spread}");
}

#[test]
fn oriented_points_fit_a_unit_diameter_sphere() {
    let mut m = icosphere(3);
    for p in &mut m.positions {
        *p = [p[0] * 7.0 + 3.0, p[1] * 7.0 - 1.0, p[2] * 7.0];
    }
    let pts = oriented_points(&m, 1000, 1).unwrap();
    let far = pts
        .points
        .iter()
        .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
        .fold(0.0, f64::max);
    assert!(far <= 0.5 + 1e-9 && far > 0.49, "max radius {far}");
    for n in &pts.normals {
        assert!(((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn zero_area_mesh_is_refused() {
    let m = nonrigid_mesh::TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]).unwrap();
    assert!(oriented_points(&m, 10, 0).is_err());
}

#[test]
fn histograms_sum_to_one() {
    let pts = oriented_points(&icosphere(3), 2000, 5).unwrap();
    for rule in [
        nonrigid_methods::sv_lsf::PairRule::AllPairs,
        nonrigid_methods::sv_lsf::PairRule::CentreNeighbour,
    ] {
        let p = LsfParams {
            pair_rule: rule,
            ..params()
        };
        for h in all_lsfs(&pts, &p, 9) {
            assert_eq!(h.len(), LSF_DIM);
            let s: f64 = h.iter().map(|&x| x as f64).sum();
            assert!((s - 1.0).abs() < 1e-5, "sum {s}");
            assert!(h.iter().all(|&x| x >= 0.0));
        }
    }
}

fn rotate(pts: &OrientedPoints) -> OrientedPoints {
    // Rotation about the axis (1, 2, 2)/3 by 1 radian (Rodrigues), then a translation.
    let k = [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0];
    let (s, c) = 1f64.sin_cos();
    let rot = |v: [f64; 3]| {
        let kxv = [
            k[1] * v[2] - k[2] * v[1],
            k[2] * v[0] - k[0] * v[2],
            k[0] * v[1] - k[1] * v[0],
        ];
        let kv = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
        [0, 1, 2].map(|i| v[i] * c + kxv[i] * s + k[i] * kv * (1.0 - c))
    };
    OrientedPoints {
        points: pts
            .points
            .iter()
            .map(|&p| {
                let q = rot(p);
                [q[0] + 0.3, q[1] - 2.0, q[2] + 1.5]
            })
            .collect(),
        normals: pts.normals.iter().map(|&n| rot(n)).collect(),
    }
}

#[test]
fn lsf_is_invariant_to_rotation_and_translation() {
    let pts =
        oriented_points(&nonrigid_mesh::primitives::torus(1.0, 0.4, 40, 20), 2000, 2).unwrap();
    let moved = rotate(&pts);
    let p = params();
    let a = all_lsfs(&pts, &p, 11);
    let b = all_lsfs(&moved, &p, 11);
    // Same points, same radii and same pair sampling: identical histograms, except where
    // rounding moves a feature across a bin edge or a point across the SOI boundary.
    let identical = a.iter().zip(&b).filter(|(x, y)| x == y).count();
    assert!(
        identical * 100 >= 99 * a.len(),
        "{identical} of {} identical",
        a.len()
    );
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()).sum::<f32>())
        .fold(0.0, f32::max);
    assert!(worst < 0.05, "worst L1 difference {worst}");
}

#[test]
fn sphere_and_cylinder_differ_clearly() {
    let p = params();
    let sphere = |seed| {
        mean_hist(&all_lsfs(
            &oriented_points(&icosphere(4), 2000, seed).unwrap(),
            &p,
            seed,
        ))
    };
    let cyl = mean_hist(&all_lsfs(
        &oriented_points(&cylinder(0.3, 1.0, 48, 16), 2000, 1).unwrap(),
        &p,
        1,
    ));
    let (s1, s2) = (sphere(1), sphere(2));
    let within = l1(&s1, &s2);
    let between = l1(&s1, &cyl);
    assert!(between > 5.0 * within, "between {between}, within {within}");
}

mod pipeline {
    use nonrigid_mesh::cache::DiskCache;
    use nonrigid_mesh::primitives::{cube, cylinder, icosphere, torus};
    use nonrigid_mesh::TriMesh;
    use nonrigid_methods::sv_lsf::{LsfParams, SvLsf, SvLsfModel, SvLsfParams, RUN_KPCA, RUN_SV};
    use nonrigid_methods::{Context, Family, Model, RunResult, ShapeSet};

    fn moved(mut m: TriMesh, s: f64, t: [f64; 3]) -> TriMesh {
        let (sn, cs) = (0.7 * s).sin_cos();
        for p in &mut m.positions {
            // A rotation about z plus scale and translation: the descriptor must not care.
            let (x, y) = (cs * p[0] - sn * p[1], sn * p[0] + cs * p[1]);
            *p = [s * x + t[0], s * y + t[1], s * p[2] + t[2]];
        }
        m
    }

    fn shapes() -> (ShapeSet, Vec<usize>) {
        let mut meshes = Vec::new();
        let mut class = Vec::new();
        for (c, make) in [
            (|| icosphere(3)) as fn() -> TriMesh,
            || torus(1.0, 0.35, 40, 16),
            || cylinder(0.25, 2.0, 32, 16),
        ]
        .into_iter()
        .enumerate()
        {
            for k in 0..3 {
                let s = 1.0 + k as f64;
                meshes.push(moved(make(), s, [k as f64, -(c as f64), 2.0]));
                class.push(c);
            }
        }
        (ShapeSet::new(meshes), class)
    }

    fn run(params: SvLsfParams, shapes: &ShapeSet, seed: u64) -> Vec<RunResult> {
        let cache = DiskCache::disabled();
        let ctx = Context::plain(&cache, seed);
        SvLsf { params }
            .compute(shapes, &[RUN_SV, RUN_KPCA], &ctx)
            .unwrap()
    }

    #[test]
    fn super_vectors_have_65000_unit_norm_dimensions() {
        let set = ShapeSet::new(vec![
            icosphere(3),
            cube(),
            torus(1.0, 0.4, 30, 12),
            cylinder(0.3, 1.0, 24, 8),
        ]);
        let params = SvLsfParams {
            lsf: LsfParams {
                n_points: 1000,
                ..LsfParams::default()
            },
            pca_samples: 2000,
            gmm_k: 1000,
            min_rows_per_component: 1,
            gmm_iterations: 2,
            kmeans_iterations: 2,
            ..SvLsfParams::default()
        };
        let cache = DiskCache::disabled();
        let ctx = Context::plain(&cache, 1);
        let fam = SvLsf { params };
        let model = fam.fit(&set, &[RUN_SV], &ctx).unwrap();
        let fit = &model.state::<SvLsfModel>().unwrap().summary;
        assert_eq!(fit.gmm_k, 1000);
        assert_eq!(fit.gmm_rows, 4000);
        let svs: Vec<Vec<f32>> = fam
            .describe_all(&model, &set, &ctx)
            .unwrap()
            .into_iter()
            .map(|d| d.descriptors[0].clone())
            .collect();
        assert_eq!(svs.len(), 4);
        for v in &svs {
            assert_eq!(v.len(), 65_000);
            let norm: f64 = v.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-5, "norm {norm}");
        }
    }

    #[test]
    fn kpca_out_of_sample_equals_in_sample_and_survives_a_round_trip() {
        let (set, _) = shapes();
        let dir = tempfile::tempdir().unwrap();
        let cache = DiskCache::new(dir.path());
        let ctx = Context::plain(&cache, 4);
        let fam = SvLsf {
            params: SvLsfParams::small(),
        };
        let model = fam.fit(&set, &[RUN_SV, RUN_KPCA], &ctx).unwrap();
        let in_sample = fam.describe_all(&model, &set, &ctx).unwrap();
        // The model as read back from its bytes has no in-sample scores: every shape is
        // projected out of sample.
        let bytes = model.to_bytes().unwrap();
        let read = Model::from_bytes(&fam, &bytes).unwrap();
        assert_eq!(read.header, model.header);
        let out_of_sample = fam.describe_all(&read, &set, &ctx).unwrap();
        for (i, (a, b)) in in_sample.iter().zip(&out_of_sample).enumerate() {
            // The super vectors are the same bytes; the projections agree to rounding.
            assert_eq!(a.descriptors[0], b.descriptors[0], "shape {i}");
            let one = fam
                .describe(&model, &set.meshes[i], &set.hashes[i], &ctx)
                .unwrap();
            assert_eq!(one.descriptors[1], b.descriptors[1], "shape {i}");
            assert_eq!(a.descriptors[1].len(), 8);
            for (x, y) in a.descriptors[1].iter().zip(&b.descriptors[1]) {
                assert!(
                    (x - y).abs() <= 1e-6,
                    "shape {i}: in-sample {x}, out of sample {y}"
                );
            }
        }
        // Another family's model and another version are refused.
        let other = nonrigid_methods::baselines::D2::default();
        assert!(Model::from_bytes(&other, &bytes).is_err());
    }

    #[test]
    fn whole_run_is_deterministic_per_seed() {
        let (set, _) = shapes();
        let a = run(SvLsfParams::small(), &set, 7);
        let b = run(SvLsfParams::small(), &set, 7);
        let c = run(SvLsfParams::small(), &set, 8);
        assert_eq!(a.len(), 2);
        assert_eq!(a[0].name, RUN_SV);
        assert_eq!(a[1].name, RUN_KPCA);
        for k in 0..2 {
            assert_eq!(a[k].descriptors, b[k].descriptors, "{}", a[k].name);
            assert_ne!(a[k].descriptors, c[k].descriptors, "{}", a[k].name);
        }
        // KPCA is capped at N - 1 = 8 dimensions.
        assert!(a[1].descriptors.iter().all(|d| d.len() == 8));
        assert!(a[1].notes.iter().any(|n| n.contains("capped")));
    }

    #[test]
    fn cached_reruns_give_identical_descriptors() {
        let (set, _) = shapes();
        let want = run(SvLsfParams::small(), &set, 5);
        let dir = tempfile::tempdir().unwrap();
        let cache = DiskCache::new(dir.path());
        let cached_run = || {
            SvLsf {
                params: SvLsfParams::small(),
            }
            .compute(&set, &[RUN_SV, RUN_KPCA], &Context::plain(&cache, 5))
            .unwrap()
        };
        let first = cached_run();
        let count = |kind: &str| match std::fs::read_dir(dir.path().join(kind)) {
            Ok(d) => d.count(),
            Err(_) => 0,
        };
        assert_eq!(count("sv-lsf-pca"), 1);
        assert_eq!(count("sv-lsf-gmm"), 1);
        assert_eq!(count("sv-lsf-lsf64"), set.len());
        assert_eq!(count("sv-lsf-sv"), set.len());
        // Every super vector cached: the LSF-64 entries are not needed any more.
        std::fs::remove_dir_all(dir.path().join("sv-lsf-lsf64")).unwrap();
        let second = cached_run();
        assert_eq!(count("sv-lsf-lsf64"), 0);
        // One super vector lost (as after a kill during encoding): recomputed, same bytes.
        let sv_dir = dir.path().join("sv-lsf-sv");
        let one = std::fs::read_dir(&sv_dir).unwrap().next().unwrap().unwrap();
        std::fs::remove_file(one.path()).unwrap();
        let third = cached_run();
        for k in 0..2 {
            assert_eq!(
                want[k].descriptors, first[k].descriptors,
                "{}",
                want[k].name
            );
            assert_eq!(
                want[k].descriptors, second[k].descriptors,
                "{}",
                want[k].name
            );
            assert_eq!(
                want[k].descriptors, third[k].descriptors,
                "{}",
                want[k].name
            );
        }
    }

    #[test]
    fn nearest_neighbour_is_the_same_primitive() {
        let (set, class) = shapes();
        for r in run(SvLsfParams::small(), &set, 3) {
            let m = r.matrix();
            let n = class.len();
            for i in 0..n {
                let nn = (0..n)
                    .filter(|&j| j != i)
                    .min_by(|&a, &b| m[i * n + a].total_cmp(&m[i * n + b]))
                    .unwrap();
                assert_eq!(class[nn], class[i], "{}: shape {i} retrieves {nn}", r.name);
            }
        }
    }

    #[test]
    fn a_degenerate_mesh_is_named() {
        let bad = TriMesh::new(vec![[0.0; 3]; 3], vec![[0, 1, 2]]).unwrap();
        let set = ShapeSet::new(vec![icosphere(2), bad]);
        let cache = DiskCache::disabled();
        let err = SvLsf {
            params: SvLsfParams::small(),
        }
        .compute(&set, &[RUN_SV], &Context::plain(&cache, 0))
        .err()
        .unwrap();
        assert!(err.to_string().contains("mesh 1"), "{err}");
    }
}

#[test]
fn fast_bin_matches_the_quantised_features() {
    use nonrigid_methods::sv_lsf::lsf::feature_bin;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut unit = || {
        let v: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / n)
    };
    let mut seen = std::collections::HashSet::new();
    for _ in 0..20_000 {
        let (p2, n1, n2) = (unit().map(|x| x * 0.7), unit(), unit());
        let f = pair_features([0.0; 3], n1, p2, n2).unwrap();
        let b = pair_bin([0.0; 3], n1, p2, n2, 1.0).unwrap();
        assert_eq!(b, feature_bin(f, 1.0), "features {f:?}");
        seen.insert(b / 125);
    }
    assert_eq!(seen.len(), 5, "every alpha bin is exercised");
}

#[test]
fn batched_bins_equal_the_scalar_bin_pair_by_pair() {
    use nonrigid_methods::sv_lsf::lsf::{pair_bins, DEGENERATE};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let unit = |rng: &mut rand_chacha::ChaCha8Rng| {
        let v: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / n)
    };
    let mut pts: Vec<[f64; 3]> = (0..300).map(|_| unit(&mut rng).map(|x| x * 0.3)).collect();
    let mut nrm: Vec<[f64; 3]> = (0..300).map(|_| unit(&mut rng)).collect();
    // Points on a grid with axis normals put features exactly on bin edges; a duplicate point
    // and a pair along its normal are degenerate.
    for i in 0..5 {
        pts.push([0.06 * i as f64, 0.0, 0.0]);
        nrm.push([0.0, 0.0, 1.0]);
    }
    pts.push(pts[0]);
    nrm.push(nrm[0]);
    pts.push([pts[301][0], pts[301][1], pts[301][2] + 0.1]);
    nrm.push(nrm[301]);
    let n = pts.len() as u32;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..n {
        for j in 0..n {
            if (i * 7 + j) % 5 == 0 || i >= 300 && j >= 300 {
                a.push(i);
                b.push(j);
            }
        }
    }
    // The planted degenerate pairs, last, so that a partial group of four is left over too.
    a.extend([0, 301, 2]);
    b.extend([305, 306, 3]);
    let codes = pair_bins(&pts, &nrm, &a, &b, 0.3);
    assert_eq!(codes.len(), a.len());
    let k = codes.len();
    assert_eq!(&codes[k - 3..k - 1], &[DEGENERATE, DEGENERATE]);
    assert_ne!(codes[k - 1], DEGENERATE);
    let mut degenerate = 0;
    for ((&i, &j), &code) in a.iter().zip(&b).zip(&codes) {
        let (i, j) = (i as usize, j as usize);
        let want = pair_bin(pts[i], nrm[i], pts[j], nrm[j], 0.3).map_or(DEGENERATE, |c| c as u16);
        assert_eq!(code, want, "pair {i} {j}");
        degenerate += (code == DEGENERATE) as usize;
    }
    let self_pairs = a.iter().zip(&b).filter(|(i, j)| i == j).count();
    assert!(
        degenerate >= self_pairs + 2,
        "self pairs and the planted ones are degenerate"
    );
}
