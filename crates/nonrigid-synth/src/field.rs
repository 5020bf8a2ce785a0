//! The implicit surface of a posed model: a smooth union of the bones' primitives.
//!
//! Each primitive gives a distance-like function (exact for a torus; for a tapered capsule, the
//! distance to the axis minus the interpolated radius at the closest axis point, which is
//! continuous and exact for equal radii). They are combined by the polynomial smooth minimum
//! (Quilez, "Smooth minimum", 2013: `min(a, b) - h² k / 4`, `h = max(k - |a - b|, 0) / k`), so
//! parts fuse with a fillet of width `k` at joints and wherever they touch. Hand-written: a few
//! lines per primitive.

use crate::geom::{dot, norm, scale, sub, V3};
use crate::plan::Prim;
use crate::pose::segment_distance;

/// Polynomial smooth minimum with blend radius `k`.
#[inline]
pub fn smin(a: f64, b: f64, k: f64) -> f64 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

/// The distance-like value of one primitive at `p` (negative inside).
#[inline]
pub fn prim_value(prim: &Prim, p: V3) -> f64 {
    match *prim {
        Prim::Cone { a, b, ra, rb } => {
            let (d, t) = segment_distance(p, a, b);
            d - (ra + t * (rb - ra))
        }
        Prim::Torus {
            center,
            axis,
            major,
            minor,
        } => {
            let q = sub(p, center);
            let h = dot(q, axis);
            let radial = norm(sub(q, scale(axis, h)));
            ((radial - major).powi(2) + h * h).sqrt() - minor
        }
    }
}

/// Axis-aligned bounds `(lo, hi)` of a primitive.
pub fn prim_bounds(prim: &Prim) -> (V3, V3) {
    match *prim {
        Prim::Cone { a, b, ra, rb } => {
            let r = ra.max(rb);
            let mut lo = [0.0; 3];
            let mut hi = [0.0; 3];
            for k in 0..3 {
                lo[k] = a[k].min(b[k]) - r;
                hi[k] = a[k].max(b[k]) + r;
            }
            (lo, hi)
        }
        Prim::Torus {
            center,
            major,
            minor,
            ..
        } => {
            let r = major + minor;
            (
                [center[0] - r, center[1] - r, center[2] - r],
                [center[0] + r, center[1] + r, center[2] + r],
            )
        }
    }
}

/// A posed model's implicit function: the smooth union of its primitives.
#[derive(Debug, Clone)]
pub struct Field {
    /// World-space primitives, in plan order (the union is evaluated in this order).
    pub prims: Vec<Prim>,
    /// Blend radius.
    pub blend: f64,
}

impl Field {
    /// The field value at `p` (negative inside the model).
    pub fn value(&self, p: V3) -> f64 {
        let mut f = FAR;
        for prim in &self.prims {
            f = smin(f, prim_value(prim, p), self.blend);
        }
        f
    }

    /// Bounds of the whole model.
    pub fn bounds(&self) -> (V3, V3) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.prims {
            let (a, b) = prim_bounds(p);
            for k in 0..3 {
                lo[k] = lo[k].min(a[k]);
                hi[k] = hi[k].max(b[k]);
            }
        }
        (lo, hi)
    }

    /// Estimated surface area (sum of the primitives' areas, ignoring overlaps).
    pub fn area_estimate(&self) -> f64 {
        use std::f64::consts::PI;
        self.prims
            .iter()
            .map(|p| match *p {
                Prim::Cone { a, b, ra, rb } => {
                    let l = norm(sub(b, a));
                    PI * (ra + rb) * (l * l + (ra - rb).powi(2)).sqrt()
                        + 2.0 * PI * (ra * ra + rb * rb)
                }
                Prim::Torus { major, minor, .. } => 4.0 * PI * PI * major * minor,
            })
            .sum()
    }
}

/// The value used for "far outside everything".
pub const FAR: f64 = 1e9;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capsule_and_torus_values_are_distances() {
        let c = Prim::Cone {
            a: [0.0, 0.0, 0.0],
            b: [0.0, 0.0, 2.0],
            ra: 0.5,
            rb: 0.5,
        };
        assert!((prim_value(&c, [1.5, 0.0, 1.0]) - 1.0).abs() < 1e-12);
        assert!((prim_value(&c, [0.0, 0.0, 3.0]) - 0.5).abs() < 1e-12);
        let t = Prim::Torus {
            center: [0.0; 3],
            axis: [0.0, 0.0, 1.0],
            major: 1.0,
            minor: 0.25,
        };
        assert!((prim_value(&t, [1.0, 0.0, 0.0]) + 0.25).abs() < 1e-12);
        assert!((prim_value(&t, [0.0, 0.0, 0.0]) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn smooth_min_is_below_min_and_exact_far_apart() {
        assert_eq!(smin(1.0, 3.0, 0.5), 1.0);
        let v = smin(1.0, 1.0, 0.4);
        assert!((v - 0.9).abs() < 1e-12);
        assert!(smin(0.2, 0.3, 0.5) < 0.2);
    }
}
