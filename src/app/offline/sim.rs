//! Tracking and evaluating a simulated dataset with the project's KITTI evaluator.
//!
//! A rig has several cameras and a 360° view, KITTI's evaluator one camera. The simulated
//! ground truth and the tracker output are therefore written as KITTI tracking lines twice:
//!
//! - **3D** (Protocol A, sAMOTA/MOTA on 3D IoU): one sequence per scene, every box in a virtual
//!   KITTI camera frame aligned with the ego (`x_cam = −y_ego`, `y_cam = −z_ego`,
//!   `z_cam = x_ego`, so 3D IoU is that of the ego frame); the 2D box is the largest projection
//!   over the rig's cameras (zero when no camera sees it: such a track is, as in KITTI, not a
//!   false positive when unmatched).
//! - **2D** (Protocol B, HOTA on image boxes): one sequence per scene and camera, the 2D box the
//!   projection of the box into that camera.
//!
//! Ground truth that no sensor can see is marked *ignored* (KITTI's occlusion level 3): beyond
//! every sensor's range, hidden beyond the sensors' `max_occlusion`, or (2D) lower than the
//! camera model's `min_height_px`. A tracker box matched to an ignored object is neither a true
//! nor a false positive. Trucks are written as `Van`, KITTI's neighbour class of cars (the
//! tracker reports them as cars). Results live in `<out>/<scene>.txt` (3D) and
//! `<out>/<camera>/<scene>.txt` (2D).

