//! Ultralytics' letterbox: scale to fit, centre, pad with grey 114.
//!
//! [`letterbox`] reproduces `ultralytics.data.augment.LetterBox(auto=False,
//! scaleup=True, center=True)`:
//!
//! 1. `r = min(target_w / w, target_h / h)` (also > 1: small images are
//!    scaled up);
//! 2. the resized size is `(round(w r), round(h r))`, Python's `round` (ties
//!    to even), at least 1 pixel;
//! 3. the leftover `dw = target_w - resized_w` is split `left = round(dw / 2 -
//!    0.1)`, `right = dw - left` (ultralytics' `round(dw / 2 + 0.1)`, which
//!    sums to the same), and likewise top/bottom: an odd leftover puts the
//!    extra pixel on the right/bottom;
//! 4. the image is resized like OpenCV's 8-bit `cv2.resize(...,
//!    INTER_LINEAR)` and the border filled with `(114, 114, 114)`
//!    (`cv2.copyMakeBorder(BORDER_CONSTANT)`).
//!
//! The resize reproduces OpenCV's fixed-point arithmetic (11-bit weights,
//! `INTER_RESIZE_COEF_BITS`, half-pixel centres, edge clamping, and its
//! switch to 2x2 area averaging for an exact 2x downscale), so it matches
//! OpenCV to the level; `tools/letterbox_reference.py` checks it.
//!
//! Images are 8-bit RGB, interleaved and tightly packed (row stride
//! `3 * width`). Box coordinates use the pixel-edge convention: pixel `(u, v)`
//! covers `[u, u + 1) x [v, v + 1)`, so the whole image is `[0, 0, w, h]`.

//! Other heads place the frame otherwise ([`Placement`]): RT-DETR stretches
//! it over the whole input (ultralytics' `scale_fill=True`), YOLOX puts it
//! in the top-left corner at a truncated size and pads right and below.

use super::DetectorError;

/// How a frame is placed in the model input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Placement {
    /// Scaled to fit, centred, grey around (ultralytics' YOLO `LetterBox`).
    #[default]
    Centred,
    /// Resized to the whole input, aspect ratio not kept (ultralytics'
    /// `LetterBox(scale_fill=True)`, which its RT-DETR predictor uses).
    Stretched,
    /// Scaled to fit at `floor(w r) x floor(h r)`, in the top-left corner,
    /// grey right and below (YOLOX's `preproc`).
    TopLeft,
}

/// The grey ultralytics pads with, in every channel.
pub const PAD_VALUE: u8 = 114;

/// OpenCV's `INTER_RESIZE_COEF_BITS`: linear weights are integers out of 2048.
const COEF_BITS: u32 = 11;
const COEF_SCALE: f32 = (1 << COEF_BITS) as f32;

/// Where the source image sits inside the letterboxed model input.
///
/// All sizes are pixels; the letterboxed image is `target_width x
/// target_height`, the resized source occupies `[pad_left, pad_left +
/// resized_width) x [pad_top, pad_top + resized_height)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LetterboxGeometry {
    /// Width of the original image.
    pub source_width: u32,
    /// Height of the original image.
    pub source_height: u32,
    /// Width of the letterboxed image (the model's input width).
    pub target_width: u32,
    /// Height of the letterboxed image (the model's input height).
    pub target_height: u32,
    /// Ultralytics' ratio `r = min(target_w / w, target_h / h)`: letterbox
    /// pixels per source pixel before rounding the resized size.
    pub scale: f64,
    /// Width of the resized source inside the letterbox, `round(w r)`.
    pub resized_width: u32,
    /// Height of the resized source inside the letterbox, `round(h r)`.
    pub resized_height: u32,
    /// Grey columns left of the image.
    pub pad_left: u32,
    /// Grey rows above the image.
    pub pad_top: u32,
}

