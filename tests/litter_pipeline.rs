//! The litter half of the pipeline end to end on simulator recordings with
//! ground truth: the bundled detector, the tracker, both maps and their
//! evaluation, identity switches, and seeking with detections.

use crate::common::{demo, detector, render, replayed, workspace};
use std::sync::Arc;

use rovmap_core::evaluation::litter_boxes::litter_boxes_from_metadata;
use rovmap_core::evaluation::litter_map::ground_truth_from_metadata;
use rovmap_core::evaluation::MapEvaluation;
use rovmap_core::pipeline::engine::{PipelineEvent, ReplayEngine};
use rovmap_core::pipeline::offline::replay;
use rovmap_core::pipeline::profile::Profile;
use rovmap_core::pipeline::report::{build_report, ProcessReport};
use rovmap_core::pipeline::setup::Setup;
use rovmap_core::pipeline::ChannelDecoders;
use rovmap_core::recording::{MemorySource, Recording};

/// `rovmap process` on a recording, against the ground truth it carries.
fn process(name: &str, bytes: &[u8], profile: Profile) -> ProcessReport {
    let recording = Recording::open(&mut MemorySource(bytes), &mut |_, _| {}).expect("open");
    let truth = ground_truth_from_metadata(&recording.metadata).expect("litter ground truth in the recording");
    let boxes = litter_boxes_from_metadata(&recording.metadata).expect("litter extents in the recording");
    let result = replayed(bytes, &profile, true);
    let report = build_report(&result, &profile, detector().class_names(), Some(&truth), Some(&boxes));
    let c = &report.litter_counts;
    println!(
        "{name}: {} ROV frames, {} detections, {} mapped, {} pose too uncertain, {} unusable; {} ground-truth items",
        c.frames,
        c.detections,
        c.mapped,
        c.pose_uncertain,
        c.unusable,
        truth.len()
    );
    for (label, map) in [
        ("fused, final (default)", &report.fused),
        ("fused, live (the map before issue 16)", &report.fused_live),
        ("paper's 30 cm rule", &report.nearest_rule),
    ] {
        let e = map.evaluation.as_ref().expect("evaluated");
        println!("{name}: {label}: {} objects; {}", map.objects.len(), describe(e));
    }
    report
}

fn describe(e: &MapEvaluation) -> String {
    format!(
        "RMSE x {:.2} cm, y {:.2} cm, overall {:.2} cm; precision {:.3}, recall {:.3}; {} duplicates, {} false positives, {} missed; class accuracy {:.3}",
        e.rmse_x_m * 100.0, e.rmse_y_m * 100.0, e.rmse_m * 100.0, e.precision, e.recall,
        e.duplicates.len(), e.false_positives.len(), e.missed.len(), e.class_accuracy
    )
}

/// The floor for the default map: RMSE at most 6 cm in x and in y
/// (the paper: 12 cm), precision and recall at least 90%, no duplicates.
fn assert_map_floor(name: &str, report: &ProcessReport) {
    let e = report.fused.evaluation.as_ref().expect("evaluated");
    assert!(e.pairs.len() >= 3, "{name}: only {} matched pairs", e.pairs.len());
    assert!(e.rmse_x_m <= 0.06 && e.rmse_y_m <= 0.06, "{name}: {}", describe(e));
    assert!(e.precision >= 0.9 && e.recall >= 0.9, "{name}: {}", describe(e));
    assert!(e.duplicates.is_empty(), "{name}: duplicates {:?}", e.duplicates);
    // The paper's lab no worse than the live map (what rovmap reported
    // before the final map): within 5 mm, the detector's own scatter.
    let live = report.fused_live.evaluation.as_ref().expect("evaluated");
    assert!(e.rmse_m <= live.rmse_m + 0.005, "{name}: final {} vs live {}", describe(e), describe(live));
    assert!(
        e.recall >= live.recall && e.precision >= live.precision - 1e-9,
        "{name}: final {} vs live {}",
        describe(e),
        describe(live)
    );
}

