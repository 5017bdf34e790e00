//! The pose pipeline end to end on simulator recordings with ground truth:
//! accuracy, determinism of seeking, and robustness to the lab's failure cases.

use crate::common::{demo, render, replayed};
use std::sync::Arc;

use rovmap_core::evaluation::pose_rmse;
use rovmap_core::pipeline::engine::{PipelineEvent, ReplayEngine};
use rovmap_core::pipeline::offline::replay_pose;
use rovmap_core::pipeline::profile::Profile;
use rovmap_core::pipeline::replay::Replay;
use rovmap_core::pipeline::setup::Setup;
use rovmap_core::recording::{MemorySource, Recording};

struct Accuracy {
    x: f64,
    y: f64,
    z: f64,
    yaw: f64,
}

/// The pose accuracy of a whole replay. `with_detector`: the replay the
/// litter tests assert on too, shared with them (the detector does not move
/// the pose: `detections_split_in_shares_equal_the_replays_own` checks it).
fn accuracy(name: &str, bytes: &[u8], profile: Profile, with_detector: bool) -> (Accuracy, Arc<Replay>) {
    let replay = replayed(bytes, &profile, with_detector);
    assert!(!replay.ground_truth.is_empty(), "{name}: no ground truth in the recording");
    let r = pose_rmse(&replay.trajectory, &replay.ground_truth, 2.0);
    println!(
        "{name}: pose RMSE x {:.2} cm, y {:.2} cm, z {:.2} cm, yaw {:.2} deg over {} samples; fixes used {}, lost {}, jumps {}",
        r.x_m * 100.0, r.y_m * 100.0, r.z_m * 100.0, r.yaw_rad.to_degrees(), r.samples,
        replay.counts.fixes_used, replay.counts.patch_lost, replay.counts.fixes_rejected_jump
    );
    assert!(r.samples > 100, "{name}: only {} ground-truth samples compared", r.samples);
    (Accuracy { x: r.x_m, y: r.y_m, z: r.z_m, yaw: r.yaw_rad }, replay)
}

fn assert_accurate(name: &str, a: &Accuracy) {
    assert!(a.x <= 0.03 && a.y <= 0.03, "{name}: RMSE x {:.4} m, y {:.4} m (limit 0.03)", a.x, a.y);
    assert!(a.z <= 0.01, "{name}: RMSE z {:.4} m (limit 0.01)", a.z);
    assert!(a.yaw.is_finite());
}

#[test]
fn the_demo_recording_meets_the_pose_accuracy_floor() {
    let (a, _) = accuracy("demo", &demo(), Profile::default(), true);
    assert_accurate("demo", &a);
}

#[test]
fn three_other_scenarios_meet_the_pose_accuracy_floor() {
    for name in ["square_dim.toml", "lawnmower_bright.toml", "manual_clear.toml"] {
        let (bytes, profile) = render(name, None);
        let (a, _) = accuracy(name, &bytes, profile, true);
        assert_accurate(name, &a);
    }
}

/// Another lab's overhead camera: a fisheye (ROS `equidistant`) mounted low.
/// The calibration comes from the recording's camera_info; the floor is met.
#[test]
fn a_fisheye_overhead_camera_meets_the_pose_accuracy_floor() {
    let (bytes, profile) = render("fisheye_overhead.toml", None);
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let setup = Setup::read(&recording, &mut MemorySource(&bytes), profile.clone()).expect("setup");
    let camera = setup.overhead_camera.as_ref().expect("a camera");
    assert_eq!(camera.distortion.model_name(), "equidistant");
    assert_eq!(setup.overhead_camera_source, "camera_info topic");
    let (a, _) = accuracy("fisheye_overhead", &bytes, profile, false);
    assert_accurate("fisheye_overhead", &a);
}

