//! The track on a tiny database of primitives (3 classes x 4, ~450-650 vertices): every output
//! file, resuming from the cache with identical matrices, and the validation pass.

use nonrigid_mesh::primitives::{cylinder, icosphere, torus};
use nonrigid_mesh::TriMesh;
use nonrigid_track::{run_track, RunSelection, TrackError, TrackOptions};
use std::path::Path;

const RUNS: &str = "SNU_1,SNU_2,ShapeDNA,D2";

/// Four members per class, each stretched a little differently along x and moved rigidly.
fn write_db(dir: &Path) {
    let bases: [(&str, TriMesh); 3] = [
        ("sphere", icosphere(3)),
        ("torus", torus(1.0, 0.3, 30, 15)),
        ("cylinder", cylinder(0.4, 2.0, 24, 16)),
    ];
    let mut cla = String::from("PSB 1\n3 12\n");
    for (c, (name, base)) in bases.iter().enumerate() {
        cla.push_str(&format!("\n{name} 0 4\n"));
        for k in 0..4 {
            let id = c * 4 + k;
            let mut m = base.clone();
            let sx = 1.0 + 0.04 * k as f64;
            for p in &mut m.positions {
                *p = [sx * p[1] + 0.3 * k as f64, p[2], p[0]];
            }
            nonrigid_mesh::io::write_mesh(&dir.join(format!("T{id}.off")), &m).unwrap();
            cla.push_str(&format!("{id}\n"));
        }
    }
    std::fs::write(dir.join("test.cla"), cla).unwrap();
}

fn options(db: &Path, out: &Path) -> TrackOptions {
    TrackOptions {
        db: Some(db.to_path_buf()),
        runs: RunSelection::parse(RUNS),
        out: out.to_path_buf(),
        jobs: Some(2),
        quiet: true,
        ..TrackOptions::default()
    }
}

#[test]
fn writes_every_file_and_resumes_from_its_cache() {
    let db = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    write_db(db.path());
    let opts = options(db.path(), out.path());
    let first = run_track(&opts).unwrap();
    assert_eq!(first.runs.len(), 4);
    // SNU, D2 and ShapeDNA each computed one cache entry per mesh and reused none.
    assert_eq!((first.cache_hits, first.cache_misses), (0, 36));
    let files = [
        "SNU_1.matrix",
        "SNU_2.matrix",
        "ShapeDNA.matrix",
        "D2.matrix",
        "report.html",
        "timings.json",
        "table.md",
        "table.csv",
        "results.json",
        "pr.svg",
        "measures.svg",
    ];
    for f in files {
        assert!(out.path().join(f).is_file(), "{f} missing");
    }
    let html = std::fs::read_to_string(out.path().join("report.html")).unwrap();
    for needle in [
        "Table 1",
        "Figure 8",
        "Figure 9",
        "Per-class",
        "per stage",
        "<svg",
        "0.8983",
    ] {
        assert!(html.contains(needle), "report lacks {needle}");
    }
    // Self-contained: nothing is loaded from elsewhere.
    assert!(!html.contains(" src=") && !html.contains("<link"));
    // The primitives are trivially separable by geodesic distributions.
    let snu = &first.runs[0];
    assert_eq!(snu.name, "SNU_1");
    assert!(snu.evaluation.micro.unwrap().nn > 0.9);

    // A "killed" track: the matrices are gone, the cache stays; the rerun reuses every entry
    // and writes identical matrices.
    let before: Vec<Vec<u8>> = files[..4]
        .iter()
        .map(|f| std::fs::read(out.path().join(f)).unwrap())
        .collect();
    for f in &files[..4] {
        std::fs::remove_file(out.path().join(f)).unwrap();
    }
    let second = run_track(&opts).unwrap();
    assert_eq!((second.cache_hits, second.cache_misses), (36, 0));
    for (f, b) in files[..4].iter().zip(&before) {
        assert_eq!(
            &std::fs::read(out.path().join(f)).unwrap(),
            b,
            "{f} differs"
        );
    }
}

#[test]
fn corrupt_mesh_stops_the_track_unless_skipped() {
    let db = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    write_db(db.path());
    std::fs::write(db.path().join("T5.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n").unwrap();
    let mut opts = options(db.path(), out.path());
    opts.runs = RunSelection::parse("D2");
    match run_track(&opts) {
        Err(e @ TrackError::BadMesh { .. }) => {
            assert!(e.is_bad_input());
            assert!(e.to_string().contains("T5.off"), "{e}");
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("a corrupt mesh must stop the track"),
    }
    // Stopped before any heavy work: no cache entry, no matrix.
    assert!(!out.path().join("D2.matrix").exists());
    assert!(!out.path().join("cache").exists());

    opts.skip_bad = true;
    let s = run_track(&opts).unwrap();
    assert_eq!(s.skipped.len(), 1);
    assert_eq!(s.skipped[0].name, "5");
    assert_eq!(s.dataset.len(), 11);
    assert_eq!(s.runs[0].evaluation.per_class[1].size, 3);
    let html = std::fs::read_to_string(out.path().join("report.html")).unwrap();
    assert!(html.contains("Meshes left out") && html.contains("T5.off"));
}

#[test]
fn unknown_runs_are_refused_and_every_paper_run_has_a_family() {
    let db = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut opts = options(db.path(), out.path());
    opts.runs = RunSelection::parse("NoSuchRun");
    assert!(matches!(run_track(&opts), Err(TrackError::UnknownRun(_))));
    // Every Table 1 run has a family now, so none is refused as not implemented.
    for run in nonrigid_methods::registry::paper_runs() {
        assert!(
            nonrigid_methods::registry::families()
                .iter()
                .any(|f| f.runs().contains(&run.name)),
            "{} has no family",
            run.name
        );
    }
}
