//! Where ground-truth litter appears in the ROV camera: each item's 3D box
//! (from the simulator's ground truth) projected through the camera at the
//! true pose. Identity switches of the tracker are counted against these.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::camera::PinholeCamera;

/// A ground-truth item with its extent: an oriented box lying on the floor.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct LitterBox3d {
    /// Item id.
    #[serde(deserialize_with = "id_as_string")]
    pub id: String,
    /// Centre of its box in the world, metres.
    pub x: f64,
    /// Centre, metres.
    pub y: f64,
    /// Centre, metres.
    pub z: f64,
    /// Yaw of its long axis from world x, radians.
    pub yaw: f64,
    /// Extent along its long axis, metres.
    pub length: f64,
    /// Extent across, metres.
    pub width: f64,
    /// Height, metres.
    pub height: f64,
}

fn id_as_string<'de, D: serde::Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    Ok(match serde_json::Value::deserialize(d)? {
        serde_json::Value::String(s) => s,
        other => other.to_string(),
    })
}

/// Reads the simulator's `litter` JSON list; `None` if it lacks extents.
pub fn litter_boxes_from_json(text: &str) -> Option<Vec<LitterBox3d>> {
    serde_json::from_str(text).ok()
}

/// The items' extents from the recording's ground-truth metadata, if it has
/// them (the simulator writes them).
pub fn litter_boxes_from_metadata(metadata: &[crate::recording::MetadataRecord]) -> Option<Vec<LitterBox3d>> {
    super::litter_map::recorded_litter_json(metadata).and_then(litter_boxes_from_json)
}

impl LitterBox3d {
    fn corners(&self) -> [Point3<f64>; 8] {
        let rotation = UnitQuaternion::from_euler_angles(0.0, 0.0, self.yaw);
        let centre = Vector3::new(self.x, self.y, self.z);
        let half = Vector3::new(self.length, self.width, self.height) / 2.0;
        let mut out = [Point3::origin(); 8];
        for (k, corner) in out.iter_mut().enumerate() {
            let sign = |bit: usize| if k >> bit & 1 == 1 { 1.0 } else { -1.0 };
            *corner =
                Point3::from(centre + rotation * Vector3::new(sign(0) * half.x, sign(1) * half.y, sign(2) * half.z));
        }
        out
    }
}

/// The image box `[x_min, y_min, x_max, y_max]` (pixel edges) of each item
/// whose projected box lies at least `min_inside` (by area) inside the image,
/// all corners in front of the camera. Occlusion is not modelled.
pub fn project_litter_boxes(
    camera: &PinholeCamera,
    world_from_camera: &Isometry3<f64>,
    items: &[LitterBox3d],
    min_inside: f64,
) -> Vec<(String, [f64; 4])> {
    let (w, h) = (camera.width as f64, camera.height as f64);
    items
        .iter()
        .filter_map(|item| {
            let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
            for corner in item.corners() {
                let p = world_from_camera.inverse_transform_point(&corner);
                if p.z <= 0.05 {
                    return None;
                }
                let px = camera.project(p)?;
                // Pixel centres are integers; edges half a pixel out.
                b = [b[0].min(px.x + 0.5), b[1].min(px.y + 0.5), b[2].max(px.x + 0.5), b[3].max(px.y + 0.5)];
            }
            let full = (b[2] - b[0]) * (b[3] - b[1]);
            let clipped = [b[0].max(0.0), b[1].max(0.0), b[2].min(w), b[3].min(h)];
            let inside = (clipped[2] - clipped[0]).max(0.0) * (clipped[3] - clipped[1]).max(0.0);
            (full > 0.0 && inside / full >= min_inside).then(|| (item.id.clone(), clipped))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_item_ahead_projects_inside_and_one_behind_does_not() {
        let camera = PinholeCamera {
            width: 640,
            height: 360,
            fx: 358.0,
            fy: 357.0,
            cx: 319.5,
            cy: 179.5,
            distortion: Default::default(),
        };
        // Camera at the origin looking along world x (optical z), image x = -y.
        let world_from_camera =
            Isometry3::from_parts(nalgebra::Translation3::identity(), crate::mapping::projection::optical_rotation());
        let item = |id: &str, x: f64| LitterBox3d {
            id: id.into(),
            x,
            y: 0.0,
            z: 0.0,
            yaw: 0.0,
            length: 0.2,
            width: 0.1,
            height: 0.1,
        };
        let boxes = project_litter_boxes(&camera, &world_from_camera, &[item("ahead", 1.0), item("behind", -1.0)], 0.5);
        assert_eq!(boxes.len(), 1);
        let (id, b) = &boxes[0];
        assert_eq!(id, "ahead");
        // The near face (x = 0.9, half-width 0.05) spans 358 * 0.05 / 0.9 px each side of the centre.
        let half = 358.0 * 0.05 / 0.9;
        assert!((b[0] - (320.0 - half)).abs() < 1e-9 && (b[2] - (320.0 + half)).abs() < 1e-9, "{b:?}");
    }
}
