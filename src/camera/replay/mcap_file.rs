//! MCAP recordings of `sensor_msgs/msg/Image` as a clip (work in progress).

use std::path::{Path, PathBuf};

use super::Clip;
use crate::camera::{CameraError, Frame};

/// The image messages of one topic in an MCAP file.
pub struct McapImages {
    path: PathBuf,
}

impl McapImages {
    pub fn open(path: &Path, topic: &str) -> Result<Self, CameraError> {
        Err(CameraError::Mcap {
            path: path.to_path_buf(),
            frame: None,
            reason: format!("MCAP replay of topic {topic} is not implemented yet"),
        })
    }
}

impl Clip for McapImages {
    fn read(&mut self) -> Result<Option<Frame>, CameraError> {
        Ok(None)
    }
    fn rewind(&mut self) -> Result<(), CameraError> {
        Ok(())
    }
    fn describe(&self) -> String {
        format!("mcap {}", self.path.display())
    }
}
