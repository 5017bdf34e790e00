//! Heads whose boxes the graph leaves on the grid, decoded by rovmap.
//!
//! A YOLOX export (YOLOX's `tools/export_onnx.py`, `decode_in_inference`
//! off, as its ONNX demos use) outputs `[1, N, 5 + nc]` rows `x, y, log w,
//! log h, objectness, class scores` (the scores after their sigmoids), with
//! `x, y` in cells of the row's grid and `log w, log h` in its strides. The
//! rows run over the stride 8, 16 and 32 grids in turn, each row-major, so
//! `N = sum (W / s)(H / s)`. Decoded as YOLOX's `decode_outputs` does:
//! `cx = (x + col) s`, `cy = (y + row) s`, `w = exp(log w) s`, `h = exp(log
//! h) s`, the rows then being YOLOv5's (`objectness x class score`).
//!
//! YOLOX's input convention differs from ultralytics': BGR channels, values
//! 0-255 (no `/255`), the frame in the top-left corner at `floor(w r) x
//! floor(h r)`, padded with 114 right and below ([`InputConvention::YOLOX`]).

use super::Placement;

/// The strides of YOLOX's three output levels, in output order.
pub const YOLOX_STRIDES: [u32; 3] = [8, 16, 32];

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

/// The number of rows of a YOLOX output for a `width x height` input, if
/// both are multiples of the largest stride.
pub(crate) fn yolox_rows(width: u32, height: u32) -> Option<usize> {
    let largest = YOLOX_STRIDES[YOLOX_STRIDES.len() - 1];
    if !width.is_multiple_of(largest) || !height.is_multiple_of(largest) {
        return None;
    }
    Some(YOLOX_STRIDES.iter().map(|s| ((width / s) * (height / s)) as usize).sum())
}

/// Decodes YOLOX rows of `attributes` values each (`5 + nc`) to pixels in
/// place (see the module documentation). `output` must hold
/// [`yolox_rows`]`(width, height)` rows.
pub(crate) fn decode_yolox(output: &mut [f32], attributes: usize, width: u32, height: u32) {
    let mut rows = output.chunks_exact_mut(attributes);
    for stride in YOLOX_STRIDES {
        let (columns, grid_rows) = (width / stride, height / stride);
        let s = stride as f32;
        for cell in 0..columns * grid_rows {
            let Some(row) = rows.next() else { return };
            let (col, grid_row) = ((cell % columns) as f32, (cell / columns) as f32);
            row[0] = (row[0] + col) * s;
            row[1] = (row[1] + grid_row) * s;
            row[2] = row[2].exp() * s;
            row[3] = row[3].exp() * s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_follow_the_three_grids() {
        assert_eq!(yolox_rows(640, 640), Some(8400));
        assert_eq!(yolox_rows(416, 416), Some(3549));
        assert_eq!(yolox_rows(64, 96), Some(8 * 12 + 4 * 6 + 2 * 3));
        assert_eq!(yolox_rows(100, 64), None);
    }

    #[test]
    fn a_row_decodes_with_its_cell_and_stride() {
        // 64x32 input: stride 8 has 8x4 cells (32 rows), stride 16 4x2, 32 2x1.
        let n = yolox_rows(64, 32).unwrap();
        let mut out = vec![0.0f32; n * 6];
        // Row 9: stride 8, cell (col 1, row 1). Row 32 + 5: stride 16, cell (1, 1).
        out[9 * 6..9 * 6 + 4].copy_from_slice(&[0.5, 0.25, 0.0, 2f32.ln()]);
        out[37 * 6..37 * 6 + 4].copy_from_slice(&[0.5, 0.5, 0.0, 0.0]);
        decode_yolox(&mut out, 6, 64, 32);
        assert_eq!(&out[9 * 6..9 * 6 + 4], &[12.0, 10.0, 8.0, 16.0]);
        assert_eq!(&out[37 * 6..37 * 6 + 4], &[24.0, 24.0, 16.0, 16.0]);
    }
}
