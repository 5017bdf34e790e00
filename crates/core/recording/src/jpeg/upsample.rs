//! Chroma upsampling and YCbCr → RGB as libjpeg-turbo does them by default
//! (`do_fancy_upsampling`: the triangle filters of `jdsample.c`; the
//! fixed-point tables of `jdcolor.c`), so the RGB samples are the same.

/// One component's decoded samples: `width × height` real samples in rows of
/// `stride` (the block-padded width).
pub struct Plane<'a> {
    /// The samples, row by row.
    pub samples: &'a [u8],
    /// Distance between rows.
    pub stride: usize,
    /// Samples that belong to the image (libjpeg's `downsampled_width`).
    pub width: usize,
    /// Rows that belong to the image (`downsampled_height`).
    pub height: usize,
}

impl Plane<'_> {
    /// Row `y`, clamped into the image (libjpeg's context rows above the
    /// first and below the last row repeat that row).
    fn row(&self, y: isize) -> &[u8] {
        let y = y.clamp(0, self.height as isize - 1) as usize;
        &self.samples[y * self.stride..y * self.stride + self.width]
    }
}

/// Upsamples a plane by the integer factors `(h, v)` to at least
/// `out_width × out_height` samples (row-major, `out_width` wide).
pub fn upsample(plane: &Plane, h: usize, v: usize, out_width: usize, out_height: usize) -> Vec<u8> {
    let mut out = vec![0u8; out_width * out_height];
    let fancy = plane.width > 2;
    // A whole upsampled row (2 × width may exceed the image by one sample).
    let mut scratch = vec![0u8; 2 * plane.width];
    for out_y in 0..out_height {
        let line = &mut out[out_y * out_width..(out_y + 1) * out_width];
        let in_y = (out_y / v) as isize;
        match (h, v) {
            (1, 1) => line.copy_from_slice(&plane.row(in_y)[..out_width]),
            (2, 1) if fancy => {
                h2v1_fancy(plane.row(in_y), &mut scratch);
                line.copy_from_slice(&scratch[..out_width]);
            }
            (2, 2) if fancy => {
                // The nearer row, and the next nearer: above for the upper
                // output row of the pair, below for the lower.
                let other = if out_y % 2 == 0 { in_y - 1 } else { in_y + 1 };
                h2v2_fancy(plane.row(in_y), plane.row(other), &mut scratch);
                line.copy_from_slice(&scratch[..out_width]);
            }
            (1, 2) => {
                let (other, bias) = if out_y % 2 == 0 { (in_y - 1, 1) } else { (in_y + 1, 2) };
                let (near, far) = (plane.row(in_y), plane.row(other));
                for (o, (n, f)) in line.iter_mut().zip(near.iter().zip(far)) {
                    *o = ((u32::from(*n) * 3 + u32::from(*f) + bias) >> 2) as u8;
                }
            }
            _ => {
                // Any other factor: each sample repeated (libjpeg's int_upsample).
                let row = plane.row(in_y);
                for (x, o) in line.iter_mut().enumerate() {
                    *o = row[(x / h).min(row.len() - 1)];
                }
            }
        }
    }
    out
}

/// `jdsample.c`'s h2v1 fancy upsampling of one row: each output is ¾ of the
/// nearer input and ¼ of the further, rounding alternately down and up.
fn h2v1_fancy(row: &[u8], full: &mut [u8]) {
    let n = row.len();
    let s = |i: usize| u32::from(row[i]);
    full[0] = row[0];
    full[1] = ((s(0) * 3 + s(1) + 2) >> 2) as u8;
    for i in 1..n - 1 {
        let v = s(i) * 3;
        full[2 * i] = ((v + s(i - 1) + 1) >> 2) as u8;
        full[2 * i + 1] = ((v + s(i + 1) + 2) >> 2) as u8;
    }
    full[2 * n - 2] = ((s(n - 1) * 3 + s(n - 2) + 1) >> 2) as u8;
    full[2 * n - 1] = row[n - 1];
}

/// `jdsample.c`'s h2v2 fancy upsampling of one output row from its nearer
/// input row and the next nearer one: column sums 3·near + far, then ¾/¼
/// across, rounding by 8 and 7 alternately.
fn h2v2_fancy(near: &[u8], far: &[u8], full: &mut [u8]) {
    let n = near.len();
    let sum = |i: usize| u32::from(near[i]) * 3 + u32::from(far[i]);
    let (mut last, mut this) = (sum(0), sum(1));
    full[0] = ((last * 4 + 8) >> 4) as u8;
    full[1] = ((last * 3 + this + 7) >> 4) as u8;
    for i in 1..n - 1 {
        let next = sum(i + 1);
        full[2 * i] = ((this * 3 + last + 8) >> 4) as u8;
        full[2 * i + 1] = ((this * 3 + next + 7) >> 4) as u8;
        last = this;
        this = next;
    }
    full[2 * n - 2] = ((this * 3 + last + 8) >> 4) as u8;
    full[2 * n - 1] = ((this * 4 + 7) >> 4) as u8;
}

/// `jdcolor.c`'s YCbCr → RGB tables (16-bit fixed point).
pub struct YccToRgb {
    cr_r: [i32; 256],
    cb_b: [i32; 256],
    cr_g: [i32; 256],
    cb_g: [i32; 256],
}

impl Default for YccToRgb {
    fn default() -> Self {
        Self::new()
    }
}

impl YccToRgb {
    /// The tables, built as libjpeg builds them.
    pub fn new() -> Self {
        const SCALEBITS: u32 = 16;
        const ONE_HALF: i32 = 1 << (SCALEBITS - 1);
        let fix = |x: f64| (x * f64::from(1 << SCALEBITS) + 0.5) as i32;
        let mut t = YccToRgb { cr_r: [0; 256], cb_b: [0; 256], cr_g: [0; 256], cb_g: [0; 256] };
        for i in 0..256 {
            let x = i as i32 - 128;
            t.cr_r[i] = (fix(1.40200) * x + ONE_HALF) >> SCALEBITS;
            t.cb_b[i] = (fix(1.77200) * x + ONE_HALF) >> SCALEBITS;
            t.cr_g[i] = -fix(0.71414) * x;
            t.cb_g[i] = -fix(0.34414) * x + ONE_HALF;
        }
        t
    }

    /// One pixel.
    #[inline]
    pub fn rgb(&self, y: u8, cb: u8, cr: u8) -> [u8; 3] {
        let (y, cb, cr) = (i32::from(y), usize::from(cb), usize::from(cr));
        let clamp = |v: i32| v.clamp(0, 255) as u8;
        [clamp(y + self.cr_r[cr]), clamp(y + ((self.cb_g[cb] + self.cr_g[cr]) >> 16)), clamp(y + self.cb_b[cb])]
    }
}
