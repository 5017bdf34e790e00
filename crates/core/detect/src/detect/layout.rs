//! The layouts of a YOLO detection tensor and their decoding into candidates.

use super::Detection;

/// How a model's detection output is laid out. Boxes in every layout are in
/// model-input (letterbox) pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputLayout {
    /// YOLOv5 (and other anchor-based exports): `[1, N, 5 + nc]`, each row
    /// `cx, cy, w, h, objectness, nc class scores`; a candidate's score for
    /// class `c` is `objectness * class_score[c]`.
    YoloV5 {
        /// Number of classes `nc`.
        num_classes: usize,
        /// Number of candidate rows `N`.
        num_candidates: usize,
    },
    /// YOLOv8 / YOLO11 (ultralytics' anchor-free head): `[1, 4 + nc, N]`,
    /// attribute-major: `cx, cy, w, h` then `nc` class scores, each a row of
    /// `N` candidates.
    YoloV8 {
        /// Number of classes `nc`.
        num_classes: usize,
        /// Number of candidates `N`.
        num_candidates: usize,
    },
    /// End-to-end (NMS-free) exports, YOLOv10 / YOLO26 style: `[1, K, 6]`,
    /// each row `x_min, y_min, x_max, y_max, score, class_id`, already
    /// de-duplicated by the model, so no NMS runs on them.
    EndToEnd {
        /// Number of rows `K` (the export's `max_det`).
        max_detections: usize,
    },
    /// RT-DETR (ultralytics' `RTDETRDecoder`): one detection per query, boxes
    /// `cx, cy, w, h` normalised to the input (0-1), no NMS. Ultralytics 8.4
    /// exports `[1, Q, 6]` rows `cx, cy, w, h, score, class_id`
    /// (`num_classes: None`); earlier ones `[1, Q, 4 + nc]` with a sigmoid
    /// score per class.
    RtDetr {
        /// Number of queries `Q`.
        num_queries: usize,
        /// `Some(nc)` for the per-class score layout.
        num_classes: Option<usize>,
    },
}

/// What the model's metadata says its head is, before the output's shape
/// is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum HeadHint {
    /// Nothing said: recognised from the shape.
    Unknown,
    /// `end2end: True` (YOLOv10, YOLO26) or `nms=True` in the export args.
    EndToEnd,
    /// `head: RTDETRDecoder`.
    RtDetr,
}

/// The layout's name and output shape, e.g. `YOLOv8 [1, 84, 8400]`.
impl std::fmt::Display for OutputLayout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = match self {
            OutputLayout::YoloV5 { .. } => "YOLOv5",
            OutputLayout::YoloV8 { .. } => "YOLOv8",
            OutputLayout::EndToEnd { .. } => "end-to-end",
            OutputLayout::RtDetr { .. } => "RT-DETR",
        };
        let [a, b, c] = self.output_shape();
        write!(f, "{name} [{a}, {b}, {c}]")
    }
}

impl OutputLayout {
    /// The class count the layout implies (`None` for the layouts whose
    /// rows carry class ids).
    pub fn num_classes(&self) -> Option<usize> {
        match *self {
            OutputLayout::YoloV5 { num_classes, .. } | OutputLayout::YoloV8 { num_classes, .. } => Some(num_classes),
            OutputLayout::RtDetr { num_classes, .. } => num_classes,
            OutputLayout::EndToEnd { .. } => None,
        }
    }

    /// Whether the model de-duplicates its own detections (end-to-end heads
    /// and RT-DETR): no NMS runs on them.
    pub fn is_nms_free(&self) -> bool {
        matches!(self, OutputLayout::EndToEnd { .. } | OutputLayout::RtDetr { .. })
    }

    /// The output tensor's shape for this layout.
    pub fn output_shape(&self) -> [usize; 3] {
        match *self {
            OutputLayout::YoloV5 { num_classes, num_candidates } => [1, num_candidates, 5 + num_classes],
            OutputLayout::YoloV8 { num_classes, num_candidates } => [1, 4 + num_classes, num_candidates],
            OutputLayout::EndToEnd { max_detections } => [1, max_detections, 6],
            OutputLayout::RtDetr { num_queries, num_classes } => [1, num_queries, num_classes.map_or(6, |nc| 4 + nc)],
        }
    }

