//! A transform buffer for the static frame tree (`/tf_static`), answering
//! chain look-ups the way tf2's `lookupTransform(target, source)` does.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3};

use crate::msgs::{TfMessage, TransformStamped};

/// A look-up the buffer cannot answer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TfError {
    /// A frame never appeared in any transform.
    #[error("no transform from `{source_frame}` to `{target}`: frame `{frame}` is not in the static transform tree (known frames: {known})")]
    UnknownFrame {
        /// The frame that is missing.
        frame: String,
        /// Target frame of the look-up.
        target: String,
        /// Source frame of the look-up.
        source_frame: String,
        /// The frames the tree has, or a hint when it is empty.
        known: String,
    },
    /// Both frames are known but in separate trees.
    #[error("frames `{target}` and `{source_frame}` are not connected by any chain of static transforms")]
    NotConnected {
        /// Target frame.
        target: String,
        /// Source frame.
        source_frame: String,
    },
}

/// Static transforms: each child frame with its parent and `parent_from_child`.
#[derive(Clone, Debug, Default)]
pub struct TransformBuffer {
    parent_of: HashMap<String, (String, Isometry3<f64>)>,
}

/// tf2 ignores a leading slash in frame ids (a ROS 1 habit).
fn frame(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// `parent_from_child` of a transform message; `None` if any number is not finite.
pub fn isometry_of(t: &TransformStamped) -> Option<Isometry3<f64>> {
    let v = t.transform.translation;
    let rotation = t.transform.rotation.to_na()?;
    v.is_finite().then(|| Isometry3::from_parts(Translation3::new(v.x, v.y, v.z), rotation))
}

impl TransformBuffer {
    /// An empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds every transform of a `/tf_static` message. Returns one warning per
    /// transform that was skipped (non-finite numbers or a frame that is its own parent).
    pub fn add_static(&mut self, message: &TfMessage) -> Vec<String> {
        let mut warnings = Vec::new();
        for t in &message.transforms {
            let (parent, child) = (frame(&t.header.frame_id), frame(&t.child_frame_id));
            match isometry_of(t) {
                Some(_) if parent == child => {
                    warnings.push(format!("transform `{parent}` -> `{child}`: a frame cannot be its own parent"))
                }
                Some(iso) => self.insert(parent, child, iso),
                None => warnings.push(format!("transform `{parent}` -> `{child}`: not finite, skipped")),
            }
        }
        warnings
    }

    /// Sets the pose of `child` in `parent`.
    pub fn insert(&mut self, parent: &str, child: &str, parent_from_child: Isometry3<f64>) {
        self.parent_of.insert(frame(child).to_string(), (frame(parent).to_string(), parent_from_child));
    }

    /// Whether `name` appears in the tree.
    pub fn knows(&self, name: &str) -> bool {
        let name = frame(name);
        self.parent_of.contains_key(name) || self.parent_of.values().any(|(p, _)| p == name)
    }

    /// The chain from `name` up to its root: (frame, root_from_frame) pairs, `name` first.
    fn to_root(&self, name: &str) -> Vec<(String, Isometry3<f64>)> {
        let mut chain = vec![(name.to_string(), Isometry3::identity())];
        let mut current = name;
        // The length cap guards against cycles in a malformed tree.
        while let Some((parent, parent_from_child)) = self.parent_of.get(current) {
            if chain.len() > self.parent_of.len() {
                break;
            }
            for (_, root_from_frame) in chain.iter_mut() {
                *root_from_frame = parent_from_child * *root_from_frame;
            }
            chain.push((parent.clone(), Isometry3::identity()));
            current = parent;
        }
        chain
    }

    /// `target_from_source`: maps points expressed in `source` into `target`.
    pub fn lookup(&self, target: &str, source: &str) -> Result<Isometry3<f64>, TfError> {
        let (target, source) = (frame(target), frame(source));
        if target == source {
            return Ok(Isometry3::identity());
        }
        // The source is named first: it is usually the sensor's frame, the one
        // a user forgot to publish.
        for name in [source, target] {
            if !self.knows(name) {
                let mut known: Vec<&str> =
                    self.parent_of.iter().flat_map(|(c, (p, _))| [c.as_str(), p.as_str()]).collect();
                known.sort_unstable();
                known.dedup();
                let known =
                    if known.is_empty() { "none: no /tf_static was received".to_string() } else { known.join(", ") };
                return Err(TfError::UnknownFrame {
                    frame: name.to_string(),
                    target: target.to_string(),
                    source_frame: source.to_string(),
                    known,
                });
            }
        }
        // Chain entries hold root_from_frame; re-express source and target
        // against their first common ancestor.
        let source_chain = self.to_root(source);
        let target_chain = self.to_root(target);
        for (si, (ancestor, _)) in source_chain.iter().enumerate() {
            if let Some(ti) = target_chain.iter().position(|(f, _)| f == ancestor) {
                let root_from_ancestor_s = source_chain[si].1;
                let root_from_ancestor_t = target_chain[ti].1;
                let ancestor_from_source = root_from_ancestor_s.inverse() * source_chain[0].1;
                let ancestor_from_target = root_from_ancestor_t.inverse() * target_chain[0].1;
                return Ok(ancestor_from_target.inverse() * ancestor_from_source);
            }
        }
        Err(TfError::NotConnected { target: target.to_string(), source_frame: source.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, Quaternion, Transform, Vector3};
    use nalgebra::{Point3, UnitQuaternion};

    fn stamped(parent: &str, child: &str, xyz: [f64; 3], rpy: [f64; 3]) -> TransformStamped {
        let q = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        TransformStamped {
            header: Header { frame_id: parent.into(), ..Default::default() },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x: xyz[0], y: xyz[1], z: xyz[2] },
                rotation: Quaternion::from_na(&q),
            },
        }
    }

    #[test]
    fn chains_compose_through_the_common_ancestor() {
        use std::f64::consts::FRAC_PI_2;
        let mut tf = TransformBuffer::new();
        let warnings = tf.add_static(&TfMessage {
            transforms: vec![
                stamped("base_link", "imu_link", [0.0, -0.3, 0.52], [-FRAC_PI_2, 0.0, FRAC_PI_2]),
                stamped("base_link", "camera", [0.017, 0.003, 0.0], [0.0, 0.0, 0.0]),
                stamped("/camera", "camera_optical", [0.0, 0.0, 0.0], [-FRAC_PI_2, 0.0, -FRAC_PI_2]),
            ],
        });
        assert!(warnings.is_empty());
        // A point 1 m ahead of the optical frame (its +z) is 1 m ahead of the body (+x).
        let base_from_optical = tf.lookup("base_link", "camera_optical").expect("chain");
        let p = base_from_optical * Point3::new(0.0, 0.0, 1.0);
        assert!((p - Point3::new(1.017, 0.003, 0.0)).norm() < 1e-12, "{p}");
        // Sibling to sibling, and the inverse look-up.
        let imu_from_optical = tf.lookup("imu_link", "camera_optical").expect("siblings");
        let optical_from_imu = tf.lookup("camera_optical", "/imu_link").expect("inverse");
        assert!((imu_from_optical * optical_from_imu).to_homogeneous().relative_eq(
            &nalgebra::Matrix4::identity(),
            1e-12,
            1e-12
        ));
        let q = tf.lookup("base_link", "imu_link").expect("direct");
        let direct = q * Point3::new(1.0, 0.0, 0.0);
        // imu x axis after roll -90 then yaw 90 points along base +y.
        assert!((direct - Point3::new(0.0, 0.7, 0.52)).norm() < 1e-12, "{direct}");
    }

    #[test]
    fn unknown_and_disconnected_frames_are_named() {
        let mut tf = TransformBuffer::new();
        tf.add_static(&TfMessage {
            transforms: vec![stamped("a", "b", [1.0, 0.0, 0.0], [0.0; 3]), stamped("c", "d", [0.0; 3], [0.0; 3])],
        });
        let e = tf.lookup("a", "zz").unwrap_err().to_string();
        assert!(e.contains("`zz`") && e.contains("a, b, c, d"), "{e}");
        let e = tf.lookup("b", "d").unwrap_err();
        assert!(matches!(e, TfError::NotConnected { .. }), "{e}");
        let mut bad = stamped("a", "x", [f64::NAN, 0.0, 0.0], [0.0; 3]);
        assert_eq!(tf.add_static(&TfMessage { transforms: vec![bad.clone()] }).len(), 1);
        bad.child_frame_id = "a".into();
        bad.transform.translation.x = 0.0;
        assert_eq!(tf.add_static(&TfMessage { transforms: vec![bad] }).len(), 1);
    }
}
