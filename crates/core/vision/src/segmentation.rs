//! Colour segmentation of the ROV's yellow patch in an overhead camera frame.
//!
//! The lab's method, reproduced here: convert the frame to HSV exactly as
//! OpenCV's 8-bit `cv2.cvtColor(img, cv2.COLOR_BGR2HSV)` does, keep the pixels
//! inside inclusive bounds (`cv2.inRange`; the paper's H ∈ [20, 50],
//! S ∈ [98, 255], V ∈ [115, 255] by default), and select the largest
//! 8-connected region, whose centroid (the mean of its pixel coordinates) is
//! the ROV's pixel position.
//!
//! # Conventions
//!
//! * **Frames** are 8-bit, 3-channel, interleaved and tightly packed (row
//!   stride `3 * width`), in [`ChannelOrder::Rgb`] or [`ChannelOrder::Bgr`].
//!   Bytes past `3 * width * height` are ignored.
//! * **HSV** has OpenCV's 8-bit ranges: H in `0..180` (degrees / 2), S and V in
//!   `0..=255`, with OpenCV's integer rounding reproduced bit for bit
//!   ([`hsv_from_rgb`]).
//! * **Pixel coordinates** follow OpenCV: pixel `(u, v)` (column, row) has
//!   coordinates `(u, v)`, so the top-left pixel's centre is `(0, 0)`.
//!   [`Region::centroid`] is the plain mean of its pixels' coordinates, what
//!   `cv2.connectedComponentsWithStats` reports.
//! * **Masks** hold one byte per pixel, 0 or 255, like `cv2.inRange`.
//!
//! # How
//!
//! [`Segmenter::segment`] runs row by row, in one pass over the frame:
//!
//! 1. **Mask.** Blocks of 16 pixels first go through an exact-but-
//!    conservative prefilter that needs no HSV (V is the largest channel, the
//!    hue's 30-unit sextant follows from which channels are the largest and
//!    smallest, grey pixels have H = S = 0); blocks it clears are background.
//!    The others get OpenCV's integer HSV computed lane-wise: the reciprocal
//!    tables `sdiv_table`/`hdiv_table` are rebuilt per lane with one `f32`
//!    division each (exact for every index, which the tests check), so the
//!    loop vectorises on baseline SSE2. [`hsv_from_rgb`] is the plain scalar
//!    reference, and the tests compare the fast path with it on all 2^24
//!    colours.
//! 2. **Regions.** Each mask row is cut into runs of foreground pixels, and
//!    runs are labelled with union-find against the previous row's runs
//!    (8-connectivity: runs that overlap or touch diagonally join). Every
//!    label carries its area, bounding box and `u64` coordinate sums, merged
//!    on union, so the regions' statistics need no second pass.
//!
//! With [`SegmenterOptions::opening_radius_px`] `> 0` the whole mask is opened
//! (eroded, then dilated, by a square) before labelling, which removes
//! specks that the square does not fit in.
//!
//! All buffers live in the [`Segmenter`] and are reused: once it has seen a
//! frame of a given size, segmenting allocates nothing.
//!
//! # Robustness
//!
//! Nothing here panics on any input: bad sizes give a [`SegmentationError`].

use serde::{Deserialize, Serialize};
use thiserror::Error;

// ---- OpenCV's 8-bit RGB -> HSV ----------------------------------------------

/// OpenCV's fixed-point shift for the 8-bit HSV conversion (`hsv_shift`).
const HSV_SHIFT: u32 = 12;
/// Rounding constant added before the shift.
const HSV_ROUND: i32 = 1 << (HSV_SHIFT - 1);
/// Numerator of OpenCV's `sdiv_table[i] = round((255 << 12) / i)`.
const SDIV_NUM: i32 = 255 << HSV_SHIFT;
/// Numerator of OpenCV's `hdiv_table180[i] = round((180 << 12) / (6 i))`,
/// i.e. `round(122880 / i)` (the division by 6 is exact).
const HDIV_NUM: i32 = (180 << HSV_SHIFT) / 6;
/// Hue range of the 8-bit conversion (`COLOR_BGR2HSV`, not `_FULL`).
const HUE_RANGE: i32 = 180;

/// `t[0] = 0`, `t[i] = round(num / i)`. OpenCV rounds with `cvRound` (half to
/// even); for both numerators no quotient `num / i`, `i < 256`, ends in .5
/// (checked in the tests), so rounding half up is the same.
const fn div_table(num: i32) -> [i32; 256] {
    let mut t = [0i32; 256];
    let mut i = 1;
    while i < 256 {
        t[i] = (2 * num + i as i32) / (2 * i as i32);
        i += 1;
    }
    t
}

/// OpenCV's `sdiv_table`.
static SDIV: [i32; 256] = div_table(SDIV_NUM);
/// OpenCV's `hdiv_table180`.
static HDIV: [i32; 256] = div_table(HDIV_NUM);

/// HSV of one 8-bit RGB colour, bit-identical to OpenCV's
/// `cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)`: `(h, s, v)` with H in `0..180`.
///
/// This is the plain scalar reference (OpenCV's own scalar loop, rewritten):
/// `v = max`, `diff = max - min`, `s = (diff * sdiv[v] + 2^11) >> 12`, the hue
/// numerator chosen by which channel is the maximum (red first, then green),
/// `h = (num * hdiv[diff] + 2^11) >> 12`, plus 180 if negative.
pub fn hsv_from_rgb(r: u8, g: u8, b: u8) -> (u8, u8, u8) {
    let (r, g, b) = (i32::from(r), i32::from(g), i32::from(b));
    let v = r.max(g).max(b);
    let vmin = r.min(g).min(b);
    let diff = v - vmin;
    let s = (diff * SDIV[(v & 0xff) as usize] + HSV_ROUND) >> HSV_SHIFT;
    let num = if v == r {
        g - b
    } else if v == g {
        b - r + 2 * diff
    } else {
        r - g + 4 * diff
    };
    let mut h = (num * HDIV[(diff & 0xff) as usize] + HSV_ROUND) >> HSV_SHIFT;
    if h < 0 {
        h += HUE_RANGE;
    }
    (clamp_u8(h), clamp_u8(s), clamp_u8(v))
}

fn clamp_u8(x: i32) -> u8 {
    x.clamp(0, 255) as u8
}

/// Pixels per lane group of the vectorised path.
const LANES: usize = 16;

/// `round(num / d)` for `d` in `1..=255` with one `f32` division; equal to
/// [`div_table`] for every `d` (the quotient's distance from the nearest
/// half-integer, at least `1/(2d)`, exceeds the `f32` error; the tests check
/// all 255 values). `d = 0` is taken as 1: the callers multiply the result by
/// 0 then.
///
/// The rounding to an integer adds 2^23: for `0 <= q < 2^22` the sum's unit
/// in the last place is 1, so the addition itself rounds `q` to the nearest
/// integer, which then sits in the low mantissa bits. Unlike `as i32` (a
/// saturating conversion) this bit trick vectorises.
#[inline(always)]
fn recip_round(num: i32, d: i32) -> i32 {
    const MAGIC: f32 = 8_388_608.0; // 2^23
    let q = num as f32 / d.max(1) as f32;
    ((q + MAGIC).to_bits() as i32) - (MAGIC.to_bits() as i32)
}

/// HSV of [`LANES`] pixels at once, the same arithmetic as [`hsv_from_rgb`]
/// written without table look-ups so that it vectorises. Each stage works at
/// the narrowest width that holds its values (`u8` for max/min, `i16` for the
/// hue numerator, `i32`/`f32` for the fixed-point products), which lets the
/// compiler use full-width vector instructions even on baseline SSE2.
#[inline(always)]
fn hsv_lanes(
    r: &[u8; LANES],
    g: &[u8; LANES],
    b: &[u8; LANES],
    h: &mut [i32; LANES],
    s: &mut [i32; LANES],
    v: &mut [u8; LANES],
) {
    let mut diff = [0u8; LANES];
    let mut is_r = [false; LANES];
    let mut is_g = [false; LANES];
    for i in 0..LANES {
        v[i] = r[i].max(g[i]).max(b[i]);
        diff[i] = v[i] - r[i].min(g[i]).min(b[i]);
        is_r[i] = v[i] == r[i];
        is_g[i] = v[i] == g[i];
    }
    let mut num = [0i16; LANES];
    for i in 0..LANES {
        let (ri, gi, bi, di) = (i16::from(r[i]), i16::from(g[i]), i16::from(b[i]), i16::from(diff[i]));
        num[i] = if is_r[i] {
            gi - bi
        } else if is_g[i] {
            bi - ri + 2 * di
        } else {
            ri - gi + 4 * di
        };
    }
    for i in 0..LANES {
        let di = i32::from(diff[i]);
        s[i] = (di * recip_round(SDIV_NUM, i32::from(v[i])) + HSV_ROUND) >> HSV_SHIFT;
        let hi = (i32::from(num[i]) * recip_round(HDIV_NUM, di) + HSV_ROUND) >> HSV_SHIFT;
        h[i] = hi + if hi < 0 { HUE_RANGE } else { 0 };
    }
}

