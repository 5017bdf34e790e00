//! The set-up of a replay, resolved once per profile: which topic plays which
//! role, the calibrations and camera poses (and where each came from), the
//! static transforms, the EKF configuration pointed at the engine's inputs.
//!
//! Two steps, like a command line's raw and resolved arguments: what the
//! recording says regardless of the profile ([`RecordingStatics`], read once
//! per recording) and the profile applied to it ([`Setup::resolve`], pure).

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Vector3};

use super::channels::ChannelDecoders;
use super::ekf_replay::TF_STATIC_TOPIC;
use super::error::PipelineError;
use super::input_binding::bind_inputs;
use super::profile::{
    lab_overhead_calibration, lab_overhead_pose, lab_rov_calibration, Profile, TopicRoles, DEPTH_TOPIC,
    LAB_EKF_PARAMETERS, OVERHEAD_FIX_TOPIC,
};
use super::roles::assign_roles;
use crate::camera::{Calibration, FlatInterface, PinholeCamera};
use crate::ekf::config::{EkfConfig, SensorKind};
use crate::mapping::RovCameraMount;
use crate::msgs::{ros_type_of, CameraInfo, RosMessage, TfMessage};
use crate::recording::{ByteSource, MessageFilter, Recording};
use crate::tf::TransformBuffer;

/// What a recording says that does not depend on the profile: its static
/// transforms and the first calibration on each `camera_info` topic.
#[derive(Clone, Debug, Default)]
pub struct RecordingStatics {
    /// Every `/tf_static` message (latched: a node sees them whenever it starts).
    pub static_transforms: Vec<TfMessage>,
    /// Problems with `/tf_static`.
    pub tf_warnings: Vec<String>,
    /// By topic: the calibration of its first message (or why it is
    /// unusable), and problems met reading it.
    pub camera_infos: BTreeMap<String, CameraInfoRead>,
}

/// The first message of one `camera_info` topic.
#[derive(Clone, Debug, Default)]
pub struct CameraInfoRead {
    /// The calibration, why it is unusable, or `None` when no message could be read.
    pub camera: Option<Result<Calibration, String>>,
    /// Problems met reading the topic.
    pub warnings: Vec<String>,
}

impl RecordingStatics {
    /// Reads every `/tf_static` message and the first message of each
    /// `sensor_msgs/CameraInfo` topic (reading such a topic to the end would
    /// inflate every chunk).
    pub fn read(recording: &Recording, source: &mut dyn ByteSource, decoders: &mut ChannelDecoders) -> Self {
        let mut statics = RecordingStatics::default();
        let mut read_warnings = Vec::new();
        for m in decoders.read(recording, source, MessageFilter::topics([TF_STATIC_TOPIC]), &mut read_warnings) {
            match TfMessage::from_value(&m.value) {
                Ok(tf) => statics.static_transforms.push(tf),
                Err(e) => statics.tf_warnings.push(format!("{TF_STATIC_TOPIC}: {e}")),
            }
        }
        statics.tf_warnings.extend(read_warnings);
        let info_topics: Vec<String> = recording
            .channels
            .values()
            .filter(|c| ros_type_of(&c.schema_name) == CameraInfo::TYPE_NAME)
            .map(|c| c.topic.clone())
            .collect();
        for topic in info_topics {
            let mut read = CameraInfoRead::default();
            let first =
                decoders.read(recording, source, MessageFilter::topics([topic.clone()]), &mut read.warnings).next();
            read.camera = first.map(|m| {
                CameraInfo::from_value(&m.value).map_err(|e| e.to_string()).and_then(|info| {
                    PinholeCamera::from_camera_info(info.width, info.height, &info.k, &info.distortion_model, &info.d)
                        .map(|camera| Calibration::with_rectification(camera, &info.r, &info.p))
                        .map_err(|e| e.to_string())
                })
            });
            statics.camera_infos.insert(topic, read);
        }
        statics
    }
}

/// The recording- and profile-dependent set-up, resolved once.
#[derive(Clone, Debug)]
pub struct Setup {
    /// The profile it was resolved from.
    pub profile: Profile,
    /// Topic per role.
    pub roles: TopicRoles,
    /// The overhead camera calibration in use (and where it came from).
    pub overhead_camera: Option<PinholeCamera>,
    /// Where the calibration came from.
    pub overhead_camera_source: &'static str,
    /// `world_from_camera` of the overhead camera (optical frame).
    pub world_from_overhead: Isometry3<f64>,
    /// Where the camera pose came from.
    pub overhead_pose_source: &'static str,
    /// The water surface, when refraction is on.
    pub interface: Option<FlatInterface>,
    /// The pressure sensor's position in base_link, metres.
    pub pressure_sensor_in_base: Vector3<f64>,
    /// The EKF configuration, inputs pointed at the engine's topics.
    pub ekf: EkfConfig,
    /// Static transforms.
    pub transforms: TransformBuffer,
    /// The `/tf_static` messages the filter node is given.
    pub static_transforms: Vec<TfMessage>,
    /// The ROV camera's calibration: the profile's, else the camera_info
    /// topic's, else the lab's.
    pub rov_camera: PinholeCamera,
    /// Where it came from.
    pub rov_camera_source: &'static str,
    /// The ROV camera's mount (from /tf_static, else the lab's).
    pub rov_camera_mount: RovCameraMount,
    /// Where the mount came from.
    pub rov_camera_mount_source: &'static str,
    /// The IMU's yaw offset the engine applies, degrees: the profile's, or
    /// one estimated from the recording ([`Setup::with_imu_yaw_offset`]),
    /// else 0.
    pub imu_yaw_offset_deg: f64,
    /// Problems found while setting up.
    pub warnings: Vec<String>,
}

