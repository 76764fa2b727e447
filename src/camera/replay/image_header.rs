//! The pixel size an image file declares, read from its header without
//! decoding it.
//!
//! A PNG compresses a plain image about a thousand to one, so a 1.2 MB file
//! can declare 20000x20000 pixels and take 1.2 GB (BGR) once decoded. The
//! folder replay reads the declared size first and refuses what it cannot
//! use before OpenCV allocates anything.
//!
//! - PNG: the 8-byte signature, then the `IHDR` chunk, whose first fields
//!   are the width and the height, 4 bytes each, big-endian (PNG
//!   specification, section 11.2.2).
//! - JPEG: markers from `FF D8`; the size is in the first start-of-frame
//!   segment (`FF C0`..`FF CF` except `C4` DHT, `C8` JPG and `CC` DAC):
//!   length (2), precision (1), height (2), width (2), big-endian (ITU-T
//!   T.81, B.2.2). Other segments carry their length and are skipped.

/// Images larger than this on a side are refused unread.
pub const MAX_SIDE_PX: u32 = 16_384;
/// Images with more pixels than this are refused unread: 64 Mpx is 192 MB
/// as BGR, fifty times the rig camera's 1292x964 frame.
pub const MAX_PIXELS: u64 = 64 * 1024 * 1024;

/// Whether the bytes begin as a JPEG file does (its start-of-image marker).
#[must_use]
pub fn is_jpeg(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0xFF, 0xD8])
}

/// Width and height, pixels, as the file's header declares them.
pub fn declared_size(bytes: &[u8]) -> Result<(u32, u32), String> {
    let (width, height) = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        png_size(bytes)?
    } else if is_jpeg(bytes) {
        jpeg_size(bytes)?
    } else if bytes.is_empty() {
        return Err("empty file".into());
    } else {
        return Err("not a PNG or JPEG file (no PNG signature or JPEG start marker)".into());
    };
    if width == 0 || height == 0 {
        return Err(format!("the header declares {width}x{height} pixels"));
    }
    let pixels = u64::from(width) * u64::from(height);
    if width > MAX_SIDE_PX || height > MAX_SIDE_PX || pixels > MAX_PIXELS {
        return Err(format!(
            "the header declares {width}x{height} pixels, more than the {MAX_SIDE_PX} px a side and \
             {} Mpx this replay decodes; refused without decoding",
            MAX_PIXELS / (1024 * 1024)
        ));
    }
    Ok((width, height))
}

fn be16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_be_bytes([*b.get(at)?, *b.get(at + 1)?]))
}

fn be32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_be_bytes([*b.get(at)?, *b.get(at + 1)?, *b.get(at + 2)?, *b.get(at + 3)?]))
}

fn png_size(b: &[u8]) -> Result<(u32, u32), String> {
    // Signature (8), IHDR length (4), "IHDR" (4), width (4), height (4).
    if b.get(12..16) != Some(b"IHDR") {
        return Err("PNG without an IHDR chunk first".into());
    }
    match (be32(b, 16), be32(b, 20)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err("PNG cut short inside its IHDR chunk".into()),
    }
}

fn jpeg_size(b: &[u8]) -> Result<(u32, u32), String> {
    let mut at = 2;
    loop {
        // Fill bytes (FF FF ...) may precede a marker.
        while b.get(at) == Some(&0xFF) && b.get(at + 1) == Some(&0xFF) {
            at += 1;
        }
        let (Some(&0xFF), Some(&marker)) = (b.get(at), b.get(at + 1)) else {
            return Err("JPEG ends (or breaks off) before its frame header".into());
        };
        at += 2;
        match marker {
            // Markers without a length: TEM, RSTn.
            0x01 | 0xD0..=0xD7 => continue,
            0xD9 | 0xDA => return Err("JPEG without a frame header before its scan".into()),
            0xC0..=0xCF if !matches!(marker, 0xC4 | 0xC8 | 0xCC) => {
                return match (be16(b, at + 3), be16(b, at + 5)) {
                    (Some(h), Some(w)) => Ok((u32::from(w), u32::from(h))),
                    _ => Err("JPEG cut short inside its frame header".into()),
                };
            }
            _ => {
                let len = be16(b, at).ok_or("JPEG cut short inside a segment length")?;
                if len < 2 {
                    return Err(format!("JPEG segment FF{marker:02X} with length {len}"));
                }
                at += usize::from(len);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Mat, Scalar, Vector};
    use opencv::imgcodecs;
    use opencv::prelude::*;

    fn encoded(ext: &str, width: i32, height: i32) -> Vec<u8> {
        let mat =
            Mat::new_rows_cols_with_default(height, width, opencv::core::CV_8UC3, Scalar::all(90.0)).unwrap();
        let mut buf = Vector::<u8>::new();
        assert!(imgcodecs::imencode_def(ext, &mat, &mut buf).unwrap());
        buf.to_vec()
    }

    #[test]
    fn the_size_of_pngs_and_jpegs_as_opencv_writes_them() {
        for (w, h) in [(1292, 964), (7, 3), (700, 540)] {
            assert_eq!(declared_size(&encoded(".png", w, h)), Ok((w as u32, h as u32)));
            assert_eq!(declared_size(&encoded(".jpg", w, h)), Ok((w as u32, h as u32)));
        }
    }

    #[test]
    fn huge_empty_and_foreign_files_are_refused_by_their_header() {
        let mut png = encoded(".png", 4, 4);
        png[16..20].copy_from_slice(&20_000u32.to_be_bytes());
        png[20..24].copy_from_slice(&20_000u32.to_be_bytes());
        let e = declared_size(&png).unwrap_err();
        assert!(e.contains("20000x20000") && e.contains("without decoding"), "{e}");
        assert_eq!(declared_size(b""), Err("empty file".into()));
        assert!(declared_size(b"GIF89a").unwrap_err().contains("not a PNG or JPEG"));
        let jpg = encoded(".jpg", 9, 9);
        assert!(declared_size(&jpg[..30]).is_err());
        assert!(declared_size(&png[..18]).unwrap_err().contains("cut short"));
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(mut bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..64), jpeg in proptest::prelude::any::<bool>()) {
            if jpeg && bytes.len() >= 2 {
                bytes[0] = 0xFF;
                bytes[1] = 0xD8;
            }
            let _ = declared_size(&bytes);
        }
    }
}
