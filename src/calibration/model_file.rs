//! The camera model on disk, in the two formats calibrations travel in.
//!
//! - **OpenCV FileStorage** YAML, XML or JSON (whichever the sample was told
//!   to write: `-o=camera.xml`), with the keys OpenCV's calibration sample
//!   (`samples/cpp/calibration.cpp`) writes: `image_width`, `image_height`,
//!   `camera_matrix` and `distortion_coefficients` as `opencv-matrix`, and
//!   `avg_reprojection_error`. Written here as YAML through OpenCV's own
//!   `FileStorage`, so `cv::FileStorage` reads it back by construction;
//!   doubles are written with 17 significant digits, so a model reads back
//!   bit for bit.
//! - **ROS `camera_info` YAML** (`camera_calibration_parsers`): `image_width`,
//!   `image_height`, `camera_name`, `camera_matrix`, `distortion_model:
//!   plumb_bob`, `distortion_coefficients`, `rectification_matrix`,
//!   `projection_matrix`, each matrix a map of `rows`, `cols`, `data`.
//!
//! Both are read by OpenCV's `FileStorage` parser. An `opencv-matrix` node is
//! itself a map of `rows`, `cols`, `dt`, `data`, so one matrix reader serves
//! both; a ROS file lacks the `%YAML:1.0` line OpenCV needs to recognise YAML,
//! so it is supplied before parsing (never in front of XML or JSON, which
//! OpenCV recognises by their first character). [`load`] tells the formats
//! apart by the `distortion_model` key, which only ROS files have.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use opencv::core::{FileNode, FileNodeTraitConst, FileStorage, FileStorageTrait, FileStorageTraitConst, Mat};
use opencv::prelude::*;

use super::CameraModel;

/// Why a camera model file could not be read or written. Every variant names
/// the file, and where it makes sense the key.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a YAML, XML or JSON file OpenCV's FileStorage can parse: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("{path}: key `{key}` is missing")]
    MissingKey { path: PathBuf, key: String },
    #[error("{path}: key `{key}`: {reason}")]
    BadValue { path: PathBuf, key: String, reason: String },
    #[error("{path}: cannot encode the model: {reason}")]
    Encode { path: PathBuf, reason: String },
}

/// The two on-disk formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelFormat {
    /// OpenCV FileStorage (YAML, XML or JSON), as OpenCV's calibration sample writes it.
    OpenCv,
    /// ROS `camera_info` YAML with the `plumb_bob` distortion model.
    Ros,
}

/// A camera model with what its file says beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredModel {
    pub model: CameraModel,
    /// RMS reprojection error of the calibration, pixels (OpenCV format only).
    pub avg_reprojection_error_px: Option<f64>,
    /// `camera_name` (ROS format only).
    pub camera_name: Option<String>,
    pub format: ModelFormat,
}

impl CameraModel {
    /// Reads a camera model from either format (see [`load`]).
    pub fn load(path: impl AsRef<Path>) -> Result<CameraModel, ModelFileError> {
        load(path).map(|s| s.model)
    }

    /// Writes the model as OpenCV FileStorage YAML.
    pub fn save_opencv(
        &self,
        path: impl AsRef<Path>,
        avg_reprojection_error_px: Option<f64>,
    ) -> Result<(), ModelFileError> {
        let path = path.as_ref();
        let text = encode_opencv(self, avg_reprojection_error_px)
            .map_err(|e| ModelFileError::Encode { path: path.to_owned(), reason: e.to_string() })?;
        write_file(path, &text)
    }

    /// Writes the model as ROS `camera_info` YAML (`plumb_bob`).
    pub fn save_ros(&self, path: impl AsRef<Path>, camera_name: &str) -> Result<(), ModelFileError> {
        write_file(path.as_ref(), &encode_ros(self, camera_name))
    }
}

/// Reads a camera model file in either format.
pub fn load(path: impl AsRef<Path>) -> Result<StoredModel, ModelFileError> {
    let path = path.as_ref();
    let text =
        std::fs::read_to_string(path).map_err(|e| ModelFileError::Io { path: path.to_owned(), source: e })?;
    parse(path, &text)
}

