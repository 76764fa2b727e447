//! The per-frame tracker: saliency ROI → LED blobs → undistorted centroids →
//! Munkres matching against the predicted pose → GLSDC pose, with the
//! paper's hold rule (VII-A: with fewer than 4 LEDs the last pose is kept).
//!
//! States. *Searching* (no lock): acquisition matches the blobs against the
//! projection of a rough prior (the configured initial pose, or the last good
//! pose after a loss). Because the prior may be 20° and 25 % of range off,
//! acquisition tries a few seeds around it (range ×0.8, ×1, ×1.25; rolls of
//! 0°, ±10°, ±20° about the line of sight; about the prior moved onto the
//! blobs' centre and spread first, then the prior itself, then the prior
//! shifted onto the blobs' centre), and from each runs a short
//! match → LHM+GLSDC → re-match loop whose gate shrinks from a fraction of the
//! constellation's image size down to the tracking gate. The seed that
//! matches the most LEDs with the smallest residual wins if it matches at
//! least `acquire_min_leds` within `max_rms_px`; the search stops at a lock
//! that explains every LED or every blob. *Confirming*: that first lock is
//! not reported yet (status `lost`, `confirming` counting the frames); the
//! next frames are tracked from it as below but from `acquire_min_leds`
//! LEDs, with the range within 10 % of the last, and the lock is reported on
//! the `lock_confirm_frames`-th frame in a row it is found in. A frame it is
//! not found in sends the search back to the prior it started from, in that
//! same frame. A chance fit (five blobs of noise, or distractors beside some
//! real LEDs, that match the constellation within the residual) rarely
//! repeats in the next frame; the real LEDs do. *Tracking*: the pose the
//! receiver reaches if it keeps the last frame-to-frame step of its
//! position (the last pose itself until two frames in a row were measured)
//! predicts the LEDs, the gate is `track_gate_px`, GLSDC starts from that
//! prediction. Matched LEDs whose residual exceeds `residual_gate_px` are
//! dropped and the pose solved again (a distractor that slipped inside the
//! gate), and so is an LED the pose of the other LEDs places far beyond its
//! σ and that pose's own uncertainty (one half hidden by the boom, whose
//! residual the pose of all of them absorbs). If the pose fails, the last
//! pose is *held* for up to `hold_max_frames` (the prediction staying a
//! step ahead of it), then the track is *lost* and acquisition restarts
//! from the prediction.
//!
//! Region. While tracking, the search window is the box around the predicted
//! LEDs (grown by the gate and 8 px). Without a track, or when that window
//! gave no pose, the saliency ROI is searched (with saliency on), and the
//! whole frame when the map is flat, the ROI gave no pose either, or a
//! first lock in the ROI matched fewer than all the LEDs (the better lock
//! of the two is kept). The map
//! is therefore computed only when the track needs finding (and for the
//! debug images), not on every tracked frame.
//!
//! Second tier. On a JPEG frame, a region whose blobs gave no pose from
//! every LED is searched again by the detector's second tier (faint red
//! at a bright luminance spot, `vision::faint_leds`), and solved again with
//! both tiers' blobs; the better pose is kept.

use std::borrow::Cow;

use nalgebra::{Isometry3, Matrix2, Matrix6, Point2, Point3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::block_grid::BlockGridWatch;
use super::camera_chain::CameraChain;
use super::colour_registration::ColourRegistration;
use super::config::{DetectorMode, LuminanceCentroid};
use super::leds::{BgrView, Blob, ChromaStats, LedDetector, smallest_gap_px};
use super::matching::match_gated;
use super::measurement::{MarkerPoint, Measurement, TrackStatus};
use super::occluder::{Occluder, Silhouette};
use super::pose::from_rodrigues;
use super::pose::glsdc::{self, GlsdcSettings};
use super::pose::lhm::{self, LhmSettings};
use super::saliency::{Plane, Saliency};
use super::{CvContext, MarkerLayout, VisionConfig, VisionError};
use crate::calibration::CameraModel;
use crate::camera::{Frame, FrameCoding, PixelFormat};
use crate::receiver::viewing::nominal_cam_from_rcv;

/// The largest change of range, as a fraction of the last range, that a
/// pose tracked from fewer than `acquire_min_leds` LEDs may show. The last
/// pose is at most `hold_max_frames` (15, half a second at 30 frames/s)
/// old, and in the shipped scenarios the camera's range to the receiver
/// changes by at most about 0.6 m/s (the rig's and the loop's telemetry), so
/// the true step is under 0.3 m, 3.3 % at the 9 m docking range; 10 % leaves
/// room for the measurement's own noise and faster approaches.
const SPARSE_TRACK_MAX_RANGE_STEP: f64 = 0.10;

/// How far a blob reaches from its centroid, px: half its bounding box's
/// longer side.
fn blob_extent_px(b: &Blob) -> f64 {
    0.5 * f64::from(b.bbox.width.max(b.bbox.height))
}

/// `v` without its element `i`.
fn without<T: Copy>(v: &[T], i: usize) -> Vec<T> {
    v.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, x)| *x).collect()
}

/// An LED whose centroid lies farther from where the other LEDs' pose puts
/// it than χ² of this (two degrees of freedom: 1 in 10⁴ by chance) is
/// dropped (`Pipeline::left_out_suspect`)...
const LEFT_OUT_CHI2_GATE: f64 = 18.4;

/// ... if it is also this far off, px: below it the LED is worth more than
/// the bias it may carry.
const LEFT_OUT_GATE_MIN_PX: f64 = 0.5;

/// The least σ a centroid is taken to have in that test, px: that of a
/// position known to within one pixel, 1/√12. The detector's σ of a clean
/// LED (a few hundredths of a pixel) is its noise alone, not the bias a
/// sampled image leaves: with a floor of 0.1 px the test dropped the LEDs
/// of a renderer without antialiasing (each 0.3-0.5 px off) and its range
/// RMS went from 70.7 to 85.4 mm.
const LEFT_OUT_SIGMA_FLOOR_PX: f64 = 0.29;

/// The σ of a blob that touches an occluder's silhouette, per px of its
/// extent (its radius): a disc cut in half by a straight edge moves its
/// centroid 4r/3π = 0.42 r, a sliver left in view nearly r. Of 0.25,
/// 0.35, 0.5 and 0.7 measured on the corpus's boom conditions (before
/// [`CUT_AREA_PER_PEERS`] was added), 0.5 gave the smallest range RMS on
/// "all at once" with the boom known exactly (85.0 mm, the others
/// 93.5-120.3 mm) and 0.7 with it 5 cm off (106.3 mm against 112.5;
/// `docs/vision.md`, "The boom's shadow").
const CUT_SIGMA_PER_EXTENT: f64 = 0.5;

/// A blob beside the boom is taken as cut only if its area is under this
/// share of the median area of the blobs clear of the boom: an LED the
/// nozzle cuts shows less of itself than its neighbours at the same range,
/// one the silhouette merely comes near (a silhouette grown for what the
/// kinematics do not know) does not. Without the test, trusting every LED
/// beside a silhouette 5 cm wide of the boom less cost more than the cut
/// one did: on FlightGear's own frames of the boom cutting each LED in turn
/// the position error was 23.6 mm RMS not told, about 17 mm told without
/// the test, 10.1 mm with it; on the corpus's "all at once" told 5 cm off,
/// 112.5 mm without it, 67.9 mm with it (0.8 of the median: 71.3 mm;
/// `docs/vision.md`, "The boom's shadow").
const CUT_AREA_PER_PEERS: f64 = 0.9;

