//! Arbitrary text into the config loader: a config or an error naming the file, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = aar_hil::config::Config::from_toml_str(text, std::path::Path::new("fuzz.toml"));
    }
});
