//! Recorded footage as a [`FrameSource`]: image folders and MCAP recordings.
//!
//! [`open`] picks the reader from the path (a directory is an image folder, a
//! `.mcap` file a recording) and wraps it in [`Paced`], which owns what both
//! have in common: pacing by the recorded timestamps or as fast as possible,
//! and looping with `seq` and timestamps that keep increasing across passes,
//! so downstream stages never see time run backwards.

pub mod folder;
pub mod image_header;
pub mod mcap_file;

use std::path::Path;
use std::time::{Duration, Instant};

use super::{CameraError, Frame, FrameSource};

/// How fast a replay hands out frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    /// At the rate the recorded timestamps say (a replay stands in for the camera).
    RealTime,
    /// As fast as the consumer asks (batch processing, benchmarks).
    Fast,
}

/// How to replay. `Default` is real time, once, 30 Hz for folders without timestamps.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    pub pace: Pace,
    /// Start over at the end instead of ending.
    pub looping: bool,
    /// Frame rate of an image folder that has no `timestamps.csv`.
    pub frame_rate_hz: f64,
    /// The `sensor_msgs/msg/Image` topic to read from an MCAP file.
    pub topic: String,
    /// Significant bits of an MCAP image's 16-bit samples (the low ones):
    /// 16 as the ROS encodings declare them; 12 for a 12-bit camera whose
    /// driver puts its samples in 16-bit words unshifted.
    pub sample_bits: u8,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            pace: Pace::RealTime,
            looping: false,
            frame_rate_hz: 30.0,
            topic: "/camera/image".into(),
            sample_bits: 16,
        }
    }
}

