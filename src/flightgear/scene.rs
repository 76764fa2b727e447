//! The receiver as FlightGear draws it for the rig: Debian's F-16 model with
//! the seven red LEDs and the white receptacle marking added, at the positions
//! of the configured LED layout (one source of truth: these files are
//! generated from the config, and a test checks the committed copy agrees).
//!
//! Output is an aircraft directory FlightGear finds through `--fg-aircraft`:
//!
//! ```text
//! aar-receiver/Models/aar-receiver.xml   wraps AI/Aircraft/f16/Models/f-16.xml
//! aar-receiver/Models/markers.ac         LEDs and receptacle (AC3D text)
//! ```
//!
//! Frames. The LED layout is in the receiver *marker* frame (x right wing,
//! y forward, z up, origin at the receptacle); the receptacle sits at
//! `receptacle_body_m` in the receiver *body* frame (x forward, y right,
//! z down); FlightGear's model frame is x aft, y right, z up. AC3D files are
//! y-up: FlightGear's loader maps AC (x, y, z) to model (x, −z, y)
//! (OpenSceneGraph's AC3D reader turns y-up into z-up), so we write
//! model (x, y, z) as AC (x, z, −y).
//!
//! Materials are emissive (AC3D `emis`) so the LEDs and the marking keep
//! their colour whatever the sun does, as real LEDs and a retro-reflective
//! marking would against the sky.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::vision::MarkerLayout;

/// The F-16 model Debian's FlightGear data ships (FG_ROOT-relative).
pub const F16_MODEL: &str = "AI/Aircraft/f16/Models/f-16.xml";
/// LED sphere radius, m. Checked live (tests/fg_scene_live.rs): at
/// config/fg-loop.toml's 18 m start range the camera looks 18° down onto the
/// spine, which foreshortens the layout's fore-aft spacing to about a third,
/// and 0.12 m LEDs (12 px discs through the nominal 41°, 700 px camera,
/// f = 936 px) merged in pairs; 0.07 m gives 7 px discs (about 38 px, well
/// above the vision's 3 px minimum blob) that stay apart.
pub const LED_RADIUS_M: f64 = 0.035;
/// Radius of the white receptacle marking, m.
pub const RECEPTACLE_RADIUS_M: f64 = 0.25;
/// The aircraft directory's name; the MP model path is
/// `Aircraft/<this>/Models/<this>.xml`.
pub const AIRCRAFT_NAME: &str = "aar-receiver";

/// Why the receiver aircraft could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// What the generator needs.
#[derive(Debug, Clone)]
pub struct ReceiverScene {
    /// LED centres in the marker frame, m.
    pub leds_marker_m: Vec<Vector3<f64>>,
    /// Marker-frame origin (the receptacle) in the receiver body frame, m.
    pub receptacle_body_m: Vector3<f64>,
    /// LED sphere radius, m. Larger than a bare LED die: it stands for the
    /// LED's glow as a camera sees it at tens of metres.
    pub led_radius_m: f64,
    /// Radius of the white receptacle disc, m.
    pub receptacle_radius_m: f64,
    /// The F-16 model the markers are added to (FG_ROOT-relative).
    pub base_model: String,
}

/// Writes generated aircraft files (paths relative to `out`); returns the
/// paths written.
pub fn write_files(out: &Path, files: Vec<(PathBuf, String)>) -> Result<Vec<PathBuf>, SceneError> {
    let mut written = Vec::new();
    for (rel, text) in files {
        let path = out.join(rel);
        let io = |source| SceneError::Write { path: path.clone(), source };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        std::fs::write(&path, text).map_err(io)?;
        written.push(path);
    }
    Ok(written)
}

/// Marker frame → FlightGear model frame (x aft, y right, z up), m.
#[must_use]
pub fn marker_to_model(p_marker_m: &Vector3<f64>, receptacle_body_m: &Vector3<f64>) -> Vector3<f64> {
    // marker (right, fwd, up) → body (fwd, right, down)
    let body = receptacle_body_m + Vector3::new(p_marker_m.y, p_marker_m.x, -p_marker_m.z);
    // body (fwd, right, down) → model (aft, right, up)
    Vector3::new(-body.x, body.y, -body.z)
}

/// Model (x, y, z) → AC3D (x, z, −y); see the module doc.
fn model_to_ac(p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(p.x, p.z, -p.y)
}

