//! `rovmap process`, `rovmap detect` and `rovmap eval`: the litter half of
//! the pipeline from the command line.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};

use rovmap_core::detect::{Detection, DetectionThresholds, Detector, DetectorOptions};
use rovmap_core::evaluation::{evaluate_map, GroundTruthItem, MapEvaluation, MappedItem};
use rovmap_core::pipeline::formats::parse_ground_truth;
use rovmap_core::pipeline::report::MapReport;

use crate::files::write_trajectory;
use crate::open::{open_files, open_session, progress_bar};
use rovmap_core::msgs::decode_image;
use rovmap_core::pipeline::engine::{frame_caches_share, FrameStages};
use rovmap_core::pipeline::profile::Profile;
use rovmap_core::pipeline::session::Session;
use rovmap_core::pipeline::ChannelDecoders;

/// The bundled litter detector (plastic, glass, carton, metal), trained on
/// the simulator's images (`tools/detector/`).
pub const BUNDLED_MODEL: &[u8] = include_bytes!("../../../fixtures/detector/litter.onnx");

/// Which detector to load: `--model`, `--names`, `--anchors`.
#[derive(clap::Args, Debug)]
pub struct ModelArgs {
    /// YOLO detector (ONNX: ultralytics YOLOv5/v8/11/v10/26, RT-DETR, YOLOX); default: the bundled litter model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Class names for the model (JSON, YAML, or one per line), if its metadata has none.
    #[arg(long)]
    pub names: Option<PathBuf>,
    /// Anchors of a raw YOLOv5 head (boxes not decoded in the graph): nine
    /// "w,h" pairs in input pixels, strides 8, 16, 32, e.g. "10,13 16,30 33,23 30,61 62,45 59,119 116,90 156,198 373,326".
    #[arg(long)]
    pub anchors: Option<String>,
    /// Input size for a model exported with dynamic=True, as ultralytics'
    /// imgsz: "640" or "480,640" (height, width); default: its imgsz metadata.
    #[arg(long)]
    pub imgsz: Option<String>,
}

/// The frame stages (decoding, segmentation, detection with the session's
/// detector) run ahead of the replay on `threads` threads (default: every
/// core; one: none ahead), each over its stretch of the recording with its
/// own file handles and decoders: the replay, whose filter stays sequential,
/// then takes every frame's result from them, the very values it would
/// compute itself (the report is the same for any number of threads).
pub fn frames_ahead(
    path: &Path,
    session: &mut Session<crate::file_source::FileSource>,
    threads: Option<usize>,
) -> Result<()> {
    let threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    if threads == 1 {
        return Ok(());
    }
    let setup = session.setup()?.clone();
    let detector = session.detector().cloned();
    let recording = session.recording();
    let bar = progress_bar(&format!("frames on {threads} threads"), 1);
    let stretches: Vec<Result<_>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|k| {
                let (setup, detector, bar) = (&setup, detector.as_deref(), &bar);
                scope.spawn(move || -> Result<_> {
                    let (mut source, _, _) = open_files(path)?;
                    let mut decoders = ChannelDecoders::new(recording);
                    let mut last = 0;
                    let mut progress = |done: usize, total: usize| {
                        if k == 0 {
                            bar.set_length((total * threads) as u64);
                        }
                        bar.inc((done - last) as u64);
                        last = done;
                    };
                    let stages = FrameStages { segment: true, detector };
                    Ok(frame_caches_share(
                        recording,
                        &mut source,
                        &mut decoders,
                        setup,
                        stages,
                        (k, threads),
                        &mut progress,
                    ))
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap_or_else(|_| bail!("a frame thread panicked"))).collect()
    });
    bar.finish_and_clear();
    for caches in stretches {
        session.add_frame_caches(caches?)?;
    }
    Ok(())
}

/// Loads `--model` (or the bundled one) with optional `--names` and `--anchors`.
pub fn load_detector(args: &ModelArgs) -> Result<Detector> {
    let (model, names) = (args.model.as_deref(), args.names.as_deref());
    let names_text = match names {
        Some(p) => Some(std::fs::read_to_string(p).with_context(|| format!("cannot read `{}`", p.display()))?),
        None => None,
    };
    let options = DetectorOptions::from_text(names_text.as_deref(), args.imgsz.as_deref(), args.anchors.as_deref())
        .map_err(|e| match (&e, names) {
            (rovmap_core::detect::DetectorError::ClassNames { .. }, Some(p)) => {
                anyhow::Error::from(e).context(format!("`{}`", p.display()))
            }
            _ => anyhow::anyhow!("--{e}"),
        })?;
    let detector = match model {
        Some(p) => {
            let bytes = std::fs::read(p).with_context(|| format!("cannot read `{}`", p.display()))?;
            Detector::from_onnx(&bytes, options).with_context(|| format!("`{}`", p.display()))?
        }
        None => Detector::from_onnx(BUNDLED_MODEL, options).context("the bundled detector")?,
    };
    for note in detector.notes() {
        eprintln!("rovmap: the model is {note}");
    }
    Ok(detector)
}

