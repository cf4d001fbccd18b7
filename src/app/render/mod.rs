//! `eagermot render`: bird's-eye pictures of a result folder, frame by frame, as PNG files and
//! an animated GIF — tracks against the ground truth, with the 3D protocol's errors of each
//! frame highlighted (the false negatives and false positives of its final pass, the pass its
//! MOTA comes from; docs/evaluation.md A.9).
//!
//! KITTI results are drawn in the camera's frame (forward up, the camera at the bottom), a
//! simulated scene's in its virtual ego-aligned camera frame around the ego (src/app/offline/sim.rs).
//! [`plot`] draws the evaluation's score sweep.

pub mod bev;
pub mod output;
pub mod plot;
pub mod raster;

use crate::dataset::kitti::label::{TrackingLine, read_tracking_file};
use crate::error::{Error, Result};
use crate::eval::kitti3d::final_pass_errors;
use crate::eval::{Class, SequenceInput};
use bev::{FrameMarks, GroundBox, GtMark, TrackMark, View};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// The 3D protocol's IoU threshold for the errors drawn (the CLI's, docs/evaluation.md A.5).
const ERROR_IOU: f64 = 0.25;

/// Where the pictures go and what they show.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// A folder for one PNG per frame (`NNNNNN.png`).
    pub png_dir: Option<PathBuf>,
    /// An animated GIF of all frames.
    pub gif: Option<PathBuf>,
    /// Frames `[first, end)`; `None`: all.
    pub frames: Option<(u32, u32)>,
    /// Picture width, pixels.
    pub width: usize,
    /// Metres shown ahead of the sensor (KITTI) or around it (simulated scenes).
    pub range: f64,
    /// The classes drawn and evaluated.
    pub classes: Vec<Class>,
    /// GIF frame time, seconds.
    pub frame_time: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            png_dir: None,
            gif: None,
            frames: None,
            width: 720,
            range: 60.0,
            classes: vec![Class::Car, Class::Pedestrian, Class::Cyclist],
            frame_time: 0.1,
        }
    }
}

/// How a sequence is laid out on the picture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// A forward camera: the sensor at the bottom, `range` ahead, half of it to each side.
    Forward,
    /// A surround rig: the sensor in the middle, `range` in every direction.
    Around,
}

impl Layout {
    fn view(self, range: f64, width: usize) -> View {
        match self {
            Layout::Forward => View::new(range / 2.0, range, 0.1 * range, width),
            Layout::Around => View::new(range, range, range, width),
        }
    }
}

/// What was drawn.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RenderSummary {
    pub frames: usize,
    /// Track boxes drawn, of which `false_positives` were FP.
    pub track_boxes: usize,
    pub false_positives: usize,
    /// Ground-truth boxes drawn, of which `missed` were FN.
    pub gt_boxes: usize,
    pub missed: usize,
    pub png_files: Vec<PathBuf>,
}

/// The sequence of a KITTI-layout folder: `data/label_02/<seq>.txt` with `results/<seq>.txt`,
/// or (`with_gt` false) the results alone.
pub fn kitti_sequence(
    data: &Path,
    results: &Path,
    seq: &str,
    with_gt: bool,
) -> Result<SequenceInput> {
    if with_gt {
        return SequenceInput::load(data, results, seq);
    }
    let path = results.join(format!("{seq}.txt"));
    let lines = read_tracking_file(&path)?;
    Ok(results_only(seq, path, lines))
}

/// A sequence of tracker lines without ground truth.
pub fn results_only(name: &str, path: PathBuf, lines: Vec<TrackingLine>) -> SequenceInput {
    let n_frames = lines.iter().map(|l| l.frame + 1).max().unwrap_or(0);
    let mut s = SequenceInput::from_lines(
        name,
        (PathBuf::from("<no ground truth>"), Vec::new()),
        (path, Some(lines)),
    );
    s.n_frames = n_frames;
    s
}

