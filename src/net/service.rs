//! The tracker service: subscribes to its site's `lidar/*/boxes3d` and `camera/*/boxes2d`,
//! synchronises by capture time, runs the tracker, publishes a track frame per step on
//! `tracks`, and answers queries on `tracks`, `tracks/<id>` and `status` from a bounded
//! history. Bad input never stops it: every rejected message is counted by kind in the status
//! and logged at a bounded rate.

use super::keys::Keys;
use super::query::{History, TrackQuery};
use super::ratelog::RateLimitedLog;
use crate::error::{Error, Result};
use crate::net::sync::{Drop, Stamped, SyncConfig, Synchroniser};
use crate::net::wire::{
    self, Boxes2DBatch, Boxes3DBatch, CameraCalib, CameraStatus, DecodeError, LatencyStatus,
    Limits, Pose, SCHEMA_VERSION, Status, TrackFrame, TrackHistory, TrackMsg, UpdateMsg,
};
use crate::tracking::config::TrackerConfig;
use crate::tracking::detection::{Detection2D, Detection3D};
use crate::tracking::geometry::{Box2D, Box3D, Camera};
use crate::tracking::tracker::{FrameInput, TrackReport, Tracker, UpdateKind};
use nalgebra::{Matrix3x4, Matrix4};
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tokio::sync::mpsc;
use zenoh::bytes::Encoding;
use zenoh::sample::SampleKind;

/// The service's own settings (`[service]` of the tracker node's configuration).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceParams {
    /// Track frames kept for queries.
    pub history_frames: usize,
    /// Largest accepted message, bytes.
    pub max_message_bytes: usize,
    /// Most boxes in one batch.
    pub max_boxes: usize,
    /// Largest box dimension, metres.
    pub max_box_size_m: f64,
    /// Largest distance of a box from its sensor, metres.
    pub max_range_m: f64,
    /// First track id. Absent: derived from the start time (milliseconds since the epoch ×
    /// 2²⁰), so that ids stay unique across restarts of the tracker.
    pub first_track_id: Option<u64>,
    /// Seconds between two log lines of the same kind of bad input.
    pub log_interval_s: f64,
    /// Messages waiting to be processed at most; more are dropped and counted.
    pub queue: usize,
    /// This tracker's name in its liveliness token.
    pub name: String,
}

