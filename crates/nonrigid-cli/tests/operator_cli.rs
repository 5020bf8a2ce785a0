//! `--operator` through the binary: `intrinsic-delaunay` changes a spectral run's matrix on
//! meshes with non-Delaunay edges, `default` (the default) gives each run its own operator
//! (`auto` for ShapeDNA, intrinsic Delaunay for FVF), and a bad value is a clear error.

use nonrigid_mesh::primitives::grid;
use std::path::Path;
use std::process::Command;

mod common;
use common::TempDir;

fn nonrigid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nonrigid"))
}

/// 2 classes x 2 sheared grids (every diagonal non-Delaunay).
fn write_db(dir: &Path) {
    let mut cla = String::from("PSB 1\n2 4\n");
    for c in 0..2 {
        cla.push_str(&format!("\nclass{c} 0 2\n"));
        for k in 0..2 {
            let id = c * 2 + k;
            let mut m = grid(12, 12 + 4 * c, 1.0, 1.0 + c as f64);
            for p in &mut m.positions {
                p[0] += (1.5 + 0.3 * k as f64) * p[1];
            }
            nonrigid_mesh::io::write_mesh(&dir.join(format!("T{id}.off")), &m).unwrap();
            cla.push_str(&format!("{id}\n"));
        }
    }
    std::fs::write(dir.join("test.cla"), cla).unwrap();
}

/// The ShapeDNA matrix of `db` with `extra` arguments.
fn shape_dna(db: &Path, out: &Path, extra: &[&str]) -> String {
    run_matrix("ShapeDNA", db, out, extra)
}

/// The matrix of `run` on `db` with `extra` arguments.
fn run_matrix(run: &str, db: &Path, out: &Path, extra: &[&str]) -> String {
    let o = nonrigid()
        .args(["matrix", "--run", run, "--quiet", "--db"])
        .arg(db)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(out).unwrap()
}

#[test]
fn matrix_follows_the_operator() {
    let db = TempDir::new();
    let out = TempDir::new();
    write_db(db.path());
    let default = shape_dna(db.path(), &out.path().join("default.matrix"), &[]);
    let auto = shape_dna(
        db.path(),
        &out.path().join("auto.matrix"),
        &["--operator", "auto"],
    );
    let id = shape_dna(
        db.path(),
        &out.path().join("id.matrix"),
        &["--operator", "intrinsic-delaunay"],
    );
    assert_eq!(default, auto);
    assert_ne!(auto, id);
    assert_eq!(id.lines().count(), 4);
    assert!(id.lines().all(|l| l.split_whitespace().count() == 4));
    // FVF's own operator is intrinsic Delaunay.
    let fvf: Vec<String> = [
        &[][..],
        &["--operator", "intrinsic-delaunay"],
        &["--operator", "auto"],
    ]
    .iter()
    .enumerate()
    .map(|(i, extra)| {
        run_matrix(
            "FVF-HKS",
            db.path(),
            &out.path().join(format!("fvf{i}.matrix")),
            extra,
        )
    })
    .collect();
    assert_eq!(fvf[0], fvf[1]);
    assert_ne!(fvf[0], fvf[2]);
}

#[test]
fn a_bad_operator_is_a_clear_error() {
    for cmd in [
        &["matrix", "--run", "ShapeDNA", "--db", ".", "--out", "x"][..],
        &["track", "--db", "."][..],
        &["describe", "--run", "ShapeDNA", "x.off"][..],
        &["robustness", "--kind", "noise", "--levels", "0.01"][..],
        &["index", "build", "--db", ".", "--out", "x"][..],
    ] {
        let o = nonrigid()
            .args(cmd)
            .args(["--operator", "cotan"])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{cmd:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("'cotan'") && err.contains("auto, intrinsic-delaunay"),
            "{cmd:?}: {err}"
        );
    }
}