    /// Recognises the layout of a detection output of shape `shape`.
    ///
    /// `class_count` is the number of class names, if known; `head` what the
    /// model's metadata says its head is. Without
    /// names, the smaller of the two last dimensions is the attribute one:
    /// `[1, small, big]` is YOLOv8 and `[1, big, small]` YOLOv5, which is what
    /// the exports look like. The error text completes "a YOLO detector
    /// outputs ...".
    pub(crate) fn from_output_shape(
        shape: &[usize],
        class_count: Option<usize>,
        head: HeadHint,
    ) -> Result<OutputLayout, String> {
        let &[batch, a, b] = shape else {
            return Err(String::new());
        };
        if batch != 1 {
            return Err(format!("; this one has batch {batch}, expected 1 (export with batch=1)"));
        }
        if head == HeadHint::RtDetr {
            return match class_count {
                _ if b == 6 => Ok(OutputLayout::RtDetr { num_queries: a, num_classes: None }),
                Some(nc) if b == 4 + nc => Ok(OutputLayout::RtDetr { num_queries: a, num_classes: Some(nc) }),
                None if b > 4 => Ok(OutputLayout::RtDetr { num_queries: a, num_classes: Some(b - 4) }),
                _ => Err(format!(
                    "; its metadata says RTDETRDecoder, whose output is [1, Q, 6] (cx, cy, w, h, score, class) or [1, Q, 4+nc], but the last dimension is {b}"
                )),
            };
        }
        if head == HeadHint::EndToEnd {
            return if b == 6 {
                Ok(OutputLayout::EndToEnd { max_detections: a })
            } else {
                Err(format!(
                    "; its metadata says end2end, whose output is [1, K, 6] (x1, y1, x2, y2, score, class), but the last dimension is {b}"
                ))
            };
        }
        let v8 = a >= 5 && b > a;
        let v5 = b >= 6 && a > b;
        match class_count {
            Some(nc) if v8 && a == 4 + nc => Ok(OutputLayout::YoloV8 { num_classes: nc, num_candidates: b }),
            Some(nc) if v5 && b == 5 + nc => Ok(OutputLayout::YoloV5 { num_classes: nc, num_candidates: a }),
            Some(nc) if b == 6 && a > b && nc != 1 => Ok(OutputLayout::EndToEnd { max_detections: a }),
            Some(nc) => Err(format!(
                "; with {nc} class names that is [1, {}, N] or [1, N, {}]{}",
                4 + nc,
                5 + nc,
                if v8 && a > 4 + nc { " (extra attributes: a segmentation, pose or oriented-box model?)" } else { "" }
            )),
            None if v8 => Ok(OutputLayout::YoloV8 { num_classes: a - 4, num_candidates: b }),
            None if v5 => Ok(OutputLayout::YoloV5 { num_classes: b - 5, num_candidates: a }),
            None => Err("; neither dimension can hold the attributes of more candidates than it has".to_owned()),
        }
    }

    /// The largest finite box centre `(cx, cy)` over all candidates, for the
    /// layouts whose rows are anchors (not end-to-end detections).
    pub(crate) fn largest_centre(&self, output: &[f32]) -> Option<(f32, f32)> {
        let largest = |values: &mut dyn Iterator<Item = f32>| values.filter(|v| v.is_finite()).fold(f32::MIN, f32::max);
        match *self {
            OutputLayout::YoloV8 { num_candidates: n, .. } => {
                Some((largest(&mut output[..n].iter().copied()), largest(&mut output[n..2 * n].iter().copied())))
            }
            OutputLayout::YoloV5 { num_classes, .. } => {
                let rows = || output.chunks_exact(5 + num_classes);
                Some((largest(&mut rows().map(|r| r[0])), largest(&mut rows().map(|r| r[1]))))
            }
            OutputLayout::EndToEnd { .. } | OutputLayout::RtDetr { .. } => None,
        }
    }