/// Whether `path` names an MCAP recording (by its extension, as [`open`]
/// tells one).
#[must_use]
pub fn is_mcap(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Opens a recording: a directory of PNG/JPEG images or an `.mcap` file.
pub fn open(path: &Path, opts: &ReplayOptions) -> Result<Box<dyn FrameSource>, CameraError> {
    let meta = std::fs::metadata(path)
        .map_err(|source| CameraError::Io { path: path.display().to_string(), source })?;
    if meta.is_dir() {
        let clip = folder::ImageFolder::open(path, opts.frame_rate_hz)?;
        Ok(Box::new(Paced::new(clip, opts)))
    } else if is_mcap(path) {
        let clip = mcap_file::McapImages::open(path, &opts.topic)?.with_sample_bits(opts.sample_bits);
        Ok(Box::new(Paced::new(clip, opts)))
    } else {
        Err(CameraError::Io {
            path: path.display().to_string(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a replay source: expected a folder of PNG/JPEG images or an .mcap file",
            ),
        })
    }
}

/// How many frames one pass of the recording at `path` holds, if that is
/// known without reading it: the images of a folder, the image messages an
/// MCAP file's summary counts (none in a file cut off before its end).
#[must_use]
pub fn frame_count(path: &Path, opts: &ReplayOptions) -> Option<u64> {
    if path.is_dir() {
        folder::ImageFolder::open(path, opts.frame_rate_hz).ok().map(|f| f.len() as u64)
    } else {
        mcap_file::image_count(path, &opts.topic)
    }
}

/// A recording read front to back, that can start over.
pub trait Clip: Send {
    /// The next frame in recorded order; `seq` is its index in the clip.
    fn read(&mut self) -> Result<Option<Frame>, CameraError>;
    /// Back to the first frame.
    fn rewind(&mut self) -> Result<(), CameraError>;
    /// For logs: the kind and the path.
    fn describe(&self) -> String;
    /// Whether an error of [`Clip::read`] belongs to one frame only (a
    /// broken image file), so reading goes on with the next; otherwise
    /// (a corrupt recording) the pass ends after it.
    fn errors_are_per_frame(&self) -> bool {
        false
    }
}

/// Pacing and looping around a [`Clip`].
pub struct Paced<C> {
    clip: C,
    pace: Pace,
    looping: bool,
    /// Added to each pass's `seq` and `stamp_ns` when looping.
    seq_offset: u64,
    stamp_offset_ns: u64,
    /// This pass: first and last recorded stamp, last interval, frame count.
    pass_first_ns: Option<u64>,
    pass_last_ns: u64,
    pass_last_gap_ns: u64,
    pass_frames: u64,
    /// Wall time at which the anchor stamp is due (real-time pacing).
    anchor: Option<(Instant, u64)>,
    /// After an error the clip ends (or loops) instead of failing again.
    failed: bool,
}

/// When real-time replay falls this far behind (a slow consumer, a paused
/// process) it re-anchors instead of bursting frames to catch up.
const MAX_LAG: Duration = Duration::from_secs(1);
/// A gap in the recorded stamps longer than this (a recording paused, a
/// camera that stalled) is replayed as this long: nothing is learnt from
/// waiting it out, and a stop would wait with it.
const MAX_GAP: Duration = Duration::from_secs(1);

impl<C: Clip> Paced<C> {
    pub fn new(clip: C, opts: &ReplayOptions) -> Self {
        Self {
            clip,
            pace: opts.pace,
            looping: opts.looping,
            seq_offset: 0,
            stamp_offset_ns: 0,
            pass_first_ns: None,
            pass_last_ns: 0,
            pass_last_gap_ns: 0,
            pass_frames: 0,
            anchor: None,
            failed: false,
        }
    }

    /// Ends a pass; returns false when there is nothing to loop over.
    fn start_next_pass(&mut self) -> Result<bool, CameraError> {
        let Some(first) = self.pass_first_ns else { return Ok(false) };
        // The next pass starts one frame interval after this one ended.
        let gap = if self.pass_last_gap_ns > 0 { self.pass_last_gap_ns } else { 33_333_333 };
        self.stamp_offset_ns += self.pass_last_ns.saturating_sub(first) + gap;
        self.seq_offset += self.pass_frames;
        self.pass_first_ns = None;
        self.pass_frames = 0;
        self.clip.rewind()?;
        Ok(true)
    }

    fn pace(&mut self, stamp_ns: u64) {
        if self.pace != Pace::RealTime {
            return;
        }
        let now = Instant::now();
        let due = match self.anchor {
            Some((at, anchor_ns)) if stamp_ns >= anchor_ns => at + Duration::from_nanos(stamp_ns - anchor_ns),
            _ => now,
        };
        if due > now {
            let wait = (due - now).min(MAX_GAP);
            std::thread::sleep(wait);
            if due - now > MAX_GAP {
                self.anchor = Some((now + wait, stamp_ns));
            }
        } else if now - due > MAX_LAG || self.anchor.is_none() {
            self.anchor = Some((now, stamp_ns));
        }
    }
}

impl<C: Clip> FrameSource for Paced<C> {
    fn next_frame(&mut self) -> Result<Option<Frame>, CameraError> {
        let mut frame = loop {
            let read = if self.failed { Ok(None) } else { self.clip.read() };
            match read {
                Ok(Some(f)) => break f,
                Ok(None) => {
                    self.failed = false;
                    if !self.looping || !self.start_next_pass()? {
                        return Ok(None);
                    }
                }
                Err(e) => {
                    if self.clip.errors_are_per_frame() {
                        // That frame's index is used: the next pass starts after it.
                        self.pass_frames += 1;
                    } else {
                        // Report once; the next call ends the pass (or loops).
                        self.failed = true;
                    }
                    return Err(e);
                }
            }
        };
        let raw_ns = frame.stamp_ns;
        if self.pass_first_ns.is_none() {
            self.pass_first_ns = Some(raw_ns);
        } else {
            self.pass_last_gap_ns = raw_ns.saturating_sub(self.pass_last_ns);
        }
        self.pass_last_ns = raw_ns;
        self.pass_frames += 1;
        frame.seq += self.seq_offset;
        frame.stamp_ns = raw_ns.saturating_add(self.stamp_offset_ns);
        self.pace(frame.stamp_ns);
        frame.received_at = Instant::now();
        Ok(Some(frame))
    }

    fn describe(&self) -> String {
        self.clip.describe()
    }
}
