//! The tracking core (docs/algorithm.md): boxes and cameras, fusion of 3D and 2D detections, the
//! two association stages, the Kalman filter, the track lifecycle and its configuration, and the geodesy of a shared
//! map frame. No
//! networking and no dataset formats: the same code runs offline and in the tracker node.

pub mod assignment;
pub mod association;
pub mod calibration;
pub mod confidence;
pub mod config;
pub mod detection;
pub mod fusion;
pub mod geodesy;
pub mod geometry;
pub mod kalman;
pub mod monocular;
pub mod remote;
pub mod rig;
pub mod tracker;