impl LetterboxGeometry {
    /// The letterbox of a `source_width x source_height` image into
    /// `target = (width, height)`.
    ///
    /// # Errors
    ///
    /// [`DetectorError::EmptyImage`] if either size has a zero.
    pub fn new(source_width: u32, source_height: u32, target: (u32, u32)) -> Result<LetterboxGeometry, DetectorError> {
        LetterboxGeometry::placed(source_width, source_height, target, Placement::Centred)
    }

    /// Where a `source_width x source_height` image goes in `target =
    /// (width, height)` when placed by `placement`.
    ///
    /// # Errors
    ///
    /// [`DetectorError::EmptyImage`] if either size has a zero.
    pub fn placed(
        source_width: u32,
        source_height: u32,
        target: (u32, u32),
        placement: Placement,
    ) -> Result<LetterboxGeometry, DetectorError> {
        let (target_width, target_height) = target;
        if source_width == 0 || source_height == 0 {
            return Err(DetectorError::EmptyImage { width: source_width, height: source_height });
        }
        if target_width == 0 || target_height == 0 {
            return Err(DetectorError::EmptyImage { width: target_width, height: target_height });
        }
        let scale = (f64::from(target_width) / f64::from(source_width))
            .min(f64::from(target_height) / f64::from(source_height));
        // Python's round() is half-to-even (YOLOX truncates with int());
        // clamp so a sliver image keeps a pixel.
        let resized = |len: u32, target: u32| {
            let exact = f64::from(len) * scale;
            let rounded = if placement == Placement::TopLeft { exact.floor() } else { exact.round_ties_even() };
            (rounded as u32).clamp(1, target)
        };
        let (resized_width, resized_height) = match placement {
            Placement::Stretched => (target_width, target_height),
            _ => (resized(source_width, target_width), resized(source_height, target_height)),
        };
        // left = round(dw / 2 - 0.1): never a tie, so any rounding mode agrees.
        let pad = |leftover: u32| match placement {
            Placement::TopLeft => 0,
            _ => (f64::from(leftover) / 2.0 - 0.1).round().max(0.0) as u32,
        };
        Ok(LetterboxGeometry {
            source_width,
            source_height,
            target_width,
            target_height,
            scale,
            resized_width,
            resized_height,
            pad_left: pad(target_width - resized_width),
            pad_top: pad(target_height - resized_height),
        })
    }

    /// Maps a box `[x_min, y_min, x_max, y_max]` in letterbox pixels to
    /// source pixels, clipped to `[0, w] x [0, h]`.
    ///
    /// Uses the exact per-axis factors of the resize (`resized_width /
    /// source_width`, which OpenCV's half-pixel sampling makes an affine map
    /// of pixel edges) and the integer pads. Ultralytics' `scale_boxes`
    /// divides by `r` on both axes instead; the two differ by less than half
    /// a letterbox pixel.
    pub fn source_box_from_letterbox(&self, bbox: [f64; 4]) -> [f64; 4] {
        let sx = f64::from(self.resized_width) / f64::from(self.source_width);
        let sy = f64::from(self.resized_height) / f64::from(self.source_height);
        let w = f64::from(self.source_width);
        let h = f64::from(self.source_height);
        let x = |v: f64| ((v - f64::from(self.pad_left)) / sx).clamp(0.0, w);
        let y = |v: f64| ((v - f64::from(self.pad_top)) / sy).clamp(0.0, h);
        [x(bbox[0]), y(bbox[1]), x(bbox[2]), y(bbox[3])]
    }
}

/// What a model takes as input pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputConvention {
    /// Where the frame goes in the input.
    pub placement: Placement,
    /// Channels in B, G, R order (else R, G, B).
    pub bgr: bool,
    /// What 8-bit values are divided by (255, or 1 for 0-255 input):
    /// divided, not multiplied by the inverse, as ultralytics does, so the
    /// inputs are the same floats.
    pub divisor: f32,
}

