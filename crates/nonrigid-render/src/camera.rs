//! Cameras: a right-handed orthonormal view frame and an orthographic or perspective projection.
//!
//! Camera coordinates of a world point `p` are `x = (p - eye) . right`, `y = (p - eye) . up`,
//! `z = (p - eye) . forward`; `z` is the *depth* every image of this crate reports (the distance
//! along the view direction from the image plane through `eye`, for both projections: the
//! z-buffer convention of OpenGL's eye space, not a normalised device depth). The image plane has
//! `x` to the right and `y` up; pixel `(column, row)` has its centre at screen position
//! `(column + 0.5, row + 0.5)` with row 0 at the top, so
//!
//! - orthographic: `screen = ((x / half_width + 1) W / 2, (1 - y / half_height) H / 2)`,
//! - perspective: the same with `x / (z t a)` and `y / (z t)` in place of `x / half_width` and
//!   `y / half_height`, where `t = tan(fov_y / 2)` and `a = W / H`,
//!
//! and `half_width = half_height * W / H` (square pixels). Orthographic cameras draw every
//! triangle whatever its depth (depths may be negative); perspective cameras clip triangles
//! against the near plane `z = near`.

use crate::RenderError;
use nonrigid_mesh::trimesh::{cross, dot, norm, sub};

/// How camera coordinates map to the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Parallel projection; the image spans `2 * half_height` world units vertically.
    Orthographic {
        /// Half the world-space height of the image (the width follows from the aspect ratio).
        half_height: f64,
    },
    /// Pinhole projection with a vertical field of view.
    Perspective {
        /// Vertical field of view in radians, in `(0, pi)`.
        fov_y: f64,
        /// Distance of the near clipping plane, `> 0`.
        near: f64,
    },
}

/// A camera: position, orthonormal right-handed frame (`right x up = -forward`) and projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position (perspective) or a point of the image plane at the image centre (orthographic).
    pub eye: [f64; 3],
    /// Unit vector to the right in the image.
    pub right: [f64; 3],
    /// Unit vector up in the image.
    pub up: [f64; 3],
    /// Unit view direction (into the scene).
    pub forward: [f64; 3],
    /// The projection.
    pub projection: Projection,
}

fn normalized(v: [f64; 3]) -> Option<[f64; 3]> {
    let l = norm(v);
    (l > 0.0 && l.is_finite()).then(|| v.map(|c| c / l))
}

impl Camera {
    /// A camera at `eye` looking at `target`, with `up_hint` giving the image's up direction (it
    /// need not be orthogonal to the view direction, only not parallel to it).
    pub fn look_at(
        eye: [f64; 3],
        target: [f64; 3],
        up_hint: [f64; 3],
        projection: Projection,
    ) -> Result<Camera, RenderError> {
        Camera::along(eye, sub(target, eye), up_hint, projection)
    }

    /// A camera at `eye` looking along `view_dir` (any positive length).
    pub fn along(
        eye: [f64; 3],
        view_dir: [f64; 3],
        up_hint: [f64; 3],
        projection: Projection,
    ) -> Result<Camera, RenderError> {
        if eye.iter().any(|c| !c.is_finite()) {
            return Err(RenderError::Camera(format!("eye {eye:?} is not finite")));
        }
        let forward = normalized(view_dir).ok_or_else(|| {
            RenderError::Camera(format!("view direction {view_dir:?} has no length"))
        })?;
        let side = cross(forward, up_hint);
        let side_len = norm(side);
        if !(side_len > 1e-9 * norm(up_hint) && side_len.is_finite()) {
            return Err(RenderError::Camera(format!(
                "up hint {up_hint:?} is zero or parallel to the view direction {forward:?}"
            )));
        }
        let right = side.map(|c| c / side_len);
        let up = cross(right, forward);
        match projection {
            Projection::Orthographic { half_height } => {
                if !(half_height > 0.0 && half_height.is_finite()) {
                    return Err(RenderError::Camera(format!(
                        "orthographic half height {half_height} must be positive and finite"
                    )));
                }
            }
            Projection::Perspective { fov_y, near } => {
                if !(fov_y > 0.0 && fov_y < std::f64::consts::PI) {
                    return Err(RenderError::Camera(format!(
                        "field of view {fov_y} rad is outside (0, pi)"
                    )));
                }
                if !(near > 0.0 && near.is_finite()) {
                    return Err(RenderError::Camera(format!(
                        "near plane distance {near} must be positive and finite"
                    )));
                }
            }
        }
        Ok(Camera {
            eye,
            right,
            up,
            forward,
            projection,
        })
    }

