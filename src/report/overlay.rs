//! `aar-hil overlay`: the live view's image with its annotations, drawn from
//! a recording, for when no Foxglove viewer can run.
//!
//! `sim --mcap` and `run --mcap` write the live view's channels into
//! `telemetry.mcap` (`docs/foxglove.md`): the camera frame as
//! `foxglove.CompressedImage` (JPEG) on `/camera/image/compressed` and the
//! overlay as `foxglove.ImageAnnotations` on `/camera/annotations`, both
//! with the log time of the frame's arrival. This module reads the file
//! with the `mcap` crate's streaming reader (constant memory, like the
//! replay), pairs an image with the annotations of the same log time,
//! decodes both from protobuf, and draws the annotations onto the image
//! with OpenCV as a viewer would: circles, points, line loops, strips and
//! lists, and text on its background, in their RGBA colours.
//!
//! Coordinates: Foxglove puts the image origin at the top-left *corner* of
//! the top-left pixel, OpenCV at that pixel's *centre*, so a point
//! `(x, y)` of an annotation is drawn at OpenCV's `(x − ½, y − ½)`.
//! Drawing uses OpenCV's 4 fractional bits, so sub-pixel positions stay.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use foxglove::Decode;
use foxglove::messages::points_annotation::Type as PointsType;
use foxglove::messages::{Color, CompressedImage, ImageAnnotations, Point2};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

use crate::camera::replay::mcap_file::read_full;
use crate::live::topics::{ANNOTATIONS_TOPIC, IMAGE_TOPIC};

/// The schemas the two topics must have.
const IMAGE_SCHEMA: &str = "foxglove.CompressedImage";
const ANNOTATIONS_SCHEMA: &str = "foxglove.ImageAnnotations";
/// No record of ours is near this (a chunk is about 1 MB); a corrupt length
/// above it is an error rather than an attempt to buffer gigabytes.
const RECORD_LENGTH_LIMIT: usize = 256 << 20;
const READ_SIZE: usize = 1 << 20;
/// OpenCV's fractional bits for drawing: positions in 1/16 px.
const SHIFT: i32 = 4;
const ONE: f64 = (1 << SHIFT) as f64;

/// Which image to draw and how big.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayOptions {
    /// The first view image at or after this frame id; `None`: the last in the file.
    pub frame: Option<u64>,
    /// The picture's size against the camera frame (0.5 halves it).
    pub scale: f64,
}

impl Default for OverlayOptions {
    fn default() -> Self {
        Self { frame: None, scale: 1.0 }
    }
}

/// One image of the recording and the annotations logged at its time.
#[derive(Debug, Clone)]
pub struct View {
    /// The frame id (the annotations' `frame` metadata, else the message sequence).
    pub frame: u64,
    /// The log time both messages carry, ns since the Unix epoch.
    pub log_time_ns: u64,
    pub image: CompressedImage,
    pub annotations: ImageAnnotations,
}

/// What was drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Drawn {
    pub png: PathBuf,
    pub frame: u64,
    pub log_time_ns: u64,
    /// The picture's size, px.
    pub width: i32,
    pub height: i32,
    pub circles: usize,
    pub points: usize,
    pub texts: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum OverlayError {
    /// The recording cannot be read: bad input.
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The recording is not what the overlay needs: bad input.
    #[error("{}: {reason}", path.display())]
    Recording { path: PathBuf, reason: String },
    /// Drawing or writing the picture failed.
    #[error("{}: {what}", path.display())]
    Write { path: PathBuf, what: String },
}

impl OverlayError {
    /// Whether the file the user named is at fault (exit 2) rather than the run (exit 1).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Write { .. })
    }
}

/// Reads `recording`, draws the chosen image with its annotations and
/// writes it as PNG to `png`.
pub fn run(recording: &Path, png: &Path, opts: &OverlayOptions) -> Result<Drawn, OverlayError> {
    let view = find_view(recording, opts.frame)?;
    let write_err = |what: String| OverlayError::Write { path: png.to_path_buf(), what };
    let bad_image = |what: String| OverlayError::Recording {
        path: recording.to_path_buf(),
        reason: format!("frame {}: {what}", view.frame),
    };
    let mut img = decode_image(&view.image).map_err(bad_image)?;
    draw(&mut img, &view.annotations).map_err(|e| write_err(format!("drawing failed: {e}")))?;
    let img = scaled(img, opts.scale).map_err(|e| write_err(format!("resizing failed: {e}")))?;
    let params = Vector::<i32>::from_iter([imgcodecs::IMWRITE_PNG_COMPRESSION, 9]);
    match imgcodecs::imwrite(png, &img, &params) {
        Ok(true) => {}
        Ok(false) => return Err(write_err("cannot write the PNG (does its directory exist?)".into())),
        Err(e) => return Err(write_err(e.to_string())),
    }
    let a = &view.annotations;
    Ok(Drawn {
        png: png.to_path_buf(),
        frame: view.frame,
        log_time_ns: view.log_time_ns,
        width: img.cols(),
        height: img.rows(),
        circles: a.circles.len(),
        points: a.points.len(),
        texts: a.texts.len(),
    })
}

