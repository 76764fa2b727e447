//! Hot photosites: found in dark frames, replaced by their neighbours.
//!
//! A sensor's hot sites read high whatever light falls on them, at the same
//! places in every frame. Through a Bayer mosaic a hot red site demosaics
//! into a red-dominant spot a few pixels wide, as bright as a far LED, which
//! nothing in the detector can tell from one (`docs/vision.md`, "Hot
//! pixels"). A camera whose own defect correction is on removes them; for
//! one without it the operator caps the lens, `aar-hil defect-map` finds the
//! sites that stay bright in the dark frames ([`DarkStack`]), and the vision
//! replaces each by the median of its unflagged neighbours of the same
//! colour before demosaicing ([`DefectMap::correct`]), which is what a
//! camera's correction does (`docs/defect-map.md`).

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{CameraError, Frame, PixelFormat};

/// Dark frames asked for by default: enough that a site must read high in
/// most of them, where one frame's noise or a cosmic-ray hit is in one.
pub const DEFAULT_DARK_FRAMES: u32 = 30;
/// Fewest dark frames a map is made from.
pub const MIN_DARK_FRAMES: usize = 5;
/// The smallest excess over the dark level, DN, that makes a site hot by
/// default: far above an 8-bit sensor's dark noise (about 1 DN), and about
/// the contrast of the faintest far LED the detector's second tier finds.
pub const DEFAULT_MIN_EXCESS_DN: f64 = 16.0;
/// A site is hot when its median dark level stands this many times the
/// frames' dark noise (σ, from their median absolute deviation) above the
/// dark level, if that is more than the minimum excess.
pub const EXCESS_SIGMAS: f64 = 6.0;
/// Dark frames whose dark level is above this many DN are not dark (the
/// lens not capped, or a light leak), and give no map.
pub const MAX_DARK_LEVEL_DN: f64 = 64.0;
/// A map holding more than this share of the sensor's sites comes from
/// frames that are not dark everywhere; none is made.
pub const MAX_HOT_SHARE: f64 = 0.05;

/// What makes a map fail to be made or used.
#[derive(Debug, thiserror::Error)]
pub enum DefectError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Parse { path: String, reason: String },
    #[error(
        "dark frame {seq}: {width}x{height} {format:?}, where the first was {first_width}x{first_height} {first_format:?}"
    )]
    Mixed {
        seq: u64,
        width: u32,
        height: u32,
        format: PixelFormat,
        first_width: u32,
        first_height: u32,
        first_format: PixelFormat,
    },
    #[error("{got} dark frames; a map needs at least {MIN_DARK_FRAMES}")]
    TooFew { got: usize },
    #[error(
        "these frames are not dark: their dark level is {level_dn:.1} DN (more than {MAX_DARK_LEVEL_DN} DN); \
         cap the lens and take them at the rig's exposure and gain"
    )]
    NotDark { level_dn: f64 },
    #[error(
        "{hot} of {sites} sites ({share:.1} %) read above {threshold_dn:.1} DN: more than {max:.0} % of a sensor \
         is not hot sites but light reaching it; cap the lens",
        share = 100.0 * *hot as f64 / *sites as f64, max = 100.0 * MAX_HOT_SHARE
    )]
    NotDarkEverywhere { hot: usize, sites: usize, threshold_dn: f64 },
    #[error(
        "the defect map is for {map_width}x{map_height} {map_format:?} frames; frame {seq} is {width}x{height} {format:?}"
    )]
    WrongFrame {
        seq: u64,
        width: u32,
        height: u32,
        format: PixelFormat,
        map_width: u32,
        map_height: u32,
        map_format: PixelFormat,
    },
}

impl From<DefectError> for CameraError {
    fn from(e: DefectError) -> Self {
        CameraError::Config { key: "camera.defect_map".into(), reason: e.to_string() }
    }
}

/// One hot site: where, in which channel, and the median level it read in
/// the dark frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(from = "[u32; 4]", into = "[u32; 4]")]
pub struct HotSite {
    pub x: u32,
    pub y: u32,
    /// The channel of a BGR pixel (0 blue, 1 green, 2 red): a demosaiced
    /// hot site spreads over its neighbours in its own colour's plane only.
    /// 0 for a mosaic or a mono frame.
    pub channel: u8,
    pub dark_dn: u8,
}

