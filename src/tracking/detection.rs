//! Detections, the tracker's inputs.

use crate::tracking::geometry::{Box2D, Box3D};

/// A class of the tracker's configuration: the position of its name among the configured
/// classes (sorted by name). Resolved once from a name where data enters
/// ([`TrackerConfig::class_id`](crate::tracking::config::TrackerConfig::class_id)) and named
/// again where it leaves
/// ([`TrackerConfig::class_names`](crate::tracking::config::TrackerConfig::class_names));
/// inside, classes are compared and parameters looked up by it.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(transparent)]
pub struct ClassId(usize);

impl ClassId {
    /// The class at position `i` of the configured classes.
    pub const fn from_index(i: usize) -> Self {
        ClassId(i)
    }

    /// The position among the configured classes: the index into `class_names()`,
    /// `class_params()` and per-class settings.
    pub const fn index(self) -> usize {
        self.0
    }

    /// This class's entry of a per-class list, if the list has one.
    pub fn of<T>(self, per_class: &[T]) -> Option<&T> {
        per_class.get(self.0)
    }
}

/// A 3D detection (LiDAR or stereo), in the ego (REP-103) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection3D {
    pub bbox: Box3D,
    pub class: ClassId,
    pub score: f64,
    /// The object's velocity over the ground (vx, vy, m/s, ego axes) where the detector
    /// estimates one (nuScenes detectors do; KITTI's do not): a new track starts with it when
    /// `[kalman] detection_velocity_sigma` is set.
    pub velocity: Option<[f64; 2]>,
}

/// A 2D detection in one camera's image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection2D {
    pub bbox: Box2D,
    pub class: ClassId,
    pub score: f64,
    /// An optional segmentation mask (COCO RLE), carried through untouched.
    pub mask: Option<String>,
}

impl Detection2D {
    pub fn new(bbox: Box2D, class: ClassId, score: f64) -> Self {
        Self {
            bbox,
            class,
            score,
            mask: None,
        }
    }
}
