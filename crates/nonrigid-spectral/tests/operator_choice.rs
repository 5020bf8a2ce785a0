//! The operator policy ([`OperatorChoice`]): `Auto` is the cotangent solve bit for bit, with the
//! cache key from before the choice existed; `IntrinsicDelaunay` solves on the mollified
//! intrinsic Delaunay operator on every mesh, which differs measurably from the cotangent one
//! where thin triangles make edges non-Delaunay, and keeps its own cache entries.

use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::{grid, icosphere, torus};
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::eigen::{
    cache_key_for, primary_cache_key, robust_eigenpairs, robust_eigenpairs_cached,
    smallest_eigenpairs, EigenOptions,
};
use nonrigid_spectral::heat_geodesic::HeatGeodesics;
use nonrigid_spectral::laplacian::{
    cotangent, cotangent_hazard, robust_intrinsic_delaunay, OperatorChoice, OperatorKind,
    MOLLIFY_FACTOR,
};

/// A unit grid sheared by `x += shear * y`, each parallelogram split along its long diagonal:
/// both angles opposite that diagonal are obtuse (cosine `-shear / sqrt(1 + shear^2)`), so every
/// diagonal is non-Delaunay and its cotangent weight negative, while no angle is small enough
/// for [`cotangent_hazard`] to object.
fn sheared_grid(shear: f64) -> TriMesh {
    let mut m = grid(12, 12, 1.0, 1.0);
    for p in &mut m.positions {
        p[0] += shear * p[1];
    }
    m
}

fn opts(k: usize, operator: OperatorChoice) -> EigenOptions {
    EigenOptions {
        operator,
        ..EigenOptions::with_k(k)
    }
}