/// The JPEG (or PNG) of a `foxglove.CompressedImage` as a BGR image.
pub fn decode_image(image: &CompressedImage) -> Result<Mat, String> {
    if !matches!(image.format.as_str(), "jpeg" | "png" | "webp") {
        return Err(format!("compressed image format {:?} is not jpeg, png or webp", image.format));
    }
    let buf = Vector::<u8>::from_slice(&image.data);
    let img = imgcodecs::imdecode(&buf, imgcodecs::IMREAD_COLOR).map_err(|e| e.to_string())?;
    if img.empty() {
        return Err(format!("the {} data ({} bytes) does not decode", image.format, image.data.len()));
    }
    Ok(img)
}

fn scaled(img: Mat, scale: f64) -> opencv::Result<Mat> {
    if (scale - 1.0).abs() < 1e-9 {
        return Ok(img);
    }
    let mut out = Mat::default();
    // INTER_AREA averages the pixels a smaller picture merges (no aliasing).
    let interpolation = if scale < 1.0 { imgproc::INTER_AREA } else { imgproc::INTER_LINEAR };
    imgproc::resize(&img, &mut out, Size::default(), scale, scale, interpolation)?;
    Ok(out)
}

/// The image to draw: the first pair at or after `frame`, or the last pair
/// in the file. A file cut off inside a record (a killed recorder) is read
/// up to there.
pub fn find_view(recording: &Path, frame: Option<u64>) -> Result<View, OverlayError> {
    let mut reader = ViewReader::open(recording)?;
    let mut last: Option<View> = None;
    loop {
        match reader.next_view() {
            Ok(Some(view)) => {
                if frame.is_some_and(|f| view.frame >= f) {
                    return Ok(view);
                }
                last = Some(view);
            }
            Ok(None) => break,
            Err(ReadStop::Truncated) => {
                tracing::warn!(
                    path = %recording.display(),
                    "the recording ends inside a record (cut off?); read up to there"
                );
                break;
            }
            Err(ReadStop::Error(e)) => return Err(e),
        }
    }
    let reader = reader.state;
    match (last, frame) {
        (Some(view), None) => Ok(view),
        (last, _) => {
            let reason = if !reader.seen_image || !reader.seen_annotations {
                format!(
                    "no {IMAGE_SCHEMA} on {IMAGE_TOPIC} with {ANNOTATIONS_SCHEMA} on {ANNOTATIONS_TOPIC} \
                     (the live view's channels, which sim --mcap and run --mcap record)"
                )
            } else if let (Some(f), Some(last)) = (frame, &last) {
                format!("no view image at or after frame {f} (the last is frame {})", last.frame)
            } else {
                format!("no {IMAGE_SCHEMA} and {ANNOTATIONS_SCHEMA} share a log time")
            };
            Err(OverlayError::Recording { path: recording.to_path_buf(), reason })
        }
    }
}

enum ReadStop {
    /// The file ends inside a record.
    Truncated,
    Error(OverlayError),
}

/// Streams the file's records and pairs images with annotations.
struct ViewReader {
    file: BufReader<File>,
    reader: LinearReader,
    state: PairState,
}

#[derive(Default)]
struct PairState {
    path: PathBuf,
    /// Schema id → name.
    schemas: std::collections::HashMap<u16, String>,
    image_channels: std::collections::HashSet<u16>,
    annotation_channels: std::collections::HashSet<u16>,
    seen_image: bool,
    seen_annotations: bool,
    /// The latest image not yet paired: log time, sequence, message bytes.
    image: Option<(u64, u32, Vec<u8>)>,
    /// The latest annotations not yet paired: log time, message bytes.
    annotations: Option<(u64, Vec<u8>)>,
}

