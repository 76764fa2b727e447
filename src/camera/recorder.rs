//! Recordings in MCAP: frames as ROS 2 `sensor_msgs/msg/Image` (CDR,
//! `ros2msg` schema) on `/camera/image`, and the camera model, when known, as
//! `sensor_msgs/msg/CameraInfo` on `/camera/camera_info`, so Foxglove and the
//! ROS 2 bag tools open a recording as it is.
//!
//! # Why MCAP
//! The original design stored frames with bincode. bincode is unmaintained:
//! its final release is a deliberate compile error, so it cannot be a file
//! format the rig depends on. MCAP is an open, documented container with a
//! maintained Rust crate, it is chunked and compressed, it carries the message
//! schemas inside the file, and its chunks are self-delimiting, so a recording
//! cut off by a crash or SIGKILL is readable up to its last complete chunk.
//!
//! Chunks are written whole (the writer buffers each chunk and does not seek
//! back to patch it), so the bytes on disk are always a valid prefix: a
//! killed recorder loses at most the chunk it was filling (about 1 MiB, one
//! full-size frame).
//!
//! Compression is Zstandard at level 1 on the writer thread alone (no zstd
//! worker threads: the 2-core rig also runs the vision pipeline). Measured
//! with `benches/replay.rs` on the shared 2-core machine (load 5-7), replaying
//! a clean rendered 700x540 BGR8 recording ran at ~2900 frames/s with zstd
//! against ~1150 with LZ4, whose frame checksum (the `mcap` crate always
//! writes it) took 30% of the time; at load ~4 zstd reached ~5500 frames/s.
//! On footage whose every pixel carries 3 bits of noise both codecs manage
//! only ~250-440 frames/s (entropy decoding, or LZ4's checksum), still far
//! above a camera's 30 fps.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tracing::{info, warn};

use super::{CameraError, Frame, FrameSource, ros2};

/// The image topic of our recordings (and the replay default).
pub const IMAGE_TOPIC: &str = "/camera/image";
/// The camera info topic of our recordings.
pub const CAMERA_INFO_TOPIC: &str = "/camera/camera_info";
/// `header.frame_id` of recorded messages: the camera's optical frame.
pub const FRAME_ID: &str = "camera";

/// What can go wrong while recording; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} (frame {frame}): cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        frame: u64,
        #[source]
        source: mcap::McapError,
    },
    #[error("{}: cannot finish the file: {source}", path.display())]
    Finish {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("{}: the source failed: {source}", path.display())]
    Source {
        path: PathBuf,
        #[source]
        source: CameraError,
    },
}

/// The rig's MCAP writer options, for recordings and telemetry alike:
/// Zstandard level 1 on the writer's own thread (see the module doc), chunks
/// written whole (no seeking back), the ROS 2 profile.
#[must_use]
pub fn write_options() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(1)
        // zstd's NbWorkers = 0: compress on the calling (writer) thread.
        .compression_threads(0)
        .profile("ros2")
        .library(concat!("aar-hil ", env!("CARGO_PKG_VERSION")))
        .disable_seeking(true)
}

/// The camera's channels in an MCAP file: the image, and the camera info
/// when the model is known. Shared by the recorder and the telemetry log so
/// both files replay alike.
#[derive(Debug, Clone)]
pub struct CameraChannels {
    image: u16,
    info: Option<(u16, ros2::CameraInfo)>,
}

/// Adds a `sensor_msgs/msg/CompressedImage` channel on `topic`, as a ROS 2
/// camera driver's `image_transport` records one (tests and tools that make
/// such recordings; this program records raw frames).
pub fn add_compressed_image_channel<W: std::io::Write + std::io::Seek>(
    writer: &mut mcap::Writer<W>,
    topic: &str,
) -> Result<u16, mcap::McapError> {
    let schema = writer.add_schema(
        ros2::COMPRESSED_IMAGE_SCHEMA_NAME,
        ros2::SCHEMA_ENCODING,
        ros2::compressed_image_schema().as_bytes(),
    )?;
    writer.add_channel(schema, topic, ros2::MESSAGE_ENCODING, &BTreeMap::new())
}

/// Adds a `sensor_msgs/msg/Image` channel on `topic` (tests and tools that
/// make recordings in other drivers' encodings, [`ros2::ImageMsg::encode`]).
pub fn add_image_channel<W: std::io::Write + std::io::Seek>(
    writer: &mut mcap::Writer<W>,
    topic: &str,
) -> Result<u16, mcap::McapError> {
    let schema =
        writer.add_schema(ros2::IMAGE_SCHEMA_NAME, ros2::SCHEMA_ENCODING, ros2::image_schema().as_bytes())?;
    writer.add_channel(schema, topic, ros2::MESSAGE_ENCODING, &BTreeMap::new())
}

impl CameraChannels {
    /// Adds the schemas and channels to `writer`.
    pub fn add<W: std::io::Write + std::io::Seek>(
        writer: &mut mcap::Writer<W>,
        info: Option<&ros2::CameraInfo>,
    ) -> Result<Self, mcap::McapError> {
        let no_metadata = BTreeMap::new();
        let image = add_image_channel(writer, IMAGE_TOPIC)?;
        let info = match info {
            Some(m) => {
                let schema = writer.add_schema(
                    ros2::CAMERA_INFO_SCHEMA_NAME,
                    ros2::SCHEMA_ENCODING,
                    ros2::camera_info_schema().as_bytes(),
                )?;
                let ch =
                    writer.add_channel(schema, CAMERA_INFO_TOPIC, ros2::MESSAGE_ENCODING, &no_metadata)?;
                Some((ch, m.clone()))
            }
            None => None,
        };
        Ok(Self { image, info })
    }

