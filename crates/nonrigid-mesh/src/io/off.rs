//! The Object File Format (OFF) of Geomview, used by the SHREC benchmarks.
//!
//! Accepted: `#` comments anywhere, blank lines, `\r\n` endings, the header keyword with
//! optional `ST`, `C` and `N` prefixes (`OFF`, `NOFF`, `COFF`, `CNOFF`, `STOFF`, ...; extra
//! per-vertex columns are skipped), a missing header keyword, counts on the header line or the
//! next, polygons (fan-triangulated) and per-face colour columns (ignored). Rejected with an
//! error: binary OFF, 4D and n-dimensional OFF, and any malformed content. Hand-written (see
//! the parent module for why).

use super::{
    check_index, parse_coord, parse_count, parse_error, parse_int, push_fan, show, tokens, Lines,
};
use crate::{MeshError, TriMesh};
use std::io::Write;
use std::path::Path;

/// The fewest bytes one vertex line can take ("0 0 0\n").
const MIN_VERTEX_BYTES: usize = 6;
/// The fewest bytes one face line can take ("3 0 0 0\n").
const MIN_FACE_BYTES: usize = 8;

/// Parses OFF content; `path` labels errors.
pub fn read_off(bytes: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let mut lines = Lines::new(bytes);
    let err = |line: usize, reason: String| parse_error(path, line, reason);
    let comment = Some(b'#');

    // Header keyword, possibly followed by the counts.
    let Some((hline, header)) = lines.next_content(comment) else {
        return Err(err(0, "empty file: expected an OFF header".into()));
    };
    let mut htoks = tokens(header);
    let first = htoks.next().unwrap_or_default();
    let (count_line, counts): (usize, Vec<&[u8]>) = if let Some(prefix) = first
        .strip_suffix(b"OFF")
        .or_else(|| first.strip_suffix(b"off"))
    {
        check_prefix(prefix).map_err(|r| err(hline, r))?;
        let rest: Vec<&[u8]> = htoks.collect();
        if rest
            .first()
            .is_some_and(|t| t.eq_ignore_ascii_case(b"BINARY"))
        {
            return Err(err(hline, "binary OFF is not supported".into()));
        }
        if rest.is_empty() {
            match lines.next_content(comment) {
                Some((l, c)) => (l, tokens(c).collect()),
                None => {
                    return Err(err(
                        hline,
                        "file ends before the vertex and face counts".into(),
                    ))
                }
            }
        } else {
            (hline, rest)
        }
    } else if parse_int(first, format_args!("")).is_ok() {
        // The header keyword is optional: the first line holds the counts.
        (hline, tokens(header).collect())
    } else {
        return Err(err(
            hline,
            format!("expected an OFF header, found \"{}\"", show(first)),
        ));
    };
    if counts.len() < 2 {
        return Err(err(
            count_line,
            "expected vertex, face and edge counts".into(),
        ));
    }
    let nv = parse_count(counts[0], "vertex count").map_err(|r| err(count_line, r))?;
    let nf = parse_count(counts[1], "face count").map_err(|r| err(count_line, r))?;
    if let Some(ne) = counts.get(2) {
        parse_int(ne, format_args!("edge count")).map_err(|r| err(count_line, r))?;
    }
    // Refuse before allocating when the counts cannot fit in what is left of the file.
    let need = (nv as u128) * MIN_VERTEX_BYTES as u128 + (nf as u128) * MIN_FACE_BYTES as u128;
    if need > lines.remaining() as u128 + 1 {
        return Err(err(
            count_line,
            format!(
                "header declares {nv} vertices and {nf} faces, which need at least {need} bytes, \
                 but only {} remain (wrong counts or truncated file)",
                lines.remaining()
            ),
        ));
    }

    let mut positions = Vec::with_capacity(nv);
    for i in 0..nv {
        let Some((l, line)) = lines.next_content(comment) else {
            return Err(err(
                lines.line(),
                format!("file ends after {i} of {nv} vertices (truncated file?)"),
            ));
        };
        let mut t = tokens(line);
        let mut p = [0.0; 3];
        for (k, c) in p.iter_mut().enumerate() {
            let Some(tok) = t.next() else {
                return Err(err(
                    l,
                    format!("vertex {i}: expected 3 coordinates, found {k}"),
                ));
            };
            *c = parse_coord(tok, format_args!("vertex {i}")).map_err(|r| err(l, r))?;
        }
        positions.push(p);
    }

    let mut triangles = Vec::with_capacity(nf);
    let mut poly: Vec<u32> = Vec::with_capacity(8);
    for f in 0..nf {
        let Some((l, line)) = lines.next_content(comment) else {
            return Err(err(
                lines.line(),
                format!("file ends after {f} of {nf} faces (truncated file?)"),
            ));
        };
        let mut t = tokens(line);
        // The line has a token, so `next` succeeds.
        let n = parse_int(
            t.next().unwrap_or_default(),
            format_args!("face {f} vertex count"),
        )
        .map_err(|r| err(l, r))?;
        if n < 3 {
            return Err(err(
                l,
                format!("face {f} has {n} vertices (at least 3 needed)"),
            ));
        }
        poly.clear();
        for k in 0..n {
            let Some(tok) = t.next() else {
                return Err(err(
                    l,
                    format!("face {f} declares {n} vertices but lists {k}"),
                ));
            };
            let v = parse_int(tok, format_args!("face {f}")).map_err(|r| err(l, r))?;
            poly.push(check_index(f, v, nv).map_err(|r| err(l, r))?);
        }
        push_fan(&poly, &mut triangles);
    }
    if let Some((l, _)) = lines.next_content(comment) {
        return Err(err(
            l,
            format!("unexpected content after the last of {nf} faces (wrong face count?)"),
        ));
    }
    Ok(TriMesh {
        positions,
        triangles,
    })
}

