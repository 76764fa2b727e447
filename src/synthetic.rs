//! The simulated camera: what the tanker camera would see of the simulated
//! world, drawn in software. It needs the vision's geometry (the LED layout,
//! the receptacle marking, the pinhole) to draw the scene, and the camera's
//! frame type to hand it on, so it stands above both; the vision never
//! imports it.
//!
//! - [`camera`]: the rendered tanker camera (scene, LEDs, distractors, noise, distortion).
//! - [`appearance`]: how a real camera images it (LED profiles, backgrounds, blur, Bayer, white balance, JPEG).
//! - [`hot_sites`]: a sensor's hot photosites, a fixed pattern the models plant.
//! - [`noise_bank`]: the sensor noise read from deviates made once (the batch simulation's).
//! - [`world_view`]: the synthetic camera following the simulated world's truth, as a frame source.

pub mod appearance;
pub mod camera;
pub mod hot_sites;
pub mod noise_bank;
pub mod world_view;
