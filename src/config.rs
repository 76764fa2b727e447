//! One typed configuration tree, read from TOML and validated once at load.
//!
//! Every section is a plain struct with `#[serde(deny_unknown_fields)]`, so a
//! misspelt key is an error rather than a silently ignored line. Key names carry
//! their units (`rate_hz`, `altitude_m`, `heading_deg`); code that uses them
//! converts to SI at the point of use.
//!
//! Loading happens in two passes, and both report the file and the key:
//! 1. parsing (syntax, unknown keys, wrong types), which stops at the first
//!    problem because the rest of the tree cannot be trusted after it;
//! 2. validation ([`Validate`]), which checks every value and reports *all*
//!    problems at once, so an operator fixes a file in one go.
//!
//! Between the two, every key that names a file ([`Config::files_mut`]) is
//! made relative to the config file's own folder, not to the working
//! directory: a service runs from `/`, and a config moved together with the
//! files beside it keeps working.
//!
//! Sections are owned by the modules that use them (the FlightGear output's
//! section lives in [`crate::flightgear::config`]); this module only composes
//! them and turns what the validation machinery ([`crate::validate`])
//! found into an error naming the file.

use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use crate::validate::{Issue, Validate, Validator};

pub use crate::control::ControlConfig;
pub use crate::flightgear::config::FlightGearConfig;
pub use crate::world::WorldConfig;

/// The whole configuration of one `aar-hil` process.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The flight condition and where on Earth the formation flies.
    pub world: WorldConfig,
    /// The simulated world: turbulence, boom, stationkeeping, scenario, Monte Carlo.
    pub control: ControlConfig,
    /// Where and how the multiplayer packets go.
    pub flightgear: FlightGearConfig,
    /// Where frames come from (`record`, `run`); absent in configs that need no camera.
    #[serde(default)]
    pub camera: Option<crate::camera::config::CameraConfig>,
    /// The visual measurement's thresholds and limits; every key has a default.
    #[serde(default)]
    pub vision: crate::vision::VisionConfig,
}

impl Config {
    /// Reads, parses and validates a config file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates TOML text; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &Path) -> Result<Config, ConfigError> {
        let deserializer = toml::Deserializer::parse(text).map_err(|e| parse_error(text, origin, "", &e))?;
        let mut config: Config = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let key = e.path().to_string();
            parse_error(text, origin, &key, e.inner())
        })?;
        config.resolve_files(origin.parent().unwrap_or(Path::new("")));
        let mut v = Validator::new();
        config.validate(&mut v);
        ConfigError::from_validation(v, origin)?;
        Ok(config)
    }

    /// Every key that names a file, with its dotted name: the one list that
    /// [`Config::load`] resolves against the config's folder (and that the
    /// install test checks are all installed). A new path key goes here.
    pub fn files_mut(&mut self) -> Vec<(&'static str, &mut PathBuf)> {
        let mut files = Vec::new();
        if let Some(p) = self.vision.markers_csv.as_mut() {
            files.push(("vision.markers_csv", p));
        }
        if let Some(p) = self.vision.shape.template.as_mut() {
            files.push(("vision.shape.template", p));
        }
        if let Some(camera) = self.camera.as_mut() {
            if let Some(p) = camera.calibration.as_mut() {
                files.push(("camera.calibration", p));
            }
            if let Some(p) = camera.defect_map.as_mut() {
                files.push(("camera.defect_map", p));
            }
            if let Some(s) = camera.screen.as_mut() {
                files.push(("camera.screen.homography", &mut s.homography));
            }
            if let Some(r) = camera.replay.as_mut() {
                files.push(("camera.replay.path", &mut r.path));
            }
        }
        files
    }

    /// The files the config names (resolved), with their keys.
    #[must_use]
    pub fn files(&self) -> Vec<(&'static str, PathBuf)> {
        let mut copy = self.clone();
        copy.files_mut().into_iter().map(|(k, p)| (k, p.clone())).collect()
    }

    /// Joins every relative file name to `base` (the config's folder).
    fn resolve_files(&mut self, base: &Path) {
        for (_, path) in self.files_mut() {
            if path.is_relative() && !path.as_os_str().is_empty() {
                *path = base.join(&*path);
            }
        }
    }
}

