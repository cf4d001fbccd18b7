//! The service's inputs: the subscriptions (detection batches, liveliness), the channels they
//! feed, and each message decoded, checked and handed to the synchroniser.

use super::limits::{CALIB_QUERY_TIMEOUT, MAX_CAMERAS, MAX_SENSOR_NAMES, MIN_QUEUE};
use super::state::{LidarFrame, State, wall_ns};
use crate::error::{Error, Result};
use crate::net::convert::{camera_from_calib, detection2d, detection3d};
use crate::net::keys::Keys;
use crate::net::sync::{DropReason, Stamped};
use crate::net::wire::{self, Boxes2DBatch, Boxes3DBatch, CameraCalib, TrackFrame};
use crate::tracking::detection::ClassId;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;
use tokio::sync::mpsc;
use zenoh::sample::SampleKind;

/// A detection batch as it arrived.
pub enum Input {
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
    /// Another site's track frame (`[remote] tracks`).
    Remote { key: String, bytes: Vec<u8> },
    /// A message over the size limit, not copied.
    Oversize { len: usize },
}

/// Rare control events, on their own unbounded channel so that none is lost to a full data
/// queue.
pub enum Control {
    Calib { sensor: String, bytes: Vec<u8> },
    CameraAlive { sensor: String, present: bool },
    LidarAlive { sensor: String, present: bool },
}

/// The declared subscriptions and the receiving ends of their channels. Dropping it
/// undeclares the subscriptions.
pub struct Inputs {
    pub data: mpsc::Receiver<Input>,
    pub control: mpsc::UnboundedReceiver<Control>,
    /// For calibration replies (see [`ask_calib`]).
    pub control_tx: mpsc::UnboundedSender<Control>,
    /// Batches dropped because the data queue was full.
    pub overflow: Arc<AtomicU64>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Inputs {
    /// Subscribes to the site's `lidar/*/boxes3d`, `camera/*/boxes2d`, the cameras' and
    /// LiDARs' liveliness tokens and, with `remote`, other sites' track frames on that key
    /// expression. Batches go through a queue of `queue` messages (fuller: dropped and
    /// counted); messages over `max_bytes` are not copied.
    pub async fn declare(
        session: &zenoh::Session,
        keys: &Keys,
        queue: usize,
        max_bytes: usize,
        remote: Option<&str>,
    ) -> Result<Inputs> {
        let (tx, data) = mpsc::channel::<Input>(queue.max(MIN_QUEUE));
        let overflow = Arc::new(AtomicU64::new(0));
        let mut subscribers = Vec::new();
        let mut feeds = vec![
            (Feed::Lidar, keys.lidar_boxes("*")),
            (Feed::Camera, keys.camera_boxes("*")),
        ];
        feeds.extend(remote.map(|k| (Feed::Remote, k.to_string())));
        for (feed, key) in feeds {
            let callback = batch_callback(tx.clone(), overflow.clone(), feed, max_bytes);
            let sub = session
                .declare_subscriber(key)
                .callback(callback)
                .await
                .map_err(Error::zenoh)?;
            subscribers.push(sub);
        }
        let (control_tx, control_rx) = mpsc::unbounded_channel::<Control>();
        for role in ["camera", "lidar"] {
            let ctl = control_tx.clone();
            let sub = session
                .liveliness()
                .declare_subscriber(keys.alive(role, "*"))
                .history(true)
                .callback(move |s: zenoh::sample::Sample| {
                    let sensor = s.key_expr().as_str().rsplit('/').next();
                    let sensor = sensor.unwrap_or("").to_string();
                    let present = s.kind() == SampleKind::Put;
                    let _ = ctl.send(if role == "camera" {
                        Control::CameraAlive { sensor, present }
                    } else {
                        Control::LidarAlive { sensor, present }
                    });
                })
                .await
                .map_err(Error::zenoh)?;
            subscribers.push(sub);
        }
        Ok(Inputs {
            data,
            control: control_rx,
            control_tx,
            overflow,
            _subscribers: subscribers,
        })
    }
}

/// What a data subscription carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feed {
    Lidar,
    Camera,
    Remote,
}

