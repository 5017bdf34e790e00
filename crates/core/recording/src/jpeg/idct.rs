//! The inverse DCT libjpeg-turbo decodes with by default (`JDCT_ISLOW`, the
//! accurate integer IDCT of `jidctint.c`: Loeffler-Ligtenberg-Moschytz with
//! 13-bit constants and 2 extra bits between the passes), reproduced so that
//! the output samples are the same integers.

/// Fixed-point constants, `round(x · 2^13)`. The arithmetic is 32-bit and
/// wraps (valid data never comes near the limits; corrupt data must not
/// panic), as libjpeg-turbo's is on 32-bit systems.
const CONST_BITS: u32 = 13;
const PASS1_BITS: u32 = 2;
const FIX_0_298631336: W = W(2446);
const FIX_0_390180644: W = W(3196);
const FIX_0_541196100: W = W(4433);
const FIX_0_765366865: W = W(6270);
const FIX_0_899976223: W = W(7373);
const FIX_1_175875602: W = W(9633);
const FIX_1_501321110: W = W(12299);
const FIX_1_847759065: W = W(15137);
const FIX_1_961570560: W = W(16069);
const FIX_2_053119869: W = W(16819);
const FIX_2_562915447: W = W(20995);
const FIX_3_072711026: W = W(25172);

type W = std::num::Wrapping<i32>;
#[allow(non_snake_case)]
const fn W(v: i32) -> W {
    std::num::Wrapping(v)
}

/// `x / 2^n` rounded half up (libjpeg's `DESCALE`).
#[inline]
fn descale(x: W, n: u32) -> W {
    (x + W(1 << (n - 1))) >> n as usize
}

/// libjpeg's post-IDCT range limit: the sample is `x + 128` clamped to
/// 0..=255, with libjpeg's wrap-around for the wild values corrupt data can
/// give (the index is masked to 10 bits).
#[inline]
fn range_limit(x: W) -> u8 {
    let i = x.0 & 0x3ff;
    match i {
        0..=127 => (i + 128) as u8,
        128..=511 => 255,
        512..=895 => 0,
        _ => (i - 896) as u8,
    }
}

/// The 1-D butterfly both passes share: the eight inputs in natural order
/// (already scaled), the eight outputs before the final descale.
#[inline]
fn butterfly(v: [W; 8]) -> [W; 8] {
    // Even part.
    let (z2, z3) = (v[2], v[6]);
    let z1 = (z2 + z3) * FIX_0_541196100;
    let tmp2 = z1 - z3 * FIX_1_847759065;
    let tmp3 = z1 + z2 * FIX_0_765366865;
    let tmp0 = (v[0] + v[4]) << CONST_BITS as usize;
    let tmp1 = (v[0] - v[4]) << CONST_BITS as usize;
    let (tmp10, tmp13, tmp11, tmp12) = (tmp0 + tmp3, tmp0 - tmp3, tmp1 + tmp2, tmp1 - tmp2);
    // Odd part.
    let (mut t0, mut t1, mut t2, mut t3) = (v[7], v[5], v[3], v[1]);
    let mut z1 = t0 + t3;
    let mut z2 = t1 + t2;
    let mut z3 = t0 + t2;
    let mut z4 = t1 + t3;
    let z5 = (z3 + z4) * FIX_1_175875602;
    t0 *= FIX_0_298631336;
    t1 *= FIX_2_053119869;
    t2 *= FIX_3_072711026;
    t3 *= FIX_1_501321110;
    z1 = -(z1 * FIX_0_899976223);
    z2 = -(z2 * FIX_2_562915447);
    z3 = -(z3 * FIX_1_961570560);
    z4 = -(z4 * FIX_0_390180644);
    z3 += z5;
    z4 += z5;
    t0 += z1 + z3;
    t1 += z2 + z4;
    t2 += z2 + z3;
    t3 += z1 + z4;
    [tmp10 + t3, tmp11 + t2, tmp12 + t1, tmp13 + t0, tmp13 - t0, tmp12 - t1, tmp11 - t2, tmp10 - t3]
}

/// Dequantizes and inverse-transforms one block: `coefficients` and
/// `quantization` in natural (row-major) order; writes 8 rows of 8 samples
/// at `out[row * stride + col]`.
pub fn idct_islow(coefficients: &[i16; 64], quantization: &[u16; 64], out: &mut [u8], stride: usize) {
    let mut input = [W(0); 64];
    for ((v, &c), &q) in input.iter_mut().zip(coefficients).zip(quantization) {
        *v = W(i32::from(c)) * W(i32::from(q));
    }
    let mut workspace = [W(0); 64];
    // Pass 1: columns, results scaled up by 2^PASS1_BITS.
    for col in 0..8 {
        let c: [W; 8] = std::array::from_fn(|row| input[row * 8 + col]);
        if c[1..].iter().all(|v| v.0 == 0) {
            let dc = c[0] << PASS1_BITS as usize;
            for row in 0..8 {
                workspace[row * 8 + col] = dc;
            }
            continue;
        }
        let result = butterfly(c);
        for (row, r) in result.iter().enumerate() {
            workspace[row * 8 + col] = descale(*r, CONST_BITS - PASS1_BITS);
        }
    }
    // Pass 2: rows, descaled by the pass-1 bits and the 8 of the 2-D DCT.
    for (row, w) in workspace.chunks_exact(8).enumerate() {
        let line = &mut out[row * stride..row * stride + 8];
        if w[1..].iter().all(|v| v.0 == 0) {
            line.fill(range_limit(descale(w[0], PASS1_BITS + 3)));
            continue;
        }
        let result = butterfly([w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]]);
        for (sample, r) in line.iter_mut().zip(result) {
            *sample = range_limit(descale(r, CONST_BITS + PASS1_BITS + 3));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat block is its DC over 8, centred on 128.
    #[test]
    fn a_dc_only_block_is_flat() {
        let mut c = [0i16; 64];
        c[0] = 80;
        let q = [1u16; 64];
        let mut out = [0u8; 64];
        idct_islow(&c, &q, &mut out, 8);
        assert!(out.iter().all(|&v| v == 138), "{out:?}");
    }

    /// Against the floating-point IDCT: within one level on random blocks.
    #[test]
    fn matches_the_exact_idct_within_a_level() {
        let mut state = 12345u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for _ in 0..200 {
            let mut c = [0i16; 64];
            for (i, v) in c.iter_mut().enumerate() {
                let spread = if i == 0 { 600 } else { 60 };
                *v = (next() % (2 * spread + 1)) as i16 - spread as i16;
            }
            let q = [1u16; 64];
            let mut out = [0u8; 64];
            idct_islow(&c, &q, &mut out, 8);
            for y in 0..8 {
                for x in 0..8 {
                    let mut sum = 0.0;
                    for v in 0..8 {
                        for u in 0..8 {
                            let cu = if u == 0 { std::f64::consts::FRAC_1_SQRT_2 } else { 1.0 };
                            let cv = if v == 0 { std::f64::consts::FRAC_1_SQRT_2 } else { 1.0 };
                            sum += cu
                                * cv
                                * f64::from(c[v * 8 + u])
                                * (((2 * x + 1) as f64 * u as f64 * std::f64::consts::PI) / 16.0).cos()
                                * (((2 * y + 1) as f64 * v as f64 * std::f64::consts::PI) / 16.0).cos();
                        }
                    }
                    let exact = (sum / 4.0 + 128.0).round().clamp(0.0, 255.0);
                    assert!((f64::from(out[y * 8 + x]) - exact).abs() <= 1.0, "{} vs {exact}", out[y * 8 + x]);
                }
            }
        }
    }
}
