//! The simulator's dataset folder: a writer and a reader of the same, self-describing layout.
//!
//! ```text
//! <out>/rig.toml                  the rig (a copy of the file it was read from)
//! <out>/sim.toml                  the simulator configuration and seed (for the record)
//! <out>/poses.txt                 per frame: the 4×4 ego → world pose, 16 numbers, row-major
//! <out>/times.txt                 per frame: the capture time, seconds
//! <out>/gt/NNNN.txt               frame id class x y z l w h yaw occ  (world frame, REP-103)
//! <out>/gt2d/<camera>/NNNN.txt    frame id class x1 y1 x2 y2 occ      (projected GT boxes)
//! <out>/det3d/NNNN.txt            frame class score x y z l w h yaw   (ego frame, REP-103)
//! <out>/det2d/<camera>/NNNN.txt   frame class score x1 y1 x2 y2       (pixels)
//! ```
//! `NNNN` is the frame number (4 digits, more when needed); boxes are centre, size (l, w, h)
//! and yaw about +z; `occ` is the occluded fraction (0..1) seen from the LiDAR (gt) or from
//! that camera (gt2d; folders without the column read the LiDAR's); classes are `car`, `pedestrian`, `cyclist`, `truck`. Numbers are written
//! in Rust's shortest round-trip form, so reading gives back exactly what was written.

use super::{GtObject, SimClass, SimDet2D, SimDet3D, SimFrame};
use crate::error::{Error, ParseError, Result};
use crate::tracking::calibration::calibrate_own;
use crate::tracking::config::TrackerConfig;
use crate::tracking::geometry::{Box2D, Box3D};
use crate::tracking::rig::Rig;
use crate::tracking::tracker::FrameInput;
use nalgebra::Matrix4;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn frame_file(k: usize) -> String {
    format!("{k:04}.txt")
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

fn mkdir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

/// Writes a dataset folder frame by frame; [`DatasetWriter::finish`] writes the poses and times.
pub struct DatasetWriter {
    dir: PathBuf,
    cameras: Vec<String>,
    poses: String,
    times: String,
    frames: usize,
}

impl DatasetWriter {
    /// Creates the folder layout; `sim_toml` is stored as `sim.toml` when given.
    pub fn create(dir: &Path, rig: &Rig, sim_toml: Option<&str>) -> Result<Self> {
        for sub in ["gt", "det3d"] {
            mkdir(&dir.join(sub))?;
        }
        for c in &rig.cameras {
            mkdir(&dir.join("gt2d").join(&c.name))?;
            mkdir(&dir.join("det2d").join(&c.name))?;
        }
        write(&dir.join("rig.toml"), &rig.to_toml())?;
        if let Some(s) = sim_toml {
            write(&dir.join("sim.toml"), s)?;
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            cameras: rig.cameras.iter().map(|c| c.name.clone()).collect(),
            poses: String::new(),
            times: String::new(),
            frames: 0,
        })
    }

    /// Writes one frame (frames must come in order 0, 1, 2, …).
    pub fn write_frame(&mut self, f: &SimFrame) -> Result<()> {
        if f.index != self.frames {
            return Err(Error::Usage(format!(
                "frame {} written after {} frames",
                f.index, self.frames
            )));
        }
        let k = f.index;
        let name = frame_file(k);
        let row: Vec<String> = (0..16)
            .map(|i| f.ego_pose[(i / 4, i % 4)].to_string())
            .collect();
        let _ = writeln!(self.poses, "{}", row.join(" "));
        let _ = writeln!(self.times, "{}", f.time);

        let mut gt = String::new();
        for g in &f.gt {
            let b = &g.world;
            let _ = writeln!(
                gt,
                "{k} {} {} {} {}",
                g.id,
                g.class.name(),
                box3d_fields(b),
                g.occluded
            );
        }
        write(&self.dir.join("gt").join(&name), &gt)?;
        for (c, cam) in self.cameras.iter().enumerate() {
            let mut s = String::new();
            for g in &f.gt {
                if let Some(b) = g.boxes2d.get(c).copied().flatten() {
                    let _ = writeln!(
                        s,
                        "{k} {} {} {} {}",
                        g.id,
                        g.class.name(),
                        box2d_fields(&b),
                        g.occluded_in(c)
                    );
                }
            }
            write(&self.dir.join("gt2d").join(cam).join(&name), &s)?;
        }
        let mut s = String::new();
        for d in &f.dets3d {
            let _ = writeln!(
                s,
                "{k} {} {} {}",
                d.class.name(),
                d.score,
                box3d_fields(&d.bbox)
            );
        }
        write(&self.dir.join("det3d").join(&name), &s)?;
        for (c, cam) in self.cameras.iter().enumerate() {
            let mut s = String::new();
            for d in f.dets2d.get(c).map_or(&[][..], Vec::as_slice) {
                let _ = writeln!(
                    s,
                    "{k} {} {} {}",
                    d.class.name(),
                    d.score,
                    box2d_fields(&d.bbox)
                );
            }
            write(&self.dir.join("det2d").join(cam).join(&name), &s)?;
        }
        self.frames += 1;
        Ok(())
    }

    /// Writes `poses.txt` and `times.txt`; returns the number of frames.
    pub fn finish(self) -> Result<usize> {
        write(&self.dir.join("poses.txt"), &self.poses)?;
        write(&self.dir.join("times.txt"), &self.times)?;
        Ok(self.frames)
    }
}

