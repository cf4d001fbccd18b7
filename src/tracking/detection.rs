//! Detections, the tracker's inputs.

use crate::tracking::geometry::{Box2D, Box3D};

/// A 3D detection (LiDAR or stereo), in the ego (REP-103) frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection3D {
    pub bbox: Box3D,
    /// Class index (see [`crate::tracking::config::TrackerConfig::class_index`]).
    pub class: usize,
    pub score: f64,
}

/// A 2D detection in one camera's image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection2D {
    pub bbox: Box2D,
    pub class: usize,
    pub score: f64,
    /// An optional segmentation mask (COCO RLE), carried through untouched.
    pub mask: Option<String>,
}

impl Detection2D {
    pub fn new(bbox: Box2D, class: usize, score: f64) -> Self {
        Self {
            bbox,
            class,
            score,
            mask: None,
        }
    }
}
