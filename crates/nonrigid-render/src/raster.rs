//! Visibility by scan conversion: which face is seen at each pixel centre, at what depth, and where
//! on that face (its barycentric coordinates).
//!
//! The rasteriser follows the half-space formulation of J. Pineda, "A parallel algorithm for
//! polygon rasterization" (SIGGRAPH 1988): a pixel centre `s` is inside triangle `abc` when the
//! three edge functions `E_pq(s) = (q - p) x (s - p)` have the triangle's orientation sign. Centres
//! exactly on an edge are decided by the *top-left rule* of Direct3D and OpenGL: with screen `y`
//! pointing down and the triangle ordered clockwise on screen, a centre on an edge belongs to the
//! triangle when the edge is a left edge (`dy < 0`) or a top edge (`dy = 0`, `dx > 0`). Two
//! triangles sharing an edge then cover every centre near it exactly once, with no gap and no
//! overlap.
//!
//! That guarantee needs the two triangles to compute *identical* edge values. Hardware gets it
//! from fixed-point vertex snapping; here every edge function is evaluated from its endpoints in a
//! canonical (lexicographic) order and negated when the triangle runs the edge the other way, so
//! `E_ba(s) = -E_ab(s)` holds bit for bit in floating point, with no snapping and no loss of
//! precision for vertices far outside the image.
//!
//! Depth is the camera-space `z` (see [`crate::camera`]). Orthographic depth is affine in screen
//! space and interpolated with the screen barycentric weights `l_i = E_i / (2 area)` (the three
//! edge values sum to twice the screen area). Under a perspective projection `1/z` is affine in
//! screen space, so depth is `1 / sum(l_i / z_i)` and any attribute `u` (the face barycentrics
//! here) is `z * sum(l_i u_i / z_i)`: perspective-correct interpolation (P. Heckbert and
//! H. Moreton, "Interpolation for polygon texture mapping and shading", 1991). Perspective
//! triangles are clipped against the near plane (Sutherland-Hodgman) in camera space before
//! projection, intersection points computed from the edge's endpoints in vertex-index order so
//! neighbours agree. The z-test keeps the strictly nearest sample; on an exact tie the face drawn
//! first (lower index) wins, so output is deterministic.
//!
//! Hand-written: the crates that rasterise (`tiny-skia`, `raqote`) are 2-D vector renderers
//! without a z-buffer or barycentrics, and a GPU API is not available to a batch job or CI.

use crate::camera::{Camera, Projection};
use crate::image::DepthImage;
use crate::RenderError;
use nonrigid_mesh::TriMesh;

/// Face index stored at pixels where no face is visible.
pub const BACKGROUND_FACE: u32 = u32::MAX;

/// Largest number of samples (pixels times supersampling squared) one render may allocate.
pub const MAX_SAMPLES: u64 = 1 << 24;

/// Per-pixel visibility: nearest depth, visible face and its barycentric coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Visibility {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Camera-space depth per pixel, row-major from the top row; `+inf` where nothing is seen.
    pub depth: Vec<f64>,
    /// Visible face per pixel; [`BACKGROUND_FACE`] where nothing is seen.
    pub face: Vec<u32>,
    /// Barycentric coordinates on the visible face (weights of its three corners, summing to 1),
    /// zero where nothing is seen.
    pub barycentric: Vec<[f32; 3]>,
}

impl Visibility {
    /// The depth image (f32, `+inf` background) of this visibility.
    pub fn depth_image(&self) -> DepthImage {
        DepthImage {
            width: self.width,
            height: self.height,
            depth: self.depth.iter().map(|&z| z as f32).collect(),
        }
    }
}

/// Checks that every face index is in range and every vertex position finite.
pub fn validate_mesh(mesh: &TriMesh) -> Result<(), RenderError> {
    let count = mesh.positions.len();
    for (face, t) in mesh.triangles.iter().enumerate() {
        for &vertex in t {
            if vertex as usize >= count {
                return Err(RenderError::FaceIndex {
                    face,
                    vertex,
                    count,
                });
            }
        }
    }
    for (vertex, p) in mesh.positions.iter().enumerate() {
        if p.iter().any(|c| !c.is_finite()) {
            return Err(RenderError::NonFiniteVertex {
                vertex,
                position: *p,
            });
        }
    }
    Ok(())
}

