//! Stereolithography (STL), ascii and binary.
//!
//! STL stores each triangle with its own three corners; the reader welds corners with exactly
//! equal coordinates (`-0.0` equal to `0.0`) into shared vertices, numbered in order of first
//! appearance. Binary is recognised by its size (84 + 50 bytes per declared triangle), so a
//! binary file whose 80-byte header happens to start with "solid" is still read as binary.
//! Hand-written (see the parent module for why; `stl_io`'s reader decides ascii versus binary by
//! the leading "solid " alone and reports no line numbers); `stl_io` writes binary files.

use super::{parse_coord, parse_error, push_fan, show, tokens, Lines};
use crate::{MeshError, TriMesh};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::io::Write;
use std::path::Path;

/// True when `bytes` has exactly the size that its binary STL triangle count declares.
pub fn is_binary_stl(bytes: &[u8]) -> bool {
    binary_count(bytes).is_some_and(|n| 84 + 50 * n as u64 == bytes.len() as u64)
}

/// The triangle count field of a binary STL header, if the file is long enough to have one.
fn binary_count(bytes: &[u8]) -> Option<u32> {
    let b: [u8; 4] = bytes.get(80..84)?.try_into().ok()?;
    Some(u32::from_le_bytes(b))
}

/// Parses STL content (ascii or binary); `path` labels errors.
pub fn read_stl(bytes: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    if is_binary_stl(bytes) {
        return read_binary(bytes, path);
    }
    let trimmed = &bytes[bytes.iter().take_while(|b| b.is_ascii_whitespace()).count()..];
    if trimmed.starts_with(b"solid") {
        return read_ascii(bytes, path);
    }
    Err(parse_error(
        path,
        0,
        match binary_count(bytes) {
            Some(n) => format!(
                "binary STL declares {n} triangles, which need {} bytes, but the file has {} \
                 (truncated file or wrong count?)",
                84 + 50 * n as u64,
                bytes.len()
            ),
            None => format!(
                "{} bytes is too short for binary STL, and the file does not start with \"solid\"",
                bytes.len()
            ),
        },
    ))
}

/// A multiply-rotate hasher (the FxHash scheme) for coordinate bit patterns: several times
/// faster than the default SipHash on the millions of corners of a large STL. Not resistant to
/// deliberate collisions, which can only slow a hostile file down, not corrupt it.
#[derive(Default)]
struct FxHasher(u64);

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    #[inline]
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    #[inline]
    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }

    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
}

/// Merges exactly equal positions into shared vertices.
struct Welder {
    index: HashMap<[u64; 3], u32, BuildHasherDefault<FxHasher>>,
    positions: Vec<[f64; 3]>,
}

impl Welder {
    fn with_capacity(n: usize) -> Self {
        Welder {
            index: HashMap::with_capacity_and_hasher(n, Default::default()),
            positions: Vec::with_capacity(n),
        }
    }

    /// The vertex index of `p`, adding it if new. `p` must be finite.
    #[inline]
    fn add(&mut self, p: [f64; 3]) -> u32 {
        // Adding 0.0 maps -0.0 to +0.0 so that both weld.
        let key = p.map(|c| (c + 0.0).to_bits());
        let next = self.positions.len() as u32;
        *self.index.entry(key).or_insert_with(|| {
            self.positions.push(p);
            next
        })
    }
}

/// Reads binary STL (size already checked).
fn read_binary(bytes: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let n = binary_count(bytes).unwrap_or(0) as usize;
    // Shared vertices number about half the triangles on a closed surface.
    let mut weld = Welder::with_capacity(n / 2 + 3);
    let mut triangles = Vec::with_capacity(n);
    for (f, rec) in bytes[84..].chunks_exact(50).enumerate() {
        let mut t = [0u32; 3];
        for (k, corner) in t.iter_mut().enumerate() {
            let mut p = [0.0; 3];
            for (c, x) in p.iter_mut().enumerate() {
                let o = 12 + 12 * k + 4 * c;
                *x = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]) as f64;
            }
            if !p.iter().all(|x| x.is_finite()) {
                return Err(parse_error(
                    path,
                    0,
                    format!("triangle {f}: non-finite coordinate {p:?}"),
                ));
            }
            *corner = weld.add(p);
        }
        triangles.push(t);
    }
    Ok(TriMesh {
        positions: weld.positions,
        triangles,
    })
}

