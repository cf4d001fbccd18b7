//! The service's state, by concern: the cameras it knows, the rejected inputs, the latencies,
//! and the stepping of the core's tracker; and what the queryables read.

use super::config::ServiceConfig;
use super::frames::FramesConfig;
use super::limits::{CALIB_RETRY, MAX_LATENCIES, MAX_SENSOR_NAMES};
use super::remote::RemoteSites;
pub use crate::net::clock::wall_ns;
use crate::net::convert::track_msg;
use crate::net::keys::Keys;
use crate::net::query::History;
use crate::net::ratelog::RateLimitedLog;
use crate::net::sync::{DropReason, SyncedFrame, Synchroniser};
use crate::net::wire::{
    CameraStatus, DecodeError, LateTrack, LatencyStatus, Limits, MapFrame, Pose, SCHEMA_VERSION,
    Status, TrackFrame,
};
use crate::tracking::detection::{Detection2D, Detection3D};
use crate::tracking::remote::RemoteTrack;
use crate::tracking::tracker::{FrameInput, Tracker};
use nalgebra::Matrix4;
use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A decoded sweep.
#[derive(Debug, Clone)]
pub struct LidarFrame {
    pub ego_pose: Matrix4<f64>,
    pub dets: Vec<Detection3D>,
}

/// What the queryables answer from: the recent track frames and the latest status.
pub struct Shared {
    pub history: History,
    pub status: Status,
}

impl Shared {
    /// An empty history of `frames` track frames and a zero status of `site`.
    pub fn new(site: &str, frames: usize) -> Self {
        Shared {
            history: History::new(frames),
            status: Status {
                version: SCHEMA_VERSION,
                site: site.to_string(),
                uptime_s: 0.0,
                steps: 0,
                camera_only_steps: 0,
                tracks_active: 0,
                lidar_batches: 0,
                lidar_restarts: 0,
                lidar_gone: 0,
                lidar_missed: 0,
                cameras: Vec::new(),
                rejected: BTreeMap::new(),
                latency: LatencyStatus::default(),
                remote: BTreeMap::new(),
            },
        }
    }
}

/// The cameras the service knows. A camera's index is the same in the tracker's rig, the
/// synchroniser and here.
#[derive(Default)]
pub struct Cameras {
    pub names: Vec<String>,
    pub index: HashMap<String, usize>,
    /// How often each camera's liveliness token went away.
    pub gone: Vec<u64>,
    /// When each uncalibrated camera's calibration was last asked for.
    calib_asked: HashMap<String, Instant>,
    /// Cameras whose liveliness token is present.
    pub tokens: HashSet<String>,
}

impl Cameras {
    /// Registers a calibrated camera under the next index.
    pub fn add(&mut self, sensor: &str) {
        self.index.insert(sensor.to_string(), self.names.len());
        self.names.push(sensor.to_string());
        self.gone.push(0);
    }

    /// Whether to ask an unknown camera for its calibration now (at most every
    /// [`CALIB_RETRY`] per camera, for at most [`MAX_SENSOR_NAMES`] cameras); remembers it.
    pub fn should_ask_calib(&mut self, sensor: &str) -> bool {
        let now = Instant::now();
        let due = self
            .calib_asked
            .get(sensor)
            .is_none_or(|t| now.saturating_duration_since(*t) > CALIB_RETRY);
        let ask = due && self.calib_asked.len() < MAX_SENSOR_NAMES;
        if ask {
            self.calib_asked.insert(sensor.to_string(), now);
        }
        ask
    }
}

/// Rejected inputs: counted by kind (the keys of `Status.rejected`) and logged at a bounded
/// rate.
pub struct Rejections {
    counts: BTreeMap<String, u64>,
    /// Batches the subscriptions dropped because the queue was full.
    overflow: Arc<AtomicU64>,
    log: RateLimitedLog,
}

impl Rejections {
    pub fn new(overflow: Arc<AtomicU64>, log_interval: Duration) -> Self {
        Rejections {
            counts: BTreeMap::new(),
            overflow,
            log: RateLimitedLog::new(log_interval),
        }
    }

    /// Counts an input rejected for `kind` and logs it (rate-limited).
    pub fn reject(&mut self, kind: &str, detail: &str) {
        *self.counts.entry(kind.to_string()).or_insert(0) += 1;
        if let Some(line) = self.log.record(kind, detail, Instant::now()) {
            tracing::warn!("rejected input: {line}");
        }
    }

    /// Counts a message that did not decode.
    pub fn decode_error(&mut self, key: &str, e: &DecodeError) {
        self.reject(e.kind(), &format!("{key}: {e}"));
    }

    /// Logs a batch the synchroniser dropped (it counts them itself), under its status key.
    pub fn sync_drop(&mut self, key: &str, d: DropReason) {
        if let Some(line) = self.log.record(d.kind(), key, Instant::now()) {
            tracing::warn!("dropped input: {line}");
        }
    }