/// Checks an image size and supersampling factor against [`MAX_SAMPLES`].
pub(crate) fn check_size(width: u32, height: u32, supersample: u32) -> Result<(), RenderError> {
    let samples = width as u64 * height as u64 * (supersample as u64).pow(2);
    if width == 0 || height == 0 || samples > MAX_SAMPLES {
        return Err(RenderError::ImageSize {
            width,
            height,
            supersample,
            max_samples: MAX_SAMPLES,
        });
    }
    Ok(())
}

/// The edge function `(q - p) x (s - p)`, positive when `s` is right of `p -> q` on a y-down screen.
#[inline(always)]
fn edge_raw(p: [f64; 2], q: [f64; 2], s: [f64; 2]) -> f64 {
    (q[0] - p[0]) * (s[1] - p[1]) - (q[1] - p[1]) * (s[0] - p[0])
}

/// An edge prepared for exact, orientation-antisymmetric evaluation.
#[derive(Clone, Copy)]
struct Edge {
    /// Lexicographically smaller endpoint.
    p: [f64; 2],
    /// Lexicographically larger endpoint.
    q: [f64; 2],
    /// `1` when the triangle runs `p -> q`, `-1` when it runs `q -> p`.
    sign: f64,
    /// Whether centres exactly on this edge belong to the triangle.
    top_left: bool,
}

impl Edge {
    /// The directed edge `from -> to` of a triangle ordered clockwise on a y-down screen.
    fn new(from: [f64; 2], to: [f64; 2]) -> Edge {
        let forward = from[0] < to[0] || (from[0] == to[0] && from[1] <= to[1]);
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let top_left = dy < 0.0 || (dy == 0.0 && dx > 0.0);
        if forward {
            Edge {
                p: from,
                q: to,
                sign: 1.0,
                top_left,
            }
        } else {
            Edge {
                p: to,
                q: from,
                sign: -1.0,
                top_left,
            }
        }
    }

    #[inline(always)]
    fn eval(&self, s: [f64; 2]) -> f64 {
        self.sign * edge_raw(self.p, self.q, s)
    }

    #[inline(always)]
    fn covers(&self, w: f64) -> bool {
        (w > 0.0) | ((w == 0.0) & self.top_left)
    }
}

/// Calls `visit(column, row, weights)` for every pixel of a `width x height` image whose centre
/// `(column + 0.5, row + 0.5)` the screen-space triangle `tri` covers under the top-left rule;
/// `weights` are the centre's barycentric coordinates with respect to `tri`'s corners in the
/// order given. Either winding is accepted; degenerate or non-finite triangles cover nothing.
#[inline]
pub fn for_each_covered_pixel(
    tri: [[f64; 2]; 3],
    width: u32,
    height: u32,
    mut visit: impl FnMut(u32, u32, [f64; 3]),
) {
    if tri.iter().flatten().any(|c| !c.is_finite()) {
        return;
    }
    let [a, mut b, mut c] = tri;
    // Corner k of the clockwise-ordered triangle is corner order[k] of `tri`.
    let mut order = [0, 1, 2];
    let area = Edge::new(a, b).eval(c);
    if area == 0.0 || !area.is_finite() {
        return;
    }
    if area < 0.0 {
        std::mem::swap(&mut b, &mut c);
        order = [0, 2, 1];
    }
    let min_x = a[0].min(b[0]).min(c[0]);
    let max_x = a[0].max(b[0]).max(c[0]);
    let min_y = a[1].min(b[1]).min(c[1]);
    let max_y = a[1].max(b[1]).max(c[1]);
    // Pixel centres x + 0.5 in [min_x, max_x]; `as` saturates for huge values.
    let x0 = (min_x - 0.5).ceil().max(0.0) as i64;
    let x1 = (max_x - 0.5).floor().min(width as f64 - 1.0) as i64;
    let y0 = (min_y - 0.5).ceil().max(0.0) as i64;
    let y1 = (max_y - 0.5).floor().min(height as f64 - 1.0) as i64;
    if x0 > x1 || y0 > y1 {
        return;
    }
    // Edge k is opposite corner k, so its value is corner k's unnormalised weight; the three
    // values sum to the doubled area (up to rounding).
    let edges = [Edge::new(b, c), Edge::new(c, a), Edge::new(a, b)];
    let inv_area = 1.0 / area.abs();
    for row in y0..=y1 {
        let sy = row as f64 + 0.5;
        for col in x0..=x1 {
            let s = [col as f64 + 0.5, sy];
            let (w0, w1, w2) = (edges[0].eval(s), edges[1].eval(s), edges[2].eval(s));
            // Non-short-circuit `&`: one well-predicted branch instead of three per centre.
            if !(edges[0].covers(w0) & edges[1].covers(w1) & edges[2].covers(w2)) {
                continue;
            }
            let mut weights = [0.0; 3];
            weights[order[0]] = w0 * inv_area;
            weights[order[1]] = w1 * inv_area;
            weights[order[2]] = w2 * inv_area;
            visit(col as u32, row as u32, weights);
        }
    }
}