/// What the last frame looked like inside, for `--debug-dir`.
#[derive(Debug, Clone, Default)]
pub struct DebugView {
    pub saliency: Option<Plane>,
    pub roi: Option<Rect>,
    /// The region searched and the LED mask there.
    pub region: Rect,
    pub mask: Mat,
    pub blobs: Vec<Blob>,
    /// The LEDs reprojected with this frame's pose, distorted frame pixels.
    pub reprojected: Vec<Point2<f64>>,
    /// The colour test, and the chroma thresholds it used (why these pixels).
    pub detector: DetectorMode,
    pub chroma: ChromaStats,
    /// Whether the chroma and luminance centroids were averaged (a
    /// JPEG-coded frame, `[vision] luminance_centroid`).
    pub averaged: bool,
    /// Where the occluders the pipeline was told of hide LEDs.
    pub silhouettes: Vec<Silhouette>,
}

#[derive(Debug, Clone)]
enum Track {
    Searching {
        prior: Isometry3<f64>,
    },
    /// A first lock found in `frames` consecutive frames, not yet
    /// reported; `prior` is where acquisition restarts if it is not found
    /// again.
    Confirming {
        pose: Isometry3<f64>,
        frames: u32,
        prior: Isometry3<f64>,
    },
    Tracking {
        pose: Isometry3<f64>,
        held: u32,
        /// The last frame-to-frame change, when the last two frames were
        /// both measured (see [`Motion`]).
        motion: Option<Motion>,
    },
}

/// How the receiver moved from one measured frame to the next: the
/// translation's step in the camera frame. The next pose is predicted by
/// one more such step per frame (constant velocity, per frame, not per
/// second: a frame dropped on the way predicts one step short, no worse
/// than no prediction), its attitude the last one's. The attitude's step is
/// not extrapolated: a far receiver's attitude is the noisiest part of the
/// pose, and its step moved the prediction more than the receiver turns
/// (on one of the random mixtures it cost 41 mm of range RMS,
/// docs/vision.md, "Predicting the next frame").
#[derive(Debug, Clone, Copy)]
struct Motion {
    step_m: Vector3<f64>,
}

impl Motion {
    /// The change from `from` to `to`, if its range step is one the
    /// receiver can make in a frame (a larger one is a measurement's jump,
    /// not a motion to extrapolate).
    fn between(from: &Isometry3<f64>, to: &Isometry3<f64>) -> Option<Self> {
        within_range_step(from, to).then(|| Self { step_m: to.translation.vector - from.translation.vector })
    }

    /// `pose` carried one step ahead. Not more while a pose is held: the
    /// frames that fail are often those whose measurements were already
    /// poor, and a poor step carried over several frames runs away (on
    /// the corpus's "all at once" 94.6 % of the frames were tracked with
    /// a step per held frame, 99.4 % with one).
    fn ahead(&self, pose: &Isometry3<f64>) -> Isometry3<f64> {
        Isometry3::from_parts((pose.translation.vector + self.step_m).into(), pose.rotation)
    }
}

/// Which top-hat squares [`Pipeline::detect_and_solve`] may search with.
/// Only the small window round tracked LEDs is searched twice: on a
/// searching frame, the saliency region and the whole frame searched
/// twice cost 6.1 ms against 3.4 ms (release, receiver out of view;
/// `docs/vision.md`, "Halos wider than the gap").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Square {
    /// The square from the gap between the closest LEDs only.
    Gap,
    /// That square, then a wider one if it found too few blobs.
    WidenIfFew,
}

/// How a frame's LEDs are turned into a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SolveMode {
    /// From a rough prior, with the acquisition's seeds.
    Acquire,
    /// From the candidate first lock: tracked, from `acquire_min_leds` LEDs.
    Confirm,
    /// From the last pose, from `min_leds` LEDs.
    Track,
}

/// What [`Pipeline::refine`] may do in each mode.
#[derive(Debug, Clone, Copy)]
struct Rule {
    /// Fewer LEDs matched than this give no pose.
    min_leds: usize,
    /// Start GLSDC from LHM's pose (acquisition: the start is rough).
    use_lhm: bool,
    /// Drop an LED the others disagree with (`Pipeline::left_out_suspect`).
    /// Only while tracking: during acquisition and its confirmation a drop
    /// lowers the count of LEDs the lock is judged by (an earlier form of
    /// the test, applied in every mode, made the first lock of four of the
    /// corpus's mixtures come later; `docs/vision.md`).
    drop_disagreeing: bool,
}

impl Rule {
    fn acquire(min_leds: usize) -> Self {
        Self { min_leds, use_lhm: true, drop_disagreeing: false }
    }

    fn confirm(min_leds: usize) -> Self {
        Self { min_leds, use_lhm: false, drop_disagreeing: false }
    }

    fn track(min_leds: usize) -> Self {
        Self { min_leds, use_lhm: false, drop_disagreeing: true }
    }
}

/// A solved frame.
#[derive(Debug, Clone)]
struct Solved {
    pose: Isometry3<f64>,
    used: usize,
    rms_px: f64,
    covariance: Matrix6<f64>,
    iterations: usize,
    points: Vec<MarkerPoint>,
    /// Blobs trusted less as touching an occluder's silhouette.
    occluded: usize,
}

impl Solved {
    /// Whether this lock beats `other` (or there is none): more LEDs
    /// matched, then the smaller residual.
    fn outranks(&self, other: Option<&Solved>) -> bool {
        other.is_none_or(|b| (self.used, -self.rms_px) > (b.used, -b.rms_px))
    }
}

/// The vision pipeline: construct once, call [`Pipeline::process`] per frame.
pub struct Pipeline {
    cfg: VisionConfig,
    /// Raw frame pixels ↔ ideal pixels of the camera the pose is solved in.
    chain: CameraChain,
    layout: MarkerLayout,
    saliency: Saliency,
    leds: LedDetector,
    track: Track,
    glsdc: GlsdcSettings,
    lhm: LhmSettings,
    debug: DebugView,
    keep_debug: bool,
    /// With the debug images kept: the mask and thresholds of the search
    /// whose blobs were kept, when a later search of the same window (the
    /// wider square) was not; `None` when they are the detector's last.
    kept_search: Option<(Mat, ChromaStats)>,
    /// The best acquisition attempt of the current frame.
    report: AcquireReport,
    /// Poses `refine` rejected (residual too large), for the report.
    rejected: std::cell::Cell<AcquireReport>,
    /// `[vision] marker_detector` other than the LEDs: the marking tracker
    /// that measures every frame instead.
    shape: Option<super::shape_tracker::ShapeTracker>,
    /// Whether the stream's frames show a JPEG's block grid.
    grid: BlockGridWatch,
    /// `[vision] lateral_colour`: the copy of each frame in which the
    /// windows searched have their red and blue planes put back on the
    /// green one.
    colour: Option<ColourRegistration>,
    /// Whether the last frame's centroids were averaged by the `auto`
    /// choice, to log its changes.
    averaging: bool,
    /// What the caller says hides LEDs (the boom), in the measuring
    /// camera's frame, and this frame's silhouettes of it.
    occluders: Vec<Occluder>,
    silhouettes: Vec<Silhouette>,
}

/// The view the LEDs of `region` are measured in: with a lens's lateral
/// colour, the copy of the frame with `region` registered.
fn registered<'a>(
    colour: Option<&'a mut ColourRegistration>,
    frame: &Frame,
    region: Rect,
) -> Option<BgrView<'a>> {
    colour.map(|c| {
        c.register(frame, region);
        c.view()
    })
}

/// The best an acquisition got in one frame (see the module doc).
#[derive(Debug, Clone, Copy, Default)]
struct AcquireReport {
    matched: usize,
    rms_px: Option<f64>,
}

