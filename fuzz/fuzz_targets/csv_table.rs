//! The CSV loader on arbitrary bytes: a table or an error naming file, line and field.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(t) = frictionid::io::parse_table(text, "fuzz.csv") {
            for name in t.header.clone() {
                let _ = t.column(&name);
            }
        }
    }
});