impl From<[u32; 4]> for HotSite {
    fn from([x, y, channel, dn]: [u32; 4]) -> Self {
        Self { x, y, channel: channel.min(255) as u8, dark_dn: dn.min(255) as u8 }
    }
}

impl From<HotSite> for [u32; 4] {
    fn from(s: HotSite) -> Self {
        [s.x, s.y, u32::from(s.channel), u32::from(s.dark_dn)]
    }
}

/// A map as `aar-hil defect-map` writes it (TOML), and as a recording
/// keeps it (JSON, `telemetry::chain_record`): checked only when made a
/// [`DefectMap`] ([`DefectMap::from_file`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefectMapFile {
    pub width_px: u32,
    pub height_px: u32,
    /// A GenICam pixel format name (`BayerRG8`, `Mono8`, `BGR8`, …): the
    /// frames the map corrects.
    pub pixel_format: String,
    pub dark_frames: u32,
    pub dark_level_dn: f64,
    pub dark_noise_dn: f64,
    pub threshold_dn: f64,
    /// x, y, channel, median dark level (DN).
    pub sites: Vec<HotSite>,
}

/// The hot sites of one sensor at one exposure and gain.
#[derive(Debug, Clone, PartialEq)]
pub struct DefectMap {
    pub width_px: u32,
    pub height_px: u32,
    pub pixel_format: PixelFormat,
    /// How many dark frames it was made from.
    pub dark_frames: u32,
    /// The median of the sites' median dark levels, DN.
    pub dark_level_dn: f64,
    /// One dark frame's noise about that level (1.4826 × its median
    /// absolute deviation), DN.
    pub dark_noise_dn: f64,
    /// A site reading more than this above `dark_level_dn` was taken as hot.
    pub threshold_dn: f64,
    /// In row order.
    pub sites: Vec<HotSite>,
    /// Whether each byte of a frame is a site, row-major (not in the file).
    flagged: Arc<[bool]>,
}

impl DefectMap {
    fn with_sites(mut self) -> Self {
        self.sites.sort_by_key(|s| (s.y, s.x, s.channel));
        let c = self.pixel_format.bytes_per_pixel();
        let mut flagged = vec![false; self.width_px as usize * self.height_px as usize * c];
        for s in &self.sites {
            flagged[(s.y as usize * self.width_px as usize + s.x as usize) * c + usize::from(s.channel)] =
                true;
        }
        self.flagged = flagged.into();
        self
    }

