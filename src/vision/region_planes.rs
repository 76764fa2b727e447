//! The per-pixel planes the chroma test starts from: the red dominance d of
//! each pixel of a region, which pixels are over-exposed to white, the
//! region's brightest channel value and the histogram of d's steps between
//! neighbours (the noise estimate of `LedDetector`'s threshold).
//!
//! Each is a function of the pixels alone, so within one frame a region
//! already measured need not be measured again: a frame searched for a
//! first lock is searched in the saliency region and then in the whole
//! frame, which holds it (about 70 % of the frame on the benchmark's
//! searching frame), and a tracked window may be searched twice with two
//! top-hat squares. The larger region copies the smaller's planes and
//! measures only the pixels around them; its histogram is the smaller's
//! plus the steps not inside it. The result is the same, bin for bin, as
//! measuring the whole region (a test below compares them).
//!
//! Frames are told apart by [`RegionPlanes::new_frame`], which the caller
//! makes at the start of each frame; without it nothing is kept.

use opencv::core::Rect;

use super::leds::{BgrView, red_dominance};

/// A pixel over-exposed to white: all three channels at or above this, DN.
const CORE_MIN_DN: u8 = 250;

/// The largest step |d(x+1) − d(x)| counted in its own bin (d spans
/// −255..255); larger ones are counted in the last.
const MAX_STEP_DN: usize = 510;

/// The histogram of |d(x+1, y) − d(x, y)| over a region, bin = DN.
pub(super) type StepHistogram = [u32; MAX_STEP_DN + 1];

/// What a region's planes give beyond the planes.
#[derive(Clone, Copy)]
pub(super) struct RegionStats {
    /// The brightest channel value of the region, DN.
    pub level: u8,
    pub steps: StepHistogram,
}

/// A region measured in the current frame.
#[derive(Clone, Copy)]
struct Measured {
    /// The frame's pixel buffer (address, width, height): a second guard,
    /// besides [`RegionPlanes::new_frame`], against reusing another frame's.
    frame: (usize, usize, usize),
    roi: Rect,
    stats: RegionStats,
}

/// Measures regions, keeping the last one of the frame for the next.
#[derive(Default)]
pub(super) struct RegionPlanes {
    /// Whether the caller marks its frames; nothing is kept otherwise.
    frames_marked: bool,
    last: Option<Measured>,
    /// The previous planes while a larger region copies them.
    spare_d: Vec<i16>,
    spare_core: Vec<bool>,
    /// A row's steps before they are counted.
    steps: Vec<u16>,
}

impl RegionPlanes {
    /// Starts a new frame: nothing measured before is reused.
    pub fn new_frame(&mut self) {
        self.frames_marked = true;
        self.last = None;
    }

    /// Fills `d` and `core` (region-sized, row-major) for `roi` of `img`
    /// (inside it) and returns the region's level and step histogram. The
    /// planes must be the ones this call filled last (they are reused when
    /// `roi` holds the region measured last in this frame).
    pub fn measure(
        &mut self,
        img: &BgrView<'_>,
        roi: Rect,
        d: &mut Vec<i16>,
        core: &mut Vec<bool>,
    ) -> RegionStats {
        let frame = (img.data.as_ptr() as usize, img.width, img.height);
        let planes_kept = |m: &Measured| d.len() == area(m.roi) && core.len() == area(m.roi);
        let inner = self.last.filter(|m| m.frame == frame && holds(roi, m.roi) && planes_kept(m));
        let stats = match inner {
            Some(m) if m.roi == roi => m.stats,
            Some(m) => self.around(img, roi, m, d, core),
            None => self.whole(img, roi, d, core),
        };
        self.last = self.frames_marked.then_some(Measured { frame, roi, stats });
        stats
    }

    /// Every pixel of `roi`.
    fn whole(&mut self, img: &BgrView<'_>, roi: Rect, d: &mut Vec<i16>, core: &mut Vec<bool>) -> RegionStats {
        let (w, h) = (roi.width as usize, roi.height as usize);
        d.resize(w * h, 0);
        core.resize(w * h, false);
        let mut counts = Counts::default();
        let mut level = 0;
        for y in 0..h {
            level = level.max(measure_row(img, roi, y, d, core, &mut counts, &mut self.steps));
        }
        RegionStats { level, steps: counts.sum() }
    }