#[test]
fn the_demo_map_meets_the_floor_and_identity_switches_are_counted() {
    let report = process("demo", &demo(), Profile::default());
    assert_map_floor("demo", &report);
    let ids = report.identities.as_ref().expect("identities on the demo (ground-truth pose and extents)");
    println!(
        "demo: tracking: {} identity switches, {} fragmentations, MOTA {:.3}, {} ground-truth boxes in {} frames",
        ids.identity_switches, ids.fragmentations, ids.mota, ids.ground_truth, ids.frames
    );
    assert!(ids.frames > 100 && ids.ground_truth > 100, "too few frames with ground truth: {ids:?}");
    assert!(ids.matches * 2 > ids.ground_truth, "tracks match fewer than half the ground-truth boxes: {ids:?}");
}

fn assert_scenario_floor(name: &str) {
    let (bytes, profile) = render(name, None);
    let report = process(name, &bytes, profile);
    assert_map_floor(name, &report);
}

#[test]
fn square_dim_meets_the_map_floor() {
    assert_scenario_floor("square_dim.toml");
}

#[test]
fn lawnmower_bright_meets_the_map_floor() {
    assert_scenario_floor("lawnmower_bright.toml");
}

/// One of its items is seen in only a few frames while the ROV sweeps past it
/// at 0.3-0.5 m: it is mapped only because the tracker compensates the
/// camera's motion (without it, recall 0.875).
#[test]
fn manual_clear_meets_the_map_floor() {
    assert_scenario_floor("manual_clear.toml");
}

#[test]
fn seeking_with_detections_gives_the_straight_run_and_reuses_cached_detections() {
    let (bytes, profile) = render("demo.toml", Some(20.0));
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let mut source = MemorySource(&bytes);
    let litter = |events: &[(u64, PipelineEvent)], from: u64| -> Vec<String> {
        events
            .iter()
            .filter(|(t, e)| *t >= from && matches!(e, PipelineEvent::Detections(_) | PipelineEvent::Map(_)))
            .map(|(t, e)| format!("{t} {e:?}"))
            .collect()
    };
    let mut engine =
        ReplayEngine::new(&recording, Arc::new(Setup::read(&recording, &mut source, profile).expect("set-up")));
    engine.set_detector(detector());
    let mut straight = Vec::new();
    engine.run(&mut source, None, &mut |t, e| straight.push((t, e)));
    let detections = straight.iter().filter(|(_, e)| matches!(e, PipelineEvent::Detections(_))).count();
    assert!(detections > 50, "{detections} detection events");
    let cached = engine.detection_cache().len();
    assert_eq!(cached, detections, "every ROV frame's detections are cached");

    let span = recording.end_nanos - recording.start_nanos;
    for (i, fraction) in [0.7, 0.2, 0.5, 0.95, 0.0].into_iter().enumerate() {
        let to = recording.start_nanos + (span as f64 * fraction) as u64;
        engine.seek(&mut source, to);
        let mut resumed = Vec::new();
        engine.run(&mut source, None, &mut |t, e| resumed.push((t, e)));
        let (want, got) = (litter(&straight, to), litter(&resumed, to));
        assert_eq!(got.len(), want.len(), "seek {i} to {to}");
        assert!(got == want, "seek {i} to {to}: the resumed replay's detections, tracks or map differ");
        assert_eq!(engine.detection_cache().len(), cached, "seeking re-ran the detector");
    }
}

