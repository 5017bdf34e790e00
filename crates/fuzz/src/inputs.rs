//! The fuzz targets besides recordings: the profile, robot_localization
//! YAML, camera calibration, ground truth and check-point parsers, ONNX
//! loading, and the pipeline's stages (segmentation, projection, tracking,
//! mapping) driven by numbers read from the input bytes.
//!
//! Each [`Kind`] has its own seeds ([`seeds_of`]) and corpus; text targets
//! are mutated as bytes and as text (see [`crate::mutate::mutate_text`]).

use nalgebra::{Isometry3, Matrix6, Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector6};
use rovmap_core::assignment::linear_sum_assignment;
use rovmap_core::camera::{
    pixel_to_plane, plane_to_pixel, CalibrationFile, Distortion, Equidistant, FlatInterface, PinholeCamera,
    RadialTangential,
};
use rovmap_core::detect::{DetectionThresholds, Detector, DetectorOptions};
use rovmap_core::ekf::config::{EkfConfig, FilterNode};
use rovmap_core::ekf::node::EkfNode;
use rovmap_core::evaluation::litter_map::ground_truth_to_csv;
use rovmap_core::evaluation::{Checkpoint, GroundTruthItem};
use rovmap_core::mapping::{
    project_to_plane, FloorObservation, FusionParams, NearestRuleMap, RovCameraMount, TrackFusionMap, UncertainPose,
};
use rovmap_core::pipeline::formats::{
    checkpoints_csv, labels_csv, labels_json, parse_checkpoints, parse_ground_truth, parse_labels,
};
use rovmap_core::pipeline::profile::{Profile, ProfileImport};
use rovmap_core::segmentation::{ChannelOrder, HsvBounds, Segmenter, SegmenterOptions};
use rovmap_core::tracking::{iou, BoxObservation, Tracker, TrackerConfig};

use crate::target::{Observation, EKF_YAML};

/// What a fuzz input is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kind {
    /// An MCAP recording (open, read, decode, views, EKF, and the oracle).
    Recording,
    /// A profile, TOML or JSON (`Profile::from_text`).
    Profile,
    /// robot_localization's configuration, ROS 2 YAML or a roslaunch file
    /// (`EkfConfig::from_text`, the profile import).
    EkfYaml,
    /// A camera calibration file (`CalibrationFile::parse`, `PinholeCamera::from_calibration_yaml`).
    Camera,
    /// Litter ground truth or a labels file, JSON or CSV.
    Truth,
    /// Check points, CSV.
    Checkpoints,
    /// An ONNX model (`Detector::from_onnx`, then one detection if it loads).
    Onnx,
    /// Numbers for segmentation, projection, tracking and mapping.
    Pipeline,
}

impl Kind {
    /// Every kind, in the order reports list them.
    pub const ALL: [Kind; 8] = [
        Kind::Recording,
        Kind::Profile,
        Kind::EkfYaml,
        Kind::Camera,
        Kind::Truth,
        Kind::Checkpoints,
        Kind::Onnx,
        Kind::Pipeline,
    ];

    /// Its name (also the file extension of its reproducers, `mcap` for recordings).
    pub fn name(self) -> &'static str {
        match self {
            Kind::Recording => "mcap",
            Kind::Profile => "profile",
            Kind::EkfYaml => "ekfyaml",
            Kind::Camera => "camera",
            Kind::Truth => "truth",
            Kind::Checkpoints => "checkpoints",
            Kind::Onnx => "onnx",
            Kind::Pipeline => "pipeline",
        }
    }

    /// The kind a reproducer's extension names.
    pub fn from_extension(ext: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == ext)
    }

    /// Its share of the executions, out of the sum over [`Kind::ALL`]: recordings
    /// most (the largest surface), ONNX least (loading a model takes milliseconds).
    pub fn weight(self) -> usize {
        match self {
            Kind::Recording => 12,
            Kind::Onnx => 1,
            Kind::Pipeline => 3,
            _ => 2,
        }
    }

    /// Whether its inputs are text (mutated as text too).
    pub fn is_text(self) -> bool {
        !matches!(self, Kind::Recording | Kind::Onnx | Kind::Pipeline)
    }
}

