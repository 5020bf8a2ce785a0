//! Mesh file formats: OFF, OBJ, PLY (ascii and binary little/big endian) and STL (ascii and
//! binary), each optionally gzip-compressed.
//!
//! The format is chosen by the file's extension (`.off`, `.obj`, `.ply`, `.stl`, each optionally
//! followed by `.gz`), else sniffed from the content; gzip is recognised by its magic bytes
//! whatever the name says.
//!
//! The readers are hand-written rather than wrapped around `ply-rs-bw`, `tobj` and `stl_io`, for
//! three reasons: (1) speed: a 1M-face binary PLY or OFF must load in well under a second, which
//! needs tight loops over the raw bytes without per-element maps or property dictionaries;
//! (2) safety on hostile input: every declared count is checked against the bytes that remain
//! *before* anything is allocated, so a 30-byte file claiming 4 billion faces fails at once;
//! (3) errors: each names the file, the 1-based line (0 for binary data) and the element at
//! fault. `tobj` also re-indexes vertices per object/group, which would split a mesh along its
//! group boundaries. The crates remain in use as writers (`stl_io` for binary STL) and as
//! independent cross-checks in the tests.
//!
//! ```
//! use nonrigid_mesh::io::{read_mesh_from_bytes, write_mesh_to_vec, Encoding, MeshFormat};
//! use nonrigid_mesh::primitives::cube;
//! use std::path::Path;
//! let bytes = write_mesh_to_vec(&cube(), MeshFormat::Ply, Encoding::BinaryLittleEndian);
//! let back = read_mesh_from_bytes(&bytes, None, Path::new("cube.ply")).unwrap();
//! assert_eq!(back, cube());
//! ```

pub mod obj;
pub mod off;
pub mod ply;
pub mod stl;

use crate::{MeshError, TriMesh};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// A mesh file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MeshFormat {
    /// Object File Format (Geomview; the SHREC benchmarks' format).
    Off,
    /// Wavefront OBJ.
    Obj,
    /// Stanford PLY.
    Ply,
    /// Stereolithography STL.
    Stl,
}

/// How a writer encodes a format that has several encodings (PLY, STL).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Encoding {
    /// Text. OFF and OBJ are always text.
    Ascii,
    /// Binary little endian (the default; STL binary is always little endian).
    #[default]
    BinaryLittleEndian,
    /// Binary big endian (PLY only; STL falls back to little endian).
    BinaryBigEndian,
}

impl MeshFormat {
    /// All formats.
    pub const ALL: [MeshFormat; 4] = [
        MeshFormat::Off,
        MeshFormat::Obj,
        MeshFormat::Ply,
        MeshFormat::Stl,
    ];

    /// The usual file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Off => "off",
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
            MeshFormat::Stl => "stl",
        }
    }

    /// The format named by an extension (case-insensitive, without the dot).
    pub fn from_extension(ext: &str) -> Option<MeshFormat> {
        match ext.to_ascii_lowercase().as_str() {
            "off" => Some(MeshFormat::Off),
            "obj" => Some(MeshFormat::Obj),
            "ply" => Some(MeshFormat::Ply),
            "stl" => Some(MeshFormat::Stl),
            _ => None,
        }
    }

    /// The format and gzip flag named by a path: `x.off` gives `(Some(Off), false)`, `x.ply.gz`
    /// gives `(Some(Ply), true)`, `x.gz` gives `(None, true)`.
    pub fn from_path(path: &Path) -> (Option<MeshFormat>, bool) {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let (stem, gz) = match name.strip_suffix(".gz") {
            Some(s) => (s.to_string(), true),
            None => (name, false),
        };
        let format = stem
            .rsplit_once('.')
            .and_then(|(_, ext)| MeshFormat::from_extension(ext));
        (format, gz)
    }

    /// Guesses the format of (decompressed) file content, or `None` when nothing matches.
    pub fn sniff(bytes: &[u8]) -> Option<MeshFormat> {
        if bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n") {
            return Some(MeshFormat::Ply);
        }
        if stl::is_binary_stl(bytes) {
            return Some(MeshFormat::Stl);
        }
        // The first token that is not a comment decides among the text formats.
        let (_, line) = Lines::new(bytes).next_content(Some(b'#'))?;
        let first = tokens(line).next()?;
        if first.ends_with(b"OFF") || first.ends_with(b"off") {
            return Some(MeshFormat::Off);
        }
        match first {
            b"solid" => Some(MeshFormat::Stl),
            b"v" | b"vn" | b"vt" | b"f" | b"o" | b"g" | b"s" | b"mtllib" | b"usemtl" => {
                Some(MeshFormat::Obj)
            }
            _ => None,
        }
    }
}

