//! nonrigid-spectral (under construction).
