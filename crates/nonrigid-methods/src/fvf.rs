//! FVF-HKS, FVF-SIHKS, FVF-WKS (Limberger and Wilson; paper 5.8): Fisher vectors of spectral signatures.
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn family() -> Option<Box<dyn Family>> {
    None
}
