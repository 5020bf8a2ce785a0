//! nonrigid-synth (under construction).
