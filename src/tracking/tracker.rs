//! The EagerMOT tracker: fusion, two association stages, Kalman state update and the track
//! lifecycle (docs/algorithm.md §1–§6). No I/O and no networking: the same code runs offline and in
//! the tracker node.

use crate::tracking::association::{Affinity, match_pairs};
use crate::tracking::confidence::{self, Confidence};
use crate::tracking::config::{
    ClassParams, FirstStageMetric, ScoreCalibration, ScoreModel, ScoreRule, TrackerConfig,
};
use crate::tracking::detection::{ClassId, Detection2D, Detection3D};
use crate::tracking::fusion::{Instance, fuse};
use crate::tracking::geometry::{
    Box2D, Box3D, BoxMap, Camera, Rect, ground_distance, iou_3d, rotate_ground, scaled_distance,
};
use crate::tracking::kalman::{KalmanFilter, KalmanModel};
use crate::tracking::monocular;
use crate::tracking::remote::{RemoteTrack, SiteTrust, match_nearest, nearest_within};
use nalgebra::Matrix4;
use std::time::{Duration, Instant};

/// An image track faster than this (m/s) is taken to head where it moves.
const MOVING_SPEED: f64 = 1.0;
/// The variance of that heading as a measurement of the yaw, rad².
const MOVING_YAW_VARIANCE: f64 = 0.1;

/// How a track was updated in the latest frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpdateKind {
    /// Born from an instance with a 3D box.
    Born,
    /// First stage: a 3D box (fused or not).
    ThreeD,
    /// Second stage: only a 2D box in this camera.
    TwoD { camera: usize },
    /// Not matched: state predicted only.
    Predicted,
    /// Only another site's track (docs/algorithm.md §12).
    Remote,
}

/// Where a track's 3D state comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackSource {
    /// 3D detections (born from one, or continued by one).
    #[default]
    Lidar,
    /// The image alone so far (docs/algorithm.md §10): a monocular estimate.
    Image,
    /// Another site's tracks alone so far (docs/algorithm.md §12).
    Remote,
}

impl TrackSource {
    /// The name as on the wire and in recordings (`lidar`, `image`).
    pub fn name(self) -> &'static str {
        match self {
            TrackSource::Lidar => "lidar",
            TrackSource::Image => "image",
            TrackSource::Remote => "remote",
        }
    }
}

/// One track.
#[derive(Debug, Clone)]
pub struct Track {
    pub id: u64,
    pub class: ClassId,
    pub kf: KalmanFilter,
    /// Whether the 3D state is from 3D detections or from the image only.
    pub source: TrackSource,
    /// The track's score: the latest 3D detection's, or its confidence's (`score_model`); an
    /// image track's: its latest 2D detection's.
    pub score: f64,
    /// `score_model = "confidence"`: the track's confidence (otherwise not updated).
    pub confidence: Confidence,
    pub hits: u32,
    pub age: u32,
    pub time_since_update: u32,
    pub time_since_2d_update: u32,
    /// The last 2D box seen in each camera, if any.
    pub boxes2d: Vec<Option<Box2D>>,
    /// The camera of the latest 2D box, if any.
    pub last_camera: Option<usize>,
    pub last_update: UpdateKind,
    /// The camera and 2D box of this frame's 2D match (fused or second stage), if any.
    pub matched2d: Option<(usize, Box2D)>,
    /// `backfill`: the reports of the frames (tracker frame numbers) in which the
    /// not yet confirmed track was matched.
    pub pending: Vec<(u64, TrackReport)>,
}

/// One frame of input. Boxes are in the ego frame; `ego_pose` maps ego → world.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameInput {
    /// Capture time of the frame, seconds.
    pub time: f64,
    pub ego_pose: Option<Matrix4<f64>>,
    pub dets3d: Vec<Detection3D>,
    /// `dets2d[c]` for camera `c` of the tracker's rig; missing cameras have no detections.
    pub dets2d: Vec<Vec<Detection2D>>,
    /// Other sites' tracks, in this tracker's world frame (docs/algorithm.md §12).
    pub remote: Vec<RemoteTrack>,
}

/// A track as reported after a frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackReport {
    pub id: u64,
    pub class: ClassId,
    /// In the tracking (world) frame.
    pub world: Box3D,
    /// In this frame's ego frame.
    pub ego: Box3D,
    /// The standard deviations of the centre's position (x, y, z; m, tracking frame), from
    /// the filter's covariance.
    pub position_sigma: [f64; 3],
    /// m/s, tracking frame.
    pub velocity: [f64; 3],
    /// The reported score (after the score rule).
    pub score: f64,
    pub confirmed: bool,
    pub hits: u32,
    pub age: u32,
    pub time_since_update: u32,
    pub time_since_2d_update: u32,
    pub last_update: UpdateKind,
    pub matched2d: Option<(usize, Box2D)>,
    #[serde(default)]
    pub source: TrackSource,
}

/// One reported track at one frame as result files and remote consumers record it: what a
/// tracker reported offline and what a monitor received over the network both come to this.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputTrack<'a> {
    /// The frame number (offline: the frame's index; over the network: the LiDAR batch's
    /// sequence number).
    pub frame: u32,
    pub id: u64,
    /// The class name of the tracker's configuration (`car`, `pedestrian`, ...).
    pub class: &'a str,
    /// The box in that frame's ego frame.
    pub ego: Box3D,
    pub score: f64,
    /// The camera (by name) and image box of this frame's 2D match, if any: result files
    /// that hold image boxes write this box in that camera's image, the detector's box
    /// rather than the projection of the 3D box (docs/algorithm.md §6).
    pub matched2d: Option<(&'a str, Box2D)>,
    /// Where the track's 3D state comes from (result files that can say so do).
    pub source: TrackSource,
}

impl OutputTrack<'_> {
    /// The track's 2D match, clipped to the image, when it is in camera `cam`.
    pub fn image_box(&self, cam: &Camera) -> Option<Box2D> {
        let (name, b) = self.matched2d?;
        if name == cam.name { cam.clip(&b) } else { None }
    }
}

/// The reported tracks of a run (`frames[k]`: the tracks reported at frame `k`) as
/// [`OutputTrack`]s, class indices named by `class_names` (an index without a name, which a
/// tracker never reports, is named `unknown`), camera indices by `camera_names` (the
/// tracker's cameras).
pub fn output_tracks<'a>(
    frames: &'a [Vec<TrackReport>],
    class_names: &'a [String],
    camera_names: &'a [String],
) -> impl Iterator<Item = OutputTrack<'a>> {
    frames.iter().enumerate().flat_map(move |(k, tracks)| {
        tracks.iter().map(move |t| OutputTrack {
            frame: u32::try_from(k).unwrap_or(u32::MAX),
            id: t.id,
            class: t.class.of(class_names).map_or("unknown", String::as_str),
            ego: t.ego,
            score: t.score,
            matched2d: (t.matched2d).and_then(|(c, b)| Some((camera_names.get(c)?.as_str(), b))),
            source: t.source,
        })
    })
}

/// Counters of one tracker's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TrackerStats {
    pub frames: u64,
    pub tracks_born: u64,
    pub updates_3d: u64,
    pub updates_2d: u64,
    /// Detections dropped for an unknown class index or non-finite values.
    pub rejected_detections: u64,
    /// Image-first tracks started (docs/algorithm.md §10; also counted in `tracks_born`).
    pub image_tracks_born: u64,
    /// Image tracks a 3D detection continued.
    pub image_handovers: u64,
    /// Image tracks continued in another camera beyond the cameras' overlap (by their 3D
    /// place, docs/algorithm.md §10).
    pub camera_handovers: u64,
    /// Tracks updated by a remote track alone (docs/algorithm.md §12).
    pub remote_updates: u64,
    /// Tracks started from a remote track (also counted in `tracks_born`).
    pub remote_births: u64,
}

/// Where a tracker's time goes, summed over frames (see [`Tracker::set_profiling`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    /// Score filters, checks, detections into the world frame.
    pub input: Duration,
    /// Fusion of 3D and 2D detections in every camera.
    pub fusion: Duration,
    /// Kalman prediction of every track.
    pub predict: Duration,
    /// First-stage association and 3D updates.
    pub first_stage: Duration,
    /// Second-stage association (track projections into every camera) and 2D updates.
    pub second_stage: Duration,
    /// Death, birth and the report.
    pub birth_report: Duration,
}

impl PhaseTimes {
    pub fn total(&self) -> Duration {
        self.input
            + self.fusion
            + self.predict
            + self.first_stage
            + self.second_stage
            + self.birth_report
    }

    /// Adds another run's times.
    pub fn add(&mut self, o: &PhaseTimes) {
        self.input += o.input;
        self.fusion += o.fusion;
        self.predict += o.predict;
        self.first_stage += o.first_stage;
        self.second_stage += o.second_stage;
        self.birth_report += o.birth_report;
    }

    /// `(name, duration)` of every phase, in step order.
    pub fn phases(&self) -> [(&'static str, Duration); 6] {
        [
            ("input", self.input),
            ("fusion", self.fusion),
            ("predict", self.predict),
            ("first stage", self.first_stage),
            ("second stage", self.second_stage),
            ("birth+report", self.birth_report),
        ]
    }
}

/// Selects the field of one phase in [`PhaseTimes`].
type Phase = fn(&mut PhaseTimes) -> &mut Duration;

/// One frame as the steps see it: the detections after the checks and score filters
/// (docs/algorithm.md §0), the frame's time step and pose, then the fused instances (§1) and
/// the tracks' predicted boxes (§2).
struct Frame {
    /// Seconds since the previous frame (0 for the first, or a time that did not advance).
    dt: f64,
    /// The ego pose's inverse and the pose, for boxes and as matrices.
    ego_from_world: BoxMap,
    world_from_ego: BoxMap,
    /// Kept 3D detections, ego frame.
    dets3d: Vec<Detection3D>,
    /// Their boxes in the tracking (world) frame.
    world3d: Vec<Box3D>,
    /// Kept 2D detections per camera (none when `use_2d` is off).
    dets2d: Vec<Vec<Detection2D>>,
    /// Fusion's instances.
    instances: Vec<Instance>,
    /// Every track's predicted box, tracking frame (by track index).
    predicted: Vec<Box3D>,
}

/// Which tracks and instances have been matched in this frame.
struct Matched {
    tracks: Vec<bool>,
    instances: Vec<bool>,
}

/// The tracker of one sensor rig.
pub struct Tracker {
    params: Vec<ClassParams>,
    cfg: TrackerConfig,
    /// The Kalman model of each class (its `[classes.NAME.kalman]` over `[kalman]`).
    models: Vec<KalmanModel>,
    cameras: Vec<Camera>,
    tracks: Vec<Track>,
    next_id: u64,
    frame_count: u64,
    last_time: Option<f64>,
    stats: TrackerStats,
    profile: Option<PhaseTimes>,
    /// `backfill`: earlier frames' reports of tracks confirmed since the last
    /// [`Tracker::take_backfill`].
    backfill: Vec<(u64, TrackReport)>,
    /// Per remote site (by [`RemoteTrack::site`]), how its tracks compare with ours.
    remote_trust: Vec<SiteTrust>,
}

impl Tracker {
    /// A tracker for a rig of cameras (possibly none), ids starting at 1.
    pub fn new(cfg: TrackerConfig, cameras: Vec<Camera>) -> Self {
        let params = cfg.class_params();
        let models = (params.iter())
            .map(|p| KalmanModel::new(&p.kalman.over(&cfg.kalman), cfg.tracker.frame_period))
            .collect();
        Self {
            params,
            cfg,
            models,
            cameras,
            tracks: Vec::new(),
            next_id: 1,
            frame_count: 0,
            last_time: None,
            stats: TrackerStats::default(),
            profile: None,
            backfill: Vec::new(),
            remote_trust: Vec::new(),
        }
    }

