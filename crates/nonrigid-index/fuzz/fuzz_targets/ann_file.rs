//! Fuzzes `Ann::from_bytes` and `Ann::check` (an `ann/<run>.hnsw` graph or `ann/<run>.q4`
//! quantised-scan file) against fixed descriptors: a structure that passes its check must
//! search without panicking and return rows that exist.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonrigid_index::search::Ann;
use nonrigid_index::store::Descriptors;

fuzz_target!(|data: &[u8]| {
    let rows: Vec<Vec<f32>> = (0..40)
        .map(|i| (0..4).map(|j| ((i * 7 + j * 3) % 11) as f32).collect())
        .collect();
    let desc = Descriptors::from_rows(&rows);
    if let Ok(ann) = Ann::from_bytes(data) {
        if ann.check(&desc).is_ok() {
            for hit in ann.search(&desc, &[1.0, 2.0, 3.0, 4.0], 5) {
                assert!(hit.shape < 40);
            }
        }
    }
});
