//! Evaluation of KITTI tracking results under the two protocols of
//! `docs/evaluation.md`:
//!
//! - Protocol A ([`kitti3d`]): the AB3DMOT 3D MOT protocol (3D IoU, sAMOTA/AMOTA/AMOTP and the
//!   CLEAR numbers at the best threshold), for car, pedestrian and cyclist;
//! - Protocol B ([`kitti2d`]): the TrackEval KITTI 2D box protocol (HOTA, CLEAR, Identity), for
//!   car and pedestrian.
//!
//! Both are reproduced with their quirks, so that the numbers agree with the reference
//! evaluators to the last printed digit.
//!
//! Input handling (shared by both protocols):
//! - the ground truth of sequence `NNNN` is `data_dir/label_02/NNNN.txt`, the tracker output
//!   `results_dir/NNNN.txt` (all classes in one file);
//! - the sequence length (the seqmap's END) is the ground truth's largest frame index + 1;
//! - a missing result file counts as an empty tracker output and is listed in
//!   [`Report::missing_results`];
//! - a malformed line is an error naming the file and the line;
//! - a line whose type is not one of car, van, truck, pedestrian, person, cyclist, tram, misc,
//!   dontcare (case-insensitive) is skipped and counted in
//!   [`Report::skipped_unknown_type_lines`].

pub mod kitti2d;
pub mod kitti3d;
pub mod nuscenes;
pub mod report;

pub use kitti2d::Kitti2dResult;
pub use kitti3d::{Kitti3dResult, SweepPoint};
pub use report::{ClassReport, Report};

use crate::dataset::kitti::label::{
    MAX_FRAMES, TrackingLine, parse_tracking_text, read_optional_tracking_file, read_tracking_file,
};
use crate::error::{Error, ParseError, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// An evaluated class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    Car,
    Pedestrian,
    Cyclist,
}

impl Class {
    /// car, pedestrian, cyclist.
    pub const ALL: [Class; 3] = [Class::Car, Class::Pedestrian, Class::Cyclist];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Class::Car => "car",
            Class::Pedestrian => "pedestrian",
            Class::Cyclist => "cyclist",
        }
    }

    /// Parses `car`, `pedestrian` or `cyclist` (case-insensitive).
    pub fn parse(s: &str) -> Result<Class> {
        match s.trim().to_ascii_lowercase().as_str() {
            "car" => Ok(Class::Car),
            "pedestrian" => Ok(Class::Pedestrian),
            "cyclist" => Ok(Class::Cyclist),
            other => Err(Error::Config(format!(
                "unknown class {other:?} (expected car, pedestrian or cyclist)"
            ))),
        }
    }

    /// Parses a comma-separated list such as `car,pedestrian` (the `--classes` flags).
    pub fn parse_list(s: &str) -> Result<Vec<Class>> {
        s.split(',').map(Class::parse).collect()
    }
}

impl std::fmt::Display for Class {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The types a line may have (lower case). Others are skipped and counted.
pub const KNOWN_TYPES: [&str; 9] = [
    "car",
    "van",
    "truck",
    "pedestrian",
    "person",
    "cyclist",
    "tram",
    "misc",
    "dontcare",
];

/// One line of a tracking file as the evaluators see it.
#[derive(Debug, Clone)]
pub struct EvalLine {
    pub line: TrackingLine,
    /// The type, lower-cased.
    pub kind: String,
    /// 1-based line number in its file.
    pub line_no: usize,
}

impl EvalLine {
    /// The line as the evaluators see it; `None` for a type they do not know.
    pub fn new(line: TrackingLine) -> Option<Self> {
        let kind = line.kind.to_ascii_lowercase();
        if !KNOWN_TYPES.contains(&kind.as_str()) {
            return None;
        }
        Some(EvalLine {
            line_no: line.line_no,
            kind,
            line,
        })
    }
}

/// The lines of known types and how many were skipped for an unknown type.
pub fn eval_lines(lines: impl IntoIterator<Item = TrackingLine>) -> (Vec<EvalLine>, usize) {
    let mut out = Vec::new();
    let mut unknown = 0;
    for l in lines {
        match EvalLine::new(l) {
            Some(e) => out.push(e),
            None => unknown += 1,
        }
    }
    (out, unknown)
}

/// Parses a whole tracking file. Returns the lines of known types and how many lines were
/// skipped for an unknown type. Blank lines are skipped.
pub fn parse_eval_lines(
    text: &str,
    path: &Path,
) -> std::result::Result<(Vec<EvalLine>, usize), ParseError> {
    Ok(eval_lines(parse_tracking_text(text, path)?))
}

/// Everything the evaluators need about one sequence.
#[derive(Debug, Clone)]
pub struct SequenceInput {
    pub name: String,
    pub gt_path: PathBuf,
    pub gt: Vec<EvalLine>,
    pub tracker_path: PathBuf,
    /// Empty when the result file is missing.
    pub tracker: Vec<EvalLine>,
    pub tracker_missing: bool,
    /// Lines of either file skipped for an unknown type.
    pub skipped_unknown: usize,
    /// The seqmap's END: number of frames.
    pub n_frames: u32,
}

impl SequenceInput {
    /// Builds a sequence from parsed lines; the frame count is derived from the ground truth.
    pub fn new(
        name: impl Into<String>,
        gt_path: impl Into<PathBuf>,
        gt: Vec<EvalLine>,
        tracker_path: impl Into<PathBuf>,
        tracker: Option<Vec<EvalLine>>,
    ) -> Self {
        let n_frames = frames_from_gt(&gt);
        SequenceInput {
            name: name.into(),
            gt_path: gt_path.into(),
            gt,
            tracker_path: tracker_path.into(),
            tracker_missing: tracker.is_none(),
            tracker: tracker.unwrap_or_default(),
            skipped_unknown: 0,
            n_frames,
        }
    }