    /// Reads a map `aar-hil defect-map` wrote.
    pub fn load(path: &Path) -> Result<Self, DefectError> {
        let p = || path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DefectError::Io { path: p(), source })?;
        let f: DefectMapFile =
            toml::from_str(&text).map_err(|e| DefectError::Parse { path: p(), reason: e.to_string() })?;
        Self::from_file(f, &p())
    }

    /// The map `f` holds, checked (a known pixel format, a sensor's size,
    /// sites inside it); `origin` names where it came from in the errors.
    pub fn from_file(f: DefectMapFile, origin: &str) -> Result<Self, DefectError> {
        let bad = |reason: String| DefectError::Parse { path: origin.to_string(), reason };
        let pixel_format = PixelFormat::from_genicam_name(&f.pixel_format).ok_or_else(|| {
            bad(format!(
                "pixel_format {:?}: expected one of {}",
                f.pixel_format,
                PixelFormat::ALL.map(PixelFormat::genicam_name).join(", ")
            ))
        })?;
        if f.width_px == 0 || f.height_px == 0 || f.width_px > 1 << 15 || f.height_px > 1 << 15 {
            return Err(bad(format!("{}x{} is not a sensor's size", f.width_px, f.height_px)));
        }
        let channels = pixel_format.bytes_per_pixel();
        if let Some(s) = f.sites.iter().find(|s| s.x >= f.width_px || s.y >= f.height_px) {
            return Err(bad(format!("site ({}, {}) lies outside {}x{}", s.x, s.y, f.width_px, f.height_px)));
        }
        if let Some(s) = f.sites.iter().find(|s| usize::from(s.channel) >= channels) {
            return Err(bad(format!(
                "site ({}, {}): channel {} of a {channels}-channel frame",
                s.x, s.y, s.channel
            )));
        }
        Ok(Self {
            width_px: f.width_px,
            height_px: f.height_px,
            pixel_format,
            dark_frames: f.dark_frames,
            dark_level_dn: f.dark_level_dn,
            dark_noise_dn: f.dark_noise_dn,
            threshold_dn: f.threshold_dn,
            sites: f.sites,
            flagged: Arc::from(Vec::new()),
        }
        .with_sites())
    }

    /// The map as its file holds it.
    #[must_use]
    pub fn to_file(&self) -> DefectMapFile {
        DefectMapFile {
            width_px: self.width_px,
            height_px: self.height_px,
            pixel_format: self.pixel_format.genicam_name().into(),
            dark_frames: self.dark_frames,
            dark_level_dn: self.dark_level_dn,
            dark_noise_dn: self.dark_noise_dn,
            threshold_dn: self.threshold_dn,
            sites: self.sites.clone(),
        }
    }

    /// Writes the map as TOML, with a header saying what it is.
    pub fn save(&self, path: &Path) -> Result<(), DefectError> {
        let p = || path.display().to_string();
        let body = toml::to_string(&self.to_file())
            .map_err(|e| DefectError::Parse { path: p(), reason: e.to_string() })?;
        let text = format!(
            "# Hot photosites found in dark frames by `aar-hil defect-map` (docs/defect-map.md).\n\
             # Valid for the exposure and gain the frames were taken at; sites are x, y, channel, median dark DN.\n{body}"
        );
        std::fs::write(path, text).map_err(|source| DefectError::Io { path: p(), source })
    }

    /// Sites as a share of the sensor's (of its pixels' channels, for BGR).
    #[must_use]
    pub fn hot_share(&self) -> f64 {
        let bytes =
            f64::from(self.width_px) * f64::from(self.height_px) * self.pixel_format.bytes_per_pixel() as f64;
        self.sites.len() as f64 / bytes
    }

    /// Whether `frame` is one this map is for.
    pub fn check(&self, frame: &Frame) -> Result<(), DefectError> {
        self.fits(frame.seq, frame.width, frame.height, frame.format)
    }

    /// Whether frame `seq` of `width` × `height` `format` is one this map is for.
    pub fn fits(&self, seq: u64, width: u32, height: u32, format: PixelFormat) -> Result<(), DefectError> {
        if (width, height, format) == (self.width_px, self.height_px, self.pixel_format) {
            return Ok(());
        }
        Err(DefectError::WrongFrame {
            seq,
            width,
            height,
            format,
            map_width: self.width_px,
            map_height: self.height_px,
            map_format: self.pixel_format,
        })
    }

    /// `frame` with every hot site replaced from its neighbours of the same
    /// colour that are not sites themselves, two pixels away in a Bayer
    /// mosaic (the nearest of its own colour filter), one pixel away
    /// otherwise (in its own channel of a BGR frame): the mean of the four
    /// along its row and column (bilinear, as a demosaic interpolates) when
    /// at least two of them are clear, else the median of the eight around
    /// it; where all of those are sites (a cluster, or a hot site a demosaic
    /// spread), the ring one step further out, up to three steps.
    pub fn correct(&self, frame: &Frame) -> Result<Frame, DefectError> {
        self.check(frame)?;
        let mut data = frame.data.to_vec();
        self.correct_in_place(&mut data);
        Ok(Frame { data: data.into(), ..frame.clone() })
    }

    /// [`Self::correct`] on a frame's bytes (`width_px × height_px` pixels
    /// of `pixel_format`).
    pub fn correct_in_place(&self, data: &mut [u8]) {
        let (w, h) = (self.width_px as i64, self.height_px as i64);
        let step = if self.pixel_format.is_bayer() { 2i64 } else { 1 };
        let channels = self.pixel_format.bytes_per_pixel();
        let mut values: Vec<u8> = Vec::with_capacity(8);
        for s in &self.sites {
            let (x, y, c) = (i64::from(s.x), i64::from(s.y), usize::from(s.channel));
            // The four nearest of its colour along the rows and columns
            // first (bilinear), as a demosaic would interpolate it.
            values.clear();
            for (dx, dy) in [(-step, 0), (step, 0), (0, -step), (0, step)] {
                let (nx, ny) = (x + dx, y + dy);
                if nx >= 0 && ny >= 0 && nx < w && ny < h {
                    let at = (ny * w + nx) as usize * channels + c;
                    if !self.flagged[at] {
                        values.push(data[at]);
                    }
                }
            }
            if values.len() >= 2 {
                let mean = values.iter().map(|&v| u32::from(v)).sum::<u32>() as f64 / values.len() as f64;
                data[(y * w + x) as usize * channels + c] = mean.round() as u8;
                continue;
            }
            for ring in 1..=3i64 {
                values.clear();
                let d = step * ring;
                for dy in [-d, 0, d] {
                    for dx in [-d, 0, d] {
                        let (nx, ny) = (x + dx, y + dy);
                        if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w || ny >= h {
                            continue;
                        }
                        let at = (ny * w + nx) as usize * channels + c;
                        if !self.flagged[at] {
                            values.push(data[at]);
                        }
                    }
                }
                if !values.is_empty() {
                    break;
                }
            }
            if let Some(m) = median_u8(&mut values) {
                data[(y * w + x) as usize * channels + c] = m;
            }
        }
    }
}

