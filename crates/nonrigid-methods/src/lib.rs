//! nonrigid-methods (under construction).