    /// How remote site `site` (a [`RemoteTrack::site`] index) compares with this tracker's
    /// own sensors; `None` before its first track.
    pub fn remote_trust(&self, site: usize) -> Option<&SiteTrust> {
        self.remote_trust.get(site)
    }

    /// Measures where the time of [`Tracker::step`] goes (a clock read around each phase), from
    /// now on; `false` stops and forgets it.
    pub fn set_profiling(&mut self, on: bool) {
        self.profile = on.then(PhaseTimes::default);
    }

    /// The phase times since profiling was switched on (`None`: it is off).
    pub fn phase_times(&self) -> Option<PhaseTimes> {
        self.profile
    }

    /// Ids of new tracks start at `first` (a restarted tracker stays unique by passing a base
    /// above every id it issued before).
    pub fn with_first_id(mut self, first: u64) -> Self {
        self.next_id = first.max(1);
        self
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// Adds a camera to the rig (its calibration became known); returns its index.
    pub fn add_camera(&mut self, cam: Camera) -> usize {
        self.cameras.push(cam);
        for t in &mut self.tracks {
            t.boxes2d.resize(self.cameras.len(), None);
        }
        self.cameras.len() - 1
    }

    /// Replaces the calibration of camera `c` (a camera that restarted with a new one).
    pub fn set_camera(&mut self, c: usize, cam: Camera) {
        if let Some(slot) = self.cameras.get_mut(c) {
            *slot = cam;
        }
    }

    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    pub fn stats(&self) -> TrackerStats {
        self.stats
    }

    pub fn next_id(&self) -> u64 {
        self.next_id
    }

    /// The frames run so far: the number of the frame the last step reported.
    pub fn frame_count(&self) -> u64 {
        self.frame_count
    }

    /// With `backfill`: the reports of earlier frames that tracks confirmed since
    /// the last call earned, as `(frame number, report)` (frame numbers as
    /// [`Tracker::frame_count`] counts, from 1), oldest first per track. Empty otherwise.
    pub fn take_backfill(&mut self) -> Vec<(u64, TrackReport)> {
        std::mem::take(&mut self.backfill)
    }

    /// Runs one frame and returns the reported tracks (see [`ScoreRule`]).
    pub fn step(&mut self, input: &FrameInput) -> Vec<TrackReport> {
        let mut out = Vec::new();
        self.step_into(input, &mut out);
        out
    }

    /// As [`Tracker::step`], writing into `out` (cleared first). The steps of
    /// docs/algorithm.md in order, each timed as its own phase when profiling is on.
    pub fn step_into(&mut self, input: &FrameInput, out: &mut Vec<TrackReport>) {
        out.clear();
        let mut frame = self.timed(|t| &mut t.input, |s| s.filter_inputs(input));
        frame.instances = self.timed(|t| &mut t.fusion, |s| s.fusion(&frame));
        frame.predicted = self.timed(|t| &mut t.predict, |s| s.predict(frame.dt));
        let mut matched = Matched {
            tracks: vec![false; self.tracks.len()],
            instances: vec![false; frame.instances.len()],
        };
        self.timed(
            |t| &mut t.first_stage,
            |s| s.first_stage(&frame, &mut matched),
        );
        self.timed(
            |t| &mut t.second_stage,
            |s| {
                s.image_handover(&frame, &mut matched);
                s.second_stage(&frame, &mut matched);
                s.remote_stage(&input.remote, &mut matched);
            },
        );
        self.timed(
            |t| &mut t.birth_report,
            |s| {
                s.decay_confidence();
                s.death();
                s.birth(&frame, &matched.instances);
                s.birth_image(&frame, &matched.instances);
                s.report(&frame, out);
            },
        );
    }

    /// Runs `f`, adding its time to `phase` when profiling is on.
    fn timed<R>(&mut self, phase: Phase, f: impl FnOnce(&mut Self) -> R) -> R {
        let start = self.profile.is_some().then(Instant::now);
        let r = f(self);
        if let (Some(times), Some(start)) = (&mut self.profile, start) {
            *phase(times) += start.elapsed();
        }
        r
    }

    /// Inputs (docs/algorithm.md §0): the time step, the ego pose, the detections' checks and
    /// score filters (`score > det_score` in 3D, `score > seg_score` in 2D), 3D boxes into the
    /// world frame. Detections of an unknown class or with non-finite values are counted.
    fn filter_inputs(&mut self, input: &FrameInput) -> Frame {
        self.frame_count += 1;
        self.stats.frames += 1;
        let dt = match self.last_time {
            Some(t0) if input.time > t0 => input.time - t0,
            _ => 0.0,
        };
        if self.last_time.is_none_or(|t0| input.time > t0) {
            self.last_time = Some(input.time);
        }
        let ego_pose = if self.cfg.tracker.ego_motion {
            input.ego_pose.unwrap_or_else(Matrix4::identity)
        } else {
            Matrix4::identity()
        };
        let (dets3d, dets2d) = self.checked_detections(input);
        let world_from_ego = BoxMap::new(ego_pose);
        let world3d = dets3d
            .iter()
            .map(|d| world_from_ego.apply(&d.bbox))
            .collect();
        Frame {
            dt,
            ego_from_world: BoxMap::new(ego_pose.try_inverse().unwrap_or_else(Matrix4::identity)),
            world_from_ego,
            dets3d,
            world3d,
            dets2d,
            instances: Vec::new(),
            predicted: Vec::new(),
        }
    }

    /// The detections that pass the checks (a known class, finite values, a score), then the
    /// score filters (`score > det_score` in 3D,
    /// `score > seg_score` in 2D). Rejected ones are counted.
    fn checked_detections(
        &mut self,
        input: &FrameInput,
    ) -> (Vec<Detection3D>, Vec<Vec<Detection2D>>) {
        let n_classes = self.params.len();
        let known = |class: ClassId| class.index() < n_classes;
        let mut rejected = 0u64;
        let mut dets3d: Vec<Detection3D> = Vec::with_capacity(input.dets3d.len());
        dets3d.extend(input.dets3d.iter().filter(|d| {
            let ok = known(d.class) && valid_box3d(&d.bbox) && !d.score.is_nan();
            rejected += u64::from(!ok);
            ok
        }));
        let cameras = if self.cfg.tracker.use_2d {
            self.cameras.len()
        } else {
            0
        };
        let mut dets2d: Vec<Vec<Detection2D>> = (0..cameras)
            .map(|c| {
                input.dets2d.get(c).map_or_else(Vec::new, |v| {
                    v.iter()
                        .filter(|d| {
                            let ok = known(d.class) && valid_box2d(&d.bbox) && !d.score.is_nan();
                            rejected += u64::from(!ok);
                            ok
                        })
                        .cloned()
                        .collect()
                })
            })
            .collect();
        self.stats.rejected_detections += rejected;
        let params = &self.params;
        dets3d.retain(|d| d.score > params[d.class.index()].det_score_before_fusion());
        for v in &mut dets2d {
            v.retain(|d| d.score > params[d.class.index()].seg_score);
        }
        (dets3d, dets2d)
    }

    /// Fusion (docs/algorithm.md §1), in the ego frame where the cameras are calibrated; then
    /// the 3D-only instances below `det_score` are dropped (§0: fused ones pass with
    /// `fused_det_score`).
    fn fusion(&self, frame: &Frame) -> Vec<Instance> {
        let mut instances = fuse(
            &frame.dets3d,
            &frame.dets2d,
            &self.cameras,
            &self.params,
            self.cfg.tracker.matching,
            self.cfg.tracker.multi_camera_fusion,
        );
        self.drop_weak_unfused(&mut instances, &frame.dets3d);
        instances
    }

    /// Drops the instances with only a 3D box whose score does not pass `det_score` (they
    /// were kept for fusion by a weaker `fused_det_score`).
    fn drop_weak_unfused(&self, instances: &mut Vec<Instance>, dets3d: &[Detection3D]) {
        let params = &self.params;
        instances.retain(|i| match (i.det3d, i.det2d) {
            (Some(d), None) => dets3d[d].score > params[i.class.index()].det_score,
            _ => true,
        });
    }

    /// Prediction (docs/algorithm.md §2, §6): every track's filter predicts to this frame's
    /// time, every frame; its age and times since the last updates grow by one. Returns the
    /// predicted boxes, tracking frame.
    fn predict(&mut self, dt: f64) -> Vec<Box3D> {
        for t in &mut self.tracks {
            t.kf.predict(&self.models[t.class.index()], dt);
            t.age += 1;
            t.time_since_update += 1;
            t.time_since_2d_update += 1;
            t.last_update = UpdateKind::Predicted;
            t.matched2d = None;
        }
        self.tracks.iter().map(|t| t.kf.state_box()).collect()
    }

    /// First association stage (docs/algorithm.md §2), per class: instances with a 3D box ↔
    /// tracks, on the configured metric and θ_3d; each match updates its track (§4).
    fn first_stage(&mut self, frame: &Frame, matched: &mut Matched) {
        let (instances, predicted) = (&frame.instances, &frame.predicted);
        let n_classes = self.params.len();
        let trk_by_class = indices_by_class(n_classes, self.tracks.iter().map(|t| Some(t.class)));
        let inst_by_class = indices_by_class(
            n_classes,
            instances
                .iter()
                .map(|i| i.det3d.is_some().then_some(i.class)),
        );
        for (c, (trk_idx, inst3d)) in trk_by_class.iter().zip(&inst_by_class).enumerate() {
            if trk_idx.is_empty() || inst3d.is_empty() {
                continue;
            }
            let class = ClassId::from_index(c);
            let dets: Vec<Option<&Box3D>> = inst3d
                .iter()
                .map(|&k| instances[k].det3d.map(|d| &frame.world3d[d]))
                .collect();
            let trks: Vec<&Box3D> = trk_idx.iter().map(|&k| &predicted[k]).collect();
            let image: Vec<bool> = (trk_idx.iter())
                .map(|&k| self.tracks[k].source == TrackSource::Image)
                .collect();
            let aff = first_stage_affinities(
                self.cfg.tracker.first_stage_metric,
                self.params[class.index()].first_stage_threshold,
                &dets,
                (&trks, &image),
            );
            for (i, j) in match_pairs(self.cfg.tracker.matching, &aff) {
                let (ii, tk) = (inst3d[i], trk_idx[j]);
                matched.instances[ii] = true;
                matched.tracks[tk] = true;
                self.update_3d(tk, &instances[ii], frame);
            }
        }
    }

    /// State update from a 3D match (docs/algorithm.md §4): Kalman update with the box, the
    /// detection's score, and the 2D box of a fused instance.
    fn update_3d(&mut self, track: usize, inst: &Instance, frame: &Frame) {
        let Some(d) = inst.det3d else { return };
        let bonus = self.fused_bonus(inst);
        let t = &mut self.tracks[track];
        let model = &self.models[t.class.index()];
        if t.source == TrackSource::Image {
            // The monocular state is far weaker than a 3D box: start the filter afresh there.
            t.kf = KalmanFilter::new(model, &frame.world3d[d]);
            t.source = TrackSource::Lidar;
            self.stats.image_handovers += 1;
        } else {
            t.kf.update(model, &frame.world3d[d]);
            // A track another site started is ours once our sensors see it.
            t.source = TrackSource::Lidar;
        }
        t.score = frame.dets3d[d].score + bonus;
        let tp = &self.cfg.tracker;
        if let Some(p) = confidence::kept_probability(tp, frame.dets3d[d].score) {
            t.confidence.hit(p, tp.confidence_gain);
            t.score = confidence::score(tp, &t.confidence);
        }
        t.time_since_update = 0;
        t.hits += 1;
        t.last_update = UpdateKind::ThreeD;
        self.stats.updates_3d += 1;
        if let Some((c, j2)) = inst.det2d {
            set_2d(t, c, frame.dets2d[c][j2].bbox);
        }
    }

    /// Second association stage (docs/algorithm.md §3), per class: 2D-only instances ↔ the
    /// tracks left from the first stage, by IoU ≥ θ_2d with the track's projection in each
    /// camera (or its last 2D box there). A track matched in several cameras keeps the camera
    /// where its box is largest; each match updates its track (§4; an image track's 3D state
    /// also takes the monocular estimate, §10).
    fn second_stage(&mut self, frame: &Frame, matched: &mut Matched) {
        let found = self.image_matches(frame, matched, |_| true, |i| i.det3d.is_none());
        for (track, c, inst) in found {
            let Some((_, jd)) = frame.instances[inst].det2d else {
                continue;
            };
            matched.instances[inst] = true;
            matched.tracks[track] = true;
            let det = &frame.dets2d[c][jd];
            self.update_2d(track, c, det.bbox);
            if self.tracks[track].source == TrackSource::Image {
                self.update_image(track, c, det, frame);
            }
        }
    }

    /// Image tracks into the LiDAR's range (docs/algorithm.md §10): after the first stage, a
    /// fused instance left unmatched continues an image track left unmatched when its 2D box
    /// matches the track's box in that camera as in the second stage; the track takes the 3D
    /// box (§4) and keeps its id.
    fn image_handover(&mut self, frame: &Frame, matched: &mut Matched) {
        if !self.tracks.iter().any(|t| t.source == TrackSource::Image) {
            return;
        }
        let found = self.image_matches(
            frame,
            matched,
            |t| t.source == TrackSource::Image,
            Instance::is_fused,
        );
        for (track, _, inst) in found {
            matched.instances[inst] = true;
            matched.tracks[track] = true;
            self.update_3d(track, &frame.instances[inst], frame);
        }
    }

    /// The image-box matches of the unmatched tracks that `track_ok` takes and the unmatched
    /// instances with a 2D box that `inst_ok` takes, per class and camera (the second stage's
    /// rule): `(track, camera, instance)`.
    fn image_matches(
        &self,
        frame: &Frame,
        matched: &Matched,
        track_ok: impl Fn(&Track) -> bool,
        inst_ok: impl Fn(&Instance) -> bool,
    ) -> Vec<(usize, usize, usize)> {
        let instances = &frame.instances;
        let n_classes = self.params.len();
        let left_by_class = indices_by_class(
            n_classes,
            (self.tracks.iter().zip(&matched.tracks))
                .map(|(t, m)| (!m && track_ok(t)).then_some(t.class)),
        );
        // The instances of each class, per camera.
        let mut inst2d_by_class = vec![vec![Vec::new(); self.cameras.len()]; n_classes];
        for (k, it) in instances.iter().enumerate() {
            if matched.instances[k] || !inst_ok(it) {
                continue;
            }
            if let Some((c, _)) = it.det2d {
                if let Some(slot) = inst2d_by_class
                    .get_mut(it.class.index())
                    .and_then(|v| v.get_mut(c))
                {
                    slot.push(k);
                }
            }
        }
        let mut out = Vec::new();
        if inst2d_by_class.iter().flatten().all(Vec::is_empty) {
            return out;
        }
        // The cameras for world-frame boxes: tracks are projected without moving each into
        // the ego frame.
        let world_cams: Vec<Camera> = self
            .cameras
            .iter()
            .map(|c| c.seen_from(frame.ego_from_world.matrix()))
            .collect();
        for (c, (left, inst2d)) in left_by_class.iter().zip(&inst2d_by_class).enumerate() {
            if left.is_empty() || inst2d.iter().all(Vec::is_empty) {
                continue;
            }
            let class = ClassId::from_index(c);
            let best = self.second_stage_matches(class, left, inst2d, &world_cams, frame);
            for (j, b) in best.iter().enumerate() {
                if let Some((c, ii, _)) = *b {
                    out.push((left[j], c, ii));
                }
            }
        }
        out
    }

    /// The second stage's matches of one class in every camera (`inst2d[c]`: the class's
    /// 2D-only instances of camera `c`; `world_cams[c]`: camera `c` for world-frame points):
    /// per track of `left`, its largest-area camera match `(camera, instance, area of the
    /// track's box)`.
    fn second_stage_matches(
        &self,
        class: ClassId,
        left: &[usize],
        inst2d: &[Vec<usize>],
        world_cams: &[Camera],
        frame: &Frame,
    ) -> Vec<Option<(usize, usize, f64)>> {
        let (instances, predicted) = (&frame.instances, &frame.predicted);
        let theta = self.params[class.index()].second_stage_iou;
        let mut best: Vec<Option<(usize, usize, f64)>> = vec![None; left.len()];
        for ((c, cam), inst2d) in world_cams.iter().enumerate().zip(inst2d) {
            if inst2d.is_empty() {
                continue;
            }
            let track_boxes: Vec<Option<Box2D>> = left
                .iter()
                .map(|&k| {
                    cam.project_box(&predicted[k]).or(self.tracks[k]
                        .boxes2d
                        .get(c)
                        .copied()
                        .flatten())
                })
                .collect();
            let det_box = |i: usize| {
                instances[inst2d[i]]
                    .det2d
                    .map(|(_, jd)| frame.dets2d[c][jd].bbox)
            };
            // Boxes with a positive IoU overlap.
            let aff = Affinity::gated(
                inst2d.len(),
                left.len(),
                track_boxes
                    .iter()
                    .enumerate()
                    .filter_map(|(j, b)| b.map(|b| (j, b.rect()))),
                |i| det_box(i).map(|b| b.rect()),
                |i, j| {
                    let iou = track_boxes[j]?.iou(&det_box(i)?);
                    (iou >= theta && iou > 0.0).then_some(iou)
                },
            );
            for (i, j) in match_pairs(self.cfg.tracker.matching, &aff) {
                let area = track_boxes[j].map_or(0.0, |b| b.area());
                if best[j].is_none_or(|(_, _, a)| area > a) {
                    best[j] = Some((c, inst2d[i], area));
                }
            }
        }
        best
    }

    /// The cooperative stage (docs/algorithm.md §12), after the two stages: per remote site, its
    /// tracks (predicted over their latency, within `max_age_s`) are compared with the tracks
    /// our sensors updated in this frame (the site's trust); a usable site's are then matched
    /// to ours of their class by ground distance: a match with a track our sensors did not
    /// update is a weak Kalman update, a remote track without a match starts a track when
    /// `birth` is on.
    fn remote_stage(&mut self, remote: &[RemoteTrack], matched: &mut Matched) {
        let p = self.cfg.tracker.remote;
        let mut sites: Vec<usize> = remote.iter().map(|r| r.site).collect();
        sites.sort_unstable();
        sites.dedup();
        for site in sites {
            let tracks: Vec<&RemoteTrack> = (remote.iter())
                .filter(|r| r.site == site && r.age_s.abs() <= p.max_age_s)
                .filter(|r| r.class.index() < self.params.len() && valid_box3d(&r.bbox))
                .collect();
            let boxes: Vec<Box3D> = tracks.iter().map(|r| r.predicted()).collect();
            let key = |c: ClassId, b: &Box3D| (c, [b.center[0], b.center[1]]);
            let ours: Vec<(ClassId, [f64; 2])> = (self.tracks.iter())
                .map(|t| key(t.class, &t.kf.state_box()))
                .collect();
            let theirs: Vec<(ClassId, [f64; 2])> = tracks
                .iter()
                .zip(&boxes)
                .map(|(r, b)| key(r.class, b))
                .collect();
            if self.remote_trust.len() <= site {
                self.remote_trust.resize(site + 1, SiteTrust::default());
            }
            let updated: Vec<(ClassId, [f64; 2])> = (ours.iter().zip(&matched.tracks))
                .filter_map(|(o, m)| m.then_some(*o))
                .collect();
            for d in nearest_within(&theirs, &updated, p.trust_radius_m)
                .into_iter()
                .flatten()
            {
                self.remote_trust[site].record(d > p.disagree_m, &p);
            }
            if !self.remote_trust[site].usable() {
                continue;
            }
            let mut claimed = vec![false; tracks.len()];
            for (i, k) in match_nearest(&theirs, &ours, p.gate_m) {
                claimed[i] = true;
                if !matched.tracks.get(k).copied().unwrap_or(true) {
                    self.update_remote(k, tracks[i], &boxes[i]);
                    matched.tracks[k] = true;
                }
            }
            if p.birth {
                for (i, r) in tracks.iter().enumerate().filter(|(i, _)| !claimed[*i]) {
                    self.birth_remote(r, &boxes[i]);
                    matched.tracks.push(true);
                }
            }
        }
    }

    /// A track updated by a remote box alone: a Kalman update with the box's latency-grown
    /// noise; it counts as an update (the track lives on), with update kind `remote`.
    fn update_remote(&mut self, k: usize, r: &RemoteTrack, b: &Box3D) {
        let noise = self.cfg.tracker.remote.noise(r);
        let t = &mut self.tracks[k];
        if !t.kf.update_with_noise(b, &noise) {
            return;
        }
        t.time_since_update = 0;
        t.hits += 1;
        t.last_update = UpdateKind::Remote;
        self.stats.remote_updates += 1;
    }

    /// A track started from a remote track: at its predicted box with its velocity, the
    /// variances its latency gives (`source: remote`).
    fn birth_remote(&mut self, r: &RemoteTrack, b: &Box3D) {
        let model = &self.models[r.class.index()];
        let var = self.cfg.tracker.remote.noise(r);
        let sigma_v = self.cfg.tracker.remote.sigma_m.max(0.5);
        let kf = KalmanFilter::with_variances(model, b, &var)
            .with_velocity([r.velocity[0], r.velocity[1]], sigma_v);
        let t = self.new_track(r.class, kf, TrackSource::Remote, r.score, 0.5);
        self.tracks.push(t);
        self.stats.remote_births += 1;
    }

    /// State update from a 2D match (docs/algorithm.md §4): the track's 2D box in camera `c` is
    /// overwritten; the 3D state stays at its prediction.
    fn update_2d(&mut self, track: usize, c: usize, b: Box2D) {
        let t = &mut self.tracks[track];
        set_2d(t, c, b);
        t.time_since_update = 0;
        t.hits += 1;
        t.last_update = UpdateKind::TwoD { camera: c };
        self.stats.updates_2d += 1;
    }

    /// `score_model = "confidence"` (docs/algorithm.md §6.1): a track without a 3D hit in this
    /// frame has its confidence multiplied by `confidence_decay`.
    fn decay_confidence(&mut self) {
        let tp = &self.cfg.tracker;
        if tp.score_model != ScoreModel::Confidence {
            return;
        }
        for t in &mut self.tracks {
            if t.last_update != UpdateKind::ThreeD {
                t.confidence.decay(tp.confidence_decay);
                t.score = confidence::score(tp, &t.confidence);
            }
        }
    }

    /// Death (docs/algorithm.md §6): a track is removed when `time_since_update ≥ Age_max`.
    fn death(&mut self) {
        let params = &self.params;
        self.tracks
            .retain(|t| t.time_since_update < params[t.class.index()].max_age);
    }

    /// The class's `fused_bonus` for an instance with a 2D box, else 0.
    fn fused_bonus(&self, inst: &Instance) -> f64 {
        match inst.det2d {
            Some(_) => self.params[inst.class.index()].fused_bonus,
            None => 0.0,
        }
    }

    /// Birth (docs/algorithm.md §6): every instance with a 3D box left unmatched after the
    /// first stage starts a track.
    fn birth(&mut self, frame: &Frame, matched: &[bool]) {
        for (inst, _) in frame.instances.iter().zip(matched).filter(|(_, m)| !**m) {
            let Some(d) = inst.det3d else { continue };
            let score = frame.dets3d[d].score;
            let p = confidence::kept_probability(&self.cfg.tracker, score).unwrap_or(0.5);
            let score = score + self.fused_bonus(inst);
            let mut kf = KalmanFilter::new(&self.models[inst.class.index()], &frame.world3d[d]);
            if let (Some(v), Some(sigma)) = (
                frame.dets3d[d].velocity,
                self.cfg.kalman.detection_velocity_sigma,
            ) {
                kf = kf.with_velocity(rotate_ground(frame.world_from_ego.matrix(), v), sigma);
            }
            let mut t = self.new_track(inst.class, kf, TrackSource::Lidar, score, p);
            if let Some((c, j2)) = inst.det2d {
                set_2d(&mut t, c, frame.dets2d[c][j2].bbox);
            }
            self.tracks.push(t);
        }
    }

    /// A new track with the next id (counted as born): one hit, age 1, updated now, its 2D
    /// evidence `long_ago_2d` old until a 2D box is set.
    fn new_track(
        &mut self,
        class: ClassId,
        kf: KalmanFilter,
        source: TrackSource,
        score: f64,
        confidence: f64,
    ) -> Track {
        let t = Track {
            id: self.next_id,
            class,
            kf,
            source,
            score,
            confidence: Confidence::born(confidence),
            hits: 1,
            age: 1,
            time_since_update: 0,
            time_since_2d_update: self.cfg.tracker.long_ago_2d,
            boxes2d: vec![None; self.cameras.len()],
            last_camera: None,
            last_update: UpdateKind::Born,
            matched2d: None,
            pending: Vec::new(),
        };
        self.next_id += 1;
        self.stats.tracks_born += 1;
        t
    }

    /// Image-first tracks (docs/algorithm.md §10): a 2D-only instance that no track claimed,
    /// of a class with `[classes.NAME.image]`, starts a track at its monocular estimate when
    /// that is at least `min_depth` away.
    ///
    /// A detection that a track of its class (one matched in another camera, or one just born
    /// from another camera's box of the same object) covers by IoU ≥ θ_2d in this camera is
    /// that track's, not a new object; one entering this camera's view (near its left or right border)
    /// may continue an image track that left another camera's ([`Tracker::camera_handover`]).
    fn birth_image(&mut self, frame: &Frame, matched: &[bool]) {
        let n_cams = self.cameras.len();
        let mut world_cams: Vec<Option<Camera>> = vec![None; n_cams];
        for (inst, _) in frame.instances.iter().zip(matched).filter(|(_, m)| !**m) {
            let (None, Some((c, j))) = (inst.det3d, inst.det2d) else {
                continue;
            };
            let Some(prior) = self.params[inst.class.index()].image else {
                continue;
            };
            let det = &frame.dets2d[c][j];
            let Some(cam) = self.world_camera(&mut world_cams, c, frame) else {
                continue;
            };
            let theta = self.params[inst.class.index()].second_stage_iou;
            let covered = (self.tracks.iter())
                .filter(|t| t.class == inst.class)
                .filter_map(|t| cam.project_box(&t.kf.state_box()))
                .any(|b| b.iou(&det.bbox) >= theta.max(f64::MIN_POSITIVE));
            if covered {
                continue;
            }
            let Some(est) = monocular::estimate(&self.cameras[c], &det.bbox, &prior)
                .filter(|e| e.depth >= prior.min_depth)
            else {
                continue;
            };
            let world = frame.world_from_ego.apply(&est.ego);
            let handed = if self.cameras[c].near_side_border(&det.bbox) {
                self.camera_handover(inst.class, c, &world, &est.variance, frame, &mut world_cams)
            } else {
                None
            };
            if let Some(k) = handed {
                self.update_2d(k, c, det.bbox);
                self.update_image(k, c, det, frame);
                self.stats.camera_handovers += 1;
                continue;
            }
            let model = &self.models[inst.class.index()];
            let kf = KalmanFilter::with_variances(model, &world, &est.variance);
            let mut t = self.new_track(inst.class, kf, TrackSource::Image, det.score, 0.5);
            t.last_update = UpdateKind::TwoD { camera: c };
            set_2d(&mut t, c, det.bbox);
            self.stats.image_tracks_born += 1;
            self.tracks.push(t);
        }
    }

    /// The image track that a 2D-only box of camera `c`, whose monocular estimate is `world`
    /// (variances `variance`), continues across cameras (docs/algorithm.md §10): of the class's
    /// image tracks not updated in this frame whose last 2D box was in another camera and whose
    /// predicted box has left that camera's view (or is near its left or right border), the nearest within
    /// `handover_sigmas` standard deviations on the ground.
    fn camera_handover(
        &self,
        class: ClassId,
        c: usize,
        world: &Box3D,
        variance: &[f64; 7],
        frame: &Frame,
        world_cams: &mut [Option<Camera>],
    ) -> Option<usize> {
        let sigmas = self.params[class.index()].image?.handover_sigmas;
        if sigmas <= 0.0 {
            return None;
        }
        let mut best: Option<(usize, f64)> = None;
        for (k, t) in self.tracks.iter().enumerate() {
            let Some(last) = t.last_camera else {
                continue;
            };
            if t.class != class
                || t.source != TrackSource::Image
                || t.time_since_update == 0
                || last == c
            {
                continue;
            }
            let predicted = t.kf.state_box();
            let Some(last_cam) = self.world_camera(world_cams, last, frame) else {
                continue;
            };
            if !(last_cam.project_box(&predicted)).is_none_or(|b| last_cam.near_side_border(&b)) {
                continue;
            }
            let pv = t.kf.position_variance();
            let d2: f64 = (0..2)
                .map(|i| (world.center[i] - predicted.center[i]).powi(2) / (pv[i] + variance[i]))
                .sum();
            if d2 <= sigmas * sigmas && best.is_none_or(|(_, b)| d2 < b) {
                best = Some((k, d2));
            }
        }
        best.map(|(k, _)| k)
    }

    /// Camera `c` for world-frame boxes (`None`: no such camera), made once per frame in
    /// `world_cams`.
    fn world_camera<'a>(
        &self,
        world_cams: &'a mut [Option<Camera>],
        c: usize,
        frame: &Frame,
    ) -> Option<&'a Camera> {
        let cam = self.cameras.get(c)?;
        let slot = world_cams.get_mut(c)?;
        Some(slot.get_or_insert_with(|| cam.seen_from(frame.ego_from_world.matrix())))
    }