fn box3d_fields(b: &Box3D) -> String {
    format!(
        "{} {} {} {} {} {} {}",
        b.center[0], b.center[1], b.center[2], b.size[0], b.size[1], b.size[2], b.yaw
    )
}

fn box2d_fields(b: &Box2D) -> String {
    format!("{} {} {} {}", b.x1, b.y1, b.x2, b.y2)
}

/// A dataset folder read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    pub rig: Rig,
    /// The simulator configuration from `sim.toml` (the sensor models the evaluation needs);
    /// `None` when the folder has no `sim.toml`.
    pub config: Option<super::SimConfig>,
    pub frames: Vec<SimFrame>,
}

impl Dataset {
    /// The frames as the tracker takes them, with `cfg`'s class indices.
    pub fn inputs(&self, cfg: &TrackerConfig) -> Vec<FrameInput> {
        let mut frames: Vec<FrameInput> = self.frames.iter().map(|f| f.to_input(cfg)).collect();
        // Fitted on the scene's own detections (docs/algorithm.md §0.1).
        calibrate_own(&mut frames, cfg);
        frames
    }
}

/// One line's fields, with the file and line for errors.
struct Line<'a> {
    path: &'a Path,
    no: usize,
    toks: Vec<&'a str>,
}

impl Line<'_> {
    fn err(&self, msg: impl Into<String>) -> ParseError {
        ParseError::new(self.path, self.no, msg)
    }

    fn num(&self, i: usize, what: &str) -> std::result::Result<f64, ParseError> {
        let t = self.toks[i];
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(format!("{what}: not a finite number: {t:?}"))),
        }
    }

    fn frame(&self, k: usize) -> std::result::Result<(), ParseError> {
        match self.toks[0].parse::<usize>() {
            Ok(v) if v == k => Ok(()),
            _ => Err(self.err(format!("frame: expected {k}, found {:?}", self.toks[0]))),
        }
    }

    fn occ(&self, i: usize) -> std::result::Result<f64, ParseError> {
        let v = self.num(i, "occ")?;
        if (0.0..=1.0).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(format!("occ must be in [0, 1], is {v}")))
        }
    }

    fn class(&self, i: usize) -> std::result::Result<SimClass, ParseError> {
        SimClass::parse(self.toks[i])
            .ok_or_else(|| self.err(format!("unknown class {:?}", self.toks[i])))
    }

    fn score(&self, i: usize) -> std::result::Result<f64, ParseError> {
        self.num(i, "score")
    }

    fn box3d(&self, i: usize) -> std::result::Result<Box3D, ParseError> {
        let names = ["x", "y", "z", "l", "w", "h", "yaw"];
        let mut v = [0.0; 7];
        for (k, (slot, name)) in v.iter_mut().zip(names).enumerate() {
            *slot = self.num(i + k, name)?;
        }
        if v[3] <= 0.0 || v[4] <= 0.0 || v[5] <= 0.0 {
            return Err(self.err("box size l w h must be positive"));
        }
        Ok(Box3D::new([v[0], v[1], v[2]], [v[3], v[4], v[5]], v[6]))
    }

    fn box2d(&self, i: usize) -> std::result::Result<Box2D, ParseError> {
        let b = Box2D::new(
            self.num(i, "x1")?,
            self.num(i + 1, "y1")?,
            self.num(i + 2, "x2")?,
            self.num(i + 3, "y2")?,
        );
        if b.x2 < b.x1 || b.y2 < b.y1 {
            return Err(self.err("2D box needs x1 ≤ x2 and y1 ≤ y2"));
        }
        Ok(b)
    }
}

