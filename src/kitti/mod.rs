//! KITTI tracking: file formats and the adapter between KITTI's frames and the tracker's.

pub mod label;
