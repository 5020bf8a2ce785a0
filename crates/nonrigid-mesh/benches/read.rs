//! Reading a ~1M-face mesh from disk: binary PLY, OFF, binary STL and OBJ.
//!
//! The target: a 1M-face binary PLY or OFF reads in under 1 s in release. The mesh is a
//! 708 x 708 torus (501,264 vertices, 1,002,528 triangles) written to a temporary folder once.
//! Run: `cargo bench -p nonrigid-mesh --bench read -- --warm-up-time 1 --measurement-time 5`.

use criterion::{criterion_group, criterion_main, Criterion};
use nonrigid_mesh::io::{read_mesh, write_mesh, write_mesh_with, Encoding, MeshFormat};
use nonrigid_mesh::primitives::torus;

fn read_benches(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let mesh = torus(1.0, 0.3, 708, 708);
    assert!(mesh.num_faces() > 1_000_000);
    let mut group = c.benchmark_group("read_1M_faces");
    group.sample_size(10);
    for (name, format, encoding) in [
        ("ply_binary", MeshFormat::Ply, Encoding::BinaryLittleEndian),
        ("off", MeshFormat::Off, Encoding::Ascii),
        ("stl_binary", MeshFormat::Stl, Encoding::BinaryLittleEndian),
        ("obj", MeshFormat::Obj, Encoding::Ascii),
        ("ply_ascii", MeshFormat::Ply, Encoding::Ascii),
    ] {
        let path = dir
            .path()
            .join(format!("torus_{name}.{}", format.extension()));
        write_mesh_with(&path, &mesh, Some(format), encoding).expect("write");
        group.bench_function(name, |b| {
            b.iter(|| {
                let m = read_mesh(&path).expect("read");
                assert_eq!(m.num_faces(), mesh.num_faces());
                m
            })
        });
    }
    let gz = dir.path().join("torus.off.gz");
    write_mesh(&gz, &mesh).expect("write");
    group.bench_function("off_gz", |b| b.iter(|| read_mesh(&gz).expect("read")));
    group.finish();
}

criterion_group!(benches, read_benches);
criterion_main!(benches);
