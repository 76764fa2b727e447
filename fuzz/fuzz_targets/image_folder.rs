//! Arbitrary bytes as an image file, or as `timestamps.csv`: the image-folder
//! reader's two parsers must return a value or an error, never panic.
#![no_main]

use std::path::Path;

use aar_hil::camera::replay::folder::{decode_bytes, parse_timestamps};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, rest)) = data.split_first() else { return };
    if selector % 2 == 0 {
        if let Ok(img) = decode_bytes(rest) {
            assert_eq!(img.data.len(), (img.width * img.height) as usize * img.format.bytes_per_pixel());
        }
    } else if let Ok(text) = std::str::from_utf8(rest) {
        let n = usize::from(selector / 2 % 16) + 1;
        if let Ok(stamps) = parse_timestamps(text, n, Path::new("timestamps.csv")) {
            assert_eq!(stamps.len(), n);
        }
    }
});
