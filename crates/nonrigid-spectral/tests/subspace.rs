//! The hierarchical subspace iteration path ([`Solver::Subspace`]) against the reference block
//! Lanczos path: equal eigenvalues (1e-8 relative), true residuals within tolerance,
//! `M`-orthonormal vectors spanning the same eigenspaces, on a sphere with repeated eigenvalues
//! (analytic `l (l + 1)`), an irregular torus, a coiled tube with a clustered spectrum and a
//! sphere with zero-area faces (robust operator); deterministic output.

#[path = "hard_meshes/mod.rs"]
mod hard_meshes;

mod checks;
use checks::m_orthonormality_error;
use nonrigid_mesh::primitives::{icosphere, torus};
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::eigen::{
    robust_eigenpairs, smallest_eigenpairs, EigenOptions, EigenPairs, Solver,
};
use nonrigid_spectral::laplacian::{cotangent, OperatorKind};

fn opts(k: usize, solver: Solver) -> EigenOptions {
    EigenOptions {
        dense_below: 0,
        solver,
        ..EigenOptions::with_k(k)
    }
}

fn both(mesh: &TriMesh, k: usize) -> (EigenPairs, EigenPairs) {
    let lb = cotangent(mesh).unwrap();
    let s = smallest_eigenpairs(&lb, &opts(k, Solver::Subspace)).unwrap();
    let l = smallest_eigenpairs(&lb, &opts(k, Solver::Lanczos)).unwrap();
    (s, l)
}

/// The subspace result is a converged, `M`-orthonormal spectrum equal to the Lanczos one:
/// eigenvalues to 1e-8 relative, and each subspace vector lies in the span of the Lanczos
/// vectors of (nearly) the same eigenvalue.
fn assert_agrees(s: &EigenPairs, l: &EigenPairs, what: &str) {
    let k = l.k();
    assert_eq!(s.method, "subspace", "{what}: {:?}", s.warnings);
    assert_eq!(s.k(), k, "{what}");
    assert!(
        s.max_residual <= 1e-8,
        "{what}: residual {}",
        s.max_residual
    );
    assert!(s.residuals.iter().all(|&r| r <= 1e-8), "{what}");
    assert!(m_orthonormality_error(s) < 1e-8, "{what}");
    let top = l.values[k - 1].abs();
    for i in 0..k {
        // Relative, with a floor for the zero eigenvalue (round-off about 1e-14 of the top).
        let (a, b) = (s.values[i], l.values[i]);
        assert!(
            (a - b).abs() <= 1e-8 * b.abs().max(1e-3 * top),
            "{what}: pair {i}: {a} vs {b}"
        );
    }
    // Eigenspaces: project each subspace vector on the Lanczos vectors whose eigenvalues lie
    // within 1e-4 relative (a repeated eigenvalue's basis is arbitrary, and a vector is only
    // determined to its residual over its gap); the norm must be 1. The group at the cut is
    // skipped: its other members may lie beyond the k pairs computed.
    let group = |a: f64, b: f64| (a - b).abs() <= 1e-4 * a.abs().max(1e-8 * top);
    for i in 0..k {
        let lam = s.values[i];
        if group(lam, l.values[k - 1]) {
            continue;
        }
        let norm2: f64 = (0..k)
            .filter(|&j| group(lam, l.values[j]))
            .map(|j| {
                let c: f64 = (0..s.n)
                    .map(|v| s.mass[v] * s.vector(i)[v] * l.vector(j)[v])
                    .sum();
                c * c
            })
            .sum();
        assert!((norm2 - 1.0).abs() < 1e-5, "{what}: vector {i}: {norm2}");
    }
}

#[test]
fn sphere_with_repeated_eigenvalues_matches_lanczos_and_l_l_plus_1() {
    // Unit sphere: lambda = l (l + 1) with multiplicity 2l + 1; k = 25 is l = 0..4 exactly, so
    // the cut falls between two multiplets.
    let mesh = icosphere(4);
    let (s, l) = both(&mesh, 25);
    assert_agrees(&s, &l, "icosphere(4)");
    let mut idx = 0;
    for ell in 0..5usize {
        let exact = (ell * (ell + 1)) as f64;
        for _ in 0..(2 * ell + 1) {
            assert!(
                (s.values[idx] - exact).abs() <= 0.01 * exact.max(1.0),
                "l = {ell}: {} vs {exact}",
                s.values[idx]
            );
            idx += 1;
        }
    }
}

