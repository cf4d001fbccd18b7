//! nuScenes: the dataset's tables, its classes, and its submission formats
//! (docs/nuscenes.md).

pub mod class;
pub mod det2d;
pub mod frames;
pub mod reader;
pub mod splits;
pub mod submission;
pub mod tables;
pub mod writer;

pub use class::NuClass;
pub use reader::{
    CameraChannel, NuAnnotation, NuCamera, NuLidar, NuSample, NuScene, NuScenes, Pose,
    read_nuscenes,
};
