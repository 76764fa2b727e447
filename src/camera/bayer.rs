//! Bayer mosaic → BGR with OpenCV.
//!
//! GenICam `BayerRG8` is the CFA whose first row runs R G R G and whose second
//! runs G B G B (RGGB). OpenCV's classic `COLOR_Bayer??2BGR` codes name a
//! pattern by the second and third pixels of the *second* row, so RGGB is
//! `COLOR_BayerBG2BGR` (46), not `COLOR_BayerRG2BGR` (which swaps red and blue);
//! `COLOR_BayerRGGB2BGR` is the same value under an unambiguous name, and it is
//! the one used here (`docs/aravis.md`, "Demosaicing BayerRG8").

use std::sync::Arc;

use opencv::core::Mat;
use opencv::imgproc;
use opencv::prelude::*;

use super::{CameraError, Frame, PixelFormat};

/// OpenCV's code for GenICam BayerRG8 (RGGB) → BGR.
pub const CV_RGGB_TO_BGR: i32 = imgproc::COLOR_BayerRGGB2BGR;

/// Returns `frame` as BGR8: Bayer frames are demosaiced (bilinear), Mono8 is
/// replicated into three channels, BGR8 is passed through without a copy.
pub fn to_bgr(frame: &Frame) -> Result<Frame, CameraError> {
    to_bgr_of(frame, &frame.data)
}

/// [`to_bgr`] of `pixels` in place of `frame`'s own (the same size and
/// format: a copy the caller corrected, e.g. through a defect map, in a
/// buffer it keeps from frame to frame).
pub fn to_bgr_of(frame: &Frame, pixels: &[u8]) -> Result<Frame, CameraError> {
    let Some(Conversion { code, rows, cols }) = conversion(frame, pixels)? else { return Ok(frame.clone()) };
    let cv_err = |op: &'static str| {
        move |e: opencv::Error| CameraError::OpenCv { seq: frame.seq, op, reason: e.to_string() }
    };
    let src = Mat::new_rows_cols_with_data::<u8>(rows, cols, pixels).map_err(cv_err("wrap"))?;
    let mut dst = Mat::default();
    imgproc::cvt_color_def(&src, &mut dst, code).map_err(cv_err("cvtColor"))?;
    // One copy of the continuous BGR bytes: 3.7 MB for a 1292x964 frame, per
    // frame, where a per-pixel iterator costs several times the demosaic
    // itself in the test build (`benches/emulator.rs`).
    let bgr: Vec<u8> = dst.data_bytes().map_err(cv_err("data"))?.to_vec();
    let mut out = Frame::new(frame.seq, frame.width, frame.height, PixelFormat::Bgr8, bgr, frame.stamp_ns)?;
    out.received_at = frame.received_at;
    Ok(out)
}

