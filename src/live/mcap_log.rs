//! Telemetry in MCAP, with the camera frames (`sim --mcap`, `run --mcap`).
//!
//! One file, the base channels below and the live view's (`--foxglove`,
//! `docs/foxglove.md`) in their `foxglove.*` protobuf schemas, so Foxglove
//! shows the overlay, the 3D formation and the poses with no setup:
//! `/camera/image/compressed` (JPEG), `/camera/calibration` and
//! `/camera/annotations` at [`VIEW_RATE_HZ`], `/tf` and the two
//! `/receiver/pose_*` with every record. The base channels:
//! - [`TELEMETRY_TOPIC`]: one [`FrameRecord`] per processed frame as JSON,
//!   the same fields as the CSV's record, described by a JSON Schema in the
//!   file (`crate::telemetry::record_schema`), so Foxglove plots them by name;
//! - [`IMAGE_TOPIC`](crate::camera::recorder::IMAGE_TOPIC) and
//!   [`CAMERA_INFO_TOPIC`](crate::camera::recorder::CAMERA_INFO_TOPIC): the camera frames and model in
//!   the encoding of [`crate::camera::recorder`] (ROS 2 `sensor_msgs` in CDR),
//!   so `aar-hil replay` replays the file like any recording;
//! - [`CHAIN_TOPIC`]: one message first, what the frames were measured
//!   through besides that model (the screen a rig's camera films, the
//!   camera's defect map; `crate::telemetry::chain_record`), so a replay of
//!   the file needs none of the lab's calibration files;
//! - [`OCCLUDERS_TOPIC`], on runs that tell the vision of the boom: what
//!   each frame was told, just before it.
//!
//! The writer options are the recorder's too (Zstandard level 1 on the
//! calling thread, chunks written whole): the bytes on disk are a valid
//! prefix at every moment, and [`TelemetryMcap::finish`] adds the summary.
//!
//! Log times: an image's is the wall clock at the frame's arrival, a record's
//! the wall clock when it is written (just after control computed the
//! command from that frame). Both carry the frame's id (low 32 bits) as the
//! message sequence, and the record also has `frame` and `stamp_ns`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use std::time::Duration;

use foxglove::Encode;
use foxglove::messages::{
    CameraCalibration, CompressedImage, FrameTransforms, ImageAnnotations, PoseInFrame,
};

use super::topics;
use super::{LiveImage, LiveState, messages};
use crate::calibration::CameraModel;
use crate::camera::Frame;
use crate::camera::recorder::{CameraChannels, wall_clock_ns_at, write_options};
use crate::telemetry::chain_record::{CHAIN_SCHEMA_NAME, ChainRecord, chain_schema};
use crate::telemetry::occluder_record::{OCCLUDER_SCHEMA_NAME, OccluderRecord, occluder_schema};
use crate::telemetry::{FrameRecord, RECORD_SCHEMA_NAME, record_schema};

/// JPEG images (with their calibration and annotations) a second in the
/// file, beside every raw frame: the live view's default rate.
pub const VIEW_RATE_HZ: f64 = super::DEFAULT_IMAGE_RATE_HZ;
/// JPEG quality of the file's compressed images.
const JPEG_QUALITY: i32 = 80;

/// The `foxglove.*` channels of the file.
struct ViewChannels {
    image: u16,
    calibration: u16,
    annotations: u16,
    tf: u16,
    pose_measured: u16,
    pose_true: u16,
}

/// Adds `topic` with the protobuf schema of `T` (its FileDescriptorSet).
fn add_proto<T: Encode, W: std::io::Write + std::io::Seek>(
    writer: &mut mcap::Writer<W>,
    topic: &str,
) -> Result<u16, mcap::McapError> {
    let schema = T::get_schema()
        .ok_or_else(|| mcap::McapError::Io(std::io::Error::other(format!("{topic}: no schema"))))?;
    let id = writer.add_schema(&schema.name, &schema.encoding, &schema.data)?;
    writer.add_channel(id, topic, &T::get_message_encoding(), &BTreeMap::new())
}

/// The topic of the per-frame telemetry records.
pub const TELEMETRY_TOPIC: &str = "/aar_hil/telemetry";
/// The topic of what the vision was told hides LEDs in each frame
/// ([`crate::telemetry::occluder_record`]), in the files of runs that told
/// it (frames of FlightGear's view).
pub const OCCLUDERS_TOPIC: &str = "/aar_hil/occluders";
/// The topic of what the run measured its frames through besides the
/// camera's model ([`crate::telemetry::chain_record`]): one message, first.
pub const CHAIN_TOPIC: &str = "/aar_hil/measuring_chain";

/// What can go wrong while writing; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum McapLogError {
    #[error("{}: cannot create: {source}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
}

/// Messages written per channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct McapCounts {
    pub records: u64,
    pub images: u64,
}

