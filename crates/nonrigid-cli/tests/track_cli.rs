//! `nonrigid runs|track|describe|matrix` through the binary: outputs, exit codes, messages.

use nonrigid_mesh::primitives::{icosphere, torus};
use std::path::Path;
use std::process::Command;

mod common;
use common::TempDir;

fn nonrigid() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nonrigid"))
}

/// 2 classes x 3 small meshes.
fn write_db(dir: &Path) {
    let bases = [icosphere(2), torus(1.0, 0.3, 16, 8)];
    let mut cla = String::from("PSB 1\n2 6\n");
    for (c, base) in bases.iter().enumerate() {
        cla.push_str(&format!("\nclass{c} 0 3\n"));
        for k in 0..3 {
            let id = c * 3 + k;
            let mut m = base.clone();
            for p in &mut m.positions {
                p[0] *= 1.0 + 0.05 * k as f64;
            }
            nonrigid_mesh::io::write_mesh(&dir.join(format!("T{id}.off")), &m).unwrap();
            cla.push_str(&format!("{id}\n"));
        }
    }
    std::fs::write(dir.join("test.cla"), cla).unwrap();
}

#[test]
fn runs_lists_all_paper_runs_and_baselines() {
    let o = nonrigid().arg("runs").output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    // Header + 37 paper runs + 2 baselines.
    assert_eq!(text.lines().count(), 40, "{text}");
    let snu = text.lines().find(|l| l.starts_with("SNU_1 ")).unwrap();
    assert!(snu.contains("implemented") && snu.contains("5.1"));
    // Every run of Table 1 now has a family.
    assert!(!text.contains("not yet"), "{text}");
    assert!(text
        .lines()
        .any(|l| l.starts_with("SID-1 ") && l.contains("implemented")));
    assert!(text.lines().any(|l| l.starts_with("HAPT_run1 ")
        && l.contains("implemented")
        && !l.contains("not yet")));
    assert!(text
        .lines()
        .any(|l| l.starts_with("D2 ") && l.contains("baseline")));
}

#[test]
fn track_matrix_and_describe() {
    let db = TempDir::new();
    let out = TempDir::new();
    write_db(db.path());
    let o = nonrigid()
        .args([
            "track", "--runs", "SNU_2,D2", "--quiet", "--jobs", "2", "--db",
        ])
        .arg(db.path())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "SNU_2.matrix",
        "D2.matrix",
        "report.html",
        "table.md",
        "results.json",
    ] {
        assert!(out.path().join(f).is_file(), "{f} missing");
    }
    let m = std::fs::read_to_string(out.path().join("D2.matrix")).unwrap();
    assert_eq!(m.lines().count(), 6);
    assert!(m.lines().all(|l| l.split_whitespace().count() == 6));

    // `matrix` gives the same matrix as the track (same seed, same run).
    let single = out.path().join("single.matrix");
    let o = nonrigid()
        .args(["matrix", "--run", "D2", "--quiet", "--db"])
        .arg(db.path())
        .arg("--out")
        .arg(&single)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(&single).unwrap(), m);

    // `describe` writes one .npy per mesh.
    let desc = out.path().join("desc");
    let o = nonrigid()
        .args(["describe", "--run", "SNU_1", "--quiet", "--out"])
        .arg(&desc)
        .arg(db.path().join("T0.off"))
        .arg(db.path().join("T4.off"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(desc.join("T0.npy")).unwrap();
    assert!(bytes.starts_with(b"\x93NUMPY"));
    assert!(desc.join("T4.npy").is_file());

    // `describe --verbose` prints EDBCF's SMACOF stress trace, which never increases.
    let o = nonrigid()
        .args([
            "describe",
            "--run",
            "EDBCF_NW",
            "--quiet",
            "--verbose",
            "--out",
        ])
        .arg(&desc)
        .arg(db.path().join("T0.off"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("SMACOF stress"))
        .unwrap_or_else(|| panic!("no stress trace in {text}"));
    let trace: Vec<f64> = line
        .split("SMACOF stress ")
        .nth(1)
        .unwrap()
        .split(" (")
        .next()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(trace.len() >= 2, "{line}");
    assert!(
        trace.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-9)),
        "{line}"
    );
}

#[test]
fn corrupt_mesh_exits_2_naming_the_file() {
    let db = TempDir::new();
    let out = TempDir::new();
    write_db(db.path());
    std::fs::write(db.path().join("T2.off"), "OFF\n4 2 0\n0 0 0\n").unwrap();
    let o = nonrigid()
        .args(["track", "--runs", "D2", "--quiet", "--db"])
        .arg(db.path())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.starts_with("error: ") && err.contains("T2.off"),
        "{err}"
    );
    let o = nonrigid()
        .args(["track", "--runs", "D2", "--quiet", "--skip-bad", "--db"])
        .arg(db.path())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let unknown = nonrigid()
        .args(["track", "--runs", "Nope", "--quiet", "--db"])
        .arg(db.path())
        .output()
        .unwrap();
    assert_eq!(unknown.status.code(), Some(2));
}