/// A camera's calibration: the profile's, else its camera_info topic's,
/// else the lab's (`lab`: the camera's name, the lab camera's name, its
/// calibration), with where it came from; a missing camera_info is said when
/// `warn_if_missing`.
fn choose_camera(
    profile: Option<&PinholeCamera>,
    from_topic: Option<Result<PinholeCamera, String>>,
    (camera, lab_camera, lab): (&str, &str, fn() -> PinholeCamera),
    warn_if_missing: bool,
    warnings: &mut Vec<String>,
) -> (PinholeCamera, &'static str) {
    match (profile, from_topic) {
        (Some(c), _) => (c.clone(), "profile"),
        (None, Some(Ok(c))) => (c, "camera_info topic"),
        (None, Some(Err(e))) => {
            warnings.push(format!("{camera} camera_info unusable ({e}); using the lab's {lab_camera} calibration"));
            (lab(), "lab default (camera_info unusable)")
        }
        (None, None) => {
            if warn_if_missing {
                warnings.push(format!("no {camera} camera_info: using the lab's {lab_camera} calibration"));
            }
            (lab(), "lab default")
        }
    }
}

/// Builds the EKF configuration: the profile's parameters, with the inputs
/// bound to the engine's stages ([`bind_inputs`]); returns what was bound.
fn ekf_config(
    profile: &Profile,
    roles: &TopicRoles,
    recorded: &[&str],
) -> Result<(EkfConfig, Vec<String>), PipelineError> {
    let mut config =
        profile.ekf_config("ekf_parameters").map_err(|e| PipelineError::Profile(format!("ekf_parameters: {e}")))?;
    config.world_frame = profile.frames.world.clone();
    config.base_link_frame = profile.frames.base_link.clone();
    let own_configuration = profile.ekf_parameters != LAB_EKF_PARAMETERS;
    let bindings = bind_inputs(&mut config, &profile.ekf_inputs, roles.imu.as_deref(), recorded, own_configuration);
    Ok((config, bindings))
}

impl Setup {
    /// This set-up with the engine applying `offset_deg` as the IMU's yaw
    /// offset (an estimate from the recording).
    pub fn with_imu_yaw_offset(&self, offset_deg: f64) -> Setup {
        Setup { imu_yaw_offset_deg: offset_deg, ..self.clone() }
    }

    /// Reads the recording's statics and resolves `profile` against them: for a
    /// single replay. A caller that changes the profile keeps the statics
    /// and calls [`resolve`](Self::resolve).
    pub fn read(recording: &Recording, source: &mut dyn ByteSource, profile: Profile) -> Result<Setup, PipelineError> {
        let statics = RecordingStatics::read(recording, source, &mut ChannelDecoders::new(recording));
        Setup::resolve(profile, recording, &statics)
    }