impl InputConvention {
    /// Ultralytics' YOLO: centred letterbox, RGB, `/255`.
    pub const ULTRALYTICS: InputConvention =
        InputConvention { placement: Placement::Centred, bgr: false, divisor: 255.0 };
    /// Ultralytics' RT-DETR predictor: stretched, RGB, `/255`.
    pub const STRETCHED: InputConvention =
        InputConvention { placement: Placement::Stretched, ..InputConvention::ULTRALYTICS };
    /// YOLOX's `preproc` (legacy off): top-left, BGR, 0-255.
    pub const YOLOX: InputConvention = InputConvention { placement: Placement::TopLeft, bgr: true, divisor: 1.0 };
}

/// A letterboxed image: the 8-bit RGB pixels the model sees, and where the
/// source went.
#[derive(Clone, Debug, PartialEq)]
pub struct Letterbox {
    /// Placement of the source inside the letterbox.
    pub geometry: LetterboxGeometry,
    /// `target_width x target_height` RGB pixels, interleaved, row stride
    /// `3 * target_width`.
    pub rgb: Vec<u8>,
}

impl Letterbox {
    /// The model input: planar `[1, 3, H, W]` (NCHW, R then G then B plane)
    /// `f32` values `pixel / 255` in `[0, 1]`, as ultralytics feeds it.
    pub fn to_nchw_f32(&self) -> Vec<f32> {
        self.to_nchw(&InputConvention::ULTRALYTICS)
    }

    /// The model input: planar `[1, 3, H, W]` `f32` values `pixel /
    /// divisor`, planes R, G, B, or B, G, R (YOLOX's order), as `convention`
    /// says (its placement was applied when the letterbox was made).
    pub fn to_nchw(&self, convention: &InputConvention) -> Vec<f32> {
        let plane = self.rgb.len() / 3;
        let mut out = vec![0.0f32; self.rgb.len()];
        let (first, rest) = out.split_at_mut(plane);
        let (g, last) = rest.split_at_mut(plane);
        let (r, b) = if convention.bgr { (last, first) } else { (first, last) };
        let divisor = convention.divisor;
        for (i, px) in self.rgb.chunks_exact(3).enumerate() {
            r[i] = f32::from(px[0]) / divisor;
            g[i] = f32::from(px[1]) / divisor;
            b[i] = f32::from(px[2]) / divisor;
        }
        out
    }
}

/// Number of bytes of a `width x height` RGB image, checked for overflow.
pub(crate) fn rgb_len(width: u32, height: u32) -> Option<usize> {
    (width as usize).checked_mul(height as usize)?.checked_mul(3)
}

/// Letterboxes an RGB image into `target = (width, height)` the way
/// ultralytics prepares model input (see the [module documentation](self)).
///
/// # Errors
///
/// [`DetectorError::EmptyImage`] for a zero width or height (of the image or
/// the target), [`DetectorError::PixelBuffer`] if `rgb` is not exactly
/// `width * height * 3` bytes.
pub fn letterbox(rgb: &[u8], width: u32, height: u32, target: (u32, u32)) -> Result<Letterbox, DetectorError> {
    place(rgb, width, height, target, Placement::Centred)
}

/// [`letterbox`] with another [`Placement`] of the frame.
///
/// # Errors
///
/// As [`letterbox`].
pub fn place(
    rgb: &[u8],
    width: u32,
    height: u32,
    target: (u32, u32),
    placement: Placement,
) -> Result<Letterbox, DetectorError> {
    let geometry = LetterboxGeometry::placed(width, height, target, placement)?;
    let expected = rgb_len(width, height).ok_or(DetectorError::PixelBuffer {
        width,
        height,
        expected: usize::MAX,
        found: rgb.len(),
    })?;
    if rgb.len() != expected {
        return Err(DetectorError::PixelBuffer { width, height, expected, found: rgb.len() });
    }
    let g = geometry;
    let resized =
        resize_linear_rgb(rgb, width as usize, height as usize, g.resized_width as usize, g.resized_height as usize);
    let (tw, th) = (g.target_width as usize, g.target_height as usize);
    let mut out = vec![PAD_VALUE; tw * th * 3];
    let row_bytes = g.resized_width as usize * 3;
    for (y, row) in resized.chunks_exact(row_bytes).enumerate() {
        let start = ((y + g.pad_top as usize) * tw + g.pad_left as usize) * 3;
        out[start..start + row_bytes].copy_from_slice(row);
    }
    Ok(Letterbox { geometry, rgb: out })
}

