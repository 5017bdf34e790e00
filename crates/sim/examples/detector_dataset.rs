//! Exports a litter-detector dataset (YOLO format) rendered by the simulator:
//!
//! ```sh
//! cargo run --release -p rovmap-sim --example detector_dataset -- OUT_DIR \
//!     [--scenes N] [--views V] [--first-seed S] [--prefix NAME] [--threads T] \
//!     [--fixtures DIR] [--min-visible F] [--min-pixels P]
//! ```
//!
//! For each of `N` scenarios (seeds `S, S+1, ...`, so litter placement and
//! noise differ) it takes one of the fixture scenarios (`fixtures/scenarios/*.toml`,
//! in turn) as the base, randomises the lighting (brightness, caustics,
//! attenuation, water colour, headlights), the camera's noise and blur and the
//! litter counts, and renders `V` ROV-camera views (640x360, the recordings'
//! `rov_camera.resolution_scale` = 1/3) at `random_rov_camera_pose`s with the
//! ROV's body (its shadow) in place. Each view is written as
//!
//! * `OUT_DIR/images/NAME.jpg`: baseline JPEG, 4:2:0, standard Huffman tables
//!   (the simulator's recording encoder), quality uniform in 40-75;
//! * `OUT_DIR/labels/NAME.txt`: YOLO lines `class cx cy w h` (normalised) of
//!   the items with `visible_fraction >= --min-visible` (0.3) and at least
//!   `--min-pixels` (100) visible pixels;
//! * `OUT_DIR/ignore/NAME.txt`: the same for the other visible items (too
//!   small or mostly hidden): neither positives nor false positives for
//!   training and evaluation.
//!
//! `OUT_DIR/manifest.jsonl` holds one JSON line per image (scenario seed, base
//! fixture, lighting, pose, JPEG quality, every box with its visibility);
//! `OUT_DIR/summary.json` the totals. Views with no item in view are kept
//! (background frames, empty label files). Output is deterministic for the
//! same arguments.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::{Isometry3, Vector3};
use rovmap_sim::frames::{base_from_rov_optical, scaled_camera};
use rovmap_sim::{random_rov_camera_pose, LitterClass, RovRenderer, RovViewOptions, Scenario, World};
use rovmap_test_support::SplitMix64 as Mix;

struct Args {
    out: PathBuf,
    scenes: u64,
    views: u64,
    first_seed: u64,
    prefix: String,
    threads: usize,
    fixtures: PathBuf,
    min_visible: f64,
    min_pixels: u64,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut a = Args {
        out: PathBuf::new(),
        scenes: 10,
        views: 20,
        first_seed: 1000,
        prefix: "sim".into(),
        threads: 2,
        fixtures: PathBuf::from("fixtures/scenarios"),
        min_visible: 0.3,
        min_pixels: 100,
    };
    let mut out = None;
    while let Some(arg) = it.next() {
        let mut val = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match arg.as_str() {
            "--scenes" => a.scenes = val("--scenes")?.parse().map_err(|e| format!("--scenes: {e}"))?,
            "--views" => a.views = val("--views")?.parse().map_err(|e| format!("--views: {e}"))?,
            "--first-seed" => a.first_seed = val("--first-seed")?.parse().map_err(|e| format!("--first-seed: {e}"))?,
            "--prefix" => a.prefix = val("--prefix")?,
            "--threads" => a.threads = val("--threads")?.parse().map_err(|e| format!("--threads: {e}"))?,
            "--fixtures" => a.fixtures = PathBuf::from(val("--fixtures")?),
            "--min-visible" => {
                a.min_visible = val("--min-visible")?.parse().map_err(|e| format!("--min-visible: {e}"))?
            }
            "--min-pixels" => a.min_pixels = val("--min-pixels")?.parse().map_err(|e| format!("--min-pixels: {e}"))?,
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => {
                if out.is_some() {
                    return Err(format!("unexpected argument {s}"));
                }
                out = Some(PathBuf::from(s));
            }
        }
    }
    a.out = out.ok_or("usage: detector_dataset OUT_DIR [--scenes N] [--views V] [--first-seed S] [--prefix NAME] [--threads T] [--fixtures DIR] [--min-visible F] [--min-pixels P]")?;
    Ok(a)
}

/// The fixture scenarios, sorted by file name: (name, TOML text).
fn load_fixtures(dir: &Path) -> Result<Vec<(String, String)>, Box<dyn std::error::Error>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("no *.toml in {}", dir.display()).into());
    }
    files
        .into_iter()
        .map(|p| {
            let name = p.file_stem().unwrap_or_default().to_string_lossy().into_owned();
            Ok((name, std::fs::read_to_string(&p)?))
        })
        .collect()
}

