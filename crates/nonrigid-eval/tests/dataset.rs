//! The database loader in both layouts, its errors, and removal of models.

use nonrigid_eval::{Classification, Dataset, EvalError};
use std::fs;
use std::path::Path;

fn touch(p: &Path) {
    fs::create_dir_all(p.parent().unwrap()).unwrap();
    fs::write(p, "OFF\n0 0 0\n").unwrap();
}

/// A SHREC-layout folder: T0..T11 in 3 classes, the .cla listing ids out of order.
fn shrec_dir() -> (tempfile::TempDir, Classification) {
    let dir = tempfile::tempdir().unwrap();
    let cla = Classification::parse(
        "PSB 1\n3 12\na 0 4\n11\n0\n5\n9\nb 0 4\n1\n10\n2\n3\nc 0 4\n4\n6\n7\n8\n",
        Path::new("t.cla"),
    )
    .unwrap();
    cla.write(&dir.path().join("test.cla")).unwrap();
    for i in 0..12 {
        let ext = ["off", "obj", "ply", "stl.gz"][i % 4];
        touch(&dir.path().join(format!("T{i}.{ext}")));
    }
    (dir, cla)
}

#[test]
fn shrec_layout_round_trips_in_id_order() {
    let (dir, cla) = shrec_dir();
    let (ds, warnings) = Dataset::load(dir.path(), false).unwrap();
    assert!(warnings.is_empty());
    let ids: Vec<&str> = ds.names.iter().map(String::as_str).collect();
    assert_eq!(
        ids,
        ["0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "10", "11"]
    );
    assert_eq!(ds.mesh_paths[10].file_name().unwrap(), "T10.ply");
    assert_eq!(ds.mesh_paths[3].file_name().unwrap(), "T3.stl.gz");
    assert_eq!(ds.class_of[11], 0);
    assert_eq!(ds.class_of[1], 1);
    assert_eq!(ds.cla_path.file_name().unwrap(), "test.cla");
    // Same classes and memberships (models in row order).
    let back = ds.to_classification();
    for (x, y) in back.classes.iter().zip(&cla.classes) {
        let mut ym = y.models.clone();
        ym.sort_by(|a, b| nonrigid_eval::order::compare_ids(a, b));
        assert_eq!((&x.name, &x.models), (&y.name, &ym));
    }
}

#[test]
fn missing_and_unlisted_meshes_are_errors_or_warnings() {
    let (dir, _) = shrec_dir();
    fs::remove_file(dir.path().join("T4.off")).unwrap();
    match Dataset::load(dir.path(), false) {
        Err(EvalError::Dataset { reason, .. }) => {
            assert!(
                reason.contains("no mesh file") && reason.ends_with("]): 4"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    let (ds, w) = Dataset::load(dir.path(), true).unwrap();
    assert_eq!(ds.len(), 11);
    assert!(!ds.names.contains(&"4".to_string()));
    assert_eq!(w.len(), 1);

    let (dir, _) = shrec_dir();
    touch(&dir.path().join("T12.off"));
    match Dataset::load(dir.path(), false) {
        Err(EvalError::Dataset { reason, .. }) => {
            assert!(
                reason.contains("not listed") && reason.contains("T12.off"),
                "{reason}"
            )
        }
        other => panic!("{other:?}"),
    }
    let (ds, w) = Dataset::load(dir.path(), true).unwrap();
    assert_eq!((ds.len(), w.len()), (12, 1));

    // Two files for one model, several .cla without test.cla, no .cla at all.
    let (dir, _) = shrec_dir();
    touch(&dir.path().join("T3.off"));
    assert!(Dataset::load(dir.path(), true).is_err());
    let (dir, cla) = shrec_dir();
    fs::rename(dir.path().join("test.cla"), dir.path().join("a.cla")).unwrap();
    assert_eq!(
        Dataset::load(dir.path(), false).unwrap().0.len(),
        12,
        "the only .cla"
    );
    cla.write(&dir.path().join("b.cla")).unwrap();
    assert!(Dataset::load(dir.path(), false).is_err());
    fs::remove_file(dir.path().join("a.cla")).unwrap();
    fs::remove_file(dir.path().join("b.cla")).unwrap();
    assert!(Dataset::load(dir.path(), false).is_err());
    assert!(Dataset::load(&dir.path().join("nope"), false).is_err());
}

#[test]
fn class_folders_write_a_cla_and_reload() {
    let dir = tempfile::tempdir().unwrap();
    for (c, files) in [
        ("horse", vec!["h1.off", "sub/h2.obj", "h0.ply"]),
        ("cat", vec!["c1.off", "c2.off"]),
    ] {
        for f in files {
            touch(&dir.path().join(c).join(f));
        }
    }
    fs::create_dir_all(dir.path().join("empty")).unwrap();
    fs::write(dir.path().join("horse/readme.txt"), "not a mesh").unwrap();
    let (ds, w) = Dataset::load(dir.path(), false).unwrap();
    assert_eq!(w.len(), 1, "the empty folder: {w:?}");
    assert_eq!(ds.class_names, ["cat", "horse"]);
    assert_eq!(ds.names, ["0", "1", "2", "3", "4"]);
    assert_eq!(ds.class_of, [0, 0, 1, 1, 1]);
    assert!(ds.mesh_paths[4].ends_with("horse/sub/h2.obj"));
    let written = Classification::read(&ds.cla_path).unwrap();
    assert_eq!(written, ds.to_classification());
    // Loading again gives the same dataset (the written .cla does not change the layout).
    let (again, _) = Dataset::load(dir.path(), false).unwrap();
    assert_eq!(again, ds);
    // Removing both cats drops the class and re-indexes.
    let mut d = ds.clone();
    d.remove(&[0, 1]).unwrap();
    assert_eq!(d.class_names, ["horse"]);
    assert_eq!(d.class_of, [0, 0, 0]);
    assert_eq!(d.names, ["2", "3", "4"]);
    assert!(d.remove(&[7]).is_err());
    let empty = tempfile::tempdir().unwrap();
    assert!(Dataset::load(empty.path(), false).is_err());
}
