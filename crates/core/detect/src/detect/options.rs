//! A detector's loading options as a user gives them: ultralytics' `imgsz`
//! (`S` or `H,W`) and a raw YOLOv5 head's anchors (numbers in width,
//! height pairs), read the same way by the CLI's flags and the page's fields.

use super::{parse_class_names, DetectorError, DetectorOptions};

impl DetectorOptions {
    /// The options from their text forms, each optional: a class-names file
    /// ([`parse_class_names`]), an `imgsz` ([`parse_input_size`]) and
    /// anchors ([`parse_anchors`]). An error names the option that is wrong.
    pub fn from_text(
        names: Option<&str>,
        imgsz: Option<&str>,
        anchors: Option<&str>,
    ) -> Result<DetectorOptions, DetectorError> {
        let invalid = |option: &str, reason: String| DetectorError::Options(format!("{option}: {reason}"));
        Ok(DetectorOptions {
            class_names: names.map(parse_class_names).transpose()?,
            input_size: imgsz.map(parse_input_size).transpose().map_err(|e| invalid("imgsz", e))?,
            anchors: anchors.map(parse_anchors).transpose().map_err(|e| invalid("anchors", e))?,
        })
    }
}

/// ultralytics' `imgsz`: `S` (square) or `H,W` (height first, as
/// ultralytics writes it; `x` or spaces also separate), as `(width, height)`.
pub fn parse_input_size(text: &str) -> Result<(u32, u32), String> {
    let values: Vec<u32> = text
        .split(|c: char| c == ',' || c == 'x' || c.is_whitespace())
        .filter(|v| !v.is_empty())
        .map(|v| v.parse::<u32>().ok().filter(|n| *n > 0).ok_or_else(|| format!("`{v}` is not a positive size")))
        .collect::<Result<_, _>>()?;
    match values[..] {
        [s] => Ok((s, s)),
        [h, w] => Ok((w, h)),
        _ => Err(format!("`{text}`: expected S or H,W (height, width, as ultralytics' imgsz)")),
    }
}

/// Anchors: positive numbers separated by commas or spaces, taken in
/// `(width, height)` pairs (YOLOv5's model yaml lists them so).
pub fn parse_anchors(text: &str) -> Result<Vec<[f32; 2]>, String> {
    let values: Vec<f32> = text
        .split(|c: char| c == ',' || c.is_whitespace() || c == '[' || c == ']')
        .filter(|v| !v.is_empty())
        .map(|v| {
            v.parse::<f32>()
                .ok()
                .filter(|a| a.is_finite() && *a > 0.0)
                .ok_or_else(|| format!("`{v}` is not a positive number"))
        })
        .collect::<Result<_, _>>()?;
    if values.is_empty() || !values.len().is_multiple_of(2) {
        return Err(format!("{} numbers, expected (width, height) pairs", values.len()));
    }
    Ok(values.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imgsz_is_read_as_ultralytics_writes_it() {
        assert_eq!(parse_input_size("640"), Ok((640, 640)));
        assert_eq!(parse_input_size("480,640"), Ok((640, 480)));
        assert_eq!(parse_input_size(" 480 x 640 "), Ok((640, 480)));
        assert!(parse_input_size("0").unwrap_err().contains("`0` is not a positive size"));
        assert!(parse_input_size("1,2,3").unwrap_err().contains("expected S or H,W"));
        assert!(parse_input_size("").is_err());
    }

    #[test]
    fn anchors_come_in_pairs() {
        let yolov5 = "[10,13, 16,30, 33,23]";
        assert_eq!(parse_anchors(yolov5), Ok(vec![[10.0, 13.0], [16.0, 30.0], [33.0, 23.0]]));
        assert!(parse_anchors("10 13 16").unwrap_err().contains("3 numbers"));
        assert!(parse_anchors("10 -13").unwrap_err().contains("`-13`"));
        assert!(parse_anchors("").is_err());
    }

    #[test]
    fn a_wrong_option_is_named() {
        let e = DetectorOptions::from_text(None, Some("big"), None).unwrap_err().to_string();
        assert!(e.contains("imgsz") && e.contains("`big`"), "{e}");
        let e = DetectorOptions::from_text(None, None, Some("1")).unwrap_err().to_string();
        assert!(e.contains("anchors"), "{e}");
        let ok = DetectorOptions::from_text(Some("names: [a, b]"), Some("320"), None).expect("valid");
        assert_eq!(
            (ok.class_names, ok.input_size, ok.anchors),
            (Some(vec!["a".into(), "b".into()]), Some((320, 320)), None)
        );
    }
}