/// A set of input kinds (the ones a run fuzzes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kinds(pub u16);

impl Kinds {
    /// Every kind.
    pub const ALL: Kinds = Kinds((1 << Kind::ALL.len()) - 1);

    /// Just `kind`.
    pub fn only(kind: Kind) -> Kinds {
        Kinds(1 << kind.index())
    }

    /// With `kind` too.
    pub fn with(self, kind: Kind) -> Kinds {
        Kinds(self.0 | 1 << kind.index())
    }

    /// Whether `kind` is in the set.
    pub fn contains(&self, kind: &Kind) -> bool {
        self.0 & (1 << kind.index()) != 0
    }

    /// Parses `mcap,profile,...` (names as [`Kind::name`] gives them).
    pub fn parse(list: &str) -> Result<Kinds, String> {
        let mut out = Kinds(0);
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            let names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
            let kind = Kind::from_extension(name)
                .ok_or_else(|| format!("unknown target `{name}` (one of {})", names.join(", ")))?;
            out = out.with(kind);
        }
        Ok(out)
    }
}

impl Kind {
    fn index(self) -> usize {
        Kind::ALL.iter().position(|k| *k == self).unwrap_or(0)
    }
}

/// Runs the target of `kind` (not [`Kind::Recording`]: see [`crate::target::observe_with`]).
pub fn observe_kind(kind: Kind, data: &[u8]) -> Observation {
    let mut seen = Observation::default();
    let text = String::from_utf8_lossy(data);
    match kind {
        Kind::Recording => return crate::target::observe(data),
        Kind::Profile => match Profile::from_text(&text) {
            Ok(profile) => {
                seen.opened = true;
                let toml = profile.to_toml();
                if let Err(e) = Profile::from_text(&toml) {
                    seen.problem(format!("round trip: {e}"));
                }
            }
            Err(e) => seen.problem(e.to_string()),
        },
        Kind::EkfYaml => {
            // An include names itself: the loader's depth limit must stop it.
            match EkfConfig::from_text(&text, "fuzz.launch", &FilterNode::default(), &mut |_| Some(text.to_string())) {
                Ok(config) => {
                    seen.opened = true;
                    seen.messages = config.sensors.len() as u64;
                    let mut node = EkfNode::new(config);
                    drop(node.finish());
                }
                Err(e) => seen.problem(e.to_string()),
            }
            if let Err(e) = Profile::default().with_import(ProfileImport::RobotLocalization, &text) {
                seen.problem(format!("import: {e}"));
            }
        }
        Kind::Camera => {
            match CalibrationFile::parse(&text) {
                Ok(file) => {
                    seen.opened = true;
                    seen.messages = file.notes.len() as u64;
                    let camera = &file.calibration.camera;
                    let centre = Point2::new(camera.cx, camera.cy);
                    if let Some(ray) = camera.unproject(centre) {
                        let _ = camera.project(Point3::from(ray.into_inner() * 2.0));
                    }
                    let _ = camera.scaled_to(camera.width / 2 + 1, camera.height / 2 + 1);
                }
                Err(e) => seen.problem(e),
            }
            if let Err(e) = PinholeCamera::from_calibration_yaml(&text) {
                seen.problem(format!("pinhole: {e}"));
            }
            for import in [ProfileImport::OverheadCamera, ProfileImport::RovCamera] {
                if let Err(e) = Profile::default().with_import(import, &text) {
                    seen.problem(format!("import: {e}"));
                }
            }
        }
        Kind::Truth => {
            match parse_ground_truth(&text) {
                Ok(items) => {
                    seen.opened = true;
                    seen.messages = items.len() as u64;
                    let again = parse_ground_truth(&ground_truth_to_csv(&items));
                    if again.as_ref().map(Vec::len).ok() != Some(items.len()) {
                        seen.problem("ground truth CSV round trip changes the item count");
                    }
                }
                Err(e) => seen.problem(e.to_string()),
            }
            match parse_labels(&text) {
                Ok(labels) => {
                    let _ = parse_labels(&labels_json(&labels));
                    let _ = parse_labels(&labels_csv(&labels));
                }
                Err(e) => seen.problem(format!("labels: {e}")),
            }
        }
        Kind::Checkpoints => match parse_checkpoints(&text) {
            Ok(points) => {
                seen.opened = true;
                seen.messages = points.len() as u64;
                if parse_checkpoints(&checkpoints_csv(&points)).map(|p| p.len()).ok() != Some(points.len()) {
                    seen.problem("check-point CSV round trip changes the point count");
                }
            }
            Err(e) => seen.problem(e.to_string()),
        },
        Kind::Onnx => match Detector::from_onnx(data, DetectorOptions::default()) {
            Ok(detector) => {
                seen.opened = true;
                let (w, h) = detector.input_size();
                // One detection on a small frame when the model is small enough to run quickly.
                if (w as u64) * (h as u64) <= 1024 * 1024 {
                    let frame: Vec<u8> = (0..16 * 12 * 3).map(|i| (i * 7 % 256) as u8).collect();
                    match detector.detect(&frame, 16, 12, &DetectionThresholds::default()) {
                        Ok(found) => seen.messages = found.len() as u64,
                        Err(e) => seen.problem(format!("detect: {e}")),
                    }
                }
            }
            Err(e) => seen.problem(e.to_string()),
        },
        Kind::Pipeline => pipeline(data, &mut seen),
    }
    seen
}