/// The scenario of scene `seed`: the base fixture with randomised lighting,
/// camera noise and litter.
fn make_scenario(base: &str, seed: u64) -> Result<Scenario, Box<dyn std::error::Error>> {
    let mut s = Scenario::from_toml(base)?;
    let mut r = Mix(seed ^ 0xD37E_C70D);
    s.seed = seed;
    s.duration_s = 60.0;
    let l = &mut s.lighting;
    l.brightness = (l.brightness * r.range(0.7, 1.3)).clamp(0.45, 1.7);
    l.caustics_strength = r.range(0.05, 0.7);
    l.caustics_scale_m = r.range(0.3, 0.65);
    let att = r.range(0.6, 1.6);
    for (k, a) in l.attenuation_per_m.iter_mut().enumerate() {
        *a = (*a * att * r.range(0.85, 1.15)).max(0.0);
        let _ = k;
    }
    for c in l.water_color.iter_mut() {
        *c = (*c * r.range(0.75, 1.25)).clamp(0.0, 1.0);
    }
    l.scattering_per_m = r.range(0.12, 0.45);
    l.falloff_radius_m = r.range(2.5, 5.0);
    let rc = &mut s.rov_camera;
    rc.headlight_strength = if r.unit() < 0.2 { 0.0 } else { r.range(0.1, 1.2) };
    rc.noise_std = r.range(1.5, 4.0);
    rc.blur_px = r.range(0.3, 1.1);
    rc.resolution_scale = 1.0 / 3.0;
    let lt = &mut s.litter;
    lt.plastic = (1 + r.below(4) as u64) as u32;
    lt.glass = (1 + r.below(4) as u64) as u32;
    lt.carton = (1 + r.below(4) as u64) as u32;
    lt.metal = (1 + r.below(4) as u64) as u32;
    lt.min_separation_m = r.range(0.3, 0.5);
    lt.area_m = [-1.6, 1.6, -0.9, 0.9];
    // A deeper or shallower ROV than the fixture sometimes.
    let top = r.range(-0.4, -0.25);
    let bottom = r.range(-0.75, -0.5);
    s.path.depth_range_m = [bottom, top];
    s.validate()?;
    Ok(s)
}

/// `world_from_base` of a camera pose from [`random_rov_camera_pose`]: the
/// tilt for which the body's x axis is level (its pitch is within ±1.7° of
/// that, which only moves the shadow slightly).
fn base_of_camera(world_from_camera: &Isometry3<f64>, translation_m: [f64; 3]) -> Isometry3<f64> {
    let pitch_z = |tilt: f64| {
        let b = world_from_camera * base_from_rov_optical(translation_m, tilt).inverse();
        (b.rotation * Vector3::x()).z
    };
    // z of the body's x axis grows with the tilt for a fixed camera.
    let (mut lo, mut hi) = (-80.0f64, 100.0f64);
    let (flo, fhi) = (pitch_z(lo), pitch_z(hi));
    if flo.signum() == fhi.signum() {
        // Not bracketed (cannot happen for the poses above): pick the best on a grid.
        let best = (0..=1800)
            .map(|k| -80.0 + k as f64 * 0.1)
            .min_by(|a, b| pitch_z(*a).abs().total_cmp(&pitch_z(*b).abs()))
            .unwrap_or(35.0);
        return world_from_camera * base_from_rov_optical(translation_m, best).inverse();
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if pitch_z(mid).signum() == flo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    world_from_camera * base_from_rov_optical(translation_m, 0.5 * (lo + hi)).inverse()
}

fn jpeg(data: &[u8], w: u32, h: u32, quality: u8) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let mut buf = Vec::new();
    let mut encoder = jpeg_encoder::Encoder::new(&mut buf, quality);
    encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_0);
    // As the recordings (`record.rs`): standard Huffman tables.
    encoder.set_optimized_huffman_tables(false);
    encoder.encode(data, w as u16, h as u16, jpeg_encoder::ColorType::Rgb)?;
    Ok(buf)
}

