//! MCAP recordings as a clip: the `sensor_msgs/msg/Image` messages of one
//! topic, in file order, read with the `mcap` crate's streaming (sans-io)
//! reader so that a recording of any length replays in constant memory.
//!
//! The reader needs no summary section, so a recording cut off by SIGKILL
//! replays up to its last complete chunk; the truncation is then reported as
//! an error naming the file and the frame index where it ended.

use std::collections::{BTreeSet, HashMap};
use std::fs::File;
use std::io::{BufReader, Read};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::{Clip, folder, image_header};
use crate::camera::ros2;
use crate::camera::{CameraError, Frame, FrameCoding};

/// No record of ours is near this; a corrupt length field above it is an
/// error instead of an attempt to buffer gigabytes.
const RECORD_LENGTH_LIMIT: usize = 256 << 20;
/// Read size: big enough that a 1 MB chunk is a handful of reads.
const READ_SIZE: usize = 1 << 20;

/// The image messages of one topic in an MCAP file.
pub struct McapImages {
    file: BufReader<File>,
    reader: LinearReader,
    state: State,
}

/// What the reader has learnt from the records so far (apart from the reader,
/// so that a record borrowed from the reader can update it without a copy).
struct State {
    path: PathBuf,
    topic: String,
    /// Schema id → schema name, for channels that refer to it.
    schemas: HashMap<u16, String>,
    /// Channel ids of `topic`, with their kind of image (`None`: another schema).
    channels: HashMap<u16, Option<ImageSchema>>,
    /// Every image topic seen, for the error when `topic` has none.
    image_topics: BTreeSet<String>,
    /// Image messages handed out in this pass.
    frames: u64,
    /// The file's image headers carry no time (some drivers leave them
    /// empty): use the message log time instead.
    use_log_time: bool,
    /// Significant bits of 16-bit samples ([`ros2::ImageMsg::to_frame`]).
    sample_bits: u8,
    /// Whether the 16-bit frames were found darker than 16 bits (told once).
    told_sample_bits: bool,
}

impl McapImages {
    /// Opens the file and checks that it starts like an MCAP file.
    pub fn open(path: &Path, topic: &str) -> Result<Self, CameraError> {
        let state = State {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            image_topics: BTreeSet::new(),
            frames: 0,
            use_log_time: false,
            sample_bits: 16,
            told_sample_bits: false,
        };
        let mut clip = Self { file: Self::open_file(path)?, reader: new_reader(), state };
        let mut magic = [0u8; 8];
        let n = read_full(&mut clip.file, &mut magic).map_err(|e| clip.state.io(e))?;
        if n < 8 || magic != *mcap::MAGIC {
            return Err(clip
                .state
                .error(None, "not an MCAP file (it does not start with the MCAP magic bytes)".into()));
        }
        clip.rewind()?;
        // Two zero header stamps in a row: the headers are empty. (One zero
        // is a legitimate first stamp, e.g. an image folder recorded from t = 0.)
        // Errors are left for `read` to report at the frame they belong to.
        let first_two: Vec<u64> =
            (0..2).map_while(|_| clip.read().ok().flatten().map(|f| f.stamp_ns)).collect();
        clip.state.use_log_time = !first_two.is_empty() && first_two.iter().all(|&s| s == 0);
        clip.rewind()?;
        Ok(clip)
    }

    /// Reads 16-bit samples as having `bits` significant bits (the low
    /// ones; 16 unless told, as the ROS encodings declare them).
    #[must_use]
    pub fn with_sample_bits(mut self, bits: u8) -> Self {
        self.state.sample_bits = bits;
        self
    }

    fn open_file(path: &Path) -> Result<BufReader<File>, CameraError> {
        let file = File::open(path)
            .map_err(|source| CameraError::Io { path: path.display().to_string(), source })?;
        Ok(BufReader::with_capacity(READ_SIZE, file))
    }
}

impl State {
    fn io(&self, source: std::io::Error) -> CameraError {
        CameraError::Io { path: self.path.display().to_string(), source }
    }

    fn error(&self, frame: Option<u64>, reason: String) -> CameraError {
        CameraError::Mcap { path: self.path.clone(), frame, reason }
    }

