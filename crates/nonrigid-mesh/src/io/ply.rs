//! The Stanford polygon format (PLY): ascii, binary little endian and binary big endian.
//!
//! The reader takes `x`, `y`, `z` from the `vertex` element (any scalar type; other vertex
//! properties are skipped) and polygons from the `vertex_indices` (or `vertex_index`) list of
//! the `face` element (fan-triangulated; other face properties are skipped); other elements are
//! skipped whatever their position. Every element count is checked against the bytes left
//! before anything is allocated. The writer emits double coordinates, so a round trip is exact.
//! Hand-written (see the parent module for why): the binary loops read fields at fixed offsets
//! straight from the byte slice.

use super::Encoding;
use super::{
    check_index, parse_coord, parse_count, parse_error, parse_int, push_fan, show, tokens, Lines,
};
use crate::{MeshError, TriMesh};
use std::io::Write;
use std::path::Path;

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn from_name(name: &[u8]) -> Option<Scalar> {
        Some(match name {
            b"char" | b"int8" => Scalar::I8,
            b"uchar" | b"uint8" => Scalar::U8,
            b"short" | b"int16" => Scalar::I16,
            b"ushort" | b"uint16" => Scalar::U16,
            b"int" | b"int32" => Scalar::I32,
            b"uint" | b"uint32" => Scalar::U32,
            b"float" | b"float32" => Scalar::F32,
            b"double" | b"float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_int(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// Reads a value as f64 from the start of `b` (which holds at least `size` bytes).
    #[inline]
    fn read_f64(self, b: &[u8], be: bool) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().unwrap_or([0; $n]);
                (if be {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            Scalar::F32 => rd!(f32, 4),
            Scalar::F64 => rd!(f64, 8),
        }
    }

    /// Reads an integer value (the type is an integer type) from the start of `b`.
    #[inline]
    fn read_i64(self, b: &[u8], be: bool) -> i64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().unwrap_or([0; $n]);
                (if be {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as i64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as i64,
            Scalar::U8 => b[0] as i64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            // Float types are refused for counts and indices when the header is parsed.
            Scalar::F32 | Scalar::F64 => self.read_f64(b, be) as i64,
        }
    }
}

/// One property of an element.
#[derive(Debug, Clone)]
enum Prop {
    Scalar {
        name: Vec<u8>,
        ty: Scalar,
    },
    List {
        name: Vec<u8>,
        count: Scalar,
        item: Scalar,
    },
}

impl Prop {
    fn name(&self) -> &[u8] {
        match self {
            Prop::Scalar { name, .. } | Prop::List { name, .. } => name,
        }
    }
}

/// One element declaration.
#[derive(Debug, Clone)]
struct Element {
    name: Vec<u8>,
    count: usize,
    props: Vec<Prop>,
    line: usize,
}

impl Element {
    /// The fewest bytes one binary row can take (lists empty).
    fn min_binary_row(&self) -> usize {
        self.props
            .iter()
            .map(|p| match p {
                Prop::Scalar { ty, .. } => ty.size(),
                Prop::List { count, .. } => count.size(),
            })
            .sum()
    }

    /// The byte size of every row when all properties are scalars.
    fn fixed_stride(&self) -> Option<usize> {
        self.props
            .iter()
            .all(|p| matches!(p, Prop::Scalar { .. }))
            .then(|| self.min_binary_row())
    }
}

/// The body encoding named in the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Body {
    Ascii,
    Binary { be: bool },
}

/// What the reader takes from the vertex and face elements.
struct Roles {
    /// Index of the vertex element and the property indices of x, y, z.
    vertex: Option<(usize, [usize; 3])>,
    /// Index of the face element and the property index of its vertex list.
    face: Option<(usize, usize)>,
}

/// Parses PLY content; `path` labels errors.
pub fn read_ply(bytes: &[u8], path: &Path) -> Result<TriMesh, MeshError> {
    let err = |line: usize, reason: String| parse_error(path, line, reason);
    let mut lines = Lines::new(bytes);
    if lines.next_raw() != Some(b"ply") {
        return Err(err(
            1,
            "not a PLY file: the first line must be \"ply\"".into(),
        ));
    }
    let mut body = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut ended = false;
    while let Some(raw) = lines.next_raw() {
        let l = lines.line();
        let mut t = tokens(raw);
        let Some(kw) = t.next() else { continue };
        match kw {
            b"comment" | b"obj_info" => {}
            b"format" => {
                let f = t.next().unwrap_or_default();
                body = Some(match f {
                    b"ascii" => Body::Ascii,
                    b"binary_little_endian" => Body::Binary { be: false },
                    b"binary_big_endian" => Body::Binary { be: true },
                    _ => return Err(err(l, format!("unknown PLY format \"{}\"", show(f)))),
                });
            }
            b"element" => {
                let (Some(name), Some(count)) = (t.next(), t.next()) else {
                    return Err(err(l, "expected \"element NAME COUNT\"".into()));
                };
                let count = parse_count(count, "element count").map_err(|r| err(l, r))?;
                elements.push(Element {
                    name: name.to_vec(),
                    count,
                    props: Vec::new(),
                    line: l,
                });
            }
            b"property" => {
                let Some(e) = elements.last_mut() else {
                    return Err(err(l, "property before any element".into()));
                };
                let words: Vec<&[u8]> = t.collect();
                let ty_of = |w: &[u8]| {
                    Scalar::from_name(w)
                        .ok_or_else(|| err(l, format!("unknown property type \"{}\"", show(w))))
                };
                let prop = match words.as_slice() {
                    [b"list", c, i, name] => {
                        let (count, item) = (ty_of(c)?, ty_of(i)?);
                        if !count.is_int() {
                            return Err(err(l, "list count type must be an integer type".into()));
                        }
                        Prop::List {
                            name: name.to_vec(),
                            count,
                            item,
                        }
                    }
                    [ty, name] => Prop::Scalar {
                        name: name.to_vec(),
                        ty: ty_of(ty)?,
                    },
                    _ => return Err(err(l, "expected \"property TYPE NAME\" or \"property list COUNT_TYPE ITEM_TYPE NAME\"".into())),
                };
                e.props.push(prop);
            }
            b"end_header" => {
                ended = true;
                break;
            }
            _ => return Err(err(l, format!("unknown PLY header line \"{}\"", show(kw)))),
        }
    }
    if !ended {
        return Err(err(lines.line(), "file ends before \"end_header\"".into()));
    }
    let header_lines = lines.line();
    let Some(body) = body else {
        return Err(err(header_lines, "header has no \"format\" line".into()));
    };
    let roles = find_roles(&elements).map_err(|(l, r)| err(l, r))?;

    // Refuse before allocating when the counts cannot fit in what is left of the file.
    let rest = lines.remaining();
    let need: u128 = elements
        .iter()
        .map(|e| {
            let row = match body {
                Body::Ascii => 2 * e.props.len().max(1),
                Body::Binary { .. } => e.min_binary_row(),
            };
            e.count as u128 * row as u128
        })
        .sum();
    if need > rest as u128 + 1 {
        return Err(err(
            header_lines,
            format!(
                "header declares elements that need at least {need} bytes, but only {rest} remain \
                 (wrong counts or truncated file)"
            ),
        ));
    }
    let nv = roles.vertex.map_or(0, |(e, _)| elements[e].count);
    let mut out = TriMesh {
        positions: Vec::with_capacity(nv),
        triangles: Vec::with_capacity(roles.face.map_or(0, |(e, _)| elements[e].count)),
    };
    match body {
        Body::Ascii => read_ascii_body(&mut lines, &elements, &roles, nv, &mut out)
            .map_err(|(l, r)| err(l, r))?,
        Body::Binary { be } => read_binary_body(
            &bytes[bytes.len() - rest..],
            be,
            &elements,
            &roles,
            nv,
            &mut out,
        )
        .map_err(|r| err(0, r))?,
    }
    Ok(out)
}

/// Finds the vertex coordinates and the face index list among the declared elements.
fn find_roles(elements: &[Element]) -> Result<Roles, (usize, String)> {
    let mut roles = Roles {
        vertex: None,
        face: None,
    };
    for (ei, e) in elements.iter().enumerate() {
        match e.name.as_slice() {
            b"vertex" if roles.vertex.is_none() => {
                let mut xyz = [usize::MAX; 3];
                for (k, axis) in [b"x", b"y", b"z"].iter().enumerate() {
                    let found = e
                        .props
                        .iter()
                        .position(|p| p.name() == &axis[..] && matches!(p, Prop::Scalar { .. }));
                    match found {
                        Some(i) => xyz[k] = i,
                        None => {
                            return Err((
                                e.line,
                                format!(
                                    "vertex element lacks a scalar property \"{}\"",
                                    axis[0] as char
                                ),
                            ))
                        }
                    }
                }
                roles.vertex = Some((ei, xyz));
            }
            b"face" if roles.face.is_none() => {
                let found = e.props.iter().position(|p| {
                    matches!(p, Prop::List { .. })
                        && matches!(p.name(), b"vertex_indices" | b"vertex_index")
                });
                match found {
                    Some(i) => {
                        if let Prop::List { item, .. } = e.props[i] {
                            if !item.is_int() {
                                return Err((
                                    e.line,
                                    "face vertex indices must have an integer type".into(),
                                ));
                            }
                        }
                        roles.face = Some((ei, i));
                    }
                    None if e.count == 0 => {}
                    None => {
                        return Err((
                            e.line,
                            "face element lacks a \"vertex_indices\" list".into(),
                        ))
                    }
                }
            }
            _ => {}
        }
    }
    if roles.vertex.is_none() && roles.face.is_some() {
        return Err((0, "faces but no vertex element".into()));
    }
    Ok(roles)
}

/// Reads an ascii body: one element row per line.
fn read_ascii_body<'a>(
    lines: &mut Lines<'a>,
    elements: &[Element],
    roles: &Roles,
    nv: usize,
    out: &mut TriMesh,
) -> Result<(), (usize, String)> {
    let mut poly: Vec<u32> = Vec::new();
    for (ei, e) in elements.iter().enumerate() {
        let is_vertex = roles.vertex.is_some_and(|(v, _)| v == ei);
        let face_list = roles.face.filter(|&(f, _)| f == ei).map(|(_, p)| p);
        let ename = show(&e.name);
        for row in 0..e.count {
            let Some((l, line)) = lines.next_content(None) else {
                return Err((
                    lines.line(),
                    format!(
                        "file ends after {row} of {} \"{ename}\" rows (truncated file?)",
                        e.count,
                    ),
                ));
            };
            let mut t = tokens(line);
            let next = |t: &mut dyn Iterator<Item = &'a [u8]>| {
                t.next().ok_or_else(|| {
                    (
                        l,
                        format!("{ename} {row}: fewer values than the header declares"),
                    )
                })
            };
            let mut p = [0.0; 3];
            for (pi, prop) in e.props.iter().enumerate() {
                match prop {
                    Prop::Scalar { .. } => {
                        let tok = next(&mut t)?;
                        if let Some((_, xyz)) = roles.vertex.filter(|_| is_vertex) {
                            if let Some(k) = xyz.iter().position(|&x| x == pi) {
                                p[k] = parse_coord(tok, format_args!("{ename} {row}"))
                                    .map_err(|r| (l, r))?;
                            }
                        }
                    }
                    Prop::List { .. } => {
                        let n = parse_count(next(&mut t)?, "list length")
                            .map_err(|r| (l, format!("{ename} {row}: {r}")))?;
                        if face_list == Some(pi) {
                            if n < 3 {
                                return Err((
                                    l,
                                    format!("face {row} has {n} vertices (at least 3 needed)"),
                                ));
                            }
                            poly.clear();
                            for _ in 0..n {
                                let v = parse_int(next(&mut t)?, format_args!("{ename} {row}"))
                                    .map_err(|r| (l, r))?;
                                poly.push(check_index(row, v, nv).map_err(|r| (l, r))?);
                            }
                            push_fan(&poly, &mut out.triangles);
                        } else {
                            for _ in 0..n {
                                next(&mut t)?;
                            }
                        }
                    }
                }
            }
            if t.next().is_some() {
                return Err((
                    l,
                    format!("{ename} {row}: more values than the header declares"),
                ));
            }
            if is_vertex {
                out.positions.push(p);
            }
        }
    }
    if let Some((l, _)) = lines.next_content(None) {
        return Err((
            l,
            "unexpected content after the last element (wrong counts?)".into(),
        ));
    }
    Ok(())
}

