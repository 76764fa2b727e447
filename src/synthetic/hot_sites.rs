//! A sensor's hot photosites as the models make them: the same sites in
//! every frame (a fixed pattern), from a hash of the site's index and the
//! sensor's size, so a sensor keeps them from frame to frame and from seed
//! to seed. The appearance model and the GigE camera emulator plant them;
//! `camera::defects` finds them again in dark frames.

/// One planted site: where, and its level (DN, 120-255, uniform over the
/// hash) at the model's reference exposure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HotSite {
    pub x: u32,
    pub y: u32,
    pub level_dn: u8,
}

/// The first `count` hot sites of a `width` × `height` sensor. Two indices
/// may hash to one site, so there may be fewer distinct sites than `count`.
pub fn hot_sites(width: u32, height: u32, count: u32) -> impl Iterator<Item = HotSite> {
    let (w, h) = (u64::from(width.max(1)), u64::from(height.max(1)));
    (0..u64::from(count)).map(move |k| {
        // splitmix64 of the index and the size.
        let mut z = (k ^ (w << 40) ^ (h << 20)).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        HotSite {
            x: ((z & 0xFFFF_FFFF) % w) as u32,
            y: ((z >> 32) % h) as u32,
            level_dn: 120 + (z >> 56) as u8 % 136,
        }
    })
}

/// The distinct positions of the first `count` hot sites, in row order
/// (as a defect map lists the sites it finds).
#[must_use]
pub fn distinct_positions(width: u32, height: u32, count: u32) -> Vec<(u32, u32)> {
    let mut p: Vec<(u32, u32)> = hot_sites(width, height, count).map(|s| (s.x, s.y)).collect();
    p.sort_by_key(|&(x, y)| (y, x));
    p.dedup();
    p
}

/// Every hot site of a `width` × `height` mosaic `px` reads at least its
/// level, whatever light fell on it.
pub fn plant(px: &mut [u8], width: u32, height: u32, count: u32) {
    for s in hot_sites(width, height, count) {
        let at = s.y as usize * width as usize + s.x as usize;
        if let Some(p) = px.get_mut(at) {
            *p = (*p).max(s.level_dn);
        }
    }
}
