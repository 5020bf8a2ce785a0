//! Every malformed-file class, per format: truncated, wrong counts, index out of range, NaN and
//! infinity, negative counts, counts that would allocate gigabytes, binary garbage, faces with
//! fewer than three vertices. Each must be an error naming the file (and line for text), never
//! a panic.

use nonrigid_mesh::io::{read_mesh, read_mesh_from_bytes, write_mesh_to_vec, Encoding, MeshFormat};
use nonrigid_mesh::primitives::tetrahedron;
use nonrigid_mesh::MeshError;
use std::path::Path;

/// Parses `bytes` as `format` and returns the error's (line, reason).
fn fail(bytes: &[u8], format: MeshFormat) -> (usize, String) {
    match read_mesh_from_bytes(bytes, Some(format), Path::new("bad.file")) {
        Err(MeshError::Parse { path, line, reason }) => {
            assert_eq!(path, Path::new("bad.file"));
            (line, reason)
        }
        Err(e) => panic!("expected a parse error, got {e}"),
        Ok(m) => panic!(
            "expected an error for {format}, parsed {} vertices {} faces",
            m.num_vertices(),
            m.num_faces()
        ),
    }
}

fn assert_reason(got: (usize, String), line: usize, needle: &str) {
    assert_eq!(got.0, line, "line of \"{}\"", got.1);
    assert!(got.1.contains(needle), "\"{}\" lacks \"{needle}\"", got.1);
}

/// Coordinates written longer than the minimum, so truncations pass the up-front size check.
const OFF_OK: &str = "OFF\n4 4 0\n0.0 0.0 0.0\n1.0 0.0 0.0\n0.0 1.0 0.0\n0.0 0.0 1.0\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

#[test]
fn off_malformed_classes() {
    use MeshFormat::Off;
    assert!(read_mesh_from_bytes(OFF_OK.as_bytes(), Some(Off), Path::new("x")).is_ok());
    // Truncated: at every cut point the reader fails (or, at the very end, succeeds).
    let b = OFF_OK.as_bytes();
    for cut in 0..b.len() - 1 {
        let r = read_mesh_from_bytes(&b[..cut], Some(Off), Path::new("x"));
        assert!(r.is_err(), "cut at {cut} parsed");
    }
    assert_reason(
        fail(&b[..b.len() - 9], Off),
        9,
        "file ends after 3 of 4 faces",
    );
    // Wrong counts: more faces declared / fewer declared (leftover line).
    assert_reason(
        fail(OFF_OK.replace("4 4 0", "4 5 0").as_bytes(), Off),
        10,
        "file ends after 4 of 5 faces",
    );
    let extra = format!("{OFF_OK}3 0 1 2\n");
    assert_reason(fail(extra.as_bytes(), Off), 11, "after the last of 4 faces");
    // Index out of range.
    let bad = OFF_OK.replace("3 1 2 3", "3 1 2 9");
    assert_reason(
        fail(bad.as_bytes(), Off),
        10,
        "face 3 refers to vertex 9 but there are 4 vertices",
    );
    let bad = OFF_OK.replace("3 1 2 3", "3 1 -2 3");
    assert_reason(fail(bad.as_bytes(), Off), 10, "refers to vertex -2");
    // NaN and infinity.
    for v in ["nan", "NaN", "inf", "-infinity", "1e999"] {
        let bad = OFF_OK.replace("0.0 1.0 0.0\n", &format!("0.0 {v} 0.0\n"));
        assert_reason(fail(bad.as_bytes(), Off), 5, "non-finite coordinate");
    }
    // Negative counts.
    assert_reason(
        fail(OFF_OK.replace("4 4 0", "-4 4 0").as_bytes(), Off),
        2,
        "negative vertex count",
    );
    assert_reason(
        fail(OFF_OK.replace("4 4 0", "4 -1 0").as_bytes(), Off),
        2,
        "negative face count",
    );
    // Counts that would allocate gigabytes fail before allocating.
    assert_reason(
        fail(b"OFF\n4000000000 4000000000 0\n0 0 0\n", Off),
        2,
        "need at least",
    );
    assert_reason(fail(b"OFF 99999999999 1 0\n", Off), 1, "exceeds");
    // Garbage.
    assert_reason(
        fail(b"\x7fELF\x02\x01\x01\x00\xff\xfe", Off),
        1,
        "expected an OFF header",
    );
    assert_reason(
        fail(b"OFF\n1 0 0\n\xff\xfe 1 2\n", Off),
        3,
        "vertex 0: expected a number",
    );
    // Faces with fewer than 3 vertices.
    let bad = OFF_OK.replace("3 1 2 3", "2 1 2");
    assert_reason(fail(bad.as_bytes(), Off), 10, "face 3 has 2 vertices");
    let bad = OFF_OK.replace("3 1 2 3", "4 1 2 3");
    assert_reason(
        fail(bad.as_bytes(), Off),
        10,
        "declares 4 vertices but lists 3",
    );
    // Missing coordinate.
    let bad = OFF_OK.replace("0.0 1.0 0.0\n", "0.0 1.0\n");
    assert_reason(fail(bad.as_bytes(), Off), 5, "expected 3 coordinates");
}