/// One output coordinate's source index and fixed-point weights
/// (`w0 + w1 ≈ 2048`) for itself and the next source sample.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Tap {
    index: usize,
    next: usize,
    w0: i32,
    w1: i32,
}

/// OpenCV's linear taps for resizing `src_len` samples to `dst_len`
/// (`cv::resize`'s coefficient set-up for `INTER_LINEAR`, fixed point).
///
/// OpenCV treats the two axes differently at the image edges. Horizontally
/// (`horizontal = true`) a tap that falls outside the source is moved onto
/// the edge sample with weights `(2048, 0)`. Vertically the weights keep
/// their fraction and only the row indices are clamped, so the edge row is
/// blended with itself in two separately truncated products, which can end
/// one level lower; reproducing that keeps the first and last rows exact.
fn linear_taps(src_len: usize, dst_len: usize, horizontal: bool) -> Vec<Tap> {
    // OpenCV: inv_scale = dst / src, scale = 1 / inv_scale (both double).
    let scale = 1.0 / (dst_len as f64 / src_len as f64);
    (0..dst_len)
        .map(|d| {
            // fx = (float)((dx + 0.5) * scale - 0.5); sx = floor(fx); fx -= sx.
            let mut f = ((d as f64 + 0.5) * scale - 0.5) as f32;
            let mut s = f.floor() as i64;
            f -= s as f32;
            let last = src_len as i64 - 1;
            if horizontal && s < 0 {
                f = 0.0;
                s = 0;
            }
            if horizontal && s >= last {
                f = 0.0;
                s = last;
            }
            Tap {
                index: s.clamp(0, last) as usize,
                next: (s + 1).clamp(0, last) as usize,
                // saturate_cast<short>(float): round half to even.
                w0: ((1.0 - f) * COEF_SCALE).round_ties_even() as i32,
                w1: (f * COEF_SCALE).round_ties_even() as i32,
            }
        })
        .collect()
}

/// Resizes an RGB image like OpenCV's `cv2.resize(src, (dw, dh),
/// interpolation=cv2.INTER_LINEAR)` on `uint8` data, bit for bit.
fn resize_linear_rgb(src: &[u8], sw: usize, sh: usize, dw: usize, dh: usize) -> Vec<u8> {
    if (sw, sh) == (dw, dh) {
        return src.to_vec();
    }
    // OpenCV turns INTER_LINEAR with an exact 2x downscale on both axes into
    // its fast INTER_AREA path: the rounded mean of each 2x2 block.
    if sw == 2 * dw && sh == 2 * dh {
        return halve_rgb(src, sw, dw, dh);
    }
    let xs = linear_taps(sw, dw, true);
    let ys = linear_taps(sh, dh, false);
    // Horizontally resized rows (values up to 255 * 2048), cached by source row.
    let horizontal = |row: usize, buf: &mut Vec<i32>| {
        buf.clear();
        let line = &src[row * sw * 3..(row + 1) * sw * 3];
        for tap in &xs {
            for c in 0..3 {
                let a = i32::from(line[tap.index * 3 + c]);
                let b = i32::from(line[tap.next * 3 + c]);
                buf.push(a * tap.w0 + b * tap.w1);
            }
        }
    };
    let mut rows: [(usize, Vec<i32>); 2] = [(usize::MAX, Vec::new()), (usize::MAX, Vec::new())];
    let mut out = Vec::with_capacity(dw * dh * 3);
    for tap in &ys {
        // Slot 0 holds source row `index`, slot 1 row `next`; moving down the
        // image, the old `next` row often becomes the new `index` row.
        if rows[0].0 != tap.index {
            if rows[1].0 == tap.index {
                rows.swap(0, 1);
            } else {
                horizontal(tap.index, &mut rows[0].1);
                rows[0].0 = tap.index;
            }
        }
        if rows[1].0 != tap.next {
            if tap.next == tap.index {
                rows[1] = rows[0].clone();
            } else {
                horizontal(tap.next, &mut rows[1].1);
                rows[1].0 = tap.next;
            }
        }
        let (b0, b1) = (tap.w0, tap.w1);
        // OpenCV's VResizeLinear<uchar, int, short>: two 16-bit-shifted
        // products, then the remaining 2 bits with rounding.
        for (h0, h1) in rows[0].1.iter().zip(&rows[1].1) {
            let v = (((b0 * (h0 >> 4)) >> 16) + ((b1 * (h1 >> 4)) >> 16) + 2) >> 2;
            out.push(v.clamp(0, 255) as u8);
        }
    }
    out
}