/// Parses the text of a model file; `path` only names it in errors.
pub fn parse(path: &Path, text: &str) -> Result<StoredModel, ModelFileError> {
    let r = Reader { path };
    let fs = open_storage(path, text)?;
    let root = fs.root(0).map_err(|e| r.parse_err(&e))?;
    let width = r.positive_int(&root, "image_width")?;
    let height = r.positive_int(&root, "image_height")?;
    let format =
        if r.optional(&root, "distortion_model")?.is_some() { ModelFormat::Ros } else { ModelFormat::OpenCv };

    let k = r.matrix(&root, "camera_matrix", 3, 3)?;
    let k: [f64; 9] = k.try_into().map_err(|_| r.bad("camera_matrix", "expected 9 numbers".to_owned()))?;
    let dist = r.distortion(&root)?;
    let model =
        CameraModel::from_k(width, height, &k, dist).map_err(|reason| r.bad("camera_matrix", reason))?;

    let mut stored = StoredModel { model, avg_reprojection_error_px: None, camera_name: None, format };
    match format {
        ModelFormat::OpenCv => {
            if let Some(n) = r.optional(&root, "avg_reprojection_error")? {
                stored.avg_reprojection_error_px = Some(r.real(&n, "avg_reprojection_error")?);
            }
        }
        ModelFormat::Ros => {
            let dm = r.string(&root, "distortion_model")?;
            if dm != "plumb_bob" {
                return Err(r.bad(
                    "distortion_model",
                    format!("{dm:?} is not supported; the model is k1, k2, p1, p2, k3 (`plumb_bob`)"),
                ));
            }
            if let Some(n) = r.optional(&root, "camera_name")? {
                stored.camera_name = Some(n.to_string().map_err(|e| r.parse_err(&e))?);
            }
            let rect = r.matrix(&root, "rectification_matrix", 3, 3)?;
            if rect != [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
                return Err(r.bad(
                    "rectification_matrix",
                    format!("a monocular model needs the identity, got {rect:?} (a stereo rectification?)"),
                ));
            }
            // Read to check it is there and well formed; the model keeps K.
            r.matrix(&root, "projection_matrix", 3, 4)?;
        }
    }
    Ok(stored)
}

/// Parses FileStorage text (YAML, XML or JSON) with OpenCV's parser.
/// OpenCV tells the formats apart by their start: `%YAML`, `{` (JSON), and
/// anything else is taken for XML (`<?xml`, `<opencv_storage>`). A YAML file
/// without the directive (as ROS writes them) would be read as XML, so the
/// directive is supplied unless the text starts as one of the three.
pub(super) fn open_storage(path: &Path, text: &str) -> Result<FileStorage, ModelFileError> {
    let start = text.trim_start_matches(|c: char| c.is_whitespace() || c == '\u{feff}');
    let doc = if ["%YAML", "{", "<"].iter().any(|s| start.starts_with(s)) {
        start.to_owned()
    } else {
        format!("%YAML:1.0\n---\n{text}")
    };
    FileStorage::new(&doc, opencv::core::FileStorage_READ | opencv::core::FileStorage_MEMORY, "")
        .map_err(|e| ModelFileError::Parse { path: path.to_owned(), reason: e.message })
}

pub(super) fn write_file(path: &Path, text: &str) -> Result<(), ModelFileError> {
    std::fs::write(path, text).map_err(|e| ModelFileError::Io { path: path.to_owned(), source: e })
}

/// The OpenCV FileStorage text of a model, written by OpenCV itself.
fn encode_opencv(m: &CameraModel, avg_reprojection_error_px: Option<f64>) -> opencv::Result<String> {
    let flags = opencv::core::FileStorage_WRITE
        | opencv::core::FileStorage_MEMORY
        | opencv::core::FileStorage_FORMAT_YAML;
    let mut fs = FileStorage::new(".yml", flags, "")?;
    fs.write_comment(
        "Camera model: pinhole + k1 k2 p1 p2 k3 (OpenCV). Written by aar-hil; read with cv::FileStorage.",
        false,
    )?;
    fs.write_i32("image_width", to_i32(m.width))?;
    fs.write_i32("image_height", to_i32(m.height))?;
    let k = Mat::from_slice_2d(&[[m.fx, 0.0, m.cx], [0.0, m.fy, m.cy], [0.0, 0.0, 1.0]])?;
    fs.write_mat("camera_matrix", &k)?;
    let d = Mat::from_slice(&m.dist)?.reshape(1, 5)?.try_clone()?;
    fs.write_mat("distortion_coefficients", &d)?;
    if let Some(e) = avg_reprojection_error_px {
        fs.write_f64("avg_reprojection_error", e)?;
    }
    fs.release_and_get_string()
}

