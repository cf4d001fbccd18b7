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

use crate::dataset::kitti::sequence::kitti_type;
use crate::dataset::sim::{Dataset, GtObject, SimClass, SimConfig};
use crate::error::{Error, Result};
use crate::eval::{Class, Report, SequenceInput, evaluate_protocols, parse_eval_lines};
use crate::net::convert::received_tracks;
use crate::tracking::config::TrackerConfig;
use crate::tracking::geometry::{Box2D, Box3D, Camera, wrap_angle};
use crate::tracking::tracker::{FrameInput, TrackReport, TrackerStats, UpdateKind};
use std::borrow::Cow;
use std::fmt::Write as _;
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

    fn lidar_sees(&self, ego: &Box3D, g: &GtObject) -> bool {
        self.lidar_distance(ego.center[0], ego.center[1]) <= self.vis.lidar_range
            && g.occluded <= self.vis.lidar_max_occlusion
    }

    fn camera_sees(&self, c: usize, ego: &Box3D, g: &GtObject) -> bool {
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
    frame: usize,
    id: u64,
    ty: &'a str,
    /// The occlusion level: 0, or 3 for ignored ground truth.
    occ: u8,
    /// The score of a tracker line; `None` for ground truth.
    score: Option<f64>,
}

/// Appends one KITTI line: the box in the virtual ego-aligned camera frame, `bbox` as given.
fn push_line(out: &mut String, h: &Head, bbox: Option<Box2D>, b: &Box3D) {
    let [l, w, ht] = b.size;
    let (x, y, z) = (-b.center[1], -(b.center[2] - ht / 2.0), b.center[0]);
    let ry = wrap_angle(-b.yaw - std::f64::consts::FRAC_PI_2);
    let bb = bbox.map_or([0.0; 4], |p| [p.x1, p.y1, p.x2, p.y2]);
    let _ = write!(
        out,
        "{} {} {} 0 {} 0 {:.3} {:.3} {:.3} {:.3} {ht:.4} {w:.4} {l:.4} {x:.4} {y:.4} {z:.4} {ry:.5}",
        h.frame, h.id, h.ty, h.occ, bb[0], bb[1], bb[2], bb[3]
    );
    match h.score {
        Some(s) => {
            let _ = writeln!(out, " {s:.6}");
        }
        None => out.push('\n'),
    }
}

/// KITTI text of a scene: the 3D sequence and one 2D sequence per camera.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SceneText {
    pub lines_3d: String,
    pub lines_2d: Vec<String>,
}

/// The ground truth of a scene as KITTI label lines (17 fields).
pub fn format_gt(scene: &SimScene) -> SceneText {
    let n = scene.cameras.len();
    let mut t = SceneText {
        lines_3d: String::new(),
        lines_2d: vec![String::new(); n],
    };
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
                frame: f.index,
                id: g.id,
                ty: gt_type(g.class),
                occ: if any { 0 } else { 3 },
                score: None,
            };
            push_line(&mut t.lines_3d, &h, scene.largest_projection(&ego), &ego);
            for (c, lines) in t.lines_2d.iter_mut().enumerate() {
                if let Some(b) = g.boxes2d[c] {
                    h.occ = if seen[c] { 0 } else { 3 };
                    push_line(lines, &h, Some(b), &ego);
                }
            }
        }
    }
    t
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

/// Tracker output of a scene (`frames[k]`: the tracks reported at frame `k`) as KITTI result
/// lines (18 fields).
pub fn format_tracks(
    scene: &SimScene,
    frames: &[Vec<TrackReport>],
    class_names: &[String],
) -> SceneText {
    let types: Vec<String> = class_names.iter().map(|c| kitti_type(c)).collect();
    format_lines(
        scene,
        frames.iter().enumerate().flat_map(|(k, tracks)| {
            let types = &types;
            tracks.iter().map(move |r| {
                let ty = types.get(r.class).map_or("Unknown", String::as_str);
                (k, r.id, ty.to_string(), r.ego, r.score)
            })
        }),
    )
}

/// Track frames received over the network as KITTI result lines: the frame is the LiDAR
/// batch's sequence number (a replay numbers sweeps by frame), the ego-frame box the world box
/// brought back with the frame's ego pose.
pub fn format_track_frames(scene: &SimScene, frames: &[crate::net::wire::TrackFrame]) -> SceneText {
    format_lines(
        scene,
        received_tracks(frames)
            .map(|t| (t.frame as usize, t.id, kitti_type(t.class), t.ego, t.score)),
    )
}

/// `(frame, id, KITTI type, ego box, score)` as KITTI lines, 3D and per camera.
fn format_lines(
    scene: &SimScene,
    tracks: impl Iterator<Item = (usize, u64, String, Box3D, f64)>,
) -> SceneText {
    let mut t = SceneText {
        lines_3d: String::new(),
        lines_2d: vec![String::new(); scene.cameras.len()],
    };
    for (frame, id, ty, ego, score) in tracks {
        let h = Head {
            frame,
            id,
            ty: &ty,
            occ: 0,
            score: Some(score),
        };
        push_line(&mut t.lines_3d, &h, scene.largest_projection(&ego), &ego);
        for (c, cam) in scene.cameras.iter().enumerate() {
            if let Some(b) = cam.project_box(&ego) {
                push_line(&mut t.lines_2d[c], &h, Some(b), &ego);
            }
        }
    }
    t
}