    /// Handles one record; returns the frame if it was an image on our topic.
    fn on_record(&mut self, opcode: u8, data: &[u8]) -> Result<Option<Frame>, CameraError> {
        let record = mcap::parse_record(opcode, data).map_err(|e| {
            self.error(Some(self.frames), format!("corrupt record (opcode {opcode:#04x}): {e}"))
        })?;
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(ch) => {
                let kind = self.schemas.get(&ch.schema_id).and_then(|s| image_schema(s));
                let is_image = kind.is_some();
                if is_image {
                    self.image_topics.insert(ch.topic.clone());
                }
                if ch.topic == self.topic {
                    if is_image && ch.message_encoding != ros2::MESSAGE_ENCODING {
                        return Err(self.error(
                            None,
                            format!(
                                "topic {} has message encoding {:?}; only {:?} is read",
                                ch.topic,
                                ch.message_encoding,
                                ros2::MESSAGE_ENCODING
                            ),
                        ));
                    }
                    self.channels.insert(ch.id, kind);
                }
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(Some(ImageSchema::Compressed)) => {
                    let frame = self.frames;
                    let mut f = self.compressed_frame(&data, frame)?;
                    if self.use_log_time {
                        f.stamp_ns = header.log_time;
                    }
                    self.frames += 1;
                    return Ok(Some(f));
                }
                Some(Some(ImageSchema::Raw)) => {
                    let frame = self.frames;
                    let msg = ros2::decode_image(&data).map_err(|r| self.error(Some(frame), r))?;
                    let Some(decoding) = msg.decoding() else {
                        return Err(CameraError::UnsupportedEncoding {
                            path: self.path.clone(),
                            frame,
                            encoding: msg.encoding,
                        });
                    };
                    if decoding.sample_bytes == 2 && self.sample_bits == 16 && !self.told_sample_bits {
                        self.told_sample_bits = true;
                        let largest = msg.largest_sample();
                        if largest < 1 << 12 {
                            tracing::warn!(
                                encoding = msg.encoding,
                                largest,
                                "16-bit samples that all fit in 12 bits: read as 16-bit they are almost black; \
                                 a camera's 10- or 12-bit samples in 16-bit words (as AVT's VimbaX ROS 2 driver \
                                 publishes BayerRG12) need --sample-bits"
                            );
                        }
                    }
                    let mut f =
                        msg.to_frame(frame, self.sample_bits).map_err(|r| self.error(Some(frame), r))?;
                    if self.use_log_time {
                        f.stamp_ns = header.log_time;
                    }
                    self.frames += 1;
                    return Ok(Some(f));
                }
                Some(None) => {
                    return Err(self.error(
                        None,
                        format!(
                            "topic {} is not a {} or {} topic",
                            self.topic,
                            ros2::IMAGE_SCHEMA_NAME,
                            ros2::COMPRESSED_IMAGE_SCHEMA_NAME
                        ),
                    ));
                }
                None => {}
            },
            _ => {}
        }
        Ok(None)
    }

    /// The frame of a `CompressedImage` message: its JPEG or PNG bytes
    /// decoded as the image folder decodes a file (which checks the declared
    /// size first), marked JPEG when they are.
    fn compressed_frame(&self, data: &[u8], frame: u64) -> Result<Frame, CameraError> {
        let msg = ros2::decode_compressed_image(data).map_err(|r| self.error(Some(frame), r))?;
        let bad = |reason: String| {
            self.error(
                Some(frame),
                format!("{} ({:?}): {reason}", ros2::COMPRESSED_IMAGE_SCHEMA_NAME, msg.format),
            )
        };
        let img = folder::decode_bytes(msg.data).map_err(bad)?;
        let coding = if image_header::is_jpeg(msg.data) { FrameCoding::Jpeg } else { FrameCoding::Uncoded };
        Frame::new(frame, img.width, img.height, img.format, img.data, msg.stamp_ns)
            .map(|f| f.coded(coding))
            .map_err(|e| bad(e.to_string()))
    }
}

