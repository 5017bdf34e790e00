//! Every file format a user brings or takes that is not a recording or a
//! profile: one parser and one writer each, shared by the CLI and the page.
//! Litter ground truth (JSON or CSV), check points (CSV), the page's labels
//! (JSON or CSV), the trajectory (TUM, CSV: [`super::export`]) and maps (CSV).

use serde::{Deserialize, Serialize};

use crate::evaluation::litter_map::{
    ground_truth_from_csv, ground_truth_from_json, ground_truth_to_csv, GroundTruthError,
};
use crate::evaluation::{Checkpoint, GroundTruthItem};

/// The labels file's schema and version (`schemas/labels.v1.schema.json`).
pub const LABELS_SCHEMA: &str = "rovmap.labels/1";
/// The map file's schema and version (`schemas/map.v1.schema.json`).
pub const MAP_SCHEMA: &str = "rovmap.map/1";
/// The report's schema and version (`schemas/report.v1.schema.json`).
pub const REPORT_SCHEMA: &str = "rovmap.report/1";

/// Units of a labels or map file, stated in it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Units {
    /// Positions.
    pub position: String,
    /// Covariances (maps).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<String>,
    /// Stamps (labels' check points).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<String>,
}

/// A map as a file: `{schema, frame_id, units, items}`; `rovmap eval` and
/// [`parse_ground_truth`] read its `items` back.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapFile<'a> {
    /// [`MAP_SCHEMA`].
    pub schema: &'static str,
    /// The world frame the positions are in.
    pub frame_id: &'a str,
    /// Metres and square metres.
    pub units: Units,
    /// The objects.
    pub items: &'a [crate::evaluation::MappedItem],
}

/// A map as JSON ([`MapFile`]).
pub fn map_json(items: &[crate::evaluation::MappedItem], frame_id: &str) -> String {
    let file = MapFile {
        schema: MAP_SCHEMA,
        frame_id,
        units: Units { position: "m".into(), covariance: Some("m^2".into()), time: None },
        items,
    };
    serde_json::to_string_pretty(&file).unwrap_or_default()
}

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
/// as CSV `stamp_secs,x,y`). Written with [`LABELS_SCHEMA`] and its units.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Labels {
    /// The world frame the positions are in (the profile's `frames.world`
    /// when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_id: Option<String>,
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
        return Ok(Labels { frame_id: None, litter: parse_ground_truth(text)?, rov_checkpoints: Vec::new() });
    }
    let value: serde_json::Value =
        serde_json::from_str(text).map_err(|e| GroundTruthError::Json(format!("it is not valid JSON ({e})")))?;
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
    let frame_id = value.get("frame_id").and_then(serde_json::Value::as_str).map(str::to_string);
    Ok(Labels { frame_id, litter, rov_checkpoints })
}

/// The labels as JSON (`{schema, frame_id, units, litter, rov_checkpoints}`),
/// what [`parse_labels`] reads back.
pub fn labels_json(labels: &Labels) -> String {
    #[derive(Serialize)]
    struct File<'a> {
        schema: &'static str,
        units: Units,
        #[serde(flatten)]
        labels: &'a Labels,
    }
    let units = Units { position: "m".into(), covariance: None, time: Some("s".into()) };
    serde_json::to_string_pretty(&File { schema: LABELS_SCHEMA, units, labels }).unwrap_or_default()
}

/// A `#` line stating a CSV file's schema, frame and units (CSV readers
/// skip it: rovmap's, pandas' `comment="#"`, numpy's).
fn csv_preamble(schema: &str, frame_id: Option<&str>) -> String {
    let frame = frame_id.map_or("the profile's frames.world".to_string(), |f| format!("`{f}`"));
    format!("# {schema}: positions in the world frame {frame} (REP 103: x east, y north), metres\n")
}

/// The litter labels as CSV `id,class,x_m,y_m` under a [`LABELS_SCHEMA`]
/// line (check points are not in it).
pub fn labels_csv(labels: &Labels) -> String {
    csv_preamble(LABELS_SCHEMA, labels.frame_id.as_deref()) + &ground_truth_to_csv(&labels.litter)
}

