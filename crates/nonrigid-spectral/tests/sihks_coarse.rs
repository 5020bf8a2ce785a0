//! SI-HKS on coarse meshes: it keeps the lowest `min(k, n / 4)` pairs, so a full discrete
//! spectrum (k = n) no longer lets the mesh's smallest triangles set its time grid.

use nonrigid_mesh::primitives::icosphere;
use nonrigid_mesh::TriMesh;
use nonrigid_spectral::eigen::{smallest_eigenpairs, EigenOptions, EigenPairs};
use nonrigid_spectral::laplacian::cotangent;
use nonrigid_spectral::signatures::*;

fn pairs_of(mesh: &TriMesh, k: usize) -> EigenPairs {
    smallest_eigenpairs(&cotangent(mesh).unwrap(), &EigenOptions::with_k(k)).unwrap()
}

/// An icosphere(2) (162 vertices) stretched into an ellipsoid, with vertex 0 pulled most of the
/// way towards a neighbour when `needle`: a few tiny triangles, the kind decimation leaves.
fn coarse(needle: bool) -> TriMesh {
    let mut m = icosphere(2);
    for p in &mut m.positions {
        *p = [1.6 * p[0], p[1], 0.7 * p[2]];
    }
    if needle {
        let nb = m
            .triangles
            .iter()
            .find(|f| f.contains(&0))
            .map(|f| if f[0] != 0 { f[0] } else { f[1] })
            .unwrap() as usize;
        let (a, b) = (m.positions[0], m.positions[nb]);
        m.positions[0] = [0, 1, 2].map(|i| a[i] + 0.97 * (b[i] - a[i]));
    }
    m
}

#[test]
fn pair_count_is_a_quarter_of_the_vertices_at_most() {
    assert_eq!(sihks_pair_count(254, 254), 63);
    assert_eq!(sihks_pair_count(3000, 300), 300);
    assert_eq!(sihks_pair_count(1200, 300), 300);
    assert_eq!(sihks_pair_count(1199, 300), 299);
    assert_eq!(sihks_pair_count(5, 5), 2);
}

#[test]
fn coarse_full_spectrum_uses_the_lowest_quarter() {
    let m = coarse(false);
    let full = pairs_of(&m, 162);
    assert_eq!(full.k(), 162);
    let mut cut = full.clone();
    cut.truncate(40);
    let p = SihksParams::default();
    assert_eq!(sihks(&full, &p).unwrap(), sihks(&cut, &p).unwrap());
    // Below the cap nothing changes: SI-HKS is the DFT of the HKS of every pair.
    let few = pairs_of(&m, 30);
    let h = hks(&few, &HksParams::default()).unwrap();
    assert_eq!(sihks(&few, &p).unwrap(), sihks_from_hks(&h, 100, 6));
}

/// Relative L2 change of the SI-HKS over the vertices away from the needle.
fn change(a: &[f64], b: &[f64], skip: &[usize]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for v in 0..a.len() / 6 {
        if skip.contains(&v) {
            continue;
        }
        for c in 0..6 {
            num += (a[v * 6 + c] - b[v * 6 + c]).powi(2);
            den += a[v * 6 + c].powi(2);
        }
    }
    (num / den).sqrt()
}

#[test]
fn a_few_tiny_triangles_barely_move_the_coarse_sihks() {
    let (clean, needled) = (coarse(false), coarse(true));
    let near: Vec<usize> = (0..clean.num_vertices())
        .filter(|&v| {
            let (a, b) = (clean.positions[0], clean.positions[v]);
            (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt() < 0.6
        })
        .collect();
    let (a, b) = (pairs_of(&clean, 162), pairs_of(&needled, 162));
    // The needle sets the top of the full spectrum.
    assert!(
        b.values[161] > 2.0 * a.values[161],
        "{} {}",
        b.values[161],
        a.values[161]
    );
    let p = SihksParams::default();
    let capped = change(&sihks(&a, &p).unwrap(), &sihks(&b, &p).unwrap(), &near);
    // The same with every pair (the HKS grid from lambda_162): the DFT of the log-derivative.
    let all = |x: &EigenPairs| sihks_from_hks(&hks(x, &HksParams::default()).unwrap(), 100, 6);
    let uncapped = change(&all(&a), &all(&b), &near);
    eprintln!("relative change away from the needle: capped {capped:.4}, all pairs {uncapped:.4}");
    assert!(capped < 0.05, "capped SI-HKS moved by {capped}");
    assert!(
        uncapped > 2.0 * capped,
        "all pairs {uncapped}, capped {capped}"
    );
}