/// The frame stages split in stretches run on threads of their own
/// (`frame_caches_share`, three shares merged: what `rovmap process
/// --threads` and the browser's detection workers do) give exactly the
/// segmentations and detections a replay makes itself, and a replay taking
/// them processes no frame and gives the same trajectory, fixes and maps.
#[test]
fn frame_stages_split_in_shares_on_threads_equal_the_replays_own() {
    use rovmap_core::pipeline::engine::{frame_caches_share, FrameCaches, FrameStages};
    let (bytes, profile) = render("demo.toml", Some(12.0));
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let detector = detector();
    let full = replayed(&bytes, &profile, true);
    // The detector never moves the pose: the pose-only replay's trajectory is
    // the same, so the pose tests may assert on the replays with detection.
    let pose_only = rovmap_core::pipeline::offline::replay_pose(
        &recording,
        &mut MemorySource(&bytes),
        profile.clone(),
        &mut |_, _| {},
    )
    .expect("pose replay");
    assert!(
        format!("{:?}", pose_only.trajectory) == format!("{:?}", full.trajectory),
        "the replay with detection has another trajectory than the pose-only one"
    );
    let setup = Setup::read(&recording, &mut MemorySource(&bytes), profile.clone()).expect("set-up");
    const SHARES: usize = 3;
    let shares: Vec<(FrameCaches, Vec<(usize, usize)>)> = std::thread::scope(|scope| {
        let threads: Vec<_> = (0..SHARES)
            .map(|share| {
                let (recording, setup, detector, bytes) = (&recording, &setup, &detector, &bytes);
                scope.spawn(move || {
                    let mut seen = Vec::new();
                    let caches = frame_caches_share(
                        recording,
                        &mut MemorySource(bytes),
                        &mut ChannelDecoders::new(recording),
                        setup,
                        FrameStages { segment: true, detector: Some(detector.as_ref()) },
                        (share, SHARES),
                        &mut |done, total| seen.push((done, total)),
                    );
                    (caches, seen)
                })
            })
            .collect();
        threads.into_iter().map(|t| t.join().expect("a share's thread")).collect()
    });
    let mut merged = FrameCaches::default();
    for (share, (part, seen)) in shares.into_iter().enumerate() {
        assert!(
            !part.detections.is_empty() && !part.segmentations.is_empty(),
            "share {share} of {SHARES} made nothing"
        );
        assert!(part.detections.keys().all(|t| !merged.detections.contains_key(t)), "the shares overlap");
        assert!(part.segmentations.keys().all(|t| !merged.segmentations.contains_key(t)), "the shares overlap");
        let last = *seen.last().expect("progress");
        assert_eq!(last.0, last.1, "share {share}'s progress ends at its total: {last:?}");
        merged.detections.extend(part.detections);
        merged.segmentations.extend(part.segmentations);
    }
    assert!(full.detection_cache.len() > 20, "{} ROV frames", full.detection_cache.len());
    assert_eq!(merged.detections, full.detection_cache, "the shares' detections differ from the replay's own");
    assert_eq!(merged.segmentations, full.segmentation_cache, "the shares' segmentations differ from the replay's own");
    let again = rovmap_core::pipeline::offline::replay_whole(
        &recording,
        &mut MemorySource(&bytes),
        &ChannelDecoders::new(&recording),
        std::sync::Arc::new(setup),
        Some(detector),
        merged,
        &mut |_, _| {},
    );
    assert_eq!(again.work, Default::default(), "the replay processed frames the shares had made");
    assert!(format!("{:?}", again.trajectory) == format!("{:?}", full.trajectory), "the trajectory moved");
    assert_eq!(again.fixes, full.fixes);
    assert_eq!(again.maps, full.maps);
    assert_eq!(again.final_map, full.final_map);
}

/// A byte source that counts its reads.
struct CountedReads<'a> {
    bytes: &'a [u8],
    reads: usize,
}

impl rovmap_core::recording::ByteSource for CountedReads<'_> {
    fn size(&self) -> u64 {
        self.bytes.len() as u64
    }
    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), rovmap_core::recording::SourceError> {
        self.reads += 1;
        MemorySource(self.bytes).read_exact_at(offset, buf)
    }
}