#[test]
fn irregular_torus_matches_lanczos() {
    let mut mesh = torus(1.0, 0.4, 60, 30);
    for (i, p) in mesh.positions.iter_mut().enumerate() {
        p[2] *= 1.0 + 0.03 * (i as f64 * 0.37).sin();
        p[0] *= 1.1;
    }
    let (s, l) = both(&mesh, 40);
    assert_agrees(&s, &l, "torus");
}

#[test]
fn coiled_tube_with_a_clustered_spectrum_matches_lanczos() {
    // 16 x 151 rings, 8 turns: about 150 longitudinal modes, then the first circumferential band
    // (each mode doubled); k = 40 lies among the longitudinal ones.
    let mesh = hard_meshes::helix_tube(8, 300, 8.0, 1.0, 0.3, 0.05);
    let (s, l) = both(&mesh, 40);
    assert_agrees(&s, &l, "tube");
}

#[test]
fn zero_area_faces_use_the_robust_operator_on_the_subspace_path() {
    let mesh = hard_meshes::sphere_with_zero_area_faces(5);
    let k = 20;
    let (s, kind) = robust_eigenpairs(&mesh, &opts(k, Solver::Subspace)).unwrap();
    assert_eq!(kind, OperatorKind::RobustIntrinsicDelaunay);
    let (l, kind_l) = robust_eigenpairs(&mesh, &opts(k, Solver::Lanczos)).unwrap();
    assert_eq!(kind_l, kind);
    assert!(s.values[0] >= -1e-9 * s.values[k - 1]);
    assert_agrees(&s, &l, "zero-area faces");
}

#[test]
fn subspace_path_is_deterministic() {
    let lb = cotangent(&icosphere(4)).unwrap();
    let a = smallest_eigenpairs(&lb, &opts(30, Solver::Subspace)).unwrap();
    let b = smallest_eigenpairs(&lb, &opts(30, Solver::Subspace)).unwrap();
    assert_eq!(a.method, "subspace");
    assert_eq!(a, b);
}

#[test]
fn a_mesh_too_small_to_coarsen_is_solved_by_lanczos_without_a_warning() {
    // 642 vertices cannot hold a coarse level for 150 vectors.
    let lb = cotangent(&icosphere(3)).unwrap();
    let s = smallest_eigenpairs(&lb, &opts(100, Solver::Subspace)).unwrap();
    let l = smallest_eigenpairs(&lb, &opts(100, Solver::Lanczos)).unwrap();
    assert_eq!(s.method, "lanczos");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!(s, l);
}

#[test]
fn the_cache_key_names_locking_the_solver_and_the_default_filter() {
    let squared = EigenOptions {
        locking: false,
        power: 2,
        ..EigenOptions::default()
    };
    assert_eq!(
        squared.cache_key(),
        "vecs-f32|EigenOptions { k: 300, sigma: None, power: 2, tol: 1e-8, block_size: 0, \
         max_basis: 0, max_restarts: 100, seed: 0, dense_below: 1000 }"
    );
    let unlocked = EigenOptions {
        locking: false,
        ..EigenOptions::default()
    };
    assert_eq!(
        unlocked.cache_key(),
        "vecs-f32|EigenOptions { k: 300, sigma: None, power: 0, tol: 1e-8, block_size: 0, \
         max_basis: 0, max_restarts: 100, seed: 0, dense_below: 1000 }|filter: auto 4 1.4"
    );
    let lanczos = EigenOptions::default();
    assert_eq!(
        lanczos.cache_key(),
        unlocked.cache_key().replace("|filter", "|locking|filter")
    );
    let subspace = EigenOptions {
        solver: Solver::Subspace,
        ..EigenOptions::default()
    };
    assert_ne!(subspace.cache_key(), lanczos.cache_key());
}

#[test]
fn a_tolerance_the_subspace_path_cannot_reach_falls_back_to_lanczos_with_a_warning() {
    // 1e-15 is below the round-off floor of the true residual: the subspace iteration stalls
    // and block Lanczos takes over (and returns its best pairs, saying so).
    let lb = cotangent(&icosphere(4)).unwrap();
    let tight = EigenOptions {
        tol: 1e-15,
        ..opts(10, Solver::Subspace)
    };
    let p = smallest_eigenpairs(&lb, &tight).unwrap();
    assert_eq!(p.method, "lanczos");
    assert!(
        p.warnings
            .iter()
            .any(|w| w.contains("subspace iteration failed") && w.contains("block Lanczos")),
        "{:?}",
        p.warnings
    );
    let reference = smallest_eigenpairs(&lb, &opts(10, Solver::Lanczos)).unwrap();
    for (a, b) in p.values.iter().zip(&reference.values) {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    }
}
