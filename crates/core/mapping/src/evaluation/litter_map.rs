//! How good a litter map is: mapped objects matched one-to-one to ground-truth
//! items (minimum total distance, within a gate), then RMSE in x, in y and
//! overall, precision, recall, duplicates and per-object errors.
//!
//! Ground truth comes from the recording's metadata (`rovmap.ground_truth`,
//! written by rovmap's simulator), a JSON or CSV file, or the browser's clicks.

use serde::{Deserialize, Serialize};

use crate::assignment::linear_sum_assignment;

/// One ground-truth litter item.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundTruthItem {
    /// Its name or number.
    pub id: String,
    /// Its class, when known.
    #[serde(default)]
    pub class: Option<String>,
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
}

/// One mapped object, as the evaluation sees it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MappedItem {
    /// Map object id.
    pub id: u64,
    /// Its class name.
    pub class: Option<String>,
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
    /// The position's covariance `[xx, xy, yx, yy]`, square metres (maps
    /// rovmap built; a map read from a file may have none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance_m2: Option<[f64; 4]>,
    /// Detections fused into it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observations: Option<usize>,
}

/// A matched pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MatchedPair {
    /// Ground-truth id.
    pub truth_id: String,
    /// Map object id.
    pub map_id: u64,
    /// Map minus truth, x, metres.
    pub dx_m: f64,
    /// Map minus truth, y, metres.
    pub dy_m: f64,
    /// Horizontal distance, metres.
    pub distance_m: f64,
    /// Whether the classes agree (`None` if either is unknown).
    pub class_correct: Option<bool>,
}

/// The evaluation of a map.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapEvaluation {
    /// The gate: pairs farther apart than this are not matched, metres.
    pub gate_m: f64,
    /// Matched pairs, in ground-truth order.
    pub pairs: Vec<MatchedPair>,
    /// RMSE of x over the pairs, metres (NaN without pairs).
    pub rmse_x_m: f64,
    /// RMSE of y, metres.
    pub rmse_y_m: f64,
    /// RMSE of the horizontal distance, metres.
    pub rmse_m: f64,
    /// Matched map objects / map objects (1 for an empty map).
    pub precision: f64,
    /// Matched ground-truth items / ground-truth items (1 with no ground truth).
    pub recall: f64,
    /// Unmatched map objects within the gate of an already matched item: the
    /// same object mapped twice.
    pub duplicates: Vec<u64>,
    /// Unmatched map objects that are not duplicates.
    pub false_positives: Vec<u64>,
    /// Ground-truth items without a map object.
    pub missed: Vec<String>,
    /// Share of pairs whose classes agree (NaN when no pair has both classes).
    pub class_accuracy: f64,
}

/// Matches `map` to `truth` (minimum total distance, pairs within `gate_m`
/// only) and scores the result.
pub fn evaluate_map(map: &[MappedItem], truth: &[GroundTruthItem], gate_m: f64) -> MapEvaluation {
    let (rows, cols) = (truth.len(), map.len());
    let distance = |t: &GroundTruthItem, m: &MappedItem| ((m.x - t.x).powi(2) + (m.y - t.y).powi(2)).sqrt();
    let mut cost = vec![f64::INFINITY; rows * cols];
    for (i, t) in truth.iter().enumerate() {
        for (j, m) in map.iter().enumerate() {
            let d = distance(t, m);
            if d <= gate_m {
                cost[i * cols + j] = d;
            }
        }
    }
    let assignment = linear_sum_assignment(&cost, rows, cols);
    let mut map_matched = vec![false; cols];
    let mut truth_matched = vec![false; rows];
    let mut pairs = Vec::new();
    for (i, j) in assignment {
        let (t, m) = (&truth[i], &map[j]);
        map_matched[j] = true;
        truth_matched[i] = true;
        let class_correct = match (&t.class, &m.class) {
            (Some(a), Some(b)) => Some(a.eq_ignore_ascii_case(b)),
            _ => None,
        };
        pairs.push(MatchedPair {
            truth_id: t.id.clone(),
            map_id: m.id,
            dx_m: m.x - t.x,
            dy_m: m.y - t.y,
            distance_m: distance(t, m),
            class_correct,
        });
    }
    let n = pairs.len() as f64;
    let rms = |f: &dyn Fn(&MatchedPair) -> f64| {
        if pairs.is_empty() {
            f64::NAN
        } else {
            (pairs.iter().map(|p| f(p).powi(2)).sum::<f64>() / n).sqrt()
        }
    };
    let (mut duplicates, mut false_positives) = (Vec::new(), Vec::new());
    for (_, m) in map.iter().enumerate().filter(|(j, _)| !map_matched[*j]) {
        let near_matched = truth.iter().enumerate().any(|(i, t)| truth_matched[i] && distance(t, m) <= gate_m);
        if near_matched {
            duplicates.push(m.id);
        } else {
            false_positives.push(m.id);
        }
    }
    let classified: Vec<bool> = pairs.iter().filter_map(|p| p.class_correct).collect();
    MapEvaluation {
        gate_m,
        rmse_x_m: rms(&|p| p.dx_m),
        rmse_y_m: rms(&|p| p.dy_m),
        rmse_m: rms(&|p| p.distance_m),
        precision: if cols == 0 { 1.0 } else { n / cols as f64 },
        recall: if rows == 0 { 1.0 } else { n / rows as f64 },
        duplicates,
        false_positives,
        missed: truth.iter().enumerate().filter(|(i, _)| !truth_matched[*i]).map(|(_, t)| t.id.clone()).collect(),
        class_accuracy: if classified.is_empty() {
            f64::NAN
        } else {
            classified.iter().filter(|c| **c).count() as f64 / classified.len() as f64
        },
        pairs,
    }
}