/// The page's session (`Session`): a profile change reads nothing, the split
/// detection shares added to it make the one-shot replay's detections, its
/// replay and report equal the CLI's one-shot ones, and the detections are
/// reused until the thresholds change.
#[test]
fn a_session_replays_as_the_one_shot_pipeline_and_resolves_profiles_without_reading() {
    use rovmap_core::pipeline::session::{PendingFrameWork, Session};
    let (bytes, profile) = render("demo.toml", Some(12.0));
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let detector = detector();
    let names = detector.class_names().to_vec();
    let full = replayed(&bytes, &profile, true);

    let mut session = Session::open(CountedReads { bytes: &bytes, reads: 0 }, &mut |_, _| {}).expect("session");
    // The simulator's recording says so (the page warns when the bundled,
    // simulator-trained model meets one that does not); robot_localization's
    // own recording does not.
    assert!(session.is_simulated());
    let husky = std::fs::read(workspace().join("fixtures/robot_localization/husky_bag1.mcap")).expect("husky_bag1");
    assert!(!Session::open(MemorySource(&husky), &mut |_, _| {}).expect("husky session").is_simulated());
    let reads = session.source_mut().reads;
    for _ in 0..3 {
        session.set_profile(profile.clone()).expect("set-up");
    }
    assert_eq!(session.source_mut().reads, reads, "a profile change read the recording again");

    session.set_detector(Some(detector.clone()));
    assert!(!session.detections_reusable(), "nothing detected yet");
    let all = PendingFrameWork { segment: true, detect: true };
    assert_eq!(session.pending_frame_work(), all);
    let mut helper = Session::open(MemorySource(&bytes), &mut |_, _| {}).expect("helper session");
    helper.set_profile(profile.clone()).expect("set-up");
    helper.set_detector(Some(detector));
    let mine = session.frame_share((0, 2), all, &mut |_, _| {}).expect("share 0");
    let theirs = helper.frame_share((1, 2), all, &mut |_, _| {}).expect("share 1");
    for (stage, ours, others, replay) in [
        (
            "detections",
            mine.detections.as_ref().map(|d| d.frames.len()),
            theirs.detections.as_ref().map(|d| d.frames.len()),
            full.detection_cache.len(),
        ),
        (
            "segmentations",
            mine.segmentations.as_ref().map(|d| d.frames.len()),
            theirs.segmentations.as_ref().map(|d| d.frames.len()),
            full.segmentation_cache.len(),
        ),
    ] {
        let (ours, others) = (ours.expect(stage), others.expect(stage));
        assert!(ours > 0 && others > 0, "a share made no {stage}");
        assert_eq!(ours + others, replay, "the shares miss or repeat {stage}");
    }
    session.add_frames(mine);
    assert_eq!(session.pending_frame_work(), all, "half the frames are not the whole replay's");
    session.add_frames(theirs);
    let replayed = session.process(&mut |_, _| {}).expect("process");
    assert_eq!(replayed.work, Default::default(), "the replay segmented or detected frames the shares had");
    assert_eq!(replayed.maps, full.maps);
    assert_eq!(replayed.trajectory.len(), full.trajectory.len());
    assert!(replayed.frames == full.frames, "the session's ROV frames differ from the one-shot replay's");

    let one_shot = build_report(
        &full,
        &profile,
        &names,
        ground_truth_from_metadata(&recording.metadata).ok().as_deref(),
        litter_boxes_from_metadata(&recording.metadata).as_deref(),
    );
    let session_report = session.report(None).expect("report");
    assert!(session_report.fused.evaluation.is_some(), "the recording's own ground truth was not used");
    assert_eq!(
        serde_json::to_string(&session_report).unwrap(),
        serde_json::to_string(&one_shot).unwrap(),
        "the session's report differs from the CLI's"
    );

    let kept = session.segmentations().expect("the replay's segmentations");
    assert!(
        kept.frames.iter().copied().eq(full.segmentation_cache.iter().map(|(&t, &f)| (t, f))),
        "the shares' segmentations differ from the one-shot replay's"
    );
    assert!(session.detections_reusable(), "the replay's detections are kept");
    assert_eq!(session.pending_frame_work(), PendingFrameWork::default(), "a re-run has frame work left");
    let mut stricter = profile;
    stricter.detection.confidence += 0.1;
    session.set_profile(stricter).expect("set-up");
    assert!(!session.detections_reusable(), "detections reused across a threshold change");
}