fn temp_cache(tag: &str) -> (std::path::PathBuf, DiskCache) {
    let dir = std::env::temp_dir().join(format!(
        "nonrigid-spectral-operator-{tag}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let cache = DiskCache::new(&dir);
    (dir, cache)
}

#[test]
fn auto_is_the_cotangent_solve_bit_for_bit() {
    let m = torus(1.0, 0.4, 32, 16);
    assert_eq!(cotangent_hazard(&m).unwrap(), None);
    // Both paths: the dense solver (512 vertices) and Lanczos.
    for dense_below in [1000, 0] {
        let o = EigenOptions {
            dense_below,
            ..opts(12, OperatorChoice::Auto)
        };
        let direct = smallest_eigenpairs(&cotangent(&m).unwrap(), &o).unwrap();
        let (p, kind) = robust_eigenpairs(&m, &o).unwrap();
        assert_eq!(kind, OperatorKind::Cotangent);
        assert_eq!(p, direct, "dense_below {dense_below}");
    }
}

#[test]
fn auto_adds_nothing_to_the_cache_key_but_the_default_filter_does() {
    let o = EigenOptions::with_k(300);
    assert_eq!(o.operator, OperatorChoice::Auto);
    // The key from before the operator choice existed, then the default filter's suffix.
    let base = "vecs-f32|EigenOptions { k: 300, sigma: None, power: 0, tol: 1e-8, \
                block_size: 0, max_basis: 0, max_restarts: 100, seed: 0, dense_below: 1000 }\
                |locking";
    let filter = "|filter: auto 4 1.4";
    let before = format!("{base}{filter}");
    assert_eq!(o.cache_key(), before);
    assert_eq!(primary_cache_key("h", &o), format!("h|cotangent|{before}"));
    assert_eq!(
        cache_key_for("h", OperatorKind::RobustIntrinsicDelaunay, &o),
        format!("h|robust-intrinsic-delaunay-1e-5|{before}")
    );
    // The other choice is appended, so its entries never collide with Auto's.
    let id = opts(300, OperatorChoice::IntrinsicDelaunay);
    assert_eq!(
        id.cache_key(),
        format!("{base}|operator: intrinsic-delaunay{filter}")
    );
    assert_eq!(
        primary_cache_key("h", &id),
        format!("h|robust-intrinsic-delaunay-1e-5|{base}|operator: intrinsic-delaunay{filter}")
    );
    // Options serialised before the field existed read as Auto.
    let mut json = serde_json::to_value(&o).unwrap();
    json.as_object_mut().unwrap().remove("operator");
    let back: EigenOptions = serde_json::from_value(json).unwrap();
    assert_eq!(back, o);
}

#[test]
fn intrinsic_delaunay_changes_the_spectrum_where_edges_are_not_delaunay() {
    let m = sheared_grid(2.0);
    assert_eq!(cotangent_hazard(&m).unwrap(), None);
    let k = 12;
    let (auto, auto_kind) = robust_eigenpairs(&m, &opts(k, OperatorChoice::Auto)).unwrap();
    let (id, id_kind) = robust_eigenpairs(&m, &opts(k, OperatorChoice::IntrinsicDelaunay)).unwrap();
    assert_eq!(auto_kind, OperatorKind::Cotangent);
    assert_eq!(id_kind, OperatorKind::RobustIntrinsicDelaunay);
    // Exactly the solve on the robust operator, with no fallback warning (it was asked for).
    let direct = smallest_eigenpairs(
        &robust_intrinsic_delaunay(&m, MOLLIFY_FACTOR).unwrap(),
        &opts(k, OperatorChoice::IntrinsicDelaunay),
    )
    .unwrap();
    assert_eq!(id, direct);
    assert!(id.warnings.is_empty(), "{:?}", id.warnings);
    // Same surface, same area, one null vector each; the non-zero spectrum moves.
    assert!((auto.total_area() - id.total_area()).abs() < 1e-9 * auto.total_area());
    assert_eq!(auto.num_zero(), 1);
    assert_eq!(id.num_zero(), 1);
    let worst = (1..k)
        .map(|i| (auto.values[i] - id.values[i]).abs() / auto.values[i])
        .fold(0.0f64, f64::max);
    assert!(worst > 1e-2, "largest relative difference {worst:e}");
}

#[test]
fn on_a_delaunay_mesh_the_two_operators_agree() {
    // The icosphere's edges are Delaunay and its triangles need no mollification: no flips,
    // the same weights, the same spectrum to rounding.
    let m = icosphere(2);
    let k = 16;
    let (auto, _) = robust_eigenpairs(&m, &opts(k, OperatorChoice::Auto)).unwrap();
    let (id, _) = robust_eigenpairs(&m, &opts(k, OperatorChoice::IntrinsicDelaunay)).unwrap();
    for i in 1..k {
        let rel = (auto.values[i] - id.values[i]).abs() / auto.values[i];
        assert!(
            rel < 1e-9,
            "pair {i}: {} vs {}",
            auto.values[i],
            id.values[i]
        );
    }
}

#[test]
fn intrinsic_delaunay_has_its_own_cache_entry() {
    let (dir, cache) = temp_cache("entry");
    let m = sheared_grid(2.0);
    let hash = m.content_hash();
    let auto = opts(10, OperatorChoice::Auto);
    let id = opts(10, OperatorChoice::IntrinsicDelaunay);
    let (cold, kind) = robust_eigenpairs_cached(&m, &id, &cache).unwrap();
    assert_eq!(kind, OperatorKind::RobustIntrinsicDelaunay);
    assert!(cache.contains("eigen", &primary_cache_key(&hash, &id)));
    // Neither the cotangent entry nor the automatic fallback's entry was written.
    assert!(!cache.contains("eigen", &primary_cache_key(&hash, &auto)));
    assert!(!cache.contains(
        "eigen",
        &cache_key_for(&hash, OperatorKind::RobustIntrinsicDelaunay, &auto)
    ));
    let (warm, _) = robust_eigenpairs_cached(&m, &id, &cache).unwrap();
    assert_eq!(cold, warm);
    let mut fresh = robust_eigenpairs(&m, &id).unwrap().0;
    fresh.round_vectors_to_f32();
    assert_eq!(cold, fresh);
    // Auto then solves the cotangent operator: another spectrum, under the old key.
    let (a, kind) = robust_eigenpairs_cached(&m, &auto, &cache).unwrap();
    assert_eq!(kind, OperatorKind::Cotangent);
    assert!(cache.contains("eigen", &primary_cache_key(&hash, &auto)));
    assert_ne!(a.values, cold.values);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn operator_choice_parses_its_names_and_rejects_others() {
    for c in OperatorChoice::ALL {
        assert_eq!(c.name().parse::<OperatorChoice>().unwrap(), c);
        assert_eq!(c.to_string(), c.name());
        // The serde form is the same name.
        assert_eq!(
            serde_json::to_string(&c).unwrap(),
            format!("\"{}\"", c.name())
        );
    }
    assert_eq!(OperatorChoice::default(), OperatorChoice::Auto);
    let e = "cotan".parse::<OperatorChoice>().unwrap_err().to_string();
    assert!(
        e.contains("\"cotan\"") && e.contains("auto, intrinsic-delaunay"),
        "{e}"
    );
}

#[test]
fn heat_geodesics_follow_the_operator_choice() {
    // On the unit sphere, a vertex and its antipode are pi apart.
    let m = icosphere(3);
    let a = 0usize;
    let b = (0..m.num_vertices())
        .min_by(|&i, &j| {
            let d = |v: usize| {
                (0..3)
                    .map(|c| m.positions[v][c] * m.positions[a][c])
                    .sum::<f64>()
            };
            d(i).total_cmp(&d(j))
        })
        .unwrap();
    let auto = HeatGeodesics::with_operator(&m, OperatorChoice::Auto).unwrap();
    assert_eq!(auto.operator_kind(), OperatorKind::Cotangent);
    let id = HeatGeodesics::with_operator(&m, OperatorChoice::IntrinsicDelaunay).unwrap();
    assert_eq!(id.operator_kind(), OperatorKind::RobustIntrinsicDelaunay);
    assert_eq!(id.operator_reason(), None);
    let da = auto.symmetric_matrix(&[a, b]).unwrap()[1];
    let di = id.symmetric_matrix(&[a, b]).unwrap()[1];
    for (what, d) in [("cotangent", da), ("intrinsic Delaunay", di)] {
        let pi = std::f64::consts::PI;
        assert!((d - pi).abs() < 0.05 * pi, "{what}: {d} vs pi");
    }
    // On the sheared grid the two operators give different distances.
    let g = sheared_grid(2.0);
    let far = [0, g.num_vertices() - 1];
    let ga = HeatGeodesics::with_operator(&g, OperatorChoice::Auto)
        .and_then(|h| h.symmetric_matrix(&far))
        .unwrap()[1];
    let gi = HeatGeodesics::with_operator(&g, OperatorChoice::IntrinsicDelaunay)
        .and_then(|h| h.symmetric_matrix(&far))
        .unwrap()[1];
    assert!(ga > 0.0 && gi > 0.0 && ga != gi, "{ga} vs {gi}");
}
