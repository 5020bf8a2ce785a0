//! An index records the operator policy it was built with, describes queries with it, and
//! refuses a model fitted with another.

use nonrigid_index::{build, AnnChoice, BuildOptions, Index, Source, WriteOptions};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::grid;
use nonrigid_methods::baselines::ShapeDna;
use nonrigid_methods::family::{NoProgress, OperatorChoice, OperatorPolicy};
use nonrigid_methods::{Family, ShapeSet};

#[test]
fn the_index_keeps_its_operator() {
    let work = tempfile::tempdir().unwrap();
    let mut sources = Vec::new();
    let mut meshes = Vec::new();
    for k in 0..2 {
        // Sheared grids: every diagonal non-Delaunay, so the two operators differ.
        let mut m = grid(12, 12, 1.0, 1.0);
        for p in &mut m.positions {
            p[0] += (1.5 + k as f64) * p[1];
        }
        let path = work.path().join(format!("T{k}.off"));
        nonrigid_mesh::io::write_mesh(&path, &m).unwrap();
        meshes.push(nonrigid_mesh::io::read_mesh(&path).unwrap());
        sources.push(Source {
            name: format!("T{k}"),
            path,
            class: None,
        });
    }
    let shapes = ShapeSet::new(meshes);
    let plan: Vec<(Box<dyn Family>, Vec<&'static str>)> =
        vec![(Box::new(ShapeDna::default()), vec!["ShapeDNA"])];
    let cache = DiskCache::disabled();
    let mut rows = Vec::new();
    for (name, operator) in [
        ("auto", OperatorPolicy::Every(OperatorChoice::Auto)),
        (
            "id",
            OperatorPolicy::Every(OperatorChoice::IntrinsicDelaunay),
        ),
        // ShapeDNA's own operator is the automatic one.
        ("default", OperatorPolicy::RunDefault),
    ] {
        let dir = work.path().join(name);
        let opts = BuildOptions {
            write: WriteOptions {
                operator,
                ann: AnnChoice::Never,
                ..WriteOptions::default()
            },
            cache: &cache,
            progress: &NoProgress,
            reference: None,
            shard: None,
        };
        let m = build(&dir, &sources, &shapes, &plan, &opts).unwrap();
        assert_eq!(m.operator, operator);
        let json = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
        assert!(
            json.contains(&format!("\"operator\": \"{}\"", operator.name())),
            "{json}"
        );
        // A query is described with the index's operator: a member comes back as stored.
        let index = Index::open(&dir).unwrap();
        let stored = index.descriptors("ShapeDNA").unwrap().row(0).to_vec();
        let again = index.describe("ShapeDNA", &shapes.meshes[..1]).unwrap();
        assert_eq!(again[0], stored);
        rows.push(stored);
    }
    assert_ne!(rows[0], rows[1]);
    assert_eq!(rows[0], rows[2]);
    // A manifest without the field (as before per-run defaults) reads as `auto` everywhere, so
    // over a model fitted with intrinsic Delaunay it is refused.
    let dir = work.path().join("id");
    let path = dir.join("manifest.json");
    let json = std::fs::read_to_string(&path).unwrap();
    let edited: String = json
        .lines()
        .filter(|l| !l.contains("\"operator\""))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&path, edited).unwrap();
    let err = Index::open(&dir)
        .err()
        .expect("mismatch refused")
        .to_string();
    assert!(
        err.contains("operator intrinsic-delaunay") && err.contains("policy auto gives auto"),
        "{err}"
    );
}
