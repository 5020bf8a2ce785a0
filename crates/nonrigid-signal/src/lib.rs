//! One-dimensional signal analysis for nonrigid: the Morlet filter bank and the wavelet scattering
//! transform of Mallat (2012) and Anden and Mallat (2014), built the way Kymatio 0.3 builds it so
//! the two agree, on the `rustfft` crate.
//!
//! ```
//! use nonrigid_signal::{Scattering1d, ScatteringOptions};
//! // A 1024-sample chirp, averaged over windows of 64 samples.
//! let x: Vec<f64> = (0..1024).map(|t| (t as f64 * t as f64 * 1e-4).sin()).collect();
//! let transform = Scattering1d::new(1024, ScatteringOptions::for_window(64)).unwrap();
//! let s = transform.transform(&x).unwrap();
//! assert_eq!(s.frames, 1024 / 64);
//! assert_eq!(s.values.len(), s.paths.len() * s.frames);
//! assert!(s.values.iter().all(|v| v.is_finite()));
//! ```
//!
//! Modules: [`filter_bank`] (Morlet wavelets and Gaussian low-pass in the Fourier domain, the
//! constant-Q plus linear frequency layout, Littlewood-Paley sums) and [`scattering`] (orders 0 to
//! 2 with padding, subsampling and cropping as Kymatio does).

pub mod error;
pub mod filter_bank;
pub mod scattering;

pub use error::SignalError;
pub use scattering::{Path, Scattering, Scattering1d, ScatteringOptions};