/// Numbers read from bytes: a tag byte, then a small value in a few scales,
/// a special value, or raw f64 bits. Past the end, zeros.
pub struct Numbers<'a> {
    data: &'a [u8],
    at: usize,
}

const SCALES: [f64; 8] = [1.0 / 64.0, 1.0 / 8.0, 1.0, 8.0, 64.0, 1e-3, 1e3, 1e6];

impl<'a> Numbers<'a> {
    /// Numbers from `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Numbers { data, at: 0 }
    }

    /// The next byte (0 past the end).
    pub fn byte(&mut self) -> u8 {
        let b = self.data.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }

    /// Whether the next byte is even: a coin the input tosses.
    pub fn even(&mut self) -> bool {
        self.byte().is_multiple_of(2)
    }

    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.byte(), self.byte()])
    }

    /// The next number.
    pub fn f64(&mut self) -> f64 {
        match self.byte() {
            250 => f64::NAN,
            251 => f64::INFINITY,
            252 => f64::NEG_INFINITY,
            253 => 1e300,
            254 => -0.0,
            255 => f64::from_bits(u64::from_le_bytes(std::array::from_fn(|_| self.byte()))),
            tag => self.u16() as i16 as f64 * SCALES[tag as usize % 8],
        }
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.at)
    }
}

/// Writes [`Numbers`] input (for seeds).
#[derive(Default)]
pub struct Program(pub Vec<u8>);

impl Program {
    /// A byte.
    pub fn byte(&mut self, b: u8) -> &mut Self {
        self.0.push(b);
        self
    }

    /// A number (exactly, in the smallest scale that holds it, else raw bits).
    pub fn num(&mut self, v: f64) -> &mut Self {
        for (tag, scale) in SCALES.iter().enumerate() {
            let q = v / scale;
            if q.fract() == 0.0 && q.abs() <= i16::MAX as f64 && (q * scale - v).abs() == 0.0 {
                self.0.push(tag as u8);
                self.0.extend_from_slice(&(q as i16).to_le_bytes());
                return self;
            }
        }
        self.0.push(255);
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
        self
    }
}