/// Another lab's recording replayed with the default profile (the lab's
/// values, the yaw offset unset): the offset and the floor's height are
/// estimated, the map meets issue 16's floors, and an exit from the
/// overhead camera's view is bridged by the smoothed trajectory.
fn assert_other_lab(name: &str) {
    use rovmap_core::ekf::filter::index::{X, Y};
    use rovmap_core::evaluation::pose::interpolate;
    use rovmap_core::pipeline::replay::YawOffsetSource;
    let text = std::fs::read_to_string(workspace().join("fixtures/scenarios").join(name)).expect("scenario");
    let scenario = rovmap_sim::Scenario::from_toml(&text).expect("scenario parses");
    let (bytes, _) = render(name, None);
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let truth = ground_truth_from_metadata(&recording.metadata).expect("litter ground truth");
    let profile = Profile::default();
    assert_eq!(profile.imu.yaw_offset_deg, None, "the default profile leaves the offset to the recording");
    let result = replayed(&bytes, &profile, true);
    let report = build_report(&result, &profile, detector().class_names(), Some(&truth), None);

    let yaw = &report.yaw_offset;
    let estimate = yaw.estimate.expect("an estimate");
    let yaw_error = (yaw.applied_deg - scenario.imu.yaw_offset_deg + 540.0).rem_euclid(360.0) - 180.0;
    println!(
        "{name}: yaw offset {:.2}° (truth {}°, error {yaw_error:+.2}°, std {:.2}°, {} windows)",
        yaw.applied_deg, scenario.imu.yaw_offset_deg, estimate.std_deg, estimate.windows
    );
    assert_eq!(yaw.source, YawOffsetSource::Estimated);
    assert!(yaw_error.abs() <= 1.0, "{name}: yaw offset error {yaw_error}°");

    let floor = report.floor.expect("a floor estimate");
    let floor_error = floor.z_m + scenario.pool.water_depth_m;
    println!(
        "{name}: floor {:.3} m ± {:.3} m (truth {:.3} m, error {:+.3} m) from {} items",
        floor.z_m, floor.std_m, -scenario.pool.water_depth_m, floor_error, floor.items
    );
    assert!(floor_error.abs() <= 0.03, "{name}: floor error {floor_error} m");
    let slope = scenario.pool.floor_slope;
    println!("{name}: floor slope {:.4}, {:.4} (truth {}, {})", floor.slope[0], floor.slope[1], slope[0], slope[1]);
    if slope == [0.0, 0.0] {
        assert_eq!(floor.slope, [0.0, 0.0], "{name}: a flat floor was taken as sloped");
    } else {
        assert!(
            (floor.slope[0] - slope[0]).abs() <= 0.02 && (floor.slope[1] - slope[1]).abs() <= 0.02,
            "{name}: {floor:?}"
        );
    }

    let e = report.fused.evaluation.as_ref().expect("evaluated");
    println!("{name}: final map: {}", describe(e));
    let live = report.fused_live.evaluation.as_ref().expect("evaluated");
    println!("{name}: live map (filtered pose, the profile's floor): {}", describe(live));
    assert!(e.rmse_m <= 0.03, "{name}: {}", describe(e));
    assert!(e.precision >= 0.95 && e.recall >= 0.95 && e.class_accuracy >= 0.95, "{name}: {}", describe(e));

    let (filtered, smoothed) = (report.pose_rmse.expect("pose"), report.smoothed_pose_rmse.expect("smoothed"));
    let horizontal = |r: &rovmap_core::evaluation::PoseRmse| (r.x_m.powi(2) + r.y_m.powi(2)).sqrt();
    let longest_loss = longest_patch_loss_secs(&result.fixes);
    // The worst smoothed error at the ground-truth samples inside the bridged gaps.
    let worst_in_gap = result
        .ground_truth
        .iter()
        .filter(|g| result.bridged_gaps.iter().any(|(a, b)| g.stamp_secs > *a && g.stamp_secs < *b))
        .filter_map(|g| {
            let est = interpolate(&result.smoothed, g.stamp_secs)?;
            Some(((est[X] - g.position[0]).powi(2) + (est[Y] - g.position[1]).powi(2)).sqrt())
        })
        .fold(0.0, f64::max);
    println!(
        "{name}: out of view {longest_loss:.1} s at most; pose RMSE horizontal: filtered {:.2} cm (worst {:.1} cm), \
         smoothed {:.2} cm (worst {:.1} cm; worst inside the gaps {:.1} cm); gaps bridged {:?}",
        horizontal(&filtered) * 100.0,
        filtered.max_horizontal_m * 100.0,
        horizontal(&smoothed) * 100.0,
        smoothed.max_horizontal_m * 100.0,
        worst_in_gap * 100.0,
        result.bridged_gaps
    );
    assert!(horizontal(&smoothed) <= 0.03, "{name}: smoothed pose RMSE {smoothed:?}");
    assert!(horizontal(&smoothed) <= horizontal(&filtered), "{name}: smoothing made the pose worse");
    if !scenario.events.leave_view_s.is_empty() {
        assert!(longest_loss >= 4.0, "{name}: the exit from view lasts only {longest_loss} s");
        assert_eq!(result.bridged_gaps.len(), scenario.events.leave_view_s.len(), "{name}: gaps not bridged");
    }
}