/// Reads ground truth from a JSON or CSV file (rovmap-core's one parser).
pub fn read_truth(path: &Path) -> Result<Vec<GroundTruthItem>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    parse_ground_truth(&text).with_context(|| format!("`{}`", path.display()))
}

fn print_map(label: &str, map: &MapReport) {
    print!("{label}: {} objects", map.objects.len());
    match &map.evaluation {
        Some(e) => println!("; {}", summary(e)),
        None => println!(),
    }
}

fn summary(e: &MapEvaluation) -> String {
    format!(
        "RMSE x {:.4} m, y {:.4} m, overall {:.4} m; precision {:.3}, recall {:.3}; {} duplicates, {} false positives, {} missed; class accuracy {:.3}",
        e.rmse_x_m, e.rmse_y_m, e.rmse_m, e.precision, e.recall, e.duplicates.len(), e.false_positives.len(), e.missed.len(), e.class_accuracy
    )
}

/// Writes a map as JSON and CSV (`id,class,x,y`).
fn write_map(prefix: &Path, suffix: &str, map: &[MappedItem], frame_id: &str) -> Result<(PathBuf, PathBuf)> {
    use rovmap_core::pipeline::formats::{map_csv, map_json};
    let json = prefix.with_file_name(format!("{}_{suffix}.json", file_stem(prefix)));
    let csv = json.with_extension("csv");
    std::fs::write(&json, map_json(map, frame_id)).with_context(|| format!("cannot write `{}`", json.display()))?;
    std::fs::write(&csv, map_csv(map, frame_id)).with_context(|| format!("cannot write `{}`", csv.display()))?;
    Ok((json, csv))
}

fn file_stem(p: &Path) -> String {
    p.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "rovmap".into())
}

