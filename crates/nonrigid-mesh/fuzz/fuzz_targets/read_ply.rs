//! Fuzzes the PLY reader: any input either parses to a valid mesh or is an error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = nonrigid_mesh::io::ply::read_ply(data, Path::new("fuzz.ply")) {
        let n = m.positions.len() as u32;
        assert!(m.triangles.iter().flatten().all(|&v| v < n));
        assert!(m.positions.iter().flatten().all(|c| c.is_finite()));
    }
});
