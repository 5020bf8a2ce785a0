//! `nonrigid index build|add|merge` and `nonrigid query` through the binary: a member finds
//! itself, bad queries exit 2 with one line and leave the index untouched, add then query.

use nonrigid_mesh::primitives::{icosphere, torus};
use std::path::Path;
use std::process::{Command, Output};

mod common;
use common::TempDir;

fn nonrigid(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_nonrigid"));
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    c.output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn mesh(c: usize, k: usize) -> nonrigid_mesh::TriMesh {
    let mut m = if c == 0 {
        icosphere(2)
    } else {
        torus(1.0, 0.3, 16, 8)
    };
    for p in &mut m.positions {
        p[0] *= 1.0 + 0.05 * k as f64;
    }
    m
}

/// 2 classes x 3 small meshes.
fn write_db(dir: &Path) {
    let mut cla = String::from("PSB 1\n2 6\n");
    for c in 0..2 {
        cla.push_str(&format!("\nclass{c} 0 3\n"));
        for k in 0..3 {
            let id = c * 3 + k;
            nonrigid_mesh::io::write_mesh(&dir.join(format!("T{id}.off")), &mesh(c, k)).unwrap();
            cla.push_str(&format!("{id}\n"));
        }
    }
    std::fs::write(dir.join("test.cla"), cla).unwrap();
}

fn build(db: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["index", "build", "--runs", "D2,ShapeDNA", "--quiet"];
    args.extend_from_slice(extra);
    let mut c = Command::new(env!("CARGO_BIN_EXE_nonrigid"));
    c.args(&args).arg("--db").arg(db).arg("--out").arg(out);
    c.output().unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn build_query_add_and_merge() {
    let db = TempDir::new();
    let work = TempDir::new();
    write_db(db.path());
    let index = work.path().join("index");
    ok(&build(db.path(), &index, &[]));
    for f in [
        "manifest.json",
        "descriptors/D2.npy",
        "descriptors/ShapeDNA.npy",
        "models/d2.model",
    ] {
        assert!(index.join(f).is_file(), "{f}");
    }

    // A member finds itself first at distance 0, with its class; default run = best ranked.
    let q = db.path().join("T4.off");
    let o = nonrigid(&["query", "--json", "--top", "3"], &[&index, &q]);
    ok(&o);
    let j = json(&o);
    assert_eq!(j["run"], "ShapeDNA");
    let first = &j["queries"][0]["results"][0];
    assert_eq!(first["id"], 4);
    assert_eq!(first["class"], "class1");
    assert_eq!(first["dissimilarity"].as_f64(), Some(0.0));
    // Two queries, described in parallel, and the text table.
    let q0 = db.path().join("T0.off");
    let o = nonrigid(&["query", "--run", "D2", "--top", "2"], &[&index, &q0, &q]);
    ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.matches("query ").count(), 2, "{text}");
    assert!(text.contains("class0") && text.contains("class1"), "{text}");

    // Add a new shape (no refit), then query it.
    let new = work.path().join("new.ply");
    nonrigid_mesh::io::write_mesh(&new, &mesh(1, 7)).unwrap();
    ok(&nonrigid(
        &["index", "add", "--class", "class1"],
        &[&index, &new],
    ));
    let o = nonrigid(&["query", "--json", "--run", "D2"], &[&index, &new]);
    ok(&o);
    let first = &json(&o)["queries"][0]["results"][0];
    assert_eq!(first["id"], 6);
    assert_eq!(first["name"], "new");

    // Two shards merged equal the unsharded build, file for file.
    let whole = work.path().join("whole");
    let cache = work.path().join("c");
    ok(&build(
        db.path(),
        &whole,
        &["--cache", cache.to_str().unwrap()],
    ));
    let s0 = work.path().join("s0");
    let s1 = work.path().join("s1");
    ok(&build(db.path(), &s0, &["--shard", "0/2"]));
    ok(&build(db.path(), &s1, &["--shard", "1/2"]));
    let merged = work.path().join("merged");
    ok(&nonrigid(
        &["index", "merge", "--out"],
        &[&merged, &s1, &s0],
    ));
    for f in [
        "manifest.json",
        "descriptors/D2.npy",
        "descriptors/ShapeDNA.npy",
        "models/d2.model",
    ] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}"
        );
    }
    let bad_shard = nonrigid(&["index", "build", "--shard", "2/2", "--db"], &[db.path()]);
    assert_eq!(bad_shard.status.code(), Some(2));
}

#[test]
fn bad_queries_exit_2_and_leave_the_index_untouched() {
    let db = TempDir::new();
    let work = TempDir::new();
    write_db(db.path());
    let index = work.path().join("index");
    ok(&build(db.path(), &index, &[]));
    let manifest = std::fs::read(index.join("manifest.json")).unwrap();

    let broken = work.path().join("broken.off");
    std::fs::write(&broken, "OFF\n4 2 0\n0 0 0\n").unwrap();
    let empty = work.path().join("empty.obj");
    std::fs::write(&empty, "").unwrap();
    let unknown = work.path().join("shape.xyz");
    std::fs::write(&unknown, "1 2 3\n").unwrap();
    for q in [&broken, &empty, &unknown] {
        for args in [&["query"][..], &["index", "add"][..]] {
            let o = nonrigid(args, &[&index, q]);
            assert_eq!(o.status.code(), Some(2), "{args:?} {}", q.display());
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(err.lines().count(), 1, "{err}");
            let name = q.file_name().unwrap().to_string_lossy();
            assert!(
                err.starts_with("error: ") && err.contains(name.as_ref()),
                "{err}"
            );
        }
    }
    let o = nonrigid(
        &["query", "--run", "SNU_1"],
        &[&index, &db.path().join("T0.off")],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no run \"SNU_1\""));
    assert_eq!(
        std::fs::read(index.join("manifest.json")).unwrap(),
        manifest
    );

    // An index of another format version is refused, saying so.
    let text = String::from_utf8(manifest.clone()).unwrap();
    std::fs::write(
        index.join("manifest.json"),
        text.replace("\"format_version\": 1", "\"format_version\": 7"),
    )
    .unwrap();
    let o = nonrigid(&["query"], &[&index, &db.path().join("T0.off")]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("format version 7"), "{err}");
    // A folder that is not an index.
    let o = nonrigid(&["query"], &[db.path(), &db.path().join("T0.off")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not an index"));
}
