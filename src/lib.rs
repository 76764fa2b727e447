//! # aar-hil
//!
//! The bridge daemon of a vision-based autonomous aerial refuelling (AAR)
//! hardware-in-the-loop rig, after Duan & Zhang, "Visual Measurement in
//! Simulation Environment for Vision-Based UAV Autonomous Aerial Refueling",
//! IEEE TIM 64(9), 2015.
//!
//! A GigE Vision camera films the FlightGear scene; the daemon measures the
//! receiver's pose from seven red LEDs around its receptacle, closes the
//! stationkeeping and boom loops, and drives FlightGear with UDP multiplayer
//! packets. Data flows one way:
//!
//! ```text
//! frame source ─▶ vision ─▶ control ─▶ world ─▶ flightgear sender ─UDP─▶ fgfs
//! ```
//!
//! ## Layout
//! - [`camera`]: `Frame`, the `FrameSource` trait every source implements, and the sources:
//!   the Aravis GigE camera, replay of image folders and MCAP recordings, FlightGear's window.
//! - [`synthetic`]: the software-rendered tanker camera and its appearance model.
//! - [`calibration`]: camera model and files, chessboard calibration, undistortion, screen homography.
//! - [`config`]: the typed config tree, validated once at load.
//! - [`geometry`]: WGS84/ECEF and aircraft attitude in FlightGear's convention.
//! - [`receiver`]: what the receiver shows the camera: its LEDs, its painted marking, the nominal view.
//! - [`world`]: the world snapshot (tanker, receiver, boom) every stage reads.
//! - [`control`]: turbulence, boom, stationkeeping, the docking scenario, one run to its end.
//! - [`montecarlo`]: campaigns of runs in parallel over the whole config, in shards that merge.
//! - [`flightgear`]: the MP wire format, the property table and the sender task.
//! - [`daemon`]: the closed loop (source, vision, control, FlightGear) that `sim` and `run` drive.
//! - [`emulator`]: the rig's camera emulated over GigE Vision, filming an X display (`screen-camera`, `show-pattern`).
//! - [`notify`]: systemd readiness, watchdog and status (sd_notify protocol).
//! - [`run_dir`]: a new, time-named directory for each run of a service.
//! - [`telemetry`], [`report`]: per-frame records as CSV, and PNG plots of them; the
//!   marker detectors compared in the loop (`aar-hil compare`).
//! - [`shutdown`]: SIGINT/SIGTERM as a cancellation token; [`stage`]: the contract every
//!   stage thread keeps (spawned named, stopped by that token, joined through its handle).
//! - [`json_line`]: how the commands' one-line JSON summaries round their figures.
//! - [`replay`]: `aar-hil replay`: the vision pipeline over recorded footage, to telemetry CSV.
//! - [`batch`]: the digital simulation in simulated time, the vision pipeline in the loop
//!   (`montecarlo --vision pipeline`).
//! - [`vision`]: frame to pose: Itti saliency, LED segmentation (chroma, or the paper's HSI),
//!   Munkres matching, GLSDC/LHM; `camera_chain` maps pixels through the screen a rig films;
//!   the paper's other marker detectors on the painted receptacle marking (SIFT/ORB, a snake).

pub mod batch;
pub mod calibration;
pub mod camera;
pub mod config;
pub mod control;
pub mod daemon;
pub mod emulator;
pub mod flightgear;
pub mod geometry;
pub mod json_line;
pub mod live;
pub mod montecarlo;
pub mod notify;
pub mod receiver;
pub mod replay;
pub mod report;
pub mod run_dir;
pub mod shutdown;
pub mod stage;
pub mod synthetic;
pub mod telemetry;
pub mod validate;
pub mod vision;
pub mod world;
