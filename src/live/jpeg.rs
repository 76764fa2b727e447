//! A camera frame as JPEG, through OpenCV's imgcodecs (already linked for
//! the vision), for `foxglove.CompressedImage`.

use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;

use crate::camera::{Frame, PixelFormat};

/// Encodes `frame` (BGR, or Bayer/mono demosaiced first) at `quality` (1-100).
pub fn encode(frame: &Frame, quality: i32) -> Result<Vec<u8>, String> {
    let bgr;
    let frame = if frame.format == PixelFormat::Bgr8 {
        frame
    } else {
        bgr = crate::camera::bayer::to_bgr(frame).map_err(|e| e.to_string())?;
        &bgr
    };
    let (w, h) = (frame.width as i32, frame.height as i32);
    let flat = Mat::new_rows_cols_with_data(h, 3 * w, &frame.data[..]).map_err(|e| e.to_string())?;
    let mat = flat.reshape(3, h).map_err(|e| e.to_string())?;
    let mut buf = Vector::<u8>::new();
    let params = Vector::<i32>::from_iter([imgcodecs::IMWRITE_JPEG_QUALITY, quality.clamp(1, 100)]);
    imgcodecs::imencode(".jpg", &mat, &mut buf, &params).map_err(|e| e.to_string())?;
    Ok(buf.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_comes_back_from_its_jpeg() {
        let (w, h) = (64u32, 48u32);
        let data: Vec<u8> = (0..w * h).flat_map(|i| [(i % 256) as u8, 128, 40]).collect();
        let frame = Frame::new(1, w, h, PixelFormat::Bgr8, data, 0).unwrap();
        let jpeg = encode(&frame, 90).unwrap();
        assert_eq!(&jpeg[..2], &[0xFF, 0xD8], "JPEG start-of-image marker");
        let back = imgcodecs::imdecode(&Vector::<u8>::from_slice(&jpeg), imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!((back.cols(), back.rows()), (64, 48));
    }
}
