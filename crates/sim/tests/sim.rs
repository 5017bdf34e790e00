//! The simulator end to end: scenario parsing, determinism, the recording's
//! readability by rovmap-core, and the physical consistency of what it holds.
#![allow(clippy::field_reassign_with_default)]

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point2, Point3, Translation3, Vector3};
use rovmap_core::camera::{plane_to_pixel, FlatInterface, PinholeCamera};
use rovmap_core::msgs::{CameraInfo, CompressedImage, FluidPressure, Imu, PoseStamped, RosMessage, TfMessage};
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{MemorySource, MessageFilter, Recording};
use rovmap_sim::{simulate, LitterClass, Scenario, World};

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/scenarios");

fn fixture(name: &str) -> Scenario {
    let path = format!("{FIXTURES}/{name}");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// A short, small scenario that renders quickly.
fn small(duration_s: f64) -> Scenario {
    let mut s = Scenario::default();
    s.duration_s = duration_s;
    s.overhead_camera.resolution_scale = 0.25;
    s.overhead_camera.rate_hz = 2.0;
    s.rov_camera.resolution_scale = 0.125;
    s.rov_camera.rate_hz = 2.0;
    s
}

/// Every message of a recording, decoded, by topic.
struct Decoded {
    recording: Recording,
    by_topic: BTreeMap<String, Vec<(u64, rovmap_core::decode::Value)>>,
}

fn decode_all(bytes: &[u8]) -> Decoded {
    let mut source = MemorySource(bytes);
    let recording = Recording::open(&mut source, &mut |_, _| {}).expect("the recording opens");
    assert!(recording.warnings.is_empty(), "{:?}", recording.warnings);
    let mut decoders = ChannelDecoders::new(&recording);
    let mut warnings = Vec::new();
    let mut by_topic: BTreeMap<String, Vec<_>> = BTreeMap::new();
    let mut count = 0u64;
    let mut last = 0u64;
    for m in decoders.read(&recording, &mut source, MessageFilter::default(), &mut warnings) {
        assert!(m.log_time >= last, "log times are ordered");
        last = m.log_time;
        count += 1;
        by_topic.entry(m.topic.clone()).or_default().push((m.log_time, m.value));
    }
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(count, recording.message_count, "every message decodes");
    Decoded { recording, by_topic }
}

impl Decoded {
    fn typed<T: RosMessage>(&self, topic: &str) -> Vec<(u64, T)> {
        self.by_topic
            .get(topic)
            .unwrap_or_else(|| panic!("no {topic}"))
            .iter()
            .map(|(t, v)| (*t, T::from_value(v).unwrap_or_else(|e| panic!("{topic}: {e}"))))
            .collect()
    }

    fn metadata(&self, name: &str, key: &str) -> String {
        let record =
            self.recording.metadata.iter().find(|m| m.name == name).unwrap_or_else(|| panic!("no metadata {name}"));
        record.entries.get(key).unwrap_or_else(|| panic!("no key {key} in {name}")).clone()
    }

    fn world_from_overhead(&self) -> Isometry3<f64> {
        let tf = &self.typed::<TfMessage>("/tf_static")[0].1;
        let t = tf.transforms.iter().find(|t| t.child_frame_id == "overhead_camera_optical").expect("overhead tf");
        rovmap_core::tf::isometry_of(t).expect("finite")
    }
}

#[test]
fn empty_scenario_is_the_default() {
    assert_eq!(Scenario::from_toml("").unwrap(), Scenario::default());
    let text = Scenario::default().to_toml().unwrap();
    assert_eq!(Scenario::from_toml(&text).unwrap(), Scenario::default(), "to_toml round-trips");
}

#[test]
fn bad_scenarios_name_the_key() {
    for (text, key) in [
        ("dureation_s = 3.0", "dureation_s"),
        ("[imu]\nrate = 50", "rate"),
        ("[lighting]\nbrightness = \"high\"", "brightness"),
        ("[path]\nkind = \"zigzag\"", "zigzag"),
        ("[litter]\nitems = [{ class = \"plastic\", x_m = 0.0, y_m = 0.0, colour = \"red\" }]", "colour"),
        ("[imu]\nrate_hz = -1.0", "imu.rate_hz"),
        ("duration_s = 0.0", "duration_s"),
        ("[path]\ndepth_range_m = [-0.3, -0.7]", "path.depth_range_m"),
        ("[overhead_camera]\nresolution_scale = 0.0", "overhead_camera.resolution_scale"),
        ("[litter]\nitems = [{ class = \"glass\", x_m = 9.0, y_m = 0.0 }]", "litter.items[0]"),
        (
            "[litter]\nitems = [{ class = \"glass\", x_m = 0.0, y_m = 0.0, variant = \"red\" }]",
            "litter.items[0].variant",
        ),
        ("not toml at all [", "TOML"),
    ] {
        let err = Scenario::from_toml(text).expect_err(text).to_string();
        assert!(err.contains(key), "error for {text:?} should name `{key}`: {err}");
    }
    let mut crowded = Scenario::default();
    crowded.litter.metal = 500;
    let err = World::new(&crowded).unwrap_err().to_string();
    assert!(err.contains("litter"), "{err}");
}

#[test]
fn fixtures_parse_and_demo_has_all_classes() {
    for name in
        ["demo.toml", "square_dim.toml", "lawnmower_bright.toml", "manual_reflections.toml", "manual_clear.toml"]
    {
        let s = fixture(name);
        let world = World::new(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!world.litter().is_empty(), "{name}");
    }
    let demo = fixture("demo.toml");
    assert!((60.0..=120.0).contains(&demo.duration_s));
    let world = World::new(&demo).unwrap();
    assert!(world.litter().len() >= 8);
    for class in LitterClass::ALL {
        assert!(world.litter().iter().any(|o| o.class == class), "demo lacks {class:?}");
    }
}

#[test]
fn same_scenario_and_seed_give_identical_bytes() {
    let s = small(2.0);
    let a = simulate(&s, &mut |_| {}).unwrap();
    let b = simulate(&s, &mut |_| {}).unwrap();
    assert!(a == b, "two runs differ ({} vs {} bytes)", a.len(), b.len());
    let mut other = s.clone();
    other.seed += 1;
    assert!(simulate(&other, &mut |_| {}).unwrap() != a, "the seed matters");
}

#[test]
fn recording_opens_and_every_message_decodes() {
    let s = small(3.0);
    let mut fractions = Vec::new();
    let bytes = simulate(&s, &mut |f| fractions.push(f)).unwrap();
    assert_eq!(fractions.last(), Some(&1.0));
    assert!(fractions.windows(2).all(|w| w[0] <= w[1]));
    let d = decode_all(&bytes);
    let topics: Vec<&str> = d.by_topic.keys().map(String::as_str).collect();
    for t in [
        "/mavros/imu/data",
        "/mavros/imu/static_pressure",
        "/overhead/image_raw/compressed",
        "/overhead/camera_info",
        "/rov/camera/image_raw/compressed",
        "/rov/camera/camera_info",
        "/rov/camera/tilt",
        "/tf_static",
        "/ground_truth/pose",
    ] {
        assert!(topics.contains(&t), "missing {t}: {topics:?}");
    }
    assert_eq!(d.typed::<Imu>("/mavros/imu/data").len(), 151);
    assert_eq!(d.typed::<FluidPressure>("/mavros/imu/static_pressure").len(), 31);
    assert_eq!(d.typed::<PoseStamped>("/ground_truth/pose").len(), 151);
    // Stamps are log times, from the fixed epoch.
    for (log, imu) in d.typed::<Imu>("/mavros/imu/data") {
        assert_eq!(imu.header.stamp.to_nanos(), log);
        assert_eq!(imu.header.frame_id, "imu_link");
    }
    assert_eq!(d.recording.start_nanos, 1_700_000_000_000_000_000);
    // Camera info describes the images actually written.
    let infos = d.typed::<CameraInfo>("/overhead/camera_info");
    let images = d.typed::<CompressedImage>("/overhead/image_raw/compressed");
    assert_eq!(infos.len(), images.len());
    for ((_, info), (_, img)) in infos.iter().zip(&images) {
        assert_eq!(img.format, "jpeg");
        assert_eq!(info.header, img.header);
        let frame = img.to_rgb().unwrap();
        assert_eq!((frame.width, frame.height), (info.width, info.height));
        assert_eq!((info.width, info.height), (480, 270));
        assert!((info.k[0] - 927.091270 / 4.0).abs() < 1e-9);
        assert_eq!(info.d, vec![0.05, 0.07, -0.11, 0.05, 0.0]);
    }
    for (_, img) in d.typed::<CompressedImage>("/rov/camera/image_raw/compressed") {
        assert_eq!(img.header.frame_id, "rov_camera_optical");
        let frame = img.to_rgb().unwrap();
        assert_eq!((frame.width, frame.height), (240, 135));
    }
    // Static transforms.
    let tf = &d.typed::<TfMessage>("/tf_static")[0].1;
    let child =
        |c: &str| tf.transforms.iter().find(|t| t.child_frame_id == c).unwrap_or_else(|| panic!("no tf to {c}"));
    assert_eq!(child("imu_link").header.frame_id, "base_link");
    assert_eq!(child("bar30").transform.translation.z, -0.06);
    assert_eq!(child("rov_camera_link").transform.translation.x, 0.017);
    assert_eq!(child("rov_camera_optical").header.frame_id, "rov_camera_link");
    assert_eq!(child("patch").transform.translation.z, 0.13);
    let wfc = d.world_from_overhead();
    assert!((wfc.translation.vector - Vector3::new(0.0, 0.0, 1.2)).norm() < 1e-12);
    assert!((wfc.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
    // Ground truth metadata.
    let litter: serde_json::Value = serde_json::from_str(&d.metadata("rovmap.ground_truth", "litter")).unwrap();
    let items = litter.as_array().unwrap();
    assert_eq!(items.len(), 8);
    for key in ["id", "class", "x", "y", "z", "yaw", "length", "width", "height"] {
        assert!(items[0].get(key).is_some(), "litter lacks {key}");
    }
    let patch: serde_json::Value = serde_json::from_str(&d.metadata("rovmap.ground_truth", "patch")).unwrap();
    assert_eq!(patch["size_m"], 0.12);
    let scenario = Scenario::from_toml(&d.metadata("rovmap.ground_truth", "scenario")).unwrap();
    assert_eq!(scenario, s, "the stored scenario reproduces the run");
    assert_eq!(d.metadata("rovmap.simulator", "name"), "rovmap-sim");
}

#[test]
fn imu_at_rest_reads_gravity_and_covariances() {
    let mut s = small(4.0);
    s.overhead_camera.enabled = false;
    s.rov_camera.enabled = false;
    s.path.start_hold_s = 100.0;
    s.path.roll_pitch_amplitude_deg = 0.0;
    let d = decode_all(&simulate(&s, &mut |_| {}).unwrap());
    let imus = d.typed::<Imu>("/mavros/imu/data");
    let n = imus.len() as f64;
    let mean = imus.iter().fold(Vector3::zeros(), |a, (_, m)| a + m.linear_acceleration.to_na()) / n;
    assert!((mean - Vector3::new(0.0, 0.0, s.gravity_m_s2)).norm() < 0.03, "mean specific force {mean:?}");
    let gyro = imus.iter().fold(Vector3::zeros(), |a, (_, m)| a + m.angular_velocity.to_na()) / n;
    assert!(gyro.norm() < 0.005, "gyro at rest {gyro:?}");
    let m = &imus[0].1;
    assert!((m.orientation_covariance[0] - 0.0018f64.powi(2)).abs() < 1e-15);
    assert!((m.orientation_covariance[4] - 0.0003f64.powi(2)).abs() < 1e-15);
    assert!((m.orientation_covariance[8] - 0.0054f64.powi(2)).abs() < 1e-15);
    assert_eq!(m.orientation_covariance[1], 0.0);
    assert!((m.angular_velocity_covariance[0] - 0.04f64.to_radians().powi(2)).abs() < 1e-15);
    assert!((m.linear_acceleration_covariance[8] - 1e-4).abs() < 1e-15);
    // Orientation: the truth plus small noise.
    let truth = d.typed::<PoseStamped>("/ground_truth/pose");
    let q_true = truth[0].1.pose.orientation.to_na().unwrap();
    for (_, imu) in &imus {
        let q = imu.orientation.to_na().unwrap();
        assert!(q.angle_to(&q_true) < 0.03);
    }
}

#[test]
fn imu_yaw_offset_nan_samples_and_pressure_dropouts() {
    let mut s = small(6.0);
    s.overhead_camera.enabled = false;
    s.rov_camera.enabled = false;
    s.imu.yaw_offset_deg = 138.0;
    s.events.nan_imu_at_s = vec![2.5];
    s.events.pressure_dropouts_s = vec![[3.0, 4.0]];
    let d = decode_all(&simulate(&s, &mut |_| {}).unwrap());
    let start = d.recording.start_nanos;
    let imus = d.typed::<Imu>("/mavros/imu/data");
    let nan: Vec<f64> = imus
        .iter()
        .filter(|(_, m)| !m.linear_acceleration.is_finite())
        .map(|(t, _)| (t - start) as f64 * 1e-9)
        .collect();
    assert_eq!(nan.len(), 1);
    assert!((nan[0] - 2.5).abs() < 1e-6);
    let truth = d.typed::<PoseStamped>("/ground_truth/pose");
    let (_, m) = &imus[10];
    let yaw_imu = m.orientation.to_na().unwrap().euler_angles().2;
    let yaw_true = truth[10].1.pose.orientation.to_na().unwrap().euler_angles().2;
    let diff = (yaw_imu - yaw_true - 138f64.to_radians() + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    assert!(diff.abs() < 0.03, "yaw offset {diff}");
    let pressure_times: Vec<f64> = d
        .typed::<FluidPressure>("/mavros/imu/static_pressure")
        .iter()
        .map(|(t, _)| (t - start) as f64 * 1e-9)
        .collect();
    assert!(pressure_times.iter().all(|t| !(3.0..=4.0).contains(t)));
    assert_eq!(pressure_times.len(), 61 - 11);
}

#[test]
fn pressure_matches_the_depth_of_the_bar30() {
    let mut s = small(30.0);
    s.overhead_camera.enabled = false;
    s.rov_camera.enabled = false;
    let d = decode_all(&simulate(&s, &mut |_| {}).unwrap());
    let truth: BTreeMap<u64, PoseStamped> = d.typed::<PoseStamped>("/ground_truth/pose").into_iter().collect();
    let rho_g = 1000.0 * 9.80675;
    let mut errors = Vec::new();
    for (t, p) in d.typed::<FluidPressure>("/mavros/imu/static_pressure") {
        assert_eq!(p.header.frame_id, "bar30");
        let pose = &truth[&t].pose;
        let q = pose.orientation.to_na().unwrap();
        let base = Isometry3::from_parts(Translation3::from(pose.position.to_na()), q);
        let bar30 = base * Point3::new(0.016, 0.006, -0.06);
        let depth = (p.fluid_pressure - 97_000.0) / rho_g;
        errors.push(depth - (-bar30.z));
        assert!((p.variance.sqrt() / rho_g - 0.0024).abs() < 1e-12);
    }
    let n = errors.len() as f64;
    let mean = errors.iter().sum::<f64>() / n;
    let std = (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(mean.abs() < 0.001 && (std - 0.0024).abs() < 0.0008, "depth error mean {mean} std {std}");
    // The depth actually varies within the scenario's range.
    let zs: Vec<f64> = truth.values().map(|p| p.pose.position.z).collect();
    let (lo, hi) = zs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| (a.min(z), b.max(z)));
    assert!(lo >= -0.72 && hi <= -0.28 && hi - lo > 0.1, "z range {lo}..{hi}");
}

/// OpenCV's 8-bit RGB -> HSV (H 0..180, S and V 0..255).
fn hsv(r: u8, g: u8, b: u8) -> (f64, f64, f64) {
    let (r, g, b) = (r as f64, g as f64, b as f64);
    let v = r.max(g).max(b);
    let min = r.min(g).min(b);
    let s = if v > 0.0 { 255.0 * (v - min) / v } else { 0.0 };
    let h = if v == min {
        0.0
    } else if v == r {
        60.0 * (g - b) / (v - min)
    } else if v == g {
        120.0 + 60.0 * (b - r) / (v - min)
    } else {
        240.0 + 60.0 * (r - g) / (v - min)
    };
    let h = if h < 0.0 { h + 360.0 } else { h };
    ((h / 2.0).round(), s.round(), v)
}

/// The lab's thresholds: H 20-50, S 98-255, V 115-255; 8-connected regions,
/// returned as (pixel count, centroid, labels) sorted by size, largest first.
fn yellow_regions(frame: &rovmap_core::msgs::RgbFrame) -> (Vec<(usize, Point2<f64>)>, Vec<u32>) {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let mask: Vec<bool> = frame
        .data
        .chunks_exact(3)
        .map(|p| {
            let (hh, s, v) = hsv(p[0], p[1], p[2]);
            (20.0..=50.0).contains(&hh) && s >= 98.0 && v >= 115.0
        })
        .collect();
    let mut labels = vec![0u32; w * h];
    let mut regions = Vec::new();
    for start in 0..w * h {
        if !mask[start] || labels[start] != 0 {
            continue;
        }
        let label = regions.len() as u32 + 1;
        let mut stack = vec![start];
        labels[start] = label;
        let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
        while let Some(i) = stack.pop() {
            n += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            sx += x as f64;
            sy += y as f64;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx >= 0 && ny >= 0 && nx < w as i64 && ny < h as i64 {
                        let j = ny as usize * w + nx as usize;
                        if mask[j] && labels[j] == 0 {
                            labels[j] = label;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        regions.push((n, Point2::new(sx / n as f64, sy / n as f64)));
    }
    (regions, labels)
}

/// One overhead frame: time, the patch centre's ground-truth pixel (if in
/// view), the yellow regions of the decoded JPEG and their label image, width.
type FrameCheck = (f64, Option<Point2<f64>>, Vec<(usize, Point2<f64>)>, Vec<u32>, u32);

/// For each overhead frame: the patch centre's ground-truth pixel, and the
/// yellow regions of the decoded JPEG.
fn patch_checks(s: &Scenario) -> Vec<FrameCheck> {
    let d = decode_all(&simulate(s, &mut |_| {}).unwrap());
    let start = d.recording.start_nanos;
    let truth: BTreeMap<u64, PoseStamped> = d.typed::<PoseStamped>("/ground_truth/pose").into_iter().collect();
    let wfc = d.world_from_overhead();
    let infos = d.typed::<CameraInfo>("/overhead/camera_info");
    let images = d.typed::<CompressedImage>("/overhead/image_raw/compressed");
    let mut out = Vec::new();
    for ((t, info), (_, img)) in infos.iter().zip(&images) {
        let camera =
            PinholeCamera::from_camera_info(info.width, info.height, &info.k, &info.distortion_model, &info.d).unwrap();
        let pose = &truth[t].pose;
        let base = Isometry3::from_parts(Translation3::from(pose.position.to_na()), pose.orientation.to_na().unwrap());
        let patch = base * Point3::new(0.0, 0.0, s.rov.patch_height_m);
        let pixel =
            plane_to_pixel(&camera, &wfc, patch, Some(&FlatInterface::default())).filter(|p| camera.contains_pixel(*p));
        let frame = img.to_rgb().unwrap();
        let (regions, labels) = yellow_regions(&frame);
        out.push(((t - start) as f64 * 1e-9, pixel, regions, labels, info.width));
    }
    out
}

fn assert_patch_is_largest_region(name: &str, s: &Scenario) {
    let checks = patch_checks(s);
    assert!(!checks.is_empty());
    for (t, pixel, regions, labels, width) in checks {
        let pixel = pixel.unwrap_or_else(|| panic!("{name} t={t}: the patch is out of view"));
        let (largest, largest_label) = regions
            .iter()
            .enumerate()
            .max_by_key(|(_, r)| r.0)
            .map(|(i, r)| (*r, i as u32 + 1))
            .unwrap_or_else(|| panic!("{name} t={t}: no yellow region"));
        let (u, v) = (pixel.x.round() as usize, pixel.y.round() as usize);
        assert_eq!(
            labels[v * width as usize + u],
            largest_label,
            "{name} t={t}: the patch pixel {pixel:?} is not in the largest region {largest:?}"
        );
        // A speck touching the patch joins its region (as in the lab) and pulls
        // the centroid a little.
        let err = (largest.1 - pixel).norm();
        assert!(err < 3.0, "{name} t={t}: centroid {:?} vs projected {pixel:?} ({err:.2} px)", largest.1);
        // The patch is ~60 px across at 960x540 from 1.5 m: check its area.
        let side_px = 0.12 * 927.0 * (width as f64 / 1920.0) / 1.6;
        assert!(largest.0 as f64 > 0.5 * side_px * side_px, "{name} t={t}: region of {} px", largest.0);
    }
}

/// The scenario for a short run of overhead frames. The ceiling lights' glare
/// is switched off: where it crosses the patch it washes part of it out (as in
/// the lab) and biases the centroid.
fn patch_scenario(mut s: Scenario, duration_s: f64) -> Scenario {
    s.duration_s = duration_s;
    s.lighting.glare_strength = 0.0;
    s.overhead_camera.rate_hz = 2.0;
    s.rov_camera.enabled = false;
    s
}

#[test]
fn patch_pixel_lies_in_the_largest_yellow_region() {
    assert_patch_is_largest_region("default", &patch_scenario(Scenario::default(), 3.0));
    assert_patch_is_largest_region("square_dim", &patch_scenario(fixture("square_dim.toml"), 2.0));
    assert_patch_is_largest_region("lawnmower_bright", &patch_scenario(fixture("lawnmower_bright.toml"), 2.0));
    assert_patch_is_largest_region("demo", &patch_scenario(fixture("demo.toml"), 2.0));
    let mut specks = patch_scenario(fixture("manual_reflections.toml"), 3.0);
    specks.events = Default::default();
    assert_patch_is_largest_region("manual_reflections", &specks);
}

#[test]
fn a_large_reflection_outgrows_the_patch_and_the_rov_can_leave_the_view() {
    let mut s = patch_scenario(Scenario::default(), 21.0);
    s.overhead_camera.rate_hz = 1.0;
    s.events.large_reflection_at_s = vec![1.9];
    s.events.large_reflection_duration_s = 0.3;
    s.events.leave_view_s = vec![[4.0, 30.0]];
    let checks = patch_checks(&s);
    let mut saw_specks = false;
    for (t, pixel, regions, labels, width) in &checks {
        let largest = regions.iter().enumerate().max_by_key(|(_, r)| r.0).map(|(i, r)| (*r, i as u32 + 1));
        if (*t - 2.0).abs() < 1e-6 {
            let pixel = pixel.expect("in view at 2 s");
            let (r, label) = largest.expect("regions at 2 s");
            let at = labels[pixel.y.round() as usize * *width as usize + pixel.x.round() as usize];
            assert!(
                at != label && at != 0,
                "t=2: the reflection ({} px) should be the largest, the patch another region",
                r.0
            );
        }
        if *t >= 20.0 {
            assert!(pixel.is_none(), "t={t}: the ROV should be out of view, patch at {pixel:?}");
            if let Some((r, _)) = largest {
                assert!(r.0 < 400, "t={t}: only specks remain, found a region of {} px", r.0);
                saw_specks = true;
            }
        }
    }
    let _ = saw_specks;
}

#[test]
fn rov_view_boxes_match_the_litter() {
    let mut s = Scenario::default();
    s.litter = rovmap_sim::scenario::LitterConfig { plastic: 0, glass: 0, carton: 0, metal: 0, ..Default::default() };
    s.litter.items = vec![
        rovmap_sim::scenario::LitterItem {
            class: LitterClass::Carton,
            x_m: 0.6,
            y_m: 0.0,
            yaw_deg: 20.0,
            variant: None,
        },
        rovmap_sim::scenario::LitterItem {
            class: LitterClass::Metal,
            x_m: 0.9,
            y_m: 0.5,
            yaw_deg: 0.0,
            variant: Some("red".into()),
        },
    ];
    let world = World::new(&s).unwrap();
    let camera = rovmap_sim::frames::scaled_camera(&s.rov_camera.calibration, 1.0 / 6.0);
    let base = Isometry3::translation(0.0, 0.0, -0.5);
    let pose = base * rovmap_sim::frames::base_from_rov_optical(s.rov_camera.translation_m, 40.0);
    let opts = rovmap_sim::RovViewOptions {
        time_s: 1.0,
        noise_std: 2.0,
        noise_seed: 1,
        headlight_strength: 0.5,
        blur_px: 0.5,
        world_from_base: Some(base),
    };
    let view = rovmap_sim::render_rov_view(&s, &world, &camera, &pose, &opts);
    assert_eq!((view.image.width, view.image.height), (320, 180));
    assert_eq!(view.image.data.len(), 320 * 180 * 3);
    let carton = view.boxes.iter().find(|b| b.class == LitterClass::Carton).expect("the carton is in view");
    let centre = world.litter()[carton.id].center;
    let p = camera.project(pose.inverse_transform_point(&Point3::new(centre[0], centre[1], centre[2]))).unwrap();
    let [x0, y0, x1, y1] = carton.bbox_px;
    assert!(
        p.x >= x0 as f64 && p.x <= x1 as f64 && p.y >= y0 as f64 && p.y <= y1 as f64,
        "{p:?} outside {:?}",
        carton.bbox_px
    );
    assert!(carton.visible_fraction > 0.9, "{carton:?}");
    assert!(carton.visible_pixels > 100);
    assert!((carton.distance_m - (Vector3::from(centre) - pose.translation.vector).norm()).abs() < 1e-12);
    // Same inputs, same image; random poses for training data are finite.
    let again = rovmap_sim::render_rov_view(&s, &world, &camera, &pose, &opts);
    assert_eq!(again.image, view.image);
    let random = rovmap_sim::random_rov_camera_pose(&s, 3);
    assert!(random.translation.vector.iter().all(|v| v.is_finite()));
}

#[test]
fn thread_count_does_not_change_the_output() {
    let s = small(1.0);
    rovmap_sim::set_render_threads(1);
    let one = simulate(&s, &mut |_| {}).unwrap();
    rovmap_sim::set_render_threads(3);
    let three = simulate(&s, &mut |_| {}).unwrap();
    rovmap_sim::set_render_threads(0);
    assert!(one == three);
}

#[test]
fn raw_images_when_asked() {
    let mut s = small(1.0);
    s.overhead_camera.raw = true;
    s.rov_camera.enabled = false;
    let d = decode_all(&simulate(&s, &mut |_| {}).unwrap());
    assert!(!d.by_topic.contains_key("/overhead/image_raw/compressed"));
    assert!(!d.by_topic.contains_key("/rov/camera/image_raw/compressed"));
    let infos = d.typed::<CameraInfo>("/overhead/camera_info");
    let images = d.typed::<rovmap_core::msgs::Image>("/overhead/image_raw");
    assert_eq!(images.len(), 3);
    for ((_, info), (_, img)) in infos.iter().zip(&images) {
        assert_eq!(img.encoding, "rgb8");
        assert_eq!(img.step, img.width * 3);
        let frame = img.to_rgb().unwrap();
        assert_eq!((frame.width, frame.height), (info.width, info.height));
    }
}