// ---- bounds and options -----------------------------------------------------

/// Inclusive HSV bounds, `[lo, hi]` per channel, in OpenCV's 8-bit ranges
/// (H in `0..180`). A pixel is foreground when `lo <= x <= hi` for all three
/// channels, as with `cv2.inRange(hsv, (h0, s0, v0), (h1, s1, v1))`.
///
/// Extension (not in OpenCV): when `h[0] > h[1]` the hue interval wraps
/// around red, i.e. H ∈ `[h[0], 179] ∪ [0, h[1]]`, the OR of two `inRange`
/// calls. S and V never wrap: `lo > hi` there selects nothing, as in OpenCV.
///
/// JSON form: `{"h": [20, 50], "s": [98, 255], "v": [115, 255]}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HsvBounds {
    /// Hue `[lo, hi]`, inclusive, in `0..180`; wraps when `lo > hi`.
    pub h: [u8; 2],
    /// Saturation `[lo, hi]`, inclusive.
    pub s: [u8; 2],
    /// Value `[lo, hi]`, inclusive.
    pub v: [u8; 2],
}

impl HsvBounds {
    /// The lab's yellow: H ∈ [20, 50], S ∈ [98, 255], V ∈ [115, 255].
    pub const LAB: HsvBounds = HsvBounds { h: [20, 50], s: [98, 255], v: [115, 255] };

    /// Whether the hue interval wraps around (`h[0] > h[1]`).
    pub fn hue_wraps(&self) -> bool {
        self.h[0] > self.h[1]
    }

    /// Whether an HSV triple is inside the bounds.
    pub fn contains(&self, h: u8, s: u8, v: u8) -> bool {
        let hue = if self.hue_wraps() { h >= self.h[0] || h <= self.h[1] } else { h >= self.h[0] && h <= self.h[1] };
        hue && s >= self.s[0] && s <= self.s[1] && v >= self.v[0] && v <= self.v[1]
    }
}

impl Default for HsvBounds {
    fn default() -> Self {
        HsvBounds::LAB
    }
}

/// The overhead stage's segmentation settings (the profile's
/// `[segmentation]`): HSV bounds in OpenCV's 8-bit units (H 0-180, S and V
/// 0-255, inclusive), the opening, and the smallest region that can be the
/// patch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentationConfig {
    /// Hue range (wraps when `lo > hi`).
    pub hue: [u8; 2],
    /// Saturation range.
    pub saturation: [u8; 2],
    /// Value range.
    pub value: [u8; 2],
    /// Radius of a morphological opening before labelling (0: none).
    pub opening_radius_px: u32,
    /// Regions smaller than this are not the patch (in pixels of the image).
    pub min_area_px: u64,
}

impl Default for SegmentationConfig {
    /// The lab's yellow ([`HsvBounds::LAB`]), no opening, 20 pixels.
    fn default() -> Self {
        let HsvBounds { h, s, v } = HsvBounds::LAB;
        SegmentationConfig { hue: h, saturation: s, value: v, opening_radius_px: 0, min_area_px: 20 }
    }
}

impl SegmentationConfig {
    /// The colour bounds.
    pub fn bounds(&self) -> HsvBounds {
        HsvBounds { h: self.hue, s: self.saturation, v: self.value }
    }

    /// The segmenter's options.
    pub fn options(&self) -> SegmenterOptions {
        SegmenterOptions { opening_radius_px: self.opening_radius_px }
    }

    /// The region a frame's [`Segmentation`] gives as the patch: its
    /// largest, when it has at least [`min_area_px`](Self::min_area_px)
    /// pixels. The one rule the replay's fixes and the page's preview share.
    pub fn patch(&self, segmentation: &Segmentation) -> Option<Region> {
        segmentation.largest.filter(|r| r.area_px >= self.min_area_px)
    }

    /// Segments one RGB frame as the replay's overhead stage does with these
    /// settings: what it found, the patch it takes from that, and (when
    /// `with_mask`) the labelled mask as an RGBA overlay in `mask_colour`.
    pub fn preview(
        &self,
        rgb: &[u8],
        width: u32,
        height: u32,
        mask_colour: Option<[u8; 4]>,
    ) -> Result<SegmentationPreview, SegmentationError> {
        let mut segmenter = Segmenter::from_config(self);
        let segmentation = segmenter.segment(rgb, width, height, ChannelOrder::Rgb)?;
        let mask_rgba = mask_colour.map(|c| segmenter.mask_overlay_rgba(c));
        Ok(SegmentationPreview { patch: self.patch(&segmentation), segmentation, mask_rgba })
    }
}

/// One frame segmented with a profile's settings ([`SegmentationConfig::preview`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentationPreview {
    /// What the segmenter found.
    pub segmentation: Segmentation,
    /// The patch the replay takes from it (`None`: no region, or the largest
    /// smaller than `min_area_px`).
    pub patch: Option<Region>,
    /// The labelled mask as RGBA (foreground in the asked colour, background
    /// transparent), when asked for.
    #[serde(skip)]
    pub mask_rgba: Option<Vec<u8>>,
}

/// Options of a [`Segmenter`] beyond the colour bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmenterOptions {
    /// Radius of a morphological opening applied to the mask before labelling:
    /// a `(2r+1) x (2r+1)` square, the same as OpenCV's
    /// `cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2r+1, 2r+1)))` with its
    /// default border (pixels outside the frame neither erode nor dilate).
    /// It removes foreground specks that no such square fits in. 0 (the
    /// default) turns it off.
    pub opening_radius_px: u32,
}

/// Channel order of an interleaved 3-channel frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ChannelOrder {
    /// Red, green, blue (`rgb8`).
    Rgb,
    /// Blue, green, red (`bgr8`, OpenCV's order).
    Bgr,
}

// ---- results and errors -----------------------------------------------------

/// One 8-connected foreground region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Number of pixels.
    pub area_px: u64,
    /// Bounding box `(x0, y0, x1, y1)`, inclusive, in pixels.
    pub bbox: (u32, u32, u32, u32),
    /// Mean of the pixels' coordinates `(u, v)`, pixel `(u, v)` being at
    /// `(u, v)`.
    pub centroid: (f64, f64),
}

/// What [`Segmenter::segment`] found in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segmentation {
    /// The largest region (ties: the one whose first pixel comes first in
    /// raster order), `None` when the mask is empty.
    pub largest: Option<Region>,
    /// Number of 8-connected regions.
    pub region_count: usize,
    /// Area of the second-largest region, 0 if there are fewer than two. A
    /// value close to the largest's flags a possible reflection.
    pub second_largest_area_px: u64,
    /// Foreground pixels of the labelled mask (after the opening, if any).
    pub foreground_px: u64,
}

/// Why a frame could not be segmented.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SegmentationError {
    /// Width or height is zero.
    #[error("frame has zero size: {width}x{height} pixels")]
    ZeroSize {
        /// Frame width in pixels.
        width: u32,
        /// Frame height in pixels.
        height: u32,
    },
    /// The buffer holds fewer bytes than the frame needs.
    #[error("frame buffer has {len} bytes but a {width}x{height} frame with {channels} channel(s) needs {needed}")]
    BufferTooShort {
        /// Bytes given.
        len: usize,
        /// Bytes needed, `width * height * channels`.
        needed: usize,
        /// Frame width in pixels.
        width: u32,
        /// Frame height in pixels.
        height: u32,
        /// Bytes per pixel expected.
        channels: usize,
    },
    /// The frame has more pixels than can be addressed (more than `u32::MAX`
    /// pixels, or a byte count past `usize::MAX`).
    #[error("frame of {width}x{height} pixels is too large")]
    TooLarge {
        /// Frame width in pixels.
        width: u32,
        /// Frame height in pixels.
        height: u32,
    },
}

/// Checks sizes, returns the pixel count.
fn check_size(len: usize, width: u32, height: u32, channels: usize) -> Result<usize, SegmentationError> {
    if width == 0 || height == 0 {
        return Err(SegmentationError::ZeroSize { width, height });
    }
    let too_large = SegmentationError::TooLarge { width, height };
    let pixels = u64::from(width) * u64::from(height);
    if pixels > u64::from(u32::MAX) {
        return Err(too_large);
    }
    let pixels = usize::try_from(pixels).map_err(|_| too_large.clone())?;
    let needed = pixels.checked_mul(channels).ok_or(too_large)?;
    if len < needed {
        return Err(SegmentationError::BufferTooShort { len, needed, width, height, channels });
    }
    Ok(pixels)
}

// ---- mask -------------------------------------------------------------------

/// Hue interval of each sextant, the six orderings of (r, g, b), for
/// OpenCV's 8-bit hue: whichever channels tie, a colour that is not grey and
/// whose channels are ordered as sextant `k` says has its hue in
/// `[30 k, 30 k + 30]`, and sextant 5 (r >= b >= g) also reaches 0 (when
/// g == b). Grey colours have H = S = 0. The tests check this on all 2^24
/// colours.
const SEXTANT_HUES: [[i32; 2]; 6] = [[0, 30], [30, 60], [60, 90], [90, 120], [120, 150], [150, 180]];

