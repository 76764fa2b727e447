//! The camera's model as a recording carries it: the
//! `sensor_msgs/msg/CameraInfo` beside the frames, which this program's
//! recordings write with every frame (`camera::recorder`) and ROS 2
//! camera drivers publish beside their images. A replay given no
//! calibration takes it, so a recording of a 1292x964 camera is not
//! measured with the nominal 700x540 model.

use std::ops::ControlFlow;
use std::path::Path;

use crate::calibration::CameraModel;
use crate::camera::replay::mcap_file;
use crate::camera::{CameraError, ros2};

/// Where the camera info of `image_topic` is looked for, nearest first: a
/// sibling of the image topic (`/camera/image` → `/camera/camera_info`), or
/// of its parent (`/front/image_raw/compressed` → `/front/camera_info`).
fn candidates(image_topic: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut ns = image_topic;
    for _ in 0..2 {
        let Some(i) = ns.rfind('/') else { break };
        ns = &ns[..i];
        out.push(format!("{ns}/camera_info"));
    }
    out
}

/// The model of the first camera info on the topic that goes with
/// `image_topic` in the MCAP file `path`, with that topic; `None` when the
/// file has none there. A camera info that is not a pinhole this program
/// models (another distortion model, skew) is an error naming the topic.
pub fn read(path: &Path, image_topic: &str) -> Result<Option<(String, CameraModel)>, CameraError> {
    let wanted = candidates(image_topic);
    let mut found: Option<(usize, String, CameraModel)> = None;
    mcap_file::for_each_message(path, |topic, schema, _header, data| {
        let Some(rank) = wanted.iter().position(|w| w == topic) else { return Ok(ControlFlow::Continue(())) };
        if !matches!(schema, ros2::CAMERA_INFO_SCHEMA_NAME | "sensor_msgs/CameraInfo")
            || found.as_ref().is_some_and(|(r, ..)| *r <= rank)
        {
            return Ok(ControlFlow::Continue(()));
        }
        let bad = |reason: String| CameraError::Mcap { path: path.to_path_buf(), frame: None, reason };
        let info = ros2::decode_camera_info(data).map_err(|r| bad(format!("{topic}: {r}")))?;
        let model = CameraModel::from_camera_info(&info).map_err(|r| bad(format!("{topic}: {r}")))?;
        found = Some((rank, topic.to_string(), model));
        // The nearest topic found: nothing nearer can come.
        Ok(if rank == 0 { ControlFlow::Break(()) } else { ControlFlow::Continue(()) })
    })?;
    Ok(found.map(|(_, topic, model)| (topic, model)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::recorder::McapRecorder;
    use crate::camera::{Frame, PixelFormat};

    #[test]
    fn the_camera_info_beside_the_images_is_found_next_door_or_one_up() {
        assert_eq!(candidates("/camera/image"), ["/camera/camera_info", "/camera_info"]);
        assert_eq!(
            candidates("/front/image_raw/compressed"),
            ["/front/image_raw/camera_info", "/front/camera_info"]
        );
    }

    #[test]
    fn a_recording_gives_back_the_model_it_was_made_with() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let mut model = CameraModel::from_hfov(64, 48, 50.0);
        model.dist = [-0.2, 0.05, 0.001, -0.002, 0.01];
        model.cx += 1.5;
        let mut rec = McapRecorder::create(&path, Some(&model.camera_info())).unwrap();
        rec.write(&Frame::new(0, 64, 48, PixelFormat::Mono8, vec![7u8; 64 * 48], 5).unwrap()).unwrap();
        rec.finish().unwrap();
        let (topic, got) = read(&path, crate::camera::recorder::IMAGE_TOPIC).unwrap().unwrap();
        assert_eq!(topic, crate::camera::recorder::CAMERA_INFO_TOPIC);
        assert_eq!(got, model);
        // Without a model the recording carries none.
        let bare = dir.path().join("bare.mcap");
        let mut rec = McapRecorder::create(&bare, None).unwrap();
        rec.write(&Frame::new(0, 64, 48, PixelFormat::Mono8, vec![7u8; 64 * 48], 5).unwrap()).unwrap();
        rec.finish().unwrap();
        assert_eq!(read(&bare, crate::camera::recorder::IMAGE_TOPIC).unwrap(), None);
    }
}
