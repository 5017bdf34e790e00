//! Every file format a user brings or takes that is not a recording or a
//! profile: one parser and one writer each, shared by the CLI and the page.
//! Litter ground truth (JSON or CSV), check points (CSV), the trajectory
//! (TUM, CSV: [`super::export`]) and maps (CSV).

use crate::evaluation::litter_map::{ground_truth_from_csv, ground_truth_from_json, GroundTruthError};
use crate::evaluation::{Checkpoint, GroundTruthItem};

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
/// instants, e.g. touching the tank's corners). Blank lines, `#` comments and
/// a header line (first field not a number) are skipped.
pub fn parse_checkpoints(text: &str) -> Result<Vec<Checkpoint>, CheckpointError> {
    let mut points = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if line.trim().is_empty() || line.starts_with('#') || fields[0].parse::<f64>().is_err() {
            continue;
        }
        let numbers: Vec<f64> = fields
            .iter()
            .map(|f| f.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| CheckpointError { line: i + 1, reason: "expected numbers `stamp_secs,x,y[,z]`".into() })?;
        if numbers.len() < 3 {
            return Err(CheckpointError {
                line: i + 1,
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
    }

    #[test]
    fn ground_truth_is_told_apart_by_its_first_character() {
        let json = parse_ground_truth(r#" [{"id": "a", "x": 1, "y": 2}]"#).unwrap();
        let csv = parse_ground_truth("id,x,y\na,1,2\n").unwrap();
        assert_eq!(json, csv);
    }
}
