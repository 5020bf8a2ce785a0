//! Property tests: any byte string, and any mutation of a valid file, either parses to a mesh
//! with in-range indices and finite coordinates or returns an error, for every reader.

use nonrigid_mesh::io::{read_mesh_from_bytes, write_mesh_to_vec, Encoding, MeshFormat};
use nonrigid_mesh::primitives::{cube, tetrahedron};
use nonrigid_mesh::TriMesh;
use proptest::prelude::*;
use std::path::Path;

/// Asserts that a parse result, when it is a mesh, is a valid one.
fn valid_or_error(bytes: &[u8], format: Option<MeshFormat>) {
    if let Ok(m) = read_mesh_from_bytes(bytes, format, Path::new("p")) {
        assert!(m.positions.iter().flatten().all(|c| c.is_finite()));
        let n = m.num_vertices() as u32;
        assert!(m.triangles.iter().flatten().all(|&v| v < n));
        assert!(TriMesh::new(m.positions, m.triangles).is_ok());
    }
}

/// Valid files of every format and encoding, to mutate.
fn seeds() -> Vec<(MeshFormat, Vec<u8>)> {
    let mut v = Vec::new();
    for m in [tetrahedron(), cube()] {
        for f in MeshFormat::ALL {
            for e in [
                Encoding::Ascii,
                Encoding::BinaryLittleEndian,
                Encoding::BinaryBigEndian,
            ] {
                v.push((f, write_mesh_to_vec(&m, f, e)));
            }
        }
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        for f in MeshFormat::ALL {
            valid_or_error(&bytes, Some(f));
        }
        valid_or_error(&bytes, None);
    }

    #[test]
    fn arbitrary_text_after_a_header_never_panics(
        which in 0usize..4,
        body in "[0-9 .\\-\\n#a-z]{0,200}",
    ) {
        let header = ["OFF\n", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n\
            property float y\nproperty float z\nelement face 1\n\
            property list uchar int vertex_indices\nend_header\n", "solid s\n", "v 0 0 0\n"][which];
        valid_or_error(format!("{header}{body}").as_bytes(), None);
    }

    #[test]
    fn mutated_valid_files_never_panic(
        seed in 0usize..24,
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in any::<prop::sample::Index>(),
    ) {
        let seeds = seeds();
        let (format, mut bytes) = seeds[seed % seeds.len()].clone();
        for (at, b) in edits {
            let i = at.index(bytes.len());
            bytes[i] = b;
        }
        valid_or_error(&bytes, Some(format));
        valid_or_error(&bytes, None);
        let c = cut.index(bytes.len() + 1);
        valid_or_error(&bytes[..c], Some(format));
    }
}
