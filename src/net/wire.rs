//! Wire messages and their codec: CBOR (RFC 8949) through serde, one entry point each way.
//!
//! Every message carries `version` ([`SCHEMA_VERSION`]). Decoding is strict: a size limit
//! before anything is parsed, unknown fields, a wrong version, trailing bytes after the one
//! CBOR item, non-finite numbers and out-of-range values are all errors. Boxes are REP-103
//! (x forward, y left, z up, yaw about +z, geometric centre, size = length, width, height in
//! metres). Times are capture times in nanoseconds on the sensor host's clock.
//! `docs/wire.md` documents every field for clients in other languages.

use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::collections::BTreeMap;

pub use crate::tracking::tracker::TrackSource;

/// The schema version every message carries.
pub const SCHEMA_VERSION: u32 = 1;

/// Limits applied while decoding untrusted input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest encoded message, bytes.
    pub max_bytes: usize,
    /// Most boxes in one batch (or tracks in one frame).
    pub max_items: usize,
    /// Largest box dimension, metres (an absurd size is an error).
    pub max_size_m: f64,
    /// Largest distance of a box centre from the ego origin, metres.
    pub max_range_m: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_bytes: 4 << 20,
            max_items: 10_000,
            max_size_m: 50.0,
            max_range_m: 10_000.0,
        }
    }
}

/// Why a message was rejected. Each kind is counted separately by the tracker's status.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("message of {0} bytes is over the limit of {1}")]
    TooLarge(usize, usize),
    #[error("not a valid message: {0}")]
    Malformed(String),
    #[error("{0} bytes after the end of the message")]
    TrailingBytes(usize),
    #[error("schema version {0}, expected {SCHEMA_VERSION}")]
    Version(u32),
    #[error("non-finite number in {0}")]
    NonFinite(&'static str),
    #[error("invalid value: {0}")]
    Invalid(String),
    #[error("{0} items, over the limit of {1}")]
    TooManyItems(usize, usize),
}

impl DecodeError {
    /// A short stable name of the kind, for counters.
    pub fn kind(&self) -> &'static str {
        match self {
            DecodeError::TooLarge(..) => "too_large",
            DecodeError::Malformed(_) => "malformed",
            DecodeError::TrailingBytes(_) => "trailing_bytes",
            DecodeError::Version(_) => "wrong_version",
            DecodeError::NonFinite(_) => "non_finite",
            DecodeError::Invalid(_) => "invalid_value",
            DecodeError::TooManyItems(..) => "too_many_items",
        }
    }
}

/// A rigid pose: translation (m) and unit quaternion `[w, x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    pub translation: [f64; 3],
    pub rotation: [f64; 4],
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        translation: [0.0; 3],
        rotation: [1.0, 0.0, 0.0, 0.0],
    };
}

/// An oriented 3D box on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Box3DMsg {
    /// Class name as in the tracker's configuration (`car`, `pedestrian`, ...).
    pub class: String,
    pub score: f64,
    /// Geometric centre, metres, in the batch's frame.
    pub center: [f64; 3],
    /// Length (along the heading), width, height, metres; all > 0.
    pub size: [f64; 3],
    /// Heading about +z, radians.
    pub yaw: f64,
    /// Velocity over the ground (vx, vy), m/s, in the batch's frame, where the detector
    /// estimates one; at most [`MAX_SPEED_MPS`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 2]>,
}

/// The fastest velocity a 3D box may carry, m/s (540 km/h).
pub const MAX_SPEED_MPS: f64 = 150.0;

/// A 2D detection on the wire.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Box2DMsg {
    pub class: String,
    pub score: f64,
    /// `[x1, y1, x2, y2]`, pixels, `x1 < x2`, `y1 < y2`.
    pub bbox: [f64; 4],
    /// Optional segmentation mask (COCO RLE string), carried through untouched.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
}

/// One LiDAR sweep's 3D detections: `<prefix>/<site>/lidar/<sensor>/boxes3d`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boxes3DBatch {
    pub version: u32,
    pub sensor: String,
    /// Increases by one per sweep.
    pub seq: u64,
    /// Capture time, ns, sensor host clock.
    pub capture_ns: u64,
    /// The frame the boxes are in (the ego frame, e.g. `base_link`).
    pub frame_id: String,
    /// Ego pose at capture time: ego → world (identity for a static roadside unit).
    pub ego_pose: Pose,
    pub boxes: Vec<Box3DMsg>,
    /// The frame `ego_pose` maps into, where the sender names it (e.g. `world`, `map`); the
    /// tracker rejects a batch whose frame is not its world frame (docs/wire.md §3.7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_frame: Option<String>,
}

/// One image's 2D detections: `<prefix>/<site>/camera/<sensor>/boxes2d`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boxes2DBatch {
    pub version: u32,
    pub sensor: String,
    pub seq: u64,
    pub capture_ns: u64,
    pub boxes: Vec<Box2DMsg>,
}

/// A camera's calibration: answered on `<prefix>/<site>/camera/<sensor>/calib`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraCalib {
    pub version: u32,
    pub sensor: String,
    /// 3×4 projection of optical-frame points (x right, y down, z forward), row-major.
    pub projection: [f64; 12],
    /// Ego → optical frame, 4×4 row-major.
    pub cam_from_ego: [f64; 16],
    pub width: u32,
    pub height: u32,
    /// The ground plane's height in the ego frame (`z = ground_z`, metres), where the rig
    /// knows it: image-first tracks use it (docs/algorithm.md §10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_z: Option<f64>,
}

/// Where a track's latest update came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpdateMsg {
    Born,
    #[serde(rename = "3d")]
    ThreeD,
    #[serde(rename = "2d")]
    TwoD,
    Predicted,
    /// Another site's track alone (docs/algorithm.md §12).
    Remote,
}