use crate::dataset::kitti::label::{ResultFile, TrackingLine, as_written};
use crate::dataset::kitti::sequence::kitti_type;
use crate::dataset::sim::{Dataset, GtObject, SimClass, SimConfig, SimFrame};
use crate::dataset::{SceneResults, camera_names};
use crate::error::{Error, Result};
use crate::eval::{Class, Report, SequenceInput, evaluate_protocols};
use crate::net::convert::received_tracks;
use crate::tracking::config::TrackerConfig;
use crate::tracking::geometry::{Box2D, Box3D, Camera, wrap_angle};
use crate::tracking::tracker::{
    FrameInput, OutputTrack, TrackReport, TrackSource, TrackerStats, UpdateKind, output_tracks,
};
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Which ground-truth objects a sensor of the simulated rig could see (from `sim.toml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Visibility {
    pub lidar_range: f64,
    pub lidar_max_occlusion: f64,
    pub camera_range: f64,
    pub camera_max_occlusion: f64,
    pub camera_min_height_px: f64,
}

impl Visibility {
    pub fn from_config(c: &SimConfig) -> Self {
        Self {
            lidar_range: c.lidar.range,
            lidar_max_occlusion: c.lidar.max_occlusion,
            camera_range: c.camera.range,
            camera_max_occlusion: c.camera.max_occlusion,
            camera_min_height_px: c.camera.min_height_px,
        }
    }
}

/// A dataset with what its evaluation needs.
pub struct SimScene<'a> {
    pub name: String,
    pub ds: &'a Dataset,
    pub vis: Visibility,
    /// Evaluate only within this BEV distance of the LiDAR: ground truth farther away is
    /// ignored, tracker boxes more than 1 m farther are dropped (`None`: everywhere).
    pub max_range: Option<f64>,
    cameras: Vec<Camera>,
}

impl<'a> SimScene<'a> {
    /// The scene of a dataset folder: its name is the folder's name; the visibility comes
    /// from the folder's `sim.toml`.
    pub fn new(name: impl Into<String>, ds: &'a Dataset) -> Result<Self> {
        let name = name.into();
        let Some(cfg) = &ds.config else {
            return Err(Error::Data(format!(
                "scene {name}: no sim.toml, the evaluation needs the sensor models' ranges"
            )));
        };
        Ok(Self {
            vis: Visibility::from_config(cfg),
            cameras: ds.rig.cameras(),
            max_range: None,
            name,
            ds,
        })
    }

    /// BEV distance of an ego-frame point from the LiDAR.
    fn lidar_distance(&self, x: f64, y: f64) -> f64 {
        let l = self.ds.rig.lidar.pose.translation;
        (x - l[0]).hypot(y - l[1])
    }

    fn in_eval_range(&self, ego: &Box3D) -> bool {
        self.max_range
            .is_none_or(|m| self.lidar_distance(ego.center[0], ego.center[1]) <= m)
    }

    pub(crate) fn lidar_sees(&self, ego: &Box3D, g: &GtObject) -> bool {
        self.lidar_distance(ego.center[0], ego.center[1]) <= self.vis.lidar_range
            && g.occluded <= self.vis.lidar_max_occlusion
    }

    pub(crate) fn camera_sees(&self, c: usize, ego: &Box3D, g: &GtObject) -> bool {
        let Some(b) = g.boxes2d.get(c).copied().flatten() else {
            return false;
        };
        let p = self.ds.rig.cameras[c].pose.translation;
        let r = (0..3)
            .map(|i| (ego.center[i] - p[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        r <= self.vis.camera_range
            && b.height() >= self.vis.camera_min_height_px
            && g.occluded_in(c) <= self.vis.camera_max_occlusion
    }

    /// The largest projection of an ego-frame box over the rig's cameras.
    fn largest_projection(&self, b: &Box3D) -> Option<Box2D> {
        self.cameras
            .iter()
            .filter_map(|c| c.project_box(b))
            .max_by(|a, b| a.area().total_cmp(&b.area()))
    }
}

/// The KITTI type of a simulated class (trucks as KITTI's `Van`).
pub fn gt_type(c: SimClass) -> &'static str {
    match c {
        SimClass::Car => "Car",
        SimClass::Pedestrian => "Pedestrian",
        SimClass::Cyclist => "Cyclist",
        SimClass::Truck => "Van",
    }
}

/// The fields of one KITTI line besides the 3D box.
struct Head<'a> {
    frame: u32,
    id: u64,
    ty: &'a str,
    /// The occlusion level: 0, or 3 for ignored ground truth.
    occ: u8,
    /// The score of a tracker line; `None` for ground truth.
    score: Option<f64>,
}

/// One KITTI line: the box in the virtual ego-aligned camera frame, `bbox` as given (zero
/// when `None`), alpha 0.
fn sim_line(h: &Head, bbox: Option<Box2D>, b: &Box3D) -> TrackingLine {
    let [l, w, ht] = b.size;
    TrackingLine {
        frame: h.frame,
        track_id: i64::try_from(h.id).unwrap_or(i64::MAX),
        kind: h.ty.to_string(),
        trunc: 0.0,
        occ: f64::from(h.occ),
        alpha: 0.0,
        bbox: bbox.map_or([0.0; 4], |p| [p.x1, p.y1, p.x2, p.y2]),
        hwl: [ht, w, l],
        xyz: [-b.center[1], -(b.center[2] - ht / 2.0), b.center[0]],
        ry: wrap_angle(-b.yaw - std::f64::consts::FRAC_PI_2),
        score: h.score,
        n_fields: if h.score.is_some() { 18 } else { 17 },
        line_no: 0,
    }
}

/// KITTI lines of a scene: the 3D sequence and one 2D sequence per camera.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneLines {
    pub lines_3d: Vec<TrackingLine>,
    pub lines_2d: Vec<Vec<TrackingLine>>,
}

impl SceneLines {
    fn new(cameras: usize) -> Self {
        Self {
            lines_3d: Vec::new(),
            lines_2d: vec![Vec::new(); cameras],
        }
    }

    /// As result files (3D, then per camera) at the scene's result paths.
    fn into_files(self, scene: &SimScene) -> Vec<ResultFile> {
        let lines = std::iter::once(self.lines_3d).chain(self.lines_2d);
        scene
            .result_paths()
            .into_iter()
            .zip(lines)
            .map(|(p, l)| ResultFile::new(p, l))
            .collect()
    }
}

/// The ground truth of a scene as KITTI label lines (17 fields), quantized as written.
pub fn gt_lines(scene: &SimScene) -> SceneLines {
    let n = scene.cameras.len();
    let mut t = SceneLines::new(n);
    for f in &scene.ds.frames {
        let ego_from_world = f.ego_from_world();
        for g in &f.gt {
            let ego = g.world.transformed(&ego_from_world);
            let in_range = scene.in_eval_range(&ego);
            let seen: Vec<bool> = (0..n)
                .map(|c| in_range && scene.camera_sees(c, &ego, g))
                .collect();
            let any = in_range && (scene.lidar_sees(&ego, g) || seen.iter().any(|&s| s));
            let mut h = Head {
                frame: u32::try_from(f.index).unwrap_or(u32::MAX),
                id: g.id,
                ty: gt_type(g.class),
                occ: if any { 0 } else { 3 },
                score: None,
            };
            t.lines_3d
                .push(sim_line(&h, scene.largest_projection(&ego), &ego));
            for (c, lines) in t.lines_2d.iter_mut().enumerate() {
                if let Some(b) = g.boxes2d[c] {
                    h.occ = if seen[c] { 0 } else { 3 };
                    lines.push(sim_line(&h, Some(b), &ego));
                }
            }
        }
    }
    SceneLines {
        lines_3d: as_written(t.lines_3d),
        lines_2d: t.lines_2d.into_iter().map(as_written).collect(),
    }
}

impl crate::dataset::Scene for SimScene<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn cameras(&self) -> Vec<Camera> {
        self.cameras.clone()
    }

    fn inputs(&self, cfg: &TrackerConfig) -> Cow<'_, [FrameInput]> {
        Cow::Owned(self.ds.inputs(cfg))
    }
}

impl SceneResults for SimScene<'_> {
    /// `<scene>.txt` (3D: every track, the 2D box its largest projection), then
    /// `<camera>/<scene>.txt` per camera (2D: the tracks that project into that camera).
    type Results = Vec<ResultFile>;

    fn results<'a>(&self, tracks: impl IntoIterator<Item = OutputTrack<'a>>) -> Vec<ResultFile> {
        let mut t = SceneLines::new(self.cameras.len());
        for tr in tracks {
            let ty = kitti_type(tr.class);
            let h = Head {
                frame: tr.frame,
                id: tr.id,
                ty: &ty,
                occ: 0,
                score: Some(tr.score),
            };
            let ego = &tr.ego;
            t.lines_3d
                .push(sim_line(&h, self.largest_projection(ego), ego));
            for (c, cam) in self.cameras.iter().enumerate() {
                if let Some(b) = cam.project_box(ego) {
                    let b = tr.image_box(cam).unwrap_or(b);
                    t.lines_2d[c].push(sim_line(&h, Some(b), ego));
                }
            }
        }
        t.into_files(self)
    }

    fn write_results(&self, dir: &Path, results: &Vec<ResultFile>) -> Result<Vec<PathBuf>> {
        results.iter().map(|f| f.write(dir)).collect()
    }

    fn read_results(&self, dir: &Path) -> Result<Vec<ResultFile>> {
        self.result_paths()
            .iter()
            .map(|p| ResultFile::read(dir, p))
            .collect()
    }
}

impl SimScene<'_> {
    /// The result files of the scene in a results folder: `<scene>.txt` (3D), then
    /// `<camera>/<scene>.txt` for each camera.
    pub fn result_paths(&self) -> Vec<PathBuf> {
        let file = format!("{}.txt", self.name);
        std::iter::once(PathBuf::from(&file))
            .chain(self.cameras.iter().map(|c| Path::new(&c.name).join(&file)))
            .collect()
    }
}

/// Track frames received over the network as the scene's result files (see
/// [`received_tracks`] for the frame numbers and boxes).
pub fn received_results(
    scene: &SimScene,
    frames: &[crate::net::wire::TrackFrame],
) -> Vec<ResultFile> {
    scene.results(received_tracks(frames))
}

/// The scene name of a dataset folder: its last component.
pub fn scene_name(dir: &Path) -> Result<String> {
    dir.file_name()
        .and_then(|n| n.to_str())
        .map(str::to_string)
        .ok_or_else(|| {
            Error::Usage(format!(
                "{}: no folder name to name the scene",
                dir.display()
            ))
        })
}

/// The evaluator's sequences of one scene: `(3D, per-camera 2D)`, from the scene's result
/// files (the 3D file, then one per camera, as [`SceneResults::results`] or
/// [`SceneResults::read_results`] give them).
pub fn scene_inputs(
    scene: &SimScene,
    tracks: &[ResultFile],
) -> Result<(SequenceInput, Vec<SequenceInput>)> {
    if tracks.len() != scene.cameras.len() + 1 {
        return Err(Error::Data(format!(
            "scene {}: {} result files for {} cameras",
            scene.name,
            tracks.len(),
            scene.cameras.len()
        )));
    }
    let n_frames = u32::try_from(scene.ds.frames.len())
        .map_err(|_| Error::Data(format!("scene {}: too many frames", scene.name)))?;
    let make = |name: String, gt: Vec<TrackingLine>, trk: &ResultFile| {
        let gt_path = PathBuf::from(format!("<ground truth of {name}>"));
        let mut s =
            SequenceInput::from_lines(name, (gt_path, gt), (trk.path.clone(), trk.lines.clone()));
        s.n_frames = n_frames;
        if let Some(m) = scene.max_range {
            // Back from the virtual camera frame: x_ego = z, y_ego = −x.
            s.tracker
                .retain(|e| scene.lidar_distance(e.line.xyz[2], -e.line.xyz[0]) <= m + 1.0);
        }
        s
    };
    let gt = gt_lines(scene);
    let s3 = make(scene.name.clone(), gt.lines_3d, &tracks[0]);
    let s2 = scene
        .cameras
        .iter()
        .zip(gt.lines_2d)
        .zip(&tracks[1..])
        .map(|((cam, gt), trk)| make(format!("{}/{}", scene.name, cam.name), gt, trk))
        .collect();
    Ok((s3, s2))
}

/// Evaluates several scenes together (pooled like KITTI sequences).
pub fn evaluate_scenes(
    inputs: Vec<(SequenceInput, Vec<SequenceInput>)>,
    classes: &[Class],
) -> Result<Report> {
    let mut s3 = Vec::new();
    let mut s2 = Vec::new();
    for (a, b) in inputs {
        s3.push(a);
        s2.extend(b);
    }
    evaluate_protocols(&s3, &s2, classes)
}

/// Counts of a tracking run on a simulated scene.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimTrackSummary {
    pub frames: usize,
    /// Distinct track ids reported.
    pub tracks: usize,
    pub reported_track_frames: u64,
    /// Reported track frames whose latest update was a 2D box only (second stage).
    pub from_2d_only: u64,
    /// ... of which the track was farther from the LiDAR than its range.
    pub from_2d_only_beyond_lidar: u64,
    /// Reported track frames farther from the LiDAR than its range (any update).
    pub beyond_lidar: u64,
    /// Per reported image-track frame (docs/algorithm.md §10): its BEV distance from the LiDAR
    /// and the BEV distance of its box's centre to the nearest ground-truth object of its
    /// class, metres.
    pub image_errors: Vec<(f64, f64)>,
    pub stats: TrackerStats,
    pub tracker_time: Duration,
}

/// The distance bands of [`SimTrackSummary::image_error_by_band`], metres from the LiDAR.
pub const ERROR_BANDS: [(f64, f64); 5] = [
    (0.0, 40.0),
    (40.0, 60.0),
    (60.0, 80.0),
    (80.0, 100.0),
    (100.0, f64::INFINITY),
];

impl SimTrackSummary {
    /// Per band of [`ERROR_BANDS`]: the number of image-track boxes in it and their median
    /// error (`None` without any).
    pub fn image_error_by_band(&self) -> Vec<((f64, f64), usize, Option<f64>)> {
        ERROR_BANDS
            .iter()
            .map(|&(lo, hi)| {
                let mut e: Vec<f64> = (self.image_errors.iter())
                    .filter(|(d, _)| (lo..hi).contains(d))
                    .map(|&(_, e)| e)
                    .collect();
                e.sort_by(f64::total_cmp);
                ((lo, hi), e.len(), e.get(e.len() / 2).copied())
            })
            .collect()
    }

    pub fn frames_per_second(&self) -> f64 {
        let s = self.tracker_time.as_secs_f64();
        if s > 0.0 { self.frames as f64 / s } else { 0.0 }
    }
}

/// Tracks a scene's frames with a fresh tracker over the rig's cameras. `frames[k]` holds the
/// tracks reported at frame `k` whose score is at least `min_score[class]` (empty: all).
pub fn track_scene(
    scene: &SimScene,
    cfg: &TrackerConfig,
    min_score: &[f64],
) -> (Vec<Vec<TrackReport>>, SimTrackSummary) {
    let tracked = crate::dataset::track_scene(scene, cfg);
    let mut out = tracked.frames;
    let mut sum = SimTrackSummary {
        frames: out.len(),
        stats: tracked.stats,
        tracker_time: tracked.tracker_time,
        ..Default::default()
    };
    let mut ids = std::collections::BTreeSet::new();
    for (k, f) in out.iter_mut().enumerate() {
        f.retain(|r| r.class.of(min_score).is_none_or(|&m| r.score >= m));
        for r in f.iter() {
            let d = scene.lidar_distance(r.ego.center[0], r.ego.center[1]);
            if r.source == TrackSource::Image {
                if let Some(e) = scene.ds.frames.get(k).and_then(|g| nearest_gt(r, g, cfg)) {
                    sum.image_errors.push((d, e));
                }
            }
            ids.insert(r.id);
            sum.reported_track_frames += 1;
            let far = d > scene.vis.lidar_range;
            let two_d = matches!(r.last_update, UpdateKind::TwoD { .. });
            sum.beyond_lidar += u64::from(far);
            sum.from_2d_only += u64::from(two_d);
            sum.from_2d_only_beyond_lidar += u64::from(two_d && far);
        }
    }
    sum.tracks = ids.len();
    (out, sum)
}

/// The BEV distance from a report's box to the nearest ground-truth object of its class in
/// that frame (both in the frame's ego frame).
fn nearest_gt(r: &TrackReport, frame: &SimFrame, cfg: &TrackerConfig) -> Option<f64> {
    let ego_from_world = frame.ego_pose.try_inverse()?;
    (frame.gt.iter())
        .filter(|g| g.class.tracker_class(cfg) == Some(r.class))
        .map(|g| {
            let c = g.world.transformed(&ego_from_world).center;
            (c[0] - r.ego.center[0]).hypot(c[1] - r.ego.center[1])
        })
        .min_by(f64::total_cmp)
}

/// Tracks and evaluates a scene in memory (no files): what the tests and tuning use.
pub fn track_and_evaluate_scene(
    scene: &SimScene,
    cfg: &TrackerConfig,
    min_score: &[f64],
) -> Result<(Report, SimTrackSummary)> {
    let (r, mut s) = track_and_evaluate_scenes(std::slice::from_ref(scene), cfg, min_score)?;
    Ok((r, s.pop().unwrap_or_default()))
}

/// Tracks several scenes and evaluates them together (pooled like KITTI sequences).
pub fn track_and_evaluate_scenes(
    scenes: &[SimScene],
    cfg: &TrackerConfig,
    min_score: &[f64],
) -> Result<(Report, Vec<SimTrackSummary>)> {
    let names = cfg.class_names();
    let mut inputs = Vec::with_capacity(scenes.len());
    let mut sums = Vec::with_capacity(scenes.len());
    for scene in scenes {
        let (frames, sum) = track_scene(scene, cfg, min_score);
        inputs.push(reports_input(scene, &frames, &names)?);
        sums.push(sum);
    }
    Ok((evaluate_scenes(inputs, &Class::ALL)?, sums))
}

/// A scene's reported tracks (per frame) as the evaluator's inputs; `names` the tracker's
/// class names.
pub fn reports_input(
    scene: &SimScene,
    frames: &[Vec<TrackReport>],
    names: &[String],
) -> Result<(SequenceInput, Vec<SequenceInput>)> {
    let cams = camera_names(scene);
    let results = scene.results(output_tracks(frames, names, &cams));
    scene_inputs(scene, &results)
}