impl Validate for Config {
    fn validate(&self, v: &mut Validator) {
        v.section("world", |v| self.world.validate(v));
        v.section("control", |v| self.control.validate_with(&self.world, v));
        v.section("flightgear", |v| self.flightgear.validate(v));
        v.section("camera", |v| self.camera.iter().for_each(|c| c.validate(v)));
        v.section("vision", |v| self.vision.validate(v));
    }
}

pub(crate) fn parse_error(text: &str, origin: &Path, key: &str, e: &toml::de::Error) -> ConfigError {
    // Line numbers are 1-based, counted from the error's byte span.
    let line =
        e.span().map(|span| text.as_bytes().iter().take(span.start).filter(|&&b| b == b'\n').count() + 1);
    ConfigError::Parse {
        path: origin.to_path_buf(),
        key: if key == "." { String::new() } else { key.to_string() },
        line,
        message: e.message().trim().to_string(),
    }
}

/// What can go wrong while loading a config file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read at all.
    #[error("{}: cannot read config: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key, or a value of the wrong type.
    #[error("{}: {}{message}{}", path.display(), key_prefix(key), line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    Parse { path: PathBuf, key: String, line: Option<usize>, message: String },
    /// The TOML parsed but some values are out of range; all of them are listed.
    #[error("{}: {} invalid value(s):\n{}", path.display(), issues.len(), render_issues(path, issues))]
    Invalid { path: PathBuf, issues: Vec<Issue> },
}

fn key_prefix(key: &str) -> String {
    if key.is_empty() { String::new() } else { format!("{key}: ") }
}

fn render_issues(path: &Path, issues: &[Issue]) -> String {
    issues.iter().map(|i| format!("  {}: {i}", path.display())).collect::<Vec<_>>().join("\n")
}

