//! What the receiver aircraft shows the tanker's camera, in the receiver
//! marker frame: the LEDs around its receptacle, the white marking painted
//! there, and the nominal viewing geometry. The vision measures against
//! these and the renderers draw them, so they sit below both.
//!
//! - [`leds`]: the shipped seven-LED layout.
//! - [`marking`]: the painted receptacle marking the shape detectors track.
//! - [`viewing`]: the nominal camera-from-receiver pose behind the boom.

pub mod leds;
pub mod marking;
pub mod viewing;