fn to_i32(v: u32) -> i32 {
    i32::try_from(v).unwrap_or(i32::MAX)
}

/// The ROS `camera_info` text of a model. The projection matrix is K with a
/// zero fourth column: the image is not rectified, and the model keeps the
/// intrinsics of the raw image.
fn encode_ros(m: &CameraModel, camera_name: &str) -> String {
    let k = [m.fx, 0.0, m.cx, 0.0, m.fy, m.cy, 0.0, 0.0, 1.0];
    let p = [m.fx, 0.0, m.cx, 0.0, 0.0, m.fy, m.cy, 0.0, 0.0, 0.0, 1.0, 0.0];
    let eye = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let mut s = String::new();
    // `write!` into a String cannot fail.
    let _ = writeln!(s, "image_width: {}", m.width);
    let _ = writeln!(s, "image_height: {}", m.height);
    let _ = writeln!(s, "camera_name: {}", ros_name(camera_name));
    ros_matrix(&mut s, "camera_matrix", 3, 3, &k);
    let _ = writeln!(s, "distortion_model: plumb_bob");
    ros_matrix(&mut s, "distortion_coefficients", 1, 5, &m.dist);
    ros_matrix(&mut s, "rectification_matrix", 3, 3, &eye);
    ros_matrix(&mut s, "projection_matrix", 3, 4, &p);
    s
}

/// Camera names are plain identifiers in ROS; anything else is replaced by
/// `_` so the YAML stays a plain scalar.
fn ros_name(name: &str) -> String {
    let clean: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if clean.is_empty() { "camera".to_owned() } else { clean }
}

fn ros_matrix(s: &mut String, key: &str, rows: usize, cols: usize, data: &[f64]) {
    let items: Vec<String> = data.iter().map(|&v| yaml_float(v)).collect();
    let _ = writeln!(s, "{key}:\n  rows: {rows}\n  cols: {cols}\n  data: [{}]", items.join(", "));
}

/// Shortest decimal that reads back to the same `f64`, always with a `.` so
/// YAML 1.1 readers (PyYAML in ROS's Python tools) see a float, not an int or
/// a string (Rust's `Display` never uses an exponent).
fn yaml_float(v: f64) -> String {
    let s = format!("{v}");
    if s.contains('.') || !v.is_finite() { s } else { format!("{s}.0") }
}

/// Reads typed values out of a parsed file, naming the file and key on error.
pub(super) struct Reader<'a> {
    pub(super) path: &'a Path,
}

