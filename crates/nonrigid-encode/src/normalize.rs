//! Normalisers shared by every encoder: power ("signed square root" when p = 1/2; Perronnin et
//! al. 2010, "Improving the Fisher kernel", sec. 3), L1 and L2. All operate in place; a zero vector
//! stays zero.

/// Power normalisation `z <- sign(z) |z|^p`.
pub fn power(v: &mut [f32], p: f64) {
    for z in v.iter_mut() {
        let a = (*z as f64).abs().powf(p);
        *z = (a * (*z as f64).signum()) as f32;
        if a == 0.0 {
            *z = 0.0;
        }
    }
}

/// Scale to unit L1 norm (sum of absolute values computed in f64).
pub fn l1(v: &mut [f32]) {
    let s: f64 = v.iter().map(|&z| (z as f64).abs()).sum();
    if s > 0.0 {
        v.iter_mut().for_each(|z| *z = (*z as f64 / s) as f32);
    }
}

/// Scale to unit L2 norm (computed in f64).
pub fn l2(v: &mut [f32]) {
    let s: f64 = v
        .iter()
        .map(|&z| (z as f64) * (z as f64))
        .sum::<f64>()
        .sqrt();
    if s > 0.0 {
        v.iter_mut().for_each(|z| *z = (*z as f64 / s) as f32);
    }
}

/// Which normalisation an encoder applies last.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Norm {
    /// Leave as is.
    None,
    /// Unit sum of absolute values.
    L1,
    /// Unit Euclidean norm.
    L2,
}

impl Norm {
    /// Apply this normalisation in place.
    pub fn apply(self, v: &mut [f32]) {
        match self {
            Norm::None => {}
            Norm::L1 => l1(v),
            Norm::L2 => l2(v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_keeps_sign_and_zero() {
        let mut v = [4.0f32, -9.0, 0.0, 1.0];
        power(&mut v, 0.5);
        assert_eq!(v, [2.0, -3.0, 0.0, 1.0]);
    }

    #[test]
    fn l1_l2_hand_values() {
        let mut a = [3.0f32, -1.0];
        l1(&mut a);
        assert!((a[0] - 0.75).abs() < 1e-7 && (a[1] + 0.25).abs() < 1e-7);
        let mut b = [3.0f32, 4.0];
        l2(&mut b);
        assert!((b[0] - 0.6).abs() < 1e-7 && (b[1] - 0.8).abs() < 1e-7);
        let mut z = [0.0f32; 3];
        l2(&mut z);
        assert_eq!(z, [0.0; 3]);
    }
}