/// How many image messages of `topic` the file's summary section counts;
/// `None` when it has none (a recording cut off before its end) or cannot
/// be read: only the progress bar asks, and it then counts without a total.
pub fn image_count(path: &Path, topic: &str) -> Option<u64> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::Seek;
    let mut file = File::open(path).ok()?;
    let size = file.metadata().ok()?.len();
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default().with_file_size(size).with_record_length_limit(RECORD_LENGTH_LIMIT),
    );
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = read_full(&mut file, reader.insert(need)).ok()?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).ok()?;
                reader.notify_seeked(pos);
            }
        }
    }
    let summary = reader.finish()?;
    let counts = summary.stats?.channel_message_counts;
    let images = summary.channels.values().filter(|ch| {
        ch.topic == topic && ch.schema.as_ref().is_some_and(|s| image_schema(&s.name).is_some())
    });
    Some(images.map(|ch| counts.get(&ch.id).copied().unwrap_or(0)).sum())
}

/// Calls `f` with every message of `path` in file order, with its
/// channel's topic and schema name, until it says to stop: a pass over the
/// file for what a replay needs beside the frames (what the vision was
/// told of each, `crate::replay::recorded_occluders`; the camera's model,
/// `crate::replay::recorded_camera`). A file cut off ends the pass with
/// the error.
pub fn for_each_message(
    path: &Path,
    mut f: impl FnMut(&str, &str, &mcap::records::MessageHeader, &[u8]) -> Result<ControlFlow<()>, CameraError>,
) -> Result<(), CameraError> {
    let error = |reason: String| CameraError::Mcap { path: path.to_path_buf(), frame: None, reason };
    let file =
        File::open(path).map_err(|source| CameraError::Io { path: path.display().to_string(), source })?;
    let mut file = BufReader::with_capacity(READ_SIZE, file);
    let mut reader = new_reader();
    let mut schemas = HashMap::<u16, String>::new();
    // Channel id → topic and schema name.
    let mut channels = HashMap::<u16, (String, String)>::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| error(format!("corrupt or cut off: {e}")))? {
            LinearReadEvent::ReadRequest(need) => {
                let n = read_full(&mut file, reader.insert(need.clamp(1, READ_SIZE)))
                    .map_err(|source| CameraError::Io { path: path.display().to_string(), source })?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                match mcap::parse_record(opcode, data).map_err(|e| error(format!("corrupt record: {e}")))? {
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id, header.name);
                    }
                    Record::Channel(ch) => {
                        let schema = schemas.get(&ch.schema_id).cloned().unwrap_or_default();
                        channels.insert(ch.id, (ch.topic, schema));
                    }
                    Record::Message { header, data } => {
                        if let Some((topic, schema)) = channels.get(&header.channel_id)
                            && f(topic, schema, &header, &data)?.is_break()
                        {
                            return Ok(());
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

/// The two kinds of image message read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ImageSchema {
    /// `sensor_msgs/msg/Image`: pixels as the camera gave them.
    Raw,
    /// `sensor_msgs/msg/CompressedImage`: JPEG or PNG bytes.
    Compressed,
}

/// The kind of image a schema holds: ROS 2's names, or ROS 1's
/// `sensor_msgs/Image` and `sensor_msgs/CompressedImage`.
fn image_schema(name: &str) -> Option<ImageSchema> {
    match name {
        ros2::IMAGE_SCHEMA_NAME | "sensor_msgs/Image" => Some(ImageSchema::Raw),
        ros2::COMPRESSED_IMAGE_SCHEMA_NAME | "sensor_msgs/CompressedImage" => Some(ImageSchema::Compressed),
        _ => None,
    }
}

fn new_reader() -> LinearReader {
    LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(RECORD_LENGTH_LIMIT),
    )
}

/// Reads until `buf` is full or the end of the file (the MCAP readers here
/// feed the sans-io reader in chunks of the size it asks for).
pub(crate) fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl Clip for McapImages {
    fn read(&mut self) -> Result<Option<Frame>, CameraError> {
        loop {
            let event = match self.reader.next_event() {
                None => break,
                Some(Ok(e)) => e,
                Some(Err(e)) => {
                    let reason = match e {
                        mcap::McapError::UnexpectedEof => {
                            "truncated: the file ends inside a record (a recording that was cut off \
                             replays up to its last complete chunk)"
                                .to_string()
                        }
                        e => format!("corrupt: {e}"),
                    };
                    return Err(self.state.error(Some(self.state.frames), reason));
                }
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let buf = self.reader.insert(need.clamp(1, READ_SIZE));
                    let n = match read_full(&mut self.file, buf) {
                        Ok(n) => n,
                        Err(e) => return Err(self.state.io(e)),
                    };
                    self.reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if let Some(frame) = self.state.on_record(opcode, data)? {
                        return Ok(Some(frame));
                    }
                }
            }
        }
        let st = &self.state;
        if st.frames == 0 {
            let seen = if st.image_topics.is_empty() {
                "none".to_string()
            } else {
                st.image_topics.iter().cloned().collect::<Vec<_>>().join(", ")
            };
            let reason = format!(
                "no {} or {} messages on topic {}; image topics in the file: {seen}",
                ros2::IMAGE_SCHEMA_NAME,
                ros2::COMPRESSED_IMAGE_SCHEMA_NAME,
                st.topic
            );
            return Err(st.error(None, reason));
        }
        Ok(None)
    }

    fn rewind(&mut self) -> Result<(), CameraError> {
        self.file = Self::open_file(&self.state.path)?;
        self.reader = new_reader();
        let st = &mut self.state;
        st.schemas.clear();
        st.channels.clear();
        st.image_topics.clear();
        st.frames = 0;
        Ok(())
    }

    fn describe(&self) -> String {
        format!("mcap {} topic {}", self.state.path.display(), self.state.topic)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use proptest::prelude::*;

    use super::*;
    use crate::camera::recorder::McapRecorder;
    use crate::camera::replay::{Pace, Paced, ReplayOptions};
    use crate::camera::{FrameSource, PixelFormat};

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("aar-hil-mcap-{name}-{}.mcap", std::process::id()))
    }

    fn frames(n: u64, w: u32, h: u32, format: PixelFormat) -> Vec<Frame> {
        (0..n)
            .map(|i| {
                let len = (w * h) as usize * format.bytes_per_pixel();
                let data: Vec<u8> = (0..len).map(|k| (k as u64 * 31 + i * 7) as u8).collect();
                Frame::new(i, w, h, format, data, 1_000_000_000 + i * 33_333_333).unwrap()
            })
            .collect()
    }

    fn record(path: &Path, frames: &[Frame]) {
        let mut rec = McapRecorder::create(path, None).unwrap();
        for f in frames {
            rec.write(f).unwrap();
        }
        assert_eq!(rec.finish().unwrap(), frames.len() as u64);
    }

    fn read_all(path: &Path, topic: &str) -> (Vec<Frame>, Option<CameraError>) {
        let mut clip = McapImages::open(path, topic).unwrap();
        let mut out = Vec::new();
        loop {
            match clip.read() {
                Ok(Some(f)) => out.push(f),
                Ok(None) => return (out, None),
                Err(e) => return (out, Some(e)),
            }
        }
    }

    #[test]
    fn our_recording_replays_frame_for_frame() {
        let path = tmp("roundtrip");
        for format in PixelFormat::ALL {
            let want = frames(5, 64, 48, format);
            record(&path, &want);
            let (got, err) = read_all(&path, "/camera/image");
            assert!(err.is_none(), "{err:?}");
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(
                    (g.seq, g.stamp_ns, g.format, g.width, g.height),
                    (w.seq, w.stamp_ns, format, 64, 48)
                );
                assert_eq!(g.data, w.data);
            }
        }
        // Looping goes round again with time still increasing.
        let opts = ReplayOptions { pace: Pace::Fast, looping: true, ..ReplayOptions::default() };
        let mut src = Paced::new(McapImages::open(&path, "/camera/image").unwrap(), &opts);
        let stamps: Vec<u64> = (0..12).map(|_| src.next_frame().unwrap().unwrap().stamp_ns).collect();
        assert!(stamps.windows(2).all(|w| w[1] > w[0]), "{stamps:?}");
        std::fs::remove_file(&path).unwrap();
    }

    /// A file as another tool would write it: zstd, its own topic, rgb8, padded rows.
    #[test]
    fn a_foreign_recording_with_rgb8_on_another_topic_is_read() {
        let path = tmp("foreign");
        let file = std::io::BufWriter::new(File::create(&path).unwrap());
        let mut w =
            mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).create(file).unwrap();
        let schema =
            w.add_schema("sensor_msgs/msg/Image", "ros2msg", ros2::image_schema().as_bytes()).unwrap();
        let other = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data").unwrap();
        let ch = w.add_channel(schema, "/front/image_raw", "cdr", &BTreeMap::new()).unwrap();
        let ch2 = w.add_channel(other, "/chatter", "cdr", &BTreeMap::new()).unwrap();
        // 2x1 rgb8 with 2 bytes of row padding, written by hand in CDR.
        let mut msg = vec![0, 1, 0, 0];
        msg.extend_from_slice(&7i32.to_le_bytes());
        msg.extend_from_slice(&5u32.to_le_bytes());
        msg.extend_from_slice(&4u32.to_le_bytes());
        msg.extend_from_slice(b"cam\0");
        msg.extend_from_slice(&1u32.to_le_bytes()); // height
        msg.extend_from_slice(&2u32.to_le_bytes()); // width
        msg.extend_from_slice(&5u32.to_le_bytes());
        msg.extend_from_slice(b"rgb8\0");
        msg.extend_from_slice(&[0, 0, 0]); // is_bigendian + pad to 4
        msg.extend_from_slice(&8u32.to_le_bytes()); // step
        msg.extend_from_slice(&8u32.to_le_bytes());
        msg.extend_from_slice(&[10, 20, 30, 40, 50, 60, 0, 0]);
        for seq in 0..3 {
            let h =
                mcap::records::MessageHeader { channel_id: ch2, sequence: seq, log_time: 1, publish_time: 1 };
            w.write_to_known_channel(&h, b"\x00\x01\x00\x00\x02\x00\x00\x00x\x00").unwrap();
            let h =
                mcap::records::MessageHeader { channel_id: ch, sequence: seq, log_time: 9, publish_time: 9 };
            w.write_to_known_channel(&h, &msg).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let (got, err) = read_all(&path, "/front/image_raw");
        assert!(err.is_none(), "{err:?}");
        assert_eq!(got.len(), 3);
        assert_eq!((got[0].width, got[0].height, got[0].format), (2, 1, PixelFormat::Bgr8));
        assert_eq!(&got[0].data[..], &[30, 20, 10, 60, 50, 40]);
        assert_eq!(got[0].stamp_ns, 7_000_000_005);

        let (_, err) = read_all(&path, "/camera/image");
        let err = err.unwrap().to_string();
        assert!(
            err.contains(
                "no sensor_msgs/msg/Image or sensor_msgs/msg/CompressedImage messages on topic /camera/image"
            ),
            "{err}"
        );
        assert!(err.contains("/front/image_raw"), "{err}");
        let (_, err) = read_all(&path, "/chatter");
        assert!(
            err.unwrap()
                .to_string()
                .contains("not a sensor_msgs/msg/Image or sensor_msgs/msg/CompressedImage topic")
        );
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn compressed_images_are_decoded_and_a_jpeg_is_marked_so() {
        use opencv::core::{Mat, Vector};
        use opencv::prelude::*;
        let path = tmp("compressed");
        let encode = |ext: &str, seed: u8| {
            let px: Vec<u8> = (0..48 * 32 * 3).map(|i| (i as u8).wrapping_mul(seed)).collect();
            let m = Mat::new_rows_cols_with_data(32, 48 * 3, &px)
                .unwrap()
                .reshape(3, 32)
                .unwrap()
                .clone_pointee();
            let mut out = Vector::<u8>::new();
            assert!(opencv::imgcodecs::imencode(ext, &m, &mut out, &Vector::new()).unwrap());
            (px, out.to_vec())
        };
        let file = std::fs::File::create(&path).unwrap();
        let mut w = mcap::WriteOptions::new().create(std::io::BufWriter::new(file)).unwrap();
        let ch = crate::camera::recorder::add_compressed_image_channel(&mut w, "/cam/image_raw/compressed")
            .unwrap();
        let (png_px, png) = encode(".png", 3);
        let (_, jpg) = encode(".jpg", 5);
        for (seq, (format, bytes)) in
            [("png", &png), ("bgr8; jpeg compressed bgr8", &jpg)].into_iter().enumerate()
        {
            let msg = ros2::encode_compressed_image(1_000_000_000 + seq as u64, "cam", format, bytes);
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: seq as u32,
                log_time: 9,
                publish_time: 9,
            };
            w.write_to_known_channel(&h, &msg).unwrap();
        }
        // A message whose bytes are no image.
        let msg = ros2::encode_compressed_image(3, "cam", "jpeg", b"not an image");
        let h = mcap::records::MessageHeader { channel_id: ch, sequence: 2, log_time: 9, publish_time: 9 };
        w.write_to_known_channel(&h, &msg).unwrap();
        w.finish().unwrap();
        drop(w);
        let (got, err) = read_all(&path, "/cam/image_raw/compressed");
        assert_eq!(got.len(), 2);
        assert_eq!(
            (got[0].width, got[0].height, got[0].format, got[0].coding),
            (48, 32, PixelFormat::Bgr8, FrameCoding::Uncoded)
        );
        assert_eq!(&got[0].data[..], &png_px[..], "PNG is lossless");
        assert_eq!(got[0].stamp_ns, 1_000_000_000);
        assert_eq!((got[1].coding, got[1].stamp_ns), (FrameCoding::Jpeg, 1_000_000_001));
        let err = err.unwrap().to_string();
        assert!(err.contains("CompressedImage") && err.contains("frame 2"), "{err}");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn camera_info_goes_alongside_when_the_model_is_known() {
        let path = tmp("info");
        let k = [56.0, 0.0, 31.5, 0.0, 56.0, 23.5, 0.0, 0.0, 1.0];
        let info = crate::camera::ros2::CameraInfo { width: 64, height: 48, k, d: [0.0; 5] };
        let mut rec = McapRecorder::create(&path, Some(&info)).unwrap();
        for f in frames(4, 64, 48, PixelFormat::Bgr8) {
            rec.write(&f).unwrap();
        }
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let info = summary.channels.values().find(|c| c.topic == "/camera/camera_info").unwrap();
        assert_eq!(info.schema.as_ref().unwrap().name, "sensor_msgs/msg/CameraInfo");
        assert_eq!(info.message_encoding, "cdr");
        assert_eq!(summary.stats.unwrap().channel_message_counts[&info.id], 4);
        // The image topic still replays on its own.
        assert_eq!(read_all(&path, "/camera/image").0.len(), 4);
        // The summary counts the images of the topic asked for, not the camera_info beside them.
        assert_eq!(image_count(&path, "/camera/image"), Some(4));
        assert_eq!(image_count(&path, "/camera/camera_info"), Some(0));
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn empty_headers_fall_back_to_log_time_but_a_zero_first_stamp_does_not() {
        let path = tmp("logtime");
        let write = |stamps: &[u64]| {
            let file = std::io::BufWriter::new(File::create(&path).unwrap());
            let mut w = mcap::WriteOptions::new().create(file).unwrap();
            let schema = w.add_schema("sensor_msgs/msg/Image", "ros2msg", b"").unwrap();
            let ch = w.add_channel(schema, "/camera/image", "cdr", &BTreeMap::new()).unwrap();
            for (i, &stamp) in stamps.iter().enumerate() {
                let f = Frame::new(i as u64, 2, 2, PixelFormat::Mono8, vec![1u8; 4], stamp).unwrap();
                let log_time = 1000 * (i as u64 + 1);
                let h =
                    mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time, publish_time: 0 };
                w.write_to_known_channel(&h, &ros2::encode_image(&f, "")).unwrap();
            }
            w.finish().unwrap();
        };
        write(&[0, 0, 0]);
        let stamps: Vec<u64> = read_all(&path, "/camera/image").0.iter().map(|f| f.stamp_ns).collect();
        assert_eq!(stamps, vec![1000, 2000, 3000]);
        write(&[0, 50, 90]);
        let stamps: Vec<u64> = read_all(&path, "/camera/image").0.iter().map(|f| f.stamp_ns).collect();
        assert_eq!(stamps, vec![0, 50, 90]);
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn unsupported_encoding_names_the_file_and_frame() {
        let path = tmp("yuv");
        let file = std::io::BufWriter::new(File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new().create(file).unwrap();
        let schema = w.add_schema("sensor_msgs/msg/Image", "ros2msg", b"").unwrap();
        let ch = w.add_channel(schema, "/camera/image", "cdr", &BTreeMap::new()).unwrap();
        let good = ros2::encode_image(&frames(1, 2, 2, PixelFormat::Mono8)[0], "c");
        let mut bad = good.clone();
        // "mono8" → "yuyv8" keeps the layout.
        let at = bad.windows(5).position(|w| w == b"mono8").unwrap();
        bad[at..at + 5].copy_from_slice(b"yuyv8");
        for (i, m) in [&good, &good, &bad].iter().enumerate() {
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i as u32,
                log_time: 0,
                publish_time: 0,
            };
            w.write_to_known_channel(&h, m).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        let (got, err) = read_all(&path, "/camera/image");
        assert_eq!(got.len(), 2);
        let err = err.unwrap().to_string();
        assert!(
            err.contains(path.to_str().unwrap()) && err.contains("(frame 2)") && err.contains("yuyv8"),
            "{err}"
        );
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn truncated_and_foreign_files_are_errors() {
        let path = tmp("trunc");
        // ~230 kB of noise each (incompressible): several chunks, spread over the file.
        let mut state = 0x1234_5678_u32;
        let want: Vec<Frame> = (0..6)
            .map(|i| {
                let data: Vec<u8> = (0..320 * 240 * 3)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 17;
                        state ^= state << 5;
                        (state >> 24) as u8
                    })
                    .collect();
                Frame::new(i, 320, 240, PixelFormat::Bgr8, data, i).unwrap()
            })
            .collect();
        record(&path, &want);
        assert_eq!(image_count(&path, "/camera/image"), Some(6));
        let bytes = std::fs::read(&path).unwrap();
        // Cut in the middle: the frames before the cut come back, then the truncation.
        std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let (got, err) = read_all(&path, "/camera/image");
        assert!(!got.is_empty() && got.len() < want.len(), "{}", got.len());
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.data, w.data);
        }
        let err = err.unwrap().to_string();
        assert!(err.contains("truncated") && err.contains(&format!("(frame {})", got.len())), "{err}");
        // No summary section left: no count.
        assert_eq!(image_count(&path, "/camera/image"), None);

        std::fs::write(&path, b"PNG? no, just text").unwrap();
        let err = McapImages::open(&path, "/camera/image").err().unwrap().to_string();
        assert!(err.contains("not an MCAP file"), "{err}");
        std::fs::remove_file(&path).unwrap();
    }

    fn small_recording() -> Vec<u8> {
        let path = tmp(&format!("small-{:?}", std::thread::current().id()));
        record(&path, &frames(3, 16, 8, PixelFormat::Bgr8));
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        bytes
    }

    /// Reads a whole file the way replay does, bounded; never panics.
    fn read_bytes(bytes: &[u8], name: &str) -> usize {
        let path = tmp(name);
        std::fs::write(&path, bytes).unwrap();
        let mut n = 0;
        if let Ok(mut clip) = McapImages::open(&path, "/camera/image") {
            while let Ok(Some(_)) = clip.read() {
                n += 1;
                assert!(n < 1000);
            }
        }
        std::fs::remove_file(&path).unwrap();
        n
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn arbitrary_bytes_never_panic(mut bytes in proptest::collection::vec(any::<u8>(), 0..4096), magic: bool) {
            if magic {
                bytes.splice(0..0, mcap::MAGIC.iter().copied());
            }
            read_bytes(&bytes, "arb");
        }

        #[test]
        fn corrupted_recordings_never_panic(
            flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
            cut in any::<prop::sample::Index>(),
        ) {
            let mut bytes = small_recording();
            for (at, v) in flips {
                let i = at.index(bytes.len());
                bytes[i] ^= v | 1;
            }
            let keep = cut.index(bytes.len() + 1);
            bytes.truncate(keep.max(8));
            prop_assert!(read_bytes(&bytes, "flip") <= 3);
        }
    }
}