#[test]
fn lost_patch_reflections_nan_imu_and_pressure_dropout_are_survived_and_counted() {
    let (bytes, profile) = render("manual_reflections.toml", None);
    let (a, replay) = accuracy("manual_reflections", &bytes, profile, false);
    let c = &replay.counts;
    assert!(c.patch_lost > 0, "the ROV leaves the view: {c:?}");
    assert!(c.frames_with_reflections > 0, "yellow reflections appear: {c:?}");
    assert!(c.depth_longest_gap_ms >= 1000, "a pressure dropout: {c:?}");
    let imu = replay.sensors.iter().find(|s| s.name == "imu0").expect("imu0");
    let nan = imu.parts.iter().map(|(_, p)| p.rejected_non_finite).sum::<u64>();
    assert!(nan >= 1, "the NaN IMU sample is counted: {imu:?}");
    // The filter kept going to the end of the recording.
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let last = replay.trajectory.last().expect("trajectory").stamp_secs;
    assert!(
        recording.end_nanos as f64 * 1e-9 - last < 0.5,
        "trajectory ends {last}, recording {}",
        recording.end_nanos
    );
    assert!(a.x.is_finite() && a.y.is_finite() && a.z < 0.05, "the estimate stays finite and depth stays right");
}

#[test]
fn seeking_to_random_times_and_resuming_gives_the_straight_run_bitwise() {
    // The 20 s render the litter half seeks in too (rendered once).
    let (bytes, _) = render("demo.toml", Some(20.0));
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let mut source = MemorySource(&bytes);
    let poses = |events: &[(u64, PipelineEvent)], from: u64| -> Vec<String> {
        events
            .iter()
            .filter(|(t, e)| {
                *t >= from
                    && matches!(e, PipelineEvent::Pose(_) | PipelineEvent::OverheadFix(_) | PipelineEvent::Depth(_))
            })
            .map(|(t, e)| format!("{t} {e:?}"))
            .collect()
    };
    let mut straight = Vec::new();
    let mut engine = ReplayEngine::new(
        &recording,
        Arc::new(Setup::read(&recording, &mut source, Profile::default()).expect("set-up")),
    );
    engine.run(&mut source, None, &mut |t, e| straight.push((t, e)));
    assert!(straight.iter().filter(|(_, e)| matches!(e, PipelineEvent::Pose(_))).count() > 100);

    // A fixed-seed xorshift picks the seek times.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let span = recording.end_nanos - recording.start_nanos;
    for i in 0..10 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let to = recording.start_nanos + x % span;
        engine.seek(&mut source, to);
        let mut resumed = Vec::new();
        engine.run(&mut source, None, &mut |t, e| resumed.push((t, e)));
        let want = poses(&straight, to);
        let got = poses(&resumed, to);
        assert!(!want.is_empty());
        assert_eq!(got.len(), want.len(), "seek {i} to {to}: {} events, straight run has {}", got.len(), want.len());
        assert!(got == want, "seek {i} to {to}: the resumed replay differs from the straight run");
    }
}