/// `rovmap process`.
pub fn process(
    path: &Path,
    profile: Profile,
    model: &ModelArgs,
    truth: Option<&Path>,
    output: Option<PathBuf>,
    mcap: Option<(PathBuf, bool)>,
    threads: Option<usize>,
) -> Result<()> {
    let detector = Arc::new(load_detector(model)?);
    let mut session = open_session(path)?;
    let ground_truth = match truth {
        Some(t) => Some(read_truth(t)?),
        None => session.recorded_truth(),
    };
    session.set_profile(profile).with_context(|| format!("`{}`", path.display()))?;
    session.set_detector(Some(detector));
    frames_ahead(path, &mut session, threads)?;
    let bar = progress_bar("processing", 1);
    let result = session
        .process(&mut |done, total| {
            bar.set_length(total.max(1));
            bar.set_position(done);
        })
        .with_context(|| format!("`{}`", path.display()))?;
    bar.finish_and_clear();
    for w in &result.warnings {
        eprintln!("rovmap: warning: {w}");
    }
    let report = session.report_against(ground_truth.as_deref())?;
    let result = session.replay()?;
    let prefix = output.unwrap_or_else(|| {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "recording".into());
        path.with_file_name(stem)
    });
    let (tum, _) = write_trajectory(
        path,
        Some(prefix.with_file_name(format!("{}_pose", file_stem(&prefix)))),
        "pose",
        &result.trajectory,
    )?;
    let (smoothed_tum, _) = write_trajectory(
        path,
        Some(prefix.with_file_name(format!("{}_pose_smoothed", file_stem(&prefix)))),
        "smoothed pose",
        &result.smoothed,
    )?;
    let chosen = report.chosen();
    let (map_json, map_csv) = write_map(&prefix, "map", &chosen.objects, &report.frame_id)?;
    let report_path = prefix.with_file_name(format!("{}_report.json", file_stem(&prefix)));
    std::fs::write(&report_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("cannot write `{}`", report_path.display()))?;

    let c = &report.litter_counts;
    println!(
        "ROV camera: {} frames ({} undecodable), {} detections; mapped {}, pose too uncertain {}, unusable {}",
        c.frames, c.undecodable, c.detections, c.mapped, c.pose_uncertain, c.unusable
    );
    crate::pose::print_yaw_offset(&report.yaw_offset);
    for (label, rmse) in [("filtered", &report.pose_rmse), ("smoothed", &report.smoothed_pose_rmse)] {
        if let Some(r) = rmse {
            println!(
                "pose RMSE vs ground truth, {label} ({} samples): x {:.4} m, y {:.4} m, z {:.4} m, yaw {:.4} rad, worst horizontal {:.4} m",
                r.samples, r.x_m, r.y_m, r.z_m, r.yaw_rad, r.max_horizontal_m
            );
        }
    }
    if let Some(ape) = &report.pose_ape_evo {
        let truth_tum = prefix.with_file_name(format!("{}_truth.tum", file_stem(&prefix)));
        crate::pose::write_truth_and_print_evo_ape(&truth_tum, &tum, &result.ground_truth, ape)?;
    }
    if let Some(f) = &report.floor {
        println!(
            "floor height: {:.3} m ± {:.3} m at the origin{} ({}; prior {:.3} m ± {:.3} m)",
            f.z_m,
            f.std_m,
            if f.slope == [0.0, 0.0] {
                ", flat".to_string()
            } else {
                format!(", rising {:.1} cm/m along x and {:.1} cm/m along y", f.slope[0] * 100.0, f.slope[1] * 100.0)
            },
            match (f.measured_z_m, f.measured_std_m) {
                (Some(z), Some(s)) => format!("{} items triangulated: {z:.3} m ± {s:.3} m", f.items),
                _ => "no item triangulated".into(),
            },
            f.prior_z_m,
            f.prior_std_m
        );
    }
    print_map("map (fused, default: final, items triangulated)", &report.fused);
    print_map("map (fused live: filtered pose, the profile's floor)", &report.fused_live);
    print_map("map (paper's 30 cm rule)", &report.nearest_rule);
    if let Some(e) = &chosen.evaluation {
        for p in &e.pairs {
            println!(
                "  {:>4} -> map {:>4}: dx {:+.4} m, dy {:+.4} m, {:.4} m{}",
                p.truth_id,
                p.map_id,
                p.dx_m,
                p.dy_m,
                p.distance_m,
                match p.class_correct {
                    Some(false) => ", wrong class",
                    _ => "",
                }
            );
        }
    }
    if let Some(i) = &report.identities {
        println!(
            "tracking: {} identity switches, {} fragmentations, MOTA {:.3} over {} frames (IoU gate {})",
            i.identity_switches,
            i.fragmentations,
            i.mota,
            i.frames,
            rovmap_core::pipeline::report::IDENTITY_IOU_THRESHOLD
        );
    }
    if ground_truth.is_none() {
        println!("no litter ground truth (none in the recording; give --truth) : map not evaluated");
    }
    println!(
        "wrote {}, {}, {}, {} and {}",
        map_json.display(),
        map_csv.display(),
        report_path.display(),
        tum.display(),
        smoothed_tum.display()
    );
    if let Some((mcap_path, with_source)) = &mcap {
        let file =
            std::fs::File::create(mcap_path).with_context(|| format!("cannot write `{}`", mcap_path.display()))?;
        let file = session
            .write_results_mcap(std::io::BufWriter::new(file), &report, *with_source)
            .with_context(|| format!("`{}`", mcap_path.display()))?;
        file.into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("cannot write `{}`", mcap_path.display()))?;
        let layout_path = mcap_path.with_extension("layout.json");
        std::fs::write(&layout_path, rovmap_core::pipeline::results_mcap::foxglove_layout(session.setup()?))
            .with_context(|| format!("cannot write `{}`", layout_path.display()))?;
        println!(
            "wrote {} (results{}) and {} (a Foxglove/Lichtblick layout for it: File > Import layout)",
            mcap_path.display(),
            if *with_source { " and the recording's own topics" } else { "" },
            layout_path.display()
        );
    }
    Ok(())
}

/// Reads a map written by `process` (JSON or CSV `id,class,x,y`).
fn read_map(path: &Path) -> Result<Vec<MappedItem>> {
    read_truth(path).map(|items| {
        items
            .into_iter()
            .enumerate()
            .map(|(k, t)| MappedItem {
                id: t.id.parse().unwrap_or(k as u64 + 1),
                class: t.class,
                x: t.x,
                y: t.y,
                covariance_m2: None,
                observations: None,
            })
            .collect()
    })
}

