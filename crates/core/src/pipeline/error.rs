//! Why a replay could not start: the recording and the profile do not fit.

/// Problems that stop a replay before it starts.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The profile cannot be used.
    #[error("{0}")]
    Profile(String),
    /// No topic can feed any stage of the pipeline.
    #[error("the recording has no topic the pipeline can use (no overhead camera, IMU or pressure topic); it has: {present}")]
    NoUsableTopic {
        /// Topics and types present.
        present: String,
    },
    /// The profile names a topic the recording does not have.
    #[error("the profile's `topics.{role}` is `{topic}`, which is not in the recording{}", closest_suffix(.closest))]
    MissingTopic {
        /// The role's key in `[topics]`.
        role: &'static str,
        /// The topic the profile names.
        topic: String,
        /// Recorded topics with close names.
        closest: Vec<String>,
    },
    /// None of the configured sensor topics is in the recording.
    #[error("none of the configured sensor topics is in the recording: {wanted} (it has: {present})")]
    NoSensorTopic {
        /// Topics the configuration names.
        wanted: String,
        /// Topics the recording has.
        present: String,
    },
}

/// "; closest recorded: `a`, `b`" for an error message, or nothing.
fn closest_suffix(closest: &[String]) -> String {
    if closest.is_empty() {
        String::new()
    } else {
        format!("; closest recorded: {}", closest.join(", "))
    }
}
