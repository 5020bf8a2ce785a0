//! Classic baselines: ShapeDNA (Reuter et al. 2006) and D2 (Osada et al. 2002).
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn shape_dna_family() -> Option<Box<dyn Family>> {
    None
}

/// The family, once implemented.
pub fn d2_family() -> Option<Box<dyn Family>> {
    None
}
