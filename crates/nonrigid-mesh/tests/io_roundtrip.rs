//! Round trips through every format and encoding, on disk and in memory, and cross-checks against
//! independent readers (`stl_io`, `tobj`, `ply-rs-bw`).

use nonrigid_mesh::io::{
    read_mesh, read_mesh_from_bytes, write_mesh, write_mesh_to_vec, write_mesh_with, Encoding,
    MeshFormat,
};
use nonrigid_mesh::primitives::{cube, icosphere, torus};
use nonrigid_mesh::TriMesh;
use std::path::Path;

/// A mesh whose coordinates are not representable in f32 and span magnitudes.
fn awkward_mesh() -> TriMesh {
    let mut m = torus(1.0 / 3.0, 0.1, 12, 7);
    m.positions[0] = [1e-300, -2.5e17, std::f64::consts::PI];
    m.positions[1] = [-0.0, 123456789.12345679, 1.0 / 7.0];
    m
}

const ENCODINGS: [Encoding; 3] = [
    Encoding::Ascii,
    Encoding::BinaryLittleEndian,
    Encoding::BinaryBigEndian,
];

#[test]
fn exact_formats_round_trip_bit_for_bit() {
    let m = awkward_mesh();
    for (format, enc) in [
        (MeshFormat::Off, Encoding::Ascii),
        (MeshFormat::Obj, Encoding::Ascii),
        (MeshFormat::Ply, Encoding::Ascii),
        (MeshFormat::Ply, Encoding::BinaryLittleEndian),
        (MeshFormat::Ply, Encoding::BinaryBigEndian),
    ] {
        let bytes = write_mesh_to_vec(&m, format, enc);
        // Sniffed format and explicit format agree.
        for f in [None, Some(format)] {
            let back = read_mesh_from_bytes(&bytes, f, Path::new("mem")).unwrap();
            assert_eq!(back.triangles, m.triangles, "{format} {enc:?}");
            for (a, b) in back.positions.iter().zip(&m.positions) {
                assert_eq!(
                    a.map(f64::to_bits),
                    b.map(|x| (x).to_bits()),
                    "{format} {enc:?}"
                );
            }
        }
    }
}

#[test]
fn stl_round_trip_welds_back_to_the_same_mesh() {
    // STL stores corners per triangle; welding recovers the shared vertices. The icosphere's
    // vertices are distinct in f32, so the welded mesh has the same vertex count; vertices are
    // renumbered by first appearance, so compare the triangles as position triples.
    let m = icosphere(2);
    for enc in ENCODINGS {
        let bytes = write_mesh_to_vec(&m, MeshFormat::Stl, enc);
        let back = read_mesh_from_bytes(&bytes, None, Path::new("mem.stl")).unwrap();
        assert_eq!(back.num_vertices(), m.num_vertices(), "{enc:?}");
        assert_eq!(back.num_faces(), m.num_faces());
        let tol = if enc == Encoding::Ascii { 0.0 } else { 1e-7 };
        for f in 0..m.num_faces() {
            let (a, b) = (m.corners(f), back.corners(f));
            for k in 0..3 {
                for c in 0..3 {
                    assert!((a[k][c] - b[k][c]).abs() <= tol, "{enc:?} face {f}");
                }
            }
        }
    }
}

#[test]
fn files_on_disk_by_extension_including_gzip() {
    let dir = tempfile::tempdir().unwrap();
    let m = cube();
    for name in [
        "a.off", "a.obj", "a.ply", "a.stl", "a.off.gz", "a.ply.gz", "A.OBJ.GZ", "a.stl.gz",
    ] {
        let p = dir.path().join(name);
        write_mesh(&p, &m).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(
            name.to_ascii_lowercase().ends_with(".gz"),
            bytes.starts_with(&[0x1f, 0x8b]),
            "{name}"
        );
        let back = read_mesh(&p).unwrap();
        assert_eq!(back.num_faces(), 12, "{name}");
        assert_eq!(back.num_vertices(), 8, "{name}");
        assert!((back.total_area() - 6.0).abs() < 1e-12, "{name}");
    }
}

#[test]
fn content_is_sniffed_when_the_name_says_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let m = cube();
    for format in MeshFormat::ALL {
        for gz in [false, true] {
            let p = dir.path().join(format!("mesh_{format}_{gz}.dat"));
            let name = if gz { "x.gz" } else { "x.dat" };
            write_mesh_with(
                &p.with_file_name(name),
                &m,
                Some(format),
                Encoding::default(),
            )
            .unwrap();
            std::fs::rename(p.with_file_name(name), &p).unwrap();
            let back = read_mesh(&p).unwrap();
            assert_eq!(back.num_faces(), m.num_faces(), "{format} gz={gz}");
        }
    }
}

#[test]
fn unknown_output_extension_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let e = write_mesh(&dir.path().join("mesh.xyz"), &cube()).unwrap_err();
    assert!(e.to_string().contains("mesh.xyz"), "{e}");
    let e = read_mesh(&dir.path().join("missing.off")).unwrap_err();
    assert!(e.to_string().contains("missing.off"), "{e}");
}

#[test]
fn independent_readers_agree() {
    let m = torus(2.0, 0.5, 9, 5);
    // stl_io reads our binary STL and welds to the same vertex count.
    let stl = write_mesh_to_vec(&m, MeshFormat::Stl, Encoding::BinaryLittleEndian);
    let indexed = stl_io::read_stl(&mut std::io::Cursor::new(&stl)).unwrap();
    assert_eq!(indexed.faces.len(), m.num_faces());
    assert_eq!(indexed.vertices.len(), m.num_vertices());

    // tobj reads our OBJ with the same positions and indices.
    let obj = write_mesh_to_vec(&m, MeshFormat::Obj, Encoding::Ascii);
    let (models, _) = tobj::load_obj_buf(
        &mut std::io::Cursor::new(&obj),
        &tobj::LoadOptions::default(),
        |_| Err(tobj::LoadError::OpenFileFailed),
    )
    .unwrap();
    let mesh = &models[0].mesh;
    assert_eq!(mesh.indices.len(), 3 * m.num_faces());
    assert_eq!(mesh.positions.len(), 3 * m.num_vertices());

    // ply-rs-bw reads our binary PLY with the same element counts.
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::DefaultElement;
    for enc in ENCODINGS {
        let ply = write_mesh_to_vec(&m, MeshFormat::Ply, enc);
        let parsed = Parser::<DefaultElement>::new()
            .read_ply(&mut std::io::Cursor::new(&ply))
            .unwrap();
        assert_eq!(parsed.payload["vertex"].len(), m.num_vertices());
        assert_eq!(parsed.payload["face"].len(), m.num_faces());
    }
}

#[test]
fn read_independent_writers_output() {
    // A PLY written by ply-rs-bw's conventions (float coords, uint indices) reads back.
    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
        property float y\nproperty float z\nproperty float nx\nelement face 1\n\
        property list uchar uint vertex_indices\nend_header\n"
        .to_vec();
    for p in [[0f32, 0., 0., 9.], [1., 0., 0., 9.], [0., 2., 0., 9.]] {
        for c in p {
            ply.extend_from_slice(&c.to_le_bytes());
        }
    }
    ply.push(3);
    for i in [0u32, 1, 2] {
        ply.extend_from_slice(&i.to_le_bytes());
    }
    let m = read_mesh_from_bytes(&ply, None, Path::new("x")).unwrap();
    assert!((m.total_area() - 1.0).abs() < 1e-12);
}