fn yolo_line(class: LitterClass, b: [u32; 4], w: u32, h: u32) -> String {
    let (x0, y0, x1, y1) = (b[0] as f64, b[1] as f64, b[2] as f64, b[3] as f64);
    format!(
        "{} {:.6} {:.6} {:.6} {:.6}\n",
        class.index(),
        (x0 + x1) * 0.5 / w as f64,
        (y0 + y1) * 0.5 / h as f64,
        (x1 - x0) / w as f64,
        (y1 - y0) / h as f64
    )
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    rovmap_sim::set_render_threads(args.threads.max(1));
    let fixtures = load_fixtures(&args.fixtures)?;
    for d in ["images", "labels", "ignore"] {
        std::fs::create_dir_all(args.out.join(d))?;
    }
    let mut manifest = std::io::BufWriter::new(std::fs::File::create(args.out.join("manifest.jsonl"))?);
    let wall = Instant::now();
    let (mut n_images, mut n_background, mut n_boxes, mut n_ignored) = (0u64, 0u64, 0u64, 0u64);
    let mut per_class = [0u64; 4];
    let mut jpeg_bytes = 0u64;
    for scene in 0..args.scenes {
        let seed = args.first_seed + scene;
        let (base_name, base_text) = &fixtures[(scene as usize) % fixtures.len()];
        let scenario = make_scenario(base_text, seed)?;
        let world = World::new(&scenario)?;
        let rc = &scenario.rov_camera;
        let camera = scaled_camera(&rc.calibration, rc.resolution_scale);
        let renderer = RovRenderer::new(&scenario, camera);
        let mut r = Mix(seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0x5EED);
        for view in 0..args.views {
            let pose = random_rov_camera_pose(&scenario, view);
            let world_from_base = base_of_camera(&pose, rc.translation_m);
            let time_s = r.range(0.0, 60.0);
            let opts = RovViewOptions {
                time_s,
                noise_std: rc.noise_std,
                noise_seed: r.next_u64(),
                headlight_strength: rc.headlight_strength,
                blur_px: rc.blur_px,
                world_from_base: Some(world_from_base),
            };
            let v = renderer.render(&world, &pose, &opts);
            let (w, h) = (v.image.width, v.image.height);
            let quality = (40 + r.below(36) as u64) as u8;
            let bytes = jpeg(&v.image.data, w, h, quality)?;
            jpeg_bytes += bytes.len() as u64;
            let name = format!("{}_{:06}_{:03}", args.prefix, seed, view);
            std::fs::write(args.out.join("images").join(format!("{name}.jpg")), &bytes)?;
            let (mut labels, mut ignore) = (String::new(), String::new());
            let mut boxes_json = Vec::new();
            for b in &v.boxes {
                let keep = b.visible_fraction >= args.min_visible && b.visible_pixels >= args.min_pixels;
                if keep {
                    labels.push_str(&yolo_line(b.class, b.bbox_px, w, h));
                    n_boxes += 1;
                    per_class[b.class.index()] += 1;
                } else {
                    ignore.push_str(&yolo_line(b.class, b.bbox_px, w, h));
                    n_ignored += 1;
                }
                boxes_json.push(serde_json::json!({
                    "id": b.id, "class": b.class.name(), "bbox_px": b.bbox_px,
                    "visible_pixels": b.visible_pixels, "visible_fraction": b.visible_fraction,
                    "distance_m": b.distance_m, "kept": keep,
                }));
            }
            if labels.is_empty() {
                n_background += 1;
            }
            std::fs::write(args.out.join("labels").join(format!("{name}.txt")), labels)?;
            std::fs::write(args.out.join("ignore").join(format!("{name}.txt")), ignore)?;
            let t = pose.translation.vector;
            let l = &scenario.lighting;
            let line = serde_json::json!({
                "name": name, "scenario_seed": seed, "base": base_name, "view": view,
                "time_s": time_s, "jpeg_quality": quality, "jpeg_bytes": bytes.len(),
                "camera_position_m": [t.x, t.y, t.z],
                "lighting": {
                    "brightness": l.brightness, "caustics_strength": l.caustics_strength,
                    "attenuation_per_m": l.attenuation_per_m, "water_color": l.water_color,
                    "scattering_per_m": l.scattering_per_m,
                },
                "headlight_strength": rc.headlight_strength, "noise_std": rc.noise_std, "blur_px": rc.blur_px,
                "boxes": boxes_json,
            });
            writeln!(manifest, "{line}")?;
            n_images += 1;
        }
        let mut msg = String::new();
        let _ = write!(
            msg,
            "scene {}/{} (seed {seed}, {base_name}): {n_images} images, {n_boxes} boxes, {n_background} background, {:.1} s",
            scene + 1,
            args.scenes,
            wall.elapsed().as_secs_f64()
        );
        eprintln!("{msg}");
    }
    manifest.flush()?;
    let summary = serde_json::json!({
        "images": n_images, "background_images": n_background, "boxes": n_boxes, "ignored_boxes": n_ignored,
        "boxes_per_class": {"plastic": per_class[0], "glass": per_class[1], "carton": per_class[2], "metal": per_class[3]},
        "scenes": args.scenes, "views_per_scene": args.views, "first_seed": args.first_seed,
        "min_visible_fraction": args.min_visible, "min_visible_pixels": args.min_pixels,
        "fixtures": fixtures.iter().map(|f| f.0.clone()).collect::<Vec<_>>(),
        "mean_jpeg_bytes": jpeg_bytes.checked_div(n_images).unwrap_or(0),
        "seconds": wall.elapsed().as_secs_f64(),
    });
    std::fs::write(args.out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    eprintln!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
