//! Shaded images: Lambertian lighting of the visible surface, flat or Gouraud, two-sided, with
//! supersampling anti-aliasing.
//!
//! The intensity of a surface point with unit normal `n` is `ambient + diffuse * max(0, n . L)`
//! (Lambert's cosine law) for one directional light `L` fixed in the camera frame: a headlight,
//! so every view of a shape is lit alike. *Flat* shading uses the face normal. *Gouraud* shading
//! (H. Gouraud, "Continuous shading of curved surfaces", IEEE Trans. Computers 1971) evaluates the
//! intensity at the three corners with area-weighted vertex normals (the sum of the incident
//! faces' cross products) and interpolates it with the pixel's perspective-correct barycentrics.
//!
//! Two-sided lighting: every normal is first turned to face the viewer, using the face's side
//! (its normal against the direction to the eye), so flipped or inconsistently oriented meshes
//! shade like correct ones; a vertex normal pointing against its face's normal (a vertex where
//! orientation flips) is reversed for that corner. Colours are computed in linear [0, 1] values
//! and quantised once, without gamma, so outputs are exact functions of the inputs.
//!
//! Anti-aliasing renders `s x s` samples per pixel (a regular grid, each sample shaded on its
//! own) and averages them with premultiplied alpha, so a transparent background gives soft,
//! correctly coloured edges.

use crate::camera::Camera;
use crate::image::RgbaImage;
use crate::raster::{check_size, rasterize, validate_mesh, BACKGROUND_FACE};
use crate::RenderError;
use nonrigid_mesh::trimesh::{dot, norm};
use nonrigid_mesh::TriMesh;

/// Largest supersampling factor per side.
pub const MAX_SUPERSAMPLE: u32 = 8;

/// How intensity varies over a face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shading {
    /// One intensity per face, from its normal.
    Flat,
    /// Intensities at the corners from vertex normals, interpolated across the face.
    Gouraud,
}

/// One directional light fixed to the camera, plus ambient light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Intensity added everywhere.
    pub ambient: f64,
    /// Intensity of the directional light on a surface facing it.
    pub diffuse: f64,
    /// Direction from the surface towards the light in camera coordinates (`x` right, `y` up,
    /// `z` forward, into the scene): `[0, 0, -1]` is a pure headlight. Any positive length.
    pub towards_light: [f64; 3],
}

impl Default for Light {
    /// Ambient 0.2, diffuse 0.8, the light just above and left of the viewer.
    fn default() -> Self {
        Light {
            ambient: 0.2,
            diffuse: 0.8,
            towards_light: [-0.3, 0.4, -1.0],
        }
    }
}

/// Everything a shaded render needs besides the mesh and camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadeOptions {
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// Flat or Gouraud.
    pub shading: Shading,
    /// The light.
    pub light: Light,
    /// Surface colour, linear RGB in [0, 1].
    pub colour: [f64; 3],
    /// Background RGBA; `None` for transparent.
    pub background: Option<[u8; 4]>,
    /// Samples per pixel per side (1 = no anti-aliasing), `1..=MAX_SUPERSAMPLE`.
    pub supersample: u32,
}

impl Default for ShadeOptions {
    /// 256 x 256, Gouraud, the default light, a light blue-grey surface, transparent background,
    /// 3 x 3 supersampling.
    fn default() -> Self {
        ShadeOptions {
            width: 256,
            height: 256,
            shading: Shading::Gouraud,
            light: Light::default(),
            colour: [0.72, 0.76, 0.84],
            background: None,
            supersample: 3,
        }
    }
}

/// Area-weighted vertex normals (unnormalised sums of face cross products).
fn vertex_normal_sums(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let mut sums = vec![[0.0; 3]; mesh.num_vertices()];
    for f in 0..mesh.num_faces() {
        let c = mesh.face_cross(f);
        for &v in &mesh.triangles[f] {
            let s = &mut sums[v as usize];
            for k in 0..3 {
                s[k] += c[k];
            }
        }
    }
    sums
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let l = norm(v);
    (l > 0.0 && l.is_finite()).then(|| v.map(|c| c / l))
}

