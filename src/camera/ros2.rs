//! ROS 2 `sensor_msgs/msg/Image` and `sensor_msgs/msg/CameraInfo` in CDR, the
//! form recordings store them in so that Foxglove and the ROS 2 bag tools open
//! them without this program.
//!
//! CDR here is the plain little-endian encapsulation ROS 2 uses (OMG DDS-XTypes
//! §7.4.3, "XCDR1"): a 4-byte encapsulation header `00 01 00 00`, then the
//! fields in declaration order, each aligned to its own size (at most 8)
//! counted from the end of the encapsulation header; strings are a `u32`
//! length including the terminating NUL, then the bytes and the NUL;
//! sequences a `u32` count, then the elements.

use crate::camera::{Frame, PixelFormat};

/// The MCAP schema name and encoding of an image message.
pub const IMAGE_SCHEMA_NAME: &str = "sensor_msgs/msg/Image";
/// The MCAP schema name of a compressed image message (`image_transport`'s
/// `compressed`: JPEG or PNG bytes), as ROS 2 camera drivers record it.
pub const COMPRESSED_IMAGE_SCHEMA_NAME: &str = "sensor_msgs/msg/CompressedImage";
/// The MCAP schema name of a camera info message.
pub const CAMERA_INFO_SCHEMA_NAME: &str = "sensor_msgs/msg/CameraInfo";
/// MCAP's name for ROS 2 `.msg` schema text.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP's name for CDR message bytes.
pub const MESSAGE_ENCODING: &str = "cdr";

const SEPARATOR: &str = "================================================================================\n";

/// The `ros2msg` schema of `sensor_msgs/msg/Image`, with the definitions it
/// depends on appended in the MCAP registry's `MSG:` layout. Field lists as in
/// the ROS 2 `common_interfaces` and `rcl_interfaces` packages.
#[must_use]
pub fn image_schema() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n\
         {SEPARATOR}MSG: std_msgs/Header\n{HEADER_MSG}{SEPARATOR}MSG: builtin_interfaces/Time\n{TIME_MSG}"
    )
}

/// The `ros2msg` schema of `sensor_msgs/msg/CompressedImage` and its
/// dependencies, for recordings made as a camera driver makes them.
#[must_use]
pub fn compressed_image_schema() -> String {
    format!(
        "std_msgs/Header header\nstring format\nuint8[] data\n\
         {SEPARATOR}MSG: std_msgs/Header\n{HEADER_MSG}{SEPARATOR}MSG: builtin_interfaces/Time\n{TIME_MSG}"
    )
}

/// The `ros2msg` schema of `sensor_msgs/msg/CameraInfo` and its dependencies.
#[must_use]
pub fn camera_info_schema() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\n\
         float64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n\
         sensor_msgs/RegionOfInterest roi\n\
         {SEPARATOR}MSG: std_msgs/Header\n{HEADER_MSG}{SEPARATOR}MSG: builtin_interfaces/Time\n{TIME_MSG}\
         {SEPARATOR}MSG: sensor_msgs/RegionOfInterest\n\
         uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    )
}

const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";

/// The `encoding` string of `sensor_msgs/image_encodings.hpp` for a format.
#[must_use]
pub fn encoding_name(format: PixelFormat) -> &'static str {
    match format {
        PixelFormat::Mono8 => "mono8",
        PixelFormat::BayerRg8 => "bayer_rggb8",
        PixelFormat::BayerGr8 => "bayer_grbg8",
        PixelFormat::BayerGb8 => "bayer_gbrg8",
        PixelFormat::BayerBg8 => "bayer_bggr8",
        PixelFormat::Bgr8 => "bgr8",
    }
}