/// [`to_bgr_of`] into `reuse`'s bytes when nothing else holds them any
/// more (the last frame's, once it was measured and dropped), else into a
/// new buffer, which `reuse` keeps for the next frame. The daemon converts
/// a 1292x964 frame 30 times a second: three fresh 3.7 MB buffers per
/// frame (OpenCV's output, its copy, the frame's) cost their page faults
/// each time the allocator has given the memory back, several milliseconds
/// on a loaded machine (`docs/defect-map.md`, "What it costs").
pub fn to_bgr_reusing(
    frame: &Frame,
    pixels: &[u8],
    reuse: &mut Option<Arc<[u8]>>,
) -> Result<Frame, CameraError> {
    let Some(Conversion { code, rows, cols }) = conversion(frame, pixels)? else { return Ok(frame.clone()) };
    let cv_err = |op: &'static str| {
        move |e: opencv::Error| CameraError::OpenCv { seq: frame.seq, op, reason: e.to_string() }
    };
    let n = frame.width as usize * frame.height as usize * 3;
    let mut buf = match reuse.take() {
        Some(b) if b.len() == n && Arc::strong_count(&b) == 1 && Arc::weak_count(&b) == 0 => b,
        _ => Arc::from(vec![0u8; n]),
    };
    {
        let bytes = Arc::get_mut(&mut buf).ok_or_else(|| bad_frame(frame))?;
        let src = Mat::new_rows_cols_with_data::<u8>(rows, cols, pixels).map_err(cv_err("wrap"))?;
        let start = bytes.as_ptr();
        let mut flat =
            Mat::new_rows_cols_with_data_mut::<u8>(rows, cols * 3, bytes).map_err(cv_err("wrap"))?;
        let mut dst = flat.reshape_mut(3, rows).map_err(cv_err("reshape"))?;
        imgproc::cvt_color_def(&src, &mut dst, code).map_err(cv_err("cvtColor"))?;
        // OpenCV writes into the header's memory only when its size and type
        // are what the conversion makes; had it allocated, take its bytes.
        if dst.data() != start {
            let made = dst.data_bytes().map_err(cv_err("data"))?.to_vec();
            drop(dst);
            drop(flat);
            bytes.copy_from_slice(&made);
        }
    }
    *reuse = Some(buf.clone());
    let mut out = Frame::new(frame.seq, frame.width, frame.height, PixelFormat::Bgr8, buf, frame.stamp_ns)?;
    out.received_at = frame.received_at;
    Ok(out)
}

/// OpenCV's conversion code for `frame` and its size as OpenCV takes it;
/// `None` for a BGR frame, which needs none.
struct Conversion {
    code: i32,
    rows: i32,
    cols: i32,
}

fn conversion(frame: &Frame, pixels: &[u8]) -> Result<Option<Conversion>, CameraError> {
    if pixels.len() != frame.data.len() {
        return Err(bad_frame(frame));
    }
    let code = match frame.format {
        PixelFormat::Bgr8 => return Ok(None),
        PixelFormat::BayerRg8 => CV_RGGB_TO_BGR,
        // OpenCV's unambiguous aliases name the pattern by its first row,
        // as GenICam does (`docs/aravis.md`, "Demosaicing BayerRG8").
        PixelFormat::BayerGr8 => imgproc::COLOR_BayerGRBG2BGR,
        PixelFormat::BayerGb8 => imgproc::COLOR_BayerGBRG2BGR,
        PixelFormat::BayerBg8 => imgproc::COLOR_BayerBGGR2BGR,
        PixelFormat::Mono8 => imgproc::COLOR_GRAY2BGR,
    };
    let rows = i32::try_from(frame.height).map_err(|_| bad_frame(frame))?;
    let cols = i32::try_from(frame.width).map_err(|_| bad_frame(frame))?;
    Ok(Some(Conversion { code, rows, cols }))
}

fn bad_frame(frame: &Frame) -> CameraError {
    CameraError::BadFrame {
        seq: frame.seq,
        width: frame.width,
        height: frame.height,
        format: frame.format,
        len: frame.data.len(),
    }
}