/// Reads a file's non-empty lines, each with exactly `n` fields.
fn lines<'a>(path: &'a Path, text: &'a str, n: usize) -> Result<Vec<Line<'a>>> {
    lines_of(path, text, &[n])
}

/// The non-blank lines of a file, each with one of the field counts `ns`.
fn lines_of<'a>(path: &'a Path, text: &'a str, ns: &[usize]) -> Result<Vec<Line<'a>>> {
    let mut out = Vec::new();
    for (i, l) in text.lines().enumerate() {
        let toks: Vec<&str> = l.split_whitespace().collect();
        if toks.is_empty() {
            continue;
        }
        if !ns.contains(&toks.len()) {
            let want: Vec<String> = ns.iter().map(|n| n.to_string()).collect();
            return Err(ParseError::new(
                path,
                i + 1,
                format!(
                    "expected {} fields, found {}",
                    want.join(" or "),
                    toks.len()
                ),
            )
            .into());
        }
        out.push(Line {
            path,
            no: i + 1,
            toks,
        });
    }
    Ok(out)
}

/// Reads a dataset folder written by [`DatasetWriter`]; every error names the file and line.
pub fn read_dataset(dir: &Path) -> Result<Dataset> {
    let rig = Rig::from_file(&dir.join("rig.toml"))?;
    let mut frames = Vec::new();
    for (k, (ego_pose, time)) in read_poses_and_times(dir)?.into_iter().enumerate() {
        let name = frame_file(k);
        let gt = read_gt(dir, &name, k, &rig)?;
        let (dets3d, dets2d) = read_detections(dir, &name, k, &rig)?;
        frames.push(SimFrame {
            index: k,
            time,
            ego_pose,
            dets3d,
            dets2d,
            gt,
        });
    }
    let sim_path = dir.join("sim.toml");
    let config = if sim_path.is_file() {
        Some(super::SimConfig::from_file(&sim_path)?)
    } else {
        None
    };
    Ok(Dataset {
        rig,
        config,
        frames,
    })
}