/// Exact 2x downscale: `(a + b + c + d + 2) >> 2` per 2x2 block and channel
/// (OpenCV's `ResizeAreaFastVec`).
fn halve_rgb(src: &[u8], sw: usize, dw: usize, dh: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(dw * dh * 3);
    for y in 0..dh {
        let top = &src[2 * y * sw * 3..(2 * y + 1) * sw * 3];
        let bottom = &src[(2 * y + 1) * sw * 3..(2 * y + 2) * sw * 3];
        for x in 0..dw {
            for c in 0..3 {
                let i = 2 * x * 3 + c;
                let sum = u16::from(top[i]) + u16::from(top[i + 3]) + u16::from(bottom[i]) + u16::from(bottom[i + 3]);
                out.push(((sum + 2) >> 2) as u8);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry(w: u32, h: u32, target: (u32, u32)) -> LetterboxGeometry {
        LetterboxGeometry::new(w, h, target).unwrap()
    }

    #[test]
    fn geometry_matches_ultralytics() {
        // 1280x720 into 640x640: r = 0.5, 640x360, dh = 280 -> 140/140.
        let g = geometry(1280, 720, (640, 640));
        assert_eq!((g.resized_width, g.resized_height, g.pad_left, g.pad_top), (640, 360, 0, 140));
        // 333x517: r = 640/517, width round(412.22) = 412, dw = 228 -> 114/114.
        let g = geometry(333, 517, (640, 640));
        assert_eq!((g.resized_width, g.resized_height, g.pad_left, g.pad_top), (412, 640, 114, 0));
        // Odd leftover: 100x99 into 64x64: r = 0.64, 64x63.36 -> 63, dh = 1
        // -> top round(0.4) = 0, bottom 1.
        let g = geometry(100, 99, (64, 64));
        assert_eq!((g.resized_width, g.resized_height, g.pad_left, g.pad_top), (64, 63, 0, 0));
        // dw = 3 -> left round(1.4) = 1, right 2.
        let g = geometry(61, 64, (64, 64));
        assert_eq!((g.resized_width, g.pad_left), (61, 1));
        // Small images are scaled up.
        let g = geometry(5, 10, (10, 20));
        assert_eq!((g.scale, g.resized_width, g.resized_height), (2.0, 10, 20));
        // Python's round() ties to even: w r = 2.5 -> 2, 3.5 -> 4.
        let g = geometry(5, 4, (5, 2));
        assert_eq!((g.resized_width, g.resized_height, g.pad_left), (2, 2, 1));
        let g = geometry(7, 4, (7, 2));
        assert_eq!((g.resized_width, g.pad_left), (4, 1));
    }

    #[test]
    fn sliver_images_keep_a_pixel() {
        let g = geometry(10_000, 1, (64, 64));
        assert_eq!((g.resized_width, g.resized_height, g.pad_top), (64, 1, 31));
    }

    #[test]
    fn zero_sizes_are_errors() {
        assert_eq!(LetterboxGeometry::new(0, 5, (64, 64)), Err(DetectorError::EmptyImage { width: 0, height: 5 }));
        assert!(LetterboxGeometry::new(5, 5, (64, 0)).is_err());
        assert_eq!(letterbox(&[], 0, 0, (8, 8)), Err(DetectorError::EmptyImage { width: 0, height: 0 }));
    }

    #[test]
    fn buffer_length_is_checked() {
        assert_eq!(
            letterbox(&[0; 11], 2, 2, (4, 4)),
            Err(DetectorError::PixelBuffer { width: 2, height: 2, expected: 12, found: 11 })
        );
    }

    #[test]
    fn boxes_map_back_to_the_source() {
        // 128x96 into 64x64: half size, 8 grey rows on top.
        let g = geometry(128, 96, (64, 64));
        assert_eq!((g.resized_width, g.resized_height, g.pad_top), (64, 48, 8));
        assert_eq!(g.source_box_from_letterbox([16.0, 24.0, 24.0, 32.0]), [32.0, 32.0, 48.0, 48.0]);
        // Clipped to the image.
        assert_eq!(g.source_box_from_letterbox([-4.0, 0.0, 70.0, 64.0]), [0.0, 0.0, 128.0, 96.0]);
    }

    #[test]
    fn letterbox_pads_with_grey_and_centres() {
        // A 2x1 white image into 4x4: r = 2, resized 4x2, pads 1 above, 1 below.
        let lb = letterbox(&[255; 6], 2, 1, (4, 4)).unwrap();
        let rows: Vec<&[u8]> = lb.rgb.chunks(12).collect();
        assert!(rows[0].iter().all(|&v| v == PAD_VALUE));
        assert!(rows[1].iter().chain(rows[2]).all(|&v| v == 255));
        assert!(rows[3].iter().all(|&v| v == PAD_VALUE));
        let nchw = lb.to_nchw_f32();
        assert_eq!(nchw.len(), 48);
        assert_eq!(nchw[0], 114.0 / 255.0);
        assert_eq!(nchw[16 + 4], 1.0); // G plane, row 1, column 0
    }

    #[test]
    fn nchw_is_planar_rgb() {
        let lb = Letterbox { geometry: geometry(2, 1, (2, 1)), rgb: vec![255, 0, 51, 0, 102, 0] };
        assert_eq!(lb.to_nchw_f32(), [1.0, 0.0, 0.0, 0.4, 0.2, 0.0]);
    }

    #[test]
    fn taps_follow_opencv() {
        // Upscale 2 -> 4: centres at -0.25 (clamped), 0.25, 0.75, 1.25 (clamped).
        let taps = linear_taps(2, 4, true);
        assert_eq!(taps[0], Tap { index: 0, next: 1, w0: 2048, w1: 0 });
        assert_eq!(taps[1], Tap { index: 0, next: 1, w0: 1536, w1: 512 });
        assert_eq!(taps[2], Tap { index: 0, next: 1, w0: 512, w1: 1536 });
        assert_eq!(taps[3], Tap { index: 1, next: 1, w0: 2048, w1: 0 });
        // Vertically the fraction stays; only the rows are clamped.
        let taps = linear_taps(2, 4, false);
        assert_eq!(taps[0], Tap { index: 0, next: 0, w0: 512, w1: 1536 });
        assert_eq!(taps[3], Tap { index: 1, next: 1, w0: 1536, w1: 512 });
    }

    #[test]
    fn resize_of_a_constant_is_constant_and_ramps_interpolate() {
        let src = vec![77u8; 5 * 3 * 3];
        assert!(resize_linear_rgb(&src, 5, 3, 7, 11).iter().all(|&v| v == 77));
        // 1-row ramp 0, 100 upscaled to 4: 0, 25, 75, 100.
        let src = [0, 0, 0, 100, 100, 100];
        let out = resize_linear_rgb(&src, 2, 1, 4, 1);
        assert_eq!(out.chunks(3).map(|p| p[0]).collect::<Vec<_>>(), [0, 25, 75, 100]);
        // Exact halving rounds the 2x2 mean half up.
        let src = [1, 1, 1, 2, 2, 2, 2, 2, 2, 1, 1, 1];
        assert_eq!(resize_linear_rgb(&src, 2, 2, 1, 1), [2, 2, 2]);
    }
}
