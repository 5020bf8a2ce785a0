//! CompactBoFHKS-{4D,5D,10D,19D} (ElNaghy; paper 5.2).
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn family() -> Option<Box<dyn Family>> {
    None
}
