//! What the vision was told hides LEDs in each frame of a recording.
//!
//! A run on FlightGear's view tells the pipeline where the boom
//! FlightGear draws is (`vision::occluder`), and its `telemetry.mcap`
//! keeps what each frame was told on a channel of its own
//! ([`crate::telemetry::occluder_record`]), written just before the frame.
//! Replayed without it the same frames measure differently near contact:
//! blobs the boom cuts are trusted as much as whole ones, and a first lock
//! may be taken on the telescope's red bands. This module reads that
//! channel once before the replay, so the pipeline is told the same on the
//! same frames.

use std::ops::ControlFlow;
use std::path::Path;

use crate::camera::CameraError;
use crate::camera::replay::mcap_file;
use crate::live::mcap_log::OCCLUDERS_TOPIC;
use crate::telemetry::occluder_record::OccluderRecord;
use crate::vision::occluder::Occluder;

/// Per image of the replayed topic, in file order (the replay's frame id):
/// what the vision was told of it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordedOccluders {
    pub per_frame: Vec<Vec<Occluder>>,
}

impl RecordedOccluders {
    /// Frames told of at least one occluder.
    #[must_use]
    pub fn frames_told(&self) -> usize {
        self.per_frame.iter().filter(|o| !o.is_empty()).count()
    }
}

/// The occluders of the images on `image_topic` of the MCAP file `path`;
/// `None` when the file has no occluder channel (a recording of a run
/// that told the vision nothing, or one made before the channel existed).
/// An image whose record is missing (dropped from the recording) is told
/// nothing.
pub fn read(path: &Path, image_topic: &str) -> Result<Option<RecordedOccluders>, CameraError> {
    let mut out = RecordedOccluders::default();
    let mut seen_channel = false;
    // The record written just before the next image: its sequence and occluders.
    let mut pending: Option<(u32, Vec<Occluder>)> = None;
    mcap_file::for_each_message(path, |topic, _schema, header, data| {
        if topic == OCCLUDERS_TOPIC {
            seen_channel = true;
            let frame = out.per_frame.len() as u64;
            let bad =
                |reason: String| CameraError::Mcap { path: path.to_path_buf(), frame: Some(frame), reason };
            let record: OccluderRecord = serde_json::from_slice(data)
                .map_err(|e| bad(format!("{OCCLUDERS_TOPIC}: not an occluder record: {e}")))?;
            let occluders = record
                .occluders()
                .ok_or_else(|| bad(format!("{OCCLUDERS_TOPIC}: an occluder that is not finite")))?;
            pending = Some((header.sequence, occluders));
        } else if topic == image_topic {
            let told = match pending.take() {
                Some((seq, o)) if seq == header.sequence => o,
                _ => Vec::new(),
            };
            out.per_frame.push(told);
        }
        Ok(ControlFlow::Continue(()))
    })?;
    Ok(seen_channel.then_some(out))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Point2, Point3};

    use super::*;
    use crate::calibration::CameraModel;
    use crate::camera::{Frame, PixelFormat};
    use crate::live::LiveImage;
    use crate::live::mcap_log::TelemetryMcap;
    use crate::vision::TrackStatus;

    fn image(seq: u64, occluders: Vec<Occluder>) -> LiveImage {
        LiveImage {
            frame: Frame::new(seq, 4, 2, PixelFormat::Bgr8, vec![seq as u8; 24], seq * 10).unwrap(),
            status: TrackStatus::Lost,
            markers: 0,
            rms_px: f64::NAN,
            detected_px: Vec::<Point2<f64>>::new(),
            reprojected_px: Vec::new(),
            roi: None,
            occluders,
        }
    }

    #[test]
    fn each_frame_gets_the_occluders_written_before_it() {
        let dir = tempfile::tempdir().unwrap();
        let model = CameraModel::from_hfov(4, 2, 40.0);
        let boom = Occluder {
            a_cam: Point3::new(0.0, -3.0, 0.6),
            b_cam: Point3::new(0.2, 0.5, 12.0),
            radius_m: 0.2,
        };
        let told = dir.path().join("told.mcap");
        let mut w = TelemetryMcap::create(&told, &model, &Default::default(), true).unwrap();
        // Camera ids 10, 12, 13 (11 never reached the vision), then a frame
        // written without its record, as a recording that lost it would be.
        w.write_image(&image(10, Vec::new())).unwrap();
        w.write_image(&image(12, vec![boom])).unwrap();
        w.write_image(&image(13, vec![boom, boom])).unwrap();
        w.write_frame(&image(14, vec![boom]).frame).unwrap();
        w.finish().unwrap();
        let got = read(&told, crate::camera::recorder::IMAGE_TOPIC).unwrap().unwrap();
        assert_eq!(got.per_frame, vec![vec![], vec![boom], vec![boom, boom], vec![]]);
        assert_eq!(got.frames_told(), 2);

        let untold = dir.path().join("untold.mcap");
        let mut w = TelemetryMcap::create(&untold, &model, &Default::default(), false).unwrap();
        w.write_image(&image(0, vec![boom])).unwrap();
        w.finish().unwrap();
        assert_eq!(read(&untold, crate::camera::recorder::IMAGE_TOPIC).unwrap(), None);
    }
}
