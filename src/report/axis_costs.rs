//! What each imaging condition costs inside a mixture: the mixture flown
//! again with one of its conditions taken out.
//!
//! A random mixture ([`super::mixtures`]) that misses the corpus bounds
//! says that something in it is too much for the vision, not what. The
//! corpus's single conditions each meet the bounds alone (JPEG 50 and
//! "all at once" apart), so the question for a mixture is which of its
//! conditions, on top of the others, carries the error. Taking out one at
//! a time and scoring again answers it as far as one condition dominates;
//! when no single removal brings the mixture within the bounds the
//! conditions add up, which the table shows as well (`docs/vision.md`,
//! "What each condition costs in a mixture").

use super::scorecard::Condition;
use crate::synthetic::appearance::LedProfile;
use crate::synthetic::camera::Scene;

/// One axis of the appearance model a mixture draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// A glow or a white core in a red halo, instead of the drawn disc.
    Profile,
    /// Exposure and gain away from 1.
    Exposure,
    WhiteBalance,
    /// The colour crosstalk of a monitor or a sensor's filters.
    Crosstalk,
    Defocus,
    MotionBlur,
    /// The Bayer mosaic and its demosaicing.
    Bayer,
    Jpeg,
    /// Overcast, terrain or clouds behind the receiver instead of clear sky.
    Background,
    /// An LED on the receptacle's white paint.
    Paint,
    /// The boom's nozzle over the receptacle.
    Boom,
    /// The red beacon and the sun glint.
    Distractors,
    /// Sensor noise above the corpus's 2 DN.
    Noise,
}

impl Axis {
    /// Every axis, in the order the mixtures name them.
    pub const ALL: [Axis; 13] = [
        Axis::Profile,
        Axis::Exposure,
        Axis::WhiteBalance,
        Axis::Crosstalk,
        Axis::Defocus,
        Axis::MotionBlur,
        Axis::Bayer,
        Axis::Jpeg,
        Axis::Background,
        Axis::Paint,
        Axis::Boom,
        Axis::Distractors,
        Axis::Noise,
    ];

    /// A short name, for the table's header.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Axis::Profile => "profile",
            Axis::Exposure => "exposure",
            Axis::WhiteBalance => "white balance",
            Axis::Crosstalk => "crosstalk",
            Axis::Defocus => "defocus",
            Axis::MotionBlur => "motion blur",
            Axis::Bayer => "bayer",
            Axis::Jpeg => "jpeg",
            Axis::Background => "background",
            Axis::Paint => "paint",
            Axis::Boom => "boom",
            Axis::Distractors => "distractors",
            Axis::Noise => "noise",
        }
    }
}

/// White balance within this of 1 on both gains counts as none: the
/// mixtures draw 0.85-1.25 and 0.8-1.3, and the corpus's warm and cool
/// conditions are 20 % off.
const WHITE_BALANCE_NONE: f64 = 0.05;

/// The corpus's sensor noise, DN ([`Scene::default`]); a mixture's noise
/// above it is taken out by setting it back to this.
fn corpus_noise_dn() -> f64 {
    Scene::default().noise_sigma_dn
}

/// `c` with `axis` set to what the corpus's plain disc condition has, or
/// `None` when `c` already has it so (nothing to take out).
#[must_use]
pub fn without(c: &Condition, axis: Axis) -> Option<Condition> {
    let mut out = c.clone();
    let s = &mut out.scene;
    let a = &mut s.appearance;
    let present = match axis {
        Axis::Profile => {
            let p = a.led_profile != LedProfile::Disc;
            a.led_profile = LedProfile::Disc;
            p
        }
        Axis::Exposure => {
            let p = a.exposure != 1.0 || a.gain != 1.0;
            (a.exposure, a.gain) = (1.0, 1.0);
            p
        }
        Axis::WhiteBalance => {
            let [r, _, b] = a.white_balance;
            let p = (r - 1.0).abs() > WHITE_BALANCE_NONE || (b - 1.0).abs() > WHITE_BALANCE_NONE;
            a.white_balance = [1.0, 1.0, 1.0];
            p
        }
        Axis::Crosstalk => std::mem::replace(&mut a.crosstalk, 0.0) > 0.0,
        Axis::Defocus => std::mem::replace(&mut a.defocus_sigma_px, 0.0) > 0.0,
        Axis::MotionBlur => std::mem::replace(&mut a.motion_blur_px, 0.0) > 0.0,
        Axis::Bayer => std::mem::replace(&mut a.bayer, false),
        Axis::Jpeg => a.jpeg_quality.take().is_some(),
        Axis::Background => {
            let p = a.background != crate::synthetic::appearance::Background::Sky;
            a.background = crate::synthetic::appearance::Background::Sky;
            p
        }
        Axis::Paint => a.paint_to_led.take().is_some(),
        Axis::Boom => std::mem::replace(&mut a.boom_occlusion, false),
        Axis::Distractors => {
            let p = s.red_beacon || s.sun_glint_px.is_some();
            s.red_beacon = false;
            s.sun_glint_px = None;
            p
        }
        Axis::Noise => {
            let p = s.noise_sigma_dn > corpus_noise_dn();
            s.noise_sigma_dn = s.noise_sigma_dn.min(corpus_noise_dn());
            p
        }
    };
    present.then(|| {
        out.name = format!("{} without {}", c.name, axis.name());
        out
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::mixtures::mixture;

    #[test]
    fn taking_out_an_axis_changes_that_axis_only() {
        for k in 0..12 {
            let c = mixture(1, k);
            for axis in Axis::ALL {
                let Some(w) = without(&c, axis) else { continue };
                assert!(w.name.ends_with(axis.name()), "{}", w.name);
                // Taking the same axis out again finds nothing left.
                assert!(without(&w, axis).is_none(), "{} twice", w.name);
                // Every other axis is as it was.
                for other in Axis::ALL.into_iter().filter(|&o| o != axis) {
                    assert_eq!(
                        without(&c, other).is_some(),
                        without(&w, other).is_some(),
                        "{}: {} changed",
                        w.name,
                        other.name()
                    );
                }
                assert_eq!(w.camera.width, c.camera.width);
            }
        }
    }

    #[test]
    fn the_plain_disc_has_nothing_to_take_out() {
        let c = Condition {
            name: "disc".into(),
            scene: Scene::default(),
            camera: crate::report::scorecard::camera_model(),
        };
        assert!(Axis::ALL.iter().all(|&a| without(&c, a).is_none()));
    }

    #[test]
    fn a_mixture_names_the_axes_it_can_lose() {
        // Mixture 1.8 of the README's table: a white core in a red halo,
        // dark with gain, crosstalk, defocus, Bayer, clouds, paint and
        // 3.2 DN of noise, and no motion blur, JPEG, boom or distractors.
        let c = mixture(1, 8);
        let present: Vec<&str> =
            Axis::ALL.into_iter().filter(|&a| without(&c, a).is_some()).map(Axis::name).collect();
        assert!(c.name.contains("core+halo") && c.name.contains("clouds"), "{}", c.name);
        for a in ["profile", "exposure", "crosstalk", "defocus", "bayer", "background", "paint", "noise"] {
            assert!(present.contains(&a), "{a} missing from {present:?}");
        }
        for a in ["motion blur", "jpeg", "boom", "distractors"] {
            assert!(!present.contains(&a), "{a} in {present:?}");
        }
    }
}
