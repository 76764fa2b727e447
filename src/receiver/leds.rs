//! Where the receiver carries its seven red LEDs, in the receiver marker
//! frame (metres; x right wing, y forward, z up, origin at the receptacle on
//! the fuselage's top surface). The vision's `MarkerLayout` starts from
//! these unless the config names others; the renderers draw them.

/// The shipped seven-LED layout (`config/markers.csv` holds the same
/// numbers): LEDs on the curved top of the nose around the receptacle, about
/// 1.9 m from front to back and 1.2 m across. The height `z` follows the
/// fuselage (radius 0.8 m, z = -x²/1.6), so the constellation is not planar,
/// which GLSDC's depth estimate needs; the asymmetric spacing makes every
/// in-plane rotation of it distinguishable.
pub const DEFAULT_LEDS_M: [[f64; 3]; 7] = [
    [0.00, 0.90, 0.00],
    [0.45, 0.55, -0.13],
    [0.62, -0.15, -0.24],
    [0.30, -0.85, -0.06],
    [-0.35, -1.00, -0.08],
    [-0.60, -0.20, -0.22],
    [-0.50, 0.40, -0.16],
];
