//! Fuzzes format sniffing and gzip detection in front of every reader.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = nonrigid_mesh::io::read_mesh_from_bytes(data, None, Path::new("fuzz")) {
        let n = m.positions.len() as u32;
        assert!(m.triangles.iter().flatten().all(|&v| v < n));
        assert!(m.positions.iter().flatten().all(|c| c.is_finite()));
    }
});
