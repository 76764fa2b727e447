//! Whether FlightGear's picture still follows the scene it is sent.
//!
//! On FlightGear's view (its own window, or the rig's camera filming its
//! screen) the daemon knows the scene the picture should show: the relative
//! pose it sent. A FlightGear that stops drawing leaves its last picture on
//! the screen, and the vision goes on measuring it, "tracking" with every
//! LED, a pose that no longer moves while the scene does. Flown on, such a
//! measurement sends the tanker after a receiver that is not where it
//! looks (docs/rig-procedure.md, "A still picture", has a run where it did).
//!
//! The test is of stillness, not of accuracy, so that the rig still flies
//! on the vision's own errors (which are what it is there to measure): the
//! picture is taken as still when, since the measured receptacle last moved
//! by more than [`MEASURED_STILL_M`] (or [`MEASURED_STILL_PER_RANGE`] of
//! its range, whichever is larger), the receptacle sent has moved more than
//! [`SENT_MOVED_M`]. A healthy picture moves with the scene (the vision's
//! position error is centimetres where these are decimetres); a frozen one
//! moves only with the camera's noise. It stops being still when the
//! measured receptacle has caught up at least [`CATCH_UP_SHARE`] of the way
//! the receptacle sent has gone since: FlightGear's first picture after it
//! draws again can be the old one shifted by centimetres (its catch-up),
//! which is not yet the scene.

use nalgebra::Vector3;

/// How far the measured receptacle may move and the picture still count
/// as still, m: over the jitter of a pose measured on one picture filmed
/// again and again (1-2 cm at 17 m through the rig's emulated camera).
pub const MEASURED_STILL_M: f64 = 0.05;

/// The same as a share of the range (0.3 %: 9 cm at 30 m), where the
/// range jitter of a far receptacle outgrows [`MEASURED_STILL_M`].
pub const MEASURED_STILL_PER_RANGE: f64 = 0.003;

/// How far the receptacle sent must have moved meanwhile, m: ten times
/// [`MEASURED_STILL_M`], and several times the worst position error the
/// vision is held to (15 cm), so a picture that moves however poorly
/// measured is never taken as still.
pub const SENT_MOVED_M: f64 = 0.5;

/// How much of the way the receptacle sent has gone since the picture
/// stood still the measured one must have caught up for the picture to
/// move again: half. Seen on the rig's chain (FlightGear stopped for 2 s):
/// the first picture after it went on moved the measured receptacle 5 cm
/// while the one sent had gone 2.0 m, and was flown on at 13 % off the
/// range until the scene's own picture lost the track.
pub const CATCH_UP_SHARE: f64 = 0.5;

/// The measured and sent receptacle when the measured one last moved.
#[derive(Debug, Clone, Copy)]
struct Anchor {
    t_s: f64,
    measured_m: Vector3<f64>,
    sent_m: Vector3<f64>,
}

/// A still picture, as first found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillPicture {
    /// How long the measured receptacle has not moved, s.
    pub for_s: f64,
    /// How far the receptacle sent has moved meanwhile, m.
    pub sent_moved_m: f64,
    /// How far the measured one has, m.
    pub measured_moved_m: f64,
}

/// What one measurement changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Change {
    None,
    /// The picture has just been found still.
    Stopped(StillPicture),
    /// A still picture moves again, after this long, s.
    Moves {
        still_for_s: f64,
    },
}

/// The watch: fed every tracked frame's measured and sent receptacle.
#[derive(Debug, Default)]
pub struct StillPictureWatch {
    anchor: Option<Anchor>,
    still_since_s: Option<f64>,
    /// Frames measured on a still picture.
    pub frames_still: u64,
}

impl StillPictureWatch {
    /// Whether the picture is now taken as still.
    #[must_use]
    pub fn is_still(&self) -> bool {
        self.still_since_s.is_some()
    }

