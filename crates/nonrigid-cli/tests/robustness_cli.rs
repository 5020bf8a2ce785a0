//! `nonrigid perturb`, `nonrigid robustness`, `nonrigid mesh watertight` and
//! `nonrigid track --watertight` through the binary, on tiny databases.

use nonrigid_mesh::check::check;
use nonrigid_mesh::io::{read_mesh, write_mesh};
use nonrigid_mesh::primitives::{icosphere, torus};
use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::TempDir;

fn nonrigid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nonrigid"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// 2 classes x 3 small meshes, SHREC layout.
fn write_db(dir: &Path) {
    let bases = [icosphere(2), torus(1.0, 0.35, 16, 8)];
    let mut cla = String::from("PSB 1\n2 6\n");
    for (c, base) in bases.iter().enumerate() {
        cla.push_str(&format!("\nclass{c} 0 3\n"));
        for k in 0..3 {
            let id = c * 3 + k;
            let mut m = base.clone();
            for p in &mut m.positions {
                p[0] *= 1.0 + 0.05 * k as f64;
            }
            write_mesh(&dir.join(format!("T{id}.off")), &m).unwrap();
            cla.push_str(&format!("{id}\n"));
        }
    }
    std::fs::write(dir.join("test.cla"), cla).unwrap();
}

#[test]
fn perturb_keeps_names_and_cla_and_is_deterministic() {
    let db = TempDir::new();
    let (a, b) = (TempDir::new(), TempDir::new());
    write_db(db.path());
    for out in [&a, &b] {
        ok(&nonrigid(&[
            "perturb",
            "--db",
            s(db.path()),
            "--out",
            s(out.path()),
            "--kind",
            "decimate",
            "--level",
            "0.5",
            "--quiet",
        ]));
    }
    assert_eq!(
        std::fs::read(db.path().join("test.cla")).unwrap(),
        std::fs::read(a.path().join("test.cla")).unwrap()
    );
    for id in 0..6 {
        let name = format!("T{id}.off");
        let src = read_mesh(&db.path().join(&name)).unwrap();
        let got = read_mesh(&a.path().join(&name)).unwrap();
        assert_eq!(got.num_faces(), src.num_faces() / 2, "{name}");
        assert!(check(&got).watertight);
        assert_eq!(
            std::fs::read(a.path().join(&name)).unwrap(),
            std::fs::read(b.path().join(&name)).unwrap()
        );
    }
    // Noise with another seed gives other bytes; with the same seed the same.
    let c = TempDir::new();
    let d = TempDir::new();
    for (out, seed) in [(&c, "1"), (&d, "2")] {
        ok(&nonrigid(&[
            "perturb",
            "--db",
            s(db.path()),
            "--out",
            s(out.path()),
            "--kind",
            "noise",
            "--level",
            "0.01",
            "--seed",
            seed,
            "--quiet",
        ]));
    }
    assert_ne!(
        std::fs::read(c.path().join("T0.off")).unwrap(),
        std::fs::read(d.path().join("T0.off")).unwrap()
    );
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(c.path().join("perturb.json")).unwrap())
            .unwrap();
    assert_eq!(rec["kind"], "noise");
    assert_eq!(rec["written"], 6);
}

