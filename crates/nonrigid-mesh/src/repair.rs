//! Opt-in repair steps: unreferenced vertices, duplicate vertices, degenerate and duplicate faces, largest component.