impl UpdateMsg {
    /// The name as on the wire (`born`, `3d`, `2d`, `predicted`).
    pub fn name(self) -> &'static str {
        match self {
            UpdateMsg::Born => "born",
            UpdateMsg::ThreeD => "3d",
            UpdateMsg::TwoD => "2d",
            UpdateMsg::Predicted => "predicted",
            UpdateMsg::Remote => "remote",
        }
    }
}

/// One track in a track frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackMsg {
    /// Unique per site, also across tracker restarts.
    pub id: u64,
    pub class: String,
    pub score: f64,
    pub confirmed: bool,
    /// Box in the world frame of the site.
    pub center: [f64; 3],
    pub size: [f64; 3],
    pub yaw: f64,
    /// m/s, world frame.
    pub velocity: [f64; 3],
    pub hits: u32,
    pub age: u32,
    pub time_since_update: u32,
    pub time_since_2d_update: u32,
    pub update: UpdateMsg,
    /// Camera of this frame's 2D match and its box, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bbox2d: Option<[f64; 4]>,
    /// `image` for an image-first track whose 3D box is the monocular estimate
    /// (docs/algorithm.md §10); omitted (or `lidar`) for a track of 3D detections.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<TrackSource>,
    /// The standard deviations of the box centre's position (x, y, z; m, world frame), from the
    /// tracker's filter: how well the site knows where the object is (a coasting track's grow
    /// each step). Another site weighs this track by it (docs/algorithm.md §12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_sigma: Option<[f64; 3]>,
}

/// One tracking step's output: `<prefix>/<site>/tracks`. It holds the tracks reported in this
/// step (the score rule's: confirmed tracks updated in this step, and briefly unmatched ones
/// where a class has `report_coasting`), not every live track.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackFrame {
    pub version: u32,
    pub site: String,
    /// Tracking step number, from 0.
    pub step: u64,
    /// Capture time of the LiDAR sweep (or camera batch) that drove the step, ns.
    pub capture_ns: u64,
    /// The LiDAR batch's sequence number, if a sweep drove the step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lidar_seq: Option<u64>,
    /// Cameras whose batches were fused in this step.
    pub cameras: Vec<String>,
    /// `world` (tracking in a world frame, `ego_pose` maps ego → world), or `ego` when the
    /// tracker runs without ego-motion compensation (`ego_pose` is then the identity).
    pub frame_id: String,
    /// The ego pose used for this step (ego → world), so that clients can bring the tracks
    /// into the ego frame.
    pub ego_pose: Pose,
    pub tracks: Vec<TrackMsg>,
    /// Reports for earlier steps, published late: the tracks of a class with `backfill` that
    /// this step confirmed, in the earlier steps where they were matched (docs/wire.md §3.4).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub late: Vec<LateTrack>,
    /// The shared map frame, where the site knows where it is (docs/wire.md §3.7).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<MapFrame>,
}

/// A shared map frame: east-north-up at a geodetic origin, and where the site's world frame
/// lies in it (`p_map = R·p_world + t`; docs/wire.md §3.7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFrame {
    /// The map frame's name (e.g. `map`).
    pub frame_id: String,
    /// Its origin: latitude (°), longitude (°), height above the WGS-84 ellipsoid (m).
    pub origin: [f64; 3],
    /// The site's world frame → the map frame.
    pub from_world: Pose,
}

impl MapFrame {
    /// A finite origin on the Earth and a unit rotation.
    fn check(&self) -> Result<(), DecodeError> {
        finite(&self.origin, "map.origin")?;
        let [lat, lon, alt] = self.origin;
        if !crate::tracking::geodesy::Geodetic::new(lat, lon, alt).is_plausible() {
            return Err(DecodeError::Invalid(format!(
                "map.origin {:?} is not a latitude, longitude and height",
                self.origin
            )));
        }
        check_pose(&self.from_world)
    }
}

/// A track as it was reported for an earlier step (see [`TrackFrame::late`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LateTrack {
    /// The earlier step.
    pub step: u64,
    /// That step's LiDAR sequence number, if a sweep drove it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lidar_seq: Option<u64>,
    /// That step's ego pose (ego → world).
    pub ego_pose: Pose,
    pub track: TrackMsg,
}

/// One track's recent history: answered on `<prefix>/<site>/tracks/<id>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackHistory {
    pub version: u32,
    pub site: String,
    pub id: u64,
    /// `(capture_ns, track)` for each recent frame the track was reported in, oldest first.
    pub entries: Vec<(u64, TrackMsg)>,
}

/// One camera as the tracker sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraStatus {
    pub sensor: String,
    /// Its liveliness token is present, or it sent a batch within the camera timeout.
    pub alive: bool,
    /// Batches accepted.
    pub batches: u64,
    /// Batches fused into a step.
    pub fused: u64,
    /// Batches dropped, by reason (`late`, `unmatched`, `duplicate_seq`, ...).
    pub dropped: BTreeMap<String, u64>,
    /// Times the camera's liveliness token went away.
    pub gone: u64,
    /// Times its sequence started afresh while its token stayed (a restart; docs/wire.md §6).
    pub restarts: u64,
    /// Batches it numbered that never arrived (gaps in its `seq`; docs/wire.md §6). Absent in
    /// the status of an older tracker: 0.
    #[serde(default)]
    pub missed: u64,
}

