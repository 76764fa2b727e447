//! A folder of PNG or JPEG images as a clip, taken in file-name order.
//!
//! Name order is byte order of the file names, so number the files with
//! leading zeros (`frame_000123.png`). Timestamps come from an optional
//! `timestamps.csv` beside the images (header `frame,stamp_ns`, one row per
//! image, `frame` the 0-based index in name order), else from a fixed frame
//! rate. Images are decoded one at a time as they are read, so a folder of any
//! length replays in constant memory. Each image's header is read before it
//! is decoded ([`super::image_header`]): a size other than the folder's, or
//! one too large to decode, is refused unread. Every image is one frame or
//! one error, in name order: an empty or broken file is reported and the
//! replay goes on with the next ([`Clip::errors_are_per_frame`]), so each
//! file gets its telemetry row. The folder's size is the first readable
//! header's, so a folder with none fails at open.

use std::path::{Path, PathBuf};

use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;

use super::Clip;
use super::image_header;
use crate::camera::{CameraError, Frame, FrameCoding, PixelFormat};

/// The side file with per-frame timestamps.
pub const TIMESTAMPS_FILE: &str = "timestamps.csv";

/// The images of one folder with their timestamps.
pub struct ImageFolder {
    dir: PathBuf,
    files: Vec<PathBuf>,
    stamps_ns: Vec<u64>,
    /// Width and height of the first image with a readable header; every
    /// other must match.
    size: (u32, u32),
    /// The first decoded image's format; every other must match.
    format: Option<PixelFormat>,
    next: usize,
}

impl ImageFolder {
    /// Lists the images, reads the timestamps and the folder's image size
    /// (the first readable header's). `frame_rate_hz` is used only when the
    /// folder has no `timestamps.csv`.
    pub fn open(dir: &Path, frame_rate_hz: f64) -> Result<Self, CameraError> {
        let io = |path: &Path| {
            let path = path.display().to_string();
            move |source| CameraError::Io { path, source }
        };
        let mut files = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(io(dir))? {
            let path = entry.map_err(io(dir))?.path();
            let is_image = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| ["png", "jpg", "jpeg"].iter().any(|x| e.eq_ignore_ascii_case(x)));
            if is_image && path.is_file() {
                files.push(path);
            }
        }
        if files.is_empty() {
            return Err(CameraError::EmptyFolder { path: dir.to_path_buf() });
        }
        files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));

        let csv = dir.join(TIMESTAMPS_FILE);
        let stamps_ns = if csv.exists() {
            let text = std::fs::read_to_string(&csv).map_err(io(&csv))?;
            parse_timestamps(&text, files.len(), &csv)?
        } else {
            if !(frame_rate_hz.is_finite() && frame_rate_hz > 0.0) {
                return Err(CameraError::BadSideFile {
                    path: csv,
                    line: 0,
                    reason: format!("missing, and the frame rate {frame_rate_hz} Hz is not > 0"),
                });
            }
            let period_ns = 1e9 / frame_rate_hz;
            (0..files.len()).map(|i| (i as f64 * period_ns).round() as u64).collect()
        };

        let mut size = Err(CameraError::EmptyFolder { path: dir.to_path_buf() });
        for (frame, path) in files.iter().enumerate() {
            size = read(path, frame as u64).and_then(|bytes| header(path, frame as u64, &bytes));
            if size.is_ok() {
                break;
            }
        }
        Ok(Self { dir: dir.to_path_buf(), files, stamps_ns, size: size?, format: None, next: 0 })
    }

    /// The number of images.
    #[must_use]
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether there are no images (never true: `open` refuses empty folders).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl Clip for ImageFolder {
    fn read(&mut self) -> Result<Option<Frame>, CameraError> {
        let Some(path) = self.files.get(self.next) else { return Ok(None) };
        let index = self.next as u64;
        self.next += 1;
        let bytes = read(path, index)?;
        let (width, height) = header(path, index, &bytes)?;
        if (width, height) != self.size {
            return Err(CameraError::SizeMismatch {
                path: path.clone(),
                frame: index,
                width,
                height,
                first_width: self.size.0,
                first_height: self.size.1,
            });
        }
        let img = decode_bytes(&bytes).map_err(|reason| CameraError::Decode {
            path: path.to_path_buf(),
            frame: index,
            reason,
        })?;
        let format = *self.format.get_or_insert(img.format);
        if img.format != format {
            return Err(CameraError::Decode {
                path: path.clone(),
                frame: index,
                reason: format!("{:?} image in a folder of {format:?} images", img.format),
            });
        }
        let stamp_ns = self.stamps_ns[self.next - 1];
        let coding = if image_header::is_jpeg(&bytes) { FrameCoding::Jpeg } else { FrameCoding::Uncoded };
        Frame::new(index, width, height, format, img.data, stamp_ns).map(|f| Some(f.coded(coding)))
    }

    fn rewind(&mut self) -> Result<(), CameraError> {
        self.next = 0;
        Ok(())
    }

    fn describe(&self) -> String {
        format!("image folder {} ({} images)", self.dir.display(), self.files.len())
    }

    /// One file's error is that file's: the next image is read as usual.
    fn errors_are_per_frame(&self) -> bool {
        true
    }
}

