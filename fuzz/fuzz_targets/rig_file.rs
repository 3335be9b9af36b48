//! Rig files of both kinds on arbitrary text: a checked rig or an error at its key.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = frictionid::io::rig::parse_rig(text, "fuzz.toml");
        let _ = frictionid::io::driven::parse_driven_rig(text, "fuzz.toml");
    }
});