/// `rovmap eval`.
pub fn eval(map: &Path, truth: &Path, gate_m: f64, json: bool) -> Result<()> {
    let (map, truth) = (read_map(map)?, read_truth(truth)?);
    let e = evaluate_map(&map, &truth, gate_m);
    if json {
        println!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        println!("{} map objects, {} ground-truth items, gate {gate_m} m", map.len(), truth.len());
        println!("{}", summary(&e));
        for p in &e.pairs {
            println!(
                "  {:>4} -> map {:>4}: dx {:+.4} m, dy {:+.4} m, {:.4} m",
                p.truth_id, p.map_id, p.dx_m, p.dy_m, p.distance_m
            );
        }
    }
    Ok(())
}

/// `rovmap detect`: boxes on images, written beside them as `NAME_boxes.png`.
pub fn detect(model: &ModelArgs, confidence: f32, images: &[PathBuf], output: Option<&Path>) -> Result<()> {
    if images.is_empty() {
        bail!("no images given");
    }
    if let Some(dir) = output {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output folder `{}`", dir.display()))?;
    }
    let detector = load_detector(model)?;
    let (width, height) = detector.input_size();
    let classes = detector.class_names();
    eprintln!(
        "rovmap: model: {} output, {width}x{height} input, {} classes ({})",
        detector.layout(),
        classes.len(),
        classes.iter().take(8).cloned().collect::<Vec<_>>().join(", ") + if classes.len() > 8 { ", ..." } else { "" }
    );
    let thresholds = DetectionThresholds { confidence, ..Default::default() };
    let mut frame_ms = Vec::with_capacity(images.len());
    for path in images {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read image `{}`", path.display()))?;
        let frame = decode_image(&bytes).with_context(|| format!("cannot decode image `{}`", path.display()))?;
        let (w, h) = (frame.width, frame.height);
        let image = image::RgbImage::from_raw(w, h, frame.data).context("decoded frame size")?;
        let started = std::time::Instant::now();
        let detections =
            detector.detect(image.as_raw(), w, h, &thresholds).with_context(|| format!("`{}`", path.display()))?;
        frame_ms.push(started.elapsed().as_secs_f64() * 1e3);
        let out_path = match output {
            Some(dir) => {
                dir.join(format!("{}_boxes.png", path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default()))
            }
            None => path.with_file_name(format!(
                "{}_boxes.png",
                path.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default()
            )),
        };
        let mut drawn = image;
        for d in &detections {
            draw_box(&mut drawn, d);
        }
        drawn.save(&out_path).with_context(|| format!("cannot write `{}`", out_path.display()))?;
        let listed: Vec<serde_json::Value> = detections
            .iter()
            .map(|d| serde_json::json!({"class": detector.class_names().get(d.class_id), "score": d.score, "bbox": d.bbox}))
            .collect();
        println!(
            "{}",
            serde_json::json!({"image": path, "width": w, "height": h, "detections": listed, "wrote": out_path})
        );
    }
    frame_ms.sort_by(f64::total_cmp);
    eprintln!(
        "rovmap: {} image{}, {:.1} ms a frame (median: letterbox, model, decoding, NMS)",
        frame_ms.len(),
        if frame_ms.len() == 1 { "" } else { "s" },
        frame_ms[frame_ms.len() / 2]
    );
    Ok(())
}

/// A two-pixel outline in the class's colour.
fn draw_box(image: &mut image::RgbImage, d: &Detection) {
    const COLOURS: [[u8; 3]; 6] =
        [[0, 200, 255], [40, 220, 40], [255, 160, 0], [230, 40, 200], [255, 255, 0], [255, 60, 60]];
    let colour = image::Rgb(COLOURS[d.class_id % COLOURS.len()]);
    let (w, h) = image.dimensions();
    let clamp = |v: f64, max: u32| (v.max(0.0) as u32).min(max.saturating_sub(1));
    let (x0, y0, x1, y1) =
        (clamp(d.bbox[0], w), clamp(d.bbox[1], h), clamp(d.bbox[2] - 1.0, w), clamp(d.bbox[3] - 1.0, h));
    for t in 0..2 {
        for x in x0..=x1 {
            image.put_pixel(x, (y0 + t).min(h - 1), colour);
            image.put_pixel(x, y1.saturating_sub(t), colour);
        }
        for y in y0..=y1 {
            image.put_pixel((x0 + t).min(w - 1), y, colour);
            image.put_pixel(x1.saturating_sub(t), y, colour);
        }
    }
}