impl AcquireReport {
    fn note(&mut self, matched: usize, rms_px: Option<f64>) {
        self.matched = self.matched.max(matched);
        if let Some(r) = rms_px.filter(|r| r.is_finite()) {
            self.rms_px = Some(self.rms_px.map_or(r, |b| b.min(r)));
        }
    }
}

/// The default rough pose: the receiver 30 m ahead at the boom's 30° elevation.
#[must_use]
pub fn default_initial_pose() -> Isometry3<f64> {
    nominal_cam_from_rcv(30.0, 30f64.to_radians())
}

impl Pipeline {
    /// A pipeline for one camera and LED layout. `initial` overrides the
    /// config's `initial_pose` (e.g. from `--initial-pose`).
    pub fn new(
        cfg: &VisionConfig,
        model: &CameraModel,
        layout: MarkerLayout,
        initial: Option<Isometry3<f64>>,
    ) -> Result<Self, VisionError> {
        Self::with_chain(cfg, CameraChain::direct(model), layout, initial)
    }

    /// A pipeline whose frames come through `chain`: on the rig, a camera
    /// filming FlightGear's screen, poses measured in FlightGear's camera.
    pub fn with_chain(
        cfg: &VisionConfig,
        chain: CameraChain,
        layout: MarkerLayout,
        initial: Option<Isometry3<f64>>,
    ) -> Result<Self, VisionError> {
        layout.check().map_err(|message| VisionError::Markers { path: "marker layout".into(), message })?;
        let prior = initial
            .or_else(|| cfg.initial_pose.map(|p| from_rodrigues([p[0], p[1], p[2]], [p[3], p[4], p[5]])))
            .unwrap_or_else(default_initial_pose);
        let shape = if cfg.marker_detector.is_shape() {
            Some(super::shape_tracker::ShapeTracker::new(cfg, cfg.marker_detector, prior)?)
        } else {
            None
        };
        let p = chain.physical();
        let colour = ColourRegistration::new(cfg.lateral_colour, (p.cx, p.cy), p.width, p.height);
        Ok(Self {
            shape,
            grid: BlockGridWatch::default(),
            colour,
            averaging: false,
            occluders: Vec::new(),
            silhouettes: Vec::new(),
            cfg: cfg.clone(),
            chain,
            layout,
            saliency: Saliency::new(cfg.roi_threshold, cfg.roi_margin_px),
            leds: LedDetector::new(cfg)?,
            track: Track::Searching { prior },
            glsdc: GlsdcSettings { max_iterations: cfg.glsdc_max_iterations, tolerance: cfg.glsdc_tolerance },
            lhm: LhmSettings { max_iterations: cfg.lhm_max_iterations, tolerance: cfg.lhm_tolerance },
            debug: DebugView::default(),
            keep_debug: false,
            kept_search: None,
            report: AcquireReport::default(),
            rejected: std::cell::Cell::new(AcquireReport::default()),
        })
    }

    /// What hides LEDs from the next frames on, in the measuring camera's
    /// frame (the boom, from the tanker's kinematics); empty: nothing. A
    /// blob that touches an occluder's silhouette and is smaller than the
    /// blobs clear of it is trusted less in the pose (`vision::occluder`),
    /// and a first lock is taken from the blobs clear of them where there
    /// are enough, never on a pattern matched mostly on them.
    pub fn set_occluders(&mut self, occluders: &[Occluder]) {
        self.occluders.clear();
        self.occluders.extend_from_slice(occluders);
    }

    /// What the pipeline was last told hides LEDs.
    #[must_use]
    pub fn occluders(&self) -> &[Occluder] {
        &self.occluders
    }

    /// Keep the inner images of each frame for [`Pipeline::debug_view`].
    pub fn set_keep_debug(&mut self, keep: bool) {
        self.keep_debug = keep;
    }

    /// The last frame's inner images (empty unless `set_keep_debug(true)`).
    #[must_use]
    pub fn debug_view(&self) -> &DebugView {
        &self.debug
    }

    /// The camera chain the poses are measured through.
    #[must_use]
    pub fn chain(&self) -> &CameraChain {
        &self.chain
    }

    /// The LED layout in use.
    #[must_use]
    pub fn layout(&self) -> &MarkerLayout {
        &self.layout
    }

    /// Whether `frame` has the physical camera's size (any pixel format):
    /// the check `process` starts with, for callers that convert a frame
    /// before measuring it and would rather refuse it first.
    pub fn check_frame_size(&self, frame: &Frame) -> Result<(), VisionError> {
        let camera = self.chain.physical();
        if frame.width != camera.width || frame.height != camera.height {
            return Err(VisionError::FrameSize {
                seq: frame.seq,
                width: frame.width,
                height: frame.height,
                expected_width: camera.width,
                expected_height: camera.height,
            });
        }
        Ok(())
    }

    /// Measures one frame. A frame of the wrong size or format is an error
    /// for that frame only; the track state is left as it was.
    pub fn process(&mut self, frame: &Frame) -> Result<Measurement, VisionError> {
        self.check_frame_size(frame)?;
        if frame.format != PixelFormat::Bgr8 {
            return Err(VisionError::Format { seq: frame.seq, format: frame.format });
        }
        if let Some(shape) = self.shape.as_mut() {
            return shape.process(&self.chain, frame);
        }
        // The lateral colour's copy of the frame is lent to this frame's
        // searches and put back whatever they return.
        let mut colour = self.colour.take();
        if let Some(c) = colour.as_mut() {
            c.start(frame);
        }
        let measured = self.measure_leds(frame, colour.as_mut());
        self.colour = colour;
        measured
    }

