//! KITTI tracking: file formats and the adapter between KITTI's frames and the tracker's.

pub mod calib;
pub mod detections;
pub mod label;
pub mod oxts;
pub mod sequence;

pub use sequence::{
    Sequence, SequenceResult, Sources, load_sequence, split, track_sequence, write_results,
};