    /// Every count by kind: ours, the synchroniser's drops, and the queue's overflow.
    fn by_kind(&self, sync: &BTreeMap<DropReason, u64>) -> BTreeMap<String, u64> {
        let mut rejected = self.counts.clone();
        for (d, n) in sync {
            *rejected.entry(d.kind().to_string()).or_insert(0) += n;
        }
        let ov = self.overflow.load(Ordering::Relaxed);
        if ov > 0 {
            *rejected.entry("queue_full".into()).or_insert(0) += ov;
        }
        rejected
    }
}

/// Latencies from the last input of a step to the publication of its track frame, ms (the
/// latest [`MAX_LATENCIES`]).
#[derive(Default)]
pub struct Latencies {
    recent: VecDeque<f64>,
    /// The percentiles of `recent`, recomputed only after a step (not for every message).
    cache: Option<LatencyStatus>,
}

impl Latencies {
    pub fn push(&mut self, ms: f64) {
        self.recent.push_back(ms);
        if self.recent.len() > MAX_LATENCIES {
            self.recent.pop_front();
        }
        self.cache = None;
    }

    /// Count, p50, p99 and max.
    fn status(&mut self) -> LatencyStatus {
        *self.cache.get_or_insert_with(|| {
            let mut l: Vec<f64> = self.recent.iter().copied().collect();
            l.sort_by(f64::total_cmp);
            let pct = |p: f64| {
                if l.is_empty() {
                    0.0
                } else {
                    l[((l.len() - 1) as f64 * p).round() as usize]
                }
            };
            LatencyStatus {
                count: l.len() as u64,
                p50_ms: pct(0.5),
                p99_ms: pct(0.99),
                max_ms: l.last().copied().unwrap_or(0.0),
            }
        })
    }
}

/// The core's tracker and the stepping counters.
pub struct Stepper {
    pub tracker: Tracker,
    class_names: Vec<String>,
    steps: u64,
    camera_only_steps: u64,
    /// Capture time of the first step: the tracker's time 0.
    t0_ns: Option<u64>,
    /// The latest sweep's ego pose (camera-only steps keep it).
    last_pose: Matrix4<f64>,
    /// The last [`RECENT_STEPS`] steps' `(step, lidar_seq, ego pose)`, for late tracks.
    recent: VecDeque<(u64, Option<u64>, Pose)>,
    /// The site's world frame's name (the track frames' `frame_id` with ego-motion).
    world_frame: String,
    /// The shared map frame, if the site has one (every track frame carries it; remote
    /// frames come in through it).
    pub(super) map: Option<MapFrame>,
}

/// How many steps back a late (backfilled) track can go: far more than `min_hits · max_age`.
const RECENT_STEPS: usize = 256;

impl Stepper {
    /// Runs the tracker on a synchronised frame and makes its track frame.
    pub fn step(
        &mut self,
        f: SyncedFrame<LidarFrame, Vec<Detection2D>>,
        remote: Vec<RemoteTrack>,
        cameras: &[String],
        site: &str,
    ) -> TrackFrame {
        let t0 = *self.t0_ns.get_or_insert(f.capture_ns);
        let time = (i128::from(f.capture_ns) - i128::from(t0)) as f64 / 1e9;
        let lidar_seq = f.lidar.as_ref().map(|l| l.seq);
        let world = self.tracker.config().tracker.ego_motion;
        let (pose, dets3d) = match f.lidar {
            Some(l) => (l.msg.ego_pose, l.msg.dets),
            None => {
                self.camera_only_steps += 1;
                (self.last_pose, Vec::new())
            }
        };
        self.last_pose = pose;
        let mut dets2d = vec![Vec::new(); cameras.len()];
        let mut fused = Vec::new();
        for (c, b) in f.cameras {
            if let Some(slot) = dets2d.get_mut(c) {
                *slot = b.msg;
                fused.push(cameras[c].clone());
            }
        }
        let input = FrameInput {
            time,
            ego_pose: Some(pose),
            dets3d,
            dets2d,
            remote,
        };
        let reports = self.tracker.step(&input);
        let ego_pose = if world {
            Pose::from_matrix(&pose)
        } else {
            Pose::IDENTITY
        };
        self.recent.push_back((self.steps, lidar_seq, ego_pose));
        if self.recent.len() > RECENT_STEPS {
            self.recent.pop_front();
        }
        let late = self.late_tracks(cameras);
        self.steps += 1;
        TrackFrame {
            version: SCHEMA_VERSION,
            site: site.to_string(),
            step: self.steps - 1,
            capture_ns: f.capture_ns,
            lidar_seq,
            cameras: fused,
            frame_id: if world {
                self.world_frame.clone()
            } else {
                "ego".into()
            },
            ego_pose,
            tracks: reports
                .iter()
                .map(|t| track_msg(t, &self.class_names, cameras))
                .collect(),
            late,
            map: self.map.clone(),
        }
    }