impl std::fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.extension())
    }
}

/// Reads a mesh file; the format comes from the extension, else from the content.
pub fn read_mesh(path: &Path) -> Result<TriMesh, MeshError> {
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_mesh_from_bytes(&bytes, MeshFormat::from_path(path).0, path)
}

/// Parses a mesh from file content (gzip-compressed or not). `format` overrides sniffing;
/// `path_for_errors` only labels error messages.
pub fn read_mesh_from_bytes(
    bytes: &[u8],
    format: Option<MeshFormat>,
    path_for_errors: &Path,
) -> Result<TriMesh, MeshError> {
    let decompressed;
    let bytes = if is_gzip(bytes) {
        decompressed = gunzip(bytes, path_for_errors)?;
        &decompressed[..]
    } else {
        bytes
    };
    let format = match format.or_else(|| MeshFormat::sniff(bytes)) {
        Some(f) => f,
        None => {
            return Err(parse_error(
                path_for_errors,
                0,
                "cannot tell the mesh format (expected OFF, OBJ, PLY or STL content)",
            ))
        }
    };
    match format {
        MeshFormat::Off => off::read_off(bytes, path_for_errors),
        MeshFormat::Obj => obj::read_obj(bytes, path_for_errors),
        MeshFormat::Ply => ply::read_ply(bytes, path_for_errors),
        MeshFormat::Stl => stl::read_stl(bytes, path_for_errors),
    }
}

/// Encodes a mesh in memory. `encoding` matters for PLY and STL only (OFF and OBJ are text).
pub fn write_mesh_to_vec(mesh: &TriMesh, format: MeshFormat, encoding: Encoding) -> Vec<u8> {
    match format {
        MeshFormat::Off => off::write_off(mesh),
        MeshFormat::Obj => obj::write_obj(mesh),
        MeshFormat::Ply => ply::write_ply(mesh, encoding),
        MeshFormat::Stl => stl::write_stl(mesh, encoding != Encoding::Ascii),
    }
}

/// Writes a mesh file (atomically) in the format its extension names, binary where the format
/// allows; a `.gz` suffix compresses.
pub fn write_mesh(path: &Path, mesh: &TriMesh) -> Result<(), MeshError> {
    write_mesh_with(path, mesh, None, Encoding::default())
}

/// Writes a mesh file (atomically) with an explicit format (else from the extension) and
/// encoding; a `.gz` suffix compresses.
pub fn write_mesh_with(
    path: &Path,
    mesh: &TriMesh,
    format: Option<MeshFormat>,
    encoding: Encoding,
) -> Result<(), MeshError> {
    let (from_ext, gz) = MeshFormat::from_path(path);
    let Some(format) = format.or(from_ext) else {
        return Err(MeshError::Invalid(format!(
            "{}: cannot tell the output format from the file name (use .off, .obj, .ply or .stl, \
             optionally with .gz)",
            path.display()
        )));
    };
    let mut bytes = write_mesh_to_vec(mesh, format, encoding);
    if gz {
        bytes = gzip(&bytes);
    }
    crate::cache::write_atomic(path, &bytes).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// True when `bytes` start with the gzip magic number.
pub fn is_gzip(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0x1f, 0x8b])
}

/// Decompresses gzip data (all members).
fn gunzip(bytes: &[u8], path: &Path) -> Result<Vec<u8>, MeshError> {
    let mut out = Vec::new();
    flate2::read::MultiGzDecoder::new(bytes)
        .read_to_end(&mut out)
        .map_err(|e| parse_error(path, 0, format!("bad gzip data: {e}")))?;
    Ok(out)
}

/// Gzip-compresses data.
fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    // Writing to a Vec cannot fail.
    enc.write_all(bytes).expect("write to Vec");
    enc.finish().expect("write to Vec")
}

/// A [`MeshError::Parse`].
pub(crate) fn parse_error(path: &Path, line: usize, reason: impl Into<String>) -> MeshError {
    MeshError::Parse {
        path: PathBuf::from(path),
        line,
        reason: reason.into(),
    }
}

/// Line-by-line cursor over text content that counts 1-based line numbers.
pub(crate) struct Lines<'a> {
    rest: &'a [u8],
    line: usize,
}

