//! All measures and PR curves (micro, macro and per class, in one `evaluate`) on a SHREC'15-sized
//! problem: a 1200 x 1200 random matrix, 50 classes of 24. Target: at most 50 ms on 2 cores.

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_eval::{evaluate, DistMatrix};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn bench(c: &mut Criterion) {
    let (classes, per) = (50, 24);
    let n = classes * per;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    // Shuffled labels, as SHREC orders its models; same-class pairs slightly closer so the
    // ranking is neither trivial nor pure noise.
    let mut class_of: Vec<usize> = (0..n).map(|i| i / per).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        class_of.swap(i, j);
    }
    let names: Vec<String> = (0..classes).map(|c| format!("c{c}")).collect();
    let mut data = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..i {
            let v: f64 = rng.random::<f64>()
                + if class_of[i] == class_of[j] {
                    -0.3
                } else {
                    0.0
                };
            data[i * n + j] = v;
            data[j * n + i] = v;
        }
    }
    let m = DistMatrix::new(n, data).expect("finite");
    c.bench_function("evaluate_1200x1200_50x24", |b| {
        b.iter(|| std::hint::black_box(evaluate(&m, &class_of, &names)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