    /// An image track's 3D update from its 2D match in camera `c` (docs/algorithm.md §10):
    /// the monocular estimate as a weak measurement; its yaw is the direction of the track's
    /// motion once it moves, else along the ray. The score is the 2D detection's.
    fn update_image(&mut self, track: usize, c: usize, det: &Detection2D, frame: &Frame) {
        let t = &mut self.tracks[track];
        t.score = det.score;
        let Some(prior) = self.params[t.class.index()].image else {
            return;
        };
        let Some(est) = monocular::estimate(&self.cameras[c], &det.bbox, &prior) else {
            return;
        };
        let mut world = frame.world_from_ego.apply(&est.ego);
        let mut noise = est.variance;
        let [vx, vy, _] = t.kf.velocity();
        if vx.hypot(vy) >= MOVING_SPEED {
            world.yaw = vy.atan2(vx);
            noise[3] = MOVING_YAW_VARIANCE;
        }
        t.kf.update_with_noise(&world, &noise);
    }

    /// Report (docs/algorithm.md §6): the tracks matched in this frame (or coasting for at
    /// most `report_coasting` frames) that the score rule reports, with their reported score.
    ///
    /// With `backfill`, a matched track that is not confirmed yet keeps the report it
    /// would have made as confirmed; once confirmed, those go to [`Tracker::take_backfill`].
    fn report(&mut self, frame: &Frame, out: &mut Vec<TrackReport>) {
        let mut tracks = std::mem::take(&mut self.tracks);
        for t in &mut tracks {
            let p = &self.params[t.class.index()];
            let min_hits = match (t.source, p.image) {
                (TrackSource::Image, Some(i)) => i.min_hits,
                _ => p.min_hits,
            };
            let confirmed =
                t.hits >= min_hits || (self.frame_count <= u64::from(min_hits) && t.hits >= t.age);
            if t.time_since_update > p.report_coasting {
                continue;
            }
            if p.backfill && !confirmed && t.time_since_update == 0 {
                if let Some(score) = self.reported_score(t, p, true) {
                    let r = track_report(t, frame, score, false);
                    t.pending.push((self.frame_count, r));
                }
            }
            let Some(score) = self.reported_score(t, p, confirmed) else {
                continue;
            };
            if confirmed && !t.pending.is_empty() {
                self.backfill.append(&mut t.pending);
            }
            out.push(track_report(t, frame, score, confirmed));
        }
        self.tracks = tracks;
    }