#[test]
fn a_bad_mesh_is_named_and_the_others_are_written() {
    let db = TempDir::new();
    let out = TempDir::new();
    write_db(db.path());
    std::fs::write(db.path().join("T6.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n").unwrap();
    let o = nonrigid(&[
        "perturb",
        "--db",
        s(db.path()),
        "--out",
        s(out.path()),
        "--kind",
        "holes",
        "--level",
        "2",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("T6.off") && err.contains("not written"),
        "{err}"
    );
    assert!(!out.path().join("T6.off").exists());
    for id in 0..6 {
        let m = read_mesh(&out.path().join(format!("T{id}.off"))).unwrap();
        assert_eq!(check(&m).boundary_loops, 2);
    }
    // Wrong kinds and levels are refused before anything is written.
    let o = nonrigid(&[
        "perturb",
        "--db",
        s(db.path()),
        "--out",
        s(out.path()),
        "--kind",
        "blur",
        "--level",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown perturbation 'blur'"));
}

#[test]
fn watertight_closes_a_holed_flipped_soup() {
    let dir = TempDir::new();
    let mut m = icosphere(2);
    m.triangles.retain(|t| t[0] % 11 != 0);
    for t in m.triangles.iter_mut().step_by(13) {
        t.swap(1, 2);
    }
    let extra = torus(0.3, 0.1, 8, 6);
    let off = m.positions.len() as u32;
    m.positions.extend(&extra.positions);
    m.triangles
        .extend(extra.triangles.iter().map(|t| t.map(|v| v + off)));
    assert!(!check(&m).watertight);
    let (input, output) = (dir.path().join("soup.off"), dir.path().join("fixed.ply"));
    write_mesh(&input, &m).unwrap();
    let o = nonrigid(&[
        "mesh",
        "watertight",
        s(&input),
        s(&output),
        "--resolution",
        "24",
    ]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("watertight: yes"));
    let info = nonrigid(&["mesh", "info", "--json", s(&output)]);
    ok(&info);
    let j: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(j[0]["watertight"], true);
    assert_eq!(j[0]["components"], 1);
    let fixed = read_mesh(&output).unwrap();
    // Within two voxels (2 x 2/24) of the sphere.
    let sphere = icosphere(2);
    assert!(nonrigid_mesh::distance::hausdorff(&fixed, &sphere, 2000, 0) < 2.0 * 2.0 / 24.0);
}

#[test]
fn robustness_writes_the_table_and_figures_and_track_takes_watertight() {
    let db = TempDir::new();
    let out = TempDir::new();
    write_db(db.path());
    let args = [
        "robustness",
        "--db",
        s(db.path()),
        "--runs",
        "D2",
        "--kind",
        "noise",
        "--levels",
        "0.005,0.02",
        "--kind",
        "decimate",
        "--levels",
        "0.5",
        "--out",
        s(out.path()),
        "--quiet",
        "--jobs",
        "2",
    ];
    ok(&nonrigid(&args));
    let html = std::fs::read_to_string(out.path().join("robustness.html")).unwrap();
    assert!(html.contains("<table>") && html.contains("noise 0.02") && html.contains("<svg"));
    for f in ["noise-nn", "noise-ft", "noise-dcg", "decimate-dcg"] {
        let png = std::fs::read(out.path().join(format!("{f}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(out.path().join(format!("{f}.svg")).exists());
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("robustness.json")).unwrap())
            .unwrap();
    // clean + 3 levels, each with D2's scores in [0, 1].
    assert_eq!(j.as_array().unwrap().len(), 4);
    for c in j.as_array().unwrap() {
        let nn = c["cells"]["D2"]["nn"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&nn));
    }
    // The perturbed database is cached: a rerun leaves its record untouched.
    let rec = out.path().join("levels/noise-0_02/db/perturb.json");
    let before = std::fs::metadata(&rec).unwrap().modified().unwrap();
    ok(&nonrigid(&args));
    assert_eq!(std::fs::metadata(&rec).unwrap().modified().unwrap(), before);
    let md = std::fs::read_to_string(out.path().join("robustness.md")).unwrap();
    assert!(md.lines().any(|l| l.starts_with("| D2 |")));

    // track --watertight runs on the watertight copy.
    let tout = TempDir::new();
    ok(&nonrigid(&[
        "track",
        "--db",
        s(db.path()),
        "--runs",
        "D2",
        "--out",
        s(tout.path()),
        "--quiet",
        "--watertight",
        "--watertight-resolution",
        "16",
        "--jobs",
        "2",
    ]));
    let w = read_mesh(&tout.path().join("watertight-db/T3.off")).unwrap();
    assert!(check(&w).watertight);
    assert!(tout.path().join("D2.matrix").exists());
}
