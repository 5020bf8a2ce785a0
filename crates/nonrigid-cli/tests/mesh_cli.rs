//! `nonrigid mesh info|convert|repair` end to end: the table, `--json`, conversion, repair, and
//! exit code 2 with `error: FILE:LINE: reason` on bad input.

use nonrigid_mesh::io::{read_mesh, write_mesh};
use nonrigid_mesh::primitives::{icosphere, torus};
use std::path::Path;
use std::process::{Command, Output};

/// A fresh folder under the target's temp dir, removed when dropped.
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        let p = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("mesh_cli-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn nonrigid(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nonrigid"))
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn info_table_and_json_on_a_folder() {
    let dir = Scratch::new("info");
    write_mesh(&dir.path().join("b_torus.off"), &torus(2.0, 0.5, 12, 8)).unwrap();
    write_mesh(&dir.path().join("a_sphere.ply"), &icosphere(1)).unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a mesh").unwrap();

    let out = nonrigid(&["mesh", "info", s(dir.path())]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("file") && lines[0].contains("watertight"));
    // Sorted by name, the text file skipped.
    assert!(lines[1].contains("a_sphere.ply") && lines[2].contains("b_torus.off"));
    assert_eq!(lines.len(), 3);
    assert!(lines[1].split_whitespace().any(|c| c == "42"));

    let out = nonrigid(&["mesh", "info", "--json", s(dir.path())]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["vertices"], 42);
    assert_eq!(rows[0]["genus"], 0);
    assert_eq!(rows[1]["genus"], 1);
    assert_eq!(rows[1]["watertight"], true);
    assert!(rows[1]["file"].as_str().unwrap().ends_with("b_torus.off"));
}

#[test]
fn convert_and_repair_round_trip() {
    let dir = Scratch::new("convert");
    let src = dir.path().join("s.off");
    write_mesh(&src, &icosphere(2)).unwrap();
    let stl = dir.path().join("s.stl");
    let out = nonrigid(&["mesh", "convert", s(&src), s(&stl)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        read_mesh(&stl).unwrap().num_faces(),
        icosphere(2).num_faces()
    );

    // Add an unreferenced vertex, then repair it away.
    let mut m = icosphere(2);
    m.positions.push([5.0, 5.0, 5.0]);
    let dirty = dir.path().join("dirty.obj");
    write_mesh(&dirty, &m).unwrap();
    let fixed = dir.path().join("fixed.ply");
    let out = nonrigid(&[
        "mesh",
        "repair",
        s(&dirty),
        s(&fixed),
        "--steps",
        "weld,unreferenced",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(log["unreferenced_vertices_dropped"], 1);
    assert_eq!(read_mesh(&fixed).unwrap(), icosphere(2));

    let out = nonrigid(&["mesh", "repair", s(&dirty), s(&fixed), "--steps", "bogus"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bogus"));
}

#[test]
fn malformed_file_exits_2_naming_the_file() {
    let dir = Scratch::new("bad");
    let bad = dir.path().join("broken.off");
    std::fs::write(&bad, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    let out = nonrigid(&["mesh", "info", s(&bad)]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.starts_with("error: "), "{err}");
    assert!(err.contains("broken.off"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");

    let missing = dir.path().join("missing.off");
    let out = nonrigid(&["mesh", "info", s(&missing)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.off"));
}
