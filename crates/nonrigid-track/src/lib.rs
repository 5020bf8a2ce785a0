//! nonrigid-track (under construction).