/// Draws every frame of `seq` and writes the pictures `opts` asks for.
pub fn render_sequence(
    seq: &SequenceInput,
    layout: Layout,
    opts: &RenderOptions,
) -> Result<RenderSummary> {
    if opts.png_dir.is_none() && opts.gif.is_none() {
        return Err(Error::Usage(
            "render: nothing to write (give a PNG folder, --out, or a GIF file, --gif)".into(),
        ));
    }
    let sane = opts.range.is_finite() && opts.range > 0.0 && (16..=8192).contains(&opts.width);
    if !sane {
        return Err(Error::Usage(format!(
            "render: range {} m and width {} px: the range must be positive, the width 16–8192",
            opts.range, opts.width
        )));
    }
    let view = layout.view(opts.range, opts.width);
    let errors = ErrorSets::of(seq, &opts.classes)?;
    let (first, end) = frame_range(seq, opts.frames);
    let mut gif = match &opts.gif {
        Some(path) => Some(output::GifWriter::create(path, &view, opts.frame_time)?),
        None => None,
    };
    if let Some(dir) = &opts.png_dir {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let mut summary = RenderSummary::default();
    for frame in first..end {
        let marks = frame_marks(seq, frame, &errors, &opts.classes);
        summary.add(&marks);
        let canvas = bev::draw(&view, &marks);
        if let Some(dir) = &opts.png_dir {
            let path = dir.join(format!("{frame:06}.png"));
            output::write_png(&path, &canvas)?;
            summary.png_files.push(path);
        }
        if let Some(g) = &mut gif {
            g.add(&canvas)?;
        }
    }
    if let Some(g) = gif {
        g.finish()?;
    }
    Ok(summary)
}

impl RenderSummary {
    fn add(&mut self, m: &FrameMarks) {
        self.frames += 1;
        self.track_boxes += m.tracks.len();
        self.false_positives += m.tracks.iter().filter(|t| t.false_positive).count();
        self.gt_boxes += m.gt.len();
        self.missed += m.gt.iter().filter(|g| g.missed).count();
    }
}

/// The frames to draw: the requested ones within the sequence's.
fn frame_range(seq: &SequenceInput, wanted: Option<(u32, u32)>) -> (u32, u32) {
    let n = seq.n_frames.max(
        seq.tracker
            .iter()
            .map(|l| l.line.frame + 1)
            .max()
            .unwrap_or(0),
    );
    match wanted {
        Some((a, b)) => (a.min(n), b.min(n).max(a.min(n))),
        None => (0, n),
    }
}

/// The FN ground-truth lines and FP tracker lines of the final pass, by line index.
#[derive(Debug, Default)]
struct ErrorSets {
    missed: HashSet<usize>,
    false_positives: HashSet<usize>,
    /// Whether ground truth was there to evaluate against.
    evaluated: bool,
}

impl ErrorSets {
    fn of(seq: &SequenceInput, classes: &[Class]) -> Result<Self> {
        let mut sets = ErrorSets {
            evaluated: !seq.gt.is_empty(),
            ..Default::default()
        };
        if !sets.evaluated {
            return Ok(sets);
        }
        for &class in classes {
            let Some(e) = final_pass_errors(std::slice::from_ref(seq), class, ERROR_IOU)? else {
                continue;
            };
            sets.missed.extend(e.missed.iter().map(|&(_, l)| l));
            sets.false_positives
                .extend(e.false_positives.iter().map(|&(_, l)| l));
        }
        Ok(sets)
    }
}

/// A line's box on the ground plane: KITTI's bottom centre `(x, z)`, length, width, `ry`.
fn ground_box(l: &TrackingLine) -> GroundBox {
    GroundBox {
        center: [l.xyz[0], l.xyz[2]],
        length: l.hwl[2],
        width: l.hwl[1],
        ry: l.ry,
    }
}

/// What frame `frame` shows: its ground truth (DontCare regions left out) and the tracks of
/// the drawn classes, each marked with its error.
fn frame_marks(
    seq: &SequenceInput,
    frame: u32,
    errors: &ErrorSets,
    classes: &[Class],
) -> FrameMarks {
    let drawn = |kind: &str| classes.iter().any(|c| c.name() == kind);
    let gt: Vec<GtMark> = (seq.gt.iter().enumerate())
        .filter(|(_, g)| g.line.frame == frame && g.kind != "dontcare")
        .map(|(k, g)| GtMark {
            bbox: ground_box(&g.line),
            missed: errors.missed.contains(&k),
        })
        .collect();
    let tracks: Vec<TrackMark> = (seq.tracker.iter().enumerate())
        .filter(|(_, t)| t.line.frame == frame && drawn(&t.kind))
        .map(|(k, t)| TrackMark {
            bbox: ground_box(&t.line),
            id: t.line.track_id,
            false_positive: errors.false_positives.contains(&k),
        })
        .collect();
    let counts = if errors.evaluated {
        format!(
            "{} tracks, {} gt, {} fp, {} fn (3d iou {ERROR_IOU})",
            tracks.len(),
            gt.len(),
            tracks.iter().filter(|t| t.false_positive).count(),
            gt.iter().filter(|g| g.missed).count()
        )
    } else {
        format!("{} tracks (no ground truth)", tracks.len())
    };
    FrameMarks {
        title: format!("{} frame {frame}", seq.name),
        subtitle: counts,
        gt,
        tracks,
    }
}
