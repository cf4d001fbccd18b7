//! Offline runs: a dataset on disk tracked frame by frame and evaluated, as `eagermot track` and
//! `eagermot eval` do.

pub mod cooperative;
pub mod kitti;
pub mod nuscenes;
pub mod sim;
