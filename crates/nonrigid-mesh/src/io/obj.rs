//! Wavefront OBJ: `v` positions (a `w` or colour columns are skipped) and `f` polygons
//! (fan-triangulated; `v`, `v/vt`, `v//vn`, `v/vt/vn` corners, negative indices counted back
//! from the latest vertex). Texture coordinates, normals, groups, materials, lines and points are
//! ignored; any other statement is an error, so binary garbage is not read as an empty mesh.
//! Hand-written (see the parent module for why): vertex indices stay global across groups and
//! objects, so a mesh split into groups keeps its shared vertices.

use super::{check_index, parse_coord, parse_error, parse_int, push_fan, show, tokens, Lines};
use crate::{MeshError, TriMesh};
use std::io::Write;
use std::path::Path;

/// Statements that carry nothing for a triangle mesh and are skipped.
const IGNORED: &[&[u8]] = &[
    b"vt",
    b"vn",
    b"vp",
    b"l",
    b"p",
    b"g",
    b"o",
    b"s",
    b"mg",
    b"usemtl",
    b"mtllib",
    b"cstype",
    b"deg",
    b"bmat",
    b"step",
    b"curv",
    b"curv2",
    b"surf",
    b"parm",
    b"trim",
    b"hole",
    b"scrv",
    b"sp",
    b"end",
    b"con",
    b"bevel",
    b"c_interp",
    b"d_interp",
    b"lod",
    b"maplib",
    b"usemap",
    b"shadow_obj",
    b"trace_obj",
    b"ctech",
    b"stech",
    b"call",
    b"csh",
];

/// Parses OBJ content; `path` labels errors.
pub fn read_obj(bytes: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let err = |line: usize, reason: String| parse_error(path, line, reason);
    let mut lines = Lines::new(bytes);
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut poly: Vec<u32> = Vec::new();
    let mut faces = 0usize;
    while let Some((l, line)) = lines.next_content(Some(b'#')) {
        let mut t = tokens(line);
        let kw = t.next().unwrap_or_default();
        match kw {
            b"v" => {
                let i = positions.len();
                let mut p = [0.0; 3];
                for (k, c) in p.iter_mut().enumerate() {
                    let tok = t.next().ok_or_else(|| {
                        err(l, format!("vertex {i}: expected 3 coordinates, found {k}"))
                    })?;
                    *c = parse_coord(tok, format_args!("vertex {i}")).map_err(|r| err(l, r))?;
                }
                positions.push(p);
            }
            b"f" => {
                let f = faces;
                faces += 1;
                poly.clear();
                let nv = positions.len();
                for corner in t {
                    let vtok = corner.split(|&b| b == b'/').next().unwrap_or_default();
                    let v = parse_int(vtok, format_args!("face {f}")).map_err(|r| err(l, r))?;
                    let zero_based = match v {
                        0 => {
                            return Err(err(
                                l,
                                format!("face {f}: vertex index 0 (OBJ indices start at 1)"),
                            ))
                        }
                        v if v > 0 => v - 1,
                        v => nv as i64 + v,
                    };
                    // Report the index as written in the file (1-based or negative).
                    poly.push(check_index(f, zero_based, nv).map_err(|_| {
                        err(
                            l,
                            format!("face {f} refers to vertex {v} but there are {nv} vertices"),
                        )
                    })?);
                }
                if poly.len() < 3 {
                    return Err(err(
                        l,
                        format!("face {f} has {} vertices (at least 3 needed)", poly.len()),
                    ));
                }
                push_fan(&poly, &mut triangles);
            }
            kw if IGNORED.contains(&kw) => {}
            _ => return Err(err(l, format!("unknown OBJ statement \"{}\"", show(kw)))),
        }
    }
    if positions.len() > u32::MAX as usize {
        return Err(err(0, "more vertices than u32 indices can address".into()));
    }
    Ok(TriMesh {
        positions,
        triangles,
    })
}

/// Encodes a mesh as OBJ text with shortest round-trip coordinates (exact round trip).
pub fn write_obj(mesh: &TriMesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(32 * mesh.num_vertices() + 24 * mesh.num_faces() + 32);
    // Writes to a Vec cannot fail.
    let _ = writeln!(out, "# written by nonrigid");
    for p in &mesh.positions {
        let _ = writeln!(out, "v {:?} {:?} {:?}", p[0], p[1], p[2]);
    }
    for t in &mesh.triangles {
        let _ = writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_share_vertices_and_slashes_and_negatives_work() {
        let text = b"mtllib x.mtl\nv 0 0 0\nv 1 0 0 1.0\nv 1 1 0\nv 0 1 0 0.5 0.5 0.5\n\
            vt 0 0\nvn 0 0 1\ng a\nf 1/1/1 2/1/1 3/1/1\ng b\nf -4//1 -2//1 -1//1\n";
        let m = read_obj(text, Path::new("t.obj")).unwrap();
        assert_eq!(m.num_vertices(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn bad_statements_and_indices_are_errors() {
        let e = read_obj(b"v 0 0 0\nf 1 2 3\n", Path::new("t.obj")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.obj:2: face 0 refers to vertex 2 but there are 1 vertices"
        );
        let e = read_obj(b"\x00\x01garbage", Path::new("t.obj")).unwrap_err();
        assert!(e.to_string().contains("unknown OBJ statement"));
    }
}