/// A map as CSV `id,class,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2,observations`
/// under a [`MAP_SCHEMA`] line; `rovmap eval` and the page read it back.
pub fn map_csv(items: &[crate::evaluation::MappedItem], frame_id: &str) -> String {
    use std::fmt::Write as _;
    let mut out = csv_preamble(MAP_SCHEMA, Some(frame_id));
    out.push_str("id,class,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2,observations\n");
    for m in items {
        let [xx, xy, _, yy] = m.covariance_m2.unwrap_or([f64::NAN; 4]);
        let observations = m.observations.map_or(String::new(), |n| n.to_string());
        let class = crate::csv::field(m.class.as_deref().unwrap_or(""));
        let _ = writeln!(out, "{},{class},{},{},{xx},{xy},{yy},{observations}", m.id, m.x, m.y);
    }
    out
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
        let labels = Labels { frame_id: None, litter: vec![awkward], rov_checkpoints: Vec::new() };
        let csv = labels_csv(&labels);
        assert!(csv.contains("\"plastic,9\""), "{csv}");
        assert_eq!(parse_labels(&csv).unwrap().litter, labels.litter);
    }

    #[test]
    fn labels_round_trip_through_json_and_csv() {
        let labels = Labels {
            frame_id: Some("pool".into()),
            litter: vec![
                GroundTruthItem { id: "L1".into(), class: Some("plastic".into()), x: 0.5, y: -1.25 },
                GroundTruthItem { id: "L2".into(), class: None, x: 1.0 / 3.0, y: 2.0 },
            ],
            rov_checkpoints: vec![LabelledCheckpoint { id: "R1".into(), stamp_secs: 12.5, x: 0.1, y: 0.2 }],
        };
        let json = labels_json(&labels);
        assert!(json.contains(r#""schema": "rovmap.labels/1""#) && json.contains(r#""position": "m""#), "{json}");
        assert_eq!(parse_labels(&json).unwrap(), labels);
        let csv = labels_csv(&labels);
        assert!(
            csv.starts_with("# rovmap.labels/1: positions in the world frame `pool`")
                && csv.contains("\nid,class,x_m,y_m\n"),
            "{csv}"
        );
        let from_csv = parse_labels(&labels_csv(&labels)).unwrap();
        assert_eq!(from_csv.litter, labels.litter, "CSV keeps every digit of x and y");
        assert!(from_csv.rov_checkpoints.is_empty());
        let only_rov = parse_labels(r#"{"rov_checkpoints": [{"stamp_secs": 1, "x": 2, "y": 3}]}"#).unwrap();
        assert_eq!((only_rov.litter.len(), only_rov.rov_checkpoints[0].id.as_str()), (0, "R1"));
        let bad = parse_labels(r#"{"litter": [], "rov_checkpoints": [{"stamp_secs": 1, "x": 2}]}"#).unwrap_err();
        assert_eq!(bad.to_string(), "ROV check point 1 has no finite `stamp_secs`, `x` and `y`");
    }

    #[test]
    fn maps_state_schema_frame_units_and_covariance_and_read_back_as_items() {
        use crate::evaluation::MappedItem;
        let items = [MappedItem {
            id: 3,
            class: Some("glass".into()),
            x: 0.25,
            y: -1.5,
            covariance_m2: Some([4e-4, 1e-5, 1e-5, 9e-4]),
            observations: Some(12),
        }];
        let csv = map_csv(&items, "map");
        let mut lines = csv.lines();
        assert!(lines.next().unwrap().starts_with("# rovmap.map/1: positions in the world frame `map`"));
        assert_eq!(lines.next(), Some("id,class,x_m,y_m,cov_xx_m2,cov_xy_m2,cov_yy_m2,observations"));
        assert_eq!(lines.next(), Some("3,glass,0.25,-1.5,0.0004,0.00001,0.0009,12"));
        let json: serde_json::Value = serde_json::from_str(&map_json(&items, "map")).unwrap();
        assert_eq!((json["schema"].as_str(), json["frame_id"].as_str()), (Some(MAP_SCHEMA), Some("map")));
        assert_eq!(json["items"][0]["covariance_m2"][3], 9e-4);
        // Both read back as ground truth (what `rovmap eval` does with a map).
        for text in [csv, map_json(&items, "map")] {
            let back = parse_ground_truth(&text).unwrap();
            assert_eq!((back[0].x, back[0].y, back[0].id.as_str()), (0.25, -1.5, "3"));
        }
    }

    #[test]
    fn ground_truth_is_told_apart_by_its_first_character() {
        let json = parse_ground_truth(r#" [{"id": "a", "x": 1, "y": 2}]"#).unwrap();
        let csv = parse_ground_truth("id,x,y\na,1,2\n").unwrap();
        assert_eq!(json, csv);
    }
}
