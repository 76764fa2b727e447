//! The tanker as FlightGear draws it for the rig: Debian's KC-135 model with
//! its boom moved by the boom state the daemon sends (the tanker's generic
//! MP floats, `flightgear/README.md`), so that the boom in FlightGear's view
//! is where the simulation has it.
//!
//! The stock `Models/Geometry/KC135/KC135.xml` draws the boom fixed in trail.
//! This wrapper loads the same geometry (`KC135.ac`) and adds three
//! animations to its boom objects, outermost first, because FlightGear
//! applies the first-listed animation of an object outermost (checked live:
//! with a translate listed before a rotate, the telescope slid along the
//! unrotated boom axis):
//!
//! 1. azimuth: rotate about the vertical through the pivot, by `float[1]`;
//! 2. elevation: rotate about the lateral axis through the pivot, by
//!    `float[0]` less the model's drawn trail elevation;
//! 3. extension: translate the telescope tube along the drawn boom axis by
//!    `float[2]`.
//!
//! Rotations are right-handed about the given axis in FlightGear's model
//! frame (x aft, y right, z up): +z moves the tip right, +y moves it down,
//! matching the simulation's azimuth (positive right) and elevation
//! (positive below the horizontal). Checked live: commanded poses put the
//! drawn tip within a few pixels of where the simulated tip projects.
//!
//! The drawing can only follow the simulation if both have the same boom:
//! the config's pivot and retracted length must be the model's (measured
//! from `KC135.ac`, below); [`TankerScene::for_boom`] refuses otherwise.

use nalgebra::{Point3, Vector3};

use crate::control::boom::{BoomConfig, BoomGeometry, BoomPose};
use crate::control::measurement::CameraMount;
use crate::vision::occluder::Occluder;

/// The KC-135 geometry Debian's FlightGear data ships (FG_ROOT-relative).
pub const KC135_AC: &str = "Models/Geometry/KC135/KC135.ac";
/// The aircraft directory's name; the MP model path is
/// `Aircraft/<this>/Models/<this>.xml`.
pub const AIRCRAFT_NAME: &str = "aar-tanker";
/// The boom's objects in `KC135.ac`: the boom tube, the telescope and the
/// ruddervators.
pub const BOOM_OBJECTS: [&str; 3] = ["cylinder", "tube", "leftfin"];
/// The telescope (the object the extension moves).
pub const TELESCOPE_OBJECT: &str = "tube";

/// The boom pivot in the tanker body frame (x forward, y right, z down), m:
/// the forward end of the `cylinder` object's axis in `KC135.ac`
/// (flightgear-data 2020.3.16; AC (14.941, −0.288, −0.029), a least-squares
/// line through its 108 vertices).
pub const MODEL_PIVOT_BODY_M: [f64; 3] = [-14.941, 0.029, 0.288];
/// The drawn boom's elevation below the horizontal, degrees: the slopes of
/// the `cylinder` (35.31°) and `tube` (35.80°) axes in `KC135.ac`, which
/// are collinear to 5 mm.
pub const MODEL_TRAIL_ELEVATION_DEG: f64 = 35.5;
/// Pivot to the nozzle end of the retracted telescope, m (`KC135.ac`: the
/// `tube` object's aft end, AC (22.612, −5.746)). The simulated l1.
pub const MODEL_RETRACTED_LENGTH_M: f64 = 9.414;
/// The boom tube (`cylinder` in `KC135.ac`): from the pivot aft along the
/// axis, m, and its radius, m (the median distance of its 108 vertices from
/// their least-squares axis, 0.229 m; its fairing at the pivot reaches
/// 0.435 m, beyond the view of the receptacle).
pub const MODEL_BOOM_TUBE_LENGTH_M: f64 = 7.06;
pub const MODEL_BOOM_TUBE_RADIUS_M: f64 = 0.23;
/// The telescope (`tube`): its length, m, and radius, m (the farthest of
/// its 48 vertices from its axis, 0.093 m; the median 0.069 m).
pub const MODEL_TELESCOPE_LENGTH_M: f64 = 2.84;
pub const MODEL_TELESCOPE_RADIUS_M: f64 = 0.093;
/// What the drawn boom's silhouette is grown by, m: FlightGear draws the
/// boom state sent its window's latency before the frame (over its 0.12 s
/// the boom's docking rates, 1.4°/s at the 95th percentile in the loop's
/// telemetry, move the nozzle about 3 cm across its axis, the extension
/// 4 cm along it), and the ruddervators are not modelled.
pub const BOOM_SHADOW_MARGIN_M: f64 = 0.05;

/// How far the config's boom may be from the model's, m.
pub const GEOMETRY_TOLERANCE_M: f64 = 0.05;

