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
//! A raw YOLOv5 head (YOLOv5-Lite and other exports that stop before
//! `Detect`'s grid decoding) outputs `[1, 3 N, 5 + nc]` for the same `N`:
//! per level, three anchors in turn, each over the grid row-major, every
//! value after its sigmoid (so boxes are in 0-1). It decodes only with the
//! anchors the model was trained with (YOLOv5's `model.yaml`, or
//! autoanchor's when it changed them): `cx = (2 x - 0.5 + col) s`, `w = (2
//! w)^2 anchor_w`, likewise `y` and `h`. Without them the model is refused,
//! naming what to give.
//!
//! YOLOX's input convention differs from ultralytics': BGR channels, values
//! 0-255 (no `/255`), the frame in the top-left corner at `floor(w r) x
//! floor(h r)`, padded with 114 right and below
//! ([`InputConvention::YOLOX`](super::InputConvention::YOLOX)).

/// The strides of YOLOX's three output levels, in output order.
pub const YOLOX_STRIDES: [u32; 3] = [8, 16, 32];

/// A head whose boxes rovmap decodes on the grid.
#[derive(Clone, Debug, PartialEq)]
pub enum GridHead {
    /// YOLOX's anchor-free rows (offsets and log sizes).
    Yolox,
    /// YOLOv5's sigmoid rows with these anchors, `(width, height)` in input
    /// pixels, three per level, levels in stride order (8, 16, 32).
    YoloV5 {
        /// Nine `(width, height)` anchors.
        anchors: Vec<[f32; 2]>,
    },
}

impl GridHead {
    /// Decodes rows of `attributes` values each to pixels in place.
    pub(crate) fn decode(&self, output: &mut [f32], attributes: usize, width: u32, height: u32) {
        match self {
            GridHead::Yolox => decode_yolox(output, attributes, width, height),
            GridHead::YoloV5 { anchors } => decode_yolov5(output, attributes, width, height, anchors),
        }
    }
}

/// Decodes raw YOLOv5 rows (see the module documentation) in place.
pub(crate) fn decode_yolov5(output: &mut [f32], attributes: usize, width: u32, height: u32, anchors: &[[f32; 2]]) {
    let mut rows = output.chunks_exact_mut(attributes);
    for (level, stride) in YOLOX_STRIDES.into_iter().enumerate() {
        let (columns, grid_rows) = (width / stride, height / stride);
        let s = stride as f32;
        for anchor in anchors.iter().skip(3 * level).take(3) {
            for cell in 0..columns * grid_rows {
                let Some(row) = rows.next() else { return };
                let (col, grid_row) = ((cell % columns) as f32, (cell / columns) as f32);
                row[0] = (2.0 * row[0] - 0.5 + col) * s;
                row[1] = (2.0 * row[1] - 0.5 + grid_row) * s;
                row[2] = (2.0 * row[2]).powi(2) * anchor[0];
                row[3] = (2.0 * row[3]).powi(2) * anchor[1];
            }
        }
    }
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
    fn a_yolov5_row_decodes_with_its_anchor() {
        // 32x32 input: stride 8 has 4x4 cells, 3 anchors: 48 rows; then 3 x 4, 3 x 1.
        let anchors: Vec<[f32; 2]> = (1..=9).map(|k| [k as f32, 2.0 * k as f32]).collect();
        let mut out = vec![0.5f32; 63 * 6];
        decode_yolov5(&mut out, 6, 32, 32, &anchors);
        // Row 16 + 5: stride 8, anchor 1, cell (1, 1): centre 12, 12, anchor (2, 4).
        assert_eq!(&out[21 * 6..21 * 6 + 4], &[12.0, 12.0, 2.0, 4.0]);
        // Row 48 + 4 + 3: stride 16, anchor 1 (the fifth), cell (1, 1).
        assert_eq!(&out[55 * 6..55 * 6 + 4], &[24.0, 24.0, 5.0, 10.0]);
        assert_eq!(&out[62 * 6..62 * 6 + 4], &[16.0, 16.0, 9.0, 18.0]);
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