fn camera(n: &mut Numbers) -> PinholeCamera {
    let width = 1 + n.u16() as u32 % 4096;
    let height = 1 + n.u16() as u32 % 4096;
    let (fx, fy, cx, cy) = (n.f64(), n.f64(), n.f64(), n.f64());
    let distortion = if n.even() {
        Distortion::RadialTangential(RadialTangential {
            k1: n.f64(),
            k2: n.f64(),
            p1: n.f64(),
            p2: n.f64(),
            k3: n.f64(),
            ..RadialTangential::default()
        })
    } else {
        Distortion::Equidistant(Equidistant { k1: n.f64(), k2: n.f64(), k3: n.f64(), k4: n.f64() })
    };
    PinholeCamera { width, height, fx, fy, cx, cy, distortion }
}

fn pose(n: &mut Numbers) -> Isometry3<f64> {
    let t = Translation3::new(n.f64(), n.f64(), n.f64());
    Isometry3::from_parts(t, UnitQuaternion::from_euler_angles(n.f64(), n.f64(), n.f64()))
}

/// The pipeline stages on numbers from `data`.
fn pipeline(data: &[u8], seen: &mut Observation) {
    let mut n = Numbers::new(data);
    // Segmentation: a small frame, its bounds and opening.
    let (w, h) = (1 + n.byte() as u32 % 48, 1 + n.byte() as u32 % 48);
    let options = SegmenterOptions { opening_radius_px: n.byte() as u32 % 6 };
    let bounds = HsvBounds { h: [n.byte(), n.byte()], s: [n.byte(), n.byte()], v: [n.byte(), n.byte()] };
    let order = if n.even() { ChannelOrder::Rgb } else { ChannelOrder::Bgr };
    let short = n.byte() as usize % 8;
    let len = (w * h * 3) as usize - if short == 1 { 1 } else { 0 };
    let frame: Vec<u8> = (0..len).map(|i| if n.remaining() > 0 { n.byte() } else { (i * 37 % 251) as u8 }).collect();
    let mut segmenter = Segmenter::new(bounds, options);
    match segmenter.segment(&frame, w, h, order) {
        Ok(found) => {
            seen.opened = true;
            seen.messages = found.region_count as u64;
            let mask = segmenter.mask().to_vec();
            let _ = segmenter.mask_overlay_rgba([255, 0, 0, 128]);
            let _ = segmenter.labelled_mask().len();
            if let Err(e) = segmenter.segment_mask(&mask, w, h) {
                seen.problem(format!("segment_mask: {e}"));
            }
        }
        Err(e) => seen.problem(e.to_string()),
    }

    // Projection: a camera, a pose, pixels to the floor and back.
    let cam = camera(&mut n);
    let world_from_camera = pose(&mut n);
    let pixel = Point2::new(n.f64(), n.f64());
    let plane_z = n.f64();
    let interface = FlatInterface { surface_z: n.f64(), refractive_index: n.f64() };
    let with_interface = (n.even()).then_some(&interface);
    let _ = (cam.is_valid(), cam.contains_pixel(pixel), cam.normalized_from_pixel(pixel));
    let normalized = cam.normalized_from_pixel(pixel);
    let _ = (cam.distort(normalized), cam.undistort(normalized));
    let _ = cam.undistort_points_opencv(pixel, n.byte() as usize % 24);
    if let Some(ray) = cam.unproject(pixel) {
        let _ = cam.project(Point3::from(ray.into_inner()));
    }
    match pixel_to_plane(&cam, &world_from_camera, pixel, plane_z, with_interface) {
        Some(hit) => {
            seen.views |= 1;
            let _ = plane_to_pixel(&cam, &world_from_camera, hit, with_interface);
        }
        None => seen.problem("pixel misses the plane"),
    }
    let mean = Vector6::from_fn(|_, _| n.f64());
    let diag = Vector6::from_fn(|_, _| n.f64());
    let mut covariance = Matrix6::from_diagonal(&diag);
    covariance[(0, 1)] = n.f64();
    covariance[(1, 0)] = covariance[(0, 1)];
    let uncertain = UncertainPose { mean, covariance };
    let _ = (uncertain.horizontal_std_m(), uncertain.yaw_std_rad());
    let mount = RovCameraMount::lab().base_from_optical(n.f64());
    if project_to_plane(&cam, &mount, &uncertain, pixel, n.f64(), plane_z).is_some() {
        seen.views |= 2;
    }

    // Tracking: a few frames of boxes, with camera-motion compensation, and the assignment solver.
    let config = TrackerConfig {
        iou_threshold: n.f64(),
        min_hits: n.byte() as u32 % 5,
        max_age: n.byte() as u32 % 8,
        class_aware: n.even(),
    };
    let mut tracker = Tracker::new(config);
    let frames = 1 + n.byte() as usize % 12;
    for _ in 0..frames {
        let count = n.byte() as usize % 6;
        let observations: Vec<BoxObservation> = (0..count)
            .map(|_| {
                let (x, y) = (n.f64(), n.f64());
                let bbox = [x, y, x + n.f64(), y + n.f64()];
                BoxObservation { bbox, score: n.f64() as f32, class_id: n.byte() as usize % 3 }
            })
            .collect();
        if let [a, b, ..] = observations.as_slice() {
            let _ = iou(&a.bbox, &b.bbox);
        }
        let updates = tracker.update(&observations);
        seen.messages += updates.len() as u64;
        if n.byte().is_multiple_of(4) {
            let shift = [n.f64(), n.f64()];
            tracker.compensate(|_, _| Some(shift));
        }
    }
    let (rows, cols) = (n.byte() as usize % 6, n.byte() as usize % 6);
    let cost: Vec<f64> = (0..rows * cols).map(|_| n.f64()).collect();
    let assigned = linear_sum_assignment(&cost, rows, cols);
    if assigned.len() > rows.min(cols) {
        seen.problem("assignment has more pairs than rows or columns");
    }

    // Mapping: floor observations into both maps.
    let mut nearest = NearestRuleMap::new(n.f64());
    let mut fused = TrackFusionMap::new(FusionParams {
        min_observations: n.byte() as usize % 6,
        merge_radius_m: n.f64(),
        huber_k: n.f64(),
    });
    for _ in 0..n.byte() as usize % 24 {
        let track_id = match n.byte() % 4 {
            0 => None,
            t => Some(t as u64),
        };
        let observation = FloorObservation {
            stamp_secs: n.f64(),
            track_id,
            class_id: n.byte() as usize % 4,
            score: n.f64() as f32,
            xy: [n.f64(), n.f64()],
            covariance: [n.f64(), n.f64(), n.f64(), n.f64()],
        };
        let _ = nearest.add(&observation);
        fused.add(observation);
    }
    seen.messages += nearest.objects().len() as u64 + fused.objects().len() as u64;
    let _ = fused.observation_count();
    let _ = Vector2::new(0.0, 0.0);
}

