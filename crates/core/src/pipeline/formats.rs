//! Every file format a user brings or takes that is not a recording or a
//! profile: one parser and one writer each, shared by the CLI and the page.
//! Litter ground truth (JSON or CSV), check points (CSV), the page's labels
//! (JSON or CSV), the trajectory (TUM, CSV: [`super::export`]) and maps (CSV).

use serde::{Deserialize, Serialize};

use crate::evaluation::litter_map::{
    ground_truth_from_csv, ground_truth_from_json, ground_truth_to_csv, GroundTruthError,
};
use crate::evaluation::{Checkpoint, GroundTruthItem};

/// An ROV check point the user labelled: where base_link was at an instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelledCheckpoint {
    /// Its name.
    pub id: String,
    /// Header time, seconds.
    pub stamp_secs: f64,
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
}

/// The page's labels file: litter ground truth (what `rovmap process
/// --truth` reads) and ROV check points (what `rovmap pose --truth` reads
/// as CSV `stamp_secs,x,y`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Labels {
    /// Litter items.
    pub litter: Vec<GroundTruthItem>,
    /// ROV check points.
    #[serde(default)]
    pub rov_checkpoints: Vec<LabelledCheckpoint>,
}

/// A labels file that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum LabelsError {
    /// The litter part.
    #[error(transparent)]
    Litter(#[from] GroundTruthError),
    /// A check point without a finite stamp and position.
    #[error("ROV check point {0} has no finite `stamp_secs`, `x` and `y`")]
    Checkpoint(usize),
}

/// Reads a labels file: [`labels_json`]'s object, a bare list of litter
/// items, or CSV `id,class,x,y` (litter only).
pub fn parse_labels(text: &str) -> Result<Labels, LabelsError> {
    let trimmed = text.trim_start();
    if !trimmed.starts_with('{') {
        return Ok(Labels { litter: parse_ground_truth(text)?, rov_checkpoints: Vec::new() });
    }
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| GroundTruthError::Json(e.to_string()))?;
    let has_litter = ["litter", "ground_truth", "items"].iter().any(|k| value.get(k).is_some());
    let checkpoints = value.get("rov_checkpoints").and_then(serde_json::Value::as_array);
    let litter = if has_litter || checkpoints.is_none() { ground_truth_from_json(text)? } else { Vec::new() };
    let rov_checkpoints = checkpoints
        .into_iter()
        .flatten()
        .enumerate()
        .map(|(k, p)| {
            let number = |key: &str| p.get(key).and_then(serde_json::Value::as_f64).filter(|v| v.is_finite());
            let (Some(stamp_secs), Some(x), Some(y)) = (number("stamp_secs"), number("x"), number("y")) else {
                return Err(LabelsError::Checkpoint(k + 1));
            };
            let id = match p.get("id") {
                Some(serde_json::Value::String(s)) => s.clone(),
                Some(serde_json::Value::Number(n)) => n.to_string(),
                _ => format!("R{}", k + 1),
            };
            Ok(LabelledCheckpoint { id, stamp_secs, x, y })
        })
        .collect::<Result<_, _>>()?;
    Ok(Labels { litter, rov_checkpoints })
}

/// The labels as JSON (`{litter, rov_checkpoints}`), what [`parse_labels`] reads back.
pub fn labels_json(labels: &Labels) -> String {
    serde_json::to_string_pretty(labels).unwrap_or_default()
}

/// The litter labels as CSV `id,class,x,y` (check points are not in it).
pub fn labels_csv(labels: &Labels) -> String {
    ground_truth_to_csv(&labels.litter)
}

/// Litter ground truth as JSON (a list, or an object holding one) or CSV
/// (`x,y[,class,id]` with a header), told apart by the first character.
pub fn parse_ground_truth(text: &str) -> Result<Vec<GroundTruthItem>, GroundTruthError> {
    let trimmed = text.trim_start();
    if trimmed.starts_with('[') || trimmed.starts_with('{') {
        ground_truth_from_json(text)
    } else {
        ground_truth_from_csv(text)
    }
}

/// A check-point file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("line {line}: {reason}")]
pub struct CheckpointError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// Check points: CSV lines `stamp_secs,x,y[,z]` (the ROV's position at known
/// instants, e.g. touching the tank's corners). Blank lines and `#` comments
/// are skipped, and so is a first line that is a header (its first field is
/// not a number); every other line must be finite numbers.
pub fn parse_checkpoints(text: &str) -> Result<Vec<Checkpoint>, CheckpointError> {
    let records = crate::csv::records(text).map_err(|(line, reason)| CheckpointError { line, reason })?;
    let mut points = Vec::new();
    for (k, (line, fields)) in records.into_iter().enumerate() {
        if k == 0 && fields[0].parse::<f64>().is_err() {
            continue;
        }
        let numbers =
            fields.iter().map(|f| crate::csv::finite_number(f)).collect::<Option<Vec<f64>>>().ok_or_else(|| {
                CheckpointError {
                    line,
                    reason: format!("expected finite numbers `stamp_secs,x,y[,z]`, found `{}`", fields.join(",")),
                }
            })?;
        if numbers.len() < 3 {
            return Err(CheckpointError {
                line,
                reason: format!("expected `stamp_secs,x,y[,z]`, found {} fields", numbers.len()),
            });
        }
        points.push(Checkpoint { stamp_secs: numbers[0], x: numbers[1], y: numbers[2] });
    }
    Ok(points)
}