impl Default for ServiceParams {
    fn default() -> Self {
        let l = Limits::default();
        Self {
            history_frames: 600,
            max_message_bytes: l.max_bytes,
            max_boxes: l.max_items,
            max_box_size_m: l.max_size_m,
            max_range_m: l.max_range_m,
            first_track_id: None,
            log_interval_s: 5.0,
            queue: 4096,
            name: "tracker".into(),
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeFile {
    /// Path of the tracker parameters (TOML), relative to this file.
    params: Option<String>,
    #[serde(default)]
    sync: SyncConfig,
    #[serde(default)]
    service: ServiceParams,
}

/// Everything the tracker node needs.
#[derive(Debug, Clone)]
pub struct ServiceConfig {
    pub tracker: TrackerConfig,
    pub sync: SyncConfig,
    pub service: ServiceParams,
}

impl ServiceConfig {
    /// The KITTI parameters with default sync and service settings.
    pub fn kitti() -> Self {
        Self {
            tracker: TrackerConfig::kitti(),
            sync: SyncConfig::default(),
            service: ServiceParams::default(),
        }
    }

    /// Reads a node configuration (`config/tracker.toml`): `params = "kitti.toml"`, `[sync]`,
    /// `[service]`.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = crate::error::read_to_string(path)?;
        let f: NodeFile =
            toml::from_str(&text).map_err(|e| Error::Config(format!("{}: {e}", path.display())))?;
        let tracker = match &f.params {
            Some(p) => {
                let base = path.parent().unwrap_or(Path::new("."));
                TrackerConfig::from_file(&base.join(p))?
            }
            None => TrackerConfig::kitti(),
        };
        Ok(Self {
            tracker,
            sync: f.sync,
            service: f.service,
        })
    }

    fn limits(&self) -> Limits {
        Limits {
            max_bytes: self.service.max_message_bytes,
            max_items: self.service.max_boxes,
            max_size_m: self.service.max_box_size_m,
            max_range_m: self.service.max_range_m,
        }
    }
}

enum Input {
    Lidar {
        key: String,
        bytes: Vec<u8>,
        arrival: Instant,
    },
    Camera {
        key: String,
        bytes: Vec<u8>,
        arrival: Instant,
    },
    Oversize {
        len: usize,
    },
}

/// Rare control events, on their own unbounded channel so that none is lost to a full data
/// queue.
enum Control {
    Calib { sensor: String, bytes: Vec<u8> },
    CameraAlive { sensor: String, present: bool },
    LidarAlive { sensor: String, present: bool },
}

/// A decoded sweep.
#[derive(Debug, Clone)]
struct LidarFrame {
    ego_pose: Matrix4<f64>,
    dets: Vec<Detection3D>,
}

struct Shared {
    history: History,
    status: Status,
}

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}

fn zerr(e: impl std::fmt::Display) -> Error {
    Error::Invalid(format!("zenoh: {e}"))
}

/// A camera from its calibration message.
pub fn camera_from_calib(c: &CameraCalib) -> Camera {
    let p = Matrix3x4::from_row_slice(&c.projection);
    let t = Matrix4::from_row_slice(&c.cam_from_ego);
    Camera::new(
        c.sensor.clone(),
        p,
        t,
        f64::from(c.width),
        f64::from(c.height),
    )
}

/// The calibration message of a camera.
pub fn calib_from_camera(c: &Camera) -> CameraCalib {
    let mut projection = [0.0; 12];
    for r in 0..3 {
        for k in 0..4 {
            projection[r * 4 + k] = c.projection[(r, k)];
        }
    }
    let mut cam_from_ego = [0.0; 16];
    for r in 0..4 {
        for k in 0..4 {
            cam_from_ego[r * 4 + k] = c.cam_from_ego[(r, k)];
        }
    }
    CameraCalib {
        version: SCHEMA_VERSION,
        sensor: c.name.clone(),
        projection,
        cam_from_ego,
        width: c.width.round().max(1.0) as u32,
        height: c.height.round().max(1.0) as u32,
    }
}

/// A track report as a wire message.
pub fn track_msg(t: &TrackReport, class_names: &[String], camera_names: &[String]) -> TrackMsg {
    TrackMsg {
        id: t.id,
        class: class_names.get(t.class).cloned().unwrap_or_default(),
        score: t.score,
        confirmed: t.confirmed,
        center: t.world.center,
        size: t.world.size,
        yaw: t.world.yaw,
        velocity: t.velocity,
        hits: t.hits,
        age: t.age,
        time_since_update: t.time_since_update,
        time_since_2d_update: t.time_since_2d_update,
        update: match t.last_update {
            UpdateKind::Born => UpdateMsg::Born,
            UpdateKind::ThreeD => UpdateMsg::ThreeD,
            UpdateKind::TwoD { .. } => UpdateMsg::TwoD,
            UpdateKind::Predicted => UpdateMsg::Predicted,
        },
        camera: t.matched2d.and_then(|(c, _)| camera_names.get(c).cloned()),
        bbox2d: t.matched2d.map(|(_, b)| [b.x1, b.y1, b.x2, b.y2]),
    }
}

struct State {
    cfg: ServiceConfig,
    keys: Keys,
    limits: Limits,
    class_names: Vec<String>,
    tracker: Tracker,
    sync: Synchroniser<LidarFrame, Vec<Detection2D>>,
    cam_names: Vec<String>,
    cam_index: HashMap<String, usize>,
    gone: Vec<u64>,
    rejected: BTreeMap<String, u64>,
    overflow: Arc<AtomicU64>,
    log: RateLimitedLog,
    latencies: VecDeque<f64>,
    /// The percentiles of `latencies`, recomputed only after a step (not for every message).
    latency_cache: Option<LatencyStatus>,
    steps: u64,
    camera_only_steps: u64,
    t0_ns: Option<u64>,
    last_pose: Matrix4<f64>,
    started: Instant,
    calib_asked: HashMap<String, Instant>,
    /// Cameras whose liveliness token is present.
    tokens: std::collections::HashSet<String>,
    shared: Arc<Mutex<Shared>>,
}

impl State {
    fn reject(&mut self, kind: &str, detail: &str) {
        *self.rejected.entry(kind.to_string()).or_insert(0) += 1;
        if let Some(line) = self.log.record(kind, detail, Instant::now()) {
            tracing::warn!("rejected input: {line}");
        }
    }