/// A corner of a (possibly clipped) triangle: camera-space position and barycentrics on the face.
#[derive(Clone, Copy)]
struct ClipVertex {
    camera: [f64; 3],
    barycentric: [f64; 3],
}

/// The z-buffer being filled.
struct Target<'a> {
    width: u32,
    height: u32,
    perspective: bool,
    depth: &'a mut [f64],
    face: &'a mut [u32],
    barycentric: Option<&'a mut [[f32; 3]]>,
}

impl Target<'_> {
    /// Scan-converts one screen triangle of face `face`.
    fn draw(&mut self, screen: [[f64; 2]; 3], corners: [ClipVertex; 3], face: u32) {
        let z = corners.map(|v| v.camera[2]);
        let inv_z = z.map(|z| 1.0 / z);
        let (width, height, perspective) = (self.width, self.height, self.perspective);
        let depth = &mut *self.depth;
        let face_buf = &mut *self.face;
        let mut bary_buf = self.barycentric.as_deref_mut();
        for_each_covered_pixel(screen, width, height, |col, row, l| {
            let idx = row as usize * width as usize + col as usize;
            let (d, scale) = if perspective {
                let w = [l[0] * inv_z[0], l[1] * inv_z[1], l[2] * inv_z[2]];
                let d = 1.0 / (w[0] + w[1] + w[2]);
                (d, w.map(|w| w * d))
            } else {
                (l[0] * z[0] + l[1] * z[1] + l[2] * z[2], l)
            };
            if d < depth[idx] {
                depth[idx] = d;
                face_buf[idx] = face;
                if let Some(buf) = bary_buf.as_deref_mut() {
                    let mut out = [0.0f32; 3];
                    for (k, o) in out.iter_mut().enumerate() {
                        *o = (scale[0] * corners[0].barycentric[k]
                            + scale[1] * corners[1].barycentric[k]
                            + scale[2] * corners[2].barycentric[k])
                            as f32;
                    }
                    buf[idx] = out;
                }
            }
        });
    }
}

