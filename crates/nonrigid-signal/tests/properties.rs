//! Properties of the filter bank and the scattering transform that follow from their definitions:
//! the Littlewood-Paley bounds, energy non-expansiveness, a pure tone's coefficients derived by
//! hand, homogeneity.

use nonrigid_signal::filter_bank::{littlewood_paley, scattering_filter_bank};
use nonrigid_signal::{Path, Scattering1d, ScatteringOptions};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

#[test]
fn littlewood_paley_sum_within_bounds() {
    // The banks TSASR uses, at its padded length.
    for t in [256usize, 1024] {
        let bank = scattering_filter_bank(16384, t.ilog2() as usize, (8, 1), t).unwrap();
        let n = bank.len;
        for (order, wavelets) in [(1, &bank.psi1), (2, &bank.psi2)] {
            let filters: Vec<&[f64]> = wavelets.iter().map(|w| w.levels[0].as_slice()).collect();
            let lp = littlewood_paley(&bank.phi.levels[0], &filters);
            // Upper bound of Anden and Mallat eq. 9: the wavelet transform is non-expansive.
            let max = lp.iter().cloned().fold(0.0, f64::max);
            assert!(max <= 1.0 + 1e-9, "T {t} order {order}: max {max}");
            // At zero frequency only phi counts, and phi_hat(0) = 1.
            assert!((lp[0] - 1.0).abs() < 1e-9);
            // Lower bound over the covered band |w| <= xi_max (see the filter_bank module doc:
            // the bank is not a tight frame; the sum dips near the low-pass's edge).
            let band = (wavelets[0].spec.xi * n as f64) as usize;
            let min = lp[..=band].iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(min > 0.15, "T {t} order {order}: min {min} over the band");
            // Symmetric in w for real filters.
            for k in 1..n / 2 {
                assert!((lp[k] - lp[n - k]).abs() < 1e-12);
            }
        }
    }
}

/// `sum |x|^2` of a complex signal.
fn energy(x: &[Complex64]) -> f64 {
    x.iter().map(|c| c.norm_sqr()).sum()
}

#[test]
fn wavelet_transform_is_non_expansive() {
    // ||x * phi||^2 + sum ||x * psi||^2 <= ||x||^2 for a real x (Parseval with the LP sum <= 1).
    let n = 4096;
    let bank = scattering_filter_bank(n, 8, (8, 1), 256).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let x: Vec<Complex64> = (0..n)
        .map(|_| Complex64::new(rng.random::<f64>() - 0.5, 0.0))
        .collect();
    let mut hat = x.clone();
    FftPlanner::new().plan_fft_forward(n).process(&mut hat);
    let filtered = |f: &[f64]| -> f64 {
        let mut y: Vec<Complex64> = hat.iter().zip(f).map(|(h, &g)| h * g).collect();
        FftPlanner::new().plan_fft_inverse(n).process(&mut y);
        energy(&y) / (n as f64 * n as f64)
    };
    let total: f64 = filtered(&bank.phi.levels[0])
        + bank
            .psi1
            .iter()
            .map(|w| filtered(&w.levels[0]))
            .sum::<f64>();
    let input = energy(&x);
    assert!(total <= input, "{total} > {input}");
    // And not far below: white noise spreads over the band, where the sum averages about 0.5.
    assert!(total > 0.2 * input, "{total} vs {input}");
}

#[test]
fn pure_tone_first_order_is_half_the_amplitude_at_the_matching_wavelet() {
    // x(t) = A cos(2 pi xi t) gives x * psi = (A/2) psi_hat(xi) e^{2 pi i xi t} (psi is analytic:
    // psi_hat(-xi) is negligible), a constant modulus, so S1(l) = (A/2) |psi_hat_l(xi)| phi_hat(0)
    // = (A/2) |psi_hat_l(xi)| away from the ends. At the wavelet centred at xi the unit l1 norm
    // makes psi_hat_l(xi) = 1; at its neighbour psi_hat is the Gaussian
    // exp(-(xi - xi')^2 / (2 sigma'^2)). Order 0 averages the tone out, and order 2 sees a
    // constant (psi_hat(0) = 0), so both vanish.
    let n = 4096;
    let amplitude = 2.5;
    let transform = Scattering1d::new(n, ScatteringOptions::for_window(64)).unwrap();
    let bank = transform.filter_bank();
    let target = 6;
    let xi = bank.psi1[target].spec.xi;
    let x: Vec<f64> = (0..n)
        .map(|t| amplitude * (2.0 * std::f64::consts::PI * xi * t as f64).cos())
        .collect();
    let s = transform.transform(&x).unwrap();
    let interior = s.frames / 4..3 * s.frames / 4;
    let path_index = |p: Path| s.paths.iter().position(|&q| q == p).unwrap();
    let at = |p: Path| s.path(path_index(p))[interior.clone()].to_vec();
    for v in at(Path::First(target)) {
        assert!(
            (v - amplitude / 2.0).abs() < 1e-3 * amplitude / 2.0,
            "S1 {v}"
        );
    }
    let next = &bank.psi1[target + 1].spec;
    let expect =
        amplitude / 2.0 * (-(xi - next.xi).powi(2) / (2.0 * next.sigma * next.sigma)).exp();
    for v in at(Path::First(target + 1)) {
        assert!(
            (v - expect).abs() < 1e-3 * expect,
            "S1 neighbour {v} vs {expect}"
        );
    }
    for v in at(Path::Zeroth) {
        assert!(v.abs() < 1e-6 * amplitude, "S0 {v}");
    }
    for (p, path) in s.paths.iter().enumerate() {
        if let Path::Second(n1, _) = path {
            if *n1 == target {
                for v in &s.path(p)[interior.clone()] {
                    assert!(v.abs() < 1e-3 * amplitude, "S2 {path:?} {v}");
                }
            }
        }
    }
}

#[test]
fn scattering_is_positively_homogeneous() {
    // Every operator in the cascade is linear or a modulus: S(c x) = |c| S(x) for orders >= 1.
    let n = 1024;
    let transform = Scattering1d::new(n, ScatteringOptions::for_window(32)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
    let scaled: Vec<f64> = x.iter().map(|v| -3.0 * v).collect();
    let (a, b) = (
        transform.transform(&x).unwrap(),
        transform.transform(&scaled).unwrap(),
    );
    for (p, path) in a.paths.iter().enumerate() {
        let sign = if path.order() == 0 { -3.0 } else { 3.0 };
        for (u, v) in a.path(p).iter().zip(b.path(p)) {
            assert!((sign * u - v).abs() <= 1e-9 * (1.0 + v.abs()));
        }
    }
}

#[test]
fn output_shape_follows_the_options() {
    let transform = Scattering1d::new(
        8192,
        ScatteringOptions {
            oversampling: 1,
            ..ScatteringOptions::for_window(256)
        },
    )
    .unwrap();
    assert_eq!(transform.frames(), 8192 / 128);
    let orders: Vec<usize> = transform.paths().iter().map(Path::order).collect();
    assert_eq!(orders[0], 0);
    assert!(orders.windows(2).all(|w| w[0] <= w[1]));
    let first = orders.iter().filter(|&&o| o == 1).count();
    assert_eq!(first, transform.filter_bank().psi1.len());
    let one = Scattering1d::new(
        8192,
        ScatteringOptions {
            max_order: 1,
            ..ScatteringOptions::for_window(256)
        },
    )
    .unwrap();
    assert_eq!(one.paths().len(), 1 + first);
}