impl ConfigError {
    /// `Ok` when the validator found nothing, else every problem it
    /// collected, naming `origin`.
    pub fn from_validation(v: Validator, origin: &Path) -> Result<(), ConfigError> {
        let issues = v.into_issues();
        if issues.is_empty() {
            Ok(())
        } else {
            Err(ConfigError::Invalid { path: origin.to_path_buf(), issues })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("config").join(name)
    }

    #[test]
    fn every_shipped_config_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                Config::load(&path).unwrap_or_else(|e| panic!("{e}"));
                seen += 1;
            }
        }
        assert!(seen >= 1, "no config/*.toml found");
    }

    fn sim_text() -> String {
        std::fs::read_to_string(shipped("sim.toml")).unwrap()
    }

    #[test]
    fn unknown_key_is_named_with_its_path() {
        let text = sim_text().replace("[flightgear.tanker]", "[flightgear.tanker]\ncolour = \"red\"");
        let err = Config::from_toml_str(&text, Path::new("x.toml")).unwrap_err().to_string();
        assert!(err.starts_with("x.toml: "), "{err}");
        assert!(err.contains("flightgear.tanker"), "{err}");
        assert!(err.contains("colour"), "{err}");
    }

    #[test]
    fn all_invalid_values_are_reported_at_once() {
        let text = sim_text()
            .replace("callsign = \"AARTKR\"", "callsign = \"TOOLONGCALL\"")
            .replace("rate_hz = 20.0", "rate_hz = 0.0")
            .replace("\"127.0.0.1:5000\"", "\"127.0.0.1:40000\"");
        let err = Config::from_toml_str(&text, Path::new("bad.toml")).unwrap_err();
        let ConfigError::Invalid { issues, .. } = &err else {
            panic!("expected Invalid, got {err}");
        };
        let keys: Vec<&str> = issues.iter().map(|i| i.key.as_str()).collect();
        assert!(keys.contains(&"flightgear.tanker.callsign"), "{keys:?}");
        assert!(keys.contains(&"flightgear.rate_hz"), "{keys:?}");
        assert!(keys.contains(&"flightgear.hosts[0]"), "{keys:?}");
        let text = err.to_string();
        assert!(text.contains("bad.toml: flightgear.tanker.callsign = \"TOOLONGCALL\": "), "{text}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let text = sim_text().replace("rate_hz = 20.0", "rate_hz = \"fast\"");
        let err = Config::from_toml_str(&text, Path::new("t.toml")).unwrap_err().to_string();
        assert!(err.contains("flightgear.rate_hz"), "{err}");
    }

    proptest::proptest! {
        #[test]
        fn loading_is_total_on_arbitrary_text(text in "\\PC{0,400}") {
            let _ = Config::from_toml_str(&text, Path::new("fuzz.toml"));
        }

        /// The shipped file with one byte changed or cut short: a config or
        /// an error naming the file, never a panic.
        #[test]
        fn loading_is_total_on_mutated_configs(at in 0usize..20_000, byte in proptest::prelude::any::<u8>(), cut in proptest::prelude::any::<bool>()) {
            let mut bytes = sim_text().into_bytes();
            let at = at % bytes.len();
            if cut { bytes.truncate(at) } else { bytes[at] = byte }
            if let Ok(text) = String::from_utf8(bytes)
                && let Err(e) = Config::from_toml_str(&text, Path::new("m.toml"))
            {
                proptest::prop_assert!(e.to_string().starts_with("m.toml: "), "{}", e);
            }
        }
    }

    #[test]
    fn file_keys_are_relative_to_the_config_file_not_the_working_directory() {
        let text = std::fs::read_to_string(shipped("hil.toml"))
            .unwrap()
            .replace("source = \"aravis\"", "source = \"replay\"")
            .replace(
                "[camera.aravis]",
                "[camera.replay]\npath = \"../recordings/approach.mcap\"\n\n[camera.aravis]",
            );
        let cfg = Config::from_toml_str(&text, Path::new("/etc/aar-hil/config/hil.toml")).unwrap();
        let files = cfg.files();
        assert_eq!(
            files,
            vec![
                ("vision.markers_csv", PathBuf::from("/etc/aar-hil/config/markers.csv")),
                (
                    "camera.calibration",
                    PathBuf::from("/etc/aar-hil/config/../calibration/manta-g125c-8mm-nominal.yml")
                ),
                (
                    "camera.screen.homography",
                    PathBuf::from("/etc/aar-hil/config/../calibration/rig-screen-nominal.yml")
                ),
                ("camera.replay.path", PathBuf::from("/etc/aar-hil/config/../recordings/approach.mcap")),
            ]
        );
        // Absolute names stay as written; a config named without a folder
        // keeps its relative names (the working directory is its folder).
        let absolute = text.replace("\"markers.csv\"", "\"/opt/leds.csv\"");
        let cfg = Config::from_toml_str(&absolute, Path::new("hil.toml")).unwrap();
        assert_eq!(cfg.vision.markers_csv.as_deref(), Some(Path::new("/opt/leds.csv")));
        assert_eq!(cfg.files()[3].1, PathBuf::from("../recordings/approach.mcap"));
    }

    /// A guard on [`Config::files_mut`]: every string of a shipped config
    /// that names an existing file or folder beside the config must be a key
    /// the loader resolves, or it would be looked up from the working
    /// directory again.
    #[test]
    fn every_file_a_shipped_config_names_is_a_resolved_key() {
        fn strings(prefix: &str, value: &toml::Value, out: &mut Vec<(String, String)>) {
            match value {
                toml::Value::String(s) => out.push((prefix.to_string(), s.clone())),
                toml::Value::Table(t) => {
                    for (k, v) in t {
                        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                        strings(&key, v, out);
                    }
                }
                toml::Value::Array(a) => a.iter().for_each(|v| strings(prefix, v, out)),
                _ => {}
            }
        }
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let mut checked = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let cfg = Config::load(&path).unwrap();
            let keys: Vec<&str> = cfg.files().iter().map(|(k, _)| *k).collect();
            let mut all = Vec::new();
            strings("", &toml::Value::Table(text.parse::<toml::Table>().unwrap()), &mut all);
            for (key, value) in all {
                if !value.is_empty() && dir.join(&value).exists() {
                    assert!(
                        keys.contains(&key.as_str()),
                        "{}: {key} = {value:?} is not in Config::files_mut",
                        path.display()
                    );
                    checked += 1;
                }
            }
            for (key, file) in cfg.files() {
                assert!(file.exists(), "{}: {key} = {} does not exist", path.display(), file.display());
            }
        }
        assert!(checked >= 5, "only {checked} file keys found in the shipped configs");
    }

    #[test]
    fn missing_file_is_a_read_error_naming_it() {
        let err = Config::load(Path::new("/nonexistent/aar.toml")).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/aar.toml"), "{err}");
    }
}