impl ReceiverScene {
    /// The scene of the vision's LED layout (a config's is
    /// `VisionConfig::layout`, as `replay` reads it) with the receptacle at
    /// `receptacle_in_receiver_m` (`[control.scenario]`), receiver body metres.
    #[must_use]
    pub fn new(layout: &MarkerLayout, receptacle_in_receiver_m: [f64; 3]) -> Self {
        Self {
            leds_marker_m: layout.leds_m.iter().map(|p| p.coords).collect(),
            receptacle_body_m: Vector3::from(receptacle_in_receiver_m),
            led_radius_m: LED_RADIUS_M,
            receptacle_radius_m: RECEPTACLE_RADIUS_M,
            base_model: F16_MODEL.to_string(),
        }
    }

    /// The files of the aircraft directory, relative to it, with their text.
    #[must_use]
    pub fn files(&self) -> Vec<(PathBuf, String)> {
        let models = Path::new(AIRCRAFT_NAME).join("Models");
        vec![
            (models.join(format!("{AIRCRAFT_NAME}.xml")), self.model_xml()),
            (models.join("markers.ac"), self.markers_ac()),
        ]
    }

    /// Writes `<out>/aar-receiver/Models/{aar-receiver.xml,markers.ac}`;
    /// returns the paths written.
    pub fn write_dir(&self, out: &Path) -> Result<Vec<PathBuf>, SceneError> {
        write_files(out, self.files())
    }

    /// The model XML.
    #[must_use]
    pub fn model_xml(&self) -> String {
        format!(
            r#"<?xml version="1.0"?>
<!-- Generated by `aar-hil fg-scene` from the LED layout and receptacle
     position of the config; do not edit by hand. -->
<PropertyList>
  <path>markers.ac</path>
  <model>
    <name>f16</name>
    <path>{}</path>
  </model>
  <animation>
    <type>noshadow</type>
    <object-name>leds</object-name>
    <object-name>receptacle</object-name>
  </animation>
</PropertyList>
"#,
            self.base_model
        )
    }

    /// The AC3D file with one object per LED and the receptacle disc.
    #[must_use]
    pub fn markers_ac(&self) -> String {
        let mut s = String::new();
        s.push_str("AC3Db\n");
        // r g b, ambient, emission, specular, shininess, transparency
        s.push_str("MATERIAL \"led\" rgb 1 0 0  amb 1 0 0  emis 1 0 0  spec 0 0 0  shi 0  trans 0\n");
        s.push_str("MATERIAL \"receptacle\" rgb 1 1 1  amb 1 1 1  emis 1 1 1  spec 0 0 0  shi 0  trans 0\n");
        s.push_str("OBJECT world\nkids 2\n");
        let _ = writeln!(s, "OBJECT group\nname \"leds\"\nkids {}", self.leds_marker_m.len());
        for (i, led) in self.leds_marker_m.iter().enumerate() {
            let centre = marker_to_model(led, &self.receptacle_body_m);
            write_sphere(&mut s, &format!("led{i}"), &centre, self.led_radius_m, 0);
        }
        let centre = marker_to_model(&Vector3::zeros(), &self.receptacle_body_m);
        write_disc(&mut s, "receptacle", &centre, self.receptacle_radius_m, 1);
        s
    }
}

/// A UV sphere (8 segments × 6 rings), smooth-shaded, as one AC3D object.
fn write_sphere(s: &mut String, name: &str, centre: &Vector3<f64>, r: f64, mat: usize) {
    const SEG: usize = 8;
    const RINGS: usize = 6;
    let mut verts = Vec::new();
    for ring in 0..=RINGS {
        let theta = std::f64::consts::PI * ring as f64 / RINGS as f64;
        for seg in 0..SEG {
            let phi = std::f64::consts::TAU * seg as f64 / SEG as f64;
            verts.push(Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()) * r);
        }
    }
    let mut quads = Vec::new();
    for ring in 0..RINGS {
        for seg in 0..SEG {
            let a = ring * SEG + seg;
            let b = ring * SEG + (seg + 1) % SEG;
            quads.push([a, a + SEG, b + SEG, b]);
        }
    }
    write_object(s, name, centre, &verts, &quads, mat);
}

