//! Fuzzes `Model::from_bytes` (a `models/<family>.model` file) for every registered family: the
//! first byte picks the family, the rest is the file. Any input is an error or a model whose
//! header names that family.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    let families = nonrigid_methods::registry::families();
    let family = &families[pick as usize % families.len()];
    if let Ok(model) = nonrigid_methods::family::Model::from_bytes(family.as_ref(), bytes) {
        assert_eq!(model.header.family, family.id());
    }
});
