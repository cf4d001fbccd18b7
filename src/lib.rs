//! EagerMOT: 3D multi-object tracking by fusing camera 2D detections with LiDAR 3D boxes
//! (Kim, Ošep, Leal-Taixé, ICRA 2021), as a library. The layers, each using only those above
//! it in this list (docs/architecture.md):
//!
//! - [`error`]: typed errors; parse errors name their file and line.
//! - [`tracking`]: the tracking core — geometry, fusion, association, Kalman filter, tracker.
//! - [`dataset`]: KITTI and the simulator, read into the tracker's frames; results written.
//! - [`eval`]: the two KITTI evaluation protocols on tracking results.
//! - [`net`]: wire messages and codec, key expressions, synchronisation, the tracker service.
//! - [`app`]: offline runs, replays and the demo, on top of all the others.

pub mod app;
pub mod dataset;
pub mod error;
pub mod eval;
pub mod net;
pub mod tracking;

pub use error::{Error, ParseError, Result};
