//! The test collection shared by the API and browser tests: 3 classes (sphere, torus,
//! cylinder) x 3 stretched and moved copies, 300-650 vertices, indexed with D2 (stateless and
//! fast; describing a member with the index's seed reproduces its stored descriptor, so a
//! member's own row is at dissimilarity 0).
#![allow(dead_code)]

use nonrigid_index::{build, AnnChoice, BuildOptions, Index, Source, WriteOptions};
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::primitives::{cylinder, icosphere, torus};
use nonrigid_mesh::TriMesh;
use nonrigid_methods::baselines::D2;
use nonrigid_methods::family::NoProgress;
use nonrigid_methods::{Family, ShapeSet};
use nonrigid_serve::{Limits, ServeOptions, Server};
use std::path::{Path, PathBuf};

pub const CLASSES: [&str; 3] = ["sphere", "torus", "cylinder"];

pub fn mesh(c: usize, k: usize) -> TriMesh {
    let mut m = match c {
        0 => icosphere(3),
        1 => torus(1.0, 0.3, 30, 15),
        _ => cylinder(0.4, 2.0, 24, 16),
    };
    let sx = 1.0 + 0.05 * k as f64;
    for p in &mut m.positions {
        *p = [sx * p[1] + 0.3 * k as f64, p[2], p[0]];
    }
    m
}

pub struct Fixture {
    pub db: tempfile::TempDir,
    pub index: tempfile::TempDir,
    /// The members' mesh files, by shape id.
    pub files: Vec<PathBuf>,
}

pub fn fixture() -> Fixture {
    let db = tempfile::tempdir().unwrap();
    let index = tempfile::tempdir().unwrap();
    let mut sources = Vec::new();
    let mut meshes = Vec::new();
    for (c, class) in CLASSES.iter().enumerate() {
        for k in 0..3 {
            let path = db.path().join(format!("T{}.off", 3 * c + k));
            nonrigid_mesh::io::write_mesh(&path, &mesh(c, k)).unwrap();
            meshes.push(nonrigid_mesh::io::read_mesh(&path).unwrap());
            sources.push(Source {
                name: format!("T{}", 3 * c + k),
                path,
                class: Some(class.to_string()),
            });
        }
    }
    let shapes = ShapeSet::new(meshes);
    let cache = DiskCache::disabled();
    let opts = BuildOptions {
        write: WriteOptions {
            seed: 5,
            operator: Default::default(),
            source: Some("fixture".into()),
            track_report: Some("report.html".into()),
            keep_meshes: true,
            ann: AnnChoice::Never,
            ..Default::default()
        },
        cache: &cache,
        progress: &NoProgress,
        reference: None,
        shard: None,
    };
    let plan: Vec<(Box<dyn Family>, Vec<&'static str>)> =
        vec![(Box::new(D2::default()), vec!["D2"])];
    build(index.path(), &sources, &shapes, &plan, &opts).unwrap();
    std::fs::write(index.path().join("report.html"), "<h1>track report</h1>").unwrap();
    let files = sources.into_iter().map(|s| s.path).collect();
    Fixture { db, index, files }
}

pub fn open(dir: &Path) -> Index {
    Index::open_with(dir, vec![Box::new(D2::default())]).unwrap()
}

pub fn loopback(limits: Limits) -> ServeOptions {
    ServeOptions {
        addr: "127.0.0.1:0".parse().unwrap(),
        limits,
        cache_dir: None,
    }
}

pub fn start(dir: &Path, limits: Limits) -> Server {
    Server::start(open(dir), loopback(limits)).unwrap()
}