    /// Applies `profile` to what the recording says: assigns topics, picks
    /// each calibration and pose (profile, else the recording, else the
    /// lab's), builds the filter's configuration. Reads nothing.
    pub fn resolve(
        profile: Profile,
        recording: &Recording,
        statics: &RecordingStatics,
    ) -> Result<Setup, PipelineError> {
        check_named_topics(&profile.topics, recording)?;
        let roles = assign_roles(recording, &profile.topics);
        let mut warnings = Vec::new();
        if roles.overhead_image.is_none() && roles.imu.is_none() && roles.pressure.is_none() {
            return Err(PipelineError::NoUsableTopic {
                present: recording
                    .channels
                    .values()
                    .map(|c| format!("{} ({})", c.topic, c.schema_name))
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        for (role, topic) in
            [("overhead camera", &roles.overhead_image), ("IMU", &roles.imu), ("pressure", &roles.pressure)]
        {
            if topic.is_none() {
                warnings.push(format!("no {role} topic: the pose is estimated without it"));
            }
        }
        let recorded: Vec<&str> = recording.channels.values().map(|c| c.topic.as_str()).collect();
        let (mut ekf, bindings) = ekf_config(&profile, &roles, &recorded)?;
        warnings.extend(bindings.into_iter().map(|b| format!("ekf_parameters: {b}")));
        // A launch file's static transforms (the lab's transform tree), then
        // the recording's, which win where both give a frame.
        let mut transforms = TransformBuffer::new();
        warnings.extend(transforms.add_static(&TfMessage { transforms: ekf.static_transforms.clone() }));
        for tf in &statics.static_transforms {
            warnings.extend(transforms.add_static(tf));
        }
        warnings.extend(statics.tf_warnings.iter().cloned());
        // A camera_info topic describes its image topic's pixels: raw ones by
        // K and D, rectified ones by P.
        let mut from_topic = |info: &Option<String>, image: &Option<String>| {
            let read = info.as_ref().and_then(|t| statics.camera_infos.get(t))?;
            warnings.extend(read.warnings.iter().cloned());
            let image = image.as_deref().unwrap_or("");
            read.camera.clone().map(|c| c.and_then(|c| c.camera_for_image_topic(image)))
        };
        let overhead_info = from_topic(&roles.overhead_camera_info, &roles.overhead_image);
        let rov_info = from_topic(&roles.rov_camera_info, &roles.rov_image);

        let overhead_expected = roles.overhead_image.is_some();
        let (overhead_camera, overhead_camera_source) = choose_camera(
            profile.overhead_camera.calibration.as_ref(),
            overhead_info,
            ("overhead", "GoPro", lab_overhead_calibration),
            overhead_expected,
            &mut warnings,
        );
        let overhead_camera = Some(overhead_camera);
        let (rov_camera, rov_camera_source) = choose_camera(
            profile.rov_camera.calibration.as_ref(),
            rov_info,
            ("ROV", "ROV camera", lab_rov_calibration),
            false,
            &mut warnings,
        );
        let frames = &profile.frames;
        let (world_from_overhead, overhead_pose_source) = match profile.overhead_camera.pose {
            Some(p) => (p.to_isometry(), "profile"),
            None => match transforms.lookup(&frames.world, &frames.overhead_camera) {
                Ok(t) => (t, "/tf_static"),
                Err(_) => (lab_overhead_pose().to_isometry(), "lab default (0, 0, 1.2) m looking down"),
            },
        };
        let pressure_sensor_in_base = transforms
            .lookup(&frames.base_link, &frames.pressure_sensor)
            .map(|t| t.translation.vector)
            .unwrap_or_else(|_| Vector3::zeros());
        let interface = profile.overhead_camera.refraction.then_some(FlatInterface {
            surface_z: profile.overhead_camera.water_surface_z_m,
            refractive_index: profile.overhead_camera.refractive_index,
        });
        // The inputs the engine does not feed itself (a DVL's odometry, say)
        // are found by ROS's name rules.
        let mut others = ekf.clone();
        others.sensors.retain(|s| s.kind != SensorKind::Imu && s.topic != OVERHEAD_FIX_TOPIC && s.topic != DEPTH_TOPIC);
        warnings.extend(others.resolve_topics(recorded.iter().copied()));
        for sensor in &mut ekf.sensors {
            if let Some(resolved) = others.sensors.iter().find(|o| o.name == sensor.name) {
                sensor.topic = resolved.topic.clone();
            }
        }
        warnings.extend(ekf.warnings.iter().map(|w| format!("ekf_parameters: {w}")));
        let (rov_camera_mount, rov_camera_mount_source) = match (
            transforms.lookup(&frames.base_link, &frames.rov_camera_link),
            transforms.lookup(&frames.rov_camera_link, &frames.rov_camera_optical),
        ) {
            (Ok(base_from_link), Ok(link_from_optical)) => {
                (RovCameraMount { base_from_link, link_from_optical }, "/tf_static")
            }
            _ => (RovCameraMount::lab(), "lab default (0.017, 0.003, 0) m"),
        };
        Ok(Setup {
            imu_yaw_offset_deg: profile.imu.yaw_offset_deg.unwrap_or(0.0),
            rov_camera,
            rov_camera_source,
            profile,
            roles,
            overhead_camera,
            overhead_camera_source,
            world_from_overhead,
            overhead_pose_source,
            interface,
            pressure_sensor_in_base,
            ekf,
            transforms,
            static_transforms: statics.static_transforms.clone(),
            rov_camera_mount,
            rov_camera_mount_source,
            warnings,
        })
    }

    /// The plane litter labels are clicked on: an item's visible centre, half
    /// its height above the floor (the point the mapping projects box centres to).
    pub fn label_plane_z(&self) -> f64 {
        self.profile.mapping.floor_z_m + self.profile.mapping.object_height_m
    }
}

/// A topic the profile names must be in the recording: falling back to
/// another one silently would replay the wrong sensor (or none).
fn check_named_topics(topics: &TopicRoles, recording: &Recording) -> Result<(), PipelineError> {
    let named = [
        ("overhead_image", &topics.overhead_image),
        ("overhead_camera_info", &topics.overhead_camera_info),
        ("imu", &topics.imu),
        ("pressure", &topics.pressure),
        ("rov_image", &topics.rov_image),
        ("rov_camera_info", &topics.rov_camera_info),
        ("tilt", &topics.tilt),
        ("ground_truth", &topics.ground_truth),
    ];
    for (role, topic) in named {
        let Some(topic) = topic else { continue };
        if recording.channel_by_topic(topic).is_none() {
            let recorded = recording.channels.values().map(|c| c.topic.as_str());
            let closest = crate::ros_names::closest_names(topic, recorded);
            return Err(PipelineError::MissingTopic { role, topic: topic.clone(), closest });
        }
    }
    Ok(())
}