impl ViewReader {
    fn open(path: &Path) -> Result<Self, OverlayError> {
        let read_err = |source| OverlayError::Read { path: path.to_path_buf(), source };
        let mut file = BufReader::with_capacity(READ_SIZE, File::open(path).map_err(read_err)?);
        let mut magic = [0u8; 8];
        let n = read_full(&mut file, &mut magic).map_err(read_err)?;
        if n < 8 || magic != *mcap::MAGIC {
            return Err(OverlayError::Recording {
                path: path.to_path_buf(),
                reason: "not an MCAP file (it does not start with the MCAP magic bytes)".into(),
            });
        }
        let file = BufReader::with_capacity(READ_SIZE, File::open(path).map_err(read_err)?);
        let reader = LinearReader::new_with_options(
            LinearReaderOptions::default().with_record_length_limit(RECORD_LENGTH_LIMIT),
        );
        Ok(Self { file, reader, state: PairState { path: path.to_path_buf(), ..PairState::default() } })
    }

    /// The next image with its annotations, in file order.
    fn next_view(&mut self) -> Result<Option<View>, ReadStop> {
        while let Some(event) = self.reader.next_event() {
            let event = match event {
                Ok(e) => e,
                Err(mcap::McapError::UnexpectedEof) => return Err(ReadStop::Truncated),
                Err(e) => return Err(ReadStop::Error(self.state.bad(format!("corrupt: {e}")))),
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let buf = self.reader.insert(need.clamp(1, READ_SIZE));
                    let n = read_full(&mut self.file, buf).map_err(|source| {
                        ReadStop::Error(OverlayError::Read { path: self.state.path.clone(), source })
                    })?;
                    self.reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if let Some(view) = self.state.on_record(opcode, data).map_err(ReadStop::Error)? {
                        return Ok(Some(view));
                    }
                }
            }
        }
        Ok(None)
    }
}

impl PairState {
    fn bad(&self, reason: String) -> OverlayError {
        OverlayError::Recording { path: self.path.clone(), reason }
    }

    fn on_record(&mut self, opcode: u8, data: &[u8]) -> Result<Option<View>, OverlayError> {
        let record = mcap::parse_record(opcode, data)
            .map_err(|e| self.bad(format!("corrupt record (opcode {opcode:#04x}): {e}")))?;
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(ch) => {
                let wanted = match ch.topic.as_str() {
                    IMAGE_TOPIC => IMAGE_SCHEMA,
                    ANNOTATIONS_TOPIC => ANNOTATIONS_SCHEMA,
                    _ => return Ok(None),
                };
                let schema = self.schemas.get(&ch.schema_id).map_or("", String::as_str);
                if schema != wanted || ch.message_encoding != "protobuf" {
                    return Err(self.bad(format!(
                        "topic {} has schema {schema:?} in {:?}; the overlay reads {wanted} in protobuf",
                        ch.topic, ch.message_encoding
                    )));
                }
                if wanted == IMAGE_SCHEMA {
                    self.image_channels.insert(ch.id);
                } else {
                    self.annotation_channels.insert(ch.id);
                }
            }
            Record::Message { header, data } => {
                let t = header.log_time;
                if self.image_channels.contains(&header.channel_id) {
                    self.seen_image = true;
                    self.image = Some((t, header.sequence, data.into_owned()));
                } else if self.annotation_channels.contains(&header.channel_id) {
                    self.seen_annotations = true;
                    self.annotations = Some((t, data.into_owned()));
                } else {
                    return Ok(None);
                }
                return self.pair();
            }
            _ => {}
        }
        Ok(None)
    }

    /// The image and annotations held, if they carry one log time.
    fn pair(&mut self) -> Result<Option<View>, OverlayError> {
        let same = matches!((&self.image, &self.annotations), (Some((a, ..)), Some((b, _))) if a == b);
        if !same {
            return Ok(None);
        }
        let (Some((t, seq, image)), Some((_, annotations))) = (self.image.take(), self.annotations.take())
        else {
            return Ok(None);
        };
        let at = |what: &str, e: String| self.bad(format!("{what} logged at {t} ns does not decode: {e}"));
        let image = CompressedImage::decode(&image[..]).map_err(|e| at(IMAGE_SCHEMA, e.to_string()))?;
        let annotations =
            ImageAnnotations::decode(&annotations[..]).map_err(|e| at(ANNOTATIONS_SCHEMA, e.to_string()))?;
        let frame = annotations
            .metadata
            .iter()
            .find(|kv| kv.key == "frame")
            .and_then(|kv| kv.value.parse().ok())
            .unwrap_or(u64::from(seq));
        Ok(Some(View { frame, log_time_ns: t, image, annotations }))
    }
}

