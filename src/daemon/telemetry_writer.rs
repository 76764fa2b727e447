//! The telemetry thread: `telemetry.csv`, and with `--mcap` also
//! `telemetry.mcap` holding the same records and the camera frames.
//!
//! Control hands records over with `try_send` on a bounded channel and the
//! vision offers frames the same way (see [`super::stages::FrameTap`]), so a
//! slow disk costs rows and frames (counted), never control time. Records and
//! frames both arrive once per processed frame, so the thread drains the
//! frames queued so far after each record and needs no select over the two.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;

use super::DaemonError;
use crate::calibration::CameraModel;
use crate::live::mcap_log::{McapCounts, TelemetryMcap};
use crate::live::{LiveImage, LiveState};
use crate::stage::Stage;
use crate::telemetry::CsvWriter;
use crate::telemetry::chain_record::ChainRecord;

/// Camera frames the MCAP writer may lag behind the vision: one second at
/// 30 frames/s (30 frames of 700x540 BGR are 34 MB, of the Manta's 1292x964
/// Bayer 37 MB), so a second in which the machine is busy elsewhere (zstd
/// runs on the writer's thread) costs the recording nothing; beyond that
/// frames are dropped from it and counted.
pub(super) const MCAP_FRAME_QUEUE: usize = 30;

/// The open telemetry files.
pub(super) struct TelemetryFiles {
    csv: CsvWriter<BufWriter<File>>,
    csv_path: PathBuf,
    mcap: Option<TelemetryMcap>,
}

/// What the thread wrote.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct TelemetryCounts {
    pub(super) mcap: Option<McapCounts>,
}

impl TelemetryFiles {
    /// Creates `out_dir/telemetry.csv` and, given a camera model and what
    /// else the frames are measured through, `out_dir/telemetry.mcap`, with
    /// what each frame was told hides LEDs when `told_occluders`.
    pub(super) fn create(
        out_dir: &Path,
        mcap: Option<(&CameraModel, &ChainRecord)>,
        told_occluders: bool,
    ) -> Result<Self, DaemonError> {
        std::fs::create_dir_all(out_dir)
            .map_err(|source| DaemonError::Io { path: out_dir.to_path_buf(), source })?;
        let csv_path = out_dir.join("telemetry.csv");
        let io_err = |source| DaemonError::Io { path: csv_path.clone(), source };
        let file = File::create(&csv_path).map_err(io_err)?;
        let csv = CsvWriter::new(BufWriter::new(file)).map_err(io_err)?;
        let mcap = match mcap {
            Some((model, chain)) => {
                Some(TelemetryMcap::create(&out_dir.join("telemetry.mcap"), model, chain, told_occluders)?)
            }
            None => None,
        };
        Ok(Self { csv, csv_path, mcap })
    }

    fn write(&mut self, s: &LiveState, frames: Option<&Receiver<LiveImage>>) -> Result<(), DaemonError> {
        self.csv
            .write(&s.record)
            .map_err(|source| DaemonError::Io { path: self.csv_path.clone(), source })?;
        if let Some(m) = &mut self.mcap {
            m.write_state(s)?;
            for f in frames.into_iter().flat_map(Receiver::try_iter) {
                m.write_image(&f)?;
            }
        }
        Ok(())
    }

    /// Flushes the CSV and finishes the MCAP file with the frames still queued.
    fn finish(self, frames: Option<&Receiver<LiveImage>>) -> Result<TelemetryCounts, DaemonError> {
        let csv_path = self.csv_path;
        self.csv.finish().map_err(|source| DaemonError::Io { path: csv_path, source })?;
        let mcap = match self.mcap {
            Some(mut m) => {
                for f in frames.into_iter().flat_map(Receiver::try_iter) {
                    m.write_image(&f)?;
                }
                Some(m.finish()?)
            }
            None => None,
        };
        Ok(TelemetryCounts { mcap })
    }
}

/// Writes until `records` closes (every sender dropped), then finishes the
/// files. `frames` are the vision's frame tap, with `--mcap`.
pub(super) fn spawn(
    mut files: TelemetryFiles,
    records: Receiver<LiveState>,
    frames: Option<Receiver<LiveImage>>,
) -> std::io::Result<Stage<Result<TelemetryCounts, DaemonError>>> {
    crate::stage::spawn("telemetry", move || {
        for r in records {
            files.write(&r, frames.as_ref())?;
        }
        files.finish(frames.as_ref())
    })
}