    /// The tracker's backfilled reports (`backfill`) as late tracks of the steps they belong
    /// to (tracker frame `n` is step `n − 1`); a step older than the kept ones is dropped.
    fn late_tracks(&mut self, cameras: &[String]) -> Vec<LateTrack> {
        let backfill = self.tracker.take_backfill();
        backfill
            .iter()
            .filter_map(|(n, r)| {
                let step = n.checked_sub(1)?;
                let (_, lidar_seq, pose) = self.recent.iter().find(|(s, _, _)| *s == step)?;
                Some(LateTrack {
                    step,
                    lidar_seq: *lidar_seq,
                    ego_pose: *pose,
                    track: track_msg(r, &self.class_names, cameras),
                })
            })
            .collect()
    }
}

/// Everything the service's loop changes.
pub struct State {
    pub keys: Keys,
    pub limits: Limits,
    pub sync: Synchroniser<LidarFrame, Vec<Detection2D>>,
    pub cameras: Cameras,
    pub rejections: Rejections,
    pub latencies: Latencies,
    pub stepper: Stepper,
    /// The site's frames (`[frames]`): what a LiDAR batch's frames must be.
    pub frames: FramesConfig,
    /// Other sites' latest track frames (`[remote] tracks`).
    pub remote: RemoteSites,
    started: Instant,
}

impl State {
    /// A fresh state: a tracker with ids from `first_id`, no camera yet.
    pub fn new(cfg: &ServiceConfig, keys: Keys, overflow: Arc<AtomicU64>, first_id: u64) -> Self {
        State {
            keys,
            limits: cfg.limits(),
            sync: Synchroniser::new(cfg.sync),
            cameras: Cameras::default(),
            rejections: Rejections::new(overflow, cfg.service.log_interval()),
            latencies: Latencies::default(),
            stepper: Stepper {
                tracker: Tracker::new(cfg.tracker.clone(), Vec::new()).with_first_id(first_id),
                class_names: cfg.tracker.class_names(),
                steps: 0,
                camera_only_steps: 0,
                t0_ns: None,
                last_pose: Matrix4::identity(),
                recent: VecDeque::new(),
                world_frame: cfg.frames.world.clone(),
                map: cfg.frames.map_frame(),
            },
            frames: cfg.frames.clone(),
            remote: RemoteSites::default(),
            started: Instant::now(),
        }
    }

    /// Steps the tracker on a synchronised frame.
    pub fn step(&mut self, f: SyncedFrame<LidarFrame, Vec<Detection2D>>) -> TrackFrame {
        let max_age_s = self.stepper.tracker.config().tracker.remote.max_age_s;
        let remote = self.remote.tracks_at(f.capture_ns, max_age_s);
        self.stepper
            .step(f, remote, &self.cameras.names, &self.keys.site)
    }

    /// The status as the `status` queryable answers it.
    pub fn status(&mut self, now: Instant) -> Status {
        let cameras = self
            .cameras
            .names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let c = self.sync.camera_counters(i).cloned().unwrap_or_default();
                CameraStatus {
                    sensor: name.clone(),
                    alive: self.sync.camera_alive(i, now),
                    batches: c.batches,
                    fused: c.fused,
                    dropped: c.dropped,
                    gone: self.cameras.gone.get(i).copied().unwrap_or(0),
                    restarts: c.restarts,
                    missed: c.missed,
                }
            })
            .collect();
        Status {
            version: SCHEMA_VERSION,
            site: self.keys.site.clone(),
            uptime_s: now.saturating_duration_since(self.started).as_secs_f64(),
            steps: self.stepper.steps,
            camera_only_steps: self.stepper.camera_only_steps,
            tracks_active: self.stepper.tracker.tracks().len() as u64,
            lidar_batches: self.sync.lidar_batches,
            lidar_restarts: self.sync.lidar_restarts,
            lidar_gone: self.sync.lidars_gone,
            lidar_missed: self.sync.lidar_missed,
            cameras,
            rejected: self.rejections.by_kind(&self.sync.drops),
            latency: self.latencies.status(),
            remote: (self.remote).status(|i| self.stepper.tracker.remote_trust(i).cloned()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[service] log_interval_s` sets the rate limiter of the bad-input log, clamped.
    #[test]
    fn log_interval_s_takes_effect() {
        for (v, want_ms) in [(2.0, 2000), (0.0, 10), (1e9, 3_600_000), (f64::NAN, 10)] {
            let mut cfg = ServiceConfig::kitti();
            cfg.service.log_interval_s = v;
            let keys = Keys::new("eagermot", "t");
            let st = State::new(&cfg, keys, Arc::new(AtomicU64::new(0)), 1);
            let got = st.rejections.log.interval();
            assert_eq!(got, Duration::from_millis(want_ms), "log_interval_s = {v}");
        }
    }
}