/// The longest run of overhead frames without a patch, seconds.
fn longest_patch_loss_secs(fixes: &[rovmap_core::pipeline::engine::FixEvent]) -> f64 {
    use rovmap_core::pipeline::engine::FixStatus;
    let (mut longest, mut since) = (0.0_f64, None);
    for f in fixes {
        match (f.status, since) {
            (FixStatus::Used, Some(start)) => {
                longest = longest.max(f.stamp_secs - start);
                since = None;
            }
            (FixStatus::Used, None) => {}
            (_, None) => since = Some(f.stamp_secs),
            (_, Some(_)) => {}
        }
    }
    longest
}

#[test]
fn a_lab_that_is_not_the_papers_deeper_pool_other_yaw_and_an_exit_from_view() {
    assert_other_lab("other_lab_deep.toml");
}

#[test]
fn a_lab_that_is_not_the_papers_shallow_pool_and_a_yaw_offset_near_the_wrap() {
    assert_other_lab("other_lab_shallow.toml");
}

/// A sloped floor (a deep end): no flat floor fits every item.
#[test]
fn a_lab_that_is_not_the_papers_sloped_floor() {
    assert_other_lab("other_lab_sloped.toml");
}

#[test]
fn a_lab_that_is_not_the_papers_deepest_pool_and_a_longer_exit() {
    assert_other_lab("other_lab_deepest.toml");
}

/// A profile that gives a wrong yaw offset is applied as given, and the
/// replay says that the recording disagrees.
#[test]
fn a_profile_yaw_offset_the_recording_contradicts_is_warned_about() {
    let (bytes, _) = render("other_lab_shallow.toml", None);
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let mut profile = Profile::default();
    profile.imu.yaw_offset_deg = Some(138.0);
    let result = replay(&recording, &mut MemorySource(&bytes), profile, None, &mut |_, _| {}).expect("replay");
    assert_eq!(result.yaw_offset.applied_deg, 138.0);
    let warning = result.warnings.iter().find(|w| w.contains("disagrees")).expect("a disagreement warning");
    assert!(warning.contains("imu.yaw_offset_deg = 138") && warning.contains("which says 17"), "{warning}");
}
