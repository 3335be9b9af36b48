//! Model files on arbitrary text: a checked model (which must write back and parse
//! again to the same model) or an error at its key.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(mf) = frictionid::io::model_file::parse_model(text, "fuzz.toml") {
            let again = frictionid::io::model_file::parse_model(&frictionid::io::model_file::to_toml(&mf), "again.toml")
                .expect("a model file frictionid writes reads back");
            assert_eq!(again.model, mf.model);
        }
    }
});
