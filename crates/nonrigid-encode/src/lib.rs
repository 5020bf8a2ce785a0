//! nonrigid-encode (under construction).