    /// The orthographic camera of a depth view: looking along `view_dir` at `centre`, the image
    /// spanning `[-half_extent, half_extent]` vertically (and horizontally for a square image), the
    /// image plane `half_extent` in front of `centre`. A shape inside the ball of radius
    /// `half_extent` about `centre` then has depths in `[0, 2 half_extent]`.
    pub fn orthographic_view(
        view_dir: [f64; 3],
        up_hint: [f64; 3],
        centre: [f64; 3],
        half_extent: f64,
    ) -> Result<Camera, RenderError> {
        let d = normalized(view_dir).ok_or_else(|| {
            RenderError::Camera(format!("view direction {view_dir:?} has no length"))
        })?;
        let eye = [
            centre[0] - half_extent * d[0],
            centre[1] - half_extent * d[1],
            centre[2] - half_extent * d[2],
        ];
        Camera::along(
            eye,
            d,
            up_hint,
            Projection::Orthographic {
                half_height: half_extent,
            },
        )
    }

    /// An up hint for looking along `view_dir`: world `+z`, or world `+y` when the view is within
    /// about 8 degrees of the z axis. Deterministic, so depth views of one shape share their frames.
    pub fn default_up_hint(view_dir: [f64; 3]) -> [f64; 3] {
        let l = norm(view_dir);
        if l > 0.0 && (view_dir[2] / l).abs() < 0.99 {
            [0.0, 0.0, 1.0]
        } else {
            [0.0, 1.0, 0.0]
        }
    }

    /// Camera coordinates `(x, y, z)` of a world point (see the module doc).
    #[inline]
    pub fn to_camera(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.eye);
        [dot(d, self.right), dot(d, self.up), dot(d, self.forward)]
    }

    /// Screen position `(sx, sy)` in pixels of a point in camera coordinates, for an image of
    /// `width x height` pixels (meaningful in perspective only for `z > 0`).
    #[inline]
    pub fn to_screen(&self, c: [f64; 3], width: u32, height: u32) -> [f64; 2] {
        let (w, h) = (width as f64, height as f64);
        let (nx, ny) = match self.projection {
            Projection::Orthographic { half_height } => {
                let half_width = half_height * w / h;
                (c[0] / half_width, c[1] / half_height)
            }
            Projection::Perspective { fov_y, .. } => {
                let t = (0.5 * fov_y).tan();
                (c[0] / (c[2] * t * w / h), c[1] / (c[2] * t))
            }
        };
        [(nx + 1.0) * 0.5 * w, (1.0 - ny) * 0.5 * h]
    }

    /// Whether the projection is perspective.
    pub fn is_perspective(&self) -> bool {
        matches!(self.projection, Projection::Perspective { .. })
    }

    /// Unit direction from a surface point `p` towards the viewer.
    #[inline]
    pub fn to_viewer(&self, p: [f64; 3]) -> [f64; 3] {
        match self.projection {
            Projection::Orthographic { .. } => self.forward.map(|c| -c),
            Projection::Perspective { .. } => {
                normalized(sub(self.eye, p)).unwrap_or(self.forward.map(|c| -c))
            }
        }
    }

    /// A direction given in camera coordinates (`x` right, `y` up, `z` forward) in world space.
    #[inline]
    pub fn camera_to_world_direction(&self, d: [f64; 3]) -> [f64; 3] {
        [
            d[0] * self.right[0] + d[1] * self.up[0] + d[2] * self.forward[0],
            d[0] * self.right[1] + d[1] * self.up[1] + d[2] * self.forward[1],
            d[0] * self.right[2] + d[1] * self.up[2] + d[2] * self.forward[2],
        ]
    }
}
