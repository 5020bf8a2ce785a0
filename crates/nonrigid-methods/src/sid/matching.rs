//! Shape dissimilarity of SID (section 5.10.4): the minimum-cost maximal matching of two sets
//! of feature images, cost = L1 distance between images, shape distance = the mean matched cost.
//!
//! The matching is `pathfinding`'s Kuhn-Munkres (Hungarian algorithm, `O(m^2 n)`, rectangular:
//! the smaller set is matched into the larger). It needs totally ordered weights, so the costs
//! are scaled to integers: `round(c * 2^40 / c_max)`, with `c_max` the largest cost of the pair,
//! which keeps every cost to a relative `2^-40` and every sum of up to `2^20` costs inside `i64`.
//! The distance is the optimal integer total divided back: the same for `(a, b)` and `(b, a)`
//! (the transposed problem has the same optimum and the same scale) and exactly 0 for equal
//! sets. `pathfinding` is a well-kept crate whose assignment solver is tested against brute force
//! upstream; a float Hungarian would have to be hand-written.

use pathfinding::kuhn_munkres::kuhn_munkres_min;
use pathfinding::matrix::Matrix;

/// The integer scale of the largest cost of a pair.
const COST_SCALE: f64 = (1u64 << 40) as f64;

/// L1 distance between two equal-length images, summed in eight fixed lanes (the compiler
/// vectorises it; the order of the sums is fixed, so the result is reproducible).
pub fn l1(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += (x[k] - y[k]).abs();
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ra.iter().zip(rb) {
        tail += (x - y).abs();
    }
    lanes.iter().sum::<f32>() + tail
}

/// The mean cost of a minimum-cost maximal matching between feature sets `a` and `b`, each a
/// flat concatenation of images of `image_len` values. Two empty sets are at 0; an empty set
/// and a non-empty one at infinity; a length that is not a whole number of images gives NaN.
pub fn matching_distance(a: &[f32], b: &[f32], image_len: usize) -> f64 {
    if image_len == 0 || !a.len().is_multiple_of(image_len) || !b.len().is_multiple_of(image_len) {
        return f64::NAN;
    }
    let (na, nb) = (a.len() / image_len, b.len() / image_len);
    if na == 0 || nb == 0 {
        return if na == nb { 0.0 } else { f64::INFINITY };
    }
    // Rows: the smaller set (Kuhn-Munkres matches every row).
    let (rows, cols, nr, nc) = if na <= nb {
        (a, b, na, nb)
    } else {
        (b, a, nb, na)
    };
    let mut costs = Vec::with_capacity(nr * nc);
    for i in 0..nr {
        let x = &rows[i * image_len..(i + 1) * image_len];
        for j in 0..nc {
            costs.push(l1(x, &cols[j * image_len..(j + 1) * image_len]));
        }
    }
    let c_max = costs.iter().fold(0.0f32, |m, &c| m.max(c)) as f64;
    if !c_max.is_finite() {
        return f64::NAN;
    }
    if c_max == 0.0 {
        return 0.0;
    }
    let scale = COST_SCALE / c_max;
    let weights: Vec<i64> = costs
        .iter()
        .map(|&c| (c as f64 * scale).round() as i64)
        .collect();
    let Ok(matrix) = Matrix::from_vec(nr, nc, weights) else {
        return f64::NAN;
    };
    let (total, _) = kuhn_munkres_min(&matrix);
    total as f64 / scale / nr as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The mean cost of the best injection of the smaller set into the larger, by trying them
    /// all, in f64 from the f32 L1 costs.
    fn brute_force(a: &[f32], b: &[f32], len: usize) -> f64 {
        let (s, l) = if a.len() <= b.len() { (a, b) } else { (b, a) };
        let (ns, nl) = (s.len() / len, l.len() / len);
        let cost =
            |i: usize, j: usize| l1(&s[i * len..(i + 1) * len], &l[j * len..(j + 1) * len]) as f64;
        fn best(
            i: usize,
            used: &mut Vec<bool>,
            ns: usize,
            cost: &dyn Fn(usize, usize) -> f64,
        ) -> f64 {
            if i == ns {
                return 0.0;
            }
            let mut m = f64::INFINITY;
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    m = m.min(cost(i, j) + best(i + 1, used, ns, cost));
                    used[j] = false;
                }
            }
            m
        }
        best(0, &mut vec![false; nl], ns, &cost) / ns as f64
    }

    #[test]
    fn matching_equals_brute_force_on_small_sets() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let len = 11;
        for trial in 0..60 {
            let na = 1 + trial % 5;
            let nb = 1 + (trial / 5) % 6;
            let a: Vec<f32> = (0..na * len).map(|_| rng.random_range(0.0..2.0)).collect();
            let b: Vec<f32> = (0..nb * len).map(|_| rng.random_range(0.0..2.0)).collect();
            let d = matching_distance(&a, &b, len);
            let e = brute_force(&a, &b, len);
            assert!((d - e).abs() <= 1e-9 * e.max(1.0), "{na}x{nb}: {d} vs {e}");
            // Symmetric to the last bit.
            assert_eq!(d, matching_distance(&b, &a, len));
        }
    }

    #[test]
    fn hand_worked_rectangular_matching() {
        // One-value images: a = {0, 10}, b = {1, 9, 100}: the best pairs are 0-1 and 10-9,
        // mean cost 1; a greedy choice from 10 first would also give 1, so add a trap: a = {0, 5},
        // b = {4, 100}: 0-4 (4) + 5-100 (95) = 99 against 0-100 + 5-4 = 101: mean 49.5.
        assert!((matching_distance(&[0.0, 10.0], &[1.0, 9.0, 100.0], 1) - 1.0).abs() < 1e-9);
        assert!((matching_distance(&[0.0, 5.0], &[4.0, 100.0], 1) - 49.5).abs() < 1e-9);
        // Equal sets in another order are at 0.
        assert_eq!(
            matching_distance(&[1.0, 2.0, 3.0], &[3.0, 1.0, 2.0], 1),
            0.0
        );
    }

    #[test]
    fn empty_and_malformed_sets() {
        assert_eq!(matching_distance(&[], &[], 4), 0.0);
        assert_eq!(matching_distance(&[], &[1.0; 4], 4), f64::INFINITY);
        assert!(matching_distance(&[1.0; 5], &[1.0; 4], 4).is_nan());
        assert!(matching_distance(&[1.0; 4], &[1.0; 4], 0).is_nan());
    }

    #[test]
    fn l1_matches_a_plain_sum() {
        let a: Vec<f32> = (0..37).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..37).map(|i| (i as f32 * 0.11).cos()).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| (x - y).abs() as f64).sum();
        assert!((l1(&a, &b) as f64 - plain).abs() < 1e-4);
    }
}