/// Renders `mesh` seen by `camera` as a shaded RGBA image.
pub fn render_rgba(
    mesh: &TriMesh,
    camera: &Camera,
    options: &ShadeOptions,
) -> Result<RgbaImage, RenderError> {
    let s = options.supersample;
    if !(1..=MAX_SUPERSAMPLE).contains(&s) {
        return Err(RenderError::Supersample(s));
    }
    check_size(options.width, options.height, s)?;
    validate_mesh(mesh)?;
    let (sw, sh) = (options.width * s, options.height * s);
    let vis = rasterize(mesh, camera, sw, sh)?;

    let light = &options.light;
    let towards_light = unit(camera.camera_to_world_direction(light.towards_light))
        .unwrap_or(camera.forward.map(|c| -c));
    let intensity = |n: [f64; 3]| light.ambient + light.diffuse * dot(n, towards_light).max(0.0);
    let vertex_normals = match options.shading {
        Shading::Gouraud => vertex_normal_sums(mesh),
        Shading::Flat => Vec::new(),
    };
    // Per face: corner intensities (flat: all equal), computed when first seen.
    let mut face_intensity: Vec<Option<[f64; 3]>> = vec![None; mesh.num_faces()];
    let mut corner_intensities = |f: usize| -> [f64; 3] {
        if let Some(i) = face_intensity[f] {
            return i;
        }
        let corners = mesh.corners(f);
        let face_normal = unit(mesh.face_cross(f)).unwrap_or(camera.forward.map(|c| -c));
        // Turn the face towards the viewer.
        let side = if dot(face_normal, camera.to_viewer(corners[0])) >= 0.0 {
            1.0
        } else {
            -1.0
        };
        let front = face_normal.map(|c| c * side);
        let i = match options.shading {
            Shading::Flat => [intensity(front); 3],
            Shading::Gouraud => mesh.triangles[f].map(|v| {
                let n = unit(vertex_normals[v as usize]).unwrap_or(face_normal);
                let n = if dot(n, face_normal) < 0.0 {
                    n.map(|c| -c)
                } else {
                    n
                };
                intensity(n.map(|c| c * side))
            }),
        };
        face_intensity[f] = Some(i);
        i
    };

    let background = options
        .background
        .map(|b| b.map(|c| c as f64 / 255.0))
        .unwrap_or([0.0; 4]);
    // Premultiplied sample sums per output pixel.
    let (w, h) = (options.width as usize, options.height as usize);
    let mut sums = vec![[0.0f64; 4]; w * h];
    for sy in 0..sh as usize {
        let row = sy / s as usize;
        for sx in 0..sw as usize {
            let idx = sy * sw as usize + sx;
            let face = vis.face[idx];
            let sample = if face == BACKGROUND_FACE {
                let a = background[3];
                [background[0] * a, background[1] * a, background[2] * a, a]
            } else {
                let ci = corner_intensities(face as usize);
                let b = vis.barycentric[idx];
                let i = b[0] as f64 * ci[0] + b[1] as f64 * ci[1] + b[2] as f64 * ci[2];
                let c = options.colour.map(|c| (c * i).clamp(0.0, 1.0));
                [c[0], c[1], c[2], 1.0]
            };
            let acc = &mut sums[row * w + sx / s as usize];
            for k in 0..4 {
                acc[k] += sample[k];
            }
        }
    }
    let n = (s * s) as f64;
    let mut data = Vec::with_capacity(4 * w * h);
    for acc in &sums {
        let a = acc[3] / n;
        let q = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        if a > 0.0 {
            data.extend_from_slice(&[
                q(acc[0] / acc[3]),
                q(acc[1] / acc[3]),
                q(acc[2] / acc[3]),
                q(a),
            ]);
        } else {
            data.extend_from_slice(&[0, 0, 0, 0]);
        }
    }
    Ok(RgbaImage {
        width: options.width,
        height: options.height,
        data,
    })
}
