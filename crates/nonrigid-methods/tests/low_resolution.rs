//! FVF at low resolution. On real 252-vertex meshes FVF-SIHKS once fell to NN 0.39 while FVF-HKS
//! held 0.905: SI-HKS's log-time derivative and Fourier magnitudes were taken over every
//! eigenpair of so coarse a mesh, whose top half is discretisation noise. SI-HKS now uses the
//! lowest quarter of the pairs (`nonrigid_spectral::signatures::sihks`); this test keeps
//! FVF-SIHKS's nearest-neighbour rate within a margin of FVF-HKS's on synthetic models decimated
//! to about 250 vertices, with FVF's own operator (intrinsic Delaunay) and the cotangent one.

use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::perturb::resolution::to_vertex_count;
use nonrigid_methods::family::OperatorChoice;
use nonrigid_methods::fvf::{Fvf, FvfParams};
use nonrigid_methods::{Context, Family, ShapeSet};
use rand::SeedableRng;

/// Classes and models per class of the test benchmark.
const CLASSES: usize = 6;
const PER_CLASS: usize = 5;
/// The coarse resolution of the real benchmark that broke FVF-SIHKS.
const VERTICES: usize = 250;

/// Leave-one-out nearest-neighbour rate of a row-major `n x n` dissimilarity matrix (ties to
/// the lower index).
fn nearest_neighbour_rate(m: &[f64], labels: &[usize]) -> f64 {
    let n = labels.len();
    let hits = (0..n)
        .filter(|&i| {
            let nn = (0..n)
                .filter(|&j| j != i)
                .min_by(|&a, &b| m[i * n + a].total_cmp(&m[i * n + b]))
                .expect("more than one shape");
            labels[nn] == labels[i]
        })
        .count();
    hits as f64 / n as f64
}

#[test]
fn fvf_sihks_stays_near_fvf_hks_at_250_vertices() {
    let mut meshes = Vec::new();
    let mut labels = Vec::new();
    for class in 0..CLASSES {
        for member in 0..PER_CLASS {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(nonrigid_synth::model_seed(
                7,
                class * PER_CLASS + member,
            ));
            let model = nonrigid_synth::generate_model(class, member, false, 3000, &mut rng)
                .expect("synthetic model");
            let coarse = to_vertex_count(&model.mesh, VERTICES).expect("decimation");
            assert!(
                coarse.num_vertices().abs_diff(VERTICES) <= VERTICES / 10,
                "class {class} model {member}: {} vertices",
                coarse.num_vertices()
            );
            meshes.push(coarse);
            labels.push(class);
        }
    }
    let shapes = ShapeSet::new(meshes);
    let dir = tempfile::tempdir().unwrap();
    let cache = DiskCache::new(dir.path());
    let fvf = Fvf {
        params: FvfParams {
            max_training_points: 4000,
            gmm_max_iter: 20,
            ..FvfParams::default()
        },
    };
    // FVF's own operator (intrinsic Delaunay) and the cotangent one.
    for operator in [fvf.default_operator(), OperatorChoice::Auto] {
        let ctx = Context {
            operator,
            ..Context::plain(&cache, 0)
        };
        let runs = fvf.compute(&shapes, fvf.runs(), &ctx).unwrap();
        let nn = |name: &str| {
            let run = runs.iter().find(|r| r.name == name).expect(name);
            nearest_neighbour_rate(&run.matrix(), &labels)
        };
        let (hks, sihks, wks) = (nn("FVF-HKS"), nn("FVF-SIHKS"), nn("FVF-WKS"));
        eprintln!(
            "NN at {VERTICES} vertices, {operator}: FVF-HKS {hks:.3}, FVF-SIHKS {sihks:.3}, \
             FVF-WKS {wks:.3}"
        );
        // The descriptors must still separate these classes at all (chance is 1/6) ...
        assert!(hks >= 0.5, "{operator}: FVF-HKS NN {hks}");
        // ... and SI-HKS must not collapse the way it did on the real benchmark (0.39 against
        // 0.905).
        assert!(
            sihks >= hks - 0.15,
            "{operator}: FVF-SIHKS NN {sihks} is more than 0.15 below FVF-HKS's {hks}"
        );
    }
}