/// Fills the buffers for a mesh already validated and a size already checked.
fn rasterize_into(
    mesh: &TriMesh,
    camera: &Camera,
    target: &mut Target<'_>,
    camera_positions: &mut Vec<[f64; 3]>,
    screen_positions: &mut Vec<[f64; 2]>,
) {
    let (width, height) = (target.width, target.height);
    camera_positions.clear();
    camera_positions.extend(mesh.positions.iter().map(|&p| camera.to_camera(p)));
    screen_positions.clear();
    screen_positions.extend(
        camera_positions
            .iter()
            .map(|&c| camera.to_screen(c, width, height)),
    );
    let near = match camera.projection {
        Projection::Perspective { near, .. } => Some(near),
        Projection::Orthographic { .. } => None,
    };
    const UNIT: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for (f, t) in mesh.triangles.iter().enumerate() {
        let idx = t.map(|v| v as usize);
        let corners = [0, 1, 2].map(|k| ClipVertex {
            camera: camera_positions[idx[k]],
            barycentric: UNIT[k],
        });
        let Some(near) = near else {
            target.draw(idx.map(|i| screen_positions[i]), corners, f as u32);
            continue;
        };
        let inside = corners.map(|c| c.camera[2] >= near);
        if inside.iter().all(|&i| i) {
            target.draw(idx.map(|i| screen_positions[i]), corners, f as u32);
            continue;
        }
        if !inside.iter().any(|&i| i) {
            continue;
        }
        // Sutherland-Hodgman against z = near; at most four corners remain.
        let mut polygon: [Option<ClipVertex>; 4] = [None; 4];
        let mut n = 0;
        for k in 0..3 {
            let j = (k + 1) % 3;
            if inside[k] {
                polygon[n] = Some(corners[k]);
                n += 1;
            }
            if inside[k] != inside[j] {
                // Interpolate from the lower vertex index so both faces of an edge agree.
                let (p, q) = if idx[k] < idx[j] {
                    (corners[k], corners[j])
                } else {
                    (corners[j], corners[k])
                };
                let s = (near - p.camera[2]) / (q.camera[2] - p.camera[2]);
                let lerp = |a: [f64; 3], b: [f64; 3]| {
                    [
                        a[0] + s * (b[0] - a[0]),
                        a[1] + s * (b[1] - a[1]),
                        a[2] + s * (b[2] - a[2]),
                    ]
                };
                polygon[n] = Some(ClipVertex {
                    camera: lerp(p.camera, q.camera),
                    barycentric: lerp(p.barycentric, q.barycentric),
                });
                n += 1;
            }
        }
        let polygon: Vec<ClipVertex> = polygon[..n].iter().flatten().copied().collect();
        for k in 1..polygon.len() - 1 {
            let tri = [polygon[0], polygon[k], polygon[k + 1]];
            let screen = tri.map(|v| camera.to_screen(v.camera, width, height));
            target.draw(screen, tri, f as u32);
        }
    }
}

/// Rasterises `mesh` seen by `camera` into a `width x height` visibility buffer.
pub fn rasterize(
    mesh: &TriMesh,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Result<Visibility, RenderError> {
    validate_mesh(mesh)?;
    check_size(width, height, 1)?;
    let n = width as usize * height as usize;
    let mut depth = vec![f64::INFINITY; n];
    let mut face = vec![BACKGROUND_FACE; n];
    let mut barycentric = vec![[0.0f32; 3]; n];
    let mut target = Target {
        width,
        height,
        perspective: camera.is_perspective(),
        depth: &mut depth,
        face: &mut face,
        barycentric: Some(&mut barycentric),
    };
    rasterize_into(mesh, camera, &mut target, &mut Vec::new(), &mut Vec::new());
    Ok(Visibility {
        width,
        height,
        depth,
        face,
        barycentric,
    })
}

/// The depth image of `mesh` seen by `camera`: camera-space depth per pixel, `+inf` background.
pub fn render_depth(
    mesh: &TriMesh,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Result<DepthImage, RenderError> {
    Ok(render_depth_views(mesh, std::slice::from_ref(camera), width, height)?.remove(0))
}

/// One depth image per camera (same size), validating the mesh once and reusing buffers: the
/// batch form for view-based descriptors such as CM-BOF's 66 views.
pub fn render_depth_views(
    mesh: &TriMesh,
    cameras: &[Camera],
    width: u32,
    height: u32,
) -> Result<Vec<DepthImage>, RenderError> {
    validate_mesh(mesh)?;
    check_size(width, height, 1)?;
    let n = width as usize * height as usize;
    let mut depth = vec![f64::INFINITY; n];
    let mut face = vec![BACKGROUND_FACE; n];
    let (mut camera_positions, mut screen_positions) = (Vec::new(), Vec::new());
    let mut images = Vec::with_capacity(cameras.len());
    for camera in cameras {
        depth.fill(f64::INFINITY);
        face.fill(BACKGROUND_FACE);
        let mut target = Target {
            width,
            height,
            perspective: camera.is_perspective(),
            depth: &mut depth,
            face: &mut face,
            barycentric: None,
        };
        rasterize_into(
            mesh,
            camera,
            &mut target,
            &mut camera_positions,
            &mut screen_positions,
        );
        images.push(DepthImage {
            width,
            height,
            depth: depth.iter().map(|&z| z as f32).collect(),
        });
    }
    Ok(images)
}
