//! KITTI tracking: file formats and the adapter between KITTI's frames and the tracker's.

pub mod calib;
pub mod calibration;
pub mod detections;
pub mod label;
pub mod oxts;
pub mod sequence;
pub mod split;

pub use sequence::{Sequence, SequenceResult, Sources, load_sequence, track_sequence};
pub use split::{TRAIN, VAL, split};
