//! Times `evaluate` on the benchmark's 1200 x 1200, 50 x 24 problem in CPU time (user + system
//! of this process) as well as wall time, so a figure can be read on a machine that other jobs
//! share: `RAYON_NUM_THREADS=1 cargo run --release -p nonrigid-eval --example eval_timing`.

use nonrigid_eval::{evaluate, DistMatrix};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn cpu_seconds() -> f64 {
    // /proc/self/stat fields 14 and 15: utime and stime in clock ticks (100 per second on Linux).
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let t = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (t(11) + t(12)) / 100.0
}

fn main() {
    let (classes, per) = (50, 24);
    let n = classes * per;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut class_of: Vec<usize> = (0..n).map(|i| i / per).collect();
    for i in (1..n).rev() {
        let j = rng.random_range(0..=i);
        class_of.swap(i, j);
    }
    let names: Vec<String> = (0..classes).map(|c| format!("c{c}")).collect();
    let data: Vec<f64> = (0..n * n).map(|_| rng.random::<f64>()).collect();
    let m = DistMatrix::new(n, data).expect("finite");
    let reps = 30;
    let (c0, w0) = (cpu_seconds(), Instant::now());
    let mut ft = 0.0;
    for _ in 0..reps {
        ft += evaluate(&m, &class_of, &names).micro.map_or(0.0, |x| x.ft);
    }
    let (c1, w1) = (cpu_seconds(), w0.elapsed().as_secs_f64());
    println!(
        "evaluate {n}x{n}: {:.1} ms wall, {:.1} ms CPU per call (threads: {}; ft {:.4})",
        w1 / reps as f64 * 1e3,
        (c1 - c0) / reps as f64 * 1e3,
        rayon::current_num_threads(),
        ft / reps as f64
    );
}