/// The median of `v` (the mean of the two middle values of an even count,
/// rounded), `None` when empty.
fn median_u8(v: &mut [u8]) -> Option<u8> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        ((u16::from(v[n / 2 - 1]) + u16::from(v[n / 2])).div_ceil(2)) as u8
    })
}

/// How a map is found in dark frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FindOptions {
    /// The smallest excess over the dark level that makes a site hot, DN.
    pub min_excess_dn: f64,
}

impl Default for FindOptions {
    fn default() -> Self {
        Self { min_excess_dn: DEFAULT_MIN_EXCESS_DN }
    }
}

/// Dark frames gathered for a map: each site's level in each frame (each
/// channel of a BGR pixel on its own).
#[derive(Debug, Default)]
pub struct DarkStack {
    first: Option<(u32, u32, PixelFormat)>,
    frames: Vec<Vec<u8>>,
}

impl DarkStack {
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Frames gathered so far.
    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Adds one dark frame; all must have the first one's size and format.
    pub fn push(&mut self, frame: &Frame) -> Result<(), DefectError> {
        let this = (frame.width, frame.height, frame.format);
        let first = *self.first.get_or_insert(this);
        if this != first {
            return Err(DefectError::Mixed {
                seq: frame.seq,
                width: frame.width,
                height: frame.height,
                format: frame.format,
                first_width: first.0,
                first_height: first.1,
                first_format: first.2,
            });
        }
        self.frames.push(frame.data.to_vec());
        Ok(())
    }

    /// The map: every site whose median level over the frames stands more
    /// than the threshold above the dark level (the median of those medians):
    /// `max(min_excess_dn, 6 σ)`, σ one frame's dark noise.
    pub fn map(&self, opts: FindOptions) -> Result<DefectMap, DefectError> {
        let Some((w, h, format)) = self.first else { return Err(DefectError::TooFew { got: 0 }) };
        let n = self.frames.len();
        if n < MIN_DARK_FRAMES {
            return Err(DefectError::TooFew { got: n });
        }
        let sites = self.frames[0].len();
        let mut column = vec![0u8; n];
        let mut medians = vec![0u8; sites];
        for (i, m) in medians.iter_mut().enumerate() {
            for (c, f) in column.iter_mut().zip(&self.frames) {
                *c = f[i];
            }
            *m = median_u8(&mut column).unwrap_or(0);
        }
        let level = histogram_median(&medians);
        // One frame's noise: its median absolute deviation from the dark
        // level, as a Gaussian's σ.
        let mut deviations = [0u64; 256];
        for &v in &self.frames[0] {
            deviations[(f64::from(v) - level).abs().round().min(255.0) as usize] += 1;
        }
        let mad = histogram_quantile(&deviations, 0.5);
        let sigma = 1.4826 * mad;
        if level > MAX_DARK_LEVEL_DN {
            return Err(DefectError::NotDark { level_dn: level });
        }
        let threshold = opts.min_excess_dn.max(EXCESS_SIGMAS * sigma);
        let hot: Vec<HotSite> = medians
            .iter()
            .enumerate()
            .filter(|&(_, &m)| f64::from(m) - level > threshold)
            .map(|(i, &m)| {
                let (px, channel) = (i / format.bytes_per_pixel(), i % format.bytes_per_pixel());
                HotSite {
                    x: (px % w as usize) as u32,
                    y: (px / w as usize) as u32,
                    channel: channel as u8,
                    dark_dn: m,
                }
            })
            .collect();
        if hot.len() as f64 > MAX_HOT_SHARE * sites as f64 {
            return Err(DefectError::NotDarkEverywhere { hot: hot.len(), sites, threshold_dn: threshold });
        }
        Ok(DefectMap {
            width_px: w,
            height_px: h,
            pixel_format: format,
            dark_frames: n as u32,
            dark_level_dn: level,
            dark_noise_dn: sigma,
            threshold_dn: threshold,
            sites: hot,
            flagged: Arc::from(Vec::new()),
        }
        .with_sites())
    }
}