    /// One tracked frame: `t_s` the world time it shows, `measured_m` and
    /// `sent_m` the receptacle in the camera frame as measured and as sent.
    pub fn observe(&mut self, t_s: f64, measured_m: Vector3<f64>, sent_m: Vector3<f64>) -> Change {
        let Some(a) = self.anchor else {
            self.anchor = Some(Anchor { t_s, measured_m, sent_m });
            return Change::None;
        };
        let measured_moved_m = (measured_m - a.measured_m).norm();
        let sent_moved_m = (sent_m - a.sent_m).norm();
        let still_m = MEASURED_STILL_M.max(MEASURED_STILL_PER_RANGE * measured_m.norm());
        if let Some(since) = self.still_since_s {
            if measured_moved_m > still_m.max(CATCH_UP_SHARE * sent_moved_m) {
                self.anchor = Some(Anchor { t_s, measured_m, sent_m });
                self.still_since_s = None;
                return Change::Moves { still_for_s: t_s - since };
            }
            self.frames_still += 1;
            return Change::None;
        }
        if measured_moved_m > still_m {
            self.anchor = Some(Anchor { t_s, measured_m, sent_m });
            return Change::None;
        }
        if sent_moved_m > SENT_MOVED_M {
            self.still_since_s = Some(a.t_s);
            self.frames_still += 1;
            return Change::Stopped(StillPicture { for_s: t_s - a.t_s, sent_moved_m, measured_moved_m });
        }
        Change::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A receptacle 17 m ahead closing at `v` m/s, measured with a
    /// centimetre of alternating jitter.
    fn at(t_s: f64, v: f64) -> Vector3<f64> {
        Vector3::new(0.2, -1.0, 17.0 - v * t_s)
    }

    fn jitter(i: usize) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, if i.is_multiple_of(2) { 0.01 } else { -0.01 })
    }

    #[test]
    fn a_picture_that_moves_with_the_scene_is_never_still() {
        let mut w = StillPictureWatch::default();
        for i in 0..250 {
            let t = i as f64 * 0.04;
            // Measured 12 cm off the scene and lagging, but moving with it.
            let sent = at(t, 0.8);
            let measured = at(t - 0.1, 0.8) + Vector3::new(0.12, 0.0, 0.0) + jitter(i);
            assert_eq!(w.observe(t, measured, sent), Change::None, "frame {i}");
        }
        assert_eq!(w.frames_still, 0);
    }

    #[test]
    fn a_still_scene_is_not_a_still_picture() {
        let mut w = StillPictureWatch::default();
        for i in 0..250 {
            let t = i as f64 * 0.04;
            assert_eq!(w.observe(t, at(0.0, 0.0) + jitter(i), at(0.0, 0.0)), Change::None);
        }
        assert!(!w.is_still());
    }

    #[test]
    fn a_frozen_picture_is_found_once_and_lets_go_when_it_moves() {
        let mut w = StillPictureWatch::default();
        let v = 0.8;
        let mut found = None;
        for i in 0..100 {
            let t = i as f64 * 0.04;
            // Frozen from t = 1 s: the measurement keeps the pose of then.
            let measured = at(t.min(1.0), v) + jitter(i);
            match w.observe(t, measured, at(t, v)) {
                Change::Stopped(s) => {
                    assert!(found.is_none(), "found twice");
                    found = Some((t, s));
                }
                Change::Moves { .. } => panic!("moved while frozen"),
                Change::None => {}
            }
        }
        let (t, s) = found.expect("never found still");
        // 0.5 m at 0.8 m/s: 0.63 s after the freeze, to a frame.
        assert!((t - 1.0 - 0.625).abs() < 0.05, "found at {t}");
        assert!(s.sent_moved_m > SENT_MOVED_M && s.measured_moved_m < MEASURED_STILL_M, "{s:?}");
        assert!(w.is_still());
        // The first picture after it draws again: the old one shifted 6 cm
        // (FlightGear's catch-up), still not the scene.
        assert_eq!(w.observe(3.96, at(1.0, v) + Vector3::new(0.06, 0.0, 0.0), at(3.96, v)), Change::None);
        assert!(w.is_still());
        let still_frames = w.frames_still;
        assert!(still_frames > 40, "{still_frames}");
        // It draws again: the measurement jumps to the scene.
        let t = 4.0;
        match w.observe(t, at(t, v), at(t, v)) {
            Change::Moves { still_for_s } => assert!((still_for_s - 3.0).abs() < 0.05, "{still_for_s}"),
            c => panic!("{c:?}"),
        }
        assert!(!w.is_still());
        assert_eq!(w.frames_still, still_frames);
    }

    #[test]
    fn a_far_receptacle_may_jitter_more() {
        let mut w = StillPictureWatch::default();
        let far = Vector3::new(0.0, 0.0, 30.0);
        // 7 cm of range jitter at 30 m is within 0.3 % of it: still.
        for i in 0..60_u32 {
            let t = i as f64 * 0.04;
            let measured = far + Vector3::new(0.0, 0.0, if i.is_multiple_of(2) { 0.035 } else { -0.035 });
            let sent = far - Vector3::new(0.0, 0.0, 0.8 * t);
            if let Change::Stopped(_) = w.observe(t, measured, sent) {
                return;
            }
        }
        panic!("a frozen far picture was not found");
    }
}
