//! Thumbnails: a PCA-aligned, framed, shaded three-quarter view of a mesh as PNG bytes.
//!
//! The mesh is moved into its principal frame ([`crate::align`]): the axis of largest variance
//! horizontal (`x`), the second vertical (`y`, up), the third towards the default viewer (`z`).
//! An orthographic camera looks at it from azimuth `az` about the vertical axis (from `+z`
//! towards `+x`) and elevation `el` above the horizontal plane, from the direction
//! `(cos el sin az, sin el, cos el cos az)`; the image is then fitted to the projected extent of
//! the faces' vertices, centred, with a margin. Orthographic rather than perspective so that the
//! fit is exact and the picture does not depend on a viewing distance. Because alignment and fit
//! depend only on the surface, a rigid motion of the mesh changes the picture only by rounding;
//! equal meshes give equal bytes.

use crate::align::principal_frame;
use crate::camera::{Camera, Projection};
use crate::image::RgbaImage;
use crate::shade::{render_rgba, Light, ShadeOptions, Shading};
use crate::RenderError;
use nonrigid_mesh::TriMesh;

/// How a thumbnail is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThumbnailOptions {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Azimuth of the viewer in degrees about the vertical (second principal) axis.
    pub azimuth_deg: f64,
    /// Elevation of the viewer in degrees above the horizontal plane, in `(-90, 90)`.
    pub elevation_deg: f64,
    /// Empty border on each side as a fraction of the image, in `[0, 0.45]`.
    pub margin: f64,
    /// Flat or Gouraud.
    pub shading: Shading,
    /// The light (fixed to the camera).
    pub light: Light,
    /// Surface colour, linear RGB in [0, 1].
    pub colour: [f64; 3],
    /// Background RGBA; `None` for transparent.
    pub background: Option<[u8; 4]>,
    /// Samples per pixel per side (anti-aliasing).
    pub supersample: u32,
}

impl Default for ThumbnailOptions {
    /// 256 x 256, azimuth 35 deg, elevation 25 deg, 5% margin, and the shading defaults of
    /// [`ShadeOptions::default`] (Gouraud, transparent background, 3 x 3 supersampling).
    fn default() -> Self {
        let shade = ShadeOptions::default();
        ThumbnailOptions {
            width: shade.width,
            height: shade.height,
            azimuth_deg: 35.0,
            elevation_deg: 25.0,
            margin: 0.05,
            shading: shade.shading,
            light: shade.light,
            colour: shade.colour,
            background: shade.background,
            supersample: shade.supersample,
        }
    }
}

/// The camera that frames an already aligned mesh for `options` (orthographic, centred on the
/// projected extent of the faces' vertices).
pub fn framing_camera(
    aligned: &TriMesh,
    options: &ThumbnailOptions,
) -> Result<Camera, RenderError> {
    if !(0.0..=0.45).contains(&options.margin) {
        return Err(RenderError::Camera(format!(
            "margin {} is outside [0, 0.45]",
            options.margin
        )));
    }
    if !(options.elevation_deg.abs() < 90.0 && options.azimuth_deg.is_finite()) {
        return Err(RenderError::Camera(format!(
            "azimuth {} / elevation {} deg: the elevation must be in (-90, 90)",
            options.azimuth_deg, options.elevation_deg
        )));
    }
    let (az, el) = (
        options.azimuth_deg.to_radians(),
        options.elevation_deg.to_radians(),
    );
    let to_viewer = [el.cos() * az.sin(), el.sin(), el.cos() * az.cos()];
    let view_dir = to_viewer.map(|c| -c);
    // A provisional camera at the origin gives the image-plane axes.
    let probe = Camera::along(
        [0.0; 3],
        view_dir,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { half_height: 1.0 },
    )?;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for t in &aligned.triangles {
        for &v in t {
            let c = probe.to_camera(aligned.positions[v as usize]);
            for k in 0..3 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
        }
    }
    if !lo[0].is_finite() {
        return Err(RenderError::NoSurface {
            faces: aligned.num_faces(),
        });
    }
    let aspect = options.width as f64 / options.height.max(1) as f64;
    let half = (0.5 * (hi[0] - lo[0]) / aspect).max(0.5 * (hi[1] - lo[1]));
    let half_height = if half > 0.0 && half.is_finite() {
        half / (1.0 - 2.0 * options.margin)
    } else {
        1.0
    };
    let (cx, cy) = (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]));
    // The image plane in front of everything (depths positive, for inspection only).
    let back = lo[2] - 1.0;
    let eye = [0, 1, 2].map(|k| cx * probe.right[k] + cy * probe.up[k] + back * probe.forward[k]);
    Camera::along(
        eye,
        view_dir,
        [0.0, 1.0, 0.0],
        Projection::Orthographic { half_height },
    )
}

/// The thumbnail of `mesh` as an RGBA image. Errors: an invalid mesh, no face of positive area
/// ([`RenderError::NoSurface`]), or invalid options.
pub fn thumbnail_image(
    mesh: &TriMesh,
    options: &ThumbnailOptions,
) -> Result<RgbaImage, RenderError> {
    let frame = principal_frame(mesh)?;
    let aligned = frame.apply(mesh);
    let camera = framing_camera(&aligned, options)?;
    render_rgba(
        &aligned,
        &camera,
        &ShadeOptions {
            width: options.width,
            height: options.height,
            shading: options.shading,
            light: options.light,
            colour: options.colour,
            background: options.background,
            supersample: options.supersample,
        },
    )
}

/// The thumbnail of `mesh` as PNG bytes (8-bit RGBA); equal meshes give equal bytes.
pub fn thumbnail_png(mesh: &TriMesh, options: &ThumbnailOptions) -> Result<Vec<u8>, RenderError> {
    thumbnail_image(mesh, options)?.to_png()
}
