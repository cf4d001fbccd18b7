//! nuScenes: the dataset's tables, its classes, and its submission formats
//! (docs/nuscenes.md).

pub mod class;
pub mod reader;
pub mod submission;
pub mod tables;

pub use class::NuClass;
pub use reader::{
    CameraChannel, NuAnnotation, NuCamera, NuLidar, NuSample, NuScene, NuScenes, Pose,
    read_nuscenes,
};