    /// [`Self::process`] by the LEDs: `colour` registers the planes of the
    /// windows searched.
    fn measure_leds(
        &mut self,
        frame: &Frame,
        mut colour: Option<&mut ColourRegistration>,
    ) -> Result<Measurement, VisionError> {
        let (w, h) = (frame.width as usize, frame.height as usize);
        let view = BgrView { data: &frame.data, width: w, height: h };
        self.silhouettes = self.occluders.iter().filter_map(|o| o.silhouette(&self.chain)).collect();
        // The regions searched below may hold one another; the detector
        // measures a region's pixels once per frame.
        self.leds.new_frame();
        let whole = Rect::new(0, 0, w as i32, h as i32);
        // A source that decoded JPEG says so; other frames are looked at
        // for the codec's grid, when the choice depends on it.
        let by_frame = self.cfg.luminance_centroid == LuminanceCentroid::Auto
            && self.cfg.detector == DetectorMode::Chroma;
        let flagged = frame.coding == FrameCoding::Jpeg;
        let block_coded = flagged || (by_frame && self.grid.observe(&view));
        self.leds.set_block_coded(block_coded);
        // Only a choice the frames made is news; a forced setting is not.
        if by_frame && self.leds.averages_luminance() != self.averaging {
            self.averaging = !self.averaging;
            let why = if flagged { "decoded from JPEG" } else { "showing an 8x8 block grid" };
            if self.averaging {
                tracing::info!(frame = frame.seq, "frames {why}: LED centroids average chroma and luminance");
            } else {
                tracing::info!(frame = frame.seq, "frames no longer JPEG-coded: LED centroids from chroma");
            }
        }

        let (prior, mode) = match &self.track {
            Track::Searching { prior } => (*prior, SolveMode::Acquire),
            Track::Confirming { pose, .. } => (*pose, SolveMode::Confirm),
            // The LEDs are looked for where the receiver will be if it moves
            // as it did.
            Track::Tracking { pose, motion, .. } => {
                (motion.map_or(*pose, |m| m.ahead(pose)), SolveMode::Track)
            }
        };
        let tracking = mode != SolveMode::Acquire;
        // While tracking, the window around the predicted LEDs comes first,
        // and the saliency map is computed only if that window gives no pose
        // (or for the debug images): on the rig's 1292x964 frames the map is
        // most of a tracked frame's cost (docs/rig-procedure.md, "Where the
        // time goes").
        let mut result = (None, Vec::new());
        let window = tracking.then(|| self.predicted_window(&prior, whole)).flatten();
        let mut region = whole;
        let mut searched: Vec<Rect> = Vec::with_capacity(3);
        if let Some(win) = window {
            region = win;
            searched.push(win);
            let leds_view = registered(colour.as_deref_mut(), frame, win).unwrap_or(view);
            result = self.detect_and_solve(&leds_view, region, &prior, mode, Square::WidenIfFew)?;
        }
        let mut salient = None;
        if self.cfg.saliency_enabled && (result.0.is_none() || self.keep_debug) {
            let flat =
                Mat::new_rows_cols_with_data(h as i32, (3 * w) as i32, &frame.data[..]).stage("frame")?;
            let bgr = flat.reshape(3, h as i32).stage("frame")?;
            salient = Some(self.saliency.compute(&bgr)?);
        }
        let roi = salient.as_ref().and_then(|s| s.roi);
        let saliency_map = salient.filter(|_| self.keep_debug).map(|s| s.map);
        // No track, or the window lost it: the saliency ROI, then the whole
        // frame, each unless already searched. A first lock in the ROI that
        // matches fewer than all the LEDs, or all of them with a residual
        // over half of `max_rms_px`, is not taken on its own: the most
        // salient red thing in view need not be the receiver (on
        // FlightGear's pictures the ROI once held the tanker's own red
        // structure and not the receiver, and five of its seven blobs
        // matched five LEDs at twice the range); the whole frame is searched
        // too, and the lock that matches more LEDs, then with the smaller
        // residual, is taken.
        for next in [roi.unwrap_or(whole), whole] {
            if searched.contains(&next) {
                continue;
            }
            let partial = mode == SolveMode::Acquire
                && result.0.as_ref().is_some_and(|s| !self.explains_all(s, self.layout.len()));
            if result.0.is_some() && !partial {
                continue;
            }
            // The telemetry and the debug images describe the search whose
            // pose is kept: the earlier search's mask is taken before the
            // next one overwrites it.
            let earlier = match (&result.0, self.keep_debug) {
                (Some(_), true) => Some(self.shown_search()?),
                _ => None,
            };
            searched.push(next);
            let leds_view = registered(colour.as_deref_mut(), frame, next).unwrap_or(view);
            let (solved, blobs) = self.detect_and_solve(&leds_view, next, &prior, mode, Square::Gap)?;
            if result.0.is_none() || solved.as_ref().is_some_and(|s| s.outranks(result.0.as_ref())) {
                result = (solved, blobs);
                region = next;
            } else {
                self.kept_search = earlier;
            }
        }
        let (solved, blobs) = result;
        let report = std::mem::take(&mut self.report);

        if self.keep_debug {
            let (mask, chroma) = self.shown_search()?;
            self.debug = DebugView {
                saliency: saliency_map,
                roi,
                region,
                mask,
                reprojected: solved
                    .as_ref()
                    .map(|s| {
                        self.layout
                            .leds_m
                            .iter()
                            .filter_map(|p| self.chain.raw_from_cam(&(s.pose * p)))
                            .collect()
                    })
                    .unwrap_or_default(),
                blobs: blobs.clone(),
                averaged: self.leds.averages_luminance(),
                detector: self.leds.mode(),
                chroma,
                silhouettes: self.silhouettes.clone(),
            };
        }

        let base = Measurement {
            blobs: blobs.len(),
            roi,
            full_frame: region == whole,
            acquire_matched: report.matched,
            acquire_rms_px: report.rms_px,
            ..Measurement::lost(frame)
        };
        let confirm_frames = self.cfg.lock_confirm_frames;
        // The frames a lock found in this frame has been found in, this one included.
        let found_in = match self.track {
            Track::Confirming { frames, .. } => frames + 1,
            _ => 1,
        };
        Ok(match (solved, &mut self.track) {
            // A new first lock, or one more frame of it, short of the
            // frames it needs: not reported yet.
            (Some(s), Track::Searching { prior: before } | Track::Confirming { prior: before, .. })
                if found_in < confirm_frames =>
            {
                let frames = found_in;
                self.track = Track::Confirming { pose: s.pose, frames, prior: *before };
                Measurement {
                    acquire_matched: s.used,
                    acquire_rms_px: Some(s.rms_px),
                    confirming: frames,
                    hold_reason: Some(format!("first lock found in {frames} of {confirm_frames} frames")),
                    ..base
                }
            }
            // The candidate was not found again: search from where it
            // started, in this frame.
            (None, Track::Confirming { prior: before, frames, .. }) => {
                let frames = *frames;
                self.track = Track::Searching { prior: *before };
                let mut m = self.process(frame)?;
                if m.status == TrackStatus::Lost && m.confirming == 0 {
                    m.hold_reason = Some(format!(
                        "a first lock found in {frames} frame(s) was not found again in this one"
                    ));
                }
                m
            }
            (Some(s), track) => {
                let motion = match track {
                    Track::Tracking { pose: last, held: 0, .. } | Track::Confirming { pose: last, .. } => {
                        Motion::between(last, &s.pose)
                    }
                    _ => None,
                };
                self.track = Track::Tracking { pose: s.pose, held: 0, motion };
                Measurement {
                    status: TrackStatus::Tracking,
                    markers: s.used,
                    cam_from_rcv: Some(s.pose),
                    rms_px: s.rms_px,
                    covariance: Some(s.covariance),
                    iterations: s.iterations,
                    occluded: s.occluded,
                    marker_points: s.points,
                    ..base
                }
            }
            (None, Track::Tracking { pose, held, .. }) => {
                *held += 1;
                let hold_reason =
                    Some(format!("fewer than {} LEDs matched, or the pose was rejected", self.cfg.min_leds));
                if *held > self.cfg.hold_max_frames {
                    self.track = Track::Searching { prior };
                    Measurement { hold_reason, ..base }
                } else {
                    Measurement { status: TrackStatus::Held, cam_from_rcv: Some(*pose), hold_reason, ..base }
                }
            }
            (None, Track::Searching { .. }) => base,
        })
    }

    /// The box around the LEDs `pose` predicts in the raw frame, grown by
    /// the tracking gate and 8 px, inside the frame; `None` if no LED
    /// projects into it.
    fn predicted_window(&self, pose: &Isometry3<f64>, whole: Rect) -> Option<Rect> {
        let pred: Vec<Point2<f64>> =
            self.layout.leds_m.iter().filter_map(|p| self.chain.raw_from_cam(&(pose * p))).collect();
        if pred.is_empty() {
            return None;
        }
        let m = self.cfg.track_gate_px + 8.0;
        let fold =
            |f: fn(f64, f64) -> f64, init: f64, c: fn(&Point2<f64>) -> f64| pred.iter().map(c).fold(init, f);
        let x0 = (fold(f64::min, f64::INFINITY, |q| q.x) - m).floor().max(0.0);
        let y0 = (fold(f64::min, f64::INFINITY, |q| q.y) - m).floor().max(0.0);
        let x1 = (fold(f64::max, f64::NEG_INFINITY, |q| q.x) + m).ceil().min(f64::from(whole.width));
        let y1 = (fold(f64::max, f64::NEG_INFINITY, |q| q.y) + m).ceil().min(f64::from(whole.height));
        (x1 > x0 && y1 > y0).then(|| Rect::new(x0 as i32, y0 as i32, (x1 - x0) as i32, (y1 - y0) as i32))
    }