/// Writes telemetry records and camera frames into one MCAP file.
pub struct TelemetryMcap {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    record_channel: u16,
    /// [`OCCLUDERS_TOPIC`], when the run tells the vision what hides LEDs.
    occluder_channel: Option<u16>,
    camera: CameraChannels,
    view: ViewChannels,
    model: CameraModel,
    next_view_at: Option<Instant>,
    counts: McapCounts,
    json: Vec<u8>,
    proto: Vec<u8>,
}

impl TelemetryMcap {
    /// Creates (or truncates) `path`; `model` goes with every frame as its
    /// camera info, and `chain` (the screen the camera films, its defect
    /// map) is written first. `told_occluders`: the run tells the vision
    /// what hides LEDs (the boom FlightGear draws), and each frame is
    /// written with what it was told.
    pub fn create(
        path: &Path,
        model: &CameraModel,
        chain: &ChainRecord,
        told_occluders: bool,
    ) -> Result<Self, McapLogError> {
        let create = |source| McapLogError::Create { path: path.to_path_buf(), source };
        let mcap_err = |e: mcap::McapError| create(std::io::Error::other(e.to_string()));
        let file = File::create(path).map_err(create)?;
        let mut writer = write_options().create(BufWriter::with_capacity(1 << 20, file)).map_err(mcap_err)?;
        let schema = writer
            .add_schema(RECORD_SCHEMA_NAME, "jsonschema", record_schema().as_bytes())
            .map_err(mcap_err)?;
        let record_channel =
            writer.add_channel(schema, TELEMETRY_TOPIC, "json", &BTreeMap::new()).map_err(mcap_err)?;
        let occluder_channel = if told_occluders {
            let schema = writer
                .add_schema(OCCLUDER_SCHEMA_NAME, "jsonschema", occluder_schema().as_bytes())
                .map_err(mcap_err)?;
            Some(writer.add_channel(schema, OCCLUDERS_TOPIC, "json", &BTreeMap::new()).map_err(mcap_err)?)
        } else {
            None
        };
        let schema = writer
            .add_schema(CHAIN_SCHEMA_NAME, "jsonschema", chain_schema().as_bytes())
            .map_err(mcap_err)?;
        let chain_channel =
            writer.add_channel(schema, CHAIN_TOPIC, "json", &BTreeMap::new()).map_err(mcap_err)?;
        let camera = CameraChannels::add(&mut writer, Some(&model.camera_info())).map_err(mcap_err)?;
        let view = ViewChannels {
            image: add_proto::<CompressedImage, _>(&mut writer, topics::IMAGE_TOPIC).map_err(mcap_err)?,
            calibration: add_proto::<CameraCalibration, _>(&mut writer, topics::CALIBRATION_TOPIC)
                .map_err(mcap_err)?,
            annotations: add_proto::<ImageAnnotations, _>(&mut writer, topics::ANNOTATIONS_TOPIC)
                .map_err(mcap_err)?,
            tf: add_proto::<FrameTransforms, _>(&mut writer, topics::TF_TOPIC).map_err(mcap_err)?,
            pose_measured: add_proto::<PoseInFrame, _>(&mut writer, topics::POSE_MEASURED_TOPIC)
                .map_err(mcap_err)?,
            pose_true: add_proto::<PoseInFrame, _>(&mut writer, topics::POSE_TRUE_TOPIC).map_err(mcap_err)?,
        };
        let mut mcap = Self {
            path: path.to_path_buf(),
            writer,
            record_channel,
            occluder_channel,
            camera,
            view,
            model: model.clone(),
            next_view_at: None,
            counts: McapCounts::default(),
            json: Vec::with_capacity(1024),
            proto: Vec::with_capacity(1 << 16),
        };
        mcap.write_json(chain_channel, 0, wall_clock_ns_at(Instant::now()), chain)?;
        Ok(mcap)
    }