    fn decode_error(&mut self, key: &str, e: &DecodeError) {
        self.reject(e.kind(), &format!("{key}: {e}"));
    }

    fn sync_drop(&mut self, key: &str, d: Drop) {
        // The synchroniser counts these itself; only log here.
        if let Some(line) = self.log.record(&format!("{d:?}"), key, Instant::now()) {
            tracing::warn!("dropped input: {line}");
        }
    }

    fn class_of(&mut self, name: &str, key: &str) -> Option<usize> {
        let c = self.tracker.config().class_index(name);
        if c.is_none() {
            self.reject("unknown_class", &format!("{key}: class {name:?}"));
        }
        c
    }

    fn on_lidar(&mut self, key: &str, bytes: &[u8], arrival: Instant) {
        let b: Boxes3DBatch = match wire::decode(bytes, &self.limits) {
            Ok(b) => b,
            Err(e) => return self.decode_error(key, &e),
        };
        if Keys::sensor_of(key) != Some(b.sensor.as_str()) {
            return self.reject(
                "invalid_value",
                &format!("{key}: sensor {:?} does not match the key", b.sensor),
            );
        }
        let mut dets = Vec::with_capacity(b.boxes.len());
        for m in &b.boxes {
            if let Some(class) = self.class_of(&m.class, key) {
                dets.push(Detection3D {
                    bbox: Box3D::new(m.center, m.size, m.yaw),
                    class,
                    score: m.score,
                });
            }
        }
        let s = Stamped {
            seq: b.seq,
            capture_ns: b.capture_ns,
            arrival,
            msg: LidarFrame {
                ego_pose: b.ego_pose.to_matrix(),
                dets,
            },
        };
        if let Err(d) = self.sync.push_lidar(&b.sensor, s, wall_ns()) {
            self.sync_drop(key, d);
        }
    }

    fn on_camera(&mut self, key: &str, bytes: &[u8], arrival: Instant) -> Option<String> {
        let b: Boxes2DBatch = match wire::decode(bytes, &self.limits) {
            Ok(b) => b,
            Err(e) => {
                self.decode_error(key, &e);
                return None;
            }
        };
        if Keys::sensor_of(key) != Some(b.sensor.as_str()) {
            self.reject(
                "invalid_value",
                &format!("{key}: sensor {:?} does not match the key", b.sensor),
            );
            return None;
        }
        let Some(&cam) = self.cam_index.get(&b.sensor) else {
            self.sync.reject(Drop::UnknownCamera);
            self.sync_drop(key, Drop::UnknownCamera);
            // Ask for its calibration (at most every 2 s per camera).
            let now = Instant::now();
            let ask = self
                .calib_asked
                .get(&b.sensor)
                .is_none_or(|t| now.saturating_duration_since(*t) > Duration::from_secs(2));
            if ask && self.calib_asked.len() < 1000 {
                self.calib_asked.insert(b.sensor.clone(), now);
                return Some(b.sensor);
            }
            return None;
        };
        let mut dets = Vec::with_capacity(b.boxes.len());
        for m in &b.boxes {
            if let Some(class) = self.class_of(&m.class, key) {
                let [x1, y1, x2, y2] = m.bbox;
                dets.push(Detection2D {
                    bbox: Box2D::new(x1, y1, x2, y2),
                    class,
                    score: m.score,
                    mask: m.mask.clone(),
                });
            }
        }
        let s = Stamped {
            seq: b.seq,
            capture_ns: b.capture_ns,
            arrival,
            msg: dets,
        };
        if let Err(d) = self.sync.push_camera(cam, s, wall_ns()) {
            self.sync_drop(key, d);
        }
        None
    }

