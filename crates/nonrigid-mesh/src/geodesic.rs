//! Geodesic distances on triangle meshes.