/// Declares the face list count as a signed `char`, so a count byte can be negative.
trait SignedCount {
    fn replace_list_count_type(self) -> Vec<u8>;
}

impl SignedCount for Vec<u8> {
    fn replace_list_count_type(self) -> Vec<u8> {
        String::from_utf8(self)
            .unwrap()
            .replace("list uchar int", "list char int")
            .into_bytes()
    }
}

fn ply_header(format: &str, nv: &str, nf: &str) -> Vec<u8> {
    format!(
        "ply\nformat {format} 1.0\nelement vertex {nv}\nproperty double x\nproperty double y\n\
         property double z\nelement face {nf}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .into_bytes()
}

#[test]
fn ply_malformed_classes() {
    use MeshFormat::Ply;
    let tet = tetrahedron();
    for enc in [
        Encoding::Ascii,
        Encoding::BinaryLittleEndian,
        Encoding::BinaryBigEndian,
    ] {
        let ok = write_mesh_to_vec(&tet, Ply, enc);
        // Truncated anywhere.
        for cut in 0..ok.len() - 1 {
            let r = read_mesh_from_bytes(&ok[..cut], Some(Ply), Path::new("x"));
            assert!(r.is_err(), "{enc:?} cut at {cut} parsed");
        }
        // Trailing data means the counts are wrong.
        let mut extra = ok.clone();
        extra.extend_from_slice(b"3 0 1 2\n");
        assert!(
            read_mesh_from_bytes(&extra, Some(Ply), Path::new("x")).is_err(),
            "{enc:?}"
        );
    }
    let fmt = "binary_little_endian";
    // Wrong counts: more vertices declared than present.
    let mut b = ply_header(fmt, "5", "0");
    b.extend_from_slice(&[0u8; 24 * 4]);
    assert_reason(fail(&b, Ply), 9, "need at least");
    // Index out of range (binary: line 0).
    let mut b = ply_header(fmt, "3", "1");
    b.extend_from_slice(&[0u8; 72]);
    b.push(3);
    for i in [0i32, 1, 7] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    assert_reason(
        fail(&b, Ply),
        0,
        "face 0 refers to vertex 7 but there are 3 vertices",
    );
    // Negative index, negative list length.
    let n = b.len();
    b[n - 4..].copy_from_slice(&(-1i32).to_le_bytes());
    assert_reason(fail(&b, Ply), 0, "refers to vertex -1");
    let mut b = ply_header(fmt, "3", "1").replace_list_count_type();
    b.extend_from_slice(&[0u8; 72]);
    b.push(0xff);
    assert_reason(fail(&b, Ply), 0, "face 0: negative list length -1");
    let mut a = ply_header("ascii", "3", "1");
    a.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n");
    assert_reason(fail(&a, Ply), 13, "negative list length -1");
    // NaN coordinate.
    let mut b = ply_header(fmt, "3", "0");
    for c in [0.0, f64::NAN, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        b.extend_from_slice(&c.to_le_bytes());
    }
    assert_reason(fail(&b, Ply), 0, "non-finite");
    let mut a = ply_header("ascii", "1", "0");
    a.extend_from_slice(b"0 inf 0\n");
    assert_reason(fail(&a, Ply), 10, "non-finite coordinate");
    // Negative counts.
    assert_reason(
        fail(&ply_header(fmt, "-3", "0"), Ply),
        3,
        "negative element count",
    );
    // Gigabyte counts fail before allocating.
    assert_reason(
        fail(&ply_header(fmt, "4000000000", "4000000000"), Ply),
        9,
        "need at least",
    );
    assert_reason(
        fail(&ply_header("ascii", "3", "4294967295"), Ply),
        9,
        "need at least",
    );
    // Garbage.
    assert_reason(fail(b"\x00\x01\x02garbage", Ply), 1, "first line must be");
    assert_reason(
        fail(b"ply\n\xff\xfe\xfd\n", Ply),
        2,
        "unknown PLY header line",
    );
    assert_reason(
        fail(b"ply\nformat ascii 1.0\nelement vertex 1\n", Ply),
        3,
        "end_header",
    );
    // Faces with fewer than 3 vertices, binary and ascii.
    let mut b = ply_header(fmt, "3", "1");
    b.extend_from_slice(&[0u8; 72]);
    b.push(2);
    b.extend_from_slice(&[0u8; 8]);
    assert_reason(fail(&b, Ply), 0, "face 0 has 2 vertices");
    let mut a = ply_header("ascii", "3", "1");
    a.extend_from_slice(b"0 0 0\n1 0 0\n0 1 0\n2 0 1\n");
    assert_reason(fail(&a, Ply), 13, "face 0 has 2 vertices");
    // Ascii row with too few / too many values.
    let mut a = ply_header("ascii", "1", "0");
    a.extend_from_slice(b"0.0 0.0\n");
    assert_reason(fail(&a, Ply), 10, "fewer values");
    let mut a = ply_header("ascii", "1", "0");
    a.extend_from_slice(b"0 0 0 0\n");
    assert_reason(fail(&a, Ply), 10, "more values");
}

#[test]
fn stl_malformed_classes() {
    use MeshFormat::Stl;
    let tet = tetrahedron();
    let bin = write_mesh_to_vec(&tet, Stl, Encoding::BinaryLittleEndian);
    let ascii = write_mesh_to_vec(&tet, Stl, Encoding::Ascii);
    // The name after "endsolid" is optional, so ascii cuts stop before that keyword ends.
    for (ok, end) in [(&bin, bin.len() - 1), (&ascii, ascii.len() - 10)] {
        for cut in 0..end {
            let r = read_mesh_from_bytes(&ok[..cut], Some(Stl), Path::new("x"));
            assert!(r.is_err(), "cut at {cut} parsed");
        }
    }
    // Wrong count in binary: declared 5, 4 present; huge count fails without allocating.
    let mut b = bin.clone();
    b[80..84].copy_from_slice(&5u32.to_le_bytes());
    assert_reason(fail(&b, Stl), 0, "declares 5 triangles");
    b[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    assert_reason(fail(&b, Stl), 0, "declares 4294967295 triangles");
    // NaN / infinity in binary and ascii.
    let mut b = bin.clone();
    b[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_reason(fail(&b, Stl), 0, "triangle 0: non-finite");
    let text = String::from_utf8(ascii.clone()).unwrap();
    let bad = text.replacen("vertex 0.0 0.0 0.0", "vertex 0.0 inf 0.0", 1);
    assert_reason(fail(bad.as_bytes(), Stl), 4, "non-finite coordinate");
    // Facet with fewer than 3 vertices.
    let bad = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\n\
               endfacet\nendsolid x\n";
    assert_reason(fail(bad.as_bytes(), Stl), 6, "facet 0 has 2 vertices");
    // Missing coordinate; misplaced keyword.
    let bad = text.replacen("vertex 0.0 0.0 0.0", "vertex 0.0 0.0", 1);
    assert_reason(fail(bad.as_bytes(), Stl), 4, "expected 3 coordinates");
    let bad = text.replacen("outer loop", "outer lop\nfoo", 1);
    assert_reason(fail(bad.as_bytes(), Stl), 4, "found \"foo\"");
    // Garbage.
    assert_reason(fail(b"\x00\x01garbage", Stl), 0, "too short");
    assert_reason(fail(&[0xAB; 200], Stl), 0, "declares");
}

#[test]
fn obj_malformed_classes() {
    use MeshFormat::Obj;
    let ok = write_mesh_to_vec(&tetrahedron(), Obj, Encoding::Ascii);
    let text = String::from_utf8(ok).unwrap();
    // A file cut inside a face line loses a vertex of that face or parses a prefix; truncation
    // in OBJ has no count to betray it, so check the classes that do: an index past the end.
    let bad = text.replace("f 2 3 4", "f 2 3 5");
    assert_reason(
        fail(bad.as_bytes(), Obj),
        9,
        "face 3 refers to vertex 5 but there are 4 vertices",
    );
    let bad = text.replace("f 2 3 4", "f 2 3 -9");
    assert_reason(fail(bad.as_bytes(), Obj), 9, "refers to vertex -9");
    let bad = text.replace("f 2 3 4", "f 2 3 0");
    assert_reason(fail(bad.as_bytes(), Obj), 9, "start at 1");
    let bad = text.replace("v 1.0 0.0 0.0", "v 1.0 nan 0.0");
    assert_reason(fail(bad.as_bytes(), Obj), 3, "non-finite coordinate");
    let bad = text.replace("v 1.0 0.0 0.0", "v 1.0 0.0");
    assert_reason(fail(bad.as_bytes(), Obj), 3, "expected 3 coordinates");
    let bad = text.replace("f 2 3 4", "f 2 3");
    assert_reason(fail(bad.as_bytes(), Obj), 9, "face 3 has 2 vertices");
    assert_reason(
        fail(b"\x89PNG\r\n\x1a\n\x00\x00", Obj),
        1,
        "unknown OBJ statement",
    );
}

#[test]
fn sniffing_failure_and_bad_gzip_are_errors() {
    let (line, reason) = match read_mesh_from_bytes(b"hello", None, Path::new("x")) {
        Err(MeshError::Parse { line, reason, .. }) => (line, reason),
        other => panic!("{other:?}"),
    };
    assert_eq!(line, 0);
    assert!(reason.contains("cannot tell"));
    let e = read_mesh_from_bytes(&[0x1f, 0x8b, 8, 0, 1, 2, 3], None, Path::new("x.off.gz"))
        .unwrap_err();
    assert!(e.to_string().contains("gzip"), "{e}");
    // A file on disk with a bad body names the file.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.off");
    std::fs::write(&p, "OFF\n1 0 0\n0.0 0.0\n").unwrap();
    let e = read_mesh(&p).unwrap_err().to_string();
    assert!(e.contains("broken.off:3:"), "{e}");
}