/// Reads a binary body.
fn read_binary_body(
    body: &[u8],
    be: bool,
    elements: &[Element],
    roles: &Roles,
    nv: usize,
    out: &mut TriMesh,
) -> Result<(), String> {
    let mut pos = 0usize;
    let truncated = |e: &Element, row: usize| {
        format!(
            "binary data ends in \"{}\" row {row} of {} (truncated file?)",
            show(&e.name),
            e.count
        )
    };
    let mut poly: Vec<u32> = Vec::new();
    for (ei, e) in elements.iter().enumerate() {
        let is_vertex = roles.vertex.is_some_and(|(v, _)| v == ei);
        let face_list = roles.face.filter(|&(f, _)| f == ei).map(|(_, p)| p);
        // Fast path: fixed-size rows (always for plain vertices and for skipped elements).
        if let Some(stride) = e.fixed_stride() {
            let len = stride * e.count;
            let Some(rows) = body.get(pos..pos + len) else {
                return Err(truncated(e, (body.len() - pos) / stride.max(1)));
            };
            if let Some((_, xyz)) = roles.vertex.filter(|_| is_vertex) {
                let mut offs = [(0usize, Scalar::U8); 3];
                for k in 0..3 {
                    let off: usize = e.props[..xyz[k]].iter().map(prop_size).sum();
                    let Prop::Scalar { ty, .. } = e.props[xyz[k]] else {
                        unreachable!("roles hold scalar x, y, z")
                    };
                    offs[k] = (off, ty);
                }
                for (row, r) in rows.chunks_exact(stride.max(1)).enumerate() {
                    let mut p = [0.0; 3];
                    for k in 0..3 {
                        let (off, ty) = offs[k];
                        p[k] = ty.read_f64(&r[off..], be);
                    }
                    if !p.iter().all(|c| c.is_finite()) {
                        return Err(format!("vertex {row}: non-finite coordinate {p:?}"));
                    }
                    out.positions.push(p);
                }
            }
            pos += len;
            continue;
        }
        // General path: rows with lists, walked property by property.
        let mut p = [0.0; 3];
        for row in 0..e.count {
            for (pi, prop) in e.props.iter().enumerate() {
                match *prop {
                    Prop::Scalar { ty, .. } => {
                        let Some(b) = body.get(pos..pos + ty.size()) else {
                            return Err(truncated(e, row));
                        };
                        if let Some((_, xyz)) = roles.vertex.filter(|_| is_vertex) {
                            if let Some(k) = xyz.iter().position(|&x| x == pi) {
                                p[k] = ty.read_f64(b, be);
                            }
                        }
                        pos += ty.size();
                    }
                    Prop::List { count, item, .. } => {
                        let Some(b) = body.get(pos..pos + count.size()) else {
                            return Err(truncated(e, row));
                        };
                        let n = count.read_i64(b, be);
                        pos += count.size();
                        if n < 0 {
                            return Err(format!(
                                "{} {row}: negative list length {n}",
                                show(&e.name)
                            ));
                        }
                        let n = n as usize;
                        let Some(items) = body.get(pos..pos + n * item.size()) else {
                            return Err(truncated(e, row));
                        };
                        if face_list == Some(pi) {
                            if n < 3 {
                                return Err(format!(
                                    "face {row} has {n} vertices (at least 3 needed)"
                                ));
                            }
                            poly.clear();
                            for b in items.chunks_exact(item.size()) {
                                poly.push(check_index(row, item.read_i64(b, be), nv)?);
                            }
                            push_fan(&poly, &mut out.triangles);
                        }
                        pos += n * item.size();
                    }
                }
            }
            if is_vertex {
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(format!("vertex {row}: non-finite coordinate {p:?}"));
                }
                out.positions.push(p);
            }
        }
    }
    if pos != body.len() {
        return Err(format!(
            "{} bytes after the last element (wrong counts?)",
            body.len() - pos
        ));
    }
    Ok(())
}

