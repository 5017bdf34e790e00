//! How good the results are, against ground truth: the ROV's pose
//! ([`pose`]) and the litter map ([`litter_map`]).

pub mod litter_boxes;
pub mod litter_map;
pub mod pose;

pub use litter_map::{evaluate_map, GroundTruthItem, MapEvaluation, MappedItem};
pub use pose::{
    ape_nearest_stamp, checkpoint_rmse, interpolate, pose_rmse, Checkpoint, CheckpointRmse, NearestStampApe, PoseRmse,
    PoseSample, EVO_MAX_DIFF_SECS,
};
