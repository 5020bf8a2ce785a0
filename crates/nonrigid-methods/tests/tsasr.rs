//! TSASR through the family interface: invariance of the descriptors to a similarity transform
//! (with and without a degenerate Fiedler eigenspace), and the runs' dissimilarities.

use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::{primitives, TriMesh};
use nonrigid_methods::tsasr::{fiedler_vector, mesh_signal, Tsasr, TsasrParams, RUNS};
use nonrigid_methods::{Context, Family, ShapeSet};
use std::sync::OnceLock;

/// Rotation about (1, 2, 3) by 0.7 rad, scale 1.7, translation (3, -1, 2).
fn moved(mesh: &TriMesh) -> TriMesh {
    let axis = [1.0f64, 2.0, 3.0];
    let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let [x, y, z] = axis.map(|a| a / len);
    let (s, c) = 0.7f64.sin_cos();
    let t = 1.0 - c;
    let r = [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ];
    let positions = mesh
        .positions
        .iter()
        .map(|p| {
            let q: Vec<f64> = (0..3)
                .map(|i| 1.7 * (r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2]))
                .collect();
            [q[0] + 3.0, q[1] - 1.0, q[2] + 2.0]
        })
        .collect();
    TriMesh::new(positions, mesh.triangles.clone()).unwrap()
}

/// An icosphere stretched into an ellipsoid with a bump: distinct low eigenvalues.
fn lumpy(subdivisions: u32) -> TriMesh {
    let sphere = primitives::icosphere(subdivisions);
    let positions = sphere
        .positions
        .iter()
        .map(|p| {
            let bump = 1.0 + 0.3 * (-((p[0] - 0.6).powi(2) + (p[1] - 0.5).powi(2)) * 8.0).exp();
            [p[0] * 2.2 * bump, p[1] * 1.3 * bump, p[2] * bump]
        })
        .collect();
    TriMesh::new(positions, sphere.triangles.clone()).unwrap()
}

/// One family for the whole test binary, so its filter banks are built once.
fn family() -> &'static Tsasr {
    static FAMILY: OnceLock<Tsasr> = OnceLock::new();
    FAMILY.get_or_init(Tsasr::default)
}

fn describe(mesh: &TriMesh) -> Vec<Vec<f32>> {
    let family = family();
    let cache = DiskCache::disabled();
    let ctx = Context::plain(&cache, 1);
    let set = ShapeSet::new(vec![mesh.clone()]);
    let model = family.fit(&set, &RUNS, &ctx).unwrap();
    family
        .describe(&model, mesh, &set.hashes[0], &ctx)
        .unwrap()
        .descriptors
}

#[test]
fn descriptors_are_invariant_to_a_similarity_transform() {
    let family = family();
    let cache = DiskCache::disabled();
    let ctx = Context::plain(&cache, 1);
    let model = family.fit(&ShapeSet::default(), &RUNS, &ctx).unwrap();
    let mesh = lumpy(3);
    let (a, b) = (describe(&mesh), describe(&moved(&mesh)));
    assert_eq!(a.len(), 3);
    for (run, (da, db)) in RUNS.iter().zip(a.iter().zip(&b)) {
        let d = family.dissimilarity(&model, run).unwrap();
        assert!(d(da, db) < 1e-6, "{run}: {}", d(da, db));
        assert!(d(da, da) < 1e-9, "{run}: self {}", d(da, da));
    }
    // A different shape is farther.
    let other = describe(&lumpy(2));
    let d = family.dissimilarity(&model, RUNS[2]).unwrap();
    assert!(d(&a[2], &other[2]) > 1e-3);
    assert!((d(&a[2], &other[2]) - d(&other[2], &a[2])).abs() < 1e-12);
}

#[test]
fn a_sphere_has_a_degenerate_fiedler_space_and_a_basis_independent_ordering() {
    // The sphere's first nonzero eigenvalue has multiplicity 3, and a small dent splits it by
    // less than the 5% gap: the solver's eigenvectors are then an arbitrary basis of the
    // (near-)eigenspace (another seed, another rotation of the mesh), but the projection of the
    // surface variation onto it is not.
    let params = TsasrParams::default();
    let sphere = primitives::icosphere(2);
    let dented = TriMesh::new(
        sphere
            .positions
            .iter()
            .map(|p| {
                let r = 1.0 - 0.04 * (-((p[0] - 0.5).powi(2) + (p[1] - 0.6).powi(2)) * 6.0).exp();
                [p[0] * r, p[1] * r, p[2] * r]
            })
            .collect(),
        sphere.triangles.clone(),
    )
    .unwrap();
    let ordering =
        fiedler_vector(&dented, &vec![0.0; dented.num_vertices()], 0.05, 1e-8, 0).unwrap();
    assert_eq!(ordering.cluster, 3, "{:?}", ordering.lambdas);
    let (s1, _) = mesh_signal(&dented, &params, 1).unwrap();
    let (s2, warnings) = mesh_signal(&moved(&dented), &params, 2).unwrap();
    assert!(
        warnings.iter().any(|w| w.contains("near-degenerate")),
        "{warnings:?}"
    );
    let max_diff = s1
        .iter()
        .zip(&s2)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let range = s1.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - s1.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(range > 0.0);
    assert!(
        max_diff < 1e-6 * range.max(1e-12) + 1e-9,
        "{max_diff} of {range}"
    );
    // With no variation to project, the first eigenvector is used (and said so).
    assert!(ordering.warnings.iter().any(|w| w.contains("orthogonal")));
}

#[test]
fn bad_meshes_are_errors_not_panics() {
    let family = family();
    let cache = DiskCache::disabled();
    let ctx = Context::plain(&cache, 0);
    let model = family
        .fit(&ShapeSet::default(), &["TSASR512"], &ctx)
        .unwrap();
    let mut mesh = primitives::tetrahedron();
    mesh.positions[2][1] = f64::NAN;
    assert!(family.describe(&model, &mesh, "x", &ctx).is_err());
    assert!(family
        .fit(&ShapeSet::default(), &["TSASR2048"], &ctx)
        .is_err());
    // Only the wanted run is described.
    let ok = family.describe(&model, &lumpy(1), "y", &ctx).unwrap();
    assert_eq!(ok.descriptors.len(), 1);
}
