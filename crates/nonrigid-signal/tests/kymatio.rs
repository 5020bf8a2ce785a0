//! The scattering transform against Kymatio 0.3 (an independent implementation in Python), run
//! through `tests/kymatio_reference.py` with the interpreter named by `NONRIGID_TEST_PYTHON`.
//! Without the variable the test says so and passes, except in CI (`CI=true`), where it fails.

use nonrigid_signal::{Scattering1d, ScatteringOptions};
use std::process::Command;

/// The test signal of `kymatio_reference.py` (two tones, a chirp and a bump).
fn test_signal(n: usize) -> Vec<f64> {
    use std::f64::consts::PI;
    (0..n)
        .map(|i| {
            let t = i as f64;
            let nf = n as f64;
            (2.0 * PI * 0.013 * t).sin()
                + 0.5 * (2.0 * PI * 0.11 * t + 0.3).cos()
                + 0.3 * (2.0 * PI * (0.001 * t + 0.1 * t * t / nf)).sin()
                + 0.8 * (-((t - nf / 3.0) / 40.0).powi(2)).exp()
        })
        .collect()
}

/// The reference JSON, or `None` when no Python was configured outside CI.
fn reference() -> Option<serde_json::Value> {
    let python = match std::env::var("NONRIGID_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => p,
        _ => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true but NONRIGID_TEST_PYTHON is not set"
            );
            eprintln!("NONRIGID_TEST_PYTHON not set: skipping the Kymatio comparison");
            return None;
        }
    };
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/kymatio_reference.py");
    let out = Command::new(&python)
        .arg(script)
        .output()
        .unwrap_or_else(|e| panic!("could not run {python} {script}: {e}"));
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("reference output is JSON"))
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn usize_of(v: &serde_json::Value, key: &str) -> usize {
    v[key].as_u64().unwrap_or_else(|| panic!("{key}")) as usize
}

#[test]
fn scattering_matches_kymatio() {
    let Some(configs) = reference() else { return };
    for config in configs.as_array().expect("list of configurations") {
        let n = usize_of(config, "n");
        let options = ScatteringOptions {
            j: usize_of(config, "j"),
            q1: usize_of(config, "q1"),
            q2: usize_of(config, "q2"),
            t: usize_of(config, "t"),
            max_order: 2,
            oversampling: usize_of(config, "oversampling"),
        };
        let name = format!("N = {n}, {options:?}");
        let transform = Scattering1d::new(n, options).unwrap();
        assert_eq!(
            transform.padded_len(),
            usize_of(config, "padded_len"),
            "{name}"
        );

        // The filter bank: same frequencies, bandwidths and subsampling exponents.
        let bank = transform.filter_bank();
        for (ours, theirs) in [(&bank.psi1, &config["psi1"]), (&bank.psi2, &config["psi2"])] {
            let theirs = theirs.as_array().unwrap();
            assert_eq!(ours.len(), theirs.len(), "{name}: number of wavelets");
            for (o, t) in ours.iter().zip(theirs) {
                let t = floats(t);
                assert!(
                    (o.spec.xi - t[0]).abs() <= 1e-12 * t[0].abs().max(1e-3),
                    "{name}"
                );
                assert!((o.spec.sigma - t[1]).abs() <= 1e-12 * t[1], "{name}");
                assert_eq!(o.spec.j, t[2] as usize, "{name}");
            }
        }
        assert!((bank.phi.spec.sigma - config["phi_sigma"].as_f64().unwrap()).abs() < 1e-15);

        let ours = transform.transform(&test_signal(n)).unwrap();
        let frames = usize_of(config, "frames");
        assert_eq!(ours.paths.len(), usize_of(config, "paths"), "{name}: paths");
        assert_eq!(ours.frames, frames, "{name}: frames");
        let theirs = floats(&config["coefficients"]);
        assert_eq!(theirs.len(), ours.values.len());
        let mut worst = [0.0f64; 3];
        for (p, path) in ours.paths.iter().enumerate() {
            let a = ours.path(p);
            let b = &theirs[p * frames..(p + 1) * frames];
            let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, y) in a.iter().zip(b) {
                // Relative to the coefficient, or to its path's peak for values near zero (the
                // reference itself carries rounding of order 1e-16 of the peak there).
                let rel = (x - y).abs() / y.abs().max(1e-6 * scale).max(1e-300);
                worst[path.order()] = worst[path.order()].max(rel);
            }
        }
        eprintln!("{name}: worst relative difference by order {worst:?}");
        assert!(worst[0] < 1e-3 && worst[1] < 1e-3, "{name}: {worst:?}");
        assert!(worst[2] < 1e-3, "{name}: second order {worst:?}");
    }
}
