//! `nonrigid bench spectrum` through the binary: without scipy it times our solver and says the
//! reference was skipped; with the interpreter `NONRIGID_TEST_PYTHON` names (required in CI) it
//! runs scipy's `eigsh` on the same operator and the two spectra agree; `--threads` gives a row
//! per thread count and each solver's fastest; a bad mesh, `--k 0` or `--threads 0` is a clear
//! error before anything is timed.

use nonrigid_mesh::primitives::torus;
use std::path::Path;
use std::process::Command;

mod common;
use common::TempDir;

fn nonrigid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nonrigid"))
}

/// A slightly irregular torus (no repeated eigenvalues) of 24 x 12 vertices, written to
/// `torus.off` in `dir`; its path.
fn torus_in(dir: &TempDir) -> std::path::PathBuf {
    let path = dir.path().join("torus.off");
    let mut m = torus(1.0, 0.4, 24, 12);
    for (i, p) in m.positions.iter_mut().enumerate() {
        p[0] *= 1.15;
        p[2] *= 0.9 + 0.1 * p[1];
        p[1] += 0.01 * ((i * 7919 % 97) as f64 / 97.0 - 0.5);
    }
    nonrigid_mesh::io::write_mesh(&path, &m).unwrap();
    path
}

/// `nonrigid bench spectrum MESH ARGS... --json JSON`, which must succeed; its stdout.
fn bench_ok(mesh: &Path, args: &[&str], json: &Path) -> String {
    let out = nonrigid()
        .args(["bench", "spectrum"])
        .arg(mesh)
        .args(args)
        .arg("--json")
        .arg(json)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// `nonrigid bench spectrum ARGS...`, which must fail: its exit code, stdout and stderr.
fn bench_fails<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (Option<i32>, String, String) {
    let out = nonrigid()
        .args(["bench", "spectrum"])
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json_of(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn without_scipy_it_times_our_solver_and_says_the_reference_was_skipped() {
    let dir = TempDir::new();
    let mesh = torus_in(&dir);
    let json = dir.path().join("bench.json");
    let stdout = bench_ok(
        &mesh,
        &["--k", "10,30", "--python", "/nonexistent/python3"],
        &json,
    );
    assert!(stdout.contains("scipy reference skipped"), "{stdout}");
    let report = json_of(&json);
    let rows = report["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, k) in rows.iter().zip([10, 30]) {
        assert_eq!(row["k"], k);
        assert_eq!(row["vertices"], 288);
        assert_eq!(row["operator"], "cotangent");
        assert_eq!(row["converged"], k);
        assert!(row["nonrigid_seconds"].as_f64().unwrap() > 0.0);
        assert!(row["max_residual"].as_f64().unwrap() <= 1e-8);
        assert!(row["scipy_seconds"].is_null() && row["ratio"].is_null());
    }
    assert!(report["scipy_skipped"]
        .as_str()
        .unwrap()
        .contains("/nonexistent/python3"));
}

#[test]
fn each_thread_count_gets_a_row_and_the_fastest_of_each_solver_is_reported() {
    let dir = TempDir::new();
    let mesh = torus_in(&dir);
    let json = dir.path().join("bench.json");
    let stdout = bench_ok(
        &mesh,
        &["--k", "10,20", "--threads", "1,2", "--no-scipy"],
        &json,
    );
    assert!(stdout.contains("on 1 and 2 threads"), "{stdout}");
    let report = json_of(&json);
    assert_eq!(report["threads"], serde_json::json!([1, 2]));
    let rows = report["rows"].as_array().unwrap();
    let keys: Vec<(u64, u64)> = rows
        .iter()
        .map(|r| (r["k"].as_u64().unwrap(), r["threads"].as_u64().unwrap()))
        .collect();
    assert_eq!(keys, [(10, 1), (10, 2), (20, 1), (20, 2)]);
    let best = report["best"].as_array().unwrap();
    assert_eq!(best.len(), 2);
    for (b, pair) in best.iter().zip(rows.chunks(2)) {
        let fastest = pair
            .iter()
            .min_by(|x, y| {
                let s = |r: &serde_json::Value| r["nonrigid_seconds"].as_f64().unwrap();
                s(x).total_cmp(&s(y))
            })
            .unwrap();
        assert_eq!(b["k"], pair[0]["k"]);
        assert_eq!(b["nonrigid_seconds"], fastest["nonrigid_seconds"]);
        assert_eq!(b["nonrigid_threads"], fastest["threads"]);
        assert!(b["scipy_seconds"].is_null() && b["ratio"].is_null());
        // The same pairs whatever the thread count.
        assert_eq!(pair[0]["max_residual"], pair[1]["max_residual"]);
    }
    assert_eq!(stdout.matches("best: nonrigid").count(), 2, "{stdout}");
    // A zero count is a clear error.
    let mesh = mesh.to_str().unwrap();
    let (code, _, stderr) = bench_fails(&[mesh, "--threads", "1,0", "--no-scipy"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("--threads"));
}

#[test]
fn with_scipy_both_solvers_run_on_the_same_operator_and_agree() {
    let python = match std::env::var("NONRIGID_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => p,
        _ => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true but NONRIGID_TEST_PYTHON is not set"
            );
            eprintln!("NONRIGID_TEST_PYTHON not set: skipping the scipy comparison");
            return;
        }
    };
    let dir = TempDir::new();
    let mesh = torus_in(&dir);
    let json = dir.path().join("bench.json");
    let stdout = bench_ok(
        &mesh,
        &[
            "--k",
            "40",
            "--repeat",
            "2",
            "--threads",
            "1,2",
            "--python",
            &python,
        ],
        &json,
    );
    let report = json_of(&json);
    assert!(
        report["scipy"].as_str().unwrap().starts_with('1'),
        "{report}"
    );
    let rows = report["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        let (ours, theirs) = (
            row["nonrigid_seconds"].as_f64().unwrap(),
            row["scipy_seconds"].as_f64().unwrap(),
        );
        assert!(theirs > 0.0);
        assert!((row["ratio"].as_f64().unwrap() - theirs / ours).abs() < 1e-9 * theirs / ours);
        let diff = row["max_rel_diff"].as_f64().unwrap();
        assert!(diff <= 1e-6, "eigenvalues differ from scipy's by {diff:e}");
        assert!(stdout.contains(&format!("{diff:.2e}")), "{stdout}");
    }
    // Each solver's fastest count, and the ratio of those two times.
    let best = &report["best"][0];
    let s = |r: &serde_json::Value, key: &str| r[key].as_f64().unwrap();
    let fastest_scipy = rows
        .iter()
        .map(|r| s(r, "scipy_seconds"))
        .fold(f64::INFINITY, f64::min);
    assert_eq!(s(best, "scipy_seconds"), fastest_scipy);
    let ratio = fastest_scipy / s(best, "nonrigid_seconds");
    assert!((s(best, "ratio") - ratio).abs() < 1e-9 * ratio);
}

#[test]
fn a_bad_mesh_or_k_zero_is_a_clear_error_before_any_timing() {
    let dir = TempDir::new();
    let good = torus_in(&dir);
    let bad = dir.path().join("broken.off");
    std::fs::write(&bad, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    let (good, bad) = (good.to_str().unwrap(), bad.to_str().unwrap());
    let (code, stdout, stderr) = bench_fails(&[good, bad, "--no-scipy"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("broken.off"), "{stderr}");
    assert!(
        !stdout.contains("torus.off"),
        "nothing is timed before every mesh is read"
    );
    let (code, _, stderr) = bench_fails(&[good, "--k", "0", "--no-scipy"]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("--k"));
}
