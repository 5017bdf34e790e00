//! Camera calibrations as labs have them: `sensor_msgs/CameraInfo`, the YAML
//! that ROS `camera_calibration` writes, OpenCV FileStorage YAML
//! (`%YAML:1.0`, `!!opencv-matrix`), Kalibr camchains, and plain lists.
//!
//! A [`Calibration`] keeps what is needed for both kinds of image a ROS
//! camera driver publishes: the raw image (`image_raw`, `image`,
//! `image_color`) is described by K and D, in which the rectification R plays
//! no part; a rectified image (`image_rect*`, from `image_proc`) is described
//! by P with no distortion, and is usable here only when R is the identity
//! and P has no stereo baseline (a monocular camera).

use serde_yaml::Value;

use super::PinholeCamera;

/// A camera's calibration: K and D as a [`PinholeCamera`], plus R and P.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The camera of the raw image (K, D).
    pub camera: PinholeCamera,
    /// R, the rectification rotation, row-major (identity when not given).
    pub rectification: [f64; 9],
    /// P, the 3×4 projection of the rectified image, row-major (`None` when
    /// not given or all zero).
    pub projection: Option<[f64; 12]>,
}

/// A calibration read from a file, with what was made of it.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationFile {
    /// The calibration (its `camera` is the raw image's).
    pub calibration: Calibration,
    /// Which format the file was in.
    pub format: &'static str,
    /// Things the reader decided that a user should know (R and P, a model
    /// inferred from the coefficient count, a camera picked from several).
    pub notes: Vec<String>,
}

const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// Whether an image topic carries rectified images (image_proc's
/// `image_rect`, `image_rect_color`, `image_rect_raw`...).
pub fn is_rectified_image_topic(topic: &str) -> bool {
    let name = topic.trim_end_matches("/compressed").rsplit('/').next().unwrap_or("");
    name.starts_with("image_rect")
}

impl Calibration {
    /// The raw image's `camera` (a `sensor_msgs/CameraInfo`'s K and D, see
    /// [`PinholeCamera::from_camera_info`]) with the message's `r` and `p`
    /// (an all-zero R, as uncalibrated drivers send, is the identity; an
    /// all-zero P is none).
    pub fn with_rectification(camera: PinholeCamera, r: &[f64; 9], p: &[f64; 12]) -> Self {
        let rectification = if r.iter().all(|&v| v == 0.0) { IDENTITY } else { *r };
        let projection = (!p.iter().all(|&v| v == 0.0)).then_some(*p);
        Calibration { camera, rectification, projection }
    }

    /// Whether R is the identity (a monocular camera, or the left one of a
    /// pair rectified onto itself).
    pub fn rectification_is_identity(&self) -> bool {
        self.rectification.iter().zip(IDENTITY).all(|(a, b)| (a - b).abs() < 1e-9)
    }

    /// The camera that describes the images of `image_topic`: K and D for a
    /// raw image; P without distortion for a rectified one
    /// ([`is_rectified_image_topic`]), refused with the reason when R is not
    /// the identity, P has a stereo baseline or skew, or there is no P.
    pub fn camera_for_image_topic(&self, image_topic: &str) -> Result<PinholeCamera, String> {
        if !is_rectified_image_topic(image_topic) {
            return Ok(self.camera.clone());
        }
        let Some(p) = self.projection else {
            return Err(format!("`{image_topic}` is a rectified image, but the calibration has no projection P"));
        };
        if !self.rectification_is_identity() {
            return Err(format!(
                "`{image_topic}` is a rectified image of a stereo pair (R is not the identity): its frame is \
                 rotated by R from the camera's, which rovmap does not apply; use the raw image topic"
            ));
        }
        if p[3] != 0.0 || p[7] != 0.0 {
            return Err(format!(
                "`{image_topic}`: P has a stereo baseline (Tx = {}, Ty = {}); use the raw image topic",
                p[3], p[7]
            ));
        }
        let k = [p[0], p[1], p[2], p[4], p[5], p[6], p[8], p[9], p[10]];
        PinholeCamera::from_camera_info(self.camera.width, self.camera.height, &k, "", &[])
            .map_err(|e| format!("`{image_topic}`: P as a camera matrix: {e}"))
    }

