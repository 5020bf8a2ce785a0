//! Small 3-vector and rotation helpers for the skeletons. Hand-written: a few lines, and the
//! workspace's mesh type uses plain `[f64; 3]`, so a linear-algebra crate would only add
//! conversions.

use serde::Serialize;

/// A point or direction.
pub type V3 = [f64; 3];

/// `a + b`.
#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`.
#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `s * a`.
#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Dot product.
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean norm.
#[inline]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`; `a` itself when it is zero.
#[inline]
pub fn normalize(a: V3) -> V3 {
    let l = norm(a);
    if l > 0.0 {
        scale(a, 1.0 / l)
    } else {
        a
    }
}

/// A rotation matrix, row-major.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rot(pub [[f64; 3]; 3]);

impl Rot {
    /// The identity.
    pub const IDENTITY: Rot = Rot([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    /// Rotation by `angle` radians about the unit `axis` (Rodrigues' formula).
    pub fn axis_angle(axis: V3, angle: f64) -> Rot {
        let [x, y, z] = normalize(axis);
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        Rot([
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ])
    }

    /// The shortest rotation taking +z to the direction `d`.
    pub fn z_to(d: V3) -> Rot {
        let d = normalize(d);
        let z = [0.0, 0.0, 1.0];
        let c = dot(z, d);
        if c < -1.0 + 1e-12 {
            return Rot::axis_angle([1.0, 0.0, 0.0], std::f64::consts::PI);
        }
        let axis = cross(z, d);
        if norm(axis) < 1e-12 {
            return Rot::IDENTITY;
        }
        Rot::axis_angle(axis, c.clamp(-1.0, 1.0).acos())
    }

    /// The rotation whose columns (images of local x, y, z) are `x`, `y`, `z`.
    pub fn from_columns(x: V3, y: V3, z: V3) -> Rot {
        Rot([[x[0], y[0], z[0]], [x[1], y[1], z[1]], [x[2], y[2], z[2]]])
    }

    /// The frame with local z along `dir` and local x along `side` made perpendicular to it
    /// (any perpendicular when `side` is parallel to `dir`).
    pub fn frame(dir: V3, side: V3) -> Rot {
        let z = normalize(dir);
        let mut x = sub(side, scale(z, dot(side, z)));
        if norm(x) < 1e-9 {
            let alt = if z[0].abs() < 0.9 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            };
            x = sub(alt, scale(z, dot(alt, z)));
        }
        let x = normalize(x);
        Rot::from_columns(x, cross(z, x), z)
    }

    /// The inverse (transpose).
    pub fn transpose(&self) -> Rot {
        let a = &self.0;
        Rot(std::array::from_fn(|i| std::array::from_fn(|j| a[j][i])))
    }

    /// The product `self * o`.
    pub fn mul(&self, o: &Rot) -> Rot {
        let a = &self.0;
        let b = &o.0;
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
            }
        }
        Rot(r)
    }

    /// The rotated vector `self * v`.
    #[inline]
    pub fn apply(&self, v: V3) -> V3 {
        let a = &self.0;
        [dot(a[0], v), dot(a[1], v), dot(a[2], v)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_to_maps_z_onto_direction() {
        for d in [[1.0, 2.0, -3.0], [0.0, 0.0, -1.0], [0.0, 0.0, 2.0]] {
            let r = Rot::z_to(d);
            let got = r.apply([0.0, 0.0, 1.0]);
            let want = normalize(d);
            assert!(norm(sub(got, want)) < 1e-12, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn rotations_preserve_length_and_compose() {
        let a = Rot::axis_angle([1.0, 1.0, 0.0], 0.7);
        let b = Rot::axis_angle([0.0, 1.0, 1.0], -1.3);
        let v = [0.3, -2.0, 0.5];
        assert!((norm(a.apply(v)) - norm(v)).abs() < 1e-12);
        let ab = a.mul(&b).apply(v);
        let seq = a.apply(b.apply(v));
        assert!(norm(sub(ab, seq)) < 1e-12);
    }
}