/// The result files of a scene under `dir`: `<dir>/<scene>.txt` (3D), then
/// `<dir>/<camera>/<scene>.txt` for each camera.
pub fn result_paths(dir: &Path, scene: &SimScene) -> Vec<PathBuf> {
    let file = format!("{}.txt", scene.name);
    std::iter::once(dir.join(&file))
        .chain(scene.cameras.iter().map(|c| dir.join(&c.name).join(&file)))
        .collect()
}

/// The evaluator's inputs of a scene from formatted tracker text (paths for messages only).
pub fn text_inputs(scene: &SimScene, text: SceneText) -> Vec<(PathBuf, Option<String>)> {
    let texts = std::iter::once(text.lines_3d).chain(text.lines_2d);
    result_paths(Path::new("<memory>"), scene)
        .into_iter()
        .zip(texts.map(Some))
        .collect()
}

/// Writes the result files of [`result_paths`].
pub fn write_tracks(out: &Path, scene: &SimScene, text: &SceneText) -> Result<()> {
    let texts = std::iter::once(&text.lines_3d).chain(&text.lines_2d);
    for (p, t) in result_paths(out, scene).into_iter().zip(texts) {
        if let Some(dir) = p.parent() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        std::fs::write(&p, t).map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

/// Reads what [`write_tracks`] wrote; a missing file is `None` (evaluated as empty).
pub fn read_tracks(results: &Path, scene: &SimScene) -> Result<Vec<(PathBuf, Option<String>)>> {
    result_paths(results, scene)
        .into_iter()
        .map(|p| {
            let t = crate::error::read_optional(&p)?;
            Ok((p, t))
        })
        .collect()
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

/// The evaluator's sequences of one scene: `(3D, per-camera 2D)`. `tracks` holds the 3D
/// file and then one file per camera, as (path for messages, text; `None` = missing).
pub fn scene_inputs(
    scene: &SimScene,
    tracks: &[(PathBuf, Option<String>)],
) -> Result<(SequenceInput, Vec<SequenceInput>)> {
    let gt = format_gt(scene);
    let n_frames = u32::try_from(scene.ds.frames.len())
        .map_err(|_| Error::Data(format!("scene {}: too many frames", scene.name)))?;
    let make = |name: String, gt_text: &str, trk: &(PathBuf, Option<String>)| {
        let gt_path = PathBuf::from(format!("<ground truth of {name}>"));
        let (gt_lines, _) = parse_eval_lines(gt_text, &gt_path)?;
        let (trk_lines, unknown) = match &trk.1 {
            Some(t) => {
                let (mut l, u) = parse_eval_lines(t, &trk.0)?;
                if let Some(m) = scene.max_range {
                    // Back from the virtual camera frame: x_ego = z, y_ego = −x.
                    l.retain(|e| scene.lidar_distance(e.line.xyz[2], -e.line.xyz[0]) <= m + 1.0);
                }
                (Some(l), u)
            }
            None => (None, 0),
        };
        let mut s = SequenceInput::new(name, gt_path, gt_lines, trk.0.clone(), trk_lines);
        s.n_frames = n_frames;
        s.skipped_unknown = unknown;
        Ok::<_, Error>(s)
    };
    if tracks.len() != scene.cameras.len() + 1 {
        return Err(Error::Data(format!(
            "scene {}: {} result files for {} cameras",
            scene.name,
            tracks.len(),
            scene.cameras.len()
        )));
    }
    let s3 = make(scene.name.clone(), &gt.lines_3d, &tracks[0])?;
    let s2 = scene
        .cameras
        .iter()
        .enumerate()
        .map(|(c, cam)| {
            make(
                format!("{}/{}", scene.name, cam.name),
                &gt.lines_2d[c],
                &tracks[c + 1],
            )
        })
        .collect::<Result<Vec<_>>>()?;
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
    pub stats: TrackerStats,
    pub tracker_time: Duration,
}

impl SimTrackSummary {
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
    let (l, vis) = (scene.ds.rig.lidar.pose.translation, scene.vis);
    let mut sum = SimTrackSummary {
        frames: out.len(),
        stats: tracked.stats,
        tracker_time: tracked.tracker_time,
        ..Default::default()
    };
    let mut ids = std::collections::BTreeSet::new();
    for f in &mut out {
        f.retain(|r| min_score.get(r.class).is_none_or(|&m| r.score >= m));
        for r in f.iter() {
            ids.insert(r.id);
            sum.reported_track_frames += 1;
            let far = (r.ego.center[0] - l[0]).hypot(r.ego.center[1] - l[1]) > vis.lidar_range;
            let two_d = matches!(r.last_update, UpdateKind::TwoD { .. });
            sum.beyond_lidar += u64::from(far);
            sum.from_2d_only += u64::from(two_d);
            sum.from_2d_only_beyond_lidar += u64::from(two_d && far);
        }
    }
    sum.tracks = ids.len();
    (out, sum)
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
    let mut inputs = Vec::with_capacity(scenes.len());
    let mut sums = Vec::with_capacity(scenes.len());
    for scene in scenes {
        let (frames, sum) = track_scene(scene, cfg, min_score);
        let files = text_inputs(scene, format_tracks(scene, &frames, &cfg.class_names()));
        inputs.push(scene_inputs(scene, &files)?);
        sums.push(sum);
    }
    Ok((evaluate_scenes(inputs, &Class::ALL)?, sums))
}