    /// The score rule (docs/algorithm.md §6): `None` when the track is not reported. The
    /// reference rule reports confirmed tracks with `s`, or
    /// `s / (2 · (time_since_2d_update + 1 − Age_2d))` once the 2D evidence is `Age_2d` frames
    /// old; the paper's rule halves the scores of unconfirmed tracks.
    fn reported_score(&self, t: &Track, p: &ClassParams, confirmed: bool) -> Option<f64> {
        let decay_steps = if p.score_decay_2d
            && self.cfg.tracker.use_2d
            && t.time_since_2d_update >= p.max_age_2d
        {
            t.time_since_2d_update + 1 - p.max_age_2d
        } else {
            0
        };
        match self.cfg.tracker.score_rule {
            ScoreRule::Reference if !confirmed => None,
            ScoreRule::Reference if decay_steps > 0 => {
                Some(self.divided(t.score, 2.0 * f64::from(decay_steps)))
            }
            ScoreRule::Reference => Some(t.score),
            ScoreRule::HalveUnconfirmed if confirmed => Some(t.score),
            ScoreRule::HalveUnconfirmed => Some(self.divided(t.score, 2.0)),
        }
    }

    /// A score divided by `by` ≥ 1, as the score rule divides (docs/algorithm.md §6): with a
    /// fitted calibration the odds of the probability the score stands for are divided
    /// (`fit_logit`: `s − fit_spread · ln by`, on the logit itself; `fit`: `p / (p + (1 − p) ·
    /// by)`, `p` clamped to [0, 1]), so the score falls whatever its sign — a negative
    /// `fit_logit` score halved would rise; uncalibrated, the score itself (the reference's
    /// rule, on the detector's own scale).
    fn divided(&self, score: f64, by: f64) -> f64 {
        let t = &self.cfg.tracker;
        match t.score_calibration {
            ScoreCalibration::FitLogit => score - t.fit_spread * by.ln(),
            ScoreCalibration::Fit => {
                let p = score.clamp(0.0, 1.0);
                p / (p + (1.0 - p) * by)
            }
            ScoreCalibration::None => score / by,
        }
    }
}