/// Little-endian CDR writer.
struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    fn with_capacity(n: usize) -> Self {
        let mut buf = Vec::with_capacity(n + 4);
        buf.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
        Self { buf }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    fn header(&mut self, stamp_ns: u64, frame_id: &str) {
        // builtin_interfaces/Time: seconds saturate at i32::MAX (the year 2038).
        let sec = i32::try_from(stamp_ns / 1_000_000_000).unwrap_or(i32::MAX);
        self.i32(sec);
        self.u32((stamp_ns % 1_000_000_000) as u32);
        self.string(frame_id);
    }
}

/// Little-endian CDR reader over untrusted bytes: every read is bounds-checked.
struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    fn new(bytes: &'a [u8]) -> Result<Self, String> {
        match bytes {
            [0x00, 0x01, _, _, body @ ..] => Ok(Self { body, pos: 0 }),
            [a, b, _, _, ..] => {
                Err(format!("encapsulation {a:02x} {b:02x}: only little-endian CDR (00 01) is read"))
            }
            _ => Err("shorter than the CDR encapsulation header".into()),
        }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.body.len());
        let end = end.ok_or_else(|| format!("message ends inside {what}"))?;
        let out = &self.body[self.pos..end];
        self.pos = end;
        Ok(out)
    }
    fn align(&mut self, n: usize) -> Result<(), String> {
        let pad = (n - self.pos % n) % n;
        self.take(pad, "padding").map(|_| ())
    }
    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        self.align(4)?;
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn f64(&mut self, what: &str) -> Result<f64, String> {
        self.align(8)?;
        let b = self.take(8, what)?;
        Ok(f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }
    fn string(&mut self, what: &str) -> Result<String, String> {
        let len = self.u32(what)? as usize;
        let raw = self.take(len, what)?;
        let raw = raw.strip_suffix(&[0]).unwrap_or(raw);
        String::from_utf8(raw.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }
    fn bytes(&mut self, what: &str) -> Result<&'a [u8], String> {
        let len = self.u32(what)? as usize;
        self.take(len, what)
    }
    /// A `std_msgs/Header`: its stamp (ns since 1970) and frame id.
    fn header(&mut self) -> Result<(u64, String), String> {
        let sec = self.u32("header.stamp.sec")? as i32;
        let nanosec = self.u32("header.stamp.nanosec")?;
        if sec < 0 || nanosec >= 1_000_000_000 {
            return Err(format!("header.stamp {sec} s {nanosec} ns is not a time after 1970"));
        }
        let stamp_ns = sec as u64 * 1_000_000_000 + u64::from(nanosec);
        Ok((stamp_ns, self.string("header.frame_id")?))
    }
}

/// Encodes a frame as a CDR `sensor_msgs/msg/Image`.
#[must_use]
pub fn encode_image(frame: &Frame, frame_id: &str) -> Vec<u8> {
    let mut w = CdrWriter::with_capacity(frame.data.len() + 64 + frame_id.len());
    w.header(frame.stamp_ns, frame_id);
    w.u32(frame.height);
    w.u32(frame.width);
    w.string(encoding_name(frame.format));
    w.u8(0);
    w.u32(frame.width * frame.format.bytes_per_pixel() as u32);
    w.bytes(&frame.data);
    w.buf
}

/// A decoded image message, pixels still as the message has them.
#[derive(Debug)]
pub struct ImageMsg<'a> {
    pub stamp_ns: u64,
    pub frame_id: String,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub step: u32,
    pub data: &'a [u8],
}

/// A decoded compressed image message: its bytes still compressed.
#[derive(Debug)]
pub struct CompressedImageMsg<'a> {
    pub stamp_ns: u64,
    pub frame_id: String,
    /// `jpeg`, `png`, or `image_transport`'s longer form (`bgr8; jpeg
    /// compressed bgr8`); the bytes themselves say what they are.
    pub format: String,
    pub data: &'a [u8],
}