/// Latency from the arrival of a step's last input to the publication of its track frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatencyStatus {
    /// Steps measured (the most recent ones, at most 10 000).
    pub count: u64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// The tracker's status: answered on `<prefix>/<site>/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Status {
    pub version: u32,
    pub site: String,
    pub uptime_s: f64,
    pub steps: u64,
    /// Steps driven by cameras alone (no LiDAR sweep).
    pub camera_only_steps: u64,
    pub tracks_active: u64,
    pub lidar_batches: u64,
    /// Times a LiDAR's sequence started afresh while its token stayed (docs/wire.md §6).
    pub lidar_restarts: u64,
    /// Times a LiDAR's liveliness token went away (absent in an older tracker's status: 0).
    #[serde(default)]
    pub lidar_gone: u64,
    /// Sweeps numbered by a LiDAR that never arrived (gaps in its `seq`; absent: 0).
    #[serde(default)]
    pub lidar_missed: u64,
    pub cameras: Vec<CameraStatus>,
    /// Every rejected or dropped input, by kind (decode errors, sync drops, unknown classes).
    pub rejected: BTreeMap<String, u64>,
    pub latency: LatencyStatus,
    /// Per remote site whose track frames this tracker takes (`[remote] tracks`; §3.8).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub remote: BTreeMap<String, RemoteSiteStatus>,
}

/// For `skip_serializing_if`: a zero count is left out.
fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// How a tracker uses one remote site's track frames (docs/algorithm.md §12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RemoteSiteStatus {
    /// Frames taken (in the same map frame).
    pub frames: u64,
    /// Its tracks update and start tracks: compared often enough and not ignored.
    pub used: bool,
    /// Its tracks disagree with ours too often: not used.
    pub ignored: bool,
    /// Its tracks compared with ours, and how many of those disagreed.
    pub compared: u64,
    pub disagreed: u64,
    /// Steps at which its latest frame was more than `max_age_s` old or ahead (gone quiet,
    /// or its clock is off), so not used.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stale: u64,
}

/// The recorder's status: answered on `<prefix>/@recorder/<name>/status` (docs/wire.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecorderStatus {
    pub version: u32,
    /// The recorder's name (the `<name>` of its status key).
    pub name: String,
    /// The sites it subscribes to: a site name or `*`.
    pub sites: String,
    pub uptime_s: f64,
    /// Frames in the database now, by site.
    pub frames: BTreeMap<String, u64>,
    /// Capture times of the oldest and the newest frame in the database (0 when empty).
    pub oldest_capture_ns: u64,
    pub newest_capture_ns: u64,
    /// Bytes on disk: the database file and its write-ahead log.
    pub file_bytes: u64,
    /// Since this run started: frames received (accepted), committed to the database, and
    /// deleted by the retention.
    pub received: u64,
    pub committed: u64,
    pub deleted: u64,
    /// Every message refused or lost since this run started, by kind (`malformed`,
    /// `invalid_value`, `queue_full`, `write_failed`, …).
    pub rejected: BTreeMap<String, u64>,
}

/// Every message type, for the codec's generic checks.
pub trait Message: Serialize + DeserializeOwned {
    const NAME: &'static str;
    fn version(&self) -> u32;
    /// Checks values after decoding (finite numbers, sizes, counts).
    fn validate(&self, limits: &Limits) -> Result<(), DecodeError>;
}

fn finite<const N: usize>(v: &[f64; N], what: &'static str) -> Result<(), DecodeError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(DecodeError::NonFinite(what))
    }
}

fn count(n: usize, l: &Limits) -> Result<(), DecodeError> {
    if n > l.max_items {
        Err(DecodeError::TooManyItems(n, l.max_items))
    } else {
        Ok(())
    }
}

fn check_pose(p: &Pose) -> Result<(), DecodeError> {
    finite(&p.translation, "ego_pose.translation")?;
    finite(&p.rotation, "ego_pose.rotation")?;
    let n: f64 = p.rotation.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (n - 1.0).abs() > 1e-3 {
        return Err(DecodeError::Invalid(format!(
            "ego_pose.rotation is not a unit quaternion (norm {n})"
        )));
    }
    Ok(())
}

fn check_box3d(b: &Box3DMsg, l: &Limits) -> Result<(), DecodeError> {
    finite(&b.center, "boxes.center")?;
    finite(&b.size, "boxes.size")?;
    finite(&[b.yaw, b.score], "boxes.yaw/score")?;
    if let Some(v) = &b.velocity {
        finite(v, "boxes.velocity")?;
        if v[0].hypot(v[1]) > MAX_SPEED_MPS {
            return Err(DecodeError::Invalid(format!(
                "box velocity {v:?} faster than {MAX_SPEED_MPS} m/s"
            )));
        }
    }
    if b.size.iter().any(|s| *s <= 0.0 || *s > l.max_size_m) {
        return Err(DecodeError::Invalid(format!(
            "box size {:?} outside (0, {}] m",
            b.size, l.max_size_m
        )));
    }
    if b.center.iter().map(|c| c * c).sum::<f64>().sqrt() > l.max_range_m {
        return Err(DecodeError::Invalid(format!(
            "box centre {:?} beyond {} m",
            b.center, l.max_range_m
        )));
    }
    Ok(())
}

impl Message for Boxes3DBatch {
    const NAME: &'static str = "boxes3d";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, l: &Limits) -> Result<(), DecodeError> {
        count(self.boxes.len(), l)?;
        check_pose(&self.ego_pose)?;
        self.boxes.iter().try_for_each(|b| check_box3d(b, l))
    }
}

impl Message for Boxes2DBatch {
    const NAME: &'static str = "boxes2d";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, l: &Limits) -> Result<(), DecodeError> {
        count(self.boxes.len(), l)?;
        for b in &self.boxes {
            finite(&b.bbox, "boxes.bbox")?;
            finite(&[b.score], "boxes.score")?;
            let [x1, y1, x2, y2] = b.bbox;
            if x2 <= x1 || y2 <= y1 || x1.abs().max(x2.abs()).max(y1.abs()).max(y2.abs()) > 1e6 {
                return Err(DecodeError::Invalid(format!(
                    "2D box {:?} is empty, inverted or absurd",
                    b.bbox
                )));
            }
        }
        Ok(())
    }
}