/// `poses.txt` and `times.txt`: one ego pose and one time per frame.
fn read_poses_and_times(dir: &Path) -> Result<Vec<(Matrix4<f64>, f64)>> {
    let pose_path = dir.join("poses.txt");
    let pose_text = crate::error::read_to_string(&pose_path)?;
    let mut poses = Vec::new();
    for l in lines(&pose_path, &pose_text, 16)? {
        let mut m = Matrix4::zeros();
        for i in 0..16 {
            m[(i / 4, i % 4)] = l.num(i, "pose")?;
        }
        poses.push(m);
    }
    let time_path = dir.join("times.txt");
    let time_text = crate::error::read_to_string(&time_path)?;
    let times: Vec<f64> = lines(&time_path, &time_text, 1)?
        .iter()
        .map(|l| l.num(0, "time"))
        .collect::<std::result::Result<_, _>>()?;
    if times.len() != poses.len() {
        return Err(ParseError::new(
            &time_path,
            0,
            format!("{} times for {} poses", times.len(), poses.len()),
        )
        .into());
    }
    Ok(poses.into_iter().zip(times).collect())
}

/// Frame `k`'s ground truth: `gt/<name>` and each camera's `gt2d/<camera>/<name>`.
fn read_gt(dir: &Path, name: &str, k: usize, rig: &Rig) -> Result<Vec<GtObject>> {
    let n_cams = rig.cameras.len();
    let p = dir.join("gt").join(name);
    let text = crate::error::read_to_string(&p)?;
    let mut gt = Vec::new();
    for l in lines(&p, &text, 11)? {
        l.frame(k)?;
        let id = l.toks[1]
            .parse::<u64>()
            .map_err(|_| l.err(format!("id: not an integer: {:?}", l.toks[1])))?;
        if gt.iter().any(|g: &GtObject| g.id == id) {
            return Err(l.err(format!("id {id} twice in one frame")).into());
        }
        let occluded = l.occ(10)?;
        gt.push(GtObject {
            id,
            class: l.class(2)?,
            world: l.box3d(3)?,
            boxes2d: vec![None; n_cams],
            occluded,
            // Folders written before the per-camera column keep the LiDAR's.
            occluded_cam: vec![occluded; n_cams],
        });
    }
    for (c, cam) in rig.cameras.iter().enumerate() {
        let p = dir.join("gt2d").join(&cam.name).join(name);
        let text = crate::error::read_to_string(&p)?;
        for l in lines_of(&p, &text, &[7, 8])? {
            l.frame(k)?;
            let id = l.toks[1].parse::<u64>().ok();
            let Some(g) = gt.iter_mut().find(|g| Some(g.id) == id) else {
                return Err(l
                    .err(format!("id {:?} not in the frame's gt", l.toks[1]))
                    .into());
            };
            if l.class(2)? != g.class {
                return Err(l.err("class differs from the frame's gt").into());
            }
            g.boxes2d[c] = Some(l.box2d(3)?);
            if l.toks.len() == 8 {
                g.occluded_cam[c] = l.occ(7)?;
            }
        }
    }
    Ok(gt)
}

/// Frame `k`'s detections: `det3d/<name>` and each camera's `det2d/<camera>/<name>`.
fn read_detections(
    dir: &Path,
    name: &str,
    k: usize,
    rig: &Rig,
) -> Result<(Vec<SimDet3D>, Vec<Vec<SimDet2D>>)> {
    let p = dir.join("det3d").join(name);
    let text = crate::error::read_to_string(&p)?;
    let mut dets3d = Vec::new();
    for l in lines(&p, &text, 10)? {
        l.frame(k)?;
        dets3d.push(SimDet3D {
            class: l.class(1)?,
            score: l.score(2)?,
            bbox: l.box3d(3)?,
            // KITTI's format has no velocity.
            velocity: [0.0, 0.0],
        });
    }
    let mut dets2d = Vec::with_capacity(rig.cameras.len());
    for cam in &rig.cameras {
        let p = dir.join("det2d").join(&cam.name).join(name);
        let text = crate::error::read_to_string(&p)?;
        let mut v = Vec::new();
        for l in lines(&p, &text, 7)? {
            l.frame(k)?;
            v.push(SimDet2D {
                class: l.class(1)?,
                score: l.score(2)?,
                bbox: l.box2d(3)?,
            });
        }
        dets2d.push(v);
    }
    Ok((dets3d, dets2d))
}
