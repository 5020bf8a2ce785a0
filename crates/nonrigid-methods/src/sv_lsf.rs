//! SV-LSF and SV-LSF_kpca50 (Furuya and Ohbuchi; paper 5.3).
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn family() -> Option<Box<dyn Family>> {
    None
}
