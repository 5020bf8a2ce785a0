//! nonrigid-eval (under construction).