    fn on_calib(&mut self, sensor: &str, bytes: &[u8]) {
        let c: CameraCalib = match wire::decode(bytes, &self.limits) {
            Ok(c) => c,
            Err(e) => return self.decode_error(&self.keys.camera_calib(sensor), &e),
        };
        if c.sensor != sensor {
            return self.reject(
                "invalid_value",
                &format!("calibration of {sensor:?} names {:?}", c.sensor),
            );
        }
        let cam = camera_from_calib(&c);
        match self.cam_index.get(sensor) {
            Some(&i) => self.tracker.set_camera(i, cam),
            None => {
                if self.cam_names.len() >= 64 {
                    return self.reject("too_many_cameras", sensor);
                }
                let i = self.tracker.add_camera(cam);
                let j = self.sync.add_camera();
                debug_assert_eq!(i, j);
                self.cam_index.insert(sensor.to_string(), i);
                self.cam_names.push(sensor.to_string());
                self.gone.push(0);
                if self.tokens.contains(sensor) {
                    self.sync.camera_present(i);
                }
                tracing::info!("camera {sensor} calibrated ({}×{})", c.width, c.height);
            }
        }
    }

    /// Returns a sensor whose calibration should be asked for.
    fn on_alive(&mut self, sensor: &str, present: bool) -> Option<String> {
        if present {
            if self.tokens.len() < 1000 {
                self.tokens.insert(sensor.to_string());
            }
        } else {
            self.tokens.remove(sensor);
        }
        match (self.cam_index.get(sensor).copied(), present) {
            (Some(i), true) => {
                self.sync.camera_present(i);
                tracing::info!("camera {sensor} is back");
                Some(sensor.to_string())
            }
            (Some(i), false) => {
                self.sync.camera_gone(i);
                self.gone[i] += 1;
                tracing::warn!("camera {sensor} went away");
                None
            }
            (None, true) => Some(sensor.to_string()),
            (None, false) => None,
        }
    }

    fn step(
        &mut self,
        f: crate::net::sync::SyncedFrame<LidarFrame, Vec<Detection2D>>,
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
        let mut dets2d = vec![Vec::new(); self.cam_names.len()];
        let mut cams = Vec::new();
        for (c, b) in f.cameras {
            if let Some(slot) = dets2d.get_mut(c) {
                *slot = b.msg;
                cams.push(self.cam_names[c].clone());
            }
        }
        let input = FrameInput {
            time,
            ego_pose: Some(pose),
            dets3d,
            dets2d,
        };
        let reports = self.tracker.step(&input);
        self.steps += 1;
        TrackFrame {
            version: SCHEMA_VERSION,
            site: self.keys.site.clone(),
            step: self.steps - 1,
            capture_ns: f.capture_ns,
            lidar_seq,
            cameras: cams,
            frame_id: if world { "world" } else { "ego" }.into(),
            ego_pose: if world {
                Pose::from_matrix(&pose)
            } else {
                Pose::IDENTITY
            },
            tracks: reports
                .iter()
                .map(|t| track_msg(t, &self.class_names, &self.cam_names))
                .collect(),
        }
    }

    fn status(&mut self, now: Instant) -> Status {
        let mut rejected = self.rejected.clone();
        for (d, n) in &self.sync.drops {
            let key = serde_json::to_value(d)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default();
            *rejected.entry(key).or_insert(0) += n;
        }
        let ov = self.overflow.load(Ordering::Relaxed);
        if ov > 0 {
            *rejected.entry("queue_full".into()).or_insert(0) += ov;
        }
        let cameras = self
            .cam_names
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
                    gone: self.gone.get(i).copied().unwrap_or(0),
                }
            })
            .collect();
        let latency = *self.latency_cache.get_or_insert_with(|| {
            let mut l: Vec<f64> = self.latencies.iter().copied().collect();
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
        });
        Status {
            version: SCHEMA_VERSION,
            site: self.keys.site.clone(),
            uptime_s: now.saturating_duration_since(self.started).as_secs_f64(),
            steps: self.steps,
            camera_only_steps: self.camera_only_steps,
            tracks_active: self.tracker.tracks().len() as u64,
            lidar_batches: self.sync.lidar_batches,
            cameras,
            rejected,
            latency,
        }
    }
}