impl Message for CameraCalib {
    const NAME: &'static str = "calib";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, _l: &Limits) -> Result<(), DecodeError> {
        finite(&self.projection, "projection")?;
        finite(&self.cam_from_ego, "cam_from_ego")?;
        if let Some(z) = self.ground_z {
            finite(&[z], "ground_z")?;
        }
        if self.width == 0 || self.height == 0 || self.width > 100_000 || self.height > 100_000 {
            return Err(DecodeError::Invalid(format!(
                "image size {}×{}",
                self.width, self.height
            )));
        }
        Ok(())
    }
}

impl Message for TrackFrame {
    const NAME: &'static str = "tracks";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, l: &Limits) -> Result<(), DecodeError> {
        count(self.tracks.len(), l)?;
        count(self.late.len(), l)?;
        for t in self
            .tracks
            .iter()
            .chain(self.late.iter().map(|lt| &lt.track))
        {
            finite(&t.center, "tracks.center")?;
            finite(&t.size, "tracks.size")?;
            finite(&t.velocity, "tracks.velocity")?;
            finite(&[t.yaw, t.score], "tracks.yaw/score")?;
        }
        for lt in &self.late {
            check_pose(&lt.ego_pose)?;
        }
        if let Some(m) = &self.map {
            m.check()?;
        }
        check_pose(&self.ego_pose)
    }
}

impl Message for TrackHistory {
    const NAME: &'static str = "track_history";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, l: &Limits) -> Result<(), DecodeError> {
        count(self.entries.len(), l)
    }
}

impl Message for Status {
    const NAME: &'static str = "status";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, l: &Limits) -> Result<(), DecodeError> {
        count(self.cameras.len(), l)
    }
}

impl Message for RecorderStatus {
    const NAME: &'static str = "recorder_status";
    fn version(&self) -> u32 {
        self.version
    }
    fn validate(&self, l: &Limits) -> Result<(), DecodeError> {
        finite(&[self.uptime_s], "uptime_s")?;
        count(self.frames.len(), l)
    }
}

/// Encodes a message as CBOR.
pub fn encode<M: Message>(m: &M) -> Vec<u8> {
    let mut out = Vec::with_capacity(256);
    // Writing into a Vec cannot fail for these plain types.
    if let Err(e) = ciborium::into_writer(m, &mut out) {
        // Unreachable for our message types (no maps with non-string keys, no I/O errors).
        debug_assert!(false, "CBOR encoding of {} failed: {e}", M::NAME);
        out.clear();
    }
    out
}

/// Decodes one message strictly: size limit, exactly one CBOR item, known fields only, the
/// schema version, finite numbers and sane values.
pub fn decode<M: Message>(bytes: &[u8], limits: &Limits) -> Result<M, DecodeError> {
    if bytes.len() > limits.max_bytes {
        return Err(DecodeError::TooLarge(bytes.len(), limits.max_bytes));
    }
    let m = match fast_parse::<M>(bytes) {
        Some(m) => m,
        None => with_scratch(|scratch| reference_parse::<M>(bytes, scratch))?,
    };
    if m.version() != SCHEMA_VERSION {
        return Err(DecodeError::Version(m.version()));
    }
    m.validate(limits)?;
    Ok(m)
}

const SCRATCH_BYTES: usize = 64 * 1024;

thread_local! {
    /// The reference parse's scratch space for text and byte strings (a text longer than this
    /// is read in pieces): one per thread, kept, instead of 64 KiB allocated and zeroed per message.
    static SCRATCH: std::cell::RefCell<Vec<u8>> = std::cell::RefCell::new(vec![0u8; SCRATCH_BYTES]);
}

/// `f` with the thread's scratch space, or a fresh one where it is not available (in use
/// further up this thread's stack, or the thread is ending).
fn with_scratch<T>(f: impl Fn(&mut [u8]) -> T) -> T {
    let fresh = || f(&mut vec![0u8; SCRATCH_BYTES]);
    SCRATCH
        .try_with(|cell| match cell.try_borrow_mut() {
            Ok(mut scratch) => f(&mut scratch),
            Err(_) => fresh(),
        })
        .unwrap_or_else(|_| fresh())
}

/// The parse of a well-formed payload: minicbor-serde over the slice, about twice as fast
/// as ciborium (docs/results.md § "The wire codec"). `None` when it does not take the payload
/// whole — any error, trailing bytes, or what it does not read that ciborium does (CBOR tags,
/// indefinite-length texts, big-number integers) — and then [`reference_parse`] decides and
/// names the error. What this takes, the reference parse takes too, as the same message (test
/// `the_fast_parse_takes_only_what_the_reference_takes`), so the two together accept exactly
/// what ciborium accepts, and every error is ciborium's.
fn fast_parse<M: Message>(bytes: &[u8]) -> Option<M> {
    let mut de = minicbor_serde::Deserializer::new(bytes);
    let m = M::deserialize(&mut de).ok()?;
    (de.decoder().position() == bytes.len()).then_some(m)
}

/// The reference parse, ciborium's: exactly one CBOR item of `M`'s shape, or the error.
fn reference_parse<M: Message>(bytes: &[u8], scratch: &mut [u8]) -> Result<M, DecodeError> {
    let mut rest = bytes;
    let m: M = ciborium::de::from_reader_with_buffer(&mut rest, scratch).map_err(|e| {
        // A message of another schema version may have other fields: say so rather than
        // "malformed" (the version is read only when the typed decode fails, so the common
        // case parses once).
        match version_of(bytes, scratch) {
            Some(v) if v != SCHEMA_VERSION => DecodeError::Version(v),
            _ => DecodeError::Malformed(e.to_string()),
        }
    })?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes(rest.len()));
    }
    Ok(m)
}

/// The `version` field of a CBOR map, whatever its other fields; `None` when there is none.
fn version_of(bytes: &[u8], scratch: &mut [u8]) -> Option<u32> {
    let head = &bytes[..bytes.len().min(VERSION_SCAN_BYTES)];
    let v: VersionProbe = ciborium::de::from_reader_with_buffer(head, scratch).ok()?;
    v.0
}