/// Problems reading ground truth.
#[derive(Debug, thiserror::Error)]
pub enum GroundTruthError {
    /// JSON that is not a list of items.
    #[error(
        "this is not a labels or ground-truth file rovmap reads: {0}. It reads rovmap's labels JSON \
         ({{\"litter\": [...]}}), a JSON list of {{\"id\", \"class\", \"x\", \"y\"}} objects (metres), \
         the simulator's `litter` list, or CSV with a header such as `id,class,x_m,y_m`"
    )]
    Json(String),
    /// A CSV without the needed columns, or a bad number.
    #[error("ground truth (CSV) line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The recording has no ground truth.
    #[error("the recording has no `rovmap.ground_truth` metadata with a `litter` list")]
    NotInRecording,
}

/// The metadata record rovmap's simulator writes ground truth into.
pub const GROUND_TRUTH_METADATA: &str = "rovmap.ground_truth";

/// Reads ground truth from JSON: a list of objects with `x`, `y` (metres)
/// and optional `id` (string or number) and `class`. The simulator's `litter`
/// list has this shape.
pub fn ground_truth_from_json(text: &str) -> Result<Vec<GroundTruthItem>, GroundTruthError> {
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| GroundTruthError::Json(format!("it is not valid JSON ({e})")))?;
    let list = match &value {
        serde_json::Value::Array(a) => a,
        serde_json::Value::Object(o) => {
            match o.get("litter").or_else(|| o.get("ground_truth")).or_else(|| o.get("items")) {
                Some(serde_json::Value::Array(a)) => a,
                _ => return Err(GroundTruthError::Json("an object without a `litter` list".into())),
            }
        }
        _ => return Err(GroundTruthError::Json("neither a list nor an object".into())),
    };
    list.iter()
        .enumerate()
        .map(|(k, item)| {
            let number = |key: &str| item.get(key).and_then(serde_json::Value::as_f64).filter(|v| v.is_finite());
            let (Some(x), Some(y)) = (number("x"), number("y")) else {
                return Err(GroundTruthError::Json(format!("item {k} has no finite `x` and `y`")));
            };
            let id = match item.get("id") {
                Some(serde_json::Value::String(s)) => s.clone(),
                Some(serde_json::Value::Number(n)) => n.to_string(),
                _ => (k + 1).to_string(),
            };
            let class = item.get("class").and_then(|c| c.as_str()).map(str::to_string);
            Ok(GroundTruthItem { id, class, x, y })
        })
        .collect()
}

/// Reads ground truth from CSV (RFC 4180) with a header naming at least `x`
/// and `y` (metres), optionally `id` and `class`, in any order.
pub fn ground_truth_from_csv(text: &str) -> Result<Vec<GroundTruthItem>, GroundTruthError> {
    let records = crate::csv::records(text).map_err(|(line, message)| GroundTruthError::Csv { line, message })?;
    let mut records = records.into_iter();
    let Some((header_line, header)) = records.next() else {
        return Ok(Vec::new());
    };
    let columns: Vec<String> = header.iter().map(|c| c.to_ascii_lowercase()).collect();
    let find = |name: &str| columns.iter().position(|c| c == name || c == &format!("{name}_m"));
    let (Some(xi), Some(yi)) = (find("x"), find("y")) else {
        return Err(GroundTruthError::Csv {
            line: header_line,
            message: format!("the header `{}` has no `x` and `y` columns", header.join(",")),
        });
    };
    let (idi, classi) = (find("id"), find("class"));
    records
        .map(|(line, fields)| {
            let number = |i: usize, name: &str| {
                let field = fields.get(i).map_or("", String::as_str);
                crate::csv::finite_number(field).ok_or_else(|| GroundTruthError::Csv {
                    line,
                    message: format!("`{name}` is `{field}`, not a finite number"),
                })
            };
            Ok(GroundTruthItem {
                id: idi.and_then(|i| fields.get(i)).map_or_else(|| line.to_string(), String::clone),
                class: classi.and_then(|i| fields.get(i)).filter(|s| !s.is_empty()).cloned(),
                x: number(xi, "x")?,
                y: number(yi, "y")?,
            })
        })
        .collect()
}