impl Reader<'_> {
    pub(super) fn parse_err(&self, e: &opencv::Error) -> ModelFileError {
        ModelFileError::Parse { path: self.path.to_owned(), reason: e.message.clone() }
    }

    pub(super) fn bad(&self, key: &str, reason: String) -> ModelFileError {
        ModelFileError::BadValue { path: self.path.to_owned(), key: key.to_owned(), reason }
    }

    pub(super) fn optional(&self, node: &FileNode, key: &str) -> Result<Option<FileNode>, ModelFileError> {
        let n = node.get(key).map_err(|e| self.parse_err(&e))?;
        Ok(if n.is_none().map_err(|e| self.parse_err(&e))? { None } else { Some(n) })
    }

    pub(super) fn required(&self, node: &FileNode, key: &str) -> Result<FileNode, ModelFileError> {
        self.optional(node, key)?
            .ok_or_else(|| ModelFileError::MissingKey { path: self.path.to_owned(), key: key.to_owned() })
    }

    pub(super) fn real(&self, n: &FileNode, key: &str) -> Result<f64, ModelFileError> {
        let is_num =
            n.is_real().map_err(|e| self.parse_err(&e))? || n.is_int().map_err(|e| self.parse_err(&e))?;
        if !is_num {
            return Err(self.bad(key, "expected a number".to_owned()));
        }
        n.real().map_err(|e| self.parse_err(&e))
    }

    pub(super) fn positive_int(&self, node: &FileNode, key: &str) -> Result<u32, ModelFileError> {
        let n = self.required(node, key)?;
        if !n.is_int().map_err(|e| self.parse_err(&e))? {
            return Err(self.bad(key, "expected a whole number of pixels".to_owned()));
        }
        let v = n.to_i32().map_err(|e| self.parse_err(&e))?;
        u32::try_from(v).ok().filter(|&v| v > 0).ok_or_else(|| self.bad(key, format!("{v}: must be > 0")))
    }

    pub(super) fn string(&self, node: &FileNode, key: &str) -> Result<String, ModelFileError> {
        let n = self.required(node, key)?;
        if !n.is_string().map_err(|e| self.parse_err(&e))? {
            return Err(self.bad(key, "expected a string".to_owned()));
        }
        n.to_string().map_err(|e| self.parse_err(&e))
    }

    /// A `rows` x `cols` matrix stored as a map of `rows`, `cols`, `data`
    /// (both formats), row-major.
    pub(super) fn matrix(
        &self,
        node: &FileNode,
        key: &str,
        rows: i32,
        cols: i32,
    ) -> Result<Vec<f64>, ModelFileError> {
        let (r, c, data) = self.matrix_any(node, key)?;
        if (r, c) != (rows, cols) {
            return Err(self.bad(key, format!("expected a {rows}x{cols} matrix, got {r}x{c}")));
        }
        Ok(data)
    }

    fn matrix_any(&self, node: &FileNode, key: &str) -> Result<(i32, i32, Vec<f64>), ModelFileError> {
        let m = self.required(node, key)?;
        if !m.is_map().map_err(|e| self.parse_err(&e))? {
            return Err(self.bad(key, "expected a matrix (a map of rows, cols, data)".to_owned()));
        }
        let rows = i32::try_from(self.positive_int(&m, "rows").map_err(|e| self.nest(key, e))?).unwrap_or(0);
        let cols = i32::try_from(self.positive_int(&m, "cols").map_err(|e| self.nest(key, e))?).unwrap_or(0);
        let data = self.required(&m, "data").map_err(|e| self.nest(key, e))?;
        if !data.is_seq().map_err(|e| self.parse_err(&e))? {
            return Err(self.bad(&format!("{key}.data"), "expected a list of numbers".to_owned()));
        }
        let n = data.size().map_err(|e| self.parse_err(&e))?;
        let expected = usize::try_from(rows * cols).unwrap_or(0);
        if n != expected {
            return Err(self.bad(
                &format!("{key}.data"),
                format!("{n} numbers for a {rows}x{cols} matrix ({expected} needed)"),
            ));
        }
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let item = data.at(i32::try_from(i).unwrap_or(0)).map_err(|e| self.parse_err(&e))?;
            let v = self.real(&item, &format!("{key}.data[{i}]"))?;
            if !v.is_finite() {
                return Err(self.bad(&format!("{key}.data[{i}]"), format!("{v} is not finite")));
            }
            out.push(v);
        }
        Ok((rows, cols, out))
    }

    /// Prefixes the matrix key to an error about one of its fields.
    fn nest(&self, key: &str, e: ModelFileError) -> ModelFileError {
        match e {
            ModelFileError::MissingKey { path, key: k } => {
                ModelFileError::MissingKey { path, key: format!("{key}.{k}") }
            }
            ModelFileError::BadValue { path, key: k, reason } => {
                ModelFileError::BadValue { path, key: format!("{key}.{k}"), reason }
            }
            other => other,
        }
    }

    /// k1, k2, p1, p2, k3 from a 1xN or Nx1 vector. Four coefficients mean
    /// k3 = 0; longer vectors (OpenCV's rational and thin-prism models) are
    /// accepted only if the terms this model lacks are zero.
    fn distortion(&self, node: &FileNode) -> Result<[f64; 5], ModelFileError> {
        const KEY: &str = "distortion_coefficients";
        let (r, c, data) = self.matrix_any(node, KEY)?;
        if r != 1 && c != 1 {
            return Err(self.bad(KEY, format!("expected a vector, got a {r}x{c} matrix")));
        }
        if data.len() < 4 {
            return Err(self.bad(KEY, format!("{} coefficients; at least k1 k2 p1 p2 needed", data.len())));
        }
        if data.iter().skip(5).any(|&v| v != 0.0) {
            return Err(self.bad(
                KEY,
                format!(
                    "{} coefficients with non-zero terms beyond k3; this model is k1 k2 p1 p2 k3 only",
                    data.len()
                ),
            ));
        }
        let mut d = [0.0; 5];
        for (slot, v) in d.iter_mut().zip(&data) {
            *slot = *v;
        }
        Ok(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> CameraModel {
        CameraModel {
            width: 700,
            height: 540,
            fx: 936.123_456_789_012_3,
            fy: 935.5,
            cx: 349.5,
            cy: 269.25,
            dist: [-0.251_234_567_890_123_4, 0.08, 1.0e-20, -0.000_5, 0.012],
        }
    }

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("aar-hil-model-file-{}-{name}", std::process::id()))
    }

    #[test]
    fn opencv_format_round_trips_exactly() {
        let p = tmp("cv.yml");
        model().save_opencv(&p, Some(0.123_456_789)).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        for key in [
            "%YAML:1.0",
            "image_width: 700",
            "image_height: 540",
            "camera_matrix: !!opencv-matrix",
            "distortion_coefficients: !!opencv-matrix",
            "avg_reprojection_error:",
        ] {
            assert!(text.contains(key), "{key} missing in\n{text}");
        }
        let s = load(&p).unwrap();
        std::fs::remove_file(&p).ok();
        assert_eq!(s.model, model());
        assert_eq!(s.format, ModelFormat::OpenCv);
        assert_eq!(s.avg_reprojection_error_px, Some(0.123_456_789));
    }

    /// A file as OpenCV's calibration sample writes it, in `format`
    /// (`FileStorage_FORMAT_XML`, `_JSON` or `_YAML`): its keys and types, the
    /// distortion a 5x1 column, written by OpenCV's own `FileStorage`.
    fn calibration_sample_file(format: i32, m: &CameraModel) -> String {
        let flags = opencv::core::FileStorage_WRITE | opencv::core::FileStorage_MEMORY | format;
        let mut fs = FileStorage::new(".xml", flags, "").unwrap();
        fs.write_str("calibration_time", "Mon Jan  1 12:00:00 2024").unwrap();
        fs.write_i32("nr_of_frames", 14).unwrap();
        fs.write_i32("image_width", to_i32(m.width)).unwrap();
        fs.write_i32("image_height", to_i32(m.height)).unwrap();
        fs.write_i32("board_width", 9).unwrap();
        fs.write_i32("board_height", 6).unwrap();
        fs.write_f64("square_size", 0.025).unwrap();
        fs.write_i32("flags", 0).unwrap();
        let k = Mat::from_slice_2d(&[[m.fx, 0.0, m.cx], [0.0, m.fy, m.cy], [0.0, 0.0, 1.0]]).unwrap();
        fs.write_mat("camera_matrix", &k).unwrap();
        let d = Mat::from_slice(&m.dist).unwrap().reshape(1, 5).unwrap().try_clone().unwrap();
        fs.write_mat("distortion_coefficients", &d).unwrap();
        fs.write_f64("avg_reprojection_error", 0.375).unwrap();
        let per_view =
            Mat::from_slice(&[0.3f32, 0.4, 0.35]).unwrap().reshape(1, 3).unwrap().try_clone().unwrap();
        fs.write_mat("per_view_reprojection_errors", &per_view).unwrap();
        fs.release_and_get_string().unwrap()
    }

    #[test]
    fn opencv_xml_json_and_yaml_files_as_the_calibration_sample_writes_them_are_read() {
        for (format, starts) in [
            (opencv::core::FileStorage_FORMAT_XML, "<?xml"),
            (opencv::core::FileStorage_FORMAT_JSON, "{"),
            (opencv::core::FileStorage_FORMAT_YAML, "%YAML"),
        ] {
            let text = calibration_sample_file(format, &model());
            assert!(text.starts_with(starts), "{text}");
            let s = parse(Path::new("camera.xml"), &text).unwrap_or_else(|e| panic!("{starts}: {e}\n{text}"));
            assert_eq!(s.model, model(), "{starts}");
            assert_eq!(s.format, ModelFormat::OpenCv);
            assert_eq!(s.avg_reprojection_error_px, Some(0.375));
            // Leading blank lines (a hand-edited file) change nothing.
            assert_eq!(parse(Path::new("c"), &format!("\n  \n{text}")).unwrap().model, model(), "{starts}");
        }
    }

    #[test]
    fn ros_format_round_trips_exactly() {
        let p = tmp("ros.yaml");
        model().save_ros(&p, "manta g-125c").unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("distortion_model: plumb_bob"), "{text}");
        assert!(text.contains("camera_name: manta_g_125c"), "{text}");
        let s = load(&p).unwrap();
        std::fs::remove_file(&p).ok();
        assert_eq!(s.model, model());
        assert_eq!(s.format, ModelFormat::Ros);
        assert_eq!(s.camera_name.as_deref(), Some("manta_g_125c"));
    }

    #[test]
    fn reads_a_ros_file_as_ros_writes_it() {
        // The layout of camera_calibration_parsers' writer, with integers
        // where a hand-edited file may have them, and a comment.
        let text =
            "# from the ROS calibrator\nimage_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\n\
            camera_matrix:\n  rows: 3\n  cols: 3\n  data: [628.5, 0, 320, 0, 627, 240.5, 0, 0, 1]\n\
            distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n\
            data: [-0.1, 0.02, 0, 0, 0]\nrectification_matrix:\n  rows: 3\n  cols: 3\n\
            data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n\
            data: [620, 0, 321, 0, 0, 619, 241, 0, 0, 0, 1, 0]\n"
                .replace("\ndata:", "\n  data:");
        let s = parse(Path::new("head_camera.yaml"), &text).unwrap();
        assert_eq!(s.format, ModelFormat::Ros);
        assert_eq!(
            s.model,
            CameraModel {
                width: 640,
                height: 480,
                fx: 628.5,
                fy: 627.0,
                cx: 320.0,
                cy: 240.5,
                dist: [-0.1, 0.02, 0.0, 0.0, 0.0]
            }
        );
    }

    #[test]
    fn errors_name_the_file_and_key() {
        let p = Path::new("rig.yml");
        let base = "%YAML:1.0\n---\nimage_width: 700\nimage_height: 540\n";
        let k = "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   \
                 data: [ 900., 0., 350., 0., 900., 270., 0., 0., 1. ]\n";
        let e = parse(p, base).unwrap_err().to_string();
        assert_eq!(e, "rig.yml: key `camera_matrix` is missing");
        let e = parse(p, &format!("{base}{k}")).unwrap_err().to_string();
        assert_eq!(e, "rig.yml: key `distortion_coefficients` is missing");
        let d = "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 3\n   dt: d\n   \
                 data: [ 0., 0., 0. ]\n";
        let e = parse(p, &format!("{base}{k}{d}")).unwrap_err().to_string();
        assert!(e.starts_with("rig.yml: key `distortion_coefficients`: 3 coefficients"), "{e}");
        let e = parse(p, &base.replace("540", "-3")).unwrap_err().to_string();
        assert_eq!(e, "rig.yml: key `image_height`: -3: must be > 0");
        let e = parse(p, &format!("{base}{}", k.replace("cols: 3", "cols: 2"))).unwrap_err().to_string();
        assert!(e.contains("`camera_matrix.data`: 9 numbers for a 3x2 matrix"), "{e}");
        let e = parse(p, "image_width: [").unwrap_err().to_string();
        assert!(e.starts_with("rig.yml: not a YAML, XML or JSON file OpenCV's FileStorage can parse"), "{e}");
        for broken in ["<?xml version=\"1.0\"?>\n<opencv_storage><image_width>7", "{ \"image_width\": "] {
            let e = parse(p, broken).unwrap_err().to_string();
            assert!(e.starts_with("rig.yml: not a YAML, XML or JSON file"), "{broken}: {e}");
        }
        let e = CameraModel::load("/nonexistent/rig.yml").unwrap_err().to_string();
        assert!(e.starts_with("/nonexistent/rig.yml: "), "{e}");
    }

    #[test]
    fn ros_distortion_model_other_than_plumb_bob_is_refused() {
        let p = tmp("rational.yaml");
        model().save_ros(&p, "c").unwrap();
        let text = std::fs::read_to_string(&p).unwrap().replace("plumb_bob", "rational_polynomial");
        std::fs::remove_file(&p).ok();
        let e = parse(Path::new("c.yaml"), &text).unwrap_err().to_string();
        assert!(
            e.starts_with("c.yaml: key `distortion_model`: \"rational_polynomial\" is not supported"),
            "{e}"
        );
    }

    #[test]
    fn shipped_nominal_model_is_the_papers_geometry() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("calibration/nominal-700x540.yml");
        let m = CameraModel::load(&p).unwrap();
        assert_eq!(m, CameraModel::from_hfov(700, 540, 41.0));
    }
}
