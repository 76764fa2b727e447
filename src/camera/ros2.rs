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
    ImageMsg {
        stamp_ns: frame.stamp_ns,
        frame_id: frame_id.to_string(),
        height: frame.height,
        width: frame.width,
        encoding: encoding_name(frame.format).to_string(),
        is_bigendian: false,
        step: frame.width * frame.format.bytes_per_pixel() as u32,
        data: &frame.data,
    }
    .encode()
}

/// A decoded image message, pixels still as the message has them.
#[derive(Debug)]
pub struct ImageMsg<'a> {
    pub stamp_ns: u64,
    pub frame_id: String,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    /// Byte order of 16-bit samples (`sensor_msgs/msg/Image`'s
    /// `is_bigendian`); nothing to 8-bit ones.
    pub is_bigendian: bool,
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
    let is_bigendian = r.u8("is_bigendian")? != 0;
    let step = r.u32("step")?;
    let data = r.bytes("data")?;
    Ok(ImageMsg { stamp_ns, frame_id, height, width, encoding, is_bigendian, step, data })
}

/// How an image message's samples become a frame's bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decoding {
    /// The frame's format.
    pub format: PixelFormat,
    /// Channels per pixel in the message (4 with alpha, 2 for YUV 4:2:2).
    pub channels: usize,
    /// Bytes per sample in the message: 1 or 2.
    pub sample_bytes: usize,
    /// RGB order in the message (BGR in the frame).
    pub rgb: bool,
    /// 4:2:2 luma-chroma pairs, in this order.
    pub yuv: Option<YuvOrder>,
}

/// The byte order of a packed 4:2:2 pair of pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YuvOrder {
    /// U Y₀ V Y₁: ROS's `yuv422` (also named `uyvy`).
    Uyvy,
    /// Y₀ U Y₁ V: ROS's `yuv422_yuy2` (also named `yuyv`).
    Yuyv,
}

/// A [`Decoding`] of `channels` samples of `sample_bytes` each.
const fn plain(format: PixelFormat, channels: usize, sample_bytes: usize, rgb: bool) -> Decoding {
    Decoding { format, channels, sample_bytes, rgb, yuv: None }
}

/// A [`Decoding`] of packed 4:2:2 pairs.
const fn yuv422(order: YuvOrder) -> Decoding {
    Decoding { format: PixelFormat::Bgr8, channels: 2, sample_bytes: 1, rgb: false, yuv: Some(order) }
}

/// The encodings read (the names of ROS's `sensor_msgs/image_encodings.hpp`)
/// and how.
const ENCODINGS: [(&str, Decoding); 22] = [
    ("mono8", plain(PixelFormat::Mono8, 1, 1, false)),
    ("mono16", plain(PixelFormat::Mono8, 1, 2, false)),
    ("bgr8", plain(PixelFormat::Bgr8, 3, 1, false)),
    ("rgb8", plain(PixelFormat::Bgr8, 3, 1, true)),
    ("bgra8", plain(PixelFormat::Bgr8, 4, 1, false)),
    ("rgba8", plain(PixelFormat::Bgr8, 4, 1, true)),
    ("bgr16", plain(PixelFormat::Bgr8, 3, 2, false)),
    ("rgb16", plain(PixelFormat::Bgr8, 3, 2, true)),
    ("bgra16", plain(PixelFormat::Bgr8, 4, 2, false)),
    ("rgba16", plain(PixelFormat::Bgr8, 4, 2, true)),
    ("bayer_rggb8", plain(PixelFormat::BayerRg8, 1, 1, false)),
    ("bayer_grbg8", plain(PixelFormat::BayerGr8, 1, 1, false)),
    ("bayer_gbrg8", plain(PixelFormat::BayerGb8, 1, 1, false)),
    ("bayer_bggr8", plain(PixelFormat::BayerBg8, 1, 1, false)),
    ("bayer_rggb16", plain(PixelFormat::BayerRg8, 1, 2, false)),
    ("bayer_grbg16", plain(PixelFormat::BayerGr8, 1, 2, false)),
    ("bayer_gbrg16", plain(PixelFormat::BayerGb8, 1, 2, false)),
    ("bayer_bggr16", plain(PixelFormat::BayerBg8, 1, 2, false)),
    ("yuv422", yuv422(YuvOrder::Uyvy)),
    ("uyvy", yuv422(YuvOrder::Uyvy)),
    ("yuv422_yuy2", yuv422(YuvOrder::Yuyv)),
    ("yuyv", yuv422(YuvOrder::Yuyv)),
];

