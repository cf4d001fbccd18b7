//! Datasets: their files read into the tracker's frames (with the rig's cameras), and tracking
//! results written in their formats. KITTI tracking (`kitti`) and the project's simulator
//! (`sim`, which writes its scenes in KITTI's formats).

pub mod kitti;
pub mod sim;