/// A flat 16-gon facing up (model +z), two-sided.
fn write_disc(s: &mut String, name: &str, centre: &Vector3<f64>, r: f64, mat: usize) {
    const N: usize = 16;
    let verts: Vec<Vector3<f64>> = (0..N)
        .map(|i| {
            let phi = std::f64::consts::TAU * i as f64 / N as f64;
            Vector3::new(r * phi.cos(), r * phi.sin(), 0.0)
        })
        .collect();
    let _ = writeln!(s, "OBJECT poly\nname \"{name}\"");
    let c = model_to_ac(centre);
    let _ = writeln!(s, "loc {:.4} {:.4} {:.4}", c.x, c.y, c.z);
    let _ = writeln!(s, "numvert {N}");
    for v in &verts {
        let a = model_to_ac(v);
        let _ = writeln!(s, "{:.4} {:.4} {:.4}", a.x, a.y, a.z);
    }
    // 0x30: polygon, smooth-shaded, two-sided.
    let _ = writeln!(s, "numsurf 1\nSURF 0x30\nmat {mat}\nrefs {N}");
    for i in 0..N {
        let _ = writeln!(s, "{i} 0 0");
    }
    s.push_str("kids 0\n");
}

fn write_object(
    s: &mut String,
    name: &str,
    centre: &Vector3<f64>,
    verts: &[Vector3<f64>],
    quads: &[[usize; 4]],
    mat: usize,
) {
    let _ = writeln!(s, "OBJECT poly\nname \"{name}\"");
    let c = model_to_ac(centre);
    let _ = writeln!(s, "loc {:.4} {:.4} {:.4}", c.x, c.y, c.z);
    let _ = writeln!(s, "numvert {}", verts.len());
    for v in verts {
        let a = model_to_ac(v);
        let _ = writeln!(s, "{:.4} {:.4} {:.4}", a.x, a.y, a.z);
    }
    let _ = writeln!(s, "numsurf {}", quads.len());
    for q in quads {
        // 0x10: polygon, smooth-shaded.
        let _ = writeln!(s, "SURF 0x10\nmat {mat}\nrefs 4");
        for &i in q {
            let _ = writeln!(s, "{i} 0 0");
        }
    }
    s.push_str("kids 0\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_compose() {
        let rec = Vector3::new(2.5, 0.0, -1.0); // 2.5 m forward, 1 m up in body axes
        // The receptacle itself: 2.5 m forward = model x -2.5; 1 m up = model z +1.
        assert_eq!(marker_to_model(&Vector3::zeros(), &rec), Vector3::new(-2.5, 0.0, 1.0));
        // A LED 0.5 m to the right wing and 0.2 m forward, 0.1 m below the receptacle.
        let p = marker_to_model(&Vector3::new(0.5, 0.2, -0.1), &rec);
        assert!((p - Vector3::new(-2.7, 0.5, 0.9)).norm() < 1e-12, "{p}");
        // AC3D is y-up: model z (up) becomes AC y; model y (right) becomes AC −z.
        assert_eq!(model_to_ac(&Vector3::new(1.0, 2.0, 3.0)), Vector3::new(1.0, 3.0, -2.0));
    }

    #[test]
    fn ac_file_is_well_formed() {
        let scene = ReceiverScene {
            leds_marker_m: vec![Vector3::new(0.0, 0.9, 0.0), Vector3::new(0.45, 0.55, -0.13)],
            receptacle_body_m: Vector3::new(2.5, 0.0, -1.0),
            led_radius_m: 0.1,
            receptacle_radius_m: 0.3,
            base_model: "AI/Aircraft/f16/Models/f-16.xml".into(),
        };
        let ac = scene.markers_ac();
        assert!(ac.starts_with("AC3Db\n"));
        assert_eq!(ac.matches("OBJECT poly").count(), 3);
        // Every vertex index a surface names exists in its object.
        for obj in ac.split("OBJECT poly").skip(1) {
            let numvert: usize =
                obj.lines().find_map(|l| l.strip_prefix("numvert ")).unwrap().parse().unwrap();
            let in_refs = obj.lines().skip_while(|l| !l.starts_with("numsurf")).filter_map(|l| {
                let mut it = l.split_whitespace();
                let i: usize = it.next()?.parse().ok()?;
                (it.count() == 2).then_some(i)
            });
            assert!(in_refs.into_iter().all(|i| i < numvert));
        }
        assert!(scene.model_xml().contains("<path>AI/Aircraft/f16/Models/f-16.xml</path>"));
    }
}