/// Decodes a CDR `sensor_msgs/msg/CompressedImage`; the error says which
/// field is bad.
pub fn decode_compressed_image(bytes: &[u8]) -> Result<CompressedImageMsg<'_>, String> {
    let mut r = CdrReader::new(bytes)?;
    let (stamp_ns, frame_id) = r.header()?;
    let format = r.string("format")?;
    let data = r.bytes("data")?;
    Ok(CompressedImageMsg { stamp_ns, frame_id, format, data })
}

/// Encodes JPEG or PNG bytes as a CDR `sensor_msgs/msg/CompressedImage`
/// (for tests and tools that make recordings as camera drivers do).
#[must_use]
pub fn encode_compressed_image(stamp_ns: u64, frame_id: &str, format: &str, data: &[u8]) -> Vec<u8> {
    let mut w = CdrWriter::with_capacity(data.len() + 64 + frame_id.len() + format.len());
    w.header(stamp_ns, frame_id);
    w.string(format);
    w.bytes(data);
    w.buf
}

/// Decodes a CDR `sensor_msgs/msg/Image`; the error says which field is bad.
pub fn decode_image(bytes: &[u8]) -> Result<ImageMsg<'_>, String> {
    let mut r = CdrReader::new(bytes)?;
    let (stamp_ns, frame_id) = r.header()?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let encoding = r.string("encoding")?;
    let _is_bigendian = r.u8("is_bigendian")?;
    let step = r.u32("step")?;
    let data = r.bytes("data")?;
    Ok(ImageMsg { stamp_ns, frame_id, height, width, encoding, step, data })
}

impl ImageMsg<'_> {
    /// The pixel format and bytes per pixel this program reads the encoding as.
    /// `rgb8` is accepted and turned into BGR by [`Self::into_frame`].
    #[must_use]
    pub fn format(&self) -> Option<(PixelFormat, bool)> {
        match self.encoding.as_str() {
            "mono8" => Some((PixelFormat::Mono8, false)),
            "bgr8" => Some((PixelFormat::Bgr8, false)),
            "rgb8" => Some((PixelFormat::Bgr8, true)),
            "bayer_rggb8" => Some((PixelFormat::BayerRg8, false)),
            "bayer_grbg8" => Some((PixelFormat::BayerGr8, false)),
            "bayer_gbrg8" => Some((PixelFormat::BayerGb8, false)),
            "bayer_bggr8" => Some((PixelFormat::BayerBg8, false)),
            _ => None,
        }
    }

    /// The frame: row padding (`step` beyond the row) dropped, RGB swapped to BGR.
    /// Returns `Err` with a reason when the sizes do not add up.
    pub fn to_frame(&self, seq: u64) -> Result<Frame, String> {
        let Some((format, swap_rb)) = self.format() else {
            return Err(format!("unsupported encoding {:?}", self.encoding));
        };
        let row = self.width as usize * format.bytes_per_pixel();
        let step = self.step as usize;
        let rows = self.height as usize;
        if self.width == 0 || rows == 0 {
            return Err(format!("empty image {}x{}", self.width, self.height));
        }
        if step < row {
            return Err(format!(
                "step {step} is shorter than a row of {} {} pixels",
                self.width, self.encoding
            ));
        }
        let needed = step.checked_mul(rows - 1).and_then(|n| n.checked_add(row));
        if needed.is_none_or(|n| n > self.data.len()) {
            return Err(format!(
                "{} data bytes do not hold {}x{} {} with step {step}",
                self.data.len(),
                self.width,
                self.height,
                self.encoding
            ));
        }
        // The common case (packed rows, no reordering) is one copy straight
        // into the frame's shared buffer.
        let pixels: std::sync::Arc<[u8]> = if step == row && !swap_rb {
            std::sync::Arc::from(&self.data[..row * rows])
        } else {
            let mut v = Vec::with_capacity(row * rows);
            for y in 0..rows {
                v.extend_from_slice(&self.data[y * step..y * step + row]);
            }
            if swap_rb {
                for px in v.chunks_exact_mut(3) {
                    px.swap(0, 2);
                }
            }
            v.into()
        };
        Frame::new(seq, self.width, self.height, format, pixels, self.stamp_ns).map_err(|e| e.to_string())
    }
}

