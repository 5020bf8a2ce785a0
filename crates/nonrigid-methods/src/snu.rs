//! SNU_1 and SNU_2 (Choi; paper 5.1; Smeets et al. 2009): geodesic distance distributions.
//!
//! Not yet implemented.

use crate::Family;

/// The family, once implemented.
pub fn family() -> Option<Box<dyn Family>> {
    None
}