/// A decoded image: 8-bit grey or BGR, rows packed.
#[derive(Debug)]
pub struct Decoded {
    pub width: u32,
    pub height: u32,
    pub format: PixelFormat,
    pub data: Vec<u8>,
}

fn read(path: &Path, frame: u64) -> Result<Vec<u8>, CameraError> {
    std::fs::read(path)
        .map_err(|source| CameraError::Io { path: format!("{} (frame {frame})", path.display()), source })
}

/// The size the file's header declares (refused if too large to decode).
fn header(path: &Path, frame: u64, bytes: &[u8]) -> Result<(u32, u32), CameraError> {
    image_header::declared_size(bytes).map_err(|reason| CameraError::Decode {
        path: path.to_path_buf(),
        frame,
        reason,
    })
}

/// Decodes PNG or JPEG bytes; the error says why in words. The header's
/// size is checked first, so an image too large to decode is refused
/// before anything is allocated. Public for the fuzz target.
pub fn decode_bytes(bytes: &[u8]) -> Result<Decoded, String> {
    let declared = image_header::declared_size(bytes)?;
    let cv = |e: opencv::Error| format!("OpenCV: {e}");
    let buf = Vector::<u8>::from_slice(bytes);
    let mat = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_UNCHANGED).map_err(cv)?;
    if mat.empty() {
        return Err("not a decodable PNG or JPEG image".into());
    }
    if mat.depth() != opencv::core::CV_8U {
        return Err("only 8-bit images are supported (this one has deeper samples)".into());
    }
    let (mat, format) = match mat.channels() {
        1 => (mat, PixelFormat::Mono8),
        3 => (mat, PixelFormat::Bgr8),
        4 => {
            let mut bgr = Mat::default();
            imgproc::cvt_color_def(&mat, &mut bgr, imgproc::COLOR_BGRA2BGR).map_err(cv)?;
            (bgr, PixelFormat::Bgr8)
        }
        n => return Err(format!("{n}-channel images are not supported")),
    };
    let (width, height) = (mat.cols() as u32, mat.rows() as u32);
    if (width, height) != declared {
        return Err(format!(
            "decoded {width}x{height}, but the header declares {}x{}",
            declared.0, declared.1
        ));
    }
    let data = mat.data_bytes().map_err(cv)?.to_vec();
    Ok(Decoded { width, height, format, data })
}