/// What a `sensor_msgs/msg/CameraInfo` says of a monocular camera: the
/// image size, the intrinsic matrix K (row-major, pixels) and the
/// `plumb_bob` distortion k1, k2, p1, p2, k3 (OpenCV's order too). The
/// calibration module makes one from its camera model; the recorder only
/// carries it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    pub width: u32,
    pub height: u32,
    pub k: [f64; 9],
    pub d: [f64; 5],
}

/// Decodes a CDR `sensor_msgs/msg/CameraInfo` of a camera this program can
/// model: `plumb_bob` (or `rational_polynomial` whose k4-k6 are zero, or no
/// distortion); the error says what does not fit.
pub fn decode_camera_info(bytes: &[u8]) -> Result<CameraInfo, String> {
    let mut r = CdrReader::new(bytes)?;
    r.header()?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let model = r.string("distortion_model")?;
    let n = r.u32("d")? as usize;
    if n > 16 {
        return Err(format!("d has {n} coefficients"));
    }
    let d: Vec<f64> = (0..n).map(|i| r.f64(&format!("d[{i}]"))).collect::<Result<_, _>>()?;
    let mut k = [0.0; 9];
    for (i, v) in k.iter_mut().enumerate() {
        *v = r.f64(&format!("k[{i}]"))?;
    }
    let fits = match model.as_str() {
        "plumb_bob" => d.len() <= 5,
        "rational_polynomial" => d.iter().skip(5).all(|&v| v == 0.0),
        "" | "none" => d.iter().all(|&v| v == 0.0),
        _ => false,
    };
    if !fits {
        return Err(format!(
            "distortion model {model:?} with {} coefficients: only plumb_bob (k1 k2 p1 p2 k3) is modelled",
            d.len()
        ));
    }
    let mut dist = [0.0; 5];
    for (o, v) in dist.iter_mut().zip(&d) {
        *o = *v;
    }
    Ok(CameraInfo { width, height, k, d: dist })
}