    /// What a user should know about R and P.
    pub fn notes(&self) -> Vec<String> {
        let mut notes = Vec::new();
        if !self.rectification_is_identity() {
            notes.push(
                "R (rectification) is not the identity: one camera of a stereo pair. Raw images use K and D, \
                 where R does not apply; its rectified images are refused"
                    .into(),
            );
        }
        if let Some(p) = self.projection {
            if p[3] != 0.0 || p[7] != 0.0 {
                notes.push(format!(
                    "P has a stereo baseline (Tx = {}, Ty = {}): rectified images are refused",
                    p[3], p[7]
                ));
            } else {
                notes.push("P is used for rectified image topics (image_rect*), K and D for raw ones".into());
            }
        }
        notes
    }
}

impl CalibrationFile {
    /// Reads a calibration file: ROS `camera_calibration_parsers` YAML
    /// (`image_width`, `camera_matrix: {rows, cols, data}`,
    /// `distortion_model`, `distortion_coefficients`, `rectification_matrix`,
    /// `projection_matrix`), OpenCV FileStorage YAML (`%YAML:1.0`,
    /// `!!opencv-matrix`, keys `camera_matrix`/`cameraMatrix`/`K`,
    /// `distortion_coefficients`/`dist_coeffs`/`distCoeffs`/`D`), a Kalibr
    /// camchain (`cam0: {intrinsics, distortion_model: radtan|equidistant,
    /// distortion_coeffs, resolution}`), with matrices as `{data: [...]}`,
    /// flat or nested lists.
    ///
    /// Without a `distortion_model`, 5 coefficients are plumb_bob and 8
    /// rational_polynomial (OpenCV's `calibrateCamera`); 4 are refused as
    /// ambiguous (plumb_bob without k3, or OpenCV fisheye).
    pub fn parse(text: &str) -> Result<CalibrationFile, String> {
        let opencv = text.trim_start().starts_with("%YAML");
        // FileStorage's `%YAML:1.0` directive and its type tags are not YAML
        // serde_yaml reads; neither carries information needed here.
        let cleaned: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with('%'))
            .map(|l| l.replace("!!opencv-matrix", "").replace("!!opencv-nd-matrix", ""))
            .collect::<Vec<_>>()
            .join("\n");
        let root: Value = crate::yaml::from_str(&cleaned).map_err(|e| format!("not a camera calibration YAML: {e}"))?;
        let mut notes = Vec::new();
        let mut format = if opencv { "OpenCV FileStorage YAML" } else { "ROS camera calibration YAML" };
        let mut map = root.as_mapping().ok_or("not a camera calibration YAML: not a mapping")?;
        let cameras: Vec<&str> = map
            .keys()
            .filter_map(Value::as_str)
            .filter(|k| k.starts_with("cam") && k[3..].chars().all(|c| c.is_ascii_digit()) && k.len() > 3)
            .collect();
        if let Some(first) = cameras.iter().min() {
            format = "Kalibr camchain YAML";
            if cameras.len() > 1 {
                notes.push(format!("{} cameras in the file: `{first}` is used", cameras.len()));
            }
            map = map.get(*first).and_then(Value::as_mapping).ok_or(format!("`{first}` is not a mapping"))?;
        }
        let get = |keys: &[&'static str]| -> Option<(&'static str, &Value)> {
            keys.iter().find_map(|&k| map.get(k).map(|v| (k, v)))
        };