/// A running tracker service; dropping it does not stop it: call [`TrackerService::stop`].
pub struct TrackerService {
    stop: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<()>>,
}

impl TrackerService {
    /// Declares everything on `session` and starts the service's tasks.
    pub async fn start(session: zenoh::Session, keys: Keys, cfg: ServiceConfig) -> Result<Self> {
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(run(session, keys, cfg, stop_rx));
        Ok(Self { stop, task })
    }

    /// Stops the service and waits for it.
    pub async fn stop(self) -> Result<()> {
        let _ = self.stop.send(true);
        self.task
            .await
            .map_err(|e| Error::Invalid(format!("tracker task: {e}")))?
    }

    /// Waits until the service ends by itself (an error) or forever.
    pub async fn join(self) -> Result<()> {
        self.task
            .await
            .map_err(|e| Error::Invalid(format!("tracker task: {e}")))?
    }
}

fn ask_calib(
    session: &zenoh::Session,
    keys: &Keys,
    sensor: &str,
    tx: &mpsc::UnboundedSender<Control>,
) {
    let session = session.clone();
    let sel = keys.camera_calib(sensor);
    let tx = tx.clone();
    tokio::spawn(async move {
        let Ok(replies) = session.get(&sel).timeout(Duration::from_secs(2)).await else {
            return;
        };
        while let Ok(r) = replies.recv_async().await {
            if let Ok(sample) = r.result() {
                let sensor = Keys::sensor_of(sample.key_expr().as_str())
                    .unwrap_or("")
                    .to_string();
                let bytes = sample.payload().to_bytes().into_owned();
                let _ = tx.send(Control::Calib { sensor, bytes });
            }
        }
    });
}