/// A track's report in this frame with the given score.
fn track_report(t: &Track, frame: &Frame, score: f64, confirmed: bool) -> TrackReport {
    let world = t.kf.state_box();
    TrackReport {
        id: t.id,
        class: t.class,
        world,
        ego: frame.ego_from_world.apply(&world),
        velocity: t.kf.velocity(),
        position_sigma: t.kf.position_variance().map(f64::sqrt),
        score,
        confirmed,
        hits: t.hits,
        age: t.age,
        time_since_update: t.time_since_update,
        time_since_2d_update: t.time_since_2d_update,
        last_update: t.last_update,
        matched2d: t.matched2d,
        source: t.source,
    }
}

/// The positions of the items of each class (`None`: the item takes no part), ascending:
/// `out[class]`.
fn indices_by_class(
    n_classes: usize,
    classes: impl Iterator<Item = Option<ClassId>>,
) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); n_classes];
    for (k, class) in classes.enumerate() {
        if let Some(v) = class.and_then(|c| out.get_mut(c.index())) {
            v.push(k);
        }
    }
    out
}

/// Overwrites the track's 2D box in camera `c`, `time_since_2d_update = 0`.
fn set_2d(t: &mut Track, c: usize, b: Box2D) {
    if let Some(slot) = t.boxes2d.get_mut(c) {
        *slot = Some(b);
    }
    t.time_since_2d_update = 0;
    t.matched2d = Some((c, b));
    t.last_camera = Some(c);
}

/// The first stage's affinities of detections (`None`: no 3D box) and predicted tracks, behind
/// the spatial gate (docs/algorithm.md §2): as squares around the centres, both distances are
/// at least |Δx| and |Δy| (the track a point, the detection ±θ); overlapping footprints are
/// within the sum of their half-diagonals in x and in y. With an infinite distance θ no gate applies.
///
/// An image track (`image[j]`, docs/algorithm.md §10) is compared by the ground distance instead
/// of the scaled distance: its yaw and size are the prior's, not measured.
fn first_stage_affinities(
    metric: FirstStageMetric,
    theta: f64,
    dets: &[Option<&Box3D>],
    (trks, image): (&[&Box3D], &[bool]),
) -> Affinity {
    let pair = |i: usize, j: usize| {
        let m = match metric {
            FirstStageMetric::ScaledDistance if image[j] => FirstStageMetric::GroundDistance,
            m => m,
        };
        first_stage_affinity(m, dets[i]?, trks[j], theta)
    };
    if metric != FirstStageMetric::Iou3d && !theta.is_finite() {
        return Affinity::build(dets.len(), trks.len(), pair);
    }
    let half_width = |b: &Box3D, is_det: bool| match metric {
        FirstStageMetric::Iou3d => 0.5 * b.size[0].hypot(b.size[1]) * (1.0 + 1e-9),
        _ if is_det => theta,
        _ => 0.0,
    };
    let rect =
        |b: &Box3D, is_det: bool| Rect::around(b.center[0], b.center[1], half_width(b, is_det));
    Affinity::gated(
        dets.len(),
        trks.len(),
        trks.iter().enumerate().map(|(j, b)| (j, rect(b, false))),
        |i| dets[i].map(|b| rect(b, true)),
        pair,
    )
}

/// The first stage's affinity (higher is better) when the pair is admissible:
/// `−d` for the scaled distance `d = ‖ρ_i − ρ_j‖ · (2 − cos Δθ)` or the ground-plane distance
/// with `d ≤ θ`, the 3D IoU with `IoU ≥ θ`.
fn first_stage_affinity(
    metric: FirstStageMetric,
    det: &Box3D,
    trk: &Box3D,
    theta: f64,
) -> Option<f64> {
    match metric {
        FirstStageMetric::ScaledDistance => {
            // The yaw factor is at least 1: a pair already farther than θ is out without it.
            if ground_distance(det, trk) > theta {
                return None;
            }
            let d = scaled_distance(det, trk);
            (d <= theta).then_some(-d)
        }
        FirstStageMetric::GroundDistance => {
            let d = ground_distance(det, trk);
            (d <= theta).then_some(-d)
        }
        FirstStageMetric::Iou3d => {
            let v = iou_3d(det, trk);
            (v >= theta && v > 0.0).then_some(v)
        }
    }
}

/// A box the tracker accepts: finite numbers, positive sizes.
pub fn valid_box3d(b: &Box3D) -> bool {
    b.center.iter().all(|v| v.is_finite())
        && b.size.iter().all(|v| v.is_finite() && *v > 0.0)
        && b.yaw.is_finite()
}

