//! Loading a KITTI tracking sequence into tracker frames, running the tracker over it and
//! writing the results in the KITTI tracking format.

use super::calib::{Calib, read_image_sizes};
use super::detections::{
    CamDetection2D, CamDetection3D, Skipped, by_frame, read_det2d, read_det3d,
};
use super::label::{ResultFile, TrackingLine};
use super::oxts::{read_oxts, velo_poses};
use crate::dataset::{Scene, SceneResults, track_scene};
use crate::error::{Error, Result};
use crate::tracking::config::TrackerConfig;
use crate::tracking::detection::{ClassId, Detection2D, Detection3D};
use crate::tracking::geometry::{Box2D, Camera, wrap_angle};
use crate::tracking::tracker::{FrameInput, OutputTrack, TrackReport, TrackerStats};
use nalgebra::Matrix4;
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where a run reads from.
#[derive(Debug, Clone)]
pub struct Sources {
    /// Laid out like `data/kitti`: `calib/`, `oxts/`, `image_sizes.txt`, `label_02/`.
    pub data: PathBuf,
    /// `<class>/NNNN.txt` 3D detections (default `<data>/detections/pointrcnn`).
    pub det3d: PathBuf,
    /// `<class>/NNNN.txt` 2D detections (default `<data>/detections/rrc`); `None`: no 2D.
    pub det2d: Option<PathBuf>,
}

impl Sources {
    /// The layout of `data/kitti` with its PointRCNN and RRC detections.
    pub fn kitti(data: &Path) -> Self {
        Self {
            data: data.to_path_buf(),
            det3d: data.join("detections").join("pointrcnn"),
            det2d: Some(data.join("detections").join("rrc")),
        }
    }
}

/// One sequence, ready to be tracked.
#[derive(Debug, Clone)]
pub struct Sequence {
    pub name: String,
    pub calib: Calib,
    pub camera: Camera,
    /// `world_from_ego` per frame.
    pub poses: Vec<Matrix4<f64>>,
    pub frames: Vec<FrameInput>,
    /// Detection lines skipped for invalid values.
    pub skipped: Skipped,
    /// Things worth telling (missing optional files).
    pub warnings: Vec<String>,
}

/// Loads a sequence's calibration, poses and detections. Classes are the configured ones; the
/// detection folder of a class is its name (`car`, `pedestrian`, `cyclist`).
pub fn load_sequence(src: &Sources, seq: &str, cfg: &TrackerConfig) -> Result<Sequence> {
    let calib = Calib::from_file(&src.data.join("calib").join(format!("{seq}.txt")))?;
    let sizes_path = src.data.join("image_sizes.txt");
    let sizes = read_image_sizes(&sizes_path)?;
    let &(w, h) = sizes.get(seq).ok_or_else(|| {
        Error::Data(format!(
            "{}: no line for sequence {seq}",
            sizes_path.display()
        ))
    })?;
    let camera = calib.camera(w, h);
    let mut warnings = Vec::new();
    let oxts_path = src.data.join("oxts").join(format!("{seq}.txt"));
    let poses = if oxts_path.is_file() {
        velo_poses(&read_oxts(&oxts_path)?, &calib.tr_imu_velo)
    } else {
        warnings.push(format!(
            "{}: missing, no ego-motion compensation",
            oxts_path.display()
        ));
        Vec::new()
    };
    let dets = read_detections(src, seq, cfg, &mut warnings)?;
    let by3 = by_frame(&dets.d3, |x| x.1.frame);
    let by2 = by_frame(&dets.d2, |x| x.1.frame);
    let label_frames = label_frame_count(&src.data.join("label_02").join(format!("{seq}.txt")));
    let n_frames = [
        poses.len() as u32,
        label_frames,
        by3.keys().next_back().map_or(0, |f| f + 1),
        by2.keys().next_back().map_or(0, |f| f + 1),
    ]
    .into_iter()
    .max()
    .unwrap_or(0);
    if !poses.is_empty() && (poses.len() as u32) < n_frames {
        warnings.push(format!(
            "{}: {} poses for {n_frames} frames; the last pose is held",
            oxts_path.display(),
            poses.len()
        ));
    }
    let mut frames: Vec<FrameInput> = (0..n_frames)
        .map(|f| FrameInput {
            time: f64::from(f) * cfg.tracker.frame_period,
            ego_pose: poses.get(f as usize).or(poses.last()).copied(),
            dets3d: by3.get(&f).map_or_else(Vec::new, |v| {
                v.iter()
                    .map(|(c, d)| Detection3D {
                        bbox: calib.cam_box_to_ego(d.xyz, d.hwl, d.ry),
                        class: *c,
                        score: d.score,
                        velocity: None,
                    })
                    .collect()
            }),
            dets2d: vec![by2.get(&f).map_or_else(Vec::new, |v| {
                v.iter()
                    .map(|(c, d)| {
                        let [x1, y1, x2, y2] = d.bbox;
                        Detection2D::new(Box2D::new(x1, y1, x2, y2), *c, d.score)
                    })
                    .collect()
            })],
            remote: Vec::new(),
        })
        .collect();
    if cfg.tracker.score_calibration.fits() {
        super::calibration::folder_tables(src, cfg)?.apply(&mut frames, &cfg.tracker);
    }
    Ok(Sequence {
        name: seq.to_string(),
        calib,
        camera,
        poses,
        frames,
        skipped: dets.skipped,
        warnings,
    })
}

/// A sequence's detections of every class, with their class index.
struct ClassDetections {
    d3: Vec<(ClassId, CamDetection3D)>,
    d2: Vec<(ClassId, CamDetection2D)>,
    skipped: Skipped,
}