async fn run(
    session: zenoh::Session,
    keys: Keys,
    cfg: ServiceConfig,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    let limits = cfg.limits();
    let (tx, mut rx) = mpsc::channel::<Input>(cfg.service.queue.max(16));
    let overflow = Arc::new(AtomicU64::new(0));
    let max_bytes = limits.max_bytes;

    let mk_cb = |camera: bool| {
        let tx = tx.clone();
        let overflow = overflow.clone();
        move |sample: zenoh::sample::Sample| {
            let len = sample.payload().len();
            let input = if len > max_bytes {
                Input::Oversize { len }
            } else {
                let key = sample.key_expr().as_str().to_string();
                let bytes = sample.payload().to_bytes().into_owned();
                let arrival = Instant::now();
                if camera {
                    Input::Camera {
                        key,
                        bytes,
                        arrival,
                    }
                } else {
                    Input::Lidar {
                        key,
                        bytes,
                        arrival,
                    }
                }
            };
            if tx.try_send(input).is_err() {
                overflow.fetch_add(1, Ordering::Relaxed);
            }
        }
    };
    let _lidar_sub = session
        .declare_subscriber(keys.lidar_boxes("*"))
        .callback(mk_cb(false))
        .await
        .map_err(zerr)?;
    let _camera_sub = session
        .declare_subscriber(keys.camera_boxes("*"))
        .callback(mk_cb(true))
        .await
        .map_err(zerr)?;
    let (ctl_tx, mut ctl_rx) = mpsc::unbounded_channel::<Control>();
    let mut alive_subs = Vec::new();
    for role in ["camera", "lidar"] {
        let ctl = ctl_tx.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(keys.alive(role, "*"))
            .history(true)
            .callback(move |s: zenoh::sample::Sample| {
                let sensor = s
                    .key_expr()
                    .as_str()
                    .rsplit('/')
                    .next()
                    .unwrap_or("")
                    .to_string();
                let present = s.kind() == SampleKind::Put;
                let _ = ctl.send(if role == "camera" {
                    Control::CameraAlive { sensor, present }
                } else {
                    Control::LidarAlive { sensor, present }
                });
            })
            .await
            .map_err(zerr)?;
        alive_subs.push(sub);
    }
    let publisher = session
        .declare_publisher(keys.tracks())
        .encoding(Encoding::APPLICATION_CBOR)
        .await
        .map_err(zerr)?;
    let _token = session
        .liveliness()
        .declare_token(keys.alive("tracker", &cfg.service.name))
        .await
        .map_err(zerr)?;

    let class_names = cfg.tracker.class_names();
    let first_id = cfg
        .service
        .first_track_id
        .unwrap_or_else(|| (wall_ns() / 1_000_000) << 20);
    let shared = Arc::new(Mutex::new(Shared {
        history: History::new(cfg.service.history_frames),
        status: Status {
            version: SCHEMA_VERSION,
            site: keys.site.clone(),
            uptime_s: 0.0,
            steps: 0,
            camera_only_steps: 0,
            tracks_active: 0,
            lidar_batches: 0,
            cameras: Vec::new(),
            rejected: BTreeMap::new(),
            latency: LatencyStatus::default(),
        },
    }));
    let queryables = spawn_queryables(&session, &keys, shared.clone()).await?;

    let mut st = State {
        limits,
        class_names,
        tracker: Tracker::new(cfg.tracker.clone(), Vec::new()).with_first_id(first_id),
        sync: Synchroniser::new(cfg.sync),
        cfg,
        keys: keys.clone(),
        cam_names: Vec::new(),
        cam_index: HashMap::new(),
        gone: Vec::new(),
        rejected: BTreeMap::new(),
        overflow: overflow.clone(),
        log: RateLimitedLog::new(Duration::from_secs_f64(0.1f64.max(0.0))),
        latencies: VecDeque::new(),
        latency_cache: None,
        steps: 0,
        camera_only_steps: 0,
        t0_ns: None,
        last_pose: Matrix4::identity(),
        started: Instant::now(),
        calib_asked: HashMap::new(),
        tokens: Default::default(),
        shared: shared.clone(),
    };
    ask_calib(&session, &keys, "*", &ctl_tx);
    tracing::info!("tracker {} serving {}", st.cfg.service.name, keys.tracks());

    let mut tick = tokio::time::interval(Duration::from_millis(200));
    loop {
        let sleep_until = st
            .sync
            .next_deadline()
            .map(tokio::time::Instant::from_std)
            .unwrap_or_else(|| tokio::time::Instant::now() + Duration::from_secs(3600));
        tokio::select! {
            _ = stop.changed() => break,
            _ = tick.tick() => {}
            _ = tokio::time::sleep_until(sleep_until) => {}
            c = ctl_rx.recv() => {
                let Some(c) = c else { break };
                let ask = match c {
                    Control::Calib { sensor, bytes } => { st.on_calib(&sensor, &bytes); None }
                    Control::CameraAlive { sensor, present } => st.on_alive(&sensor, present),
                    Control::LidarAlive { sensor, present } => {
                        if !present {
                            st.sync.lidar_gone(&sensor);
                        }
                        None
                    }
                };
                if let Some(sensor) = ask {
                    ask_calib(&session, &keys, &sensor, &ctl_tx);
                }
            }
            m = rx.recv() => {
                let Some(m) = m else { break };
                let ask = match m {
                    Input::Lidar { key, bytes, arrival } => { st.on_lidar(&key, &bytes, arrival); None }
                    Input::Camera { key, bytes, arrival } => st.on_camera(&key, &bytes, arrival),
                    Input::Oversize { len } => {
                        st.reject("too_large", &format!("{len} bytes"));
                        None
                    }
                };
                if let Some(sensor) = ask {
                    ask_calib(&session, &keys, &sensor, &ctl_tx);
                }
            }
        }
        while let Some(frame) = st.sync.poll(Instant::now()) {
            let last_arrival = frame.last_arrival;
            let tf = st.step(frame);
            let bytes = wire::encode(&tf);
            if let Err(e) = publisher.put(bytes).await {
                tracing::warn!("publishing track frame: {e}");
            }
            let lat = Instant::now()
                .saturating_duration_since(last_arrival)
                .as_secs_f64()
                * 1e3;
            st.latencies.push_back(lat);
            if st.latencies.len() > 10_000 {
                st.latencies.pop_front();
            }
            st.latency_cache = None;
            if let Ok(mut sh) = st.shared.lock() {
                sh.history.push(tf);
            }
        }
        let status = st.status(Instant::now());
        if let Ok(mut sh) = st.shared.lock() {
            sh.status = status;
        }
    }
    drop(queryables);
    drop(alive_subs);
    Ok(())
}

