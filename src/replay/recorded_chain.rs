//! What a recording says its frames were measured through besides the
//! camera's model: the screen a rig's camera filmed and the camera's
//! defect map, as `telemetry.mcap` keeps them
//! ([`crate::telemetry::chain_record`]). A replay given neither takes
//! them from here, so a recording of the rig measures as the run did with
//! no file of the lab it was made in.

use std::ops::ControlFlow;
use std::path::Path;

use crate::camera::CameraError;
use crate::camera::replay::mcap_file;
use crate::live::mcap_log::CHAIN_TOPIC;
use crate::telemetry::chain_record::ChainRecord;

/// The chain the MCAP file `path` was recorded through; `None` when it has
/// no such channel (another program's recording, or one made before the
/// channel existed). A message that is not a chain record is an error
/// naming the topic.
pub fn read(path: &Path) -> Result<Option<ChainRecord>, CameraError> {
    let mut found = None;
    mcap_file::for_each_message(path, |topic, _schema, _header, data| {
        if topic != CHAIN_TOPIC {
            return Ok(ControlFlow::Continue(()));
        }
        let record: ChainRecord = serde_json::from_slice(data).map_err(|e| CameraError::Mcap {
            path: path.to_path_buf(),
            frame: None,
            reason: format!("{CHAIN_TOPIC}: not a measuring chain record: {e}"),
        })?;
        found = Some(record);
        Ok(ControlFlow::Break(()))
    })?;
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::CameraModel;
    use crate::calibration::screen::ScreenHomography;
    use crate::camera::recorder::McapRecorder;
    use crate::camera::{Frame, PixelFormat};
    use crate::live::mcap_log::TelemetryMcap;
    use crate::vision::camera_chain::FilmedScreen;
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn a_telemetry_file_gives_back_its_chain_and_a_bare_recording_none() {
        let dir = tempfile::tempdir().unwrap();
        let camera = CameraModel::from_hfov(640, 480, 35.0);
        let placement = Isometry3::new(Vector3::new(0.0, 0.0, 1.1), Vector3::new(0.0, -0.3, 0.0));
        let screen =
            FilmedScreen::new(ScreenHomography::of_monitor(&camera, &placement, (700, 540), 0.5), 41.0);
        let chain = ChainRecord::of(Some(&screen), None);
        let path = dir.path().join("t.mcap");
        let mut mcap = TelemetryMcap::create(&path, &camera, &chain, false).unwrap();
        mcap.write_frame(&Frame::new(0, 640, 480, PixelFormat::Mono8, vec![9u8; 640 * 480], 5).unwrap())
            .unwrap();
        mcap.finish().unwrap();
        assert_eq!(read(&path).unwrap(), Some(chain));

        let bare = dir.path().join("bare.mcap");
        let mut rec = McapRecorder::create(&bare, None).unwrap();
        rec.write(&Frame::new(0, 64, 48, PixelFormat::Mono8, vec![7u8; 64 * 48], 5).unwrap()).unwrap();
        rec.finish().unwrap();
        assert_eq!(read(&bare).unwrap(), None);
    }
}
