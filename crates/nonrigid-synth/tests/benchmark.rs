//! End-to-end properties of a tiny generated benchmark: closed one-component meshes of the
//! recorded genus, topology-changed members of a different genus, vertex counts within 10%, a
//! complete .cla, byte-identical reruns, and the loader reading it back.

use nonrigid_eval::{Classification, Dataset};
use nonrigid_synth::{generate, SynthError, SynthParams};
use std::collections::BTreeMap;
use std::path::Path;

fn tiny() -> SynthParams {
    SynthParams {
        classes: 2,
        per_class: 3,
        topology_changed: 1,
        vertices: 3000,
        seed: 11,
    }
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn tiny_benchmark_is_valid_complete_and_deterministic() {
    let p = tiny();
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    // A stale model from an earlier, larger run must disappear.
    std::fs::write(a.path().join("T99.off"), "stale").unwrap();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let s = generate(&p, a.path(), |_, total| {
        assert_eq!(total, 6);
        calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    })
    .unwrap();
    assert_eq!(calls.into_inner(), 6);
    assert_eq!(s.models, 6);
    generate(&p, b.path(), |_, _| {}).unwrap();
    let fa = files(a.path());
    assert_eq!(
        fa,
        files(b.path()),
        "same parameters must give the same bytes"
    );
    assert!(!fa.contains_key("T99.off"));
    assert_eq!(fa.len(), 6 + 2);

    let meta: serde_json::Value =
        serde_json::from_slice(&fa["meta.json"]).expect("meta.json parses");
    let models = meta["models"].as_array().unwrap();
    assert_eq!(models.len(), 6);
    let class_genus: Vec<u64> = meta["classes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["genus"].as_u64().unwrap())
        .collect();
    for m in models {
        let id = m["id"].as_u64().unwrap();
        let mesh = nonrigid_mesh::io::read_mesh(&a.path().join(format!("T{id}.off"))).unwrap();
        let r = nonrigid_mesh::check::check(&mesh);
        assert!(r.watertight, "T{id}: {:?}", r.summary_problems());
        assert_eq!(r.components, 1, "T{id}");
        let genus = m["genus"].as_u64().unwrap();
        assert_eq!(r.genus, Some(genus as i64), "T{id}");
        let base = class_genus[m["class"].as_u64().unwrap() as usize];
        if m["topology_changed"].as_bool().unwrap() {
            assert_ne!(genus, base, "T{id} should differ in genus from its base");
        } else {
            assert_eq!(genus, base, "T{id}");
        }
        let n = mesh.num_vertices() as f64;
        assert!(
            (n / p.vertices as f64 - 1.0).abs() <= 0.1,
            "T{id}: {n} vertices"
        );
        let bones = nonrigid_synth::BodyPlan::class(m["class"].as_u64().unwrap() as usize)
            .bones
            .len();
        assert_eq!(m["pose"]["angles"].as_array().unwrap().len(), bones);
    }

    // The .cla lists every model once, per_class per class, in catalogue order.
    let cla = Classification::read(&a.path().join("test.cla")).unwrap();
    assert_eq!(cla.classes.len(), 2);
    assert_eq!(cla.classes[0].name, "human");
    let mut ids: Vec<usize> = Vec::new();
    for c in &cla.classes {
        assert_eq!(c.models.len(), 3);
        ids.extend(c.models.iter().map(|m| m.parse::<usize>().unwrap()));
    }
    ids.sort();
    assert_eq!(ids, (0..6).collect::<Vec<_>>());
    // Shuffled: the class-major order is not kept.
    let first: Vec<usize> = cla.classes[0]
        .models
        .iter()
        .map(|m| m.parse().unwrap())
        .collect();
    assert_ne!(first, vec![0, 1, 2]);

    // The dataset loader reads the SHREC layout back.
    let (ds, warnings) = Dataset::load(a.path(), false).unwrap();
    assert_eq!(ds.len(), 6);
    assert!(warnings.is_empty(), "{warnings:?}");
}

#[test]
fn another_seed_gives_other_meshes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let p = SynthParams {
        classes: 1,
        per_class: 2,
        topology_changed: 0,
        ..tiny()
    };
    generate(&p, a.path(), |_, _| {}).unwrap();
    generate(&SynthParams { seed: 12, ..p }, b.path(), |_, _| {}).unwrap();
    assert_ne!(files(a.path())["T0.off"], files(b.path())["T0.off"]);
}

#[test]
fn bad_parameters_are_errors() {
    let d = tempfile::tempdir().unwrap();
    for p in [
        SynthParams {
            classes: 0,
            ..tiny()
        },
        SynthParams {
            classes: 51,
            ..tiny()
        },
        SynthParams {
            topology_changed: 3,
            ..tiny()
        },
        SynthParams {
            vertices: 10,
            ..tiny()
        },
    ] {
        let e = generate(&p, d.path(), |_, _| {}).unwrap_err();
        assert!(matches!(e, SynthError::Params(_)), "{e}");
        assert!(e.is_bad_input());
    }
    assert!(!d.path().join("meta.json").exists());
}