/// The byte size of a scalar property (lists never reach here).
fn prop_size(p: &Prop) -> usize {
    match p {
        Prop::Scalar { ty, .. } => ty.size(),
        Prop::List { count, .. } => count.size(),
    }
}

/// Encodes a mesh as PLY with double coordinates and `uchar`-counted `int` (or `uint` above
/// 2^31 vertices) index lists.
pub fn write_ply(mesh: &TriMesh, encoding: Encoding) -> Vec<u8> {
    let (fmt, be) = match encoding {
        Encoding::Ascii => ("ascii", false),
        Encoding::BinaryLittleEndian => ("binary_little_endian", false),
        Encoding::BinaryBigEndian => ("binary_big_endian", true),
    };
    let idx = if mesh.num_vertices() > i32::MAX as usize {
        "uint"
    } else {
        "int"
    };
    let mut out = Vec::with_capacity(256 + 24 * mesh.num_vertices() + 13 * mesh.num_faces());
    // Writes to a Vec cannot fail.
    let _ = write!(
        out,
        "ply\nformat {fmt} 1.0\ncomment written by nonrigid\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\nelement face {}\n\
         property list uchar {idx} vertex_indices\nend_header\n",
        mesh.num_vertices(),
        mesh.num_faces()
    );
    if encoding == Encoding::Ascii {
        for p in &mesh.positions {
            let _ = writeln!(out, "{:?} {:?} {:?}", p[0], p[1], p[2]);
        }
        for t in &mesh.triangles {
            let _ = writeln!(out, "3 {} {} {}", t[0], t[1], t[2]);
        }
        return out;
    }
    for p in &mesh.positions {
        for c in p {
            out.extend_from_slice(&if be { c.to_be_bytes() } else { c.to_le_bytes() });
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for i in t {
            out.extend_from_slice(&if be { i.to_be_bytes() } else { i.to_le_bytes() });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(b: &[u8]) -> Result<TriMesh, MeshError> {
        read_ply(b, Path::new("t.ply"))
    }

    #[test]
    fn extra_properties_and_elements_are_skipped() {
        let text = b"ply\r\nformat ascii 1.0\r\ncomment x\r\nelement vertex 4\r\n\
            property float y\r\nproperty uchar red\r\nproperty float x\r\nproperty float z\r\n\
            element face 1\r\nproperty uchar flags\r\nproperty list uchar int vertex_index\r\n\
            element edge 1\r\nproperty int a\r\nproperty int b\r\nend_header\r\n\
            0 9 0 0\r\n0 9 1 0\r\n1 9 1 0\r\n1 9 0 0\r\n7 4 0 1 2 3\r\n0 1\r\n";
        let m = read(text).unwrap();
        assert_eq!(m.positions[1], [1.0, 0.0, 0.0]);
        assert_eq!(m.positions[2], [1.0, 1.0, 0.0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn binary_big_endian_floats_and_short_indices() {
        let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n\
            property float y\nproperty float z\nelement face 1\n\
            property list uchar ushort vertex_indices\nend_header\n"
            .to_vec();
        for p in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.5]] {
            for c in p {
                b.extend_from_slice(&c.to_be_bytes());
            }
        }
        b.push(3);
        for i in [0u16, 1, 2] {
            b.extend_from_slice(&i.to_be_bytes());
        }
        let m = read(&b).unwrap();
        assert_eq!(m.positions[2], [0.0, 1.0, 0.5]);
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        b.push(0);
        assert!(read(&b).unwrap_err().to_string().contains("1 bytes after"));
    }

    #[test]
    fn header_errors_name_the_line() {
        let e = read(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n")
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.ply:3: vertex element lacks a scalar property \"y\""
        );
        let e = read(b"ply\nformat ascii 1.0\nelement vertex -3\n").unwrap_err();
        assert_eq!(e.to_string(), "t.ply:3: negative element count -3");
    }
}
