//! The whole pipeline end to end on simulator recordings with ground truth,
//! in one test binary so that its tests share their replays: the pose half
//! (`pose_pipeline.rs`) and the litter half (`litter_pipeline.rs`) assert on
//! the same replay of a scenario (`common::replayed`), which runs once per
//! binary however many tests ask for it.

mod common;
#[path = "litter_pipeline.rs"]
mod litter_pipeline;
#[path = "pose_pipeline.rs"]
mod pose_pipeline;