/// Accepts the OFF keyword prefixes `ST`, `C`, `N` (in that order, each optional).
fn check_prefix(prefix: &[u8]) -> Result<(), String> {
    let mut rest = prefix;
    for p in [&b"ST"[..], b"C", b"N"] {
        if let Some(r) = rest.strip_prefix(p) {
            rest = r;
        }
    }
    match rest {
        b"" => Ok(()),
        b"4" | b"n" | b"4n" => Err(format!(
            "{}OFF: only 3-dimensional OFF is supported",
            show(prefix)
        )),
        _ => Err(format!("unknown OFF variant \"{}OFF\"", show(prefix))),
    }
}

/// Encodes a mesh as OFF text; coordinates are written in shortest round-trip form, so reading
/// the result back gives exactly the same f64 values.
pub fn write_off(mesh: &TriMesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(32 * mesh.num_vertices() + 24 * mesh.num_faces() + 32);
    // Writes to a Vec cannot fail.
    let _ = writeln!(out, "OFF\n{} {} 0", mesh.num_vertices(), mesh.num_faces());
    for p in &mesh.positions {
        let _ = writeln!(out, "{:?} {:?} {:?}", p[0], p[1], p[2]);
    }
    for t in &mesh.triangles {
        let _ = writeln!(out, "3 {} {} {}", t[0], t[1], t[2]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(s: &str) -> Result<TriMesh, MeshError> {
        read_off(s.as_bytes(), Path::new("t.off"))
    }

    #[test]
    fn variants_comments_and_polygons() {
        let text = "# a comment\n\nCNOFF 4 1 0 # counts here\n\
                    0 0 0  0 0 1  1 0 0 1\n1 0 0 0 0 1 1 0 0 1\n\
                    1 1 0 0 0 1 1 0 0 1\n0 1 0 0 0 1 1 0 0 1\n\n4 0 1 2 3 255 0 0\n";
        let m = read(text).unwrap();
        assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn counts_on_next_line_and_no_header() {
        let a = read("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        let b = read("3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2").unwrap();
        assert_eq!(a, b);
        assert_eq!(a.num_faces(), 1);
    }

    #[test]
    fn errors_name_the_line() {
        let e = read("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.off:6: face 0 refers to vertex 7 but there are 3 vertices"
        );
        let e = read("OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n").unwrap_err();
        assert!(
            e.to_string().starts_with("t.off:4: vertex 1: non-finite"),
            "{e}"
        );
        let e = read("OFF 3 1 0\n0.0 0.0 0.0\n1.0 0.0\n0.0 1.0 0.0\n3 0 1 2\n").unwrap_err();
        assert!(
            e.to_string()
                .contains("t.off:3: vertex 1: expected 3 coordinates"),
            "{e}"
        );
    }

    #[test]
    fn binary_and_4d_off_are_refused() {
        assert!(read("OFF BINARY\n")
            .unwrap_err()
            .to_string()
            .contains("binary"));
        assert!(read("4OFF\n1 0 0\n0 0 0 0\n")
            .unwrap_err()
            .to_string()
            .contains("3-dim"));
    }
}