/// The queryables' tasks; aborted when dropped.
struct Queryables(Vec<tokio::task::JoinHandle<()>>);

impl std::ops::Drop for Queryables {
    fn drop(&mut self) {
        for t in &self.0 {
            t.abort();
        }
    }
}

async fn spawn_queryables(
    session: &zenoh::Session,
    keys: &Keys,
    shared: Arc<Mutex<Shared>>,
) -> Result<Queryables> {
    let mut tasks = Vec::new();
    // tracks
    let q = session
        .declare_queryable(keys.tracks())
        .await
        .map_err(zerr)?;
    let (sh, key) = (shared.clone(), keys.tracks());
    tasks.push(tokio::spawn(async move {
        while let Ok(query) = q.recv_async().await {
            let parsed = TrackQuery::parse(query.parameters().iter());
            let replies: std::result::Result<Vec<Vec<u8>>, String> = parsed.map(|tq| {
                sh.lock()
                    .map(|s| {
                        tq.select(s.history.frames())
                            .into_iter()
                            .map(|f| wire::encode(&tq.filter(f)))
                            .collect()
                    })
                    .unwrap_or_default()
            });
            match replies {
                Ok(rs) => {
                    for r in rs {
                        let _ = query
                            .reply(&key, r)
                            .encoding(Encoding::APPLICATION_CBOR)
                            .await;
                    }
                }
                Err(e) => {
                    let _ = query.reply_err(e).await;
                }
            }
        }
    }));
    // tracks/<id>
    let q = session
        .declare_queryable(keys.track("*"))
        .await
        .map_err(zerr)?;
    let (sh, k) = (shared.clone(), keys.clone());
    tasks.push(tokio::spawn(async move {
        while let Ok(query) = q.recv_async().await {
            let last = query
                .key_expr()
                .as_str()
                .rsplit('/')
                .next()
                .unwrap_or("")
                .to_string();
            let ids: Vec<u64> = match last.parse::<u64>() {
                Ok(id) => vec![id],
                Err(_) if !last.contains('*') => {
                    let _ = query.reply_err(format!("not a track id: {last:?}")).await;
                    continue;
                }
                Err(_) => sh
                    .lock()
                    .map(|s| {
                        s.history
                            .frames()
                            .back()
                            .map(|f| f.tracks.iter().map(|t| t.id).collect())
                            .unwrap_or_default()
                    })
                    .unwrap_or_default(),
            };
            for id in ids {
                let entries = sh.lock().map(|s| s.history.track(id)).unwrap_or_default();
                if entries.is_empty() {
                    continue;
                }
                let h = TrackHistory {
                    version: SCHEMA_VERSION,
                    site: k.site.clone(),
                    id,
                    entries,
                };
                let _ = query
                    .reply(k.track(&id.to_string()), wire::encode(&h))
                    .encoding(Encoding::APPLICATION_CBOR)
                    .await;
            }
        }
    }));
    // status
    let q = session
        .declare_queryable(keys.status())
        .await
        .map_err(zerr)?;
    let (sh, key) = (shared, keys.status());
    tasks.push(tokio::spawn(async move {
        while let Ok(query) = q.recv_async().await {
            let bytes = sh
                .lock()
                .map(|s| wire::encode(&s.status))
                .unwrap_or_default();
            let _ = query
                .reply(&key, bytes)
                .encoding(Encoding::APPLICATION_CBOR)
                .await;
        }
    }));
    Ok(Queryables(tasks))
}