/// Parses `timestamps.csv`: header `frame,stamp_ns`, then one row per frame
/// index `0..n`, in any order, with stamps that never decrease by index.
/// Public for the fuzz target.
pub fn parse_timestamps(text: &str, n: usize, path: &Path) -> Result<Vec<u64>, CameraError> {
    let bad =
        |line: usize, reason: String| CameraError::BadSideFile { path: path.to_path_buf(), line, reason };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    match lines.next() {
        Some((_, header)) if header.replace(' ', "") == "frame,stamp_ns" => {}
        Some((line, header)) => {
            return Err(bad(line, format!("header {header:?}, expected \"frame,stamp_ns\"")));
        }
        None => return Err(bad(1, "empty; expected the header \"frame,stamp_ns\"".into())),
    }
    let mut stamps: Vec<Option<(u64, usize)>> = vec![None; n];
    for (line, row) in lines {
        let mut cols = row.split(',').map(str::trim);
        let (Some(f), Some(s), None) = (cols.next(), cols.next(), cols.next()) else {
            return Err(bad(line, format!("{row:?}: expected two columns, frame,stamp_ns")));
        };
        let frame: usize = f.parse().map_err(|_| bad(line, format!("frame {f:?} is not an index")))?;
        let stamp: u64 = s.parse().map_err(|_| bad(line, format!("stamp_ns {s:?} is not a count of ns")))?;
        let slot = stamps.get_mut(frame).ok_or_else(|| {
            bad(
                line,
                format!(
                    "frame {frame} does not exist: the folder has {n} images (0..{})",
                    n.saturating_sub(1)
                ),
            )
        })?;
        if let Some((_, first)) = slot {
            return Err(bad(line, format!("frame {frame} already has a timestamp on line {first}")));
        }
        *slot = Some((stamp, line));
    }
    let mut out = Vec::with_capacity(n);
    for (frame, slot) in stamps.into_iter().enumerate() {
        let Some((stamp, line)) = slot else {
            return Err(bad(0, format!("no timestamp for frame {frame}")));
        };
        if out.last().is_some_and(|&prev| stamp < prev) {
            return Err(bad(
                line,
                format!("frame {frame}: stamp_ns {stamp} is earlier than frame {}'s", frame - 1),
            ));
        }
        out.push(stamp);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::FrameSource;
    use crate::camera::replay::{Pace, Paced, ReplayOptions};

    fn write_png(path: &Path, width: i32, height: i32, fill: [u8; 3]) {
        let mat = Mat::new_rows_cols_with_default(
            height,
            width,
            opencv::core::CV_8UC3,
            opencv::core::Scalar::new(f64::from(fill[0]), f64::from(fill[1]), f64::from(fill[2]), 0.0),
        )
        .unwrap();
        assert!(imgcodecs::imwrite_def(path.to_str().unwrap(), &mat).unwrap());
    }

    fn fast() -> ReplayOptions {
        ReplayOptions { pace: Pace::Fast, ..ReplayOptions::default() }
    }

    fn tempdir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("aar-hil-folder-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn images_come_in_name_order_with_csv_timestamps() {
        let dir = tempdir("order");
        for (name, v) in [("b_001.png", 20u8), ("a_000.png", 10), ("c_002.png", 30)] {
            write_png(&dir.join(name), 6, 4, [v, v + 1, v + 2]);
        }
        std::fs::write(dir.join("notes.txt"), "ignored").unwrap();
        std::fs::write(dir.join(TIMESTAMPS_FILE), "frame,stamp_ns\n2,3000\n0,1000\n1,2000\n").unwrap();
        let mut src = crate::camera::replay::open(&dir, &fast()).unwrap();
        let mut got = Vec::new();
        while let Some(f) = src.next_frame().unwrap() {
            assert_eq!((f.width, f.height, f.format), (6, 4, PixelFormat::Bgr8));
            got.push((f.seq, f.stamp_ns, f.data[0]));
        }
        assert_eq!(got, vec![(0, 1000, 10), (1, 2000, 20), (2, 3000, 30)]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn jpeg_files_give_frames_marked_as_jpeg_coded() {
        use crate::camera::FrameCoding;
        let dir = tempdir("coding");
        write_png(&dir.join("0.png"), 16, 8, [10, 20, 30]);
        write_png(&dir.join("1.jpg"), 16, 8, [10, 20, 30]);
        write_png(&dir.join("2.JPEG"), 16, 8, [10, 20, 30]);
        let mut src = crate::camera::replay::open(&dir, &fast()).unwrap();
        let mut got = Vec::new();
        while let Some(f) = src.next_frame().unwrap() {
            got.push(f.coding);
        }
        assert_eq!(got, vec![FrameCoding::Uncoded, FrameCoding::Jpeg, FrameCoding::Jpeg]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn frame_rate_gives_timestamps_and_looping_keeps_time_increasing() {
        let dir = tempdir("loop");
        for i in 0..3u8 {
            write_png(&dir.join(format!("{i:03}.png")), 4, 4, [i, i, i]);
        }
        let opts = ReplayOptions { looping: true, frame_rate_hz: 10.0, ..fast() };
        let mut src = crate::camera::replay::open(&dir, &opts).unwrap();
        let frames: Vec<(u64, u64)> =
            (0..7).map(|_| src.next_frame().unwrap().map(|f| (f.seq, f.stamp_ns)).unwrap()).collect();
        let ms = 1_000_000;
        assert_eq!(
            frames,
            vec![
                (0, 0),
                (1, 100 * ms),
                (2, 200 * ms),
                (3, 300 * ms),
                (4, 400 * ms),
                (5, 500 * ms),
                (6, 600 * ms)
            ]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn real_time_pacing_follows_the_timestamps() {
        let dir = tempdir("pace");
        for i in 0..4u8 {
            write_png(&dir.join(format!("{i:03}.png")), 4, 4, [i, i, i]);
        }
        let opts = ReplayOptions { frame_rate_hz: 20.0, ..ReplayOptions::default() };
        let mut src = crate::camera::replay::open(&dir, &opts).unwrap();
        let t0 = std::time::Instant::now();
        let mut n = 0;
        while src.next_frame().unwrap().is_some() {
            n += 1;
        }
        let took = t0.elapsed();
        assert_eq!(n, 4);
        // Three 50 ms intervals after the first frame.
        assert!(took >= std::time::Duration::from_millis(150), "{took:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn png_bytes() -> Vec<u8> {
        let mat = Mat::new_rows_cols_with_default(
            6,
            5,
            opencv::core::CV_8UC3,
            opencv::core::Scalar::new(9.0, 80.0, 200.0, 0.0),
        )
        .unwrap();
        let mut buf = Vector::<u8>::new();
        assert!(imgcodecs::imencode_def(".png", &mat, &mut buf).unwrap());
        buf.to_vec()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 128, ..Default::default() })]

        #[test]
        fn arbitrary_image_bytes_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..2048)) {
            let _ = decode_bytes(&bytes);
        }

        #[test]
        fn corrupted_pngs_never_panic(
            flips in proptest::collection::vec((proptest::prelude::any::<proptest::sample::Index>(), proptest::prelude::any::<u8>()), 1..6),
            cut in proptest::prelude::any::<proptest::sample::Index>(),
        ) {
            let mut bytes = png_bytes();
            for (at, v) in flips {
                let i = at.index(bytes.len());
                bytes[i] ^= v | 1;
            }
            bytes.truncate(cut.index(bytes.len() + 1));
            if let Ok(img) = decode_bytes(&bytes) {
                proptest::prop_assert_eq!(img.data.len(), (img.width * img.height) as usize * img.format.bytes_per_pixel());
            }
        }

        #[test]
        fn arbitrary_timestamp_files_never_panic(text in "(frame,stamp_ns\n)?([0-9a-z,-]{0,12}\n){0,6}", n in 1usize..5) {
            if let Ok(stamps) = parse_timestamps(&text, n, Path::new("timestamps.csv")) {
                proptest::prop_assert_eq!(stamps.len(), n);
            }
        }
    }

    /// A PNG whose header declares `width`x`height` (the rest is a small
    /// image's: decoding it would fail, reading the header does not).
    fn declaring(width: u32, height: u32) -> Vec<u8> {
        let mut png = png_bytes();
        png[16..20].copy_from_slice(&width.to_be_bytes());
        png[20..24].copy_from_slice(&height.to_be_bytes());
        png
    }

    #[test]
    fn every_file_is_a_frame_or_an_error_and_the_replay_goes_on() {
        let dir = tempdir("each");
        std::fs::write(dir.join("000.png"), b"").unwrap();
        write_png(&dir.join("001.png"), 5, 6, [1, 2, 3]);
        std::fs::write(dir.join("002.png"), b"").unwrap();
        write_png(&dir.join("003.png"), 5, 6, [4, 5, 6]);
        std::fs::write(dir.join("004.png"), declaring(20_000, 20_000)).unwrap();
        std::fs::write(dir.join("005.png"), declaring(6, 5)).unwrap();
        write_png(&dir.join("006.png"), 5, 6, [7, 8, 9]);
        // The folder's size is the first readable header's (001.png).
        let mut src = Paced::new(ImageFolder::open(&dir, 30.0).unwrap(), &fast());
        let mut got = Vec::new();
        while let Some(r) = src.next_frame().transpose() {
            got.push(r.map(|f| (f.seq, f.width, f.height, f.data[0])).map_err(|e| e.to_string()));
        }
        assert_eq!(got.len(), 7, "{got:#?}");
        let err = |i: usize, says: &str| {
            let e = got[i].clone().unwrap_err();
            assert!(e.contains(&format!("00{i}.png (frame {i})")) && e.contains(says), "{i}: {e}");
        };
        err(0, "empty file");
        assert_eq!(got[1], Ok((1, 5, 6, 1)));
        err(2, "empty file");
        assert_eq!(got[3], Ok((3, 5, 6, 4)));
        err(4, "20000x20000 pixels");
        err(4, "refused without decoding");
        err(5, "6x5 differs");
        assert_eq!(got[6], Ok((6, 5, 6, 7)));
        std::fs::remove_dir_all(&dir).unwrap();

        let dir = tempdir("none");
        std::fs::write(dir.join("000.png"), b"").unwrap();
        let err = ImageFolder::open(&dir, 30.0).err().unwrap().to_string();
        assert!(err.contains("000.png (frame 0)") && err.contains("empty file"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_header_that_lies_about_the_size_is_caught_after_decoding() {
        let e = decode_bytes(&declaring(5, 7)).unwrap_err();
        // The IHDR's checksum no longer matches, or the sizes differ: either
        // way it is not decoded as if it were 5x7.
        assert!(e.contains("not a decodable") || e.contains("declares 5x7"), "{e}");
        assert!(decode_bytes(&png_bytes()).is_ok());
    }

    #[test]
    fn bad_folders_name_the_file_and_frame() {
        let dir = tempdir("bad");
        let err = ImageFolder::open(&dir, 30.0).err().unwrap().to_string();
        assert!(err.contains("no PNG or JPEG images") && err.contains(dir.to_str().unwrap()), "{err}");

        write_png(&dir.join("000.png"), 8, 6, [1, 2, 3]);
        write_png(&dir.join("001.png"), 8, 6, [1, 2, 3]);
        write_png(&dir.join("002.png"), 9, 6, [1, 2, 3]);
        std::fs::write(dir.join("003.jpg"), b"\xff\xd8 definitely not a jpeg").unwrap();
        let mut src = Paced::new(ImageFolder::open(&dir, 30.0).unwrap(), &fast());
        assert!(src.next_frame().unwrap().is_some());
        assert!(src.next_frame().unwrap().is_some());
        let err = src.next_frame().unwrap_err().to_string();
        assert!(err.contains("002.png (frame 2)") && err.contains("9x6 differs"), "{err}");

        let mut clip = ImageFolder::open(&dir, 30.0).unwrap();
        clip.next = 3;
        let err = clip.read().unwrap_err().to_string();
        assert!(err.contains("003.jpg (frame 3)") && err.contains("JPEG ends"), "{err}");

        std::fs::write(dir.join(TIMESTAMPS_FILE), "frame,stamp_ns\n0,5\n1,4\n2,6\n3,7\n").unwrap();
        let err = ImageFolder::open(&dir, 30.0).err().unwrap().to_string();
        assert!(err.contains("timestamps.csv:3") && err.contains("earlier"), "{err}");
        std::fs::write(dir.join(TIMESTAMPS_FILE), "frame,stamp_ns\n0,5\n1,6\n").unwrap();
        let err = ImageFolder::open(&dir, 30.0).err().unwrap().to_string();
        assert!(err.contains("no timestamp for frame 2"), "{err}");
        std::fs::write(dir.join(TIMESTAMPS_FILE), "time,frame\n").unwrap();
        let err = ImageFolder::open(&dir, 30.0).err().unwrap().to_string();
        assert!(err.contains("timestamps.csv:1") && err.contains("header"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
