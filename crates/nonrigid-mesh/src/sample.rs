//! Surface sampling (Osada et al. 2002) and farthest-point subsampling.
