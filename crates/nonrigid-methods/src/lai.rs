//! HKS, SA, WKS and Multi-Feature (Lai, Sun and Li; paper 5.6).
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn family() -> Option<Box<dyn Family>> {
    None
}