/// Samples a BGR image through an RGGB colour filter array: the inverse of
/// demosaicing, used to make test mosaics from known colour images and by the
/// synthetic camera to look like the Manta's raw output.
#[must_use]
pub fn mosaic_rggb_from_bgr(bgr: &[u8], width: usize, height: usize) -> Vec<u8> {
    let mut out = vec![0u8; width * height];
    for y in 0..height {
        for x in 0..width {
            let px = &bgr[(y * width + x) * 3..(y * width + x) * 3 + 3];
            // Channel index in BGR order at this CFA site.
            let c = match (y % 2, x % 2) {
                (0, 0) => 2, // R
                (1, 1) => 0, // B
                _ => 1,      // G
            };
            out[y * width + x] = px[c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::Vec3b;

    /// Four flat colour quadrants: bilinear demosaicing is exact away from the
    /// quadrant edges, so the interior pixels must come back as they went in.
    #[test]
    fn rggb_mosaic_of_known_colours_demosaics_back() {
        let (w, h) = (64usize, 48usize);
        let colours_bgr = [[0u8, 0, 200], [0, 180, 0], [160, 0, 0], [40, 90, 220]];
        let mut bgr = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let q = usize::from(y >= h / 2) * 2 + usize::from(x >= w / 2);
                bgr[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&colours_bgr[q]);
            }
        }
        let mosaic = mosaic_rggb_from_bgr(&bgr, w, h);
        let raw = Frame::new(7, w as u32, h as u32, PixelFormat::BayerRg8, mosaic, 99).unwrap();
        let out = to_bgr(&raw).unwrap();
        assert_eq!((out.seq, out.stamp_ns, out.format), (7, 99, PixelFormat::Bgr8));
        for (q, want) in colours_bgr.iter().enumerate() {
            // The centre of each quadrant, 8 px clear of every edge.
            let (cx, cy) = ((q % 2) * w / 2 + w / 4, (q / 2) * h / 2 + h / 4);
            for y in cy - 4..cy + 4 {
                for x in cx - 4..cx + 4 {
                    let got = &out.data[(y * w + x) * 3..(y * w + x) * 3 + 3];
                    assert_eq!(got, want, "quadrant {q} pixel ({x},{y})");
                }
            }
        }
    }

    /// Converting into the last frame's buffer gives the same pixels, and
    /// reuses the buffer once nothing else holds it.
    #[test]
    fn a_reused_buffer_gives_the_same_pixels() {
        let (w, h) = (64usize, 48usize);
        let bgr: Vec<u8> = (0..w * h * 3).map(|i| (i * 7 % 251) as u8).collect();
        let raw =
            Frame::new(3, w as u32, h as u32, PixelFormat::BayerRg8, mosaic_rggb_from_bgr(&bgr, w, h), 5)
                .unwrap();
        let want = to_bgr(&raw).unwrap();
        let mut reuse = None;
        let first = to_bgr_reusing(&raw, &raw.data, &mut reuse).unwrap();
        assert_eq!((&first.data[..], first.format, first.seq), (&want.data[..], PixelFormat::Bgr8, 3));
        let at = first.data.as_ptr();
        drop(first);
        let second = to_bgr_reusing(&raw, &raw.data, &mut reuse).unwrap();
        assert_eq!(&second.data[..], &want.data[..]);
        assert_eq!(second.data.as_ptr(), at, "the buffer was not reused");
        // Held elsewhere (a debug image, the live view), a new one is made.
        let third = to_bgr_reusing(&raw, &raw.data, &mut reuse).unwrap();
        assert_ne!(third.data.as_ptr(), second.data.as_ptr());
        assert_eq!(&third.data[..], &want.data[..]);
    }

    /// The trap the module doc warns about: the similarly named code swaps red and blue.
    #[test]
    fn the_other_opencv_code_would_swap_red_and_blue() {
        let (w, h) = (8usize, 8usize);
        let bgr: Vec<u8> = (0..w * h).flat_map(|_| [0u8, 0, 200]).collect();
        let mosaic = mosaic_rggb_from_bgr(&bgr, w, h);
        let src = Mat::new_rows_cols_with_data::<u8>(h as i32, w as i32, &mosaic).unwrap();
        let mut dst = Mat::default();
        imgproc::cvt_color_def(&src, &mut dst, imgproc::COLOR_BayerRG2BGR).unwrap();
        let p = dst.at_2d::<Vec3b>(4, 4).unwrap().0;
        assert_eq!(p, [200, 0, 0], "COLOR_BayerRG2BGR puts red into blue");
        let good = to_bgr(&Frame::new(0, 8, 8, PixelFormat::BayerRg8, mosaic, 0).unwrap()).unwrap();
        assert_eq!(&good.data[(4 * w + 4) * 3..(4 * w + 4) * 3 + 3], &[0, 0, 200]);
    }
}