    /// Decodes candidates scoring strictly above `confidence` from `output`
    /// (row-major, [`output_shape`](Self::output_shape)). Each candidate takes
    /// its best class (ultralytics' `multi_label=False`). Candidates with a
    /// non-finite, inverted or empty box, a non-finite score, a NaN anywhere in their row, or (end-to-end)
    /// a class id that is not an integer in `0..class_limit` are skipped.
    /// Boxes are `[x_min, y_min, x_max, y_max]` in letterbox pixels; RT-DETR's
    /// normalised ones are scaled by `input_size` (width, height).
    // `!(score > confidence)` on purpose: a NaN score is dropped.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub(crate) fn candidates(
        &self,
        output: &[f32],
        confidence: f32,
        class_limit: Option<usize>,
        input_size: (u32, u32),
    ) -> Vec<Detection> {
        let mut found = Vec::new();
        let corner_box = |cx: f32, cy: f32, w: f32, h: f32| {
            let (cx, cy, w, h) = (f64::from(cx), f64::from(cy), f64::from(w), f64::from(h));
            [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0]
        };
        // A box must be finite and not inverted: a negative (or zero) width or
        // height from a broken model would otherwise map as a real detection.
        let valid_box = |b: &[f64; 4]| b.iter().all(|v| v.is_finite()) && b[2] > b[0] && b[3] > b[1];
        match *self {
            OutputLayout::YoloV8 { num_classes, num_candidates: n } => {
                // Attribute-major: walk class rows in order (contiguous reads),
                // keeping each candidate's best class so far.
                let mut best = vec![(f32::NEG_INFINITY, 0usize, false); n];
                for class in 0..num_classes {
                    let row = &output[(4 + class) * n..(5 + class) * n];
                    for (slot, &score) in best.iter_mut().zip(row) {
                        if score.is_nan() {
                            slot.2 = true;
                        } else if score > slot.0 {
                            *slot = (score, class, slot.2);
                        }
                    }
                }
                for (i, &(score, class_id, has_nan)) in best.iter().enumerate() {
                    if has_nan || !(score > confidence) || !score.is_finite() {
                        continue;
                    }
                    let bbox = corner_box(output[i], output[n + i], output[2 * n + i], output[3 * n + i]);
                    if valid_box(&bbox) {
                        found.push(Detection { bbox, score, class_id });
                    }
                }
            }
            OutputLayout::YoloV5 { num_classes, .. } => {
                for row in output.chunks_exact(5 + num_classes) {
                    let objectness = row[4];
                    // Ultralytics drops rows whose objectness alone is not
                    // above the threshold before scoring classes.
                    if !(objectness > confidence) || row.iter().any(|v| v.is_nan()) {
                        continue;
                    }
                    let (class_id, class_score) = best_class(&row[5..]);
                    let score = objectness * class_score;
                    if !(score > confidence) || !score.is_finite() {
                        continue;
                    }
                    let bbox = corner_box(row[0], row[1], row[2], row[3]);
                    if valid_box(&bbox) {
                        found.push(Detection { bbox, score, class_id });
                    }
                }
            }
            OutputLayout::EndToEnd { .. } => {
                for row in output.chunks_exact(6) {
                    let (score, class) = (row[4], row[5]);
                    if !(score > confidence) || !score.is_finite() || class.fract() != 0.0 || class < 0.0 {
                        continue;
                    }
                    let class_id = class as usize;
                    if class_limit.is_some_and(|limit| class_id >= limit) {
                        continue;
                    }
                    let bbox = [row[0], row[1], row[2], row[3]].map(f64::from);
                    if valid_box(&bbox) {
                        found.push(Detection { bbox, score, class_id });
                    }
                }
            }
            OutputLayout::RtDetr { num_queries, num_classes } => {
                let (w, h) = (f64::from(input_size.0), f64::from(input_size.1));
                let width = num_classes.map_or(6, |nc| 4 + nc);
                for row in output.chunks_exact(width).take(num_queries) {
                    if row.iter().any(|v| v.is_nan()) {
                        continue;
                    }
                    let (score, class) = match num_classes {
                        Some(_) => {
                            let (c, s) = best_class(&row[4..]);
                            (s, c as f32)
                        }
                        None => (row[4], row[5]),
                    };
                    if !(score > confidence) || !score.is_finite() || class.fract() != 0.0 || class < 0.0 {
                        continue;
                    }
                    let class_id = class as usize;
                    if class_limit.is_some_and(|limit| class_id >= limit) {
                        continue;
                    }
                    let [x0, y0, x1, y1] = corner_box(row[0], row[1], row[2], row[3]);
                    let bbox = [x0 * w, y0 * h, x1 * w, y1 * h];
                    if valid_box(&bbox) {
                        found.push(Detection { bbox, score, class_id });
                    }
                }
            }
        }
        found
    }
}