/// A 2D box the tracker accepts: finite, non-empty.
pub fn valid_box2d(b: &Box2D) -> bool {
    [b.x1, b.y1, b.x2, b.y2].iter().all(|v| v.is_finite()) && b.x2 > b.x1 && b.y2 > b.y1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        crate::tracking::geometry::test_camera("front", 0.0)
    }

    fn tracker() -> (Tracker, ClassId, ClassId) {
        let cfg = TrackerConfig::kitti_reference();
        let car = cfg.class_id("car").unwrap();
        let ped = cfg.class_id("pedestrian").unwrap();
        (Tracker::new(cfg, vec![camera()]), car, ped)
    }

    fn car_at(x: f64, class: ClassId, score: f64) -> Detection3D {
        Detection3D {
            bbox: Box3D::new([x, 0.0, 0.0], [4.0, 1.8, 1.5], 0.0),
            class,
            score,
            velocity: None,
        }
    }

    fn frame(f: u32, d3: Vec<Detection3D>, d2: Vec<Detection2D>) -> FrameInput {
        FrameInput {
            time: f64::from(f) * 0.1,
            ego_pose: None,
            dets3d: d3,
            dets2d: vec![d2],
            remote: Vec::new(),
        }
    }

    /// `fused_bonus` adds to the score of a 3D detection fused with a 2D box, at birth and at
    /// an update, and to no other.
    #[test]
    fn the_fused_bonus_raises_fused_detections_only() {
        let scores = |bonus: f64, with_2d: bool| {
            let mut cfg = TrackerConfig::kitti_reference();
            let car = cfg.class_id("car").unwrap();
            cfg.classes.get_mut("car").unwrap().fused_bonus = bonus;
            let mut t = Tracker::new(cfg, vec![camera()]);
            (0..3)
                .map(|f| {
                    let d3 = car_at(20.0 + f64::from(f) * 0.5, car, 5.0 + f64::from(f));
                    let d2 = (camera().project_box(&d3.bbox))
                        .filter(|_| with_2d)
                        .map(|b| Detection2D::new(b, car, 0.9));
                    t.step(&frame(f, vec![d3], d2.into_iter().collect()));
                    t.tracks()[0].score
                })
                .collect::<Vec<f64>>()
        };
        assert_eq!(scores(0.0, true), vec![5.0, 6.0, 7.0]);
        assert_eq!(scores(2.5, true), vec![7.5, 8.5, 9.5]);
        assert_eq!(scores(2.5, false), vec![5.0, 6.0, 7.0]);
    }

    /// `fused_det_score` lets a 3D detection below `det_score` through when fusion pairs it
    /// with a 2D box; an unfused one below `det_score` is dropped either way.
    #[test]
    fn a_weak_fused_detection_passes_fused_det_score_only() {
        let tracks = |fused_det_score: Option<f64>, with_2d: bool| {
            let mut cfg = TrackerConfig::kitti_reference();
            let car = cfg.class_id("car").unwrap();
            let p = cfg.classes.get_mut("car").unwrap();
            (p.det_score, p.fused_det_score) = (0.0, fused_det_score);
            cfg.validate().unwrap();
            let mut t = Tracker::new(cfg, vec![camera()]);
            // A weak box (score −1) and, 15 m further, a strong one without 2D.
            let weak = car_at(20.0, car, -1.0);
            let strong = car_at(35.0, car, 5.0);
            let d2 = (camera().project_box(&weak.bbox))
                .filter(|_| with_2d)
                .map(|b| Detection2D::new(b, car, 0.9));
            t.step(&frame(0, vec![weak, strong], d2.into_iter().collect()));
            t.tracks().len()
        };
        assert_eq!(tracks(None, true), 1, "the reference: one filter for all");
        assert_eq!(tracks(Some(-2.0), true), 2, "fused: kept");
        assert_eq!(
            tracks(Some(-0.5), true),
            1,
            "fused, but below fused_det_score"
        );
        assert_eq!(tracks(Some(-2.0), false), 1, "unfused: det_score");
        // Above det_score it would filter fused boxes harder than unfused ones: refused.
        let mut cfg = TrackerConfig::kitti_reference();
        cfg.classes.get_mut("car").unwrap().fused_det_score = Some(1.0);
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("classes.car.fused_det_score"), "{e}");
    }

    #[test]
    fn birth_2d_only_update_and_death() {
        let (mut t, car, _) = tracker();
        let d3 = car_at(20.0, car, 8.0);
        let b2 = camera().project_box(&d3.bbox).unwrap();
        // Frame 0: a fused instance starts a track, confirmed at once (min_hits 1).
        let out = t.step(&frame(0, vec![d3], vec![Detection2D::new(b2, car, 0.9)]));
        assert_eq!(out.len(), 1);
        let id = out[0].id;
        assert_eq!((out[0].hits, out[0].time_since_2d_update), (1, 0));
        assert_eq!(out[0].last_update, UpdateKind::Born);
        assert_eq!(out[0].score, 8.0);
        // Frame 1: only a 2D box: the second stage keeps the track alive, 3D state predicted.
        let out = t.step(&frame(1, vec![], vec![Detection2D::new(b2, car, 0.9)]));
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].id, id);
        assert_eq!(out[0].last_update, UpdateKind::TwoD { camera: 0 });
        assert_eq!((out[0].hits, out[0].time_since_update), (2, 0));
        assert!((out[0].world.center[0] - 20.0).abs() < 1e-9);
        // Frames 2–3: nothing; the track lives on unreported (tsu 1, 2) ...
        assert!(t.step(&frame(2, vec![], vec![])).is_empty());
        assert!(t.step(&frame(3, vec![], vec![])).is_empty());
        assert_eq!(t.tracks().len(), 1);
        // ... and dies when time_since_update reaches Age_max = 3.
        assert!(t.step(&frame(4, vec![], vec![])).is_empty());
        assert!(t.tracks().is_empty());
    }

    #[test]
    fn a_track_starts_with_its_detections_velocity_when_configured() {
        let fast = |x: f64, car: ClassId| Detection3D {
            velocity: Some([30.0, 0.0]),
            ..car_at(x, car, 8.0)
        };
        for sigma in [None, Some(0.5)] {
            let mut cfg = TrackerConfig::kitti_reference();
            cfg.kalman.detection_velocity_sigma = sigma;
            let car = cfg.class_id("car").unwrap();
            let mut t = Tracker::new(cfg, vec![camera()]);
            let born = t.step(&frame(0, vec![fast(20.0, car)], vec![]));
            assert_eq!(born.len(), 1);
            let want = if sigma.is_some() { 30.0 } else { 0.0 };
            assert_eq!(born[0].velocity[0], want, "{sigma:?}");
            // 0.1 s later the car is 3 m on: a track that knows its velocity predicts it there.
            let next = t.step(&frame(1, vec![fast(23.0, car)], vec![]));
            if sigma.is_some() {
                assert_eq!(next.len(), 1);
                assert_eq!(next[0].id, born[0].id);
                assert!((next[0].world.center[0] - 23.0).abs() < 0.05, "{next:?}");
            }
        }
    }

    /// A tracker whose cars start image tracks (the test camera 0.75 m above the ground, the
    /// height of the cars' centres), with the first stage's θ.
    fn image_tracker(min_depth: f64, first_stage: f64) -> (Tracker, ClassId) {
        let mut cfg = TrackerConfig::kitti_reference();
        let car = cfg.class_id("car").unwrap();
        let c = cfg.classes.get_mut("car").unwrap();
        c.first_stage_threshold = first_stage;
        c.image = Some(crate::tracking::config::ImageTracks {
            size: [4.0, 1.8, 1.5],
            min_hits: 3,
            depth_sigma: 0.1,
            edge_sigma: 0.05,
            min_depth,
            handover_sigmas: 0.0,
        });
        let cam = camera().with_ground(-0.75);
        (Tracker::new(cfg, vec![cam]), car)
    }

    /// A car seen in the image only, `x` metres ahead.
    fn far_car(x: f64, car: ClassId) -> (Box3D, Detection2D) {
        let b = Box3D::new([x, 1.0, 0.0], [4.0, 1.8, 1.5], 0.0);
        (
            b,
            Detection2D::new(camera().project_box(&b).unwrap(), car, 0.9),
        )
    }

    /// An object seen first in the image starts a track there, reported once it has
    /// `image.min_hits` 2D hits, near where it is; the LiDAR's first box of it continues the
    /// same track — through the first stage when the monocular box is within θ_3d, through its
    /// 2D box otherwise.
    #[test]
    fn an_image_track_starts_in_the_image_and_the_lidar_continues_it() {
        for first_stage in [3.5, 0.01] {
            let (mut t, car) = image_tracker(30.0, first_stage);
            // The first frames confirm every track at once (the reference's rule): start later.
            for f in 0..4 {
                assert!(t.step(&frame(f, vec![], vec![])).is_empty());
            }
            let mut id = None;
            for f in 4..8 {
                let (truth, d2) = far_car(64.0 - f64::from(f), car);
                let out = t.step(&frame(f, vec![], vec![d2]));
                // Born at frame 4, hits 1, 2, 3, 4: reported from frame 6.
                assert_eq!(out.len(), usize::from(f >= 6), "frame {f}: {out:?}");
                if let Some(r) = out.first() {
                    assert_eq!(r.source, TrackSource::Image);
                    assert_eq!(r.last_update, UpdateKind::TwoD { camera: 0 });
                    let err = (r.world.center[0] - truth.center[0]).hypot(r.world.center[1] - 1.0);
                    assert!(err < 3.0, "{r:?} vs {truth:?}");
                    assert!(id.is_none_or(|i| i == r.id));
                    id = Some(r.id);
                }
            }
            let (truth, d2) = far_car(56.0, car);
            let d3 = Detection3D {
                bbox: truth,
                class: car,
                score: 8.0,
                velocity: None,
            };
            let out = t.step(&frame(8, vec![d3], vec![d2]));
            assert_eq!(out.len(), 1, "{out:?}");
            assert_eq!(Some(out[0].id), id);
            assert_eq!(out[0].source, TrackSource::Lidar);
            assert_eq!(out[0].last_update, UpdateKind::ThreeD);
            assert_eq!(out[0].world.center, truth.center);
            assert_eq!(
                (t.stats().image_tracks_born, t.stats().image_handovers),
                (1, 1)
            );
        }
    }

    /// A car driving from 100 m to 30 m, seen in the image all the way and by the LiDAR from
    /// 40 m on (the 2D detector missing it every fifth frame): one track, one id, reported
    /// from its third image hit on; a LiDAR track from its first 3D box.
    #[test]
    fn a_car_from_100_m_into_the_lidar_range_keeps_one_id() {
        let (mut t, car) = image_tracker(40.0, 3.5);
        for f in 0..4 {
            t.step(&frame(f, vec![], vec![]));
        }
        let mut ids = std::collections::BTreeSet::new();
        let mut sources = Vec::new();
        for (k, x) in (30..=100).rev().enumerate() {
            let f = 4 + k as u32;
            let (truth, d2) = far_car(f64::from(x), car);
            let d2 = if k % 5 == 4 { vec![] } else { vec![d2] };
            let d3 = if x <= 40 {
                vec![Detection3D {
                    bbox: truth,
                    class: car,
                    score: 8.0,
                    velocity: None,
                }]
            } else {
                vec![]
            };
            for r in t.step(&frame(f, d3, d2)) {
                ids.insert(r.id);
                sources.push((x, r.source));
            }
        }
        assert_eq!(ids.len(), 1, "{ids:?}");
        assert_eq!(t.stats().tracks_born, 1);
        assert!(
            sources
                .iter()
                .any(|&(x, s)| x > 90 && s == TrackSource::Image)
        );
        assert!((sources.iter()).all(|&(x, s)| (x > 40) == (s == TrackSource::Image)));
    }

    /// A tracker of `cfg` on the front test camera and one turned by `left_yaw`, both 0.75 m
    /// above the ground, past the first frames (which confirm every track at once).
    fn two_camera_tracker(cfg: TrackerConfig, left_yaw: f64) -> (Tracker, Vec<Camera>) {
        let cams = vec![
            camera().with_ground(-0.75),
            crate::tracking::geometry::test_camera("left", left_yaw).with_ground(-0.75),
        ];
        let mut t = Tracker::new(cfg, cams.clone());
        for f in 0..4 {
            t.step(&frame(f, vec![], vec![]));
        }
        (t, cams)
    }

    /// Frame `4 + k` with the 2D boxes of `b` in every camera that sees it, each through
    /// `detect`.
    fn seen_in_cameras(
        k: u32,
        cams: &[Camera],
        b: &Box3D,
        car: ClassId,
        mut detect: impl FnMut(Box2D) -> Box2D,
    ) -> FrameInput {
        let dets2d = (cams.iter())
            .map(|c| {
                (c.project_box(b)
                    .map(|p| Detection2D::new(detect(p), car, 0.9)))
                .into_iter()
                .collect()
            })
            .collect();
        FrameInput {
            time: f64::from(4 + k) * 0.1,
            ego_pose: None,
            dets3d: vec![],
            dets2d,
            remote: Vec::new(),
        }
    }

    /// An image track crossing from one camera's image into the next (60 m away, moving
    /// across both fields of view at 5 m/s) keeps its id: its 3D box projects into the second camera
    /// where the object's box is.
    #[test]
    fn an_image_track_keeps_its_id_from_one_camera_into_the_next() {
        let (one_camera, car) = image_tracker(40.0, 3.5);
        let (mut t, cams) = two_camera_tracker(one_camera.config().clone(), 1.0);
        let (mut ids, mut seen) = (std::collections::BTreeSet::new(), [0, 0]);
        for k in 0..150 {
            // Bearing from 10° to 80° at 60 m: 0.5 m a frame.
            let a = (10.0 + 70.0 * f64::from(k) / 149.0).to_radians();
            let b = Box3D::new([60.0 * a.cos(), 60.0 * a.sin(), 0.0], [4.0, 1.8, 1.5], a);
            for r in t.step(&seen_in_cameras(k, &cams, &b, car, |p| p)) {
                ids.insert(r.id);
                if let Some((c, _)) = r.matched2d {
                    seen[c] += 1;
                }
            }
        }
        assert_eq!(ids.len(), 1, "{ids:?} {:?}", t.stats());
        assert!(seen[0] >= 5 && seen[1] >= 5, "{seen:?}");
    }

    /// Two cameras with 14° between their fields of view, a car 60 m away driving across both
    /// at 10 m/s, its 2D boxes noisy: unseen for about a second between them (too long for the
    /// coasting track's projection to meet its box in the second camera), it keeps its id when
    /// it appears there (its estimate agrees with the coasting track's place) with
    /// `handover_sigmas = 3`, and gets a second id with the default 0.
    #[test]
    fn an_image_track_keeps_its_id_across_a_gap_between_cameras() {
        for (sigmas, n_ids) in [(3.0, 1), (0.0, 2)] {
            let (one_camera, car) = image_tracker(40.0, 3.5);
            let mut cfg = one_camera.config().clone();
            let c = cfg.classes.get_mut("car").unwrap();
            c.max_age = 15;
            c.image.as_mut().unwrap().handover_sigmas = sigmas;
            let (mut t, cams) = two_camera_tracker(cfg, 2.0);
            // Each edge off by up to 4 % of the box's size, as the simulator's 2D detector.
            let mut u = crate::tracking::geometry::test_uniform(7);
            let mut noisy = |p: Box2D| {
                let (w, h) = (p.width(), p.height());
                let mut e = |s: f64| 0.08 * s * (u() - 0.5);
                Box2D::new(
                    p.x1 + e(w),
                    p.y1 + e(h),
                    p.x2 + e(w),
                    (p.y2 + e(h)).min(p.y2),
                )
            };
            let (mut ids, mut unseen) = (std::collections::BTreeSet::new(), 0);
            for k in 0..85 {
                // Bearing from 20° to 100° at 60 m: 1 m a frame.
                let a = 20f64.to_radians() + f64::from(k) / 60.0;
                let b = Box3D::new(
                    [60.0 * a.cos(), 60.0 * a.sin(), 0.0],
                    [4.0, 1.8, 1.5],
                    a + std::f64::consts::FRAC_PI_2,
                );
                let input = seen_in_cameras(k, &cams, &b, car, &mut noisy);
                unseen += usize::from(input.dets2d.iter().all(Vec::is_empty));
                ids.extend(t.step(&input).iter().map(|r| r.id));
            }
            assert!(unseen >= 8, "the gap: {unseen} frames");
            assert_eq!(ids.len(), n_ids, "{sigmas}: {ids:?} {:?}", t.stats());
            assert_eq!(t.stats().camera_handovers > 0, sigmas > 0.0);
        }
    }

    /// No image track starts nearer than `min_depth`, or for a class without `[image]`.
    #[test]
    fn image_tracks_start_beyond_min_depth_and_only_where_configured() {
        for (x, min_depth, born) in [(50.0, 30.0, 1), (20.0, 30.0, 0), (20.0, 0.0, 1)] {
            let (mut t, car) = image_tracker(min_depth, 3.5);
            t.step(&frame(0, vec![], vec![far_car(x, car).1]));
            assert_eq!(t.tracks().len(), born, "{x} m, min_depth {min_depth}");
            assert_eq!(t.stats().image_tracks_born, born as u64);
        }
        let (mut t, car, _) = tracker();
        t.step(&frame(0, vec![], vec![far_car(50.0, car).1]));
        assert!(t.tracks().is_empty());
    }

    /// A result file writes a track's 2D match, clipped, in its own camera only.
    #[test]
    fn the_image_box_is_the_2d_match_in_its_camera() {
        let cam = camera();
        let (w, h) = (cam.width, cam.height);
        let mut t = OutputTrack {
            frame: 0,
            id: 1,
            class: "car",
            ego: Box3D::new([20.0, 0.0, 0.0], [4.0, 1.8, 1.5], 0.0),
            score: 1.0,
            matched2d: Some((cam.name.as_str(), Box2D::new(-5.0, 10.0, 40.0, h + 3.0))),
            source: TrackSource::Lidar,
        };
        assert_eq!(t.image_box(&cam), Some(Box2D::new(0.0, 10.0, 40.0, h)));
        let other = crate::tracking::geometry::test_camera("left", 1.0);
        assert_eq!(t.image_box(&other), None);
        t.matched2d = Some((cam.name.as_str(), Box2D::new(w + 1.0, 0.0, w + 9.0, 5.0)));
        assert_eq!(t.image_box(&cam), None);
        t.matched2d = None;
        assert_eq!(t.image_box(&cam), None);
    }

    /// With `score_model = "confidence"` the reported score rises with each 3D hit (by
    /// `confidence_gain`) and falls by `confidence_decay` in a frame with only a 2D match.
    #[test]
    fn confidence_rises_with_hits_and_decays_without() {
        let run = |model: ScoreModel, gain: f64, decay: f64| {
            let mut cfg = TrackerConfig::kitti_reference();
            cfg.tracker.score_calibration = crate::tracking::config::ScoreCalibration::FitLogit;
            (cfg.tracker.fit_center, cfg.tracker.fit_spread) = (3.0, 2.0);
            cfg.tracker.score_model = model;
            cfg.tracker.confidence_gain = gain;
            cfg.tracker.confidence_decay = decay;
            let car = cfg.class_id("car").unwrap();
            let mut t = Tracker::new(cfg, vec![camera()]);
            let d3 = car_at(20.0, car, 3.0);
            let b2 = camera().project_box(&d3.bbox).unwrap();
            let d2 = || vec![Detection2D::new(b2, car, 0.9)];
            let mut scores = Vec::new();
            for f in 0..3 {
                scores.push(t.step(&frame(f, vec![d3], d2()))[0].score);
            }
            scores.push(t.step(&frame(3, vec![], d2()))[0].score);
            scores
        };
        // The latest detection's score: 3 (the median, p = ½) throughout.
        assert_eq!(run(ScoreModel::Latest, 1.0, 0.5), vec![3.0; 4]);
        // p = ½, ¾, ⅞, then ⅞·½ = 7/16: the score is 3 + 2·logit(p).
        let logit = |p: f64| (p / (1.0 - p)).ln();
        let want = [0.5, 0.75, 0.875, 0.4375].map(|p| 3.0 + 2.0 * logit(p));
        let got = run(ScoreModel::Confidence, 1.0, 0.5);
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
        }
        // Half the gain: 1 − ½·½^½ after the second hit.
        let got = run(ScoreModel::Confidence, 0.5, 0.5);
        let p2 = 1.0 - 0.5 * 0.5f64.sqrt();
        assert!((got[1] - (3.0 + 2.0 * logit(p2))).abs() < 1e-9, "{got:?}");
        // No decay: the score stays after the 2D-only frame.
        let got = run(ScoreModel::Confidence, 1.0, 1.0);
        assert!((got[3] - got[2]).abs() < 1e-9, "{got:?}");
    }

    #[test]
    fn coasting_tracks_are_reported_for_report_coasting_frames() {
        let mut cfg = TrackerConfig::kitti_reference();
        let car = cfg.class_id("car").unwrap();
        if let Some(p) = cfg.classes.get_mut("car") {
            p.report_coasting = 1;
        }
        let mut t = Tracker::new(cfg, vec![camera()]);
        // 10 m/s along x for two frames, then no detection.
        let id = t.step(&frame(0, vec![car_at(10.0, car, 4.0)], vec![]))[0].id;
        t.step(&frame(1, vec![car_at(11.0, car, 4.0)], vec![]));
        let out = t.step(&frame(2, vec![], vec![]));
        assert_eq!(
            out.len(),
            1,
            "one frame unmatched: reported at its prediction"
        );
        assert_eq!((out[0].id, out[0].time_since_update), (id, 1));
        assert_eq!(out[0].last_update, UpdateKind::Predicted);
        assert!(out[0].world.center[0] > 11.5, "{:?}", out[0].world);
        assert!(
            t.step(&frame(3, vec![], vec![])).is_empty(),
            "two frames: not any more"
        );
        assert_eq!(t.tracks().len(), 1);
        // The reference's rule (report_coasting 0) reports no unmatched track: see
        // birth_2d_only_update_and_death.
        let bad = crate::tracking::config::KITTI_REFERENCE_TOML.replace(
            "max_age_2d = 3\n\n[classes.pedestrian]",
            "max_age_2d = 3\nreport_coasting = 3\n\n[classes.pedestrian]",
        );
        let e = TrackerConfig::from_toml(&bad).unwrap_err();
        assert!(
            matches!(&e, crate::error::ConfigError::Invalid { field, .. } if field.ends_with(".report_coasting")),
            "{e}"
        );
    }

    #[test]
    fn first_stage_keeps_ids_and_score_decays_without_2d() {
        let (mut t, car, _) = tracker();
        let mut ids = Vec::new();
        for f in 0..6 {
            // 10 m/s along x, no 2D detections.
            let out = t.step(&frame(
                f,
                vec![car_at(10.0 + f64::from(f), car, 4.0)],
                vec![],
            ));
            assert_eq!(out.len(), 1);
            ids.push(out[0].id);
            // Born "long ago" in 2D (10): s / (2·(tsu2d + 1 − Age_2d)).
            let tsu2d = 10 + f;
            assert_eq!(out[0].time_since_2d_update, tsu2d);
            assert!((out[0].score - 4.0 / (2.0 * f64::from(tsu2d + 1 - 3))).abs() < 1e-12);
        }
        assert!(ids.iter().all(|&i| i == ids[0]));
        // The filter has learnt the velocity (m/s).
        let v = t.tracks()[0].kf.velocity();
        assert!((v[0] - 10.0).abs() < 1.0, "{v:?}");
        // A detection too far away (scaled distance > 3.5) starts a new track instead.
        let out = t.step(&frame(6, vec![car_at(30.0, car, 4.0)], vec![]));
        assert_eq!(out.len(), 1);
        assert_ne!(out[0].id, ids[0]);
    }

    /// With a fitted calibration the score rule divides the odds of the probability the score
    /// stands for, so a decayed score falls whatever its sign and the two fitted scales agree;
    /// uncalibrated it divides the score itself (the reference), which raises a negative one.
    #[test]
    fn the_score_decay_lowers_negative_scores_on_a_calibrated_scale() {
        let decayed = |cal: ScoreCalibration, score: f64| {
            let mut cfg = TrackerConfig::kitti_reference();
            cfg.tracker.score_calibration = cal;
            (cfg.tracker.fit_center, cfg.tracker.fit_spread) = (3.0, 2.0);
            cfg.classes.get_mut("car").unwrap().det_score = -1e9;
            let car = cfg.class_id("car").unwrap();
            let mut t = Tracker::new(cfg, vec![camera()]);
            // Born long ago in 2D (10): the first report is decayed by 2·(10 + 1 − 3) = 16.
            t.step(&frame(0, vec![car_at(10.0, car, score)], vec![]))[0].score
        };
        // The reference: −1 / 16 rises above −1.
        assert_eq!(decayed(ScoreCalibration::None, -1.0), -1.0 / 16.0);
        // fit_logit: −1 is logit −2; the odds divided by 16 give logit −2 − ln 16.
        let got = decayed(ScoreCalibration::FitLogit, -1.0);
        let want = 3.0 + 2.0 * (-2.0 - 16f64.ln());
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        assert!(got < -1.0);
        let got = decayed(ScoreCalibration::FitLogit, 7.0);
        assert!(
            (got - (3.0 + 2.0 * (2.0 - 16f64.ln()))).abs() < 1e-9,
            "{got}"
        );
        // fit: the quantile q = sigmoid(−2) decays to the same probability.
        let q = 1.0 / (1.0 + 2f64.exp());
        let got = decayed(ScoreCalibration::Fit, q);
        let p = 1.0 / (1.0 + (2.0 + 16f64.ln()).exp());
        assert!((got - p).abs() < 1e-12, "{got} vs {p}");
        // Scores from the wire need not be on the scale: still finite, still lower.
        let got = decayed(ScoreCalibration::FitLogit, -1e8);
        assert!(got.is_finite() && got < -1e8, "{got}");
        let got = decayed(ScoreCalibration::Fit, 3.0);
        assert!((0.0..=1.0).contains(&got), "{got}");
    }

    #[test]
    fn a_class_kalman_override_changes_that_class_only() {
        let run = |q_velocity: Option<f64>| {
            let mut cfg = TrackerConfig::kitti_reference();
            cfg.classes.get_mut("pedestrian").unwrap().kalman.q_velocity = q_velocity;
            let (car, ped) = (
                cfg.class_id("car").unwrap(),
                cfg.class_id("pedestrian").unwrap(),
            );
            let mut t = Tracker::new(cfg, vec![camera()]);
            for f in 0..6 {
                let x = 8.0 + 0.02 * f64::from(f * f);
                let mut p = car_at(x, ped, 3.0);
                p.bbox.center[1] = 5.0;
                p.bbox.size = [0.8, 0.6, 1.7];
                t.step(&frame(f, vec![p, car_at(30.0 + x, car, 3.0)], vec![]));
            }
            let v = |c: ClassId| {
                t.tracks()
                    .iter()
                    .find(|k| k.class == c)
                    .unwrap()
                    .kf
                    .velocity()
            };
            (v(car), v(ped))
        };
        let (car0, ped0) = run(None);
        let (car1, ped1) = run(Some(5.0));
        assert_eq!(car0, car1, "the car's filter is not the pedestrian's");
        assert!((ped0[0] - ped1[0]).abs() > 1e-3, "{ped0:?} vs {ped1:?}");
        let mut cfg = TrackerConfig::kitti_reference();
        cfg.classes.get_mut("pedestrian").unwrap().kalman.r = Some(-1.0);
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("classes.pedestrian.kalman.r"), "{e}");
    }

    #[test]
    fn backfill_reports_the_frames_before_confirmation() {
        let mut cfg = TrackerConfig::kitti_reference();
        let pc = cfg.classes.get_mut("pedestrian").unwrap();
        pc.min_hits = 3;
        pc.backfill = true;
        let ped = cfg.class_id("pedestrian").unwrap();
        let mut t = Tracker::new(cfg.clone(), vec![camera()]);
        for f in 0..3 {
            t.step(&frame(f, vec![], vec![]));
        }
        let mut p = car_at(8.0, ped, 3.0);
        p.bbox.size = [0.8, 0.6, 1.7];
        // Hits at frames 4 and 5 (tracker frame numbers), a miss at 6, confirmed at 7.
        for (f, dets) in [(3, vec![p]), (4, vec![p]), (5, vec![]), (6, vec![p])] {
            let out = t.step(&frame(f, dets, vec![]));
            let back = t.take_backfill();
            if f < 6 {
                assert!(out.is_empty() && back.is_empty(), "frame {f}");
            } else {
                assert_eq!(out.len(), 1);
                let frames: Vec<u64> = back.iter().map(|(n, _)| *n).collect();
                assert_eq!(frames, vec![4, 5], "the matched frames, not the miss");
                assert!(back.iter().all(|(_, r)| r.id == out[0].id && !r.confirmed));
            }
        }
        assert!(t.take_backfill().is_empty(), "taken once");
        // Off (the reference): nothing is backfilled; a track that dies unconfirmed neither.
        cfg.classes.get_mut("pedestrian").unwrap().backfill = false;
        let mut t = Tracker::new(cfg, vec![camera()]);
        for f in 0..8 {
            t.step(&frame(f, vec![p], vec![]));
            assert!(t.take_backfill().is_empty());
        }
    }

    #[test]
    fn confirmation_needs_min_hits_after_the_first_frames() {
        let (mut t, car, ped) = tracker();
        // Two empty frames: frame_count passes min_hits (2) of pedestrians.
        for f in 0..2 {
            t.step(&frame(f, vec![], vec![]));
        }
        let mut p = car_at(8.0, ped, 3.0);
        p.bbox.size = [0.8, 0.6, 1.7];
        let out = t.step(&frame(2, vec![p], vec![]));
        assert!(out.is_empty(), "a pedestrian needs 2 hits");
        assert_eq!(t.tracks().len(), 1);
        let out = t.step(&frame(3, vec![p], vec![]));
        assert_eq!(out.len(), 1);
        assert!(out[0].confirmed);
        // A car is confirmed at its first hit.
        let out = t.step(&frame(4, vec![p, car_at(30.0, car, 2.0)], vec![]));
        assert_eq!(out.len(), 2);
    }

    #[test]
    fn score_filters_and_bad_detections() {
        let (mut t, car, ped) = tracker();
        // Car kept if score > 0 (strict); pedestrian 2D kept if score > 0.9.
        let out = t.step(&frame(
            0,
            vec![car_at(10.0, car, 0.0), car_at(20.0, car, 0.1)],
            vec![],
        ));
        assert_eq!(out.len(), 1);
        let mut nan = car_at(30.0, car, 1.0);
        nan.bbox.center[1] = f64::NAN;
        let mut neg = car_at(40.0, car, 1.0);
        neg.bbox.size[0] = -1.0;
        let unknown = car_at(50.0, ClassId::from_index(99), 1.0);
        t.step(&frame(
            1,
            vec![nan, neg, unknown],
            vec![Detection2D::new(Box2D::new(1.0, 1.0, 0.0, 5.0), ped, 1.0)],
        ));
        assert_eq!(t.stats().rejected_detections, 4);
    }

    #[test]
    fn real_time_step_is_used_for_prediction() {
        let (mut t, car, _) = tracker();
        for f in 0..5 {
            t.step(&frame(
                f,
                vec![car_at(10.0 + f64::from(f), car, 4.0)],
                vec![],
            ));
        }
        // A frame dropped: the next one is 0.2 s later and 2 m further; still the same track.
        let id = t.tracks()[0].id;
        let out = t.step(&FrameInput {
            time: 0.6,
            dets3d: vec![car_at(16.0, car, 4.0)],
            ..frame(6, vec![], vec![])
        });
        assert_eq!(out[0].id, id);
        assert!(
            (out[0].world.center[0] - 16.0).abs() < 0.05,
            "{:?}",
            out[0].world
        );
    }
}