/// The callback of a batch subscription: the sample into the data queue, or counted when the
/// queue is full.
fn batch_callback(
    tx: mpsc::Sender<Input>,
    overflow: Arc<AtomicU64>,
    feed: Feed,
    max_bytes: usize,
) -> impl Fn(zenoh::sample::Sample) + Send + Sync + 'static {
    move |sample: zenoh::sample::Sample| {
        let len = sample.payload().len();
        let input = if len > max_bytes {
            Input::Oversize { len }
        } else {
            let key = sample.key_expr().as_str().to_string();
            let bytes = sample.payload().to_bytes().into_owned();
            let arrival = Instant::now();
            match feed {
                Feed::Camera => Input::Camera {
                    key,
                    bytes,
                    arrival,
                },
                Feed::Lidar => Input::Lidar {
                    key,
                    bytes,
                    arrival,
                },
                Feed::Remote => Input::Remote { key, bytes },
            }
        };
        if tx.try_send(input).is_err() {
            overflow.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Asks the camera `sensor` (`*`: every camera) for its calibration; the replies come back as
/// [`Control::Calib`].
pub fn ask_calib(
    session: &zenoh::Session,
    keys: &Keys,
    sensor: &str,
    tx: &mpsc::UnboundedSender<Control>,
) {
    let session = session.clone();
    let sel = keys.camera_calib(sensor);
    let tx = tx.clone();
    tokio::spawn(async move {
        let Ok(replies) = session.get(&sel).timeout(CALIB_QUERY_TIMEOUT).await else {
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

impl State {
    /// Handles a detection batch; returns a camera whose calibration should be asked for.
    pub fn on_input(&mut self, m: Input) -> Option<String> {
        match m {
            Input::Lidar {
                key,
                bytes,
                arrival,
            } => {
                self.on_lidar(&key, &bytes, arrival);
                None
            }
            Input::Camera {
                key,
                bytes,
                arrival,
            } => self.on_camera(&key, &bytes, arrival),
            Input::Remote { key, bytes } => {
                self.on_remote(&key, &bytes);
                None
            }
            Input::Oversize { len } => {
                self.rejections.reject("too_large", &format!("{len} bytes"));
                None
            }
        }
    }

    /// Handles a control event; returns a camera whose calibration should be asked for.
    pub fn on_control(&mut self, c: Control) -> Option<String> {
        match c {
            Control::Calib { sensor, bytes } => {
                self.on_calib(&sensor, &bytes);
                None
            }
            Control::CameraAlive { sensor, present } => self.on_alive(&sensor, present),
            Control::LidarAlive { sensor, present } => {
                if !present {
                    self.sync.lidar_gone(&sensor);
                }
                None
            }
        }
    }

    /// The tracker's class of a class name, or the message is counted `unknown_class`.
    fn class_of(&mut self, name: &str, key: &str) -> Option<ClassId> {
        let c = self.stepper.tracker.config().class_id(name);
        if c.is_none() {
            let detail = format!("{key}: class {name:?}");
            self.rejections.reject("unknown_class", &detail);
        }
        c
    }

    /// A batch decoded and checked to come from the sensor its key names; else counted.
    fn decode_batch<M: wire::Message>(
        &mut self,
        key: &str,
        bytes: &[u8],
        sensor: fn(&M) -> &str,
    ) -> Option<M> {
        let b: M = match wire::decode(bytes, &self.limits) {
            Ok(b) => b,
            Err(e) => {
                self.rejections.decode_error(key, &e);
                return None;
            }
        };
        if Keys::sensor_of(key) != Some(sensor(&b)) {
            let detail = format!("{key}: sensor {:?} does not match the key", sensor(&b));
            self.rejections.reject("invalid_value", &detail);
            return None;
        }
        Some(b)
    }

    /// A LiDAR sweep: decoded, its classes resolved, into the synchroniser.
    fn on_lidar(&mut self, key: &str, bytes: &[u8], arrival: Instant) {
        let Some(b) = self.decode_batch(key, bytes, |b: &Boxes3DBatch| b.sensor.as_str()) else {
            return;
        };
        if let Some(detail) = self.wrong_frame(&b) {
            self.rejections
                .reject("wrong_frame", &format!("{key}: {detail}"));
            return;
        }
        let mut dets = Vec::with_capacity(b.boxes.len());
        for m in &b.boxes {
            if let Some(class) = self.class_of(&m.class, key) {
                dets.push(detection3d(m, class));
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
            self.rejections.sync_drop(key, d);
        }
    }

    /// Why a sweep's frames are not the site's (`[frames]`: its boxes in the ego frame, its
    /// pose into the world frame where it names one), if they are not.
    fn wrong_frame(&self, b: &Boxes3DBatch) -> Option<String> {
        let f = &self.frames;
        if b.frame_id != f.ego {
            return Some(format!("boxes in {:?}, expected {:?}", b.frame_id, f.ego));
        }
        match &b.pose_frame {
            Some(p) if *p != f.world => Some(format!("pose into {p:?}, expected {:?}", f.world)),
            _ => None,
        }
    }

    /// A camera batch: decoded, its classes resolved, into the synchroniser. A batch of a
    /// camera without calibration is dropped; returns the camera when its calibration should
    /// be asked for (at most every `CALIB_RETRY` per camera).
    fn on_camera(&mut self, key: &str, bytes: &[u8], arrival: Instant) -> Option<String> {
        let b = self.decode_batch(key, bytes, |b: &Boxes2DBatch| b.sensor.as_str())?;
        let Some(&cam) = self.cameras.index.get(&b.sensor) else {
            self.sync.reject(DropReason::UnknownCamera);
            self.rejections.sync_drop(key, DropReason::UnknownCamera);
            return self.cameras.should_ask_calib(&b.sensor).then_some(b.sensor);
        };
        let mut dets = Vec::with_capacity(b.boxes.len());
        for m in &b.boxes {
            if let Some(class) = self.class_of(&m.class, key) {
                dets.push(detection2d(m, class));
            }
        }
        let s = Stamped {
            seq: b.seq,
            capture_ns: b.capture_ns,
            arrival,
            msg: dets,
        };
        if let Err(d) = self.sync.push_camera(cam, s, wall_ns()) {
            self.rejections.sync_drop(key, d);
        }
        None
    }

    /// Another site's track frame: decoded strictly, this site's own skipped, its tracks into
    /// our world through the shared map frame (docs/algorithm.md §12); refusals counted.
    fn on_remote(&mut self, key: &str, bytes: &[u8]) {
        let f: TrackFrame = match wire::decode(bytes, &self.limits) {
            Ok(f) => f,
            Err(e) => return self.rejections.decode_error(key, &e),
        };
        if f.site == self.keys.site {
            return;
        }
        let Some(ours) = &self.stepper.map else {
            return;
        };
        let cfg = self.stepper.tracker.config();
        let taken = self.remote.take(&f, ours, |c| cfg.class_id(c));
        if let Err(r) = taken {
            self.rejections.reject(r.kind(), key);
        }
    }

    /// A camera's calibration: a new camera joins the tracker's rig and the synchroniser (at
    /// most [`MAX_CAMERAS`]); a known one is recalibrated.
    fn on_calib(&mut self, sensor: &str, bytes: &[u8]) {
        let c: CameraCalib = match wire::decode(bytes, &self.limits) {
            Ok(c) => c,
            Err(e) => {
                let key = self.keys.camera_calib(sensor);
                return self.rejections.decode_error(&key, &e);
            }
        };
        if c.sensor != sensor {
            let detail = format!("calibration of {sensor:?} names {:?}", c.sensor);
            return self.rejections.reject("invalid_value", &detail);
        }
        let cam = camera_from_calib(&c);
        if let Some(&i) = self.cameras.index.get(sensor) {
            return self.stepper.tracker.set_camera(i, cam);
        }
        if self.cameras.names.len() >= MAX_CAMERAS {
            return self.rejections.reject("too_many_cameras", sensor);
        }
        let i = self.stepper.tracker.add_camera(cam);
        let j = self.sync.add_camera();
        debug_assert_eq!(i, j);
        self.cameras.add(sensor);
        if self.cameras.tokens.contains(sensor) {
            self.sync.camera_present(i);
        }
        tracing::info!("camera {sensor} calibrated ({}×{})", c.width, c.height);
    }

    /// A camera's liveliness token appeared or went; returns a camera whose calibration should
    /// be asked for.
    fn on_alive(&mut self, sensor: &str, present: bool) -> Option<String> {
        if present {
            if self.cameras.tokens.len() < MAX_SENSOR_NAMES {
                self.cameras.tokens.insert(sensor.to_string());
            }
        } else {
            self.cameras.tokens.remove(sensor);
        }
        match (self.cameras.index.get(sensor).copied(), present) {
            (Some(i), true) => {
                self.sync.camera_present(i);
                tracing::info!("camera {sensor} is back");
                Some(sensor.to_string())
            }
            (Some(i), false) => {
                self.sync.camera_gone(i);
                self.cameras.gone[i] += 1;
                tracing::warn!("camera {sensor} went away");
                None
            }
            (None, true) => Some(sensor.to_string()),
            (None, false) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::service::ServiceConfig;
    use crate::net::service::frames::{FramesConfig, MapConfig};
    use crate::net::wire::{Box3DMsg, Pose, SCHEMA_VERSION};

    fn sweep(seq: u64, frame_id: &str, pose_frame: Option<&str>) -> Input {
        let b = Boxes3DBatch {
            version: SCHEMA_VERSION,
            sensor: "velodyne".into(),
            seq,
            capture_ns: 1_000_000_000 + seq * 100_000_000,
            frame_id: frame_id.into(),
            ego_pose: Pose::IDENTITY,
            boxes: vec![Box3DMsg {
                class: "car".into(),
                score: 5.0,
                center: [10.0, 2.0, 0.8],
                size: [4.0, 1.8, 1.5],
                yaw: 0.0,
                velocity: None,
            }],
            pose_frame: pose_frame.map(String::from),
        };
        Input::Lidar {
            key: "eagermot/t/lidar/velodyne/boxes3d".into(),
            bytes: wire::encode(&b),
            arrival: Instant::now(),
        }
    }

    fn state(frames: FramesConfig) -> State {
        let mut cfg = ServiceConfig::kitti();
        cfg.frames = frames;
        let keys = Keys::new("eagermot", "t");
        State::new(&cfg, keys, Arc::new(AtomicU64::new(0)), 1)
    }

    /// `[frames] ego` and `world`: a sweep whose boxes are in another frame, or whose pose
    /// maps into another world, is rejected and counted `wrong_frame`; one that names no pose
    /// frame is taken; the track frames are named after the world.
    #[test]
    fn each_frames_setting_takes_effect() {
        let frames = FramesConfig {
            ego: "velodyne".into(),
            world: "odom".into(),
            map: None,
        };
        let mut st = state(frames);
        for (seq, frame_id, pose_frame) in [
            (0, "base_link", None),
            (1, "velodyne", Some("map")),
            (2, "velodyne", Some("odom")),
            (3, "velodyne", None),
        ] {
            st.on_input(sweep(seq, frame_id, pose_frame));
        }
        let rejected = st.status(Instant::now()).rejected;
        assert_eq!(rejected.get("wrong_frame"), Some(&2), "{rejected:?}");
        let mut steps = Vec::new();
        while let Some(f) = st
            .sync
            .poll(Instant::now() + std::time::Duration::from_secs(1))
        {
            steps.push(st.step(f));
        }
        assert_eq!(steps.len(), 2);
        assert!(
            steps
                .iter()
                .all(|f| f.frame_id == "odom" && f.map.is_none())
        );

        // The defaults: base_link, world.
        let mut st = state(FramesConfig::default());
        st.on_input(sweep(0, "base_link", Some("world")));
        st.on_input(sweep(1, "velodyne", None));
        let rejected = st.status(Instant::now()).rejected;
        assert_eq!(rejected.get("wrong_frame"), Some(&1), "{rejected:?}");
    }

    /// `[frames.map]`: every track frame carries the map frame, its `from_world` the
    /// configured placement (a world turned 90° at the map's origin: the world's +x is north).
    #[test]
    fn the_map_setting_reaches_every_track_frame() {
        let frames = FramesConfig {
            map: Some(MapConfig {
                name: "utm-free-map".into(),
                origin: [49.011, 8.4235, 112.9],
                world_origin: [49.011, 8.4235, 112.9],
                world_rpy_deg: [0.0, 0.0, 90.0],
            }),
            ..FramesConfig::default()
        };
        let mut st = state(frames);
        st.on_input(sweep(0, "base_link", None));
        let f = st
            .sync
            .poll(Instant::now() + std::time::Duration::from_secs(1));
        let tf = st.step(f.expect("a step"));
        let map = tf.map.clone().expect("the map frame");
        assert_eq!(map.frame_id, "utm-free-map");
        assert_eq!(map.origin, [49.011, 8.4235, 112.9]);
        let m = map.from_world.to_matrix();
        let north = m * nalgebra::Vector4::new(1.0, 0.0, 0.0, 1.0);
        assert!((north.xyz() - nalgebra::Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-9);
        // And it survives the wire's strict decoding.
        let back: crate::net::wire::TrackFrame =
            wire::decode(&wire::encode(&tf), &st.limits).expect("decodes");
        assert_eq!(back.map.map(|m| m.frame_id), Some("utm-free-map".into()));
    }
}
