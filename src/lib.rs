//! EagerMOT: 3D multi-object tracking by fusing camera 2D detections with LiDAR 3D boxes
//! (Kim, Ošep, Leal-Taixé, ICRA 2021), as a library.

pub mod assignment;
pub mod error;
pub mod eval;
pub mod geometry;
pub mod kitti;

pub use error::{Error, ParseError, Result};