/// The encodings [`ImageMsg::decoding`] reads, comma-separated, for error
/// messages.
#[must_use]
pub fn read_encodings() -> String {
    ENCODINGS.map(|(name, _)| name).join(", ")
}

impl ImageMsg<'_> {
    /// The message in CDR, whatever its encoding (for tests and tools that
    /// make recordings as other camera drivers do).
    #[must_use]
    pub fn encode(&self) -> Vec<u8> {
        let mut w =
            CdrWriter::with_capacity(self.data.len() + 64 + self.frame_id.len() + self.encoding.len());
        w.header(self.stamp_ns, &self.frame_id);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(u8::from(self.is_bigendian));
        w.u32(self.step);
        w.bytes(self.data);
        w.buf
    }

    /// How this program reads the message's encoding ([`ENCODINGS`]);
    /// `None` for one it does not read.
    #[must_use]
    pub fn decoding(&self) -> Option<Decoding> {
        ENCODINGS.iter().find(|(name, _)| *name == self.encoding).map(|&(_, d)| d)
    }

    /// A 16-bit sample in the message's byte order.
    fn sample16(&self, s: &[u8]) -> u16 {
        if self.is_bigendian { u16::from_be_bytes([s[0], s[1]]) } else { u16::from_le_bytes([s[0], s[1]]) }
    }

    /// The largest 16-bit sample of the image (its padding left out); 0 for
    /// 8-bit encodings.
    #[must_use]
    pub fn largest_sample(&self) -> u16 {
        let Some(d) = self.decoding().filter(|d| d.sample_bytes == 2) else { return 0 };
        let row = self.width as usize * d.channels * 2;
        let step = self.step as usize;
        (0..self.height as usize)
            .filter_map(|y| self.data.get(y * step..y * step + row))
            .flat_map(|r| r.chunks_exact(2))
            .map(|s| self.sample16(s))
            .max()
            .unwrap_or(0)
    }

    /// The frame: row padding (`step` beyond the row) dropped, RGB turned to
    /// BGR, alpha dropped, 4:2:2 converted to BGR (BT.601 studio range, as
    /// OpenCV's `COLOR_YUV2BGR_UYVY` and `_YUY2` convert it), and 16-bit
    /// samples of `sample_bits` significant bits (the low ones: a 12-bit
    /// camera's samples in 16-bit words, as GenICam's unpacked formats carry
    /// them) scaled to 8 bits, clipped at 255. Returns `Err` with a reason
    /// when the sizes do not add up.
    pub fn to_frame(&self, seq: u64, sample_bits: u8) -> Result<Frame, String> {
        let Some(d) = self.decoding() else {
            return Err(format!("unsupported encoding {:?}", self.encoding));
        };
        let row = self.width as usize * d.channels * d.sample_bytes;
        let step = self.step as usize;
        let rows = self.height as usize;
        if self.width == 0 || rows == 0 {
            return Err(format!("empty image {}x{}", self.width, self.height));
        }
        if d.yuv.is_some() && self.width % 2 == 1 {
            return Err(format!(
                "{} is 4:2:2 in pairs of pixels, but {} pixels wide",
                self.encoding, self.width
            ));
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
        let rows_of = || (0..rows).map(|y| &self.data[y * step..y * step + row]);
        let plain =
            d.channels == d.format.bytes_per_pixel() && d.sample_bytes == 1 && !d.rgb && d.yuv.is_none();
        // The common case (packed rows, no reordering) is one copy straight
        // into the frame's shared buffer.
        let pixels: std::sync::Arc<[u8]> = if plain && step == row {
            std::sync::Arc::from(&self.data[..row * rows])
        } else if plain {
            rows_of().flatten().copied().collect::<Vec<u8>>().into()
        } else if let Some(order) = d.yuv {
            yuv422_to_bgr(rows_of(), self.width, self.height, order)?.into()
        } else {
            let shift = u32::from(sample_bits.clamp(8, 16)) - 8;
            let sample = |s: &[u8]| -> u8 {
                if d.sample_bytes == 1 {
                    return s[0];
                }
                (self.sample16(s) >> shift).min(255) as u8
            };
            let out_channels = d.format.bytes_per_pixel();
            let mut v = Vec::with_capacity(self.width as usize * rows * out_channels);
            for r in rows_of() {
                for px in r.chunks_exact(d.channels * d.sample_bytes) {
                    let at = |c: usize| sample(&px[c * d.sample_bytes..]);
                    if out_channels == 1 {
                        v.push(at(0));
                    } else if d.rgb {
                        v.extend_from_slice(&[at(2), at(1), at(0)]);
                    } else {
                        v.extend_from_slice(&[at(0), at(1), at(2)]);
                    }
                }
            }
            v.into()
        };
        Frame::new(seq, self.width, self.height, d.format, pixels, self.stamp_ns).map_err(|e| e.to_string())
    }
}