/// An RGBA colour (components 0-1) as OpenCV's BGR scalar and its opacity.
fn bgr(c: Option<&Color>) -> (Scalar, f64) {
    let c = c.copied().unwrap_or(Color { r: 0.0, g: 0.0, b: 0.0, a: 0.0 });
    let u = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round();
    (Scalar::new(u(c.b), u(c.g), u(c.r), 0.0), c.a.clamp(0.0, 1.0))
}

/// An annotation's point in OpenCV's fixed-point pixels (see the module doc).
fn fixed(p: &Point2) -> Point {
    Point::new(((p.x - 0.5) * ONE).round() as i32, ((p.y - 0.5) * ONE).round() as i32)
}

/// A stroke width: at least one pixel.
fn width(thickness: f64) -> i32 {
    (thickness.round() as i32).max(1)
}

/// Draws with `paint` at opacity `alpha`: opaque straight onto `img`, else
/// on a copy blended back (what a viewer's alpha compositing gives).
fn with_alpha(
    img: &mut Mat,
    alpha: f64,
    paint: impl FnOnce(&mut Mat) -> opencv::Result<()>,
) -> opencv::Result<()> {
    if alpha <= 0.0 {
        return Ok(());
    }
    if alpha >= 1.0 {
        return paint(img);
    }
    let mut layer = img.try_clone()?;
    paint(&mut layer)?;
    let mut out = Mat::default();
    core::add_weighted(&layer, alpha, &*img, 1.0 - alpha, 0.0, &mut out, -1)?;
    *img = out;
    Ok(())
}

/// Hershey fonts have ASCII only: the separator dot becomes a bar, other
/// characters outside ASCII a question mark.
fn ascii(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c == '·' {
                '|'
            } else if c.is_ascii() {
                c
            } else {
                '?'
            }
        })
        .collect()
}

