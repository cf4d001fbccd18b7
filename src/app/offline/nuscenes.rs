//! Tracking nuScenes scenes offline, as `eagermot track nuscenes` does: the tables, a detection
//! submission (3D) and optionally a 2D file in; a tracking submission out, ready for
//! `eagermot eval nuscenes` or the devkit.

use crate::dataset::nuscenes::det2d::Det2dFile;
use crate::dataset::nuscenes::frames::{NuTrackScene, Unused, count_unknown_images};
use crate::dataset::nuscenes::submission::{DetectionBox, Meta, Submission, TrackingBox};
use crate::dataset::nuscenes::{NuScene, NuScenes};
use crate::dataset::track_scene;
use crate::error::{Error, Result};
use crate::tracking::config::TrackerConfig;
use std::collections::BTreeMap;
use std::time::Duration;

/// What a run did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NuTrackSummary {
    pub scenes: usize,
    /// Samples (key frames) tracked.
    pub frames: u64,
    /// Distinct track ids reported, summed over scenes.
    pub tracks: u64,
    /// Boxes in the submission.
    pub boxes: u64,
    pub updates_2d: u64,
    /// Seconds inside the tracker (reading and writing excluded).
    pub tracker_seconds: f64,
    pub frames_per_second: f64,
    /// Input the scenes could not use, counted.
    #[serde(skip)]
    pub unused: Unused,
}

/// The scenes named `names` of `ns`, in that order.
pub fn named_scenes<'a>(ns: &'a NuScenes, names: &[String]) -> Result<Vec<&'a NuScene>> {
    names
        .iter()
        .map(|n| {
            ns.scene(n)
                .ok_or_else(|| Error::Data(format!("no scene {n:?} in the tables")))
        })
        .collect()
}

/// Tracks each scene with a fresh tracker and gathers the tracking submission (every sample of
/// the scenes present). `det2d` is used only when the configuration uses 2D.
pub fn track_nuscenes(
    scenes: &[&NuScene],
    det3d: &Submission<DetectionBox>,
    det2d: Option<&Det2dFile>,
    cfg: &TrackerConfig,
) -> (Submission<TrackingBox>, NuTrackSummary) {
    let det2d = det2d.filter(|_| cfg.tracker.use_2d);
    let names = cfg.class_names();
    let mut sum = NuTrackSummary::default();
    if let Some(d) = det2d {
        sum.unused.boxes_2d_unknown_image = count_unknown_images(scenes, d);
    }
    let mut results = BTreeMap::new();
    let mut time = Duration::ZERO;
    for scene in scenes {
        let s = NuTrackScene::new(scene, det3d, det2d, &mut sum.unused);
        let tracked = track_scene(&s, cfg);
        time += tracked.tracker_time;
        sum.scenes += 1;
        sum.frames += tracked.frames.len() as u64;
        sum.tracks += tracked.tracks as u64;
        sum.updates_2d += tracked.stats.updates_2d;
        for (token, boxes) in s.results(&tracked.frames, &names) {
            sum.boxes += boxes.len() as u64;
            results.insert(token, boxes);
        }
    }
    sum.tracker_seconds = time.as_secs_f64();
    sum.frames_per_second = if sum.tracker_seconds > 0.0 {
        sum.frames as f64 / sum.tracker_seconds
    } else {
        0.0
    };
    let meta = Meta {
        use_camera: det2d.is_some(),
        use_lidar: true,
        ..Meta::default()
    };
    (Submission { meta, results }, sum)
}
