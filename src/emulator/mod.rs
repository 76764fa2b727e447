//! The rig's camera, emulated: a GigE Vision camera filming the monitor on
//! which FlightGear draws, for a rig with no hardware (`aar-hil
//! screen-camera`), and the pattern window the screen calibration films
//! (`aar-hil show-pattern`). `docs/rig-procedure.md` walks through its use.
//!
//! - [`scene`]: planes before the camera (the monitor, a chessboard), the
//!   camera's stand-off, the rays of the sensor's pixels, the true homography.
//! - [`render`]: image formation: perspective, lens distortion, defocus,
//!   exposure and gain, shot and read noise, the RGGB mosaic.
//! - [`noise`]: the sensor's unit-normal deviates, drawn from a bank made once.
//! - [`screen`]: [`screen::ScreenCamera`], the pure API: a screen image in,
//!   the camera's Bayer frame out, with the true H and camera model.
//! - [`chessboard_target`]: a printed board at varied poses for the intrinsic calibration.
//! - [`settings`]: the emulator's settings file.
//! - [`slot`]: the latest mosaic, handed to the fake camera's thread.
//! - [`gige`]: the FFI edge: libaravis's fake GigE Vision camera with our fill callback.
//! - [`serve`]: the render loop behind `aar-hil screen-camera`.
//! - [`pattern_window`]: the calibration pattern full screen on an X display.

pub mod chessboard_target;
pub mod gige;
pub mod noise;
pub mod pattern_window;
pub mod render;
pub mod scene;
pub mod screen;
pub mod serve;
pub mod settings;
pub mod slot;
