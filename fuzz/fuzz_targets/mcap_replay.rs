//! Arbitrary bytes as an MCAP recording: opening and reading it must end in
//! frames or an error, never a panic, a hang or an allocation blow-up.
#![no_main]

use aar_hil::camera::replay::Clip;
use aar_hil::camera::replay::mcap_file::McapImages;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The reader streams from a file, as replay does.
    let path = std::env::temp_dir().join(format!("aar-hil-fuzz-{}.mcap", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    if let Ok(mut clip) = McapImages::open(&path, "/camera/image") {
        for _ in 0..10_000 {
            match clip.read() {
                Ok(Some(_)) => {}
                _ => break,
            }
        }
    }
});