/// Everything [`mask_row`] needs, derived once per frame from the bounds.
#[derive(Debug, Clone, Copy)]
struct MaskKernel {
    bounds: HsvBounds,
    /// Bounds widened to `i32` for the lane-wise comparison.
    h: [i32; 2],
    s: [i32; 2],
    v: [i32; 2],
    /// Per sextant: 0xff if some hue of it is inside the bounds, else 0.
    sextant: [u8; 6],
    /// Whether grey pixels (max == min, so H = S = 0) can pass.
    grey_ok: bool,
}

impl MaskKernel {
    fn new(bounds: &HsvBounds) -> Self {
        let w = |x: [u8; 2]| [i32::from(x[0]), i32::from(x[1])];
        let mut sextant = [0u8; 6];
        for hue in 0..HUE_RANGE {
            if !Self::hue_in(bounds, hue) {
                continue;
            }
            for (k, [lo, hi]) in SEXTANT_HUES.iter().enumerate() {
                if (hue >= *lo && hue <= *hi) || (k == 5 && hue == 0) {
                    sextant[k] = 0xff;
                }
            }
        }
        MaskKernel {
            bounds: *bounds,
            h: w(bounds.h),
            s: w(bounds.s),
            v: w(bounds.v),
            sextant,
            grey_ok: bounds.s[0] == 0 && Self::hue_in(bounds, 0),
        }
    }

    fn hue_in(bounds: &HsvBounds, hue: i32) -> bool {
        let (lo, hi) = (i32::from(bounds.h[0]), i32::from(bounds.h[1]));
        if bounds.hue_wraps() {
            hue >= lo || hue <= hi
        } else {
            hue >= lo && hue <= hi
        }
    }

    /// Conservative test of one block of [`LANES`] pixels (`block` holds
    /// them plus 2 padding bytes): false only if no pixel can be inside the
    /// bounds. It needs no HSV: V is the maximum channel, the hue's sextant
    /// follows from the channel order, and grey pixels have S = 0. It runs
    /// on the interleaved bytes directly, every byte position at once, and
    /// keeps the positions where a pixel starts.
    #[inline(always)]
    fn block_may_pass<const BGR: bool>(&self, block: &[u8; 3 * LANES + 2]) -> bool {
        let ge = |x: u8, y: u8| if x >= y { 0xffu8 } else { 0 };
        let (vlo, vhi) = (self.bounds.v[0], self.bounds.v[1]);
        let grey = if self.grey_ok { 0xffu8 } else { 0 };
        let k = self.sextant;
        let mut any = 0u8;
        for i in 0..3 * LANES {
            let (r, g, b) =
                if BGR { (block[i + 2], block[i + 1], block[i]) } else { (block[i], block[i + 1], block[i + 2]) };
            let v = r.max(g).max(b);
            let mn = r.min(g).min(b);
            let v_ok = ge(v, vlo) & ge(vhi, v);
            let eq = |x: u8, y: u8| if x == y { 0xffu8 } else { 0 };
            let (r_max, g_max, b_max) = (eq(r, v), eq(g, v), eq(b, v));
            let (r_min, g_min, b_min) = (eq(r, mn), eq(g, mn), eq(b, mn));
            // Sextant k holds iff its largest channel is the max and its
            // smallest the min.
            let hue_ok = (b_min & ((r_max & k[0]) | (g_max & k[1])))
                | (r_min & ((g_max & k[2]) | (b_max & k[3])))
                | (g_min & ((b_max & k[4]) | (r_max & k[5])));
            let chroma = !eq(v, mn);
            let aligned = if i % 3 == 0 { 0xffu8 } else { 0 };
            any |= v_ok & ((chroma & hue_ok) | (!chroma & grey)) & aligned;
        }
        any != 0
    }
}

/// Mask of one row (`px.len() == 3 * out.len()`): blocks of [`LANES`]
/// pixels that the conservative prefilter clears are zero, the others go
/// through the exact lane-wise path; the tail that does not fill a block goes
/// through the scalar reference.
fn mask_row(px: &[u8], out: &mut [u8], order: ChannelOrder, kernel: &MaskKernel) {
    match (kernel.bounds.hue_wraps(), order) {
        (false, ChannelOrder::Rgb) => mask_row_lanes::<false, false>(px, out, kernel),
        (false, ChannelOrder::Bgr) => mask_row_lanes::<false, true>(px, out, kernel),
        (true, ChannelOrder::Rgb) => mask_row_lanes::<true, false>(px, out, kernel),
        (true, ChannelOrder::Bgr) => mask_row_lanes::<true, true>(px, out, kernel),
    }
}

fn mask_row_lanes<const WRAP: bool, const BGR: bool>(px: &[u8], out: &mut [u8], t: &MaskKernel) {
    let mut src = px.chunks_exact(3 * LANES);
    let mut dst = out.chunks_exact_mut(LANES);
    let mut block = [0u8; 3 * LANES + 2];
    let (mut c0, mut c1, mut c2) = ([0u8; LANES], [0u8; LANES], [0u8; LANES]);
    let (mut h, mut s, mut v) = ([0i32; LANES], [0i32; LANES], [0u8; LANES]);
    for (p, o) in (&mut src).zip(&mut dst) {
        block[..3 * LANES].copy_from_slice(p);
        if !t.block_may_pass::<BGR>(&block) {
            o.fill(0);
            continue;
        }
        for i in 0..LANES {
            c0[i] = p[3 * i];
            c1[i] = p[3 * i + 1];
            c2[i] = p[3 * i + 2];
        }
        if BGR {
            hsv_lanes(&c2, &c1, &c0, &mut h, &mut s, &mut v);
        } else {
            hsv_lanes(&c0, &c1, &c2, &mut h, &mut s, &mut v);
        }
        for i in 0..LANES {
            let hue = if WRAP { (h[i] >= t.h[0]) | (h[i] <= t.h[1]) } else { (h[i] >= t.h[0]) & (h[i] <= t.h[1]) };
            let vi = i32::from(v[i]);
            let ok = hue & (s[i] >= t.s[0]) & (s[i] <= t.s[1]) & (vi >= t.v[0]) & (vi <= t.v[1]);
            o[i] = if ok { 255 } else { 0 };
        }
    }
    let order = if BGR { ChannelOrder::Bgr } else { ChannelOrder::Rgb };
    mask_row_scalar(src.remainder(), dst.into_remainder(), order, &t.bounds);
}

/// Scalar reference of [`mask_row`]: [`hsv_from_rgb`] then
/// [`HsvBounds::contains`], pixel by pixel.
fn mask_row_scalar(px: &[u8], out: &mut [u8], order: ChannelOrder, bounds: &HsvBounds) {
    for (p, o) in px.chunks_exact(3).zip(out.iter_mut()) {
        let (r, g, b) = match order {
            ChannelOrder::Rgb => (p[0], p[1], p[2]),
            ChannelOrder::Bgr => (p[2], p[1], p[0]),
        };
        let (h, s, v) = hsv_from_rgb(r, g, b);
        *o = if bounds.contains(h, s, v) { 255 } else { 0 };
    }
}

// ---- morphology -------------------------------------------------------------

/// Erosion (`dilate == false`) or dilation of each row of a 0/255 mask with
/// a window of `2r+1` pixels; pixels outside the row are neutral (they
/// neither erode nor dilate), OpenCV's default border for morphology. Works
/// on runs: a run `[s, e)` erodes to `[s + r, e - r)` (an end at the border
/// does not move) and dilates to `[s - r, e + r)` clamped to the row.
fn morph_rows(src: &[u8], dst: &mut [u8], width: usize, r: usize, dilate: bool) {
    if width == 0 {
        return;
    }
    for (s, d) in src.chunks_exact(width).zip(dst.chunks_exact_mut(width)) {
        d.fill(0);
        for_each_run(s, |start, end| {
            let (start, end) = (start as usize, end as usize);
            let (lo, hi) = if dilate {
                (start.saturating_sub(r), end.saturating_add(r).min(width))
            } else {
                (
                    if start == 0 { 0 } else { start.saturating_add(r) },
                    if end == width { width } else { end.saturating_sub(r) },
                )
            };
            if let Some(span) = d.get_mut(lo..hi) {
                span.fill(255);
            }
        });
    }
}

/// A per-column window counter: `u8` when the window fits, else `u32`.
trait Counter: Copy + Default + PartialEq + std::ops::AddAssign + std::ops::SubAssign + From<u8> {}
impl Counter for u8 {}
impl Counter for u32 {}

