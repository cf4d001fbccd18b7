//! Offline runs over a dataset on disk: what `eagermot track` does, as a library function.

use crate::dataset::kitti::label::ResultFile;
use crate::dataset::kitti::sequence::Sequence;
use crate::dataset::kitti::{SequenceResult, Sources, load_sequence, track_sequence};
use crate::dataset::{SceneResults, camera_names};
use crate::error::Result;
use crate::eval::{Class, SequenceInput, evaluate_sequences};
use crate::net::convert::received_tracks;
use crate::net::wire::TrackFrame;
use crate::tracking::config::TrackerConfig;
use crate::tracking::tracker::output_tracks;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Duration;

/// Options of an offline KITTI run.
#[derive(Debug, Clone)]
pub struct TrackOptions {
    pub sources: Sources,
    pub sequences: Vec<String>,
    pub config: TrackerConfig,
    pub out: PathBuf,
    pub progress: bool,
    /// Per class index, the lowest score written (empty: everything). The 3D protocol sweeps
    /// over scores itself; a threshold matters for the 2D HOTA/CLEAR protocol.
    pub min_score: Vec<f64>,
}

/// Parses `car=2.5,pedestrian=1` into per-class-index thresholds (unnamed classes: none).
pub fn parse_min_score(spec: &str, config: &TrackerConfig) -> Result<Vec<f64>> {
    let mut v = vec![f64::NEG_INFINITY; config.classes.len()];
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, val) = part.split_once('=').ok_or_else(|| {
            crate::Error::Usage(format!("--min-score: expected class=value, got {part:?}"))
        })?;
        let i = config
            .class_id(name.trim())
            .ok_or_else(|| crate::Error::Usage(format!("--min-score: unknown class {name:?}")))?;
        v[i.index()] = val
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|x| !x.is_nan())
            .ok_or_else(|| crate::Error::Usage(format!("--min-score: not a number: {val:?}")))?;
    }
    Ok(v)
}

/// Drops reported tracks below their class's threshold.
pub fn apply_min_score(r: &mut SequenceResult, min_score: &[f64]) {
    if min_score.is_empty() {
        return;
    }
    for f in &mut r.frames {
        f.retain(|t| t.score >= t.class.of(min_score).copied().unwrap_or(f64::NEG_INFINITY));
    }
}

/// What an offline run did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct TrackSummary {
    pub sequences: usize,
    pub frames: u64,
    /// Distinct track ids reported, summed over sequences.
    pub tracks: u64,
    pub reported_track_frames: u64,
    pub updates_2d: u64,
    /// Image-first tracks started, and of them continued by a 3D box (docs/algorithm.md §10).
    pub image_tracks_born: u64,
    pub image_handovers: u64,
    /// Seconds inside the tracker (parsing and writing excluded).
    pub tracker_seconds: f64,
    pub frames_per_second: f64,
    pub skipped_lines: usize,
    pub warnings: Vec<String>,
}

impl TrackSummary {
    /// Counts one tracked sequence.
    fn add(&mut self, s: &Sequence, r: &SequenceResult) {
        self.sequences += 1;
        self.frames += s.frames.len() as u64;
        self.tracks += r.tracks as u64;
        self.reported_track_frames += r.frames.iter().map(|f| f.len() as u64).sum::<u64>();
        self.updates_2d += r.stats.updates_2d;
        self.image_tracks_born += r.stats.image_tracks_born;
        self.image_handovers += r.stats.image_handovers;
    }

    /// Sets the time inside the tracker, summed over the sequences, and the speed.
    fn finish(&mut self, time: Duration) {
        self.tracker_seconds = time.as_secs_f64();
        self.frames_per_second = if self.tracker_seconds > 0.0 {
            self.frames as f64 / self.tracker_seconds
        } else {
            0.0
        };
    }
}

/// Tracks every sequence and writes `<out>/NNNN.txt` for each.
pub fn track_kitti(opts: &TrackOptions) -> Result<TrackSummary> {
    let names = opts.config.class_names();
    let bar = if opts.progress {
        let b = ProgressBar::new(opts.sequences.len() as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} sequences {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let mut sum = TrackSummary::default();
    let mut time = Duration::ZERO;
    for seq in &opts.sequences {
        bar.set_message(seq.clone());
        let s = load_sequence(&opts.sources, seq, &opts.config)?;
        let mut r = track_sequence(&s, &opts.config);
        apply_min_score(&mut r, &opts.min_score);
        let cams = camera_names(&s);
        s.write_results(
            &opts.out,
            &s.results(output_tracks(&r.frames, &names, &cams)),
        )?;
        sum.add(&s, &r);
        sum.skipped_lines += s.skipped.count;
        for w in &s.warnings {
            if !sum.warnings.contains(w) {
                sum.warnings.push(w.clone());
            }
        }
        sum.warnings
            .extend(s.skipped.examples.iter().map(|e| format!("skipped {e}")));
        time += r.tracker_time;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sum.finish(time);
    Ok(sum)
}

/// Tracks the sequences in memory and evaluates the output against `<data>/label_02` under
/// both protocols (no files written): what tuning and the accuracy tests use.
pub fn track_and_evaluate(
    sources: &Sources,
    sequences: &[String],
    config: &TrackerConfig,
    min_score: &[f64],
) -> Result<(crate::eval::Report, TrackSummary)> {
    let loaded: Vec<Sequence> = sequences
        .iter()
        .map(|seq| load_sequence(sources, seq, config))
        .collect::<Result<_>>()?;
    track_and_evaluate_loaded(&loaded, &sources.data, config, min_score)
}

/// [`track_and_evaluate`] on sequences already loaded, against `<data>/label_02`.
pub fn track_and_evaluate_loaded(
    sequences: &[Sequence],
    data: &std::path::Path,
    config: &TrackerConfig,
    min_score: &[f64],
) -> Result<(crate::eval::Report, TrackSummary)> {
    let names = config.class_names();
    let mut inputs = Vec::with_capacity(sequences.len());
    let mut sum = TrackSummary::default();
    let mut time = Duration::ZERO;
    for s in sequences {
        let mut r = track_sequence(s, config);
        apply_min_score(&mut r, min_score);
        time += r.tracker_time;
        sum.add(s, &r);
        let cams = camera_names(s);
        let results = s.results(output_tracks(&r.frames, &names, &cams));
        inputs.push(sequence_input(s, data, results)?);
    }
    sum.finish(time);
    Ok((evaluate_sequences(&inputs, &Class::ALL)?, sum))
}

/// The evaluator's input of a sequence: its ground truth from `<data>/label_02` and the
/// tracker's results.
pub fn sequence_input(
    seq: &Sequence,
    data: &std::path::Path,
    results: ResultFile,
) -> Result<SequenceInput> {
    let gt_path = data.join("label_02").join(seq.result_path());
    let gt = crate::dataset::kitti::label::read_tracking_file(&gt_path)?;
    Ok(SequenceInput::from_lines(
        seq.name.clone(),
        (gt_path, gt),
        (results.path, results.lines),
    ))
}

/// Track frames received over the network as the sequence's KITTI result file (see
/// [`received_tracks`] for the frame numbers and boxes).
pub fn received_results(seq: &Sequence, frames: &[TrackFrame]) -> ResultFile {
    seq.results(received_tracks(frames))
}
