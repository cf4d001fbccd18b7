//! EagerMOT: 3D multi-object tracking by fusing camera 2D detections with LiDAR 3D boxes
//! (Kim, Ošep, Leal-Taixé, ICRA 2021), as a library.

pub mod assignment;
pub mod association;
pub mod config;
pub mod detection;
pub mod error;
pub mod eval;
pub mod fusion;
pub mod geometry;
pub mod kalman;
pub mod kitti;
pub mod net;
pub mod offline;
pub mod rig;
pub mod sim;
pub mod sync;
pub mod tracker;
pub mod wire;

pub use error::{Error, ParseError, Result};