/// Same as [`morph_rows`] along columns, with one counter per column of the
/// window's "hits" (foreground pixels for a dilation, background ones for an
/// erosion), slid down the rows.
fn morph_cols<T: Counter>(src: &[u8], dst: &mut [u8], width: usize, r: usize, dilate: bool, counts: &mut Vec<T>) {
    if width == 0 {
        return;
    }
    let height = src.len() / width;
    counts.clear();
    counts.resize(width, T::default());
    // `p` is 0 or 255: `hit` is 1 where it counts.
    let hit = move |p: u8| T::from(if dilate { p >> 7 } else { (!p) >> 7 });
    let add = |counts: &mut [T], row: &[u8]| {
        for (c, &p) in counts.iter_mut().zip(row) {
            *c += hit(p);
        }
    };
    let sub = |counts: &mut [T], row: &[u8]| {
        for (c, &p) in counts.iter_mut().zip(row) {
            *c -= hit(p);
        }
    };
    let rows = |y: usize| src.get(y * width..(y + 1) * width);
    for y in 0..height.min(r.saturating_add(1)) {
        if let Some(row) = rows(y) {
            add(counts, row);
        }
    }
    let zero = T::default();
    for (y, d) in dst.chunks_exact_mut(width).enumerate().take(height) {
        for (o, &c) in d.iter_mut().zip(counts.iter()) {
            let on = if dilate { c != zero } else { c == zero };
            *o = if on { 255 } else { 0 };
        }
        if let Some(row) = y.checked_add(r).and_then(|k| k.checked_add(1)).and_then(rows) {
            add(counts, row);
        }
        if y >= r {
            if let Some(row) = rows(y - r) {
                sub(counts, row);
            }
        }
    }
}

// ---- labelling --------------------------------------------------------------

/// A horizontal run of foreground pixels `[start, end)` and its label.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: u32,
    end: u32,
    label: u32,
}

/// Statistics of one provisional label (valid for roots only).
#[derive(Debug, Clone, Copy)]
struct Acc {
    area: u64,
    sum_x: u64,
    sum_y: u64,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

impl Acc {
    fn add_run(&mut self, start: u32, end: u32, y: u32) {
        let len = u64::from(end - start);
        self.area += len;
        // start + (start+1) + ... + (end-1); the product is always even.
        self.sum_x += (u64::from(start) + u64::from(end) - 1) * len / 2;
        self.sum_y += u64::from(y) * len;
        self.x0 = self.x0.min(start);
        self.x1 = self.x1.max(end - 1);
        self.y0 = self.y0.min(y);
        self.y1 = self.y1.max(y);
    }

    fn merge(&mut self, o: &Acc) {
        self.area += o.area;
        self.sum_x += o.sum_x;
        self.sum_y += o.sum_y;
        self.x0 = self.x0.min(o.x0);
        self.y0 = self.y0.min(o.y0);
        self.x1 = self.x1.max(o.x1);
        self.y1 = self.y1.max(o.y1);
    }

    fn region(&self) -> Region {
        let n = self.area.max(1) as f64;
        Region {
            area_px: self.area,
            bbox: (self.x0, self.y0, self.x1, self.y1),
            centroid: (self.sum_x as f64 / n, self.sum_y as f64 / n),
        }
    }
}

/// Root of `x` with path halving.
fn find(parent: &mut [u32], mut x: u32) -> u32 {
    loop {
        let p = parent[x as usize];
        if p == x {
            return x;
        }
        let gp = parent[p as usize];
        parent[x as usize] = gp;
        x = gp;
    }
}

/// One-pass run-based labeller: rows in, regions out.
#[derive(Debug, Default)]
struct Labeller {
    /// The previous row's runs, `runs[..prev_len]`, then the current row's.
    /// One vector (rather than two swapped ones) keeps its capacity the same
    /// from one pass over a frame to the next.
    runs: Vec<Run>,
    prev_len: usize,
    parent: Vec<u32>,
    acc: Vec<Acc>,
    regions: usize,
    foreground: u64,
}

impl Labeller {
    fn reset(&mut self) {
        self.runs.clear();
        self.prev_len = 0;
        self.parent.clear();
        self.acc.clear();
        self.regions = 0;
        self.foreground = 0;
    }

    /// Labels one row (0/255 bytes) of the mask, row index `y`.
    fn push_row(&mut self, row: &[u8], y: u32) {
        self.runs.truncate(self.prev_len);
        extract_runs(row, &mut self.runs);
        let Labeller { runs, prev_len, parent, acc, regions, foreground } = self;
        let (prev, cur) = runs.split_at_mut(*prev_len);
        let mut j = 0;
        for run in cur.iter_mut() {
            let (s, e) = (run.start, run.end);
            // Runs of the previous row that end left of `s - 1` touch neither
            // this run nor any later one.
            while j < prev.len() && prev[j].end < s {
                j += 1;
            }
            let mut label = u32::MAX;
            let mut k = j;
            // 8-connectivity: [ps, pe) touches [s, e) iff ps <= e && pe >= s.
            while k < prev.len() && prev[k].start <= e {
                let root = find(parent, prev[k].label);
                if label == u32::MAX {
                    label = root;
                } else if root != label {
                    let (keep, gone) = (label.min(root), label.max(root));
                    parent[gone as usize] = keep;
                    let g = acc[gone as usize];
                    acc[keep as usize].merge(&g);
                    *regions -= 1;
                    label = keep;
                }
                k += 1;
            }
            if label == u32::MAX {
                label = parent.len() as u32;
                parent.push(label);
                acc.push(Acc { area: 0, sum_x: 0, sum_y: 0, x0: s, y0: y, x1: s, y1: y });
                *regions += 1;
            }
            acc[label as usize].add_run(s, e, y);
            *foreground += u64::from(e - s);
            run.label = label;
        }
        let n = runs.len() - *prev_len;
        runs.copy_within(*prev_len.., 0);
        runs.truncate(n);
        *prev_len = n;
    }

    fn finish(&self) -> Segmentation {
        let mut best: Option<(u64, usize)> = None;
        let mut second = 0u64;
        for (l, (&p, a)) in self.parent.iter().zip(&self.acc).enumerate() {
            if p as usize != l {
                continue;
            }
            match best {
                Some((area, _)) if a.area <= area => second = second.max(a.area),
                _ => {
                    if let Some((area, _)) = best {
                        second = second.max(area);
                    }
                    best = Some((a.area, l));
                }
            }
        }
        Segmentation {
            largest: best.and_then(|(_, l)| self.acc.get(l)).map(Acc::region),
            region_count: self.regions,
            second_largest_area_px: second,
            foreground_px: self.foreground,
        }
    }

    #[cfg(test)]
    fn capacities(&self) -> [usize; 3] {
        [self.runs.capacity(), self.parent.capacity(), self.acc.capacity()]
    }
}

/// Appends the runs of nonzero bytes of a 0/255 row to `runs`.
fn extract_runs(row: &[u8], runs: &mut Vec<Run>) {
    for_each_run(row, |start, end| runs.push(Run { start, end, label: 0 }));
}

/// Calls `f(start, end)` for each run `[start, end)` of nonzero bytes of a
/// 0/255 row, left to right, skipping 8 bytes at a time through uniform
/// stretches.
#[inline(always)]
fn for_each_run(row: &[u8], mut f: impl FnMut(u32, u32)) {
    let word = |x: usize| row.get(x..x + 8).and_then(|b| <[u8; 8]>::try_from(b).ok()).map(u64::from_ne_bytes);
    let w = row.len();
    let mut x = 0usize;
    while x < w {
        while word(x) == Some(0) {
            x += 8;
        }
        while x < w && row[x] == 0 {
            x += 1;
        }
        if x >= w {
            break;
        }
        let start = x;
        while word(x) == Some(u64::MAX) {
            x += 8;
        }
        while x < w && row[x] != 0 {
            x += 1;
        }
        f(start as u32, x as u32);
    }
}

// ---- segmenter --------------------------------------------------------------

/// Finds the largest in-bounds colour region of frames, reusing its buffers
/// from frame to frame.
#[derive(Default)]
pub struct Segmenter {
    bounds: HsvBounds,
    options: SegmenterOptions,
    /// `cv2.inRange` mask of the last frame, 0/255.
    mask: Vec<u8>,
    /// The opened mask (when `opening_radius_px > 0`).
    opened: Vec<u8>,
    /// Intermediate image of the separable opening.
    scratch: Vec<u8>,
    /// Per-column counters of the opening (small and large windows).
    counts8: Vec<u8>,
    counts32: Vec<u32>,
    labeller: Labeller,
    /// Whether the last frame was opened (then `opened` is the labelled mask).
    was_opened: bool,
}

impl std::fmt::Debug for Segmenter {
    // The buffers are megabytes: show their sizes only.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Segmenter")
            .field("bounds", &self.bounds)
            .field("options", &self.options)
            .field("mask_len", &self.mask.len())
            .field("was_opened", &self.was_opened)
            .finish_non_exhaustive()
    }
}

impl Segmenter {
    /// A segmenter with the given bounds and options.
    pub fn new(bounds: HsvBounds, options: SegmenterOptions) -> Self {
        Segmenter { bounds, options, ..Segmenter::default() }
    }

    /// A segmenter for the profile's settings.
    pub fn from_config(config: &SegmentationConfig) -> Self {
        Segmenter::new(config.bounds(), config.options())
    }