    /// Blobs in `region`, undistorted, and the pose from them.
    fn detect_and_solve(
        &mut self,
        view: &BgrView<'_>,
        region: Rect,
        prior: &Isometry3<f64>,
        mode: SolveMode,
        square: Square,
    ) -> Result<(Option<Solved>, Vec<Blob>), VisionError> {
        self.kept_search = None;
        self.leds.set_led_spacing_px(self.min_spacing_px(prior));
        let mut blobs = self.leds.detect(view, region)?;
        let mut solved = self.solve(&blobs, prior, mode);
        // On a JPEG frame, LEDs the codec left too faint for the detector's
        // first tier may still be found by their luminance
        // (`vision::faint_leds`): looked for only when the first tier's
        // blobs gave no pose from every LED, and taken if they give a
        // better one.
        if solved.as_ref().is_none_or(|s| s.used < self.layout.len()) {
            let faint = self.leds.detect_faint(view, &blobs)?;
            if !faint.is_empty() {
                let all = self.leds.merge_tiers(&blobs, faint);
                let with_faint = self.solve(&all, prior, mode);
                if with_faint.as_ref().is_some_and(|s| s.outranks(solved.as_ref())) {
                    (solved, blobs) = (with_faint, all);
                }
            }
        }
        // Fewer blobs than a first lock needs in the window round the
        // tracked LEDs: they may be over-exposed, their red halos wider than
        // the gap the top-hat's square assumes, which then takes them for
        // background. Searched once more with a wider square
        // (`LedDetector::widen_square`), taken if better; a window that
        // already holds enough LEDs is never searched twice. (The paper's
        // HSI test has no top-hat.)
        if square == Square::WidenIfFew
            && blobs.len() < self.cfg.acquire_min_leds
            && self.leds.mode() == DetectorMode::Chroma
        {
            // The debug images show the search whose blobs are kept.
            let first = if self.keep_debug { Some(self.last_search()?) } else { None };
            self.leds.widen_square();
            let wide = self.leds.detect(view, region)?;
            let with_wide = self.solve(&wide, prior, mode);
            if with_wide.as_ref().is_some_and(|s| s.outranks(solved.as_ref())) {
                return Ok((with_wide, wide));
            }
            self.kept_search = first;
        }
        Ok((solved, blobs))
    }

    /// The detector's mask and thresholds of its last search, for the debug
    /// images.
    fn last_search(&self) -> Result<(Mat, ChromaStats), VisionError> {
        Ok((self.leds.closed_mask().try_clone().stage("debug: mask")?, self.leds.chroma_stats()))
    }

    /// The mask and thresholds of the search whose blobs are kept so far,
    /// for the debug images: the one set aside in `kept_search`, else the
    /// detector's last.
    fn shown_search(&mut self) -> Result<(Mat, ChromaStats), VisionError> {
        match self.kept_search.take() {
            Some(kept) => Ok(kept),
            None => self.last_search(),
        }
    }

    /// The pose from `blobs` in `mode`, from `prior`.
    fn solve(&mut self, blobs: &[Blob], prior: &Isometry3<f64>, mode: SolveMode) -> Option<Solved> {
        if mode == SolveMode::Acquire && !self.silhouettes.is_empty() {
            return self.acquire_beside_boom(blobs, prior);
        }
        let (blobs, occluded) = if self.silhouettes.is_empty() {
            (Cow::Borrowed(blobs), 0)
        } else {
            let near: Vec<bool> = blobs.iter().map(|b| self.near_boom(b)).collect();
            self.distrust_occluded(blobs, &near)
        };
        self.solve_from(&blobs, prior, mode).map(|s| Solved { occluded, ..s })
    }

    /// Whether `b` touches an occluder's silhouette.
    fn near_boom(&self, b: &Blob) -> bool {
        self.silhouettes.iter().any(|s| s.touches(b.centroid_px, blob_extent_px(b)))
    }

    /// A first lock when told where the boom is: from all the blobs, the
    /// ones it may cut trusted less (near contact the nozzle cuts or hides
    /// some LEDs), but not on a pattern matched mostly on the boom; then,
    /// if that gave none, from the blobs clear of its silhouettes, when
    /// there are enough of them for a lock. The boom's own paint is the
    /// likeliest pattern of red blobs after the LEDs: on FlightGear's
    /// KC-135 the telescope's red and orange bands, blobs in a strip that
    /// the acquisition once matched as five of the seven LEDs at 31 m, three
    /// times the receiver's true range (docs/vision.md, "A first lock
    /// beside the boom"). In this order the common case costs one
    /// acquisition, as untold: the blobs clear of the boom first would cost
    /// a second one whenever the boom hides LEDs enough to leave too few of
    /// them clear (3.35 against 1.60 ms a re-acquisition, release, with
    /// three of the seven LEDs touching the boom).
    fn acquire_beside_boom(&mut self, blobs: &[Blob], prior: &Isometry3<f64>) -> Option<Solved> {
        let near: Vec<bool> = blobs.iter().map(|b| self.near_boom(b)).collect();
        if !near.contains(&true) {
            return self.solve_from(blobs, prior, SolveMode::Acquire);
        }
        let on_boom: Vec<Point2<f64>> = blobs
            .iter()
            .zip(&near)
            .filter(|&(_, &n)| n)
            .map(|(b, _)| self.chain.ideal_from_raw(b.centroid_px))
            .collect();
        let (distrusted, occluded) = self.distrust_occluded(blobs, &near);
        if let Some(s) = self.solve_from(&distrusted, prior, SolveMode::Acquire) {
            let matched_on_boom =
                s.points.iter().filter(|p| on_boom.iter().any(|q| (p.ideal_px - q).norm() < 1e-9)).count();
            if 2 * matched_on_boom <= s.used {
                return Some(Solved { occluded, ..s });
            }
        }
        let clear: Vec<Blob> =
            blobs.iter().zip(&near).filter(|&(_, &n)| !n).map(|(b, _)| b.clone()).collect();
        if clear.len() < self.cfg.acquire_min_leds {
            return None;
        }
        self.solve_from(&clear, prior, SolveMode::Acquire)
    }