/// The first class with the highest score in a row's class scores, and
/// that score (`f32::NEG_INFINITY` for none).
fn best_class(scores: &[f32]) -> (usize, f32) {
    scores.iter().enumerate().fold((0, f32::NEG_INFINITY), |best, (c, &s)| if s > best.1 { (c, s) } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(shape: &[usize], names: Option<usize>) -> Result<OutputLayout, String> {
        OutputLayout::from_output_shape(shape, names, HeadHint::Unknown)
    }

    #[test]
    fn recognises_ultralytics_shapes() {
        let v8 = OutputLayout::YoloV8 { num_classes: 80, num_candidates: 8400 };
        assert_eq!(layout(&[1, 84, 8400], Some(80)), Ok(v8));
        assert_eq!(layout(&[1, 84, 8400], None), Ok(v8));
        let v5 = OutputLayout::YoloV5 { num_classes: 80, num_candidates: 25200 };
        assert_eq!(layout(&[1, 25200, 85], Some(80)), Ok(v5));
        assert_eq!(layout(&[1, 25200, 85], None), Ok(v5));
        assert_eq!(v8.output_shape(), [1, 84, 8400]);
        assert_eq!(v5.output_shape(), [1, 25200, 85]);
        // One class, tiny input: [1, 5, 21] is YOLOv8.
        assert_eq!(layout(&[1, 5, 21], None), Ok(OutputLayout::YoloV8 { num_classes: 1, num_candidates: 21 }));
    }

    #[test]
    fn layouts_are_named_with_their_shape() {
        assert_eq!(OutputLayout::YoloV8 { num_classes: 80, num_candidates: 8400 }.to_string(), "YOLOv8 [1, 84, 8400]");
        assert_eq!(OutputLayout::EndToEnd { max_detections: 300 }.to_string(), "end-to-end [1, 300, 6]");
    }

    #[test]
    fn names_disambiguate() {
        // [1, 300, 6] with 3 names cannot be YOLOv5 (8 attributes): end-to-end.
        assert_eq!(layout(&[1, 300, 6], Some(3)), Ok(OutputLayout::EndToEnd { max_detections: 300 }));
        // With one name it is YOLOv5 with one class, as without names.
        assert_eq!(layout(&[1, 300, 6], Some(1)), Ok(OutputLayout::YoloV5 { num_classes: 1, num_candidates: 300 }));
        assert_eq!(
            OutputLayout::from_output_shape(&[1, 300, 6], None, HeadHint::EndToEnd),
            Ok(OutputLayout::EndToEnd { max_detections: 300 })
        );
    }

    #[test]
    fn mismatches_explain_themselves() {
        let err = layout(&[1, 116, 8400], Some(80)).unwrap_err();
        assert!(err.contains("[1, 84, N] or [1, N, 85]") && err.contains("segmentation"), "{err}");
        assert!(layout(&[1, 7, 7], None).is_err());
        assert!(layout(&[2, 84, 8400], None).unwrap_err().contains("batch 2"));
        assert!(layout(&[1, 1000], None).is_err());
        assert!(OutputLayout::from_output_shape(&[1, 300, 7], None, HeadHint::EndToEnd)
            .unwrap_err()
            .contains("end2end"));
    }

    #[test]
    fn decodes_v8_attribute_major() {
        // Two classes, three candidates.
        let n = 3;
        #[rustfmt::skip]
        let out = [
            10.0, 50.0, 5.0,   // cx
            10.0, 50.0, 5.0,   // cy
            4.0, 10.0, 2.0,    // w
            2.0, 10.0, 2.0,    // h
            0.9, 0.1, f32::NAN, // class 0
            0.2, 0.6, 0.9,     // class 1
        ];
        let layout = OutputLayout::YoloV8 { num_classes: 2, num_candidates: n };
        let found = layout.candidates(&out, 0.25, Some(2), (64, 64));
        assert_eq!(
            found,
            [
                Detection { bbox: [8.0, 9.0, 12.0, 11.0], score: 0.9, class_id: 0 },
                Detection { bbox: [45.0, 45.0, 55.0, 55.0], score: 0.6, class_id: 1 },
            ]
        );
    }

    #[test]
    fn decodes_v5_rows_with_objectness() {
        #[rustfmt::skip]
        let out = [
            10.0, 10.0, 4.0, 2.0, 0.5, 0.2, 0.8,      // 0.5 * 0.8 = 0.4
            10.0, 10.0, 4.0, 2.0, 0.2, 1.0, 1.0,      // objectness 0.2: dropped
            10.0, 10.0, 4.0, 2.0, 0.9, 0.25, 0.1,     // 0.225: dropped
            f32::INFINITY, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, // infinite box: dropped
            10.0, 10.0, -4.0, 2.0, 1.0, 1.0, 0.0,     // negative width: dropped
            10.0, 10.0, 4.0, 0.0, 1.0, 1.0, 0.0,      // zero height: dropped
        ];
        let layout = OutputLayout::YoloV5 { num_classes: 2, num_candidates: 6 };
        let found = layout.candidates(&out, 0.25, Some(2), (64, 64));
        assert_eq!(found, [Detection { bbox: [8.0, 9.0, 12.0, 11.0], score: 0.4, class_id: 1 }]);
    }

    #[test]
    fn decodes_end_to_end_rows() {
        #[rustfmt::skip]
        let out = [
            1.0, 2.0, 3.0, 4.0, 0.9, 2.0,
            1.0, 2.0, 3.0, 4.0, 0.9, 1.5,  // fractional class: skipped
            1.0, 2.0, 3.0, 4.0, 0.9, 7.0,  // beyond the names: skipped
            1.0, 2.0, 3.0, 4.0, 0.1, 0.0,  // low score
            3.0, 2.0, 1.0, 4.0, 0.9, 0.0,  // inverted: skipped
        ];
        let found = OutputLayout::EndToEnd { max_detections: 5 }.candidates(&out, 0.25, Some(3), (64, 64));
        assert_eq!(found, [Detection { bbox: [1.0, 2.0, 3.0, 4.0], score: 0.9, class_id: 2 }]);
    }

    #[test]
    fn decodes_rt_detr_rows_and_scores_scaled_to_the_input() {
        let rows = OutputLayout::RtDetr { num_queries: 2, num_classes: None };
        #[rustfmt::skip]
        let out = [
            0.5, 0.25, 0.25, 0.5, 0.8, 1.0,
            0.5, 0.5, 0.1, 0.1, 0.1, 0.0,  // low score
        ];
        let found = rows.candidates(&out, 0.25, Some(2), (200, 100));
        assert_eq!(found, [Detection { bbox: [75.0, 0.0, 125.0, 50.0], score: 0.8, class_id: 1 }]);
        let scores = OutputLayout::RtDetr { num_queries: 1, num_classes: Some(3) };
        let found = scores.candidates(&[0.5, 0.5, 0.5, 0.5, 0.1, 0.2, 0.7], 0.25, Some(3), (100, 100));
        assert_eq!(found, [Detection { bbox: [25.0, 25.0, 75.0, 75.0], score: 0.7, class_id: 2 }]);
        assert_eq!(OutputLayout::from_output_shape(&[1, 50, 6], Some(2), HeadHint::RtDetr), Ok(rows_of(50)));
        assert!(OutputLayout::from_output_shape(&[1, 50, 3], None, HeadHint::RtDetr).unwrap_err().contains("RTDETR"));
        assert_eq!(rows_of(50).to_string(), "RT-DETR [1, 50, 6]");
    }

    fn rows_of(num_queries: usize) -> OutputLayout {
        OutputLayout::RtDetr { num_queries, num_classes: None }
    }
}