    /// `roi`, which holds the region `inner` measured last: its planes are
    /// copied into place and only the pixels around them measured.
    fn around(
        &mut self,
        img: &BgrView<'_>,
        roi: Rect,
        inner: Measured,
        d: &mut Vec<i16>,
        core: &mut Vec<bool>,
    ) -> RegionStats {
        let (w, h) = (roi.width as usize, roi.height as usize);
        let (ix, iy) = ((inner.roi.x - roi.x) as usize, (inner.roi.y - roi.y) as usize);
        let (iw, ih) = (inner.roi.width as usize, inner.roi.height as usize);
        std::mem::swap(d, &mut self.spare_d);
        std::mem::swap(core, &mut self.spare_core);
        d.resize(w * h, 0);
        core.resize(w * h, false);
        let mut counts = Counts::default();
        let mut level = inner.stats.level;
        for y in 0..h {
            let at = y * w;
            if !(iy..iy + ih).contains(&y) {
                level = level.max(measure_row(img, roi, y, d, core, &mut counts, &mut self.steps));
                continue;
            }
            let kept = (y - iy) * iw..(y - iy + 1) * iw;
            d[at + ix..at + ix + iw].copy_from_slice(&self.spare_d[kept.clone()]);
            core[at + ix..at + ix + iw].copy_from_slice(&self.spare_core[kept]);
            for (x0, x1) in [(0, ix), (ix + iw, w)] {
                let part = at + x0..at + x1;
                level =
                    level.max(measure_pixels(img.row(roi, y, x0, x1), &mut d[part.clone()], &mut core[part]));
            }
            // The steps with a pixel left of the inner region, and those
            // with one right of it; the others are in its histogram.
            counts.add(&d[at..at + ix + 1], &mut self.steps);
            counts.add(&d[at + ix + iw - 1..at + w], &mut self.steps);
        }
        let mut steps = counts.sum();
        for (s, i) in steps.iter_mut().zip(&inner.stats.steps) {
            *s += i;
        }
        RegionStats { level, steps }
    }
}

impl BgrView<'_> {
    /// The bytes of pixels `x0..x1` of row `y` of `roi`.
    fn row(&self, roi: Rect, y: usize, x0: usize, x1: usize) -> &[u8] {
        let start = (roi.y as usize + y) * self.width + roi.x as usize;
        &self.data[3 * (start + x0)..3 * (start + x1)]
    }
}

/// Whether `outer` holds all of `inner`.
fn holds(outer: Rect, inner: Rect) -> bool {
    inner.x >= outer.x
        && inner.y >= outer.y
        && inner.x + inner.width <= outer.x + outer.width
        && inner.y + inner.height <= outer.y + outer.height
}

fn area(r: Rect) -> usize {
    r.width.max(0) as usize * r.height.max(0) as usize
}

/// Row `y` of `roi` whole into the region-sized planes `d` and `core`, its
/// steps into `counts`; returns its largest channel value.
fn measure_row(
    img: &BgrView<'_>,
    roi: Rect,
    y: usize,
    d: &mut [i16],
    core: &mut [bool],
    counts: &mut Counts,
    steps: &mut Vec<u16>,
) -> u8 {
    let w = roi.width as usize;
    let row = y * w..(y + 1) * w;
    let level = measure_pixels(img.row(roi, y, 0, w), &mut d[row.clone()], &mut core[row.clone()]);
    counts.add(&d[row], steps);
    level
}

/// d = R − max(G, B) and the over-exposed flag of each BGR pixel of `px`
/// into `d` and `core`; returns the largest channel value.
fn measure_pixels(px: &[u8], d: &mut [i16], core: &mut [bool]) -> u8 {
    let (pixels, _) = px.as_chunks::<3>();
    for ((&[b, g, r], d), c) in pixels.iter().zip(d.iter_mut()).zip(core.iter_mut()) {
        *d = red_dominance(r, g, b);
        *c = b.min(g).min(r) >= CORE_MIN_DN;
    }
    px.iter().copied().max().unwrap_or(0)
}