/// Draws `a` onto the BGR image `img` in the order a viewer layers them:
/// points and lines, then circles, then text.
pub fn draw(img: &mut Mat, a: &ImageAnnotations) -> opencv::Result<()> {
    let aa = imgproc::LINE_AA;
    for p in &a.points {
        let pts: Vec<Point> = p.points.iter().map(fixed).collect();
        let (outline, outline_alpha) = bgr(p.outline_color.as_ref());
        let kind = PointsType::try_from(p.r#type).unwrap_or(PointsType::Unknown);
        match kind {
            PointsType::Points => {
                // Each point a dot `thickness` across, in its own colour if given.
                for (i, q) in pts.iter().enumerate() {
                    let (c, alpha) =
                        p.outline_colors.get(i).map_or((outline, outline_alpha), |c| bgr(Some(c)));
                    let r = (p.thickness.max(1.0) / 2.0 * ONE).round() as i32;
                    with_alpha(img, alpha, |m| imgproc::circle(m, *q, r, c, -1, aa, SHIFT))?;
                }
            }
            PointsType::LineLoop | PointsType::LineStrip => {
                let closed = kind == PointsType::LineLoop;
                let poly = Vector::<Vector<Point>>::from_iter([Vector::from_slice(&pts)]);
                if closed {
                    let (fill, fill_alpha) = bgr(p.fill_color.as_ref());
                    with_alpha(img, fill_alpha, |m| {
                        imgproc::fill_poly(m, &poly, fill, aa, SHIFT, Point::default())
                    })?;
                }
                let w = width(p.thickness);
                with_alpha(img, outline_alpha, |m| {
                    imgproc::polylines(m, &poly, closed, outline, w, aa, SHIFT)
                })?;
            }
            PointsType::LineList => {
                let w = width(p.thickness);
                for pair in pts.chunks_exact(2) {
                    with_alpha(img, outline_alpha, |m| {
                        imgproc::line(m, pair[0], pair[1], outline, w, aa, SHIFT)
                    })?;
                }
            }
            PointsType::Unknown => {}
        }
    }
    for c in &a.circles {
        let Some(centre) = c.position.as_ref() else { continue };
        let centre = fixed(centre);
        let r = (c.diameter / 2.0 * ONE).round() as i32;
        let (fill, fill_alpha) = bgr(c.fill_color.as_ref());
        with_alpha(img, fill_alpha, |m| imgproc::circle(m, centre, r, fill, -1, aa, SHIFT))?;
        let (outline, outline_alpha) = bgr(c.outline_color.as_ref());
        let w = width(c.thickness);
        with_alpha(img, outline_alpha, |m| imgproc::circle(m, centre, r, outline, w, aa, SHIFT))?;
    }
    for t in &a.texts {
        let Some(pos) = t.position.as_ref() else { continue };
        let text = ascii(&t.text);
        let font = imgproc::FONT_HERSHEY_SIMPLEX;
        let height = (t.font_size.round() as i32).max(6);
        let scale = imgproc::get_font_scale_from_height(font, height, 1)?;
        let stroke = if height >= 14 { 2 } else { 1 };
        let mut baseline = 0;
        let size = imgproc::get_text_size(&text, font, scale, stroke, &mut baseline)?;
        // The position is the label's bottom-left corner.
        let (x, y) = ((pos.x - 0.5).round() as i32, (pos.y - 0.5).round() as i32);
        let pad = 3;
        let back =
            Rect::new(x - pad, y - size.height - pad, size.width + 2 * pad, size.height + baseline + 2 * pad);
        let (background, back_alpha) = bgr(t.background_color.as_ref());
        with_alpha(img, back_alpha, |m| imgproc::rectangle(m, back, background, -1, imgproc::LINE_8, 0))?;
        let (colour, alpha) = bgr(t.text_color.as_ref());
        with_alpha(img, alpha, |m| {
            imgproc::put_text(m, &text, Point::new(x, y), font, scale, colour, stroke, aa, false)
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::messages::{CircleAnnotation, PointsAnnotation, TextAnnotation};
    use opencv::core::Vec3b;

    fn grey(w: i32, h: i32) -> Mat {
        Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(100.0)).unwrap()
    }

    fn px(img: &Mat, x: i32, y: i32) -> [u8; 3] {
        img.at_2d::<Vec3b>(y, x).unwrap().0
    }

    const GREEN: Color = Color { r: 0.0, g: 1.0, b: 0.0, a: 1.0 };

    #[test]
    fn a_circle_is_drawn_round_its_centre_in_foxglove_coordinates() {
        let mut img = grey(64, 64);
        let a = ImageAnnotations {
            circles: vec![CircleAnnotation {
                // The centre of pixel (32, 20) in Foxglove's coordinates.
                position: Some(Point2 { x: 32.5, y: 20.5 }),
                diameter: 20.0,
                thickness: 2.0,
                fill_color: Some(Color { a: 0.0, ..GREEN }),
                outline_color: Some(GREEN),
                ..CircleAnnotation::default()
            }],
            ..ImageAnnotations::default()
        };
        draw(&mut img, &a).unwrap();
        // On the outline, 10 px left, right, above and below: green.
        for (x, y) in [(22, 20), (42, 20), (32, 10), (32, 30)] {
            let [b, g, r] = px(&img, x, y);
            assert!(g > 180 && b < 90 && r < 90, "({x}, {y}) = {:?}", [b, g, r]);
        }
        // The centre (a transparent fill) and far away: untouched.
        assert_eq!(px(&img, 32, 20), [100, 100, 100]);
        assert_eq!(px(&img, 5, 60), [100, 100, 100]);
    }

    #[test]
    fn a_line_loop_and_a_shaded_label_are_drawn() {
        let mut img = grey(100, 80);
        let corner = |x, y| Point2 { x, y };
        let a = ImageAnnotations {
            points: vec![PointsAnnotation {
                r#type: PointsType::LineLoop as i32,
                points: vec![corner(50.0, 40.0), corner(90.0, 40.0), corner(90.0, 70.0), corner(50.0, 70.0)],
                outline_color: Some(Color { r: 1.0, g: 1.0, b: 0.0, a: 1.0 }),
                thickness: 1.0,
                ..PointsAnnotation::default()
            }],
            texts: vec![TextAnnotation {
                position: Some(corner(4.0, 20.0)),
                text: "held · 3 LEDs".into(),
                font_size: 12.0,
                text_color: Some(Color { r: 1.0, g: 1.0, b: 1.0, a: 1.0 }),
                background_color: Some(Color { r: 0.0, g: 0.0, b: 0.0, a: 0.5 }),
                ..TextAnnotation::default()
            }],
            ..ImageAnnotations::default()
        };
        draw(&mut img, &a).unwrap();
        // The box's top edge (y = 40 in Foxglove's coordinates) is yellow (BGR 0, 255, 255).
        let [b, g, r] = px(&img, 70, 39);
        assert!(b < 120 && g > 160 && r > 160, "{:?}", [b, g, r]);
        // Inside the box and outside: untouched.
        assert_eq!(px(&img, 70, 55), [100, 100, 100]);
        // The label's background halves the grey; some of its pixels are white text.
        let row: Vec<[u8; 3]> = (2..60).map(|x| px(&img, x, 19)).collect();
        assert!(row.contains(&[50, 50, 50]), "{row:?}");
        assert!(row.iter().any(|p| p[0] > 150), "no text drawn: {row:?}");
        assert_eq!(ascii("a · b é"), "a | b ?");
    }
}
