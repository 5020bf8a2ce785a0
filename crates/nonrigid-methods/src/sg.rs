//! SG_L1..SG_L5 (C. Li; paper 5.7): spectral graph wavelet signatures with intrinsic spatial pyramid matching.
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn family() -> Option<Box<dyn Family>> {
    None
}