    /// Appends one frame (and its camera info). Log time is the host's wall
    /// clock at reception; the message header carries the camera timestamp
    /// and the camera's frame id (low 32 bits) as the sequence, for
    /// cross-checking with camera logs.
    pub fn write<W: std::io::Write + std::io::Seek>(
        &self,
        writer: &mut mcap::Writer<W>,
        frame: &Frame,
    ) -> Result<(), mcap::McapError> {
        let log_time = wall_clock_ns_at(frame.received_at);
        let header = mcap::records::MessageHeader {
            channel_id: self.image,
            sequence: frame.seq as u32,
            log_time,
            publish_time: log_time,
        };
        writer.write_to_known_channel(&header, &ros2::encode_image(frame, FRAME_ID))?;
        if let Some((ch, camera_info)) = &self.info {
            let info = ros2::encode_camera_info(camera_info, frame.stamp_ns, FRAME_ID);
            writer
                .write_to_known_channel(&mcap::records::MessageHeader { channel_id: *ch, ..header }, &info)?;
        }
        Ok(())
    }
}

/// Writes frames into one MCAP file.
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: CameraChannels,
    frames: u64,
}

impl McapRecorder {
    /// Creates (or truncates) `path`. `info` adds the camera info channel.
    pub fn create(path: &Path, info: Option<&ros2::CameraInfo>) -> Result<Self, RecordError> {
        let create = |source| RecordError::Create { path: path.to_path_buf(), source };
        let mcap_err = |e: mcap::McapError| create(std::io::Error::other(e.to_string()));
        let file = File::create(path).map_err(create)?;
        let mut writer = write_options().create(BufWriter::with_capacity(1 << 20, file)).map_err(mcap_err)?;
        let channels = CameraChannels::add(&mut writer, info).map_err(mcap_err)?;
        Ok(Self { path: path.to_path_buf(), writer, channels, frames: 0 })
    }

    /// Appends one frame (and its camera info); see [`CameraChannels::write`].
    pub fn write(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.channels.write(&mut self.writer, frame).map_err(|source| RecordError::Write {
            path: self.path.clone(),
            frame: self.frames,
            source,
        })?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the summary and closes the file; returns the frame count.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        let fin = |source| RecordError::Finish { path: self.path.clone(), source };
        self.writer.finish().map_err(fin)?;
        let mut buf = self.writer.into_inner();
        std::io::Write::flush(&mut buf).map_err(|e| fin(mcap::McapError::Io(e)))?;
        Ok(self.frames)
    }
}

/// The wall-clock time (ns since 1970) at which a monotonic instant happened.
pub(crate) fn wall_clock_ns_at(at: Instant) -> u64 {
    let now_wall = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
    let ago = Instant::now().saturating_duration_since(at);
    now_wall.saturating_sub(ago).as_nanos() as u64
}

/// What a recording run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordStats {
    pub frames_written: u64,
    /// Frames the writer could not take in time (its queue was full).
    pub dropped_in_recorder: u64,
    /// Errors the source reported (e.g. a lost camera) and recording went on after.
    pub source_errors: u64,
    pub elapsed: Duration,
}

/// Frames the writer thread may lag behind the source: ~2 s at 30 fps, to
/// ride out disk stalls without dropping, bounded so memory cannot run away.
const WRITE_QUEUE: usize = 64;

/// Records from `source` for `duration` (or until its end), until `stop`
/// fires, e.g. on SIGINT/SIGTERM; then finishes the file properly.
///
/// Pulling frames and writing them run on separate threads so that a slow
/// write never holds up the source; a frame the writer cannot queue is
/// counted in [`RecordStats::dropped_in_recorder`].
pub fn record(
    source: &mut dyn FrameSource,
    mut recorder: McapRecorder,
    duration: Option<Duration>,
    stop: &tokio_util::sync::CancellationToken,
) -> Result<RecordStats, RecordError> {
    let path = recorder.path.clone();
    let (tx, rx) = mpsc::sync_channel::<Frame>(WRITE_QUEUE);
    let writer = crate::stage::spawn("mcap writer", move || -> Result<McapRecorder, RecordError> {
        for frame in rx {
            recorder.write(&frame)?;
        }
        Ok(recorder)
    })
    .map_err(|source| RecordError::Create { path: path.clone(), source })?;

    let start = Instant::now();
    let mut stats = RecordStats::default();
    let mut last_progress = start;
    let mut queued = 0u64;
    loop {
        if stop.is_cancelled() || duration.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        match source.next_frame() {
            Ok(Some(frame)) => match tx.try_send(frame) {
                Ok(()) => queued += 1,
                Err(mpsc::TrySendError::Full(_)) => stats.dropped_in_recorder += 1,
                // The writer ended early: its error is collected below.
                Err(mpsc::TrySendError::Disconnected(_)) => break,
            },
            Ok(None) => break,
            Err(e) => {
                stats.source_errors += 1;
                warn!(source = %source.describe(), error = %e, "source error while recording; going on");
            }
        }
        if last_progress.elapsed() >= Duration::from_secs(5) {
            info!(
                frames = queued,
                dropped = stats.dropped_in_recorder,
                elapsed_s = start.elapsed().as_secs(),
                "recording"
            );
            last_progress = Instant::now();
        }
    }
    drop(tx);
    let recorder = match writer.join() {
        Ok(r) => r?,
        Err(_) => {
            return Err(RecordError::Finish {
                path,
                source: mcap::McapError::Io(std::io::Error::other("the writer thread panicked")),
            });
        }
    };
    stats.frames_written = recorder.finish()?;
    stats.elapsed = start.elapsed();
    Ok(stats)
}