    /// `blobs` with those the boom may cut trusted less, and how many they
    /// are: a blob that touches an occluder's silhouette and shows less of
    /// itself than the blobs clear of it (its area under
    /// [`CUT_AREA_PER_PEERS`] of their median; all that touch when none is
    /// clear). Such a blob's centroid is that of the part left in view: its
    /// σ is raised to [`CUT_SIGMA_PER_EXTENT`] of its extent (half its
    /// bounding box's longer side). Not dropped: near contact the boom
    /// hides one or two LEDs outright, and the pose of the four or five
    /// left trades range for tilt (on the corpus's "all at once", told the
    /// boom exactly and before the area test, range RMS 85.0 mm so; 95.7 mm
    /// with them dropped while five blobs remained, 131.1 mm and 97.5 %
    /// tracked dropped while the mode's minimum remained; `docs/vision.md`,
    /// "The boom's shadow"). `near`: whether each blob touches a
    /// silhouette ([`Self::near_boom`]), which the caller has at hand.
    fn distrust_occluded<'b>(&self, blobs: &'b [Blob], near: &[bool]) -> (Cow<'b, [Blob]>, usize) {
        // The blobs clear of every silhouette say how large an LED shows.
        let mut peers: Vec<u32> =
            blobs.iter().zip(near).filter(|&(_, &n)| !n).map(|(b, _)| b.area_px).collect();
        peers.sort_unstable();
        let peer_area = peers.get(peers.len() / 2).map(|&a| f64::from(a));
        let cut: Vec<bool> = blobs
            .iter()
            .zip(near)
            .map(|(b, &n)| n && peer_area.is_none_or(|m| f64::from(b.area_px) < CUT_AREA_PER_PEERS * m))
            .collect();
        let occluded = cut.iter().filter(|&&c| c).count();
        if occluded == 0 {
            return (Cow::Borrowed(blobs), 0);
        }
        let distrusted = blobs
            .iter()
            .zip(&cut)
            .map(|(b, &c)| {
                let sigma_px =
                    if c { b.sigma_px.max(CUT_SIGMA_PER_EXTENT * blob_extent_px(b)) } else { b.sigma_px };
                Blob { sigma_px, ..b.clone() }
            })
            .collect();
        (Cow::Owned(distrusted), occluded)
    }

    /// [`Self::solve`] from every blob of `blobs`.
    fn solve_from(&mut self, blobs: &[Blob], prior: &Isometry3<f64>, mode: SolveMode) -> Option<Solved> {
        let points: Vec<Point2<f64>> =
            blobs.iter().map(|b| self.chain.ideal_from_raw(b.centroid_px)).collect();
        let weights: Vec<f64> = blobs
            .iter()
            .map(|b| {
                let sigma = b.sigma_px * self.chain.scale_at(b.centroid_px);
                1.0 / (sigma * sigma)
            })
            .collect();
        match mode {
            SolveMode::Track => self
                .refine(prior, &points, &weights, self.cfg.track_gate_px, Rule::track(self.cfg.min_leds))
                .filter(|s| self.plausible_step(prior, s)),
            SolveMode::Confirm => self
                .refine(
                    prior,
                    &points,
                    &weights,
                    self.cfg.track_gate_px,
                    Rule::confirm(self.cfg.acquire_min_leds),
                )
                .filter(|s| within_range_step(prior, &s.pose)),
            SolveMode::Acquire => {
                self.rejected.set(AcquireReport::default());
                let (solved, mut report) = self.acquire(prior, &points, &weights);
                let seen = self.rejected.get();
                report.note(seen.matched, seen.rms_px);
                self.report.note(report.matched, report.rms_px);
                solved
            }
        }
    }

    /// Whether a tracked pose from fewer LEDs than a lock needs is one the
    /// receiver can have reached from the last pose: its range within
    /// [`SPARSE_TRACK_MAX_RANGE_STEP`] of the last one. Four nearly coplanar
    /// LEDs fit a second pose that trades range for tilt with a small
    /// residual (seen on the rig at low frame rates: 4 LEDs matched, the
    /// range 18 % short, 11 px from the true LEDs); five or more do not.
    fn plausible_step(&self, last: &Isometry3<f64>, s: &Solved) -> bool {
        if s.used >= self.cfg.acquire_min_leds {
            return true;
        }
        within_range_step(last, &s.pose)
    }

    /// Undistorted predicted pixels of every LED.
    fn predict(&self, pose: &Isometry3<f64>) -> Vec<Option<Point2<f64>>> {
        self.layout.leds_m.iter().map(|p| self.chain.pinhole().project(&(pose * p))).collect()
    }

    /// Match → pose → drop residual outliers → pose, from `start`.
    fn refine(
        &self,
        start: &Isometry3<f64>,
        points: &[Point2<f64>],
        weights: &[f64],
        gate_px: f64,
        rule: Rule,
    ) -> Option<Solved> {
        let Rule { min_leds, use_lhm, drop_disagreeing } = rule;
        let matches = match_gated(&self.predict(start), points, gate_px);
        let mut pairs: Vec<(usize, usize)> =
            matches.iter().enumerate().filter_map(|(led, m)| m.map(|b| (led, b))).collect();
        let mut start = *start;
        if use_lhm && pairs.len() >= min_leds {
            let (obj, img, _) = self.gather(&pairs, points, weights);
            if let Ok(e) = lhm::solve(self.chain.pinhole(), &obj, &img, Some(&start.rotation), &self.lhm) {
                start = e.cam_from_rcv;
            }
        }
        // At most two LEDs are dropped: a frame that needs a third dropped
        // gives no pose. Letting the passes run on until `min_leds` remain
        // tracked more frames of two random mixtures (94.7 → 100 %, 94.9 →
        // 96.6 %) but passed worse poses on (one mixture's worst error 325 →
        // 525 mm): a frame that far off is better held.
        for _ in 0..3 {
            if pairs.len() < min_leds {
                return None;
            }
            let (obj, img, w) = self.gather(&pairs, points, weights);
            let r = glsdc::solve(self.chain.pinhole(), &obj, &img, &w, &start, &self.glsdc).ok()?;
            let pose = r.estimate.cam_from_rcv;
            // Residual gate: drop the worst LED beyond it and solve again.
            let worst = pairs
                .iter()
                .enumerate()
                .map(|(i, &(led, b))| {
                    let res = self
                        .chain
                        .pinhole()
                        .project(&(pose * self.layout.leds_m[led]))
                        .map_or(f64::INFINITY, |q| (q - points[b]).norm());
                    (i, res)
                })
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let outlier = match worst {
                Some((i, res)) if res > self.cfg.residual_gate_px => Some(i),
                _ if drop_disagreeing && pairs.len() > min_leds => {
                    self.left_out_suspect(&obj, &img, &w, &pose)
                }
                _ => None,
            };
            match outlier {
                Some(i) => {
                    pairs.remove(i);
                    start = pose;
                }
                _ => {
                    if r.estimate.rms_px > self.cfg.max_rms_px {
                        let mut seen = self.rejected.get();
                        seen.note(pairs.len(), Some(r.estimate.rms_px));
                        self.rejected.set(seen);
                        return None;
                    }
                    return Some(Solved {
                        pose,
                        used: pairs.len(),
                        rms_px: r.estimate.rms_px,
                        covariance: r.covariance,
                        iterations: r.estimate.iterations,
                        points: pairs
                            .iter()
                            .map(|&(led, b)| MarkerPoint {
                                model_m: self.layout.leds_m[led],
                                ideal_px: points[b],
                            })
                            .collect(),
                        occluded: 0,
                    });
                }
            }
        }
        None
    }

    /// The LED the others disagree with, if any (`docs/vision.md`, "An LED
    /// the others disagree with"). Each LED in turn is left out, the pose
    /// solved from the rest (from `pose`), and the LED's centroid compared
    /// with where that pose puts it: χ² of the difference against the
    /// centroid's σ (at least [`LEFT_OUT_SIGMA_FLOOR_PX`]) and the pose's
    /// own uncertainty there (its covariance carried to the pixel). The
    /// LED of the largest χ² is dropped if χ² exceeds [`LEFT_OUT_CHI2_GATE`]
    /// and it is more than [`LEFT_OUT_GATE_MIN_PX`] off. With five or six
    /// LEDs the pose has few more equations than unknowns and bends towards
    /// a centroid that is off (an LED half hidden by the boom, whose
    /// centroid moves off its centre while its profile still looks clean),
    /// so its residual in the pose that used it stays well inside
    /// `residual_gate_px`; the pose of the others does not bend towards it,
    /// and where four LEDs leave that pose loose (range traded for tilt) its
    /// covariance says so.
    fn left_out_suspect(
        &self,
        obj: &[Point3<f64>],
        img: &[Point2<f64>],
        w: &[f64],
        pose: &Isometry3<f64>,
    ) -> Option<usize> {
        let k = self.chain.pinhole();
        let floor = LEFT_OUT_SIGMA_FLOOR_PX * LEFT_OUT_SIGMA_FLOOR_PX;
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..obj.len() {
            let (o, m, ww) = (without(obj, i), without(img, i), without(w, i));
            let Ok(r) = glsdc::solve(k, &o, &m, &ww, pose, &self.glsdc) else { continue };
            let Some((q, pose_cov)) = glsdc::predict_pixel(k, &r, &obj[i]) else { continue };
            let cov = pose_cov + Matrix2::identity() * (1.0 / w[i] + floor);
            let e = img[i] - q;
            let Some(inv) = cov.try_inverse() else { continue };
            let chi2 = e.dot(&(inv * e));
            if e.norm() > LEFT_OUT_GATE_MIN_PX
                && chi2 > LEFT_OUT_CHI2_GATE
                && worst.is_none_or(|(_, c)| chi2 > c)
            {
                worst = Some((i, chi2));
            }
        }
        worst.map(|(i, _)| i)
    }

    fn gather(
        &self,
        pairs: &[(usize, usize)],
        points: &[Point2<f64>],
        weights: &[f64],
    ) -> (Vec<Point3<f64>>, Vec<Point2<f64>>, Vec<f64>) {
        let obj = pairs.iter().map(|&(led, _)| self.layout.leds_m[led]).collect();
        let img = pairs.iter().map(|&(_, b)| points[b]).collect();
        let w = pairs.iter().map(|&(_, b)| weights[b]).collect();
        (obj, img, w)
    }

    /// First lock from a rough prior (see the module doc).
    fn acquire(
        &self,
        prior: &Isometry3<f64>,
        points: &[Point2<f64>],
        weights: &[f64],
    ) -> (Option<Solved>, AcquireReport) {
        let mut report = AcquireReport::default();
        if points.len() < self.cfg.acquire_min_leds {
            return (None, report);
        }
        let t = prior.translation.vector;
        // First the prior moved onto the blobs: shifted so the predicted
        // centre of the LEDs falls on the blobs' median and its range scaled
        // so the predicted spread matches theirs. That seed is usually
        // within the gate at once, which makes the first lock cheap; then the
        // prior as given, then shifted only.
        let seeds: Vec<Vector3<f64>> = match self.prior_on_blobs(prior, points) {
            Some((shifted, fitted)) => vec![fitted, t, shifted],
            None => vec![t],
        };
        let mut best: Option<Solved> = None;
        for seed in &seeds {
            let Some(s) = self.acquire_from(seed, prior, points, weights, &mut report) else {
                continue;
            };
            let complete = self.explains_all(&s, points.len());
            if s.outranks(best.as_ref()) {
                best = Some(s);
            }
            if complete {
                break;
            }
        }
        (best, report)
    }

    /// A lock that matched every LED, or every blob, with a residual well
    /// inside the limit: no other seed can do better, so the search stops.
    fn explains_all(&self, s: &Solved, blobs: usize) -> bool {
        s.used >= self.layout.len().min(blobs) && s.rms_px < 0.5 * self.cfg.max_rms_px
    }

    /// The prior's translation shifted sideways so the predicted centre of
    /// the LEDs lands on the blobs' median, and that shifted translation with
    /// its range also scaled by the ratio of the predicted LEDs' median
    /// distance from their centre to the blobs' (clamped to 0.8-1.25, the
    /// prior's range tolerance). `None` without a prediction.
    fn prior_on_blobs(
        &self,
        prior: &Isometry3<f64>,
        points: &[Point2<f64>],
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let t = prior.translation.vector;
        let pred: Vec<Point2<f64>> = self.predict(prior).into_iter().flatten().collect();
        if pred.is_empty() || points.is_empty() || t.z <= 0.0 {
            return None;
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let c_pred = Point2::new(
            median(pred.iter().map(|p| p.x).collect()),
            median(pred.iter().map(|p| p.y).collect()),
        );
        let c_blobs = Point2::new(
            median(points.iter().map(|p| p.x).collect()),
            median(points.iter().map(|p| p.y).collect()),
        );
        let k = self.chain.pinhole();
        let shifted =
            t + Vector3::new((c_blobs.x - c_pred.x) / k.fx * t.z, (c_blobs.y - c_pred.y) / k.fy * t.z, 0.0);
        let r_pred = median(pred.iter().map(|p| (p - c_pred).norm()).collect());
        let r_blobs = median(points.iter().map(|p| (p - c_blobs).norm()).collect());
        if r_pred <= 0.0 || r_blobs <= 0.0 {
            return Some((shifted, shifted));
        }
        // Range scales as 1/size; the shift scales with range about the
        // camera, so scale the whole translation. The scale stays within the
        // prior's own tolerance (its range up to 25 % off): a wider one let
        // a cluster of blobs elsewhere in the frame (FlightGear still
        // drawing its models in, a rig run) pull the first lock to twice the
        // range, 300 px from the LEDs.
        let scale = (r_pred / r_blobs).clamp(0.8, 1.25);
        Some((shifted, shifted * scale))
    }

    /// The seeds around translation `t` and the prior's attitude: the one
    /// that matches the most LEDs with the smallest residual, if it matches
    /// at least `acquire_min_leds`.
    fn acquire_from(
        &self,
        t: &Vector3<f64>,
        prior: &Isometry3<f64>,
        points: &[Point2<f64>],
        weights: &[f64],
        report: &mut AcquireReport,
    ) -> Option<Solved> {
        let axis = nalgebra::Unit::new_normalize(if t.norm() > 1e-9 { *t } else { Vector3::z() });
        let mut best: Option<Solved> = None;
        for scale in [1.0, 0.8, 1.25] {
            for roll_deg in [0.0f64, 10.0, -10.0, 20.0, -20.0] {
                let roll = UnitQuaternion::from_axis_angle(&axis, roll_deg.to_radians());
                let mut pose = Isometry3::from_parts((t * scale).into(), roll * prior.rotation);
                let size = self.image_size_px(&pose);
                let mut gate = (self.cfg.acquire_gate_fraction * size).max(self.cfg.track_gate_px);
                report.note(match_gated(&self.predict(&pose), points, gate).iter().flatten().count(), None);
                let mut found = None;
                for _ in 0..8 {
                    let Some(s) = self.refine(&pose, points, weights, gate, Rule::acquire(self.cfg.min_leds))
                    else {
                        break;
                    };
                    report.note(s.used, Some(s.rms_px));
                    pose = s.pose;
                    let at_track_gate = gate <= self.cfg.track_gate_px;
                    gate = (gate * 0.5).max(self.cfg.track_gate_px);
                    if at_track_gate {
                        found = Some(s);
                        break;
                    }
                }
                if let Some(s) = found
                    && s.used >= self.cfg.acquire_min_leds
                    && s.outranks(best.as_ref())
                {
                    let done = self.explains_all(&s, points.len());
                    best = Some(s);
                    if done {
                        return best;
                    }
                }
            }
        }
        best
    }

    /// The smallest distance between two predicted LEDs in the raw frame
    /// the detector works on, pixels (on the rig the frame's pixels are not
    /// the measuring camera's: the chain's scale lies between them).
    fn min_spacing_px(&self, pose: &Isometry3<f64>) -> Option<f64> {
        let pred: Vec<Point2<f64>> =
            self.layout.leds_m.iter().filter_map(|p| self.chain.raw_from_cam(&(pose * p))).collect();
        smallest_gap_px(&pred)
    }

    /// The largest distance between two predicted LEDs, pixels.
    fn image_size_px(&self, pose: &Isometry3<f64>) -> f64 {
        let pred: Vec<Point2<f64>> = self.predict(pose).into_iter().flatten().collect();
        let mut d: f64 = 0.0;
        for a in &pred {
            for b in &pred {
                d = d.max((a - b).norm());
            }
        }
        d
    }
}

