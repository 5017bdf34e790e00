//! Class-aware greedy non-maximum suppression.

use std::collections::HashMap;

use super::Detection;

/// Intersection over union of two `[x_min, y_min, x_max, y_max]` boxes
/// (pixel-edge convention: area is `(x_max - x_min) * (y_max - y_min)`, no
/// `+ 1`, like torchvision). Zero when the union is empty.
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = w * h;
    let area = |r: &[f64; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Greedy, class-aware non-maximum suppression, as ultralytics runs it
/// (`torchvision.ops.nms` on class-offset boxes, then `[:max_det]`).
///
/// Candidates are visited by decreasing score (ties keep their input order);
/// one is kept unless a kept box **of the same class** overlaps it with IoU
/// strictly greater than `iou_threshold`. Boxes of different classes never
/// suppress each other. Returns at most `max_detections` detections, sorted
/// by decreasing score. Candidates with a NaN score are dropped.
pub fn non_max_suppression(candidates: &[Detection], iou_threshold: f32, max_detections: usize) -> Vec<Detection> {
    let mut order: Vec<usize> = (0..candidates.len()).filter(|&i| !candidates[i].score.is_nan()).collect();
    // Stable sort: equal scores stay in input order.
    order.sort_by(|&a, &b| candidates[b].score.total_cmp(&candidates[a].score));
    let threshold = f64::from(iou_threshold);
    let mut kept: Vec<Detection> = Vec::new();
    let mut kept_by_class: HashMap<usize, Vec<[f64; 4]>> = HashMap::new();
    for i in order {
        if kept.len() >= max_detections {
            break;
        }
        let candidate = candidates[i];
        let same_class = kept_by_class.entry(candidate.class_id).or_default();
        if same_class.iter().all(|k| iou(k, &candidate.bbox) <= threshold) {
            same_class.push(candidate.bbox);
            kept.push(candidate);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(bbox: [f64; 4], score: f32, class_id: usize) -> Detection {
        Detection { bbox, score, class_id }
    }

    #[test]
    fn iou_of_known_boxes() {
        let a = [10.0, 10.0, 30.0, 30.0];
        assert_eq!(iou(&a, &a), 1.0);
        // 18x18 overlap of two 20x20 boxes: 324 / 476.
        assert!((iou(&a, &[12.0, 12.0, 32.0, 32.0]) - 324.0 / 476.0).abs() < 1e-12);
        assert_eq!(iou(&a, &[30.0, 10.0, 50.0, 30.0]), 0.0); // touching edges
        assert_eq!(iou(&[0.0; 4], &[0.0; 4]), 0.0);
    }

    #[test]
    fn suppresses_within_a_class_only() {
        let candidates = [
            det([12.0, 12.0, 32.0, 32.0], 0.8, 0),
            det([10.0, 10.0, 30.0, 30.0], 0.9, 0),
            det([12.0, 12.0, 32.0, 32.0], 0.7, 1),
            det([40.0, 40.0, 60.0, 60.0], 0.6, 0),
        ];
        let kept = non_max_suppression(&candidates, 0.45, 300);
        assert_eq!(kept, [candidates[1], candidates[2], candidates[3]]);
        // A looser threshold keeps the overlapping pair.
        assert_eq!(non_max_suppression(&candidates, 0.7, 300).len(), 4);
    }

    #[test]
    fn threshold_is_strict() {
        // IoU exactly 0.5: kept at threshold 0.5, suppressed below it.
        let candidates = [det([0.0, 0.0, 2.0, 1.0], 0.9, 0), det([0.0, 0.0, 1.0, 1.0], 0.8, 0)];
        assert_eq!(non_max_suppression(&candidates, 0.5, 10).len(), 2);
        assert_eq!(non_max_suppression(&candidates, 0.49, 10).len(), 1);
    }

    #[test]
    fn max_detections_and_ties() {
        let candidates: Vec<Detection> =
            (0..10).map(|i| det([i as f64 * 10.0, 0.0, i as f64 * 10.0 + 5.0, 5.0], 0.5, 0)).collect();
        let kept = non_max_suppression(&candidates, 0.45, 3);
        assert_eq!(kept, candidates[..3]);
        assert!(non_max_suppression(&candidates, 0.45, 0).is_empty());
    }

    #[test]
    fn nan_scores_are_dropped() {
        let candidates = [det([0.0, 0.0, 1.0, 1.0], f32::NAN, 0), det([0.0, 0.0, 1.0, 1.0], 0.3, 0)];
        assert_eq!(non_max_suppression(&candidates, 0.45, 10), [candidates[1]]);
    }
}