/// Writes ground truth as CSV (`id,class,x_m,y_m`, RFC 4180 quoting), the
/// form [`ground_truth_from_csv`] reads.
pub fn ground_truth_to_csv(items: &[GroundTruthItem]) -> String {
    use crate::csv::field;
    let mut out = String::from("id,class,x_m,y_m\n");
    for t in items {
        out.push_str(&format!("{},{},{},{}\n", field(&t.id), field(t.class.as_deref().unwrap_or("")), t.x, t.y));
    }
    out
}

/// Ground truth from a recording's metadata (`rovmap.ground_truth`'s `litter`).
pub fn ground_truth_from_metadata(
    metadata: &[crate::recording::MetadataRecord],
) -> Result<Vec<GroundTruthItem>, GroundTruthError> {
    recorded_litter_json(metadata).ok_or(GroundTruthError::NotInRecording).and_then(ground_truth_from_json)
}

/// The `litter` entry of the recording's `rovmap.ground_truth` metadata.
pub(crate) fn recorded_litter_json(metadata: &[crate::recording::MetadataRecord]) -> Option<&str> {
    metadata.iter().find(|m| m.name == GROUND_TRUTH_METADATA).and_then(|m| m.entries.get("litter")).map(String::as_str)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(id: &str, x: f64, y: f64) -> GroundTruthItem {
        GroundTruthItem { id: id.into(), class: Some("glass".into()), x, y }
    }

    fn mapped(id: u64, x: f64, y: f64) -> MappedItem {
        MappedItem { id, class: Some("glass".into()), x, y, covariance_m2: None, observations: None }
    }

    #[test]
    fn matching_is_optimal_not_greedy_and_counts_duplicates_and_misses() {
        // Greedy nearest-first would pair m1 with t2 (0.05) and leave t1 far;
        // the optimum pairs m1-t1 and m2-t2.
        let truth = [truth("t1", 0.0, 0.0), truth("t2", 0.2, 0.0), truth("t3", 5.0, 5.0)];
        let map = [mapped(1, 0.15, 0.0), mapped(2, 0.35, 0.0), mapped(3, 0.22, 0.02), mapped(4, -3.0, 0.0)];
        let e = evaluate_map(&map, &truth, 0.3);
        let pairs: Vec<(&str, u64)> = e.pairs.iter().map(|p| (p.truth_id.as_str(), p.map_id)).collect();
        assert!(pairs.contains(&("t1", 1)) && pairs.len() == 2, "{pairs:?}");
        assert_eq!(e.missed, vec!["t3".to_string()]);
        assert_eq!(e.false_positives, vec![4]);
        assert_eq!(e.duplicates.len(), 1);
        assert!((e.precision - 0.5).abs() < 1e-12 && (e.recall - 2.0 / 3.0).abs() < 1e-12);
        let d: Vec<f64> = e.pairs.iter().map(|p| p.dx_m).collect();
        let rmse_x = (d.iter().map(|v| v * v).sum::<f64>() / 2.0).sqrt();
        assert!((e.rmse_x_m - rmse_x).abs() < 1e-12);
        assert_eq!(e.class_accuracy, 1.0);
    }

    #[test]
    fn csv_and_json_round_trip_and_errors_name_the_line() {
        let items = vec![truth("a", 1.5, -0.25), GroundTruthItem { id: "b".into(), class: None, x: 0.0, y: 2.0 }];
        assert_eq!(ground_truth_from_csv(&ground_truth_to_csv(&items)).unwrap(), items);
        let json = serde_json::to_string(&items).unwrap();
        assert_eq!(ground_truth_from_json(&json).unwrap(), items);
        let e = ground_truth_from_csv("class,x,y\nglass,1,2\nmetal,zz,3\n").unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("zz"), "{e}");
        let e = ground_truth_from_csv("a,b\n1,2\n").unwrap_err().to_string();
        assert!(e.contains("no `x` and `y`"), "{e}");
        assert!(ground_truth_from_json("[{\"x\": 1}]").unwrap_err().to_string().contains("item 0"));
    }
}