/// Reads the 3D (and, with a 2D folder, 2D) detection files of every configured class; a
/// missing file or folder is a warning, no 3D file for any class an error.
fn read_detections(
    src: &Sources,
    seq: &str,
    cfg: &TrackerConfig,
    warnings: &mut Vec<String>,
) -> Result<ClassDetections> {
    let mut out = ClassDetections {
        d3: Vec::new(),
        d2: Vec::new(),
        skipped: Skipped::default(),
    };
    let mut any3d = false;
    for (ci, class) in cfg.class_ids() {
        match read_det3d(&src.det3d, class, seq)? {
            Some((d, s)) => {
                any3d = true;
                out.skipped.merge(s);
                out.d3.extend(d.into_iter().map(|x| (ci, x)));
            }
            None => warnings.push(format!(
                "{}: no 3D detections for class {class}",
                src.det3d.join(class).join(format!("{seq}.txt")).display()
            )),
        }
        let Some(dir) = &src.det2d else { continue };
        match read_det2d(dir, class, seq)? {
            Some((d, s)) => {
                out.skipped.merge(s);
                out.d2.extend(d.into_iter().map(|x| (ci, x)));
            }
            None if !dir.join(class).is_dir() => warnings.push(format!(
                "{}: no such folder, class {class} is tracked without 2D detections",
                dir.join(class).display()
            )),
            None => warnings.push(format!(
                "{}: no 2D detections for class {class}",
                dir.join(class).join(format!("{seq}.txt")).display()
            )),
        }
    }
    if !any3d {
        return Err(Error::Data(format!(
            "{}: no 3D detection file for sequence {seq} in any class folder",
            src.det3d.display()
        )));
    }
    Ok(out)
}

/// The number of frames a label file covers (max frame + 1), 0 when absent or unreadable.
fn label_frame_count(path: &Path) -> u32 {
    let Ok(text) = std::fs::read_to_string(path) else {
        return 0;
    };
    text.lines()
        .filter_map(|l| l.split_whitespace().next()?.parse::<u32>().ok())
        // The evaluator reports larger frames as errors; here they must not size the run.
        .filter(|f| *f < super::label::MAX_FRAMES)
        .max()
        .map_or(0, |m| m + 1)
}

/// The tracker's output for one sequence.
#[derive(Debug, Clone)]
pub struct SequenceResult {
    pub name: String,
    /// Reported tracks per frame.
    pub frames: Vec<Vec<TrackReport>>,
    /// Time spent inside the tracker (file parsing excluded).
    pub tracker_time: Duration,
    pub stats: TrackerStats,
    /// Distinct track ids reported.
    pub tracks: usize,
}

impl Scene for Sequence {
    fn name(&self) -> &str {
        &self.name
    }

    fn cameras(&self) -> Vec<Camera> {
        vec![self.camera.clone()]
    }

    /// Loaded with the configuration's classes already (see [`load_sequence`]).
    fn inputs(&self, _cfg: &TrackerConfig) -> Cow<'_, [FrameInput]> {
        Cow::Borrowed(&self.frames)
    }
}

/// Runs a fresh tracker over a sequence ([`track_scene`]).
pub fn track_sequence(seq: &Sequence, cfg: &TrackerConfig) -> SequenceResult {
    let t = track_scene(seq, cfg);
    SequenceResult {
        name: seq.name.clone(),
        frames: t.frames,
        tracker_time: t.tracker_time,
        stats: t.stats,
        tracks: t.tracks,
    }
}

/// The KITTI type name of a class name (`car` → `Car`).
pub fn kitti_type(class: &str) -> String {
    let mut c = class.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// The KITTI tracking line of an ego-frame box, if it projects into image_02 (KITTI labels
/// only objects in the camera's view): the 3D box in that frame's camera frame, the 2D box the
/// track's 2D match in image_02 if it has one there, else the projection of the 3D box (both
/// clipped to the image), truncation and occlusion 0.
pub fn kitti_line(seq: &Sequence, t: &OutputTrack) -> Option<TrackingLine> {
    let projected = seq.camera.project_box(&t.ego)?;
    let b2 = t.image_box(&seq.camera).unwrap_or(projected);
    let (xyz, hwl, ry) = seq.calib.ego_box_to_cam(&t.ego);
    let ry = wrap_angle(ry);
    Some(TrackingLine {
        frame: t.frame,
        track_id: i64::try_from(t.id).unwrap_or(i64::MAX),
        kind: kitti_type(t.class),
        trunc: 0.0,
        occ: 0.0,
        alpha: wrap_angle(ry - xyz[0].atan2(xyz[2])),
        bbox: [b2.x1, b2.y1, b2.x2, b2.y2],
        hwl,
        xyz,
        ry,
        score: Some(t.score),
        n_fields: 18,
        line_no: 0,
    })
}

impl SceneResults for Sequence {
    /// `<seq>.txt`: the tracks in image_02's view as KITTI tracking lines.
    type Results = ResultFile;

    fn results<'a>(&self, tracks: impl IntoIterator<Item = OutputTrack<'a>>) -> ResultFile {
        let lines = tracks.into_iter().filter_map(|t| kitti_line(self, &t));
        ResultFile::new(self.result_path(), lines)
    }

    fn write_results(&self, dir: &Path, results: &ResultFile) -> Result<Vec<PathBuf>> {
        Ok(vec![results.write(dir)?])
    }

    fn read_results(&self, dir: &Path) -> Result<ResultFile> {
        ResultFile::read(dir, &self.result_path())
    }
}

impl Sequence {
    /// The result file's path in a results folder: `NNNN.txt`.
    pub fn result_path(&self) -> PathBuf {
        PathBuf::from(format!("{}.txt", self.name))
    }
}