    /// The colour bounds.
    pub fn bounds(&self) -> &HsvBounds {
        &self.bounds
    }

    /// Replaces the colour bounds (the buffers are kept).
    pub fn set_bounds(&mut self, bounds: HsvBounds) {
        self.bounds = bounds;
    }

    /// The options.
    pub fn options(&self) -> &SegmenterOptions {
        &self.options
    }

    /// Replaces the options (the buffers are kept).
    pub fn set_options(&mut self, options: SegmenterOptions) {
        self.options = options;
    }

    /// Segments one tightly packed 8-bit 3-channel frame: HSV, in-range mask,
    /// optional opening, largest 8-connected region.
    ///
    /// Errors when a size is zero, the frame is too large, or `frame` holds
    /// fewer than `width * height * 3` bytes (extra bytes are ignored).
    pub fn segment(
        &mut self,
        frame: &[u8],
        width: u32,
        height: u32,
        order: ChannelOrder,
    ) -> Result<Segmentation, SegmentationError> {
        let pixels = check_size(frame.len(), width, height, 3)?;
        let w = width as usize;
        self.mask.resize(pixels, 0);
        self.labeller.reset();
        let radius = self.opening_radius(width, height);
        let kernel = MaskKernel::new(&self.bounds);
        let rows = frame.chunks_exact(3 * w).zip(self.mask.chunks_exact_mut(w));
        if radius == 0 {
            for (y, (px, m)) in rows.enumerate() {
                mask_row(px, m, order, &kernel);
                self.labeller.push_row(m, y as u32);
            }
            self.was_opened = false;
        } else {
            for (px, m) in rows {
                mask_row(px, m, order, &kernel);
            }
            self.open_and_label(w, radius);
        }
        Ok(self.labeller.finish())
    }

    /// Labels a given mask (nonzero = foreground, one byte per pixel), with
    /// the configured opening; the colour bounds are not used. [`Self::mask`]
    /// then returns the mask normalised to 0/255.
    pub fn segment_mask(&mut self, mask: &[u8], width: u32, height: u32) -> Result<Segmentation, SegmentationError> {
        let pixels = check_size(mask.len(), width, height, 1)?;
        let w = width as usize;
        self.mask.clear();
        self.mask.extend(mask.iter().take(pixels).map(|&p| if p != 0 { 255 } else { 0 }));
        self.labeller.reset();
        let radius = self.opening_radius(width, height);
        if radius == 0 {
            for (y, m) in self.mask.chunks_exact(w).enumerate() {
                self.labeller.push_row(m, y as u32);
            }
            self.was_opened = false;
        } else {
            self.open_and_label(w, radius);
        }
        Ok(self.labeller.finish())
    }

    /// The `cv2.inRange` mask of the last frame: one byte per pixel, 0 or 255,
    /// before any opening. Empty before the first frame.
    pub fn mask(&self) -> &[u8] {
        &self.mask
    }

    /// [`mask`](Self::mask) as an RGBA overlay: `colour` where the mask is
    /// set, transparent elsewhere.
    pub fn mask_overlay_rgba(&self, colour: [u8; 4]) -> Vec<u8> {
        let mut out = vec![0u8; self.mask.len() * 4];
        for (m, px) in self.mask.iter().zip(out.chunks_exact_mut(4)) {
            if *m != 0 {
                px.copy_from_slice(&colour);
            }
        }
        out
    }

    /// The mask that was labelled for the last frame: the opened mask when
    /// [`SegmenterOptions::opening_radius_px`] > 0, else [`Self::mask`].
    pub fn labelled_mask(&self) -> &[u8] {
        if self.was_opened {
            &self.opened
        } else {
            &self.mask
        }
    }

    /// Opening radius clamped to the frame (a larger one acts the same).
    fn opening_radius(&self, width: u32, height: u32) -> usize {
        self.options.opening_radius_px.min(width.max(height)) as usize
    }

    /// Opens `self.mask` into `self.opened` and labels it.
    fn open_and_label(&mut self, w: usize, radius: usize) {
        let n = self.mask.len();
        self.scratch.resize(n, 0);
        self.opened.resize(n, 0);
        // Column windows hold at most min(2r+1, height) pixels.
        let small = radius <= 127 || n / w.max(1) <= 255;
        morph_rows(&self.mask, &mut self.scratch, w, radius, false);
        if small {
            morph_cols(&self.scratch, &mut self.opened, w, radius, false, &mut self.counts8);
        } else {
            morph_cols(&self.scratch, &mut self.opened, w, radius, false, &mut self.counts32);
        }
        morph_rows(&self.opened, &mut self.scratch, w, radius, true);
        if small {
            morph_cols(&self.scratch, &mut self.opened, w, radius, true, &mut self.counts8);
        } else {
            morph_cols(&self.scratch, &mut self.opened, w, radius, true, &mut self.counts32);
        }
        for (y, m) in self.opened.chunks_exact(w).enumerate() {
            self.labeller.push_row(m, y as u32);
        }
        self.was_opened = true;
    }

