//! Cooperative tracking on the simulator (issue 15 items 3–4; docs/algorithm.md §12): a
//! vehicle and its scene's roadside unit (`Sim::roadside`), each tracking with its own sensors;
//! the unit's reports reach the vehicle's tracker over a link with a delay and possibly a cut,
//! and the vehicle is scored against every object in a region around it, whether its own
//! sensors saw the object or not.

use super::sim::{SimScene, reports_input};
use crate::dataset::Scene;
use crate::dataset::sim::Dataset;
use crate::error::Result;
use crate::eval::{Class, Report, evaluate_protocols};
use crate::tracking::config::TrackerConfig;
use crate::tracking::remote::{RemoteTrack, ground_sigma};
use crate::tracking::tracker::{TrackReport, Tracker};
use nalgebra::Matrix4;
use std::ops::Range;

/// How the unit's reports reach the vehicle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Link {
    /// Frames between a report and its arrival (one frame = the scene's frame period).
    pub delay_frames: usize,
    /// Frames (of the vehicle) in which nothing arrives.
    pub cut: Option<Range<usize>>,
}

/// What reaches the vehicle: the unit's reports per frame, its world → the vehicle's, and the
/// link they come over.
#[derive(Debug, Clone, Copy)]
pub struct RemoteFeed<'a> {
    pub reports: &'a [Vec<TrackReport>],
    pub world_from_unit: &'a Matrix4<f64>,
    pub link: &'a Link,
}

/// A platform's reports per frame, as its tracker gave them at each step (no backfill: a
/// remote consumer gets only what was published then).
pub fn live_reports(scene: &SimScene, cfg: &TrackerConfig) -> Vec<Vec<TrackReport>> {
    let mut tracker = Tracker::new(cfg.clone(), scene.cameras());
    (scene.inputs(cfg).iter())
        .map(|f| tracker.step(f))
        .collect()
}

/// The vehicle tracked with the unit's confirmed reports as they arrive over the feed's link,
/// or alone (`None`).
/// Backfilled reports are added to their frames, as offline runs do.
pub fn track_vehicle(
    vehicle: &SimScene,
    cfg: &TrackerConfig,
    remote: Option<RemoteFeed>,
) -> Vec<Vec<TrackReport>> {
    let mut tracker = Tracker::new(cfg.clone(), vehicle.cameras());
    let period = vehicle.ds.config.as_ref().map_or(0.1, |c| c.frame_period);
    let mut frames = Vec::new();
    for (k, f) in vehicle.inputs(cfg).iter().enumerate() {
        let mut input = f.clone();
        if let Some(feed) = remote {
            let link = feed.link;
            let cut = link.cut.as_ref().is_some_and(|c| c.contains(&k));
            let sent = k.checked_sub(link.delay_frames);
            if let (false, Some(r)) = (cut, sent.and_then(|s| feed.reports.get(s))) {
                let age_s = link.delay_frames as f64 * period;
                input.remote = remote_tracks(r, feed.world_from_unit, age_s);
            }
        }
        frames.push(tracker.step(&input));
        crate::dataset::add_backfill(&mut frames, tracker.take_backfill());
    }
    frames
}

/// One report frame of the unit as the vehicle's remote input (boxes and velocities into the
/// vehicle's world, as the tracker node brings a remote frame's tracks in).
fn remote_tracks(r: &[TrackReport], world_from_rsu: &Matrix4<f64>, age_s: f64) -> Vec<RemoteTrack> {
    let rot = world_from_rsu.fixed_view::<3, 3>(0, 0).into_owned();
    (r.iter().filter(|t| t.confirmed))
        .map(|t| RemoteTrack {
            site: 0,
            id: t.id,
            class: t.class,
            bbox: t.world.transformed(world_from_rsu),
            velocity: (rot * nalgebra::Vector3::from(t.velocity)).into(),
            score: t.score,
            age_s,
            sigma_m: Some(ground_sigma(t.position_sigma)),
        })
        .collect()
}

/// The vehicle's scene scored in a region: every object within `region_m` of its LiDAR
/// counts, whether its sensors could see it or not (nothing beyond the region counts).
pub fn region_scene<'a>(name: &str, ds: &'a Dataset, region_m: f64) -> Result<SimScene<'a>> {
    let mut s = SimScene::new(name, ds)?;
    s.vis.lidar_range = region_m;
    s.vis.lidar_max_occlusion = 1.0;
    s.vis.camera_range = region_m;
    s.vis.camera_max_occlusion = 1.0;
    s.vis.camera_min_height_px = 0.0;
    s.max_range = Some(region_m);
    Ok(s)
}

/// Several scenes' reports evaluated together (`scenes[k]` with `reports[k]`).
pub fn evaluate(
    scenes: &[SimScene],
    reports: &[Vec<Vec<TrackReport>>],
    cfg: &TrackerConfig,
) -> Result<Report> {
    let names = cfg.class_names();
    let (mut s3, mut s2) = (Vec::new(), Vec::new());
    for (scene, frames) in scenes.iter().zip(reports) {
        let (a, b) = reports_input(scene, frames, &names)?;
        s3.push(a);
        s2.extend(b);
    }
    evaluate_protocols(&s3, &s2, &Class::ALL)
}

/// Recall where the vehicle's own sensors cannot see: over the (object, frame) pairs within
/// the region in which neither its LiDAR nor a camera sees the object (`own`: the vehicle's
/// scene with its real visibility), the share with a reported track of the object's class
/// within 2 m of it. Returns `(found, pairs)`.
pub fn unseen_recall(
    own: &SimScene,
    region_m: f64,
    reports: &[Vec<TrackReport>],
    cfg: &TrackerConfig,
) -> (u64, u64) {
    let (mut found, mut total) = (0, 0);
    let cams = own.ds.rig.cameras.len();
    for (f, reported) in own.ds.frames.iter().zip(reports) {
        let ego_from_world = f.ego_from_world();
        for g in &f.gt {
            let ego = g.world.transformed(&ego_from_world);
            let seen = own.lidar_sees(&ego, g) || (0..cams).any(|c| own.camera_sees(c, &ego, g));
            if seen || ego.center[0].hypot(ego.center[1]) > region_m {
                continue;
            }
            total += 1;
            let class = g.class.tracker_class(cfg);
            let near = |r: &TrackReport| {
                Some(r.class) == class
                    && (r.ego.center[0] - ego.center[0]).hypot(r.ego.center[1] - ego.center[1])
                        <= 2.0
            };
            found += u64::from(reported.iter().any(near));
        }
    }
    (found, total)
}