    /// Builds a sequence from lines in memory, each list with the path its messages name
    /// (`tracker` lines `None`: no result file). Lines of unknown types are skipped and counted.
    pub fn from_lines(
        name: impl Into<String>,
        (gt_path, gt): (PathBuf, Vec<TrackingLine>),
        (tracker_path, tracker): (PathBuf, Option<Vec<TrackingLine>>),
    ) -> Self {
        let (gt, unknown_gt) = eval_lines(gt);
        let (tracker, unknown_trk) = match tracker.map(eval_lines) {
            Some((l, u)) => (Some(l), u),
            None => (None, 0),
        };
        let mut s = SequenceInput::new(name, gt_path, gt, tracker_path, tracker);
        s.skipped_unknown = unknown_gt + unknown_trk;
        s
    }

    /// Reads `data_dir/label_02/<name>.txt` and `results_dir/<name>.txt` (missing = empty).
    pub fn load(data_dir: &Path, results_dir: &Path, name: &str) -> Result<Self> {
        let gt_path = data_dir.join("label_02").join(format!("{name}.txt"));
        let gt = read_tracking_file(&gt_path)?;
        let tracker_path = results_dir.join(format!("{name}.txt"));
        let tracker = read_optional_tracking_file(&tracker_path)?;
        Ok(SequenceInput::from_lines(
            name,
            (gt_path, gt),
            (tracker_path, tracker),
        ))
    }
}

/// The seqmap END (number of frames) of a sequence: the ground truth's largest frame + 1, or 0
/// for an empty ground truth.
pub fn frames_from_gt(gt: &[EvalLine]) -> u32 {
    gt.iter()
        .map(|l| l.line.frame.saturating_add(1))
        .max()
        .unwrap_or(0)
}

/// Evaluates the tracker output in `results_dir` against the ground truth in
/// `data_dir/label_02` for the given sequences and classes, under both protocols (Protocol B
/// only for car and pedestrian).
pub fn evaluate_kitti(
    data_dir: &Path,
    results_dir: &Path,
    seqs: &[String],
    classes: &[Class],
) -> Result<Report> {
    let inputs = seqs
        .iter()
        .map(|s| SequenceInput::load(data_dir, results_dir, s))
        .collect::<Result<Vec<_>>>()?;
    evaluate_sequences(&inputs, classes)
}

/// Evaluates already loaded sequences (see [`evaluate_kitti`]).
pub fn evaluate_sequences(inputs: &[SequenceInput], classes: &[Class]) -> Result<Report> {
    evaluate_protocols(inputs, inputs, classes)
}

/// Protocol A on `inputs_3d` and Protocol B on `inputs_2d` (for KITTI both are the same
/// sequences; a multi-camera rig has one 3D sequence and one 2D sequence per camera).
pub fn evaluate_protocols(
    inputs_3d: &[SequenceInput],
    inputs_2d: &[SequenceInput],
    classes: &[Class],
) -> Result<Report> {
    for s in inputs_3d.iter().chain(inputs_2d) {
        if let Some(l) = s.gt.iter().find(|l| l.line.frame >= MAX_FRAMES) {
            return Err(ParseError::new(
                &s.gt_path,
                l.line_no,
                format!(
                    "frame {} is implausibly large (limit {MAX_FRAMES})",
                    l.line.frame
                ),
            )
            .into());
        }
    }
    let mut out = Vec::new();
    for &class in classes {
        let (kitti3d, kitti3d_note) = kitti3d::evaluate_class(inputs_3d, class, 0.25)?;
        let kitti2d = match class {
            Class::Car | Class::Pedestrian => Some(kitti2d::evaluate_class(inputs_2d, class)?),
            Class::Cyclist => None,
        };
        out.push(ClassReport {
            class,
            kitti3d,
            kitti3d_note,
            kitti2d,
        });
    }
    let same = std::ptr::eq(inputs_3d, inputs_2d);
    let all = || inputs_3d.iter().chain(inputs_2d.iter().filter(|_| !same));
    Ok(Report {
        sequences: all().map(|s| s.name.clone()).collect(),
        classes: out,
        missing_results: all()
            .filter(|s| s.tracker_missing)
            .map(|s| s.name.clone())
            .collect(),
        skipped_unknown_type_lines: all().map(|s| s.skipped_unknown).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_types_are_skipped_and_counted() {
        let text = "0 1 Car 0 0 0 1 2 3 4 1 1 1 0 0 0 0 1\n\n\
                    0 2 Spaceship 0 0 0 1 2 3 4 1 1 1 0 0 0 0 1\n\
                    1 2 DONTCARE 0 0 0 1 2 3 4 1 1 1 0 0 0 0 1\n";
        let (l, u) = parse_eval_lines(text, Path::new("t.txt")).unwrap();
        assert_eq!(u, 1);
        assert_eq!(l.len(), 2);
        assert_eq!(l[1].kind, "dontcare");
        assert_eq!(l[1].line_no, 4);
        let e = parse_eval_lines("0 1 Car 0 0", Path::new("t.txt")).unwrap_err();
        assert!(e.to_string().starts_with("t.txt:1:"));
    }

    #[test]
    fn a_class_without_ground_truth_prints_a_dash() {
        // Ground truth has a car only; the tracker also reports a cyclist and a pedestrian.
        let gt = "0 1 Car 0 0 0 10 10 50 50 1.5 1.6 4 0 1.5 10 0\n";
        let trk = "0 7 Car 0 0 0 10 10 50 50 1.5 1.6 4 0 1.5 10 0 1\n\
                   0 8 Cyclist 0 0 0 60 10 80 50 1.7 0.6 1.8 3 1.5 10 0 1\n\
                   0 9 Pedestrian 0 0 0 90 10 99 50 1.7 0.6 0.8 6 1.5 10 0 1\n";
        let (gt, _) = parse_eval_lines(gt, Path::new("gt.txt")).unwrap();
        let (trk, _) = parse_eval_lines(trk, Path::new("trk.txt")).unwrap();
        let input = SequenceInput::new("0000", "gt.txt", gt, "trk.txt", Some(trk));
        let report = evaluate_sequences(&[input], &Class::ALL).unwrap();
        let table = report.table();
        let row = |proto: &str, class: &str| {
            let part = table.split(proto).nth(1).unwrap_or_default();
            part.lines()
                .find(|l| l.starts_with(class))
                .unwrap_or_default()
                .to_string()
        };
        let car = row("Protocol A", "car");
        assert!(car.contains("100.00") && !car.contains('—'), "{table}");
        for (proto, class) in [
            ("Protocol A", "cyclist"),
            ("Protocol A", "pedestrian"),
            ("Protocol B", "pedestrian"),
        ] {
            let r = row(proto, class);
            assert!(r.contains('—'), "{proto} {class}: {r:?}\n{table}");
            assert!(!r.contains("inf") && !r.contains("0.00"), "{r:?}\n{table}");
        }
        assert!(!table.contains("inf"), "{table}");
    }

    #[test]
    fn class_names() {
        assert_eq!(Class::parse("Car").unwrap(), Class::Car);
        assert!(Class::parse("van").is_err());
        assert_eq!(Class::Cyclist.to_string(), "cyclist");
    }
}