    fn write_err(&self) -> impl Fn(mcap::McapError) -> McapLogError + '_ {
        |source| McapLogError::Write { path: self.path.clone(), source }
    }

    /// Appends one telemetry record.
    pub fn write_record(&mut self, r: &FrameRecord) -> Result<(), McapLogError> {
        let log_time = wall_clock_ns_at(Instant::now());
        self.write_json(self.record_channel, r.frame as u32, log_time, r)?;
        self.counts.records += 1;
        Ok(())
    }

    /// Appends what the vision was told of `image`'s frame, before the
    /// frame, so a reader has it when the frame comes.
    fn write_occluders(&mut self, channel_id: u16, image: &LiveImage) -> Result<(), McapLogError> {
        let record = OccluderRecord::of(image.frame.seq, &image.occluders);
        self.write_json(
            channel_id,
            image.frame.seq as u32,
            wall_clock_ns_at(image.frame.received_at),
            &record,
        )
    }

    /// Appends one JSON message; log and publish time are `log_time`.
    fn write_json(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        value: &impl serde::Serialize,
    ) -> Result<(), McapLogError> {
        self.json.clear();
        serde_json::to_writer(&mut self.json, value).map_err(|e| McapLogError::Write {
            path: self.path.clone(),
            source: mcap::McapError::Io(e.into()),
        })?;
        let header = mcap::records::MessageHeader { channel_id, sequence, log_time, publish_time: log_time };
        let json = std::mem::take(&mut self.json);
        let written = self.writer.write_to_known_channel(&header, &json);
        self.json = json;
        written.map_err(self.write_err())
    }

    /// Appends one protobuf message; log and publish time are `log_time`.
    fn write_proto<T: Encode>(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        msg: &T,
    ) -> Result<(), McapLogError> {
        self.proto.clear();
        if msg.encode(&mut self.proto).is_err() {
            let e = std::io::Error::other(format!("channel {channel_id}: message not encoded"));
            return Err(McapLogError::Write { path: self.path.clone(), source: mcap::McapError::Io(e) });
        }
        let header = mcap::records::MessageHeader { channel_id, sequence, log_time, publish_time: log_time };
        let proto = std::mem::take(&mut self.proto);
        let written = self.writer.write_to_known_channel(&header, &proto);
        self.proto = proto;
        written.map_err(self.write_err())
    }

    /// Appends one control state: its record, and the formation's
    /// transforms and the receiver poses, stamped with the arrival of the
    /// frame they were computed from.
    pub fn write_state(&mut self, s: &LiveState) -> Result<(), McapLogError> {
        self.write_record(&s.record)?;
        let t = wall_clock_ns_at(s.received_at);
        let seq = s.record.frame as u32;
        self.write_proto(self.view.tf, seq, t, &messages::transforms(s, t))?;
        if let Some(p) = &s.measured {
            self.write_proto(self.view.pose_measured, seq, t, &messages::pose_in_camera(p, t))?;
        }
        if let Some(p) = &s.truth {
            self.write_proto(self.view.pose_true, seq, t, &messages::pose_in_camera(p, t))?;
        }
        Ok(())
    }

    /// Appends one frame as the recorder does, and at [`VIEW_RATE_HZ`] also
    /// as JPEG with its calibration and annotations, all stamped with the
    /// frame's arrival (the raw image's header keeps the camera's stamp).
    pub fn write_image(&mut self, image: &LiveImage) -> Result<(), McapLogError> {
        if let Some(channel) = self.occluder_channel {
            self.write_occluders(channel, image)?;
        }
        self.write_frame(&image.frame)?;
        let at = image.frame.received_at;
        if !super::due_at(&mut self.next_view_at, Duration::from_secs_f64(1.0 / VIEW_RATE_HZ), at) {
            return Ok(());
        }
        let t = wall_clock_ns_at(at);
        let seq = image.frame.seq as u32;
        match super::jpeg::encode(&image.frame, JPEG_QUALITY) {
            Ok(data) => {
                let msg = CompressedImage {
                    timestamp: Some(messages::timestamp(t)),
                    frame_id: messages::CAMERA_FRAME.into(),
                    data: data.into(),
                    format: "jpeg".into(),
                };
                self.write_proto(self.view.image, seq, t, &msg)?;
            }
            Err(e) => {
                tracing::warn!(frame_seq = image.frame.seq, err = e, "telemetry.mcap: frame not encoded")
            }
        }
        let calibration = messages::calibration(&self.model, t);
        self.write_proto(self.view.calibration, seq, t, &calibration)?;
        self.write_proto(self.view.annotations, seq, t, &messages::annotations(image, t))
    }

    /// Appends one camera frame and its camera info, as the recorder does.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), McapLogError> {
        self.camera.write(&mut self.writer, frame).map_err(self.write_err())?;
        self.counts.images += 1;
        Ok(())
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<McapCounts, McapLogError> {
        self.writer.finish().map_err(self.write_err())?;
        let path = self.path.clone();
        let mut buf = self.writer.into_inner();
        std::io::Write::flush(&mut buf).map_err(|e| McapLogError::Write { path, source: e.into() })?;
        Ok(self.counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::recorder::{CAMERA_INFO_TOPIC, IMAGE_TOPIC};

    #[test]
    fn records_and_frames_read_back_per_channel() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        let model = CameraModel::from_hfov(4, 2, 40.0);
        let mut w = TelemetryMcap::create(&path, &model, &ChainRecord::default(), false).unwrap();
        for i in 0..3 {
            let f = Frame::new(i, 4, 2, crate::camera::PixelFormat::Bgr8, vec![i as u8; 24], i * 10).unwrap();
            w.write_frame(&f).unwrap();
            w.write_record(&FrameRecord { frame: i, status: "lost".into(), ..FrameRecord::default() })
                .unwrap();
        }
        assert_eq!(w.finish().unwrap(), McapCounts { records: 3, images: 3 });
        let bytes = std::fs::read(&path).unwrap();
        let mut per_topic = BTreeMap::<String, u64>::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
            if m.channel.topic == TELEMETRY_TOPIC {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                assert_eq!(v["status"], "lost");
                assert_eq!(v["pose"], serde_json::Value::Null);
            }
        }
        assert_eq!(per_topic[TELEMETRY_TOPIC], 3);
        assert_eq!(per_topic[IMAGE_TOPIC], 3);
        assert_eq!(per_topic[CAMERA_INFO_TOPIC], 3);
        assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "finished files have a summary");
    }
}