/// A pipeline seed: a frame with a yellow square, the lab-like camera looking
/// down from 2 m, a few boxes moving right, and observations around two points.
fn pipeline_seed(variant: u8) -> Vec<u8> {
    let mut p = Program::default();
    p.byte(15)
        .byte(11)
        .byte(variant % 3)
        .byte(20)
        .byte(50)
        .byte(98)
        .byte(255)
        .byte(115)
        .byte(255)
        .byte(variant)
        .byte(0);
    for y in 0..12u32 {
        for x in 0..16u32 {
            let inside = (4..10).contains(&x) && (3..8).contains(&y);
            let rgb = if inside { [230, 200, 20] } else { [20 + x as u8, 60, 90 + y as u8] };
            p.0.extend_from_slice(&rgb);
        }
    }
    // Camera: 640x480 (u16 % 4096 + 1), fx fy cx cy, distortion choice and coefficients.
    p.0.extend_from_slice(&639u16.to_le_bytes());
    p.0.extend_from_slice(&479u16.to_le_bytes());
    p.num(500.0).num(500.0).num(320.0).num(240.0).byte(variant % 2);
    for k in [0.05, -0.01, 0.001, 0.0, 0.0] {
        p.num(k);
    }
    // Pose: 2 m up, looking down (roll pi).
    p.num(1.0).num(-0.5).num(2.0).num(std::f64::consts::PI).num(0.0).num(0.25);
    p.num(300.0).num(200.0).num(0.0).num(1.5).num(1.333).byte(variant % 2);
    p.byte(10);
    for v in [1.0, 2.0, -1.0, 0.0, 0.0, 0.5] {
        p.num(v);
    }
    for v in [0.01, 0.01, 0.001, 0.0001, 0.0001, 0.01] {
        p.num(v);
    }
    p.num(0.0).num(30.0).num(1.0);
    // Tracker: IoU 0.3, min hits 3, max age 5, class-aware; 6 frames of 2 boxes.
    p.num(0.3).byte(3).byte(5).byte(variant % 2).byte(6);
    for f in 0..6 {
        p.byte(2);
        for b in 0..2 {
            p.num(10.0 + 5.0 * f as f64 + 100.0 * b as f64).num(20.0).num(30.0).num(40.0).num(0.9).byte(b);
        }
        p.byte(if f == 3 { 0 } else { 1 }).num(1.0).num(-1.0);
    }
    p.byte(3).byte(4);
    for k in 0..12 {
        p.num((k * 7 % 5) as f64);
    }
    // Maps: radius 0.3, min 2 observations, merge 0.25, Huber 2; 12 observations.
    p.num(0.3).byte(2).num(0.25).num(2.0).byte(12);
    for k in 0..12u8 {
        let near = if k.is_multiple_of(2) { [1.0, 2.0] } else { [-3.0, 0.5] };
        p.byte(1 + k % 3).num(k as f64 * 0.5).byte(k % 2).num(0.8);
        p.num(near[0] + 0.01 * k as f64).num(near[1]).num(0.01).num(0.0).num(0.0).num(0.01);
    }
    p.0
}