/// Why the tanker model cannot follow this config.
#[derive(Debug, thiserror::Error)]
pub enum TankerSceneError {
    #[error(
        "control.boom.{key} = {config} but FlightGear's KC-135 boom has {model} \
         (Models/Geometry/KC135/KC135.ac): the drawn boom would not be the simulated one"
    )]
    Geometry { key: &'static str, config: String, model: String },
}

/// The boom FlightGear draws for `pose`, as the tanker camera on `mount`
/// sees it: the boom tube and the telescope (extended by the pose's
/// extension), each grown by [`BOOM_SHADOW_MARGIN_M`]. What the vision is
/// told hides LEDs on frames of FlightGear's view (`vision::occluder`).
#[must_use]
pub fn boom_occluders(pose: &BoomPose, geometry: &BoomGeometry, mount: &CameraMount) -> [Occluder; 2] {
    let axis = BoomGeometry::axis(pose.elevation_rad, pose.azimuth_rad);
    let along = |s_m: f64| Point3::from(mount.to_cam(&(geometry.pivot_m + axis * s_m)));
    let tip_s_m = geometry.l1_m + pose.extension_m;
    [
        Occluder {
            a_cam: along(0.0),
            b_cam: along(MODEL_BOOM_TUBE_LENGTH_M),
            radius_m: MODEL_BOOM_TUBE_RADIUS_M + BOOM_SHADOW_MARGIN_M,
        },
        Occluder {
            a_cam: along(tip_s_m - MODEL_TELESCOPE_LENGTH_M),
            b_cam: along(tip_s_m),
            radius_m: MODEL_TELESCOPE_RADIUS_M + BOOM_SHADOW_MARGIN_M,
        },
    ]
}

/// The tanker wrapper model for a config.
#[derive(Debug, Clone)]
pub struct TankerScene {
    // Only `for_boom` makes one: the drawn boom is the model's, so there
    // is nothing to choose once the config has been checked against it.
    _checked: (),
}

impl TankerScene {
    /// The scene of a `[control.boom]` whose geometry is the KC-135 model's.
    pub fn for_boom(boom: &BoomConfig) -> Result<Self, TankerSceneError> {
        let pivot = Vector3::from(boom.pivot_in_tanker_m);
        let model = Vector3::from(MODEL_PIVOT_BODY_M);
        if (pivot - model).norm() > GEOMETRY_TOLERANCE_M {
            return Err(TankerSceneError::Geometry {
                key: "pivot_in_tanker_m",
                config: format!("{:?}", boom.pivot_in_tanker_m),
                model: format!("{MODEL_PIVOT_BODY_M:?}"),
            });
        }
        if (boom.retracted_length_m - MODEL_RETRACTED_LENGTH_M).abs() > GEOMETRY_TOLERANCE_M {
            return Err(TankerSceneError::Geometry {
                key: "retracted_length_m",
                config: format!("{}", boom.retracted_length_m),
                model: format!("{MODEL_RETRACTED_LENGTH_M}"),
            });
        }
        Ok(Self { _checked: () })
    }

    /// The MP model path FlightGear loads for this scene.
    #[must_use]
    pub fn model_path() -> String {
        format!("Aircraft/{AIRCRAFT_NAME}/Models/{AIRCRAFT_NAME}.xml")
    }

    /// The files of the aircraft directory, relative to it, with their text.
    #[must_use]
    pub fn files(&self) -> Vec<(std::path::PathBuf, String)> {
        let models = std::path::Path::new(AIRCRAFT_NAME).join("Models");
        vec![(models.join(format!("{AIRCRAFT_NAME}.xml")), self.model_xml())]
    }