/// How far into a message [`version_of`] looks for its `version`: the version is read only
/// for a message that failed to decode, and skipping the fields before it costs time (a
/// fuzzed 2 MiB message of nested arrays took ~180 ms to skip whole), so a `version` written
/// after this many bytes is not found and the message counts as malformed (docs/wire.md §1).
const VERSION_SCAN_BYTES: usize = 64 * 1024;

/// The `version` entry of a top-level map, read up to that entry only (the entries after it
/// are not looked at); `None` when the map has none.
struct VersionProbe(Option<u32>);

impl<'de> Deserialize<'de> for VersionProbe {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = VersionProbe;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a map")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<VersionProbe, A::Error> {
                while let Some(key) = map.next_key::<ciborium::Value>()? {
                    if key.as_text() == Some("version") {
                        return Ok(VersionProbe(Some(map.next_value()?)));
                    }
                    map.next_value::<serde::de::IgnoredAny>()?;
                }
                Ok(VersionProbe(None))
            }
        }
        d.deserialize_map(V)
    }
}

/// A car track just born at (1, 2, 0.5) moving +x at 1 m/s, id 3 (unit tests of the messages
/// that carry tracks).
#[cfg(test)]
pub(crate) fn test_track() -> TrackMsg {
    TrackMsg {
        id: 3,
        class: "car".into(),
        score: 0.9,
        confirmed: false,
        center: [1.0, 2.0, 0.5],
        size: [4.0, 1.8, 1.5],
        yaw: 0.2,
        velocity: [1.0, 0.0, 0.0],
        hits: 1,
        age: 1,
        time_since_update: 0,
        time_since_2d_update: 10,
        update: UpdateMsg::Born,
        camera: None,
        bbox2d: None,
        source: None,
        position_sigma: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch() -> Boxes3DBatch {
        Boxes3DBatch {
            version: SCHEMA_VERSION,
            sensor: "velodyne".into(),
            seq: 7,
            capture_ns: 1_000_000_000,
            frame_id: "base_link".into(),
            pose_frame: None,
            ego_pose: Pose::IDENTITY,
            boxes: vec![Box3DMsg {
                class: "car".into(),
                score: 9.5,
                center: [10.0, -2.0, 0.8],
                size: [4.2, 1.8, 1.5],
                yaw: 0.1,
                velocity: None,
            }],
        }
    }

    /// A track frame's map frame is optional, and checked where present: an origin off the
    /// Earth or a rotation that is not one is rejected.
    #[test]
    fn a_map_frame_is_optional_and_checked() {
        let l = Limits::default();
        let frame = |origin: [f64; 3], rotation: [f64; 4]| TrackFrame {
            version: SCHEMA_VERSION,
            site: "s".into(),
            step: 0,
            capture_ns: 0,
            lidar_seq: None,
            cameras: vec![],
            frame_id: "world".into(),
            ego_pose: Pose::IDENTITY,
            tracks: vec![],
            late: vec![],
            map: Some(MapFrame {
                frame_id: "map".into(),
                origin,
                from_world: Pose {
                    translation: [120.0, -35.5, 2.0],
                    rotation,
                },
            }),
        };
        let good = frame([49.011, 8.4235, 112.9], [1.0, 0.0, 0.0, 0.0]);
        assert_eq!(decode::<TrackFrame>(&encode(&good), &l).unwrap(), good);
        for bad in [
            frame([91.0, 8.4, 0.0], [1.0, 0.0, 0.0, 0.0]),
            frame([49.0, -180.5, 0.0], [1.0, 0.0, 0.0, 0.0]),
            frame([49.0, 8.4, 2e5], [1.0, 0.0, 0.0, 0.0]),
            frame([49.0, 8.4, 0.0], [0.5, 0.0, 0.0, 0.0]),
        ] {
            let e = decode::<TrackFrame>(&encode(&bad), &l).unwrap_err();
            assert_eq!(e.kind(), "invalid_value", "{bad:?}");
        }
        let e = decode::<TrackFrame>(
            &encode(&frame([f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])),
            &l,
        );
        assert_eq!(e.unwrap_err().kind(), "non_finite");
    }

    #[test]
    fn a_box_velocity_is_optional_finite_and_bounded() {
        let mut b = batch();
        let bytes = encode(&b);
        assert_eq!(
            decode::<Boxes3DBatch>(&bytes, &Limits::default()),
            Ok(b.clone())
        );
        b.boxes[0].velocity = Some([12.0, -1.0]);
        let bytes = encode(&b);
        assert_eq!(
            decode::<Boxes3DBatch>(&bytes, &Limits::default()),
            Ok(b.clone())
        );
        for bad in [[f64::NAN, 0.0], [200.0, 0.0]] {
            b.boxes[0].velocity = Some(bad);
            assert!(
                decode::<Boxes3DBatch>(&encode(&b), &Limits::default()).is_err(),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn round_trip() {
        let b = batch();
        let bytes = encode(&b);
        assert_eq!(
            decode::<Boxes3DBatch>(&bytes, &Limits::default()).unwrap(),
            b
        );
    }

    /// The thread's scratch space serves every reference parse, a text longer than it too (read
    /// in pieces), and a failed decode leaves it usable.
    #[test]
    fn texts_longer_than_the_scratch_space_and_decodes_after_a_failure() {
        let b = Boxes2DBatch {
            version: SCHEMA_VERSION,
            sensor: "cam".into(),
            seq: 1,
            capture_ns: 1,
            boxes: vec![Box2DMsg {
                class: "car".into(),
                score: 0.5,
                bbox: [1.0, 2.0, 3.0, 4.0],
                mask: Some("x".repeat(3 * SCRATCH_BYTES)),
            }],
        };
        let bytes = encode(&b);
        let l = Limits::default();
        assert!(decode::<Boxes2DBatch>(&bytes[..bytes.len() / 2], &l).is_err());
        assert_eq!(decode::<Boxes2DBatch>(&bytes, &l).unwrap(), b);
        let small = encode(&batch());
        for _ in 0..3 {
            assert_eq!(decode::<Boxes3DBatch>(&small, &l).unwrap(), batch());
        }
        // The long text through the reference parse, in the thread's space and without it
        // (as when it is in use): the same answer.
        assert_eq!(
            with_scratch(|s| reference_parse::<Boxes2DBatch>(&bytes, s)).unwrap(),
            b
        );
        assert_eq!(
            reference_parse::<Boxes2DBatch>(&bytes, &mut vec![0; SCRATCH_BYTES]).unwrap(),
            b
        );
    }

    #[test]
    fn late_tracks_round_trip_and_are_checked() {
        let track = test_track();
        let frame = TrackFrame {
            version: SCHEMA_VERSION,
            site: "s".into(),
            step: 5,
            capture_ns: 5,
            lidar_seq: Some(5),
            cameras: vec![],
            frame_id: "world".into(),
            ego_pose: Pose::IDENTITY,
            tracks: vec![TrackMsg {
                confirmed: true,
                ..track.clone()
            }],
            late: vec![LateTrack {
                step: 3,
                lidar_seq: Some(3),
                ego_pose: Pose::IDENTITY,
                track,
            }],
            map: None,
        };
        let l = Limits::default();
        assert_eq!(decode::<TrackFrame>(&encode(&frame), &l).unwrap(), frame);
        // A frame without late tracks does not carry the field.
        let plain = TrackFrame {
            late: vec![],
            map: None,
            ..frame.clone()
        };
        assert!(encode(&plain).len() < encode(&frame).len());
        assert_eq!(decode::<TrackFrame>(&encode(&plain), &l).unwrap(), plain);
        let mut bad = frame.clone();
        bad.late[0].track.center[0] = f64::NAN;
        assert_eq!(
            decode::<TrackFrame>(&encode(&bad), &l).unwrap_err().kind(),
            "non_finite"
        );
        let mut bad = frame.clone();
        bad.late[0].ego_pose.rotation = [2.0, 0.0, 0.0, 0.0];
        assert_eq!(
            decode::<TrackFrame>(&encode(&bad), &l).unwrap_err().kind(),
            "invalid_value"
        );
        // An image track says so; a LiDAR track's message has no `source` key ("lidar" is
        // read as it), another source is malformed.
        let mut image = frame;
        image.tracks[0].source = Some(TrackSource::Image);
        let bytes = encode(&image);
        assert_eq!(decode::<TrackFrame>(&bytes, &l).unwrap(), image);
        let as_text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        assert!(as_text(&bytes).contains("sourceeimage"));
        assert!(!as_text(&encode(&plain)).contains("source"));
        let lidar = bytes_replace(&bytes, b"sourceeimage", b"sourceelidar");
        let back = decode::<TrackFrame>(&lidar, &l).unwrap();
        assert_eq!(back.tracks[0].source, Some(TrackSource::Lidar));
        let radar = bytes_replace(&bytes, b"sourceeimage", b"sourceeradar");
        assert_eq!(
            decode::<TrackFrame>(&radar, &l).unwrap_err().kind(),
            "malformed"
        );
    }

    /// `b` with the first `from` replaced by `to` (of the same length).
    fn bytes_replace(b: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
        let at = b.windows(from.len()).position(|w| w == from).unwrap();
        let mut out = b.to_vec();
        out[at..at + to.len()].copy_from_slice(to);
        out
    }

    #[test]
    fn update_names_are_the_wire_names() {
        use UpdateMsg::*;
        for u in [Born, ThreeD, TwoD, Predicted] {
            let wire = serde_json::to_value(u).unwrap();
            assert_eq!(wire.as_str(), Some(u.name()));
        }
    }

    #[test]
    fn source_names_are_the_wire_names() {
        for s in [TrackSource::Lidar, TrackSource::Image] {
            let wire = serde_json::to_value(s).unwrap();
            assert_eq!(wire.as_str(), Some(s.name()));
        }
    }

    #[test]
    fn strict_decoding_rejects_each_kind() {
        let l = Limits::default();
        let kind = |bytes: &[u8]| decode::<Boxes3DBatch>(bytes, &l).unwrap_err().kind();
        assert_eq!(kind(b"not cbor at all"), "malformed");
        assert_eq!(kind(&[]), "malformed");
        let mut t = encode(&batch());
        t.push(0);
        assert_eq!(kind(&t), "trailing_bytes");
        let mut v = batch();
        v.version = 2;
        assert_eq!(kind(&encode(&v)), "wrong_version");
        let mut n = batch();
        n.boxes[0].center[0] = f64::NAN;
        assert_eq!(kind(&encode(&n)), "non_finite");
        let mut n = batch();
        n.boxes[0].size[1] = f64::INFINITY;
        assert_eq!(kind(&encode(&n)), "non_finite");
        let mut s = batch();
        s.boxes[0].size[0] = -1.0;
        assert_eq!(kind(&encode(&s)), "invalid_value");
        s.boxes[0].size[0] = 1e6;
        assert_eq!(kind(&encode(&s)), "invalid_value");
        let mut q = batch();
        q.ego_pose.rotation = [2.0, 0.0, 0.0, 0.0];
        assert_eq!(kind(&encode(&q)), "invalid_value");
        let mut many = batch();
        many.boxes = vec![many.boxes[0].clone(); 10_001];
        assert_eq!(kind(&encode(&many)), "too_many_items");
        let small = Limits { max_bytes: 10, ..l };
        assert_eq!(
            decode::<Boxes3DBatch>(&encode(&batch()), &small)
                .unwrap_err()
                .kind(),
            "too_large"
        );
        // A 2D batch is not a 3D batch.
        let b2 = Boxes2DBatch {
            version: 1,
            sensor: "cam".into(),
            seq: 0,
            capture_ns: 0,
            boxes: vec![],
        };
        assert_eq!(kind(&encode(&b2)), "malformed");
    }

    #[test]
    fn unknown_fields_are_rejected() {
        #[derive(Serialize)]
        struct Extra<'a> {
            version: u32,
            sensor: &'a str,
            seq: u64,
            capture_ns: u64,
            boxes: Vec<Box2DMsg>,
            surprise: u8,
        }
        let kind = |version: u32| {
            let mut bytes = Vec::new();
            let m = Extra {
                version,
                sensor: "c",
                seq: 0,
                capture_ns: 0,
                boxes: vec![],
                surprise: 1,
            };
            ciborium::into_writer(&m, &mut bytes).unwrap();
            decode::<Boxes2DBatch>(&bytes, &Limits::default())
                .unwrap_err()
                .kind()
        };
        assert_eq!(kind(1), "malformed");
        // The same new field in a message of another schema version: that is what it is.
        assert_eq!(kind(2), "wrong_version");
    }

    /// The version of a message that failed to decode is read from its first 64 KiB, up to
    /// the `version` entry only: the fields after it are not skipped (a fuzzed message of
    /// nested arrays cost ~180 ms to skip whole), the fields before it only that far.
    #[test]
    fn the_version_is_looked_for_in_the_first_64_kib() {
        use ciborium::Value;
        let kind = |b: &[u8]| {
            decode::<Boxes3DBatch>(b, &Limits::default())
                .unwrap_err()
                .kind()
        };
        // {"version": 2, "extra": [[[…[0]…]]]}, 500 000 one-element arrays deep (written by
        // hand: too deep for ciborium's writer): named for its version.
        let mut first = vec![0xa2, 0x67];
        first.extend(b"version");
        first.extend([0x02, 0x65]);
        first.extend(b"extra");
        first.extend(vec![0x81u8; 500_000]);
        first.push(0x00);
        assert_eq!(kind(&first), "wrong_version");
        let payload = |entries: Vec<(&str, Value)>| {
            let map = entries.into_iter().map(|(k, v)| (Value::Text(k.into()), v));
            let mut bytes = Vec::new();
            ciborium::into_writer(&Value::Map(map.collect()), &mut bytes).unwrap();
            bytes
        };
        // Version 2 after 70 kB of unknown bytes: not looked for that far, malformed.
        let late = payload(vec![
            ("extra", Value::Bytes(vec![0u8; 70_000])),
            ("version", Value::Integer(2.into())),
        ]);
        assert_eq!(kind(&late), "malformed");
        // ... and found within the first 64 KiB.
        let early = payload(vec![
            ("extra", Value::Bytes(vec![0u8; 60_000])),
            ("version", Value::Integer(2.into())),
        ]);
        assert_eq!(kind(&early), "wrong_version");
    }

    #[test]
    fn pose_matrix_round_trip() {
        let p = Pose {
            translation: [1.0, 2.0, 3.0],
            rotation: [0.9238795325112867, 0.0, 0.0, 0.3826834323650898],
        };
        let q = Pose::from_matrix(&p.to_matrix());
        for k in 0..3 {
            assert!((p.translation[k] - q.translation[k]).abs() < 1e-12);
        }
        for k in 0..4 {
            assert!((p.rotation[k] - q.rotation[k]).abs() < 1e-12);
        }
    }
}

#[cfg(test)]
mod robustness {
    use super::*;

    fn rng(seed: &mut u64) -> u64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        *seed
    }

    /// Valid messages of each kind the tracker and the monitor decode, encoded.
    fn valid_messages() -> Vec<Vec<u8>> {
        vec![
            encode(&Boxes3DBatch {
                version: SCHEMA_VERSION,
                sensor: "v".into(),
                seq: 3,
                capture_ns: 10,
                frame_id: "base_link".into(),
                pose_frame: None,
                ego_pose: Pose::IDENTITY,
                boxes: vec![
                    Box3DMsg {
                        class: "car".into(),
                        score: 1.0,
                        center: [1.0, 2.0, 0.5],
                        size: [4.0, 2.0, 1.5],
                        yaw: 0.3,
                        velocity: None,
                    };
                    3
                ],
            }),
            encode(&Boxes2DBatch {
                version: SCHEMA_VERSION,
                sensor: "c".into(),
                seq: 1,
                capture_ns: 5,
                boxes: vec![Box2DMsg {
                    class: "car".into(),
                    score: 0.5,
                    bbox: [1.0, 2.0, 30.0, 40.0],
                    mask: Some("abc".into()),
                }],
            }),
            encode(&TrackFrame {
                version: SCHEMA_VERSION,
                site: "s".into(),
                step: 5,
                capture_ns: 5,
                lidar_seq: Some(5),
                cameras: vec!["c".into()],
                frame_id: "world".into(),
                ego_pose: Pose::IDENTITY,
                tracks: vec![
                    test_track(),
                    TrackMsg {
                        position_sigma: Some([0.1, 0.2, 0.3]),
                        source: Some(TrackSource::Image),
                        ..test_track()
                    },
                ],
                late: vec![],
                map: None,
            }),
        ]
    }

    /// The `i`-th of a stream of test inputs: random bytes (even `i`) or a valid message with
    /// a few bytes replaced and sometimes cut short (odd `i`).
    fn garbage(i: usize, valid: &[Vec<u8>], seed: &mut u64) -> Vec<u8> {
        if i % 2 == 0 {
            let n = (rng(seed) % 200) as usize;
            return (0..n).map(|_| rng(seed) as u8).collect();
        }
        let mut b = valid[i % valid.len()].clone();
        for _ in 0..1 + rng(seed) % 4 {
            let k = (rng(seed) as usize) % b.len();
            b[k] = rng(seed) as u8;
        }
        if rng(seed) % 5 == 0 {
            let cut = (rng(seed) as usize) % b.len();
            b.truncate(cut);
        }
        b
    }

    /// Random bytes and randomly mutated valid messages never panic any decoder; whatever
    /// decodes passed every check.
    #[test]
    fn decoders_never_panic_on_garbage() {
        let l = Limits::default();
        let valid = valid_messages();
        let mut seed = 0x1234_5678_9abc_def1u64;
        let mut decoded = 0;
        for i in 0..20_000 {
            let bytes = garbage(i, &valid, &mut seed);
            decoded += usize::from(decode::<Boxes3DBatch>(&bytes, &l).is_ok());
            decoded += usize::from(decode::<Boxes2DBatch>(&bytes, &l).is_ok());
            let _ = decode::<CameraCalib>(&bytes, &l);
            let _ = decode::<TrackFrame>(&bytes, &l);
            let _ = decode::<Status>(&bytes, &l);
        }
        // Some mutations (of a score digit, say) still decode: the test did reach the checks.
        assert!(decoded > 0);
    }

    /// Whatever the fast parse takes, the reference parse (ciborium) takes as the same message;
    /// the valid messages the fast parse takes whole.
    #[test]
    fn the_fast_parse_takes_only_what_the_reference_takes() {
        fn agree<M: Message + std::fmt::Debug>(bytes: &[u8]) -> bool {
            let Some(fast) = fast_parse::<M>(bytes) else {
                return false;
            };
            let reference = reference_parse::<M>(bytes, &mut vec![0; SCRATCH_BYTES]);
            // Compared as printed: a NaN (rejected later, by the checks) equals a NaN.
            let printed = |m: &M| format!("{m:?}");
            assert_eq!(
                reference.as_ref().map(printed),
                Ok(printed(&fast)),
                "{bytes:02x?}"
            );
            true
        }
        let valid = valid_messages();
        assert!(agree::<Boxes3DBatch>(&valid[0]));
        assert!(agree::<Boxes2DBatch>(&valid[1]));
        assert!(agree::<TrackFrame>(&valid[2]));
        let mut seed = 0x0fed_cba9_8765_4321u64;
        let mut taken = 0;
        for i in 0..60_000 {
            let bytes = garbage(i, &valid, &mut seed);
            taken += usize::from(agree::<Boxes3DBatch>(&bytes));
            taken += usize::from(agree::<Boxes2DBatch>(&bytes));
            taken += usize::from(agree::<TrackFrame>(&bytes));
            agree::<CameraCalib>(&bytes);
            agree::<Status>(&bytes);
        }
        // Mutants the fast parse took were compared, not only the unmutated messages.
        assert!(taken > 100, "{taken}");
    }

    /// A CBOR tag before a value is ignored (docs/wire.md §1): the fast parse leaves such a
    /// payload to the reference parse, which skips the tag.
    #[test]
    fn a_tagged_value_decodes_through_the_reference_parse() {
        let plain = encode(&Boxes2DBatch {
            version: SCHEMA_VERSION,
            sensor: "c".into(),
            seq: 1,
            capture_ns: 5,
            boxes: vec![],
        });
        // `seq` is the byte after the text "seq" (0x63 's' 'e' 'q'): tag it as an epoch time (1).
        let at = plain
            .windows(4)
            .position(|w| w == [0x63, b's', b'e', b'q'])
            .unwrap()
            + 4;
        let mut tagged = plain[..at].to_vec();
        tagged.push(0xc1);
        tagged.extend(&plain[at..]);
        assert!(fast_parse::<Boxes2DBatch>(&tagged).is_none());
        let l = Limits::default();
        assert_eq!(
            decode::<Boxes2DBatch>(&tagged, &l).unwrap(),
            decode::<Boxes2DBatch>(&plain, &l).unwrap()
        );
    }

    /// Arrays nested a million deep, as the whole payload or as a field, are an error of either
    /// parse, not a stack overflow (fuzz part 2 found such payloads; neither parse recurses
    /// deeper than the message types).
    #[test]
    fn deeply_nested_arrays_are_an_error() {
        let deep = |tail: &[u8]| {
            let mut b = vec![0x81u8; 1_000_000];
            b.extend_from_slice(tail);
            b
        };
        let mut field = encode(&Boxes2DBatch {
            version: 1,
            sensor: "c".into(),
            seq: 0,
            capture_ns: 0,
            boxes: vec![],
        });
        field.pop(); // the empty `boxes` array: a deep one instead
        field.extend(deep(&[0x80]));
        let l = Limits::default();
        for b in [deep(&[0x01]), field] {
            assert!(b.len() < l.max_bytes);
            assert!(fast_parse::<Boxes2DBatch>(&b).is_none());
            assert!(fast_parse::<TrackFrame>(&b).is_none());
            assert_eq!(
                decode::<Boxes2DBatch>(&b, &l).unwrap_err().kind(),
                "malformed"
            );
            assert!(decode::<TrackFrame>(&b, &l).is_err());
        }
    }

    /// A length prefix claiming a huge array does not make the decoder allocate it.
    #[test]
    fn huge_length_prefix_is_an_error_not_an_allocation() {
        // map(7) { "version": 1, ..., "boxes": array(2^32-1) } truncated.
        let mut b = encode(&Boxes2DBatch {
            version: 1,
            sensor: "c".into(),
            seq: 0,
            capture_ns: 0,
            boxes: vec![],
        });
        let n = b.len();
        b[n - 1] = 0x9b; // array with an 8-byte length follows
        b.extend_from_slice(&[0xff; 8]);
        assert_eq!(
            decode::<Boxes2DBatch>(&b, &Limits::default())
                .unwrap_err()
                .kind(),
            "malformed"
        );
    }
}