/// Check points as [`parse_checkpoints`] reads them back.
pub fn checkpoints_csv(points: &[Checkpoint]) -> String {
    let mut out = String::from("stamp_secs,x,y\n");
    for p in points {
        out.push_str(&format!("{},{},{}\n", p.stamp_secs, p.x, p.y));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_points_round_trip_and_bad_lines_are_named() {
        let points = parse_checkpoints("# corners\nstamp_secs,x,y,z\n1.5, 0.25, -1, 0\n\n2,3,4\n").unwrap();
        assert_eq!(points.len(), 2);
        assert_eq!((points[0].stamp_secs, points[0].x, points[0].y), (1.5, 0.25, -1.0));
        assert_eq!(parse_checkpoints(&checkpoints_csv(&points)).unwrap(), points);
        let e = parse_checkpoints("1,2,3\n4,x,5\n").unwrap_err();
        assert_eq!(e.line, 2);
        assert!(parse_checkpoints("1,2\n").unwrap_err().reason.contains("2 fields"));
        // Issue 19: a bad line is an error, not skipped, and `nan` is not a number.
        assert_eq!(parse_checkpoints("stamp,x,y\n1,2,3\nbad,2,3\n").unwrap_err().line, 3);
        assert_eq!(parse_checkpoints("1,2,3\n2,nan,3\n").unwrap_err().line, 2);
        assert_eq!(parse_checkpoints("1,inf,3\n").unwrap_err().line, 1);
    }

    /// Issue 19: coordinates that are not plain finite numbers are refused,
    /// and a class with a comma or quotes survives the CSV round trip.
    #[test]
    fn labels_are_parsed_strictly_and_quoted_in_csv() {
        for bad in ["null", "\"\"", "\"0.5\"", "[0.25]", "true"] {
            let text = format!(r#"{{"litter": [{{"id": "L1", "x": {bad}, "y": 1.0}}]}}"#);
            assert!(parse_labels(&text).is_err(), "x = {bad} was accepted");
        }
        let awkward = GroundTruthItem { id: "L\"7\"".into(), class: Some("plastic,9".into()), x: 0.5, y: 2.0 };
        let labels = Labels { litter: vec![awkward], rov_checkpoints: Vec::new() };
        let csv = labels_csv(&labels);
        assert!(csv.contains("\"plastic,9\""), "{csv}");
        assert_eq!(parse_labels(&csv).unwrap().litter, labels.litter);
    }

    #[test]
    fn labels_round_trip_through_json_and_csv() {
        let labels = Labels {
            litter: vec![
                GroundTruthItem { id: "L1".into(), class: Some("plastic".into()), x: 0.5, y: -1.25 },
                GroundTruthItem { id: "L2".into(), class: None, x: 1.0 / 3.0, y: 2.0 },
            ],
            rov_checkpoints: vec![LabelledCheckpoint { id: "R1".into(), stamp_secs: 12.5, x: 0.1, y: 0.2 }],
        };
        assert_eq!(parse_labels(&labels_json(&labels)).unwrap(), labels);
        let from_csv = parse_labels(&labels_csv(&labels)).unwrap();
        assert_eq!(from_csv.litter, labels.litter, "CSV keeps every digit of x and y");
        assert!(from_csv.rov_checkpoints.is_empty());
        let only_rov = parse_labels(r#"{"rov_checkpoints": [{"stamp_secs": 1, "x": 2, "y": 3}]}"#).unwrap();
        assert_eq!((only_rov.litter.len(), only_rov.rov_checkpoints[0].id.as_str()), (0, "R1"));
        let bad = parse_labels(r#"{"litter": [], "rov_checkpoints": [{"stamp_secs": 1, "x": 2}]}"#).unwrap_err();
        assert_eq!(bad.to_string(), "ROV check point 1 has no finite `stamp_secs`, `x` and `y`");
    }

    #[test]
    fn ground_truth_is_told_apart_by_its_first_character() {
        let json = parse_ground_truth(r#" [{"id": "a", "x": 1, "y": 2}]"#).unwrap();
        let csv = parse_ground_truth("id,x,y\na,1,2\n").unwrap();
        assert_eq!(json, csv);
    }
}