fn histogram_median(v: &[u8]) -> f64 {
    let mut hist = [0u64; 256];
    for &x in v {
        hist[x as usize] += 1;
    }
    histogram_quantile(&hist, 0.5)
}

/// The smallest value whose cumulative count reaches `q` of the total.
fn histogram_quantile(hist: &[u64; 256], q: f64) -> f64 {
    let total: u64 = hist.iter().sum();
    let want = (q * total as f64).ceil().max(1.0) as u64;
    let mut seen = 0;
    for (v, &c) in hist.iter().enumerate() {
        seen += c;
        if seen >= want {
            return v as f64;
        }
    }
    255.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark mosaic: level 4 DN with ±2 DN of hashed noise, and `hot` sites
    /// reading their level whatever the noise.
    fn dark(seq: u64, w: u32, h: u32, hot: &[(u32, u32, u8)]) -> Frame {
        let mut data: Vec<u8> = (0..w * h)
            .map(|i| {
                let z = (u64::from(i) ^ (seq << 32)).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 59;
                (2 + z % 5) as u8
            })
            .collect();
        for &(x, y, v) in hot {
            data[(y * w + x) as usize] = v;
        }
        Frame::new(seq, w, h, PixelFormat::BayerRg8, data, 0).unwrap()
    }

    #[test]
    fn hot_sites_are_found_in_dark_frames_and_a_flash_in_one_is_not() {
        let hot = [(3, 4, 200), (10, 11, 40), (0, 0, 255), (31, 23, 90)];
        let mut stack = DarkStack::new();
        for seq in 0..9 {
            let mut sites = hot.to_vec();
            // A cosmic-ray hit in one frame only.
            if seq == 4 {
                sites.push((20, 6, 250));
            }
            stack.push(&dark(seq, 32, 24, &sites)).unwrap();
        }
        let map = stack.map(FindOptions::default()).unwrap();
        let found: Vec<(u32, u32, u8)> = map.sites.iter().map(|s| (s.x, s.y, s.dark_dn)).collect();
        assert_eq!(found, vec![(0, 0, 255), (3, 4, 200), (10, 11, 40), (31, 23, 90)]);
        assert!((3.0..=5.0).contains(&map.dark_level_dn), "dark level {}", map.dark_level_dn);
        assert_eq!(map.threshold_dn, DEFAULT_MIN_EXCESS_DN);
    }

    #[test]
    fn frames_that_are_not_dark_give_no_map() {
        let mut lit = DarkStack::new();
        for seq in 0..6 {
            let f = Frame::new(seq, 8, 8, PixelFormat::Mono8, vec![120u8; 64], 0).unwrap();
            lit.push(&f).unwrap();
        }
        assert!(matches!(lit.map(FindOptions::default()), Err(DefectError::NotDark { .. })));
        // Dark but for a lit tenth of the sensor.
        let mut leak = DarkStack::new();
        for seq in 0..6 {
            let data: Vec<u8> = (0..100).map(|i| if i < 10 { 90 } else { 3 }).collect();
            leak.push(&Frame::new(seq, 10, 10, PixelFormat::Mono8, data, 0).unwrap()).unwrap();
        }
        assert!(matches!(leak.map(FindOptions::default()), Err(DefectError::NotDarkEverywhere { .. })));
        let mut few = DarkStack::new();
        few.push(&dark(0, 8, 8, &[])).unwrap();
        assert!(matches!(few.map(FindOptions::default()), Err(DefectError::TooFew { got: 1 })));
        let mixed = few.push(&Frame::new(1, 8, 8, PixelFormat::Mono8, vec![0u8; 64], 0).unwrap());
        assert!(matches!(mixed, Err(DefectError::Mixed { .. })));
    }

    /// A map of `sites` as a dark stack would give it.
    fn map_of(w: u32, h: u32, pixel_format: PixelFormat, sites: Vec<HotSite>) -> DefectMap {
        DefectMap {
            width_px: w,
            height_px: h,
            pixel_format,
            dark_frames: 9,
            dark_level_dn: 4.0,
            dark_noise_dn: 1.0,
            threshold_dn: 16.0,
            sites,
            flagged: Arc::from(Vec::new()),
        }
        .with_sites()
    }

    #[test]
    fn a_hot_site_takes_the_median_of_its_own_colour() {
        // A red site in a mosaic whose red sites read 50, greens 100, blues 20.
        let (w, h) = (12u32, 10u32);
        let mut data: Vec<u8> = (0..w * h)
            .map(|i| match ((i / w) % 2, (i % w) % 2) {
                (0, 0) => 50,
                (1, 1) => 20,
                _ => 100,
            })
            .collect();
        // Two hot sites side by side on red (4, 4) and (6, 4), one on green (5, 5).
        for (x, y) in [(4u32, 4u32), (6, 4), (5, 5)] {
            data[(y * w + x) as usize] = 230;
        }
        let f = Frame::new(0, w, h, PixelFormat::BayerRg8, data, 0).unwrap();
        let sites = [(4, 4), (6, 4), (5, 5)].iter().map(|&(x, y)| HotSite { x, y, channel: 0, dark_dn: 230 });
        let map = map_of(w, h, PixelFormat::BayerRg8, sites.collect());
        let out = map.correct(&f).unwrap();
        assert!(out.data.iter().zip(f.data.iter()).enumerate().all(|(i, (a, b))| {
            let (x, y) = (i as u32 % w, i as u32 / w);
            let want = match (y % 2, x % 2) {
                (0, 0) => 50,
                (1, 1) => 20,
                _ => 100,
            };
            *a == want && (*b == want || matches!((x, y), (4, 4) | (6, 4) | (5, 5)))
        }));
        // A frame of another size is refused, naming both.
        let other = Frame::new(3, 8, 8, PixelFormat::BayerRg8, vec![0u8; 64], 0).unwrap();
        let e = map.correct(&other).unwrap_err().to_string();
        assert!(e.contains("12x10") && e.contains("8x8"), "{e}");
    }

    #[test]
    fn a_demosaiced_hot_site_is_filled_from_outside_its_spread() {
        // A BGR frame whose hot site spread over its 3x3 neighbours, all flagged.
        let (w, h) = (9u32, 9u32);
        let mut data = vec![0u8; (w * h * 3) as usize];
        for px in data.chunks_exact_mut(3) {
            px.copy_from_slice(&[200, 150, 40]);
        }
        let mut sites = Vec::new();
        for y in 3..6 {
            for x in 3..6 {
                data[((y * w + x) * 3 + 2) as usize] = 255;
                sites.push(HotSite { x, y, channel: 2, dark_dn: 120 });
            }
        }
        let f = Frame::new(0, w, h, PixelFormat::Bgr8, data, 0).unwrap();
        let map = map_of(w, h, PixelFormat::Bgr8, sites);
        let out = map.correct(&f).unwrap();
        assert!(out.data.chunks_exact(3).all(|p| p == [200, 150, 40]));
    }

    #[test]
    fn a_map_goes_through_its_file_unchanged() {
        let mut stack = DarkStack::new();
        for seq in 0..5 {
            stack.push(&dark(seq, 16, 8, &[(5, 2, 77), (15, 7, 201)])).unwrap();
        }
        let map = stack.map(FindOptions { min_excess_dn: 30.0 }).unwrap();
        let dir = std::env::temp_dir().join(format!("aar-hil-defects-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("defects.toml");
        map.save(&path).unwrap();
        let back = DefectMap::load(&path).unwrap();
        assert_eq!(back, map);
        assert_eq!(back.sites.len(), 2);
        std::fs::write(
            &path,
            "width_px = 4\nheight_px = 4\npixel_format = \"BayerRG8\"\ndark_frames = 5\n\
            dark_level_dn = 4.0\ndark_noise_dn = 1.0\nthreshold_dn = 16.0\nsites = [[4, 1, 0, 99]]\n",
        )
        .unwrap();
        let e = DefectMap::load(&path).unwrap_err().to_string();
        assert!(e.contains("outside 4x4"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