/// Whether `pose`'s range is within [`SPARSE_TRACK_MAX_RANGE_STEP`] of `last`'s.
fn within_range_step(last: &Isometry3<f64>, pose: &Isometry3<f64>) -> bool {
    let (r_last_m, r_m) = (last.translation.vector.norm(), pose.translation.vector.norm());
    (r_m - r_last_m).abs() <= SPARSE_TRACK_MAX_RANGE_STEP * r_last_m
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;

    use super::*;
    use crate::calibration::Pinhole;
    use crate::control::noise::Gaussian;

    /// The corpus's camera tracking the receiver at 11 m with LEDs 0 and 1
    /// hidden (the boom near contact): five LEDs, each centroid `offsets_px`
    /// off its projection, with σ `sigmas_px`; what `refine` makes of them
    /// under `rule`, and the range error of its pose, m.
    fn refine_five(offsets_px: &[[f64; 2]; 5], sigmas_px: &[f64; 5], rule: Rule) -> (usize, f64) {
        let model = CameraModel::from_hfov(700, 540, 41.0);
        let pipe = Pipeline::with_chain(
            &VisionConfig::default(),
            CameraChain::direct(&model),
            MarkerLayout::default(),
            None,
        )
        .unwrap();
        let truth = nominal_cam_from_rcv(11.0, 0.15);
        let k = Pinhole::of(&model);
        let points: Vec<Point2<f64>> = pipe.layout.leds_m[2..]
            .iter()
            .zip(offsets_px)
            .map(|(p, o)| k.project(&(truth * p)).unwrap() + Vector2::new(o[0], o[1]))
            .collect();
        let weights: Vec<f64> = sigmas_px.iter().map(|s| 1.0 / (s * s)).collect();
        let s = pipe.refine(&truth, &points, &weights, 12.0, rule).unwrap();
        (s.used, (s.pose.translation.vector - truth.translation.vector).norm())
    }

    /// Measured on the corpus's mixtures: a white core half hidden by the
    /// nozzle had its centroid 1-2 px off with σ 0.3-0.5 px while the
    /// others were within 0.1 px. Here one LED is 2 px off with σ 0.3 px:
    /// the track drops it; the confirmation, which keeps every LED, shows
    /// what it would cost.
    #[test]
    fn an_led_the_others_disagree_with_is_dropped_while_tracking() {
        let mut offsets = [[0.02, -0.01], [-0.03, 0.02], [0.01, 0.03], [-0.02, -0.02], [0.03, 0.0]];
        offsets[0] = [-2.0, 0.05];
        let sigmas = [0.3, 0.05, 0.05, 0.05, 0.05];
        let (kept, kept_err_m) = refine_five(&offsets, &sigmas, Rule::confirm(4));
        let (used, err_m) = refine_five(&offsets, &sigmas, Rule::track(4));
        // Measured: 26.4 mm with it, 2.3 mm without.
        assert_eq!(kept, 5);
        assert!(kept_err_m > 0.02, "with the LED kept: {kept_err_m} m");
        assert_eq!(used, 4, "the LED 2 px off is dropped");
        assert!(err_m < 0.005, "without it: {err_m} m");
    }

    /// Centroids scattered as JPEG or a Bayer mosaic scatter them, each
    /// within what its σ says, are all kept: the test drops an LED only
    /// where it is far beyond its own σ and the pose's.
    #[test]
    fn leds_scattered_within_their_sigma_are_all_kept() {
        let mut g = Gaussian::new(7);
        let mut dropped = 0;
        for trial in 0..200 {
            let sigma = if trial % 2 == 0 { 0.5 } else { 0.1 };
            let offsets: [[f64; 2]; 5] =
                std::array::from_fn(|_| [sigma * g.standard(), sigma * g.standard()]);
            let (used, _) = refine_five(&offsets, &[sigma; 5], Rule::track(4));
            dropped += 5 - used;
        }
        assert_eq!(dropped, 0, "LEDs dropped in 200 frames of honest scatter");
    }

    /// A blob of `area_px` at `at` (raw px of a direct chain).
    fn blob_at(at: Point2<f64>, area_px: u32) -> Blob {
        Blob {
            centroid_px: at,
            binary_centroid_px: at,
            sigma_px: 0.1,
            area_px,
            bbox: Rect::new(at.x as i32 - 3, at.y as i32 - 3, 7, 7),
            signal: 1000.0,
            source: super::super::leds::CentroidSource::Chroma,
        }
    }

    /// Some of the receiver's LEDs at 12 m (the rest out of view), and a
    /// decoy of the whole pattern (the boom's paint standing in for it)
    /// that fits the seven LEDs at 31 m exactly, inside the silhouette of a
    /// boom told to the pipeline. With six LEDs in view the first lock must
    /// be the receiver's; with four, too few for a lock, there must be none,
    /// where untold the same blobs lock on the decoy.
    #[test]
    fn a_first_lock_is_not_taken_on_a_pattern_on_the_boom() {
        let model = CameraModel::from_hfov(700, 540, 41.0);
        let mut pipe = Pipeline::with_chain(
            &VisionConfig::default(),
            CameraChain::direct(&model),
            MarkerLayout::default(),
            None,
        )
        .unwrap();
        let k = Pinhole::of(&model);
        let truth = nominal_cam_from_rcv(12.0, 0.15);
        // The decoy up and to the right of the receiver, as the telescope
        // is in FlightGear's view.
        let decoy = Isometry3::from_parts(
            (nominal_cam_from_rcv(31.0, 0.15).translation.vector + Vector3::new(4.0, -3.0, 0.0)).into(),
            truth.rotation,
        );
        let project = |pose: &Isometry3<f64>| -> Vec<Point2<f64>> {
            pipe.layout.leds_m.iter().map(|p| k.project(&(pose * p)).unwrap()).collect()
        };
        let (leds, decoys) = (project(&truth), project(&decoy));
        // `shown` LED blobs with a tenth of a pixel of scatter; the decoy's exact.
        let blobs_with = |shown: usize| -> Vec<Blob> {
            let scatter = |i: usize| Vector2::new(0.1 * ((i % 3) as f64 - 1.0), 0.1 * ((i % 2) as f64));
            let mut blobs: Vec<Blob> =
                leds.iter().enumerate().skip(7 - shown).map(|(i, p)| blob_at(p + scatter(i), 40)).collect();
            blobs.extend(decoys.iter().map(|p| blob_at(*p, 12)));
            blobs
        };
        // A boom 5 m from the camera whose axis runs through the decoy.
        let centre = decoy * Point3::origin();
        let dir = centre.coords.normalize() * 5.0;
        let across = Vector3::new(0.3, -0.2, 0.0);
        let boom =
            Occluder { a_cam: Point3::from(dir - across), b_cam: Point3::from(dir + across), radius_m: 0.2 };
        let silhouette = boom.silhouette(&pipe.chain).unwrap();
        assert!(decoys.iter().all(|p| silhouette.clearance_px(*p) < 0.0), "the decoy is not on the boom");
        assert!(leds.iter().all(|p| silhouette.clearance_px(*p) > 10.0), "an LED is on the boom");
        // The last tracked pose, as after a frozen picture: 17 m.
        let prior = nominal_cam_from_rcv(17.0, 0.15);
        let range_of = |s: Option<Solved>| s.map(|s| s.pose.translation.vector.norm());

        let (six, four) = (blobs_with(6), blobs_with(4));
        let untold_four = range_of(pipe.solve(&four, &prior, SolveMode::Acquire));
        pipe.silhouettes = vec![silhouette];
        let told_six = range_of(pipe.solve(&six, &prior, SolveMode::Acquire));
        let told_four = range_of(pipe.solve(&four, &prior, SolveMode::Acquire));
        let true_range = truth.translation.vector.norm();
        let decoy_range = decoy.translation.vector.norm();
        assert!(
            told_six.is_some_and(|r| (r - true_range).abs() < 0.05),
            "{told_six:?}, true {true_range:.2} m"
        );
        assert!(untold_four.is_some_and(|r| (r - decoy_range).abs() < 0.05), "{untold_four:?}");
        assert_eq!(told_four, None);
    }
}