/// The seeds of `kind` (not [`Kind::Recording`]: see [`crate::seeds::seeds`]).
pub fn seeds_of(kind: Kind) -> Vec<Vec<u8>> {
    let text = |items: &[&str]| items.iter().map(|s| s.as_bytes().to_vec()).collect::<Vec<_>>();
    match kind {
        Kind::Recording => crate::seeds::seeds().into_iter().map(|s| s.data).collect(),
        Kind::Profile => {
            let mut out = vec![Profile::default().to_toml().into_bytes()];
            out.extend(text(&[
                "[topics]\nimu = \"/imu/data\"\ndepth = \"/depth\"\n\n[depth]\nwater_density_kg_m3 = 997.0\ngravity_m_s2 = 9.81\n",
                "[segmentation]\nhue = [20, 50]\nsaturation = [98, 255]\nvalue = [115, 255]\nopening_radius_px = 1\nmin_area_px = 20\n\n[detection]\nconfidence = 0.25\niou = 0.45\n",
                r#"{"topics": {"imu": "/imu/data"}, "depth": {"std_m": 0.05}, "detection": {"confidence": 0.5}}"#,
            ]));
            out
        }
        Kind::EkfYaml => text(&[
            EKF_YAML,
            include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot_localization/husky_bag1_ekf.yaml")),
            include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot_localization/husky_bag1_ukf.yaml")),
            include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/robot_localization/husky_bag1_ekf.test")),
            "<launch>\n  <arg name=\"ns\" default=\"rov\"/>\n  <include file=\"$(find pkg)/x.launch\"><arg name=\"a\" value=\"1\"/></include>\n  <group ns=\"$(arg ns)\" if=\"true\">\n    <node pkg=\"robot_localization\" type=\"ukf_localization_node\" name=\"ukf\">\n      <rosparam subst_value=\"true\">{imu0: imu, frequency: 20, imu0_config: [false, false, false, true, true, true, false, false, false, false, false, false, false, false, false]}</rosparam>\n      <remap from=\"imu\" to=\"/imu/data\"/>\n    </node>\n  </group>\n  <node pkg=\"tf2_ros\" type=\"static_transform_publisher\" name=\"t\" args=\"0 0 1 0 0 0 1 base_link imu\"/>\n</launch>\n",
        ]),
        Kind::Camera => text(&[
            "image_width: 640\nimage_height: 480\ncamera_name: rov\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.05, -0.01, 0.001, 0.0, 0.0]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [500, 0, 320, 0, 0, 500, 240, 0, 0, 0, 1, 0]\n",
            "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 900., 0., 640., 0., 900., 360., 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.2, 0.05, 0., 0., 0. ]\n",
            "cam0:\n  camera_model: pinhole\n  intrinsics: [461.6, 460.3, 366.2, 249.0]\n  distortion_model: equidistant\n  distortion_coeffs: [-0.01, 0.02, -0.01, 0.002]\n  resolution: [752, 480]\n",
            "image_width: 320\nimage_height: 240\nK: [250, 0, 160, 0, 250, 120, 0, 0, 1]\nD: [0.1, -0.05, 0, 0, 0.01, 0, 0, 0]\n",
        ]),
        Kind::Truth => {
            let items = vec![
                GroundTruthItem { id: "L1".into(), class: Some("plastic".into()), x: 0.5, y: -1.25 },
                GroundTruthItem { id: "L2".into(), class: None, x: 1.0 / 3.0, y: 2.0 },
            ];
            let mut out = vec![ground_truth_to_csv(&items).into_bytes()];
            out.extend(text(&[
                r#"[{"id": "a", "class": "can", "x": 1, "y": 2}, {"id": 7, "x": -0.5, "y": 3.25}]"#,
                r#"{"litter": [{"id": "L1", "class": "plastic", "x": 0.5, "y": -1.25}], "rov_checkpoints": [{"id": "R1", "stamp_secs": 12.5, "x": 0.1, "y": 0.2}]}"#,
                "x,y,class,id\n1.5,2.5,bottle,b1\n-0.25,0,,b2\n",
            ]));
            out
        }
        Kind::Checkpoints => {
            let points = vec![
                Checkpoint { stamp_secs: 1.5, x: 0.25, y: -1.0 },
                Checkpoint { stamp_secs: 20.0, x: 3.0, y: 4.0 },
            ];
            let mut out = vec![checkpoints_csv(&points).into_bytes()];
            out.extend(text(&["# corners\nstamp_secs,x,y,z\n1.5, 0.25, -1, 0\n\n2,3,4\n"]));
            out
        }
        Kind::Onnx => {
            macro_rules! model {
                ($name:literal) => {
                    include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/detector/test_models/", $name))
                        .to_vec()
                };
            }
            vec![
                model!("v8.onnx"),
                model!("v5.onnx"),
                model!("e2e.onnx"),
                model!("nhwc.onnx"),
                model!("dynamic.onnx"),
                model!("v8_fp16.onnx"),
                model!("classifier.onnx"),
                // The load-time rewrites and decoders: integer products as
                // float, a fully dynamic export, the YOLOX and raw YOLOv5 grids.
                model!("v8_int8_dynamic.onnx"),
                model!("dynamic_batch.onnx"),
                model!("yolox.onnx"),
                model!("yolov5_raw.onnx"),
            ]
        }
        Kind::Pipeline => (0..4).map(pipeline_seed).collect(),
    }
}