/// Each overhead frame is decoded and segmented once per replay: the
/// yaw-offset survey's segmentations are the replay's, a seek reuses them
/// (the test above: bitwise), and so does a session's re-run with other
/// filter settings. Reused, they change nothing; tampered with, they show
/// that they were read rather than made again.
#[test]
fn overhead_segmentations_are_made_once_and_reused_without_changing_the_replay() {
    use rovmap_core::pipeline::session::Session;
    let (bytes, _) = render("demo.toml", Some(20.0));
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let profile = Profile::default();
    assert_eq!(profile.imu.yaw_offset_deg, None, "the survey runs: the offset is left to the recording");
    let whole = replay_pose(&recording, &mut MemorySource(&bytes), profile.clone(), &mut |_, _| {}).expect("replay");
    assert!(whole.counts.overhead_frames > 100 && whole.counts.patch_found > 100, "{:?}", whole.counts);
    assert_eq!(whole.segmentation_cache.len() as u64, whole.counts.overhead_frames, "one segmentation a frame");
    assert_eq!(
        whole.work.overhead_frames_segmented, whole.counts.overhead_frames,
        "the survey and the replay segmented the frames {} times, not once each",
        whole.work.overhead_frames_segmented
    );

    // The replay's pass against one that segments every frame itself.
    let setup = Setup::read(&recording, &mut MemorySource(&bytes), profile.clone())
        .expect("set-up")
        .with_imu_yaw_offset(whole.yaw_offset.applied_deg);
    let alone =
        ReplayEngine::new(&recording, Arc::new(setup.clone())).replay_all(&mut MemorySource(&bytes), &mut |_, _| {});
    assert!(alone.trajectory == whole.trajectory, "reusing the survey's segmentations moved the trajectory");
    assert_eq!(alone.fixes, whole.fixes);
    assert_eq!(alone.segmentations, whole.segmentations);
    assert_eq!(alone.counts, whole.counts);

    // Cached frames are not segmented again: with the patch taken out of
    // each, every frame's patch is lost.
    let mut tampered = whole.segmentation_cache.clone();
    for frame in tampered.values_mut() {
        frame.segmentation.largest = None;
    }
    let mut engine = ReplayEngine::new(&recording, Arc::new(setup));
    engine.reuse_segmentations(tampered);
    let blind = engine.replay_all(&mut MemorySource(&bytes), &mut |_, _| {});
    assert_eq!(blind.counts.patch_lost, blind.counts.overhead_frames, "{:?}", blind.counts);

    // A session's re-run with another fix noise (the segmentations reused)
    // replays as a fresh session with that profile.
    let mut noisier = profile.clone();
    noisier.overhead_fix.std_x_m *= 3.0;
    noisier.overhead_fix.std_y_m *= 3.0;
    let mut session = Session::open(MemorySource(&bytes), &mut |_, _| {}).expect("session");
    session.set_profile(profile).expect("set-up");
    session.process(&mut |_, _| {}).expect("first run");
    session.set_profile(noisier.clone()).expect("set-up");
    let rerun = session.process(&mut |_, _| {}).expect("re-run");
    assert_eq!(rerun.work.overhead_frames_segmented, 0, "the re-run segmented frames again");
    let rerun = rerun.trajectory.clone();
    let mut fresh = Session::open(MemorySource(&bytes), &mut |_, _| {}).expect("session");
    fresh.set_profile(noisier.clone()).expect("set-up");
    let fresh = &fresh.process(&mut |_, _| {}).expect("fresh run").trajectory;
    assert!(rerun != whole.trajectory, "the fix noise did not change the replay");
    assert!(&rerun == fresh, "the re-run reusing segmentations differs from a fresh replay");

    // Handed to a new session over the same recording (the page's reload).
    let shared = session.segmentations().expect("segmentations after a replay");
    assert_eq!(shared.frames.len() as u64, whole.counts.overhead_frames);
    let mut later = Session::open(MemorySource(&bytes), &mut |_, _| {}).expect("session");
    later.set_profile(noisier).expect("set-up");
    later.add_segmentations(shared);
    let later = later.process(&mut |_, _| {}).expect("later run");
    assert_eq!(later.work.overhead_frames_segmented, 0, "the handed-over segmentations were not used");
    assert!(&later.trajectory == fresh, "the handed-over segmentations changed the replay");
}

#[test]
fn depth_can_come_from_the_z_of_a_pose_topic_instead_of_pressure() {
    // The ground-truth pose topic stands in for a depth source (as a DVL or a
    // mocap z would): the filter's z then follows it.
    let (bytes, mut profile) = render("square_dim.toml", Some(20.0));
    profile.topics.pressure = Some("/ground_truth/pose".into());
    let recording = Recording::open(&mut MemorySource(&bytes), &mut |_, _| {}).expect("open");
    let replay = replay_pose(&recording, &mut MemorySource(&bytes), profile, &mut |_, _| {}).expect("replay");
    assert!(replay.counts.depth_used > 100, "{:?}", replay.counts);
    assert!(replay.depths.iter().all(|d| d.pressure_pa.is_nan()));
    let r = pose_rmse(&replay.trajectory, &replay.ground_truth, 2.0);
    assert!(r.samples > 100 && r.z_m < 0.005, "z RMSE {} m over {} samples", r.z_m, r.samples);
}