    /// Capacities of every buffer (tests: no growth once warmed up).
    #[cfg(test)]
    fn capacities(&self) -> Vec<usize> {
        let mut c = vec![
            self.mask.capacity(),
            self.opened.capacity(),
            self.scratch.capacity(),
            self.counts8.capacity(),
            self.counts32.capacity(),
        ];
        c.extend(self.labeller.capacities());
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;
    use std::path::PathBuf;

    // ---- fixtures (tools/opencv_segmentation_reference.py) ------------------

    fn fixture(name: &str) -> PathBuf {
        rovmap_test_support::fixture("segmentation").join(name)
    }

    #[derive(Deserialize)]
    struct Reference {
        opencv_version: String,
        cases: Vec<Case>,
    }

    #[derive(Deserialize)]
    struct Case {
        image: String,
        width: u32,
        height: u32,
        bounds_name: String,
        bounds: HsvBounds,
        opening_radius_px: u32,
        mask: String,
        mask_pixels: u64,
        components: usize,
        largest: Option<Largest>,
        second_largest_area: u64,
        unique_largest: bool,
        contour: Option<Contour>,
        contour_check_applies: bool,
    }

    #[derive(Deserialize)]
    struct Largest {
        area: u64,
        centroid: [f64; 2],
        bbox: [u32; 4],
    }

    #[derive(Deserialize)]
    struct Contour {
        moments_centroid: Option<[f64; 2]>,
    }

    fn reference() -> Reference {
        let text = std::fs::read_to_string(fixture("reference.json")).expect("reference.json");
        serde_json::from_str(&text).expect("reference.json parses")
    }

    fn load_rgb(name: &str) -> (Vec<u8>, u32, u32) {
        let img = image::open(fixture(name)).expect(name).to_rgb8();
        let (w, h) = img.dimensions();
        (img.into_raw(), w, h)
    }

    fn load_mask(name: &str) -> Vec<u8> {
        image::open(fixture(name)).expect(name).to_luma8().into_raw()
    }

    fn swap_rb(rgb: &[u8]) -> Vec<u8> {
        rgb.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect()
    }

    // ---- HSV -----------------------------------------------------------------

    #[test]
    fn division_tables_match_opencv_and_the_f32_path() {
        for i in 1..256usize {
            // OpenCV: saturate_cast<int>((255 << 12) / (1. * i)), i.e. cvRound.
            let s = (f64::from(SDIV_NUM) / i as f64).round_ties_even() as i32;
            let h = (f64::from(180 << 12) / (6.0 * i as f64)).round_ties_even() as i32;
            assert_eq!(SDIV[i], s, "sdiv_table[{i}]");
            assert_eq!(HDIV[i], h, "hdiv_table180[{i}]");
            // No ties (num / i never ends in .5), so half-up and half-even
            // rounding agree.
            assert_ne!(SDIV_NUM % i as i32 * 2, i as i32);
            assert_ne!(HDIV_NUM % i as i32 * 2, i as i32);
            assert_eq!(recip_round(SDIV_NUM, i as i32), SDIV[i], "f32 sdiv {i}");
            assert_eq!(recip_round(HDIV_NUM, i as i32), HDIV[i], "f32 hdiv {i}");
        }
        assert_eq!((SDIV[0], HDIV[0]), (0, 0));
    }

    #[test]
    fn hsv_matches_opencv_on_sample_colours() {
        let bytes = std::fs::read(fixture("hsv_samples.bin")).expect("hsv_samples.bin");
        assert_eq!(&bytes[..8], b"RVHSV001");
        let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
        let records = &bytes[12..];
        assert_eq!(records.len(), 6 * n);
        assert!(n >= 200_000 + 12 * 256);
        let mut mismatches = 0;
        for rec in records.chunks_exact(6) {
            let got = hsv_from_rgb(rec[0], rec[1], rec[2]);
            if got != (rec[3], rec[4], rec[5]) {
                mismatches += 1;
                eprintln!("rgb {:?}: rovmap {got:?}, OpenCV {:?}", &rec[..3], &rec[3..]);
            }
        }
        assert_eq!(mismatches, 0, "of {n} colours");
    }

    #[test]
    fn hsv_matches_opencv_on_a_photo() {
        let (rgb, w, h) = load_rgb("chelsea.png");
        let (hsv, w2, h2) = load_rgb("chelsea_hsv.png"); // channels H, S, V
        assert_eq!((w, h), (w2, h2));
        for (i, (p, q)) in rgb.chunks_exact(3).zip(hsv.chunks_exact(3)).enumerate() {
            assert_eq!(hsv_from_rgb(p[0], p[1], p[2]), (q[0], q[1], q[2]), "pixel {i}");
        }
    }

    /// The lane-wise path equals the scalar reference on all 2^24 colours.
    #[test]
    fn fast_hsv_matches_scalar_on_every_colour() {
        let (mut h, mut s, mut v) = ([0i32; LANES], [0i32; LANES], [0u8; LANES]);
        let (mut h2, mut s2, mut v2) = ([0i32; LANES], [0i32; LANES], [0u8; LANES]);
        for r in 0..=255u8 {
            for g in 0..=255u8 {
                for b0 in (0..256usize).step_by(LANES) {
                    let rr = [r; LANES];
                    let gg = [g; LANES];
                    let bb: [u8; LANES] = std::array::from_fn(|i| (b0 + i) as u8);
                    hsv_lanes(&rr, &gg, &bb, &mut h, &mut s, &mut v);
                    // Also with the channels permuted, so each one varies fastest.
                    hsv_lanes(&bb, &rr, &gg, &mut h2, &mut s2, &mut v2);
                    for i in 0..LANES {
                        let b = bb[i];
                        let (wh, ws, wv) = hsv_from_rgb(r, g, b);
                        assert_eq!((h[i], s[i], v[i]), (wh.into(), ws.into(), wv), "{r} {g} {b}");
                        let (wh, ws, wv) = hsv_from_rgb(b, r, g);
                        assert_eq!((h2[i], s2[i], v2[i]), (wh.into(), ws.into(), wv), "{b} {r} {g}");
                    }
                }
            }
        }
    }

    /// What the prefilter relies on, for every colour: the hue lies in the
    /// interval of every sextant whose channel order the colour satisfies,
    /// and S = 0 exactly for grey colours.
    #[test]
    fn sextants_bound_the_hue_of_every_colour() {
        for c in 0..1u32 << 24 {
            let (r, g, b) = ((c >> 16) as u8, (c >> 8) as u8, c as u8);
            let (h, s, _) = hsv_from_rgb(r, g, b);
            let h = i32::from(h);
            let orders = [
                r >= g && g >= b,
                g >= r && r >= b,
                g >= b && b >= r,
                b >= g && g >= r,
                b >= r && r >= g,
                r >= b && b >= g,
            ];
            assert!(orders.iter().any(|&o| o));
            let grey = r == g && g == b;
            assert_eq!(s == 0, grey, "rgb {r} {g} {b}");
            if grey {
                assert_eq!(h, 0);
                continue;
            }
            for (k, &holds) in orders.iter().enumerate() {
                let [lo, hi] = SEXTANT_HUES[k];
                let inside = (h >= lo && h <= hi) || (k == 5 && h == 0);
                assert!(!holds || inside, "rgb {r} {g} {b}: h {h} outside sextant {k}");
            }
        }
    }

    /// Simple deterministic generator for the tests.
    struct XorShift(u64);
    impl XorShift {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn byte(&mut self) -> u8 {
            (self.next() >> 24) as u8
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    /// The lane-wise mask equals the scalar one, on every colour for the lab
    /// and a wrapping bound set, and on random colours for random bounds
    /// (including empty S/V intervals), in both channel orders.
    #[test]
    fn fast_mask_matches_scalar_mask() {
        let all: Vec<u8> = (0..1u32 << 24).flat_map(|c| [(c >> 16) as u8, (c >> 8) as u8, c as u8]).collect();
        let width = 4096;
        let mut fast = vec![0u8; width];
        let mut slow = vec![0u8; width];
        let wrap = HsvBounds { h: [170, 12], s: [30, 200], v: [10, 250] };
        let grey_red = HsvBounds { h: [175, 3], s: [0, 90], v: [0, 255] };
        for bounds in [HsvBounds::LAB, wrap, grey_red] {
            for order in [ChannelOrder::Rgb, ChannelOrder::Bgr] {
                for row in all.chunks_exact(3 * width) {
                    mask_row(row, &mut fast, order, &MaskKernel::new(&bounds));
                    mask_row_scalar(row, &mut slow, order, &bounds);
                    assert_eq!(fast, slow, "{bounds:?} {order:?}");
                }
            }
        }
        let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
        let random: Vec<u8> = (0..3 * 1000 * 61).map(|_| rng.byte()).collect();
        for _ in 0..200 {
            let bounds = HsvBounds {
                h: [rng.below(181) as u8, rng.below(181) as u8],
                s: [rng.byte(), rng.byte()],
                v: [rng.byte(), rng.byte()],
            };
            for order in [ChannelOrder::Rgb, ChannelOrder::Bgr] {
                let (mut fast, mut slow) = (vec![0u8; 1000 * 61], vec![0u8; 1000 * 61]);
                mask_row(&random, &mut fast, order, &MaskKernel::new(&bounds));
                mask_row_scalar(&random, &mut slow, order, &bounds);
                assert_eq!(fast, slow, "{bounds:?}");
            }
        }
    }

    #[test]
    fn bounds_contain_and_wrap() {
        let lab = HsvBounds::default();
        assert_eq!(lab, HsvBounds::LAB);
        assert!(lab.contains(20, 98, 115) && lab.contains(50, 255, 255));
        assert!(!lab.contains(19, 200, 200) && !lab.contains(51, 200, 200));
        assert!(!lab.contains(30, 97, 200) && !lab.contains(30, 200, 114));
        let red = HsvBounds { h: [170, 10], s: [0, 255], v: [0, 255] };
        assert!(red.hue_wraps() && !lab.hue_wraps());
        assert!(red.contains(175, 1, 1) && red.contains(0, 1, 1) && red.contains(10, 1, 1));
        assert!(!red.contains(11, 1, 1) && !red.contains(169, 1, 1) && !red.contains(90, 1, 1));
        let empty_s = HsvBounds { h: [0, 179], s: [200, 100], v: [0, 255] };
        assert!(!empty_s.contains(30, 150, 150));
        // Pure yellow.
        let (h, s, v) = hsv_from_rgb(255, 255, 0);
        assert_eq!((h, s, v), (30, 255, 255));
        assert!(lab.contains(h, s, v));
    }

    #[test]
    fn bounds_and_options_serde() {
        let json = serde_json::to_string(&HsvBounds::LAB).unwrap();
        assert_eq!(json, r#"{"h":[20,50],"s":[98,255],"v":[115,255]}"#);
        let back: HsvBounds = serde_json::from_str(&json).unwrap();
        assert_eq!(back, HsvBounds::LAB);
        assert!(serde_json::from_str::<HsvBounds>(r#"{"h":[20,50],"s":[98,255]}"#).is_err());
        let o: SegmenterOptions = serde_json::from_str("{}").unwrap();
        assert_eq!(o.opening_radius_px, 0);
        let o: SegmenterOptions = serde_json::from_str(r#"{"opening_radius_px":2}"#).unwrap();
        assert_eq!(o.opening_radius_px, 2);
    }

    // ---- against OpenCV --------------------------------------------------------

    /// Masks identical to `cv2.inRange` pixel for pixel, for every fixture
    /// image and bound set, in both channel orders; the labelled mask after
    /// an opening identical to `cv2.morphologyEx(MORPH_OPEN)`.
    #[test]
    fn masks_match_opencv_in_range() {
        let reference = reference();
        let mut checked = 0;
        for case in &reference.cases {
            let (rgb, w, h) = load_rgb(&case.image);
            assert_eq!((w, h), (case.width, case.height), "{}", case.image);
            let want = load_mask(&case.mask);
            let options = SegmenterOptions { opening_radius_px: case.opening_radius_px };
            let mut seg = Segmenter::new(case.bounds, options);
            let r = seg.segment(&rgb, w, h, ChannelOrder::Rgb).unwrap();
            let got = if case.opening_radius_px == 0 { seg.mask() } else { seg.labelled_mask() };
            let differ = got.iter().zip(&want).filter(|(a, b)| a != b).count();
            assert_eq!(got.len(), want.len(), "{}", case.mask);
            assert_eq!(differ, 0, "{}: {differ} pixels differ", case.mask);
            assert_eq!(r.foreground_px, case.mask_pixels, "{}", case.mask);
            let bgr = swap_rb(&rgb);
            let r2 = seg.segment(&bgr, w, h, ChannelOrder::Bgr).unwrap();
            assert_eq!(r, r2, "{} as BGR", case.mask);
            checked += 1;
        }
        eprintln!("{checked} masks identical to OpenCV {}", reference.opencv_version);
        assert!(checked >= 23);
    }

    /// Largest region equal to `cv2.connectedComponentsWithStats`'s largest
    /// component: area and bbox exactly, centroid within 1e-9 px; region count
    /// and second-largest area too. Labelling the OpenCV mask directly gives
    /// the same.
    #[test]
    fn largest_region_matches_opencv_connected_components() {
        let reference = reference();
        let mut worst = 0f64;
        for case in &reference.cases {
            let (rgb, w, h) = load_rgb(&case.image);
            let options = SegmenterOptions { opening_radius_px: case.opening_radius_px };
            let mut seg = Segmenter::new(case.bounds, options);
            let r = seg.segment(&rgb, w, h, ChannelOrder::Rgb).unwrap();
            let mut plain = Segmenter::default();
            let r_mask = plain.segment_mask(&load_mask(&case.mask), w, h).unwrap();
            assert_eq!(r_mask, r, "{}: labelling the OpenCV mask", case.mask);
            assert_eq!(r.region_count, case.components, "{}", case.mask);
            assert_eq!(r.second_largest_area_px, case.second_largest_area, "{}", case.mask);
            match (&r.largest, &case.largest) {
                (None, None) => {}
                (Some(got), Some(want)) => {
                    assert_eq!(got.area_px, want.area, "{}", case.mask);
                    if case.unique_largest {
                        let (x0, y0, x1, y1) = got.bbox;
                        assert_eq!([x0, y0, x1, y1], want.bbox, "{}", case.mask);
                        let d =
                            (got.centroid.0 - want.centroid[0]).abs().max((got.centroid.1 - want.centroid[1]).abs());
                        assert!(d <= 1e-9, "{}: centroid {:?} vs {:?}", case.mask, got.centroid, want.centroid);
                        worst = worst.max(d);
                    }
                }
                _ => panic!("{}: rovmap {:?}, OpenCV {}", case.mask, r.largest, case.largest.is_some()),
            }
        }
        eprintln!("max centroid difference vs connectedComponentsWithStats: {worst:e} px");
    }

    /// The issue's check: the centroid within 0.5 px of the largest contour's
    /// `cv2.moments` centroid, where the fixture says the comparison applies
    /// (bounds chosen for a solid region; see the script). Distances for all
    /// cases are printed.
    #[test]
    fn centroid_within_half_pixel_of_opencv_contour_moments() {
        let reference = reference();
        let mut applied = 0;
        for case in &reference.cases {
            let Some(m) = case.contour.as_ref().and_then(|c| c.moments_centroid) else {
                continue;
            };
            let (rgb, w, h) = load_rgb(&case.image);
            let options = SegmenterOptions { opening_radius_px: case.opening_radius_px };
            let r = Segmenter::new(case.bounds, options).segment(&rgb, w, h, ChannelOrder::Rgb).unwrap();
            let Some(region) = r.largest else { continue };
            let d = (region.centroid.0 - m[0]).hypot(region.centroid.1 - m[1]);
            eprintln!(
                "{:45} {:6} area {:7} contour-moments distance {d:9.4} px{}",
                case.mask,
                case.bounds_name,
                region.area_px,
                if case.contour_check_applies { "  (checked < 0.5)" } else { "" }
            );
            if case.contour_check_applies {
                assert!(d < 0.5, "{}: {d} px", case.mask);
                applied += 1;
            }
        }
        assert!(applied >= 6, "{applied}");
    }

    // ---- labelling -------------------------------------------------------------

    /// Regions of a mask by breadth-first flood fill, in raster order of
    /// their first pixel: (area, bbox, sum x, sum y).
    /// (area, bbox, sum x, sum y) of one region.
    type Stats = (u64, (u32, u32, u32, u32), u64, u64);

    fn flood_fill(mask: &[u8], w: usize, h: usize) -> Vec<Stats> {
        let mut seen = vec![false; w * h];
        let mut out = Vec::new();
        let mut queue = std::collections::VecDeque::new();
        for start in 0..w * h {
            if mask[start] == 0 || seen[start] {
                continue;
            }
            seen[start] = true;
            queue.push_back(start);
            let (mut area, mut sx, mut sy) = (0u64, 0u64, 0u64);
            let mut bb = (u32::MAX, u32::MAX, 0u32, 0u32);
            while let Some(p) = queue.pop_front() {
                let (x, y) = (p % w, p / w);
                area += 1;
                sx += x as u64;
                sy += y as u64;
                bb = (bb.0.min(x as u32), bb.1.min(y as u32), bb.2.max(x as u32), bb.3.max(y as u32));
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        let q = ny as usize * w + nx as usize;
                        if mask[q] != 0 && !seen[q] {
                            seen[q] = true;
                            queue.push_back(q);
                        }
                    }
                }
            }
            out.push((area, bb, sx, sy));
        }
        out
    }

    fn check_against_flood_fill(mask: &[u8], w: usize, h: usize) {
        let want = flood_fill(mask, w, h);
        let got = Segmenter::default().segment_mask(mask, w as u32, h as u32).unwrap();
        assert_eq!(got.region_count, want.len(), "{w}x{h}");
        assert_eq!(got.foreground_px, want.iter().map(|r| r.0).sum::<u64>());
        let mut best: Option<&Stats> = None;
        for r in &want {
            if best.is_none_or(|b| r.0 > b.0) {
                best = Some(r);
            }
        }
        let mut sorted: Vec<u64> = want.iter().map(|r| r.0).collect();
        sorted.sort_unstable();
        let second = if sorted.len() >= 2 { sorted[sorted.len() - 2] } else { 0 };
        assert_eq!(got.second_largest_area_px, second);
        match (got.largest, best) {
            (None, None) => {}
            (Some(g), Some(b)) => {
                assert_eq!((g.area_px, g.bbox), (b.0, b.1));
                assert_eq!(g.centroid, (b.2 as f64 / b.0 as f64, b.3 as f64 / b.0 as f64));
            }
            (g, b) => panic!("{g:?} vs {b:?}"),
        }
    }

    fn mask_from(rows: &[&str]) -> (Vec<u8>, usize, usize) {
        let w = rows[0].len();
        let m = rows.iter().flat_map(|r| r.bytes().map(|c| if c == b'#' { 255 } else { 0 })).collect();
        (m, w, rows.len())
    }

    fn count(rows: &[&str]) -> usize {
        let (m, w, h) = mask_from(rows);
        check_against_flood_fill(&m, w, h);
        Segmenter::default().segment_mask(&m, w as u32, h as u32).unwrap().region_count
    }

    #[test]
    fn eight_connectivity_joins_diagonals_but_not_gaps() {
        assert_eq!(count(&["#.", ".#"]), 1, "diagonal");
        assert_eq!(count(&[".#", "#."]), 1, "anti-diagonal");
        assert_eq!(count(&["#.#"]), 2, "one-pixel horizontal gap");
        assert_eq!(count(&["#", ".", "#"]), 2, "one-pixel vertical gap");
        assert_eq!(count(&["###....", "...##.."]), 1, "runs touching at a corner");
        assert_eq!(count(&["###....", "....##."]), 2, "runs one pixel apart");
        assert_eq!(count(&["....###", "...#..."]), 1, "corner on the left");
        assert_eq!(count(&["....###", "..#...."]), 2, "one pixel apart on the left");
        assert_eq!(count(&["..##...", "##..##."]), 1, "one run bridging two");
        // A U joins late, a W twice, a spiral many times.
        assert_eq!(count(&["#...#", "#...#", "#####"]), 1);
        assert_eq!(count(&["#.#.#", "#.#.#", ".#.#."]), 1);
        assert_eq!(
            count(&["#########", "#.......#", "#.#####.#", "#.#...#.#", "#.#.#.#.#", "#.#.#...#", "#####.###",]),
            1
        );
        assert_eq!(count(&["#.#.#.#", ".......", "#.#.#.#"]), 8);
        // A ring and the dot inside it are two regions.
        assert_eq!(count(&["#####", "#...#", "#.#.#", "#...#", "#####"]), 2);
    }

    #[test]
    fn labelling_matches_flood_fill_on_random_masks() {
        let mut rng = XorShift(12345);
        for _ in 0..300 {
            let w = 1 + rng.below(70) as usize;
            let h = 1 + rng.below(50) as usize;
            let density = rng.below(100);
            let m: Vec<u8> = (0..w * h).map(|_| if rng.below(100) < density { 255 } else { 0 }).collect();
            check_against_flood_fill(&m, w, h);
        }
        // Widths around the 8-byte word skipping, full rows.
        for w in 1..40 {
            let m = vec![255u8; w * 3];
            check_against_flood_fill(&m, w, 3);
        }
    }

    #[test]
    fn largest_region_ties_and_stats() {
        let (m, w, h) = mask_from(&["##..##", "##..##", "......", ".#...."]);
        let r = Segmenter::default().segment_mask(&m, w as u32, h as u32).unwrap();
        assert_eq!(r.region_count, 3);
        let l = r.largest.unwrap();
        assert_eq!((l.area_px, l.bbox, l.centroid), (4, (0, 0, 1, 1), (0.5, 0.5)), "first in raster order");
        assert_eq!(r.second_largest_area_px, 4);
        assert_eq!(r.foreground_px, 9);
        let empty = Segmenter::default().segment_mask(&[0; 12], 4, 3).unwrap();
        assert_eq!(empty.largest, None);
        assert_eq!((empty.region_count, empty.second_largest_area_px, empty.foreground_px), (0, 0, 0));
    }

    // ---- opening ---------------------------------------------------------------

    /// Opening by brute force: min then max over the clamped (2r+1)^2 window.
    fn open_reference(m: &[u8], w: usize, h: usize, r: usize) -> Vec<u8> {
        let window = |src: &[u8], x: usize, y: usize, dilate: bool| {
            let mut any = false;
            let mut all = true;
            for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                    let on = src[yy * w + xx] != 0;
                    any |= on;
                    all &= on;
                }
            }
            if dilate {
                any
            } else {
                all
            }
        };
        let eroded: Vec<u8> = (0..w * h).map(|p| if window(m, p % w, p / w, false) { 255 } else { 0 }).collect();
        (0..w * h).map(|p| if window(&eroded, p % w, p / w, true) { 255 } else { 0 }).collect()
    }

    #[test]
    fn opening_removes_specks_and_keeps_blobs() {
        let (w, h) = (40usize, 30usize);
        let mut m = vec![0u8; w * h];
        let mut set = |x: usize, y: usize| m[y * w + x] = 255;
        set(3, 3); // 1-px speck
        for (x, y) in [(10, 3), (11, 3), (10, 4), (11, 4)] {
            set(x, y); // 2x2 speck
        }
        for y in 12..22 {
            for x in 15..27 {
                set(x, y); // 12x10 blob
            }
        }
        for y in 0..5 {
            for x in 35..40 {
                set(x, y); // blob in the corner
            }
        }
        let mut seg = Segmenter::new(HsvBounds::LAB, SegmenterOptions { opening_radius_px: 1 });
        let r = seg.segment_mask(&m, w as u32, h as u32).unwrap();
        assert_eq!(r.region_count, 2);
        assert_eq!(r.largest.unwrap().area_px, 120);
        assert_eq!(r.largest.unwrap().bbox, (15, 12, 26, 21));
        assert_eq!(r.second_largest_area_px, 25, "the border does not erode");
        assert_eq!(seg.labelled_mask(), &open_reference(&m, w, h, 1)[..]);
        let mut none = Segmenter::default();
        assert_eq!(none.segment_mask(&m, w as u32, h as u32).unwrap().region_count, 4);
        assert_eq!(none.labelled_mask(), none.mask());
    }

    #[test]
    fn opening_matches_brute_force_on_random_masks() {
        let mut rng = XorShift(777);
        for _ in 0..150 {
            let w = 1 + rng.below(40) as usize;
            let h = 1 + rng.below(30) as usize;
            let r = rng.below(5) as u32;
            let density = 30 + rng.below(70);
            let m: Vec<u8> = (0..w * h).map(|_| if rng.below(100) < density { 255 } else { 0 }).collect();
            let mut seg = Segmenter::new(HsvBounds::LAB, SegmenterOptions { opening_radius_px: r });
            seg.segment_mask(&m, w as u32, h as u32).unwrap();
            let want = if r == 0 { m.clone() } else { open_reference(&m, w, h, r as usize) };
            assert_eq!(seg.labelled_mask(), &want[..], "{w}x{h} r {r}");
        }
        // Windows too tall for 8-bit column counters.
        for (w, h, r) in [(7usize, 300usize, 130u32), (5, 256, 127), (5, 256, 128), (3, 400, 200)] {
            let m: Vec<u8> = (0..w * h).map(|i| if (i * 7919) % 101 < 97 { 255 } else { 0 }).collect();
            let mut seg = Segmenter::new(HsvBounds::LAB, SegmenterOptions { opening_radius_px: r });
            seg.segment_mask(&m, w as u32, h as u32).unwrap();
            assert_eq!(seg.labelled_mask(), &open_reference(&m, w, h, r as usize)[..], "{w}x{h} r {r}");
        }
        // A huge radius neither panics nor overflows: the window covers all.
        let mut seg = Segmenter::new(HsvBounds::LAB, SegmenterOptions { opening_radius_px: u32::MAX });
        let r = seg.segment_mask(&[255, 0, 255, 255, 255, 255], 3, 2).unwrap();
        assert_eq!(r.region_count, 0);
        let r = seg.segment_mask(&[255; 6], 3, 2).unwrap();
        assert_eq!(r.foreground_px, 6);
    }

    // ---- buffers and errors ----------------------------------------------------

    #[test]
    fn no_allocation_growth_after_the_first_frame() {
        let (rgb, w, h) = load_rgb("synthetic_pool.png");
        for radius in [0, 2] {
            let mut seg = Segmenter::new(HsvBounds::LAB, SegmenterOptions { opening_radius_px: radius });
            let first = seg.segment(&rgb, w, h, ChannelOrder::Rgb).unwrap();
            let caps = seg.capacities();
            let ptr = seg.mask().as_ptr();
            for _ in 0..3 {
                assert_eq!(seg.segment(&rgb, w, h, ChannelOrder::Rgb).unwrap(), first);
                assert_eq!(seg.capacities(), caps, "radius {radius}");
            }
            // A smaller crop (top-left 1000x600) reuses the same buffers.
            let crop: Vec<u8> =
                rgb.chunks_exact(3 * w as usize).take(600).flat_map(|row| &row[..3000]).copied().collect();
            seg.segment(&crop, 1000, 600, ChannelOrder::Rgb).unwrap();
            assert_eq!(seg.capacities(), caps, "radius {radius}, crop");
            assert_eq!(seg.mask().len(), 600_000);
            seg.segment(&rgb, w, h, ChannelOrder::Rgb).unwrap();
            assert_eq!(seg.capacities(), caps, "radius {radius}, back to full size");
            assert_eq!(seg.mask().as_ptr(), ptr);
        }
    }

    #[test]
    fn errors_on_bad_sizes() {
        let mut seg = Segmenter::default();
        let e = seg.segment(&[0; 12], 0, 4, ChannelOrder::Rgb).unwrap_err();
        assert_eq!(e, SegmentationError::ZeroSize { width: 0, height: 4 });
        assert!(e.to_string().contains("0x4"), "{e}");
        assert!(seg.segment(&[], 4, 0, ChannelOrder::Bgr).is_err());
        let e = seg.segment(&[0; 35], 4, 3, ChannelOrder::Rgb).unwrap_err();
        assert_eq!(e, SegmentationError::BufferTooShort { len: 35, needed: 36, width: 4, height: 3, channels: 3 });
        let msg = e.to_string();
        assert!(msg.contains("35") && msg.contains("36") && msg.contains("4x3"), "{msg}");
        let e = seg.segment_mask(&[0; 11], 4, 3).unwrap_err();
        assert!(matches!(e, SegmentationError::BufferTooShort { needed: 12, channels: 1, .. }), "{e}");
        let e = seg.segment(&[0; 16], u32::MAX, u32::MAX, ChannelOrder::Rgb).unwrap_err();
        assert_eq!(e, SegmentationError::TooLarge { width: u32::MAX, height: u32::MAX });
        let e = seg.segment(&[0; 16], 1 << 20, 1 << 20, ChannelOrder::Rgb).unwrap_err();
        assert!(matches!(e, SegmentationError::TooLarge { .. }), "{e}");
        // A too-long buffer is fine; the tail is ignored.
        let r = seg.segment(&[255, 255, 0, 255, 255, 0, 9, 9], 2, 1, ChannelOrder::Rgb).unwrap();
        assert_eq!(r.largest.map(|l| l.area_px), Some(2));
        assert_eq!(seg.mask(), &[255, 255]);
    }

    #[test]
    fn odd_frame_sizes_match_the_scalar_reference() {
        let mut rng = XorShift(4242);
        let mut seg = Segmenter::default();
        for _ in 0..100 {
            let w = 1 + rng.below(60) as usize;
            let h = 1 + rng.below(20) as usize;
            // Mostly yellow-ish pixels so that the mask is busy.
            let frame: Vec<u8> = (0..w * h)
                .flat_map(|_| {
                    if rng.below(2) == 0 {
                        [200 + rng.byte() % 56, 180 + rng.byte() % 76, rng.byte() % 120]
                    } else {
                        [rng.byte(), rng.byte(), rng.byte()]
                    }
                })
                .collect();
            let r = seg.segment(&frame, w as u32, h as u32, ChannelOrder::Rgb).unwrap();
            let mut want = vec![0u8; w * h];
            mask_row_scalar(&frame, &mut want, ChannelOrder::Rgb, &HsvBounds::LAB);
            assert_eq!(seg.mask(), &want[..]);
            check_against_flood_fill(&want, w, h);
            assert_eq!(r, Segmenter::default().segment_mask(&want, w as u32, h as u32).unwrap());
        }
    }
}
