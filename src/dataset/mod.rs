//! Datasets: their files read into the tracker's frames (with the rig's cameras), and tracking
//! results written in their formats. KITTI tracking (`kitti`) and the project's simulator
//! (`sim`, which writes its scenes in KITTI's formats). Each scene is a [`Scene`]: its name,
//! cameras and frames, tracked the same way by [`track_scene`]; its results in the dataset's
//! format are [`SceneResults`], in memory for the evaluator and as files at the edges.

pub mod kitti;
pub mod nuscenes;
pub mod sim;

use crate::error::Result;
use crate::tracking::config::TrackerConfig;
use crate::tracking::geometry::Camera;
use crate::tracking::tracker::{FrameInput, OutputTrack, TrackReport, Tracker, TrackerStats};
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What every dataset gives the tracker: a named scene (a KITTI sequence, a simulated scene),
/// the cameras of its rig, and its frames as the tracker takes them.
pub trait Scene {
    fn name(&self) -> &str;
    /// The rig's cameras, in the order of `FrameInput::dets2d`.
    fn cameras(&self) -> Vec<Camera>;
    /// The frames, with the tracker configuration's class indices.
    fn inputs(&self, cfg: &TrackerConfig) -> Cow<'_, [FrameInput]>;
}

/// A scene's results in its dataset's format: built in memory from reported tracks (what the
/// evaluator takes), written to a results folder and read back from one.
pub trait SceneResults: Scene {
    /// The scene's results in memory.
    type Results;
    /// The reported tracks in the dataset's format.
    fn results<'a>(&self, tracks: impl IntoIterator<Item = OutputTrack<'a>>) -> Self::Results;
    /// Writes the results under `dir`; returns the files written.
    fn write_results(&self, dir: &Path, results: &Self::Results) -> Result<Vec<PathBuf>>;
    /// Reads the results written under `dir`: exactly what [`results`](Self::results) gave
    /// (numbers as written); a missing file is an empty result, as the evaluators take it.
    fn read_results(&self, dir: &Path) -> Result<Self::Results>;
}

/// A scene as a fresh tracker reported it.
#[derive(Debug, Clone)]
pub struct Tracked {
    /// Reported tracks per frame.
    pub frames: Vec<Vec<TrackReport>>,
    /// Time spent inside the tracker's steps (loading excluded).
    pub tracker_time: Duration,
    pub stats: TrackerStats,
    /// Distinct track ids reported.
    pub tracks: usize,
}

/// The names of a scene's cameras in the tracker's order (for [`output_tracks`]).
///
/// [`output_tracks`]: crate::tracking::tracker::output_tracks
pub fn camera_names(scene: &impl Scene) -> Vec<String> {
    scene.cameras().into_iter().map(|c| c.name).collect()
}

/// Tracks a scene with a fresh tracker over its cameras, frame by frame.
pub fn track_scene(scene: &impl Scene, cfg: &TrackerConfig) -> Tracked {
    let inputs = scene.inputs(cfg);
    let mut tracker = Tracker::new(cfg.clone(), scene.cameras());
    let mut frames = Vec::with_capacity(inputs.len());
    let mut elapsed = Duration::ZERO;
    for f in inputs.iter() {
        let t0 = Instant::now();
        let out = tracker.step(f);
        elapsed += t0.elapsed();
        frames.push(out);
        add_backfill(&mut frames, tracker.take_backfill());
    }
    let mut ids: Vec<u64> = frames.iter().flatten().map(|t| t.id).collect();
    ids.sort_unstable();
    ids.dedup();
    Tracked {
        frames,
        tracker_time: elapsed,
        stats: tracker.stats(),
        tracks: ids.len(),
    }
}

/// Adds backfilled reports (`(tracker frame number from 1, report)`, see
/// [`Tracker::take_backfill`]) to the frames already reported.
pub fn add_backfill(frames: &mut [Vec<TrackReport>], backfill: Vec<(u64, TrackReport)>) {
    for (n, r) in backfill {
        let slot = usize::try_from(n)
            .ok()
            .and_then(|n| n.checked_sub(1))
            .and_then(|k| frames.get_mut(k));
        if let Some(f) = slot {
            f.push(r);
        }
    }
}
