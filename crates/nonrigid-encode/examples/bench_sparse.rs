//! Times elastic-net coding (`Dictionary::encode`) of 4,096 smooth 32-point curves against
//! coherent dictionaries of 256 and 1024 unit atoms of the same kind, the shape of
//! SPH_SparseCoding's per-shape work: `cargo run --release -p nonrigid-encode --example bench_sparse`.

use nonrigid_encode::sparse::{kkt_violation, Dictionary, SparseParams};
use nonrigid_encode::Features;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn smooth_curves(n: usize, seed: u64) -> Features {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Vec::with_capacity(n * 32);
    for _ in 0..n {
        let (c, s) = (rng.random::<f64>(), 2.0 + 20.0 * rng.random::<f64>());
        data.extend((0..32).map(|t| {
            let x = t as f64 / 31.0;
            (1.0 / (1.0 + (-(x - c) * s).exp())) as f32
        }));
    }
    Features::new(data, 32).unwrap()
}

fn main() {
    let x = smooth_curves(4096, 2);
    for atoms in [256, 1024] {
        let dict = Dictionary::new(smooth_curves(atoms, 1)).unwrap();
        let t = Instant::now();
        let codes = dict.encode(&x, &SparseParams::default()).unwrap();
        let nnz = codes.data.iter().filter(|v| **v != 0.0).count();
        let p = SparseParams::default();
        let atoms64: Vec<f64> = dict.atoms.data.iter().map(|&v| v as f64).collect();
        let worst = (0..64)
            .map(|i| {
                let y: Vec<f64> = x.row(i).iter().map(|&v| v as f64).collect();
                let a: Vec<f64> = codes.row(i).iter().map(|&v| v as f64).collect();
                kkt_violation(&atoms64, &y, &a, &p)
            })
            .fold(0.0, f64::max);
        println!(
            "{atoms} atoms: {:.3} s for {} rows, {:.1} non-zeros per row, largest KKT violation {:.2e} (64 rows)",
            t.elapsed().as_secs_f64(),
            x.rows(),
            nnz as f64 / x.rows() as f64,
            worst
        );
    }
}
