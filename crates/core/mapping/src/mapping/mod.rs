//! Litter mapping: detections in the ROV camera projected to the pool floor
//! and turned into a map of objects.

pub mod litter_map;
pub mod projection;
pub mod triangulation;

pub use litter_map::{FloorObservation, FusionParams, MapItem, MapObject, NearestRuleMap, TrackFusionMap};
pub use projection::{project_to_plane, PlanePoint, RovCameraMount, UncertainPose};