/// The step histogram being counted. A row's steps are found first, in a
/// loop that vectorises, and counted after into four histograms they take
/// in turn (summed at the end), so that a run of equal steps on a flat
/// background does not wait on one bin; no bin can reach 2³² on a frame.
struct Counts([StepHistogram; 4]);

impl Default for Counts {
    fn default() -> Self {
        Self([[0; MAX_STEP_DN + 1]; 4])
    }
}

impl Counts {
    /// The steps between neighbours of the run `d`.
    fn add(&mut self, d: &[i16], steps: &mut Vec<u16>) {
        steps.clear();
        steps.extend(d.windows(2).map(|p| (p[1] - p[0]).unsigned_abs().min(MAX_STEP_DN as u16)));
        let mut chunks = steps.chunks_exact(4);
        for c in &mut chunks {
            for (lane, &v) in self.0.iter_mut().zip(c) {
                let bin = &mut lane[usize::from(v)];
                *bin = bin.wrapping_add(1);
            }
        }
        for &v in chunks.remainder() {
            let bin = &mut self.0[0][usize::from(v)];
            *bin = bin.wrapping_add(1);
        }
    }

    fn sum(&self) -> StepHistogram {
        std::array::from_fn(|i| self.0.iter().map(|lane| lane[i]).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of pseudo-random pixels with some over-exposed ones.
    fn frame(w: usize, h: usize) -> Vec<u8> {
        let mut x = 0x2545_f491_u32;
        (0..3 * w * h)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                if x.is_multiple_of(11) { 255 } else { (x >> 24) as u8 }
            })
            .collect()
    }

    #[test]
    fn a_larger_region_of_the_same_frame_measures_as_if_alone() {
        let (w, h) = (61, 47);
        let data = frame(w, h);
        let img = BgrView { data: &data, width: w, height: h };
        let inner = Rect::new(13, 9, 21, 17);
        for outer in [Rect::new(0, 0, 61, 47), Rect::new(13, 0, 30, 40), Rect::new(5, 9, 29, 17), inner] {
            let (mut d, mut core) = (Vec::new(), Vec::new());
            let mut reused = RegionPlanes::default();
            reused.new_frame();
            reused.measure(&img, inner, &mut d, &mut core);
            let got = reused.measure(&img, outer, &mut d, &mut core);
            let (mut d_alone, mut core_alone) = (Vec::new(), Vec::new());
            let alone = RegionPlanes::default().measure(&img, outer, &mut d_alone, &mut core_alone);
            assert_eq!(d, d_alone, "{outer:?}");
            assert_eq!(core, core_alone, "{outer:?}");
            assert_eq!(got.level, alone.level, "{outer:?}");
            assert_eq!(got.steps, alone.steps, "{outer:?}");
        }
    }

    #[test]
    fn nothing_is_reused_across_frames_or_without_them_marked() {
        let (w, h) = (40, 30);
        let (a, mut b) = (frame(w, h), frame(w, h));
        b.iter_mut().for_each(|v| *v = v.wrapping_add(77));
        let whole = Rect::new(0, 0, 40, 30);
        let part = Rect::new(10, 10, 10, 10);
        let alone = |data: &[u8]| {
            let (mut d, mut core) = (Vec::new(), Vec::new());
            RegionPlanes::default().measure(&BgrView { data, width: w, height: h }, whole, &mut d, &mut core);
            d
        };
        // Unmarked: the same buffer with new pixels is measured anew.
        let mut buf = a.clone();
        let (mut d, mut core) = (Vec::new(), Vec::new());
        let mut p = RegionPlanes::default();
        p.measure(&BgrView { data: &buf, width: w, height: h }, part, &mut d, &mut core);
        buf.copy_from_slice(&b);
        p.measure(&BgrView { data: &buf, width: w, height: h }, whole, &mut d, &mut core);
        assert_eq!(d, alone(&b));
        // Marked: a new frame forgets the last one's region.
        let mut p = RegionPlanes::default();
        p.new_frame();
        buf.copy_from_slice(&a);
        p.measure(&BgrView { data: &buf, width: w, height: h }, part, &mut d, &mut core);
        buf.copy_from_slice(&b);
        p.new_frame();
        p.measure(&BgrView { data: &buf, width: w, height: h }, whole, &mut d, &mut core);
        assert_eq!(d, alone(&b));
    }
}