impl<'a> Lines<'a> {
    /// A cursor at the start of `bytes`.
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Lines {
            rest: bytes,
            line: 0,
        }
    }

    /// The number of the line last returned (0 before the first).
    pub(crate) fn line(&self) -> usize {
        self.line
    }

    /// Bytes not yet consumed.
    pub(crate) fn remaining(&self) -> usize {
        self.rest.len()
    }

    /// The next raw line without its terminator (`\n` or `\r\n`).
    pub(crate) fn next_raw(&mut self) -> Option<&'a [u8]> {
        if self.rest.is_empty() {
            return None;
        }
        self.line += 1;
        let (line, rest) = match self.rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&self.rest[..i], &self.rest[i + 1..]),
            None => (self.rest, &self.rest[self.rest.len()..]),
        };
        self.rest = rest;
        Some(line.strip_suffix(b"\r").unwrap_or(line))
    }

    /// The next line with any comment (from `comment` to the end) removed that still holds a
    /// token, with its line number.
    pub(crate) fn next_content(&mut self, comment: Option<u8>) -> Option<(usize, &'a [u8])> {
        while let Some(mut line) = self.next_raw() {
            if let Some(c) = comment {
                if let Some(i) = line.iter().position(|&b| b == c) {
                    line = &line[..i];
                }
            }
            if line.iter().any(|b| !b.is_ascii_whitespace()) {
                return Some((self.line, line));
            }
        }
        None
    }
}

/// Whitespace-separated tokens of a line.
pub(crate) fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

/// A token shown in an error message (lossy, shortened).
pub(crate) fn show(tok: &[u8]) -> String {
    let s = String::from_utf8_lossy(&tok[..tok.len().min(40)]).into_owned();
    if tok.len() > 40 {
        format!("{s}...")
    } else {
        s
    }
}

/// Parses a finite f64 token; the error text names `what` (formatted only on error, so the hot
/// loops allocate nothing).
pub(crate) fn parse_coord(tok: &[u8], what: std::fmt::Arguments<'_>) -> Result<f64, String> {
    let v: f64 = std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| format!("{what}: expected a number, found \"{}\"", show(tok)))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{what}: non-finite coordinate \"{}\"", show(tok)))
    }
}

/// Parses an integer token; the error text names `what`.
pub(crate) fn parse_int(tok: &[u8], what: std::fmt::Arguments<'_>) -> Result<i64, String> {
    std::str::from_utf8(tok)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| format!("{what}: expected an integer, found \"{}\"", show(tok)))
}

/// Parses a non-negative count that fits a u32 index.
pub(crate) fn parse_count(tok: &[u8], what: &str) -> Result<usize, String> {
    let v = parse_int(tok, format_args!("{what}"))?;
    if v < 0 {
        Err(format!("negative {what} {v}"))
    } else if v > u32::MAX as i64 {
        Err(format!("{what} {v} exceeds the u32 index range"))
    } else {
        Ok(v as usize)
    }
}

/// Checks a 0-based vertex index of face `face` against the vertex count.
#[inline]
pub(crate) fn check_index(face: usize, v: i64, nv: usize) -> Result<u32, String> {
    if v < 0 || v as u64 >= nv as u64 {
        Err(format!(
            "face {face} refers to vertex {v} but there are {nv} vertices"
        ))
    } else {
        Ok(v as u32)
    }
}

/// Appends the fan triangulation of a polygon (at least 3 corners) to `out`.
#[inline]
pub(crate) fn push_fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len() - 1 {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_from_path_handles_gz_and_case() {
        assert_eq!(
            MeshFormat::from_path(Path::new("a/b.OFF")),
            (Some(MeshFormat::Off), false)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("b.ply.gz")),
            (Some(MeshFormat::Ply), true)
        );
        assert_eq!(MeshFormat::from_path(Path::new("b.gz")), (None, true));
        assert_eq!(MeshFormat::from_path(Path::new("mesh")), (None, false));
    }

    #[test]
    fn sniffing_recognises_each_format() {
        assert_eq!(MeshFormat::sniff(b"# c\n\nCOFF\n"), Some(MeshFormat::Off));
        assert_eq!(MeshFormat::sniff(b"ply\nformat"), Some(MeshFormat::Ply));
        assert_eq!(MeshFormat::sniff(b"solid x\n"), Some(MeshFormat::Stl));
        assert_eq!(
            MeshFormat::sniff(b"# blender\nv 0 0 0\n"),
            Some(MeshFormat::Obj)
        );
        assert_eq!(MeshFormat::sniff(b"hello world"), None);
        assert_eq!(MeshFormat::sniff(b""), None);
    }

    #[test]
    fn lines_count_and_strip_comments() {
        let mut l = Lines::new(b"a\r\n# x\n\n b # c\nlast");
        assert_eq!(l.next_content(Some(b'#')), Some((1, &b"a"[..])));
        assert_eq!(l.next_content(Some(b'#')), Some((4, &b" b "[..])));
        assert_eq!(l.next_content(Some(b'#')), Some((5, &b"last"[..])));
        assert_eq!(l.next_content(Some(b'#')), None);
    }
}