/// Reads ascii STL: `solid`, then `facet normal`, `outer loop`, `vertex` lines, `endloop`,
/// `endfacet` per triangle, `endsolid`; several solids may follow one another.
fn read_ascii(bytes: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let err = |line: usize, reason: String| parse_error(path, line, reason);
    let mut lines = Lines::new(bytes);
    let mut weld = Welder::with_capacity(bytes.len() / 200 + 3);
    let mut triangles = Vec::new();
    let mut poly: Vec<u32> = Vec::with_capacity(3);
    let mut in_solid = false;
    let expect = |lines: &mut Lines<'_>, word: &[u8], what: &str| match lines.next_content(None) {
        Some((l, line)) => {
            if tokens(line).next() == Some(word) {
                Ok(())
            } else {
                Err(err(
                    l,
                    format!("expected \"{what}\", found \"{}\"", show(line.trim_ascii())),
                ))
            }
        }
        None => Err(err(
            lines.line(),
            format!("file ends where \"{what}\" was expected (truncated file?)"),
        )),
    };
    while let Some((l, line)) = lines.next_content(None) {
        let first = tokens(line).next().unwrap_or_default();
        match (in_solid, first) {
            (false, b"solid") => in_solid = true,
            (false, _) => {
                return Err(err(
                    l,
                    format!("expected \"solid\", found \"{}\"", show(first)),
                ))
            }
            (true, b"endsolid") => in_solid = false,
            (true, b"facet") => {
                let f = triangles.len();
                expect(&mut lines, b"outer", "outer loop")?;
                poly.clear();
                loop {
                    let Some((vl, vline)) = lines.next_content(None) else {
                        return Err(err(
                            lines.line(),
                            format!("file ends inside facet {f} (truncated file?)"),
                        ));
                    };
                    let mut t = tokens(vline);
                    match t.next() {
                        Some(b"vertex") => {
                            let mut p = [0.0; 3];
                            for (k, c) in p.iter_mut().enumerate() {
                                let tok = t.next().ok_or_else(|| {
                                    err(vl, format!("facet {f}: expected 3 coordinates, found {k}"))
                                })?;
                                *c = parse_coord(tok, format_args!("facet {f}"))
                                    .map_err(|r| err(vl, r))?;
                            }
                            poly.push(weld.add(p));
                        }
                        Some(b"endloop") => break,
                        _ => {
                            return Err(err(
                                vl,
                                format!(
                                    "facet {f}: expected \"vertex\" or \"endloop\", found \"{}\"",
                                    show(vline.trim_ascii())
                                ),
                            ))
                        }
                    }
                }
                if poly.len() < 3 {
                    return Err(err(
                        lines.line(),
                        format!("facet {f} has {} vertices (at least 3 needed)", poly.len()),
                    ));
                }
                push_fan(&poly, &mut triangles);
                expect(&mut lines, b"endfacet", "endfacet")?;
            }
            (true, _) => {
                return Err(err(
                    l,
                    format!(
                        "expected \"facet\" or \"endsolid\", found \"{}\"",
                        show(first)
                    ),
                ))
            }
        }
    }
    if in_solid {
        return Err(err(
            lines.line(),
            "file ends before \"endsolid\" (truncated file?)".into(),
        ));
    }
    Ok(TriMesh {
        positions: weld.positions,
        triangles,
    })
}

/// Encodes a mesh as STL: binary (f32, via `stl_io`) or ascii (shortest round-trip f64 text, so
/// an ascii round trip is exact).
pub fn write_stl(mesh: &TriMesh, binary: bool) -> Vec<u8> {
    let normals = mesh.face_normals();
    if binary {
        let tris: Vec<stl_io::Triangle> = (0..mesh.num_faces())
            .map(|f| {
                let c = mesh.corners(f);
                stl_io::Triangle {
                    normal: stl_io::Normal::new(normals[f].map(|x| x as f32)),
                    vertices: c.map(|p| stl_io::Vertex::new(p.map(|x| x as f32))),
                }
            })
            .collect();
        let mut out = Vec::with_capacity(84 + 50 * tris.len());
        // Writes to a Vec cannot fail.
        let _ = stl_io::write_stl(&mut out, tris.iter());
        return out;
    }
    let mut out = Vec::with_capacity(64 + 200 * mesh.num_faces());
    let _ = writeln!(out, "solid nonrigid");
    for (f, n) in normals.iter().enumerate() {
        let _ = writeln!(
            out,
            "  facet normal {:?} {:?} {:?}\n    outer loop",
            n[0], n[1], n[2]
        );
        for p in mesh.corners(f) {
            let _ = writeln!(out, "      vertex {:?} {:?} {:?}", p[0], p[1], p[2]);
        }
        let _ = writeln!(out, "    endloop\n  endfacet");
    }
    let _ = writeln!(out, "endsolid nonrigid");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_corners_are_welded() {
        let text = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
            vertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\n outer loop\n vertex 1 0 0\n\
            vertex 1 1 -0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let m = read_stl(text, Path::new("t.stl")).unwrap();
        assert_eq!(m.num_vertices(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [1, 3, 2]]);
    }

    #[test]
    fn binary_header_starting_with_solid_is_binary() {
        let m = TriMesh {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
        };
        let mut b = write_stl(&m, true);
        b[..6].copy_from_slice(b"solid ");
        assert_eq!(read_stl(&b, Path::new("t.stl")).unwrap(), m);
        b.pop();
        let e = read_stl(&b, Path::new("t.stl")).unwrap_err().to_string();
        assert!(e.contains("t.stl:"), "{e}");
    }
}