        let (width, height) = image_size(&get)?;
        let k = match get(&["camera_matrix", "cameraMatrix", "K", "intrinsic_matrix", "intrinsics"]) {
            Some(("intrinsics", v)) => {
                let v = numbers(v).map_err(|e| format!("`intrinsics`: {e}"))?;
                match v.as_slice() {
                    [fx, fy, cx, cy] => vec![*fx, 0.0, *cx, 0.0, *fy, *cy, 0.0, 0.0, 1.0],
                    _ => return Err(format!("`intrinsics` must be [fu, fv, pu, pv], found {} numbers", v.len())),
                }
            }
            Some((key, v)) => numbers(v).map_err(|e| format!("`{key}`: {e}"))?,
            None => return Err("no camera matrix (camera_matrix, cameraMatrix or K)".into()),
        };
        let d = match get(&["distortion_coefficients", "distortion_coeffs", "dist_coeffs", "distCoeffs", "D"]) {
            Some((key, v)) => numbers(v).map_err(|e| format!("`{key}`: {e}"))?,
            None => Vec::new(),
        };
        let named_model = match get(&["distortion_model", "camera_model_distortion"]) {
            Some((key, v)) => Some(v.as_str().ok_or(format!("`{key}` must be a string"))?.to_string()),
            None => None,
        };
        if let Some(("camera_model", Value::String(m))) = get(&["camera_model"]) {
            if m != "pinhole" {
                return Err(format!("camera_model `{m}` is not supported (pinhole only)"));
            }
        }
        let model = match named_model.as_deref() {
            Some("radtan") => "plumb_bob".to_string(),
            Some(m) => m.to_string(),
            None if d.iter().all(|&c| c == 0.0) => "plumb_bob".into(),
            None => match d.len() {
                5 => "plumb_bob".into(),
                8 => "rational_polynomial".into(),
                4 => {
                    return Err("4 distortion coefficients and no distortion_model: plumb_bob without k3 \
                                (k1 k2 p1 p2) or OpenCV fisheye (k1 k2 k3 k4)? Add `distortion_model: plumb_bob` \
                                or `distortion_model: equidistant`"
                        .into())
                }
                12 | 14 => "rational_polynomial".into(), // extras must be zero: checked below
                n => return Err(format!("{n} distortion coefficients and no distortion_model")),
            },
        };
        if named_model.is_none() && !d.is_empty() {
            notes.push(format!("no distortion_model: {} coefficients read as {model}", d.len()));
        }
        let matrix = |keys: &[&'static str], len: usize| -> Result<Option<Vec<f64>>, String> {
            match get(keys) {
                Some((key, v)) => {
                    let m = numbers(v).map_err(|e| format!("`{key}`: {e}"))?;
                    if m.len() != len {
                        return Err(format!("`{key}` must have {len} numbers, found {}", m.len()));
                    }
                    Ok(Some(m))
                }
                None => Ok(None),
            }
        };
        let r = matrix(&["rectification_matrix", "R"], 9)?.map(|m| <[f64; 9]>::try_from(m).expect("9"));
        let p = matrix(&["projection_matrix", "P"], 12)?.map(|m| <[f64; 12]>::try_from(m).expect("12"));
        let camera = PinholeCamera::from_camera_info(width, height, &k, &model, &d)
            .map_err(|e| e.to_string().replacen("camera_info: ", "", 1))?;
        let calibration = Calibration::with_rectification(camera, &r.unwrap_or(IDENTITY), &p.unwrap_or([0.0; 12]));
        notes.extend(calibration.notes());
        Ok(CalibrationFile { calibration, format, notes })
    }
}

/// `(width, height)` from `image_width`/`image_height`, `width`/`height`,
/// or a two-number `image_size`/`imageSize`/`resolution`.
fn image_size<'a>(get: &impl Fn(&[&'static str]) -> Option<(&'static str, &'a Value)>) -> Result<(u32, u32), String> {
    let dimension = |key: &str, v: &Value| -> Result<u32, String> {
        v.as_u64()
            .or_else(|| v.as_f64().filter(|f| f.fract() == 0.0 && *f >= 0.0).map(|f| f as u64))
            .and_then(|n| u32::try_from(n).ok())
            .ok_or(format!("`{key}` must be a whole number of pixels"))
    };
    if let (Some((wk, w)), Some((hk, h))) = (get(&["image_width", "width"]), get(&["image_height", "height"])) {
        return Ok((dimension(wk, w)?, dimension(hk, h)?));
    }
    if let Some((key, v)) = get(&["image_size", "imageSize", "resolution"]) {
        let n = numbers(v).map_err(|e| format!("`{key}`: {e}"))?;
        if let [w, h] = n.as_slice() {
            return Ok((dimension(key, &Value::from(*w))?, dimension(key, &Value::from(*h))?));
        }
        return Err(format!("`{key}` must be [width, height]"));
    }
    Err("no image size (image_width and image_height, or image_size)".into())
}

/// The numbers of a matrix written as `{rows, cols, data: [...]}` (ROS,
/// OpenCV), a flat list, or a list of rows.
fn numbers(v: &Value) -> Result<Vec<f64>, String> {
    let number = |x: &Value| x.as_f64().ok_or_else(|| format!("`{x:?}` is not a number"));
    match v {
        Value::Mapping(m) => {
            let data = m.get("data").ok_or("a matrix needs `data`")?;
            let values = numbers(data)?;
            let dim = |key: &str| m.get(key).and_then(Value::as_u64);
            if let (Some(rows), Some(cols)) = (dim("rows"), dim("cols")) {
                if (rows * cols) as usize != values.len() {
                    return Err(format!("rows x cols = {rows} x {cols} but data has {} numbers", values.len()));
                }
            }
            Ok(values)
        }
        Value::Sequence(items) => {
            let mut out = Vec::new();
            for item in items {
                match item {
                    Value::Sequence(_) => out.extend(numbers(item)?),
                    x => out.push(number(x)?),
                }
            }
            Ok(out)
        }
        x => Err(format!("expected a matrix, found `{x:?}`")),
    }
}