/// Packed 4:2:2 rows to BGR, by OpenCV's conversion.
fn yuv422_to_bgr<'a>(
    rows: impl Iterator<Item = &'a [u8]>,
    width: u32,
    height: u32,
    order: YuvOrder,
) -> Result<Vec<u8>, String> {
    use opencv::core::{CV_8UC2, Mat};
    use opencv::prelude::*;
    let packed: Vec<u8> = rows.flatten().copied().collect();
    let cv = |e: opencv::Error| format!("4:2:2 conversion: {}", e.message);
    let h = i32::try_from(height).map_err(|_| "too many rows".to_string())?;
    let w = i32::try_from(width).map_err(|_| "too many columns".to_string())?;
    let src = Mat::new_rows_cols_with_data(h, w * 2, &packed).map_err(cv)?;
    let src = src.reshape(2, h).map_err(cv)?;
    debug_assert_eq!(src.typ(), CV_8UC2);
    let code = match order {
        YuvOrder::Uyvy => opencv::imgproc::COLOR_YUV2BGR_UYVY,
        YuvOrder::Yuyv => opencv::imgproc::COLOR_YUV2BGR_YUY2,
    };
    let mut bgr = Mat::default();
    opencv::imgproc::cvt_color_def(&src, &mut bgr, code).map_err(cv)?;
    Ok(bgr.data_bytes().map_err(cv)?.to_vec())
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
        let back = msg.to_frame(3, 16).unwrap();
        assert_eq!(
            (back.stamp_ns, &back.data[..], back.format),
            (frame.stamp_ns, &frame.data[..], frame.format)
        );
    }

    #[test]
    fn rgb8_with_row_padding_becomes_packed_bgr() {
        let f = msg("rgb8", 1, 2, 4, false, &[1, 2, 3, 99, 4, 5, 6, 99]).to_frame(0, 16).unwrap();
        assert_eq!(&f.data[..], &[3, 2, 1, 6, 5, 4]);
    }

    fn msg<'a>(
        encoding: &str,
        width: u32,
        height: u32,
        step: u32,
        is_bigendian: bool,
        data: &'a [u8],
    ) -> ImageMsg<'a> {
        let m = ImageMsg {
            stamp_ns: 9,
            frame_id: "c".into(),
            height,
            width,
            encoding: encoding.into(),
            is_bigendian,
            step,
            data,
        };
        let bytes = m.encode();
        let back = decode_image(&bytes).unwrap();
        assert_eq!((back.encoding.as_str(), back.is_bigendian, back.step), (encoding, is_bigendian, step));
        m
    }

    #[test]
    fn alpha_is_dropped_and_sixteen_bit_samples_keep_their_top_significant_bits() {
        // rgba8, two pixels and two bytes of padding.
        let f = msg("rgba8", 2, 1, 10, false, &[1, 2, 3, 255, 4, 5, 6, 255, 0, 0]).to_frame(0, 16).unwrap();
        assert_eq!((f.format, &f.data[..]), (PixelFormat::Bgr8, &[3u8, 2, 1, 6, 5, 4][..]));
        // bgra16, big-endian: the high byte of each sample.
        let f = msg("bgra16", 1, 1, 8, true, &[0x12, 0x34, 0x56, 0x78, 0x9a, 0xbc, 0xff, 0xff])
            .to_frame(0, 16)
            .unwrap();
        assert_eq!(&f.data[..], &[0x12, 0x56, 0x9a]);
        // mono16 of a 12-bit camera, little-endian: 4095 is white at 12 bits,
        // and almost black at 16.
        let samples: Vec<u8> = [4095u16, 2048, 16, 0].iter().flat_map(|v| v.to_le_bytes()).collect();
        let m = msg("mono16", 4, 1, 8, false, &samples);
        assert_eq!(m.largest_sample(), 4095);
        assert_eq!(&m.to_frame(0, 12).unwrap().data[..], &[255, 128, 1, 0]);
        assert_eq!(&m.to_frame(0, 16).unwrap().data[..], &[15, 8, 0, 0]);
        // A sample above the bits it was said to have clips at white.
        let over: Vec<u8> = 5000u16.to_le_bytes().to_vec();
        assert_eq!(&msg("mono16", 1, 1, 2, false, &over).to_frame(0, 12).unwrap().data[..], &[255]);
        // Each 16-bit Bayer order is its 8-bit order.
        for (enc, format) in [
            ("bayer_rggb16", PixelFormat::BayerRg8),
            ("bayer_grbg16", PixelFormat::BayerGr8),
            ("bayer_gbrg16", PixelFormat::BayerGb8),
            ("bayer_bggr16", PixelFormat::BayerBg8),
        ] {
            let data: Vec<u8> = [256u16, 512, 768, 1024].iter().flat_map(|v| v.to_le_bytes()).collect();
            let f = msg(enc, 2, 2, 4, false, &data).to_frame(0, 16).unwrap();
            assert_eq!((f.format, &f.data[..]), (format, &[1u8, 2, 3, 4][..]), "{enc}");
        }
    }

    #[test]
    fn four_two_two_pairs_become_bgr_in_either_order() {
        // BT.601 studio range: Y 16-235, Cb and Cr 16-240 about 128.
        // Grey (Y 126, no chroma) and a red (R 255 G 0 B 0: Y 81, Cb 90, Cr 240).
        let uyvy = [128u8, 126, 128, 126, 90, 81, 240, 81];
        let yuyv = [126u8, 128, 126, 128, 81, 90, 81, 240];
        for (enc, data) in [("yuv422", &uyvy), ("uyvy", &uyvy), ("yuv422_yuy2", &yuyv), ("yuyv", &yuyv)] {
            let f = msg(enc, 2, 2, 4, false, data).to_frame(0, 16).unwrap();
            assert_eq!(f.format, PixelFormat::Bgr8, "{enc}");
            let grey = (1.164f64 * (126.0 - 16.0)).round() as i32;
            for px in f.data[..6].chunks_exact(3) {
                assert!(px.iter().all(|&v| (i32::from(v) - grey).abs() <= 1), "{enc}: grey {px:?}");
            }
            for px in f.data[6..].chunks_exact(3) {
                assert!(px[2] >= 250 && px[1] <= 3 && px[0] <= 3, "{enc}: red {px:?}");
            }
        }
        let err = msg("yuv422", 3, 1, 6, false, &[0; 6]).to_frame(0, 16).unwrap_err();
        assert!(err.contains("pairs"), "{err}");
        assert!(msg("yuv422", 2, 2, 4, false, &[0; 6]).to_frame(0, 16).is_err());
    }

    #[test]
    fn short_and_odd_messages_are_errors() {
        let frame = Frame::new(0, 4, 4, PixelFormat::Mono8, vec![7u8; 16], 0).unwrap();
        let bytes = encode_image(&frame, "c");
        for n in 0..bytes.len() {
            assert!(decode_image(&bytes[..n]).is_err(), "truncated at {n}");
        }
        let err = msg("32FC1", 4, 4, 16, false, &[0; 64]).to_frame(0, 16).unwrap_err();
        assert!(err.contains("32FC1"), "{err}");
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
