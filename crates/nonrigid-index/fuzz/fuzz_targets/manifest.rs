//! Fuzzes reading `manifest.json`: any bytes are an error or a manifest that writes back to JSON
//! and reads again as the same value.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonrigid_index::manifest::Manifest;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = serde_json::from_slice::<Manifest>(data) {
        let text = serde_json::to_string(&m).expect("a manifest serialises");
        let again: Manifest = serde_json::from_str(&text).expect("and reads back");
        assert_eq!(
            serde_json::to_string(&again).unwrap(),
            text,
            "manifest round trip"
        );
    }
});