    /// The model XML.
    #[must_use]
    pub fn model_xml(&self) -> String {
        // Body (fwd, right, down) → model (aft, right, up).
        let p = Vector3::from(MODEL_PIVOT_BODY_M);
        let centre =
            format!("<center><x-m>{:.3}</x-m><y-m>{:.3}</y-m><z-m>{:.3}</z-m></center>", -p.x, p.y, -p.z);
        let (s, c) = MODEL_TRAIL_ELEVATION_DEG.to_radians().sin_cos();
        let objects: String =
            BOOM_OBJECTS.iter().map(|o| format!("\n    <object-name>{o}</object-name>")).collect();
        format!(
            r#"<?xml version="1.0"?>
<!-- Generated by `aar-hil fg-scene` (src/flightgear/tanker_scene.rs); do not
     edit by hand. The KC-135 with its boom at the state the daemon sends:
     sim/multiplay/generic/float[0] elevation (deg below the horizontal),
     float[1] azimuth (deg, right positive), float[2] extension (m). -->
<PropertyList>
  <path>{KC135_AC}</path>
  <multiplay>
    <refuel>
      <type>boom</type>
    </refuel>
  </multiplay>
  <animation>
    <type>rotate</type>{objects}
    <property>sim/multiplay/generic/float[1]</property>
    <factor>1</factor>
    {centre}
    <axis><x>0</x><y>0</y><z>1</z></axis>
  </animation>
  <animation>
    <type>rotate</type>{objects}
    <property>sim/multiplay/generic/float[0]</property>
    <factor>1</factor>
    <offset-deg>{offset:.2}</offset-deg>
    {centre}
    <axis><x>0</x><y>1</y><z>0</z></axis>
  </animation>
  <animation>
    <type>translate</type>
    <object-name>{TELESCOPE_OBJECT}</object-name>
    <property>sim/multiplay/generic/float[2]</property>
    <factor>1</factor>
    <axis><x>{c:.5}</x><y>0</y><z>{minus_s:.5}</z></axis>
  </animation>
</PropertyList>
"#,
            offset = -MODEL_TRAIL_ELEVATION_DEG,
            minus_s = -s,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::boom::{BoomGeometry, BoomPose};
    use nalgebra::{Rotation3, Unit};

    /// The animations applied to the drawn retracted tip, in the order the
    /// XML gives them (first outermost), put it where the simulation puts
    /// the tip.
    #[test]
    fn the_drawn_tip_is_the_simulated_tip() {
        let pivot_body = Vector3::from(MODEL_PIVOT_BODY_M);
        let to_model = |b: Vector3<f64>| Vector3::new(-b.x, b.y, -b.z);
        let sim = BoomGeometry { pivot_m: pivot_body, l1_m: MODEL_RETRACTED_LENGTH_M };
        let (s, c) = MODEL_TRAIL_ELEVATION_DEG.to_radians().sin_cos();
        let drawn_axis = Vector3::new(c, 0.0, -s); // model frame, aft and down
        for (el, az, ext) in [(35.5, 0.0, 0.0), (25.0, -8.0, 4.0), (31.0, 6.0, 5.3), (40.0, 10.0, 1.8)] {
            let pose = BoomPose {
                elevation_rad: f64::to_radians(el),
                azimuth_rad: f64::to_radians(az),
                extension_m: ext,
            };
            let r_az = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::z()), az.to_radians());
            let r_el = Rotation3::from_axis_angle(
                &Unit::new_normalize(Vector3::y()),
                (el - MODEL_TRAIL_ELEVATION_DEG).to_radians(),
            );
            let tip_from_pivot = r_az * (r_el * (MODEL_RETRACTED_LENGTH_M * drawn_axis + ext * drawn_axis));
            let drawn = to_model(pivot_body) + tip_from_pivot;
            let simulated = to_model(sim.tip_m(&pose));
            assert!((drawn - simulated).norm() < 1e-9, "{el} {az} {ext}: {drawn} vs {simulated}");
        }
    }

    /// The telescope's silhouette ends at the nozzle the simulation
    /// extends, and the boom reaches into the shipped camera's view from
    /// above, nearer than the nozzle.
    #[test]
    fn the_boom_the_camera_is_told_of_ends_at_the_nozzle() {
        let geometry =
            BoomGeometry { pivot_m: Vector3::from(MODEL_PIVOT_BODY_M), l1_m: MODEL_RETRACTED_LENGTH_M };
        let mount = CameraMount::new(&crate::control::measurement::CameraMountConfig {
            position_in_tanker_m: [-16.5, 0.0, 2.2],
            boresight_azimuth_deg: 180.0,
            boresight_depression_deg: 30.0,
        });
        let pose = BoomPose { elevation_rad: 30f64.to_radians(), azimuth_rad: 0.02, extension_m: 4.0 };
        let [tube, telescope] = boom_occluders(&pose, &geometry, &mount);
        let nozzle = mount.to_cam(&geometry.tip_m(&pose));
        assert!((telescope.b_cam.coords - nozzle).norm() < 1e-9);
        assert!(((telescope.b_cam - telescope.a_cam).norm() - MODEL_TELESCOPE_LENGTH_M).abs() < 1e-9);
        assert!(tube.a_cam.z < tube.b_cam.z && tube.b_cam.z < telescope.b_cam.z, "{tube:?} {telescope:?}");
        assert!(tube.radius_m > telescope.radius_m);
    }

    #[test]
    fn xml_lists_azimuth_then_elevation_then_extension() {
        let xml = TankerScene { _checked: () }.model_xml();
        let at = |s: &str| xml.find(s).unwrap_or_else(|| panic!("{s} missing"));
        let slot = |i: u32| at(&format!("<property>sim/multiplay/generic/float[{i}]</property>"));
        assert!(slot(1) < slot(0) && slot(0) < slot(2));
        assert!(xml.contains("<center><x-m>14.941</x-m><y-m>0.029</y-m><z-m>-0.288</z-m></center>"));
        assert!(xml.contains("<offset-deg>-35.50</offset-deg>"));
        assert!(xml.contains(&format!("<path>{KC135_AC}</path>")));
    }
}
