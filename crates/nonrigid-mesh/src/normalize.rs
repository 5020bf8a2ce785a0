//! Normalisation: area-weighted centring, unit area or unit bounding sphere scaling, bounding sphere.