/// Encodes a camera's info as a CDR `sensor_msgs/msg/CameraInfo`.
#[must_use]
pub fn encode_camera_info(info: &CameraInfo, stamp_ns: u64, frame_id: &str) -> Vec<u8> {
    let mut w = CdrWriter::with_capacity(512);
    w.header(stamp_ns, frame_id);
    w.u32(info.height);
    w.u32(info.width);
    w.string("plumb_bob");
    w.u32(info.d.len() as u32);
    info.d.iter().for_each(|&d| w.f64(d));
    info.k.iter().for_each(|&v| w.f64(v));
    [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0].iter().for_each(|&v| w.f64(v));
    // Monocular: P is K with a zero fourth column.
    let k = &info.k;
    let p = [k[0], k[1], k[2], 0.0, k[3], k[4], k[5], 0.0, k[6], k[7], k[8], 0.0];
    p.iter().for_each(|&v| w.f64(v));
    w.u32(0); // binning_x: 0 = none
    w.u32(0);
    for v in [0u32, 0, 0, 0] {
        w.u32(v); // roi: the full image
    }
    w.u8(0); // do_rectify
    w.buf
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_info_round_trips_and_other_lens_models_are_refused() {
        let info = CameraInfo {
            width: 1292,
            height: 964,
            k: [2133.3, 0.0, 645.5, 0.0, 2133.3, 481.5, 0.0, 0.0, 1.0],
            d: [-0.21, 0.11, 0.0004, -0.0003, 0.02],
        };
        assert_eq!(decode_camera_info(&encode_camera_info(&info, 7, "camera")).unwrap(), info);
        // The same, named another distortion model: fisheye is not modelled.
        let mut w = CdrWriter::with_capacity(512);
        w.header(7, "camera");
        w.u32(964);
        w.u32(1292);
        w.string("equidistant");
        w.u32(4);
        [0.1, 0.01, 0.0, 0.0].iter().for_each(|&d| w.f64(d));
        info.k.iter().for_each(|&v| w.f64(v));
        let err = decode_camera_info(&w.buf).unwrap_err();
        assert!(err.contains("equidistant"), "{err}");
        assert!(decode_camera_info(&w.buf[..40]).is_err());
    }

    #[test]
    fn image_round_trips_and_matches_the_cdr_layout() {
        let frame =
            Frame::new(3, 3, 2, PixelFormat::Bgr8, (0u8..18).collect::<Vec<_>>(), 1_500_000_007).unwrap();
        let bytes = encode_image(&frame, "camera");
        // Encapsulation, sec=1, nanosec=500000007, frame_id len 7 "camera\0", pad 1, height 2.
        assert_eq!(&bytes[..8], &[0, 1, 0, 0, 1, 0, 0, 0]);
        assert_eq!(&bytes[8..12], &500_000_007u32.to_le_bytes());
        assert_eq!(&bytes[12..16], &7u32.to_le_bytes());
        assert_eq!(&bytes[16..23], b"camera\0");
        assert_eq!(&bytes[24..28], &2u32.to_le_bytes());
        let msg = decode_image(&bytes).unwrap();
        assert_eq!((msg.width, msg.height, msg.step, msg.encoding.as_str()), (3, 2, 9, "bgr8"));
        let back = msg.to_frame(3).unwrap();
        assert_eq!(
            (back.stamp_ns, &back.data[..], back.format),
            (frame.stamp_ns, &frame.data[..], frame.format)
        );
    }

    #[test]
    fn rgb8_with_row_padding_becomes_packed_bgr() {
        let mut w = CdrWriter::with_capacity(64);
        w.header(5, "");
        w.u32(2);
        w.u32(1);
        w.string("rgb8");
        w.u8(0);
        w.u32(4);
        w.bytes(&[1, 2, 3, 99, 4, 5, 6, 99]);
        let f = decode_image(&w.buf).unwrap().to_frame(0).unwrap();
        assert_eq!(&f.data[..], &[3, 2, 1, 6, 5, 4]);
    }

    #[test]
    fn short_and_odd_messages_are_errors() {
        let frame = Frame::new(0, 4, 4, PixelFormat::Mono8, vec![7u8; 16], 0).unwrap();
        let bytes = encode_image(&frame, "c");
        for n in 0..bytes.len() {
            assert!(decode_image(&bytes[..n]).is_err(), "truncated at {n}");
        }
        let mut w = CdrWriter::with_capacity(64);
        w.header(0, "");
        w.u32(4);
        w.u32(4);
        w.string("yuv422");
        w.u8(0);
        w.u32(8);
        w.bytes(&[0; 32]);
        let err = decode_image(&w.buf).unwrap().to_frame(0).unwrap_err();
        assert!(err.contains("yuv422"), "{err}");
    }

    #[test]
    fn camera_info_has_k_at_the_aligned_offset() {
        let fx = 961.7;
        let k = [fx, 0.0, 349.5, 0.0, fx, 269.5, 0.0, 0.0, 1.0];
        let b = encode_camera_info(&CameraInfo { width: 700, height: 540, k, d: [0.0; 5] }, 0, "camera");
        // header 4+4+4+7 → 19, pad to 20: height, width; "plumb_bob\0" len at 28.
        assert_eq!(&b[4 + 28..4 + 32], &10u32.to_le_bytes());
        // d count at 42 → pad to 44, 5 doubles at 48 (8-aligned), k at 88.
        assert_eq!(&b[4 + 44..4 + 48], &5u32.to_le_bytes());
        assert_eq!(&b[4 + 88..4 + 96], &fx.to_le_bytes());
        assert!(camera_info_schema().contains("MSG: sensor_msgs/RegionOfInterest"));
    }
}
