//! The recall sweep (docs/nuscenes.md §3.4–§3.6): metrics at one threshold, the 40 recall
//! targets, AMOTA and AMOTP, the secondary metrics at the best MOTA, and the mean over classes.

use super::accumulate::{Counts, accumulate};
use super::{EvalScene, prepare};
use crate::dataset::nuscenes::NuClass;
use crate::error::Result;
use serde::Serialize;

/// Recall targets: 40, from `MIN_RECALL` to 1.
const NUM_THRESHOLDS: usize = 40;
const MIN_RECALL: f64 = 0.1;
/// Seconds per keyframe for TID and LGD (2 Hz).
const FRAME_SECONDS: f64 = 0.5;

/// The metrics of one class (NaN where the devkit has NaN: a class without ground truth has
/// NaN everywhere).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassMetrics {
    pub amota: f64,
    pub amotp: f64,
    pub recall: f64,
    pub motar: f64,
    pub gt: f64,
    pub mota: f64,
    pub motp: f64,
    pub mt: f64,
    pub ml: f64,
    pub faf: f64,
    pub tp: f64,
    pub fp: f64,
    pub fn_: f64,
    pub ids: f64,
    pub frag: f64,
    pub tid: f64,
    pub lgd: f64,
}

impl ClassMetrics {
    const NAN: ClassMetrics = ClassMetrics {
        amota: f64::NAN,
        amotp: f64::NAN,
        recall: f64::NAN,
        motar: f64::NAN,
        gt: f64::NAN,
        mota: f64::NAN,
        motp: f64::NAN,
        mt: f64::NAN,
        ml: f64::NAN,
        faf: f64::NAN,
        tp: f64::NAN,
        fp: f64::NAN,
        fn_: f64::NAN,
        ids: f64::NAN,
        frag: f64::NAN,
        tid: f64::NAN,
        lgd: f64::NAN,
    };
}

/// The evaluation of a submission: per class and overall.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NuReport {
    pub classes: Vec<(NuClass, ClassMetrics)>,
    pub overall: ClassMetrics,
}

impl NuReport {
    /// The table a person reads: one row per class and the overall row; `—` for NaN (a class
    /// without ground truth). AMOTA, AMOTP, recall, MOTAR, MOTA in %, MOTP in m.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let pct = |v: f64| {
            if v.is_nan() {
                "—".to_string()
            } else {
                format!("{:.2}", 100.0 * v)
            }
        };
        let num = |v: f64, d: usize| {
            if v.is_nan() {
                "—".to_string()
            } else {
                format!("{v:.d$}")
            }
        };
        let mut s = String::from(
            "class        AMOTA   AMOTP  recall   MOTAR    MOTA    MOTP     TP     FP     FN   IDS  FRAG\n",
        );
        let rows = self
            .classes
            .iter()
            .map(|(c, m)| (c.name(), m))
            .chain(std::iter::once(("overall", &self.overall)));
        for (name, m) in rows {
            let _ = writeln!(
                s,
                "{name:<11} {:>6} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6} {:>6} {:>5} {:>5}",
                pct(m.amota),
                num(m.amotp, 3),
                pct(m.recall),
                pct(m.motar),
                pct(m.mota),
                num(m.motp, 3),
                num(m.tp, 0),
                num(m.fp, 0),
                num(m.fn_, 0),
                num(m.ids, 0),
                num(m.frag, 0),
            );
        }
        s
    }
}

/// Evaluates the predictions of the scenes against their ground truth, for every tracking
/// class.
pub fn evaluate(scenes: &[EvalScene]) -> Result<NuReport> {
    let prepared: Vec<_> = scenes.iter().map(prepare).collect();
    let mut classes = Vec::new();
    for class in NuClass::ALL {
        classes.push((class, evaluate_class(&prepared, class)?));
    }
    let overall = aggregate(classes.iter().map(|(_, m)| m));
    Ok(NuReport { classes, overall })
}

/// One class (§3.5).
fn evaluate_class(scenes: &[super::Prepared], class: NuClass) -> Result<ClassMetrics> {
    let n_gt = scenes
        .iter()
        .flat_map(|s| s.gt.iter().flatten())
        .filter(|i| i.class == class)
        .count();
    if n_gt == 0 {
        return Ok(ClassMetrics::NAN);
    }
    let full = accumulate(scenes, class, None)?;
    let thresholds = thresholds(&full.match_scores, n_gt);
    // Stored from recall 1 down to the minimum recall: ascending thresholds, NaN first.
    let mut at: Vec<Option<ClassMetrics>> = Vec::with_capacity(NUM_THRESHOLDS);
    let mut done: Vec<(f64, ClassMetrics)> = Vec::new();
    for &tau in thresholds.iter().rev() {
        if tau.is_nan() {
            at.push(None);
            continue;
        }
        let m = match done.iter().find(|(t, _)| *t == tau) {
            Some((_, m)) => *m,
            None => {
                let m = metrics(&accumulate(scenes, class, Some(tau))?);
                done.push((tau, m));
                m
            }
        };
        at.push(Some(m));
    }
    let n = NUM_THRESHOLDS as f64;
    let amota = at
        .iter()
        .map(|m| m.map_or(0.0, |m| nan_to(m.motar, 0.0)))
        .sum::<f64>()
        / n;
    let amotp = at
        .iter()
        .map(|m| m.map_or(2.0, |m| nan_to(m.motp, 2.0)))
        .sum::<f64>()
        / n;
    // The first highest MOTA in stored order (the lowest threshold among ties), NaN skipped.
    let best = at.iter().flatten().filter(|m| !m.mota.is_nan()).fold(
        None::<ClassMetrics>,
        |b, m| match b {
            Some(b) if m.mota <= b.mota => Some(b),
            _ => Some(*m),
        },
    );
    Ok(match best {
        Some(m) => ClassMetrics { amota, amotp, ..m },
        None => worst(&full, n_gt),
    })
}

fn nan_to(v: f64, worst: f64) -> f64 {
    if v.is_nan() { worst } else { v }
}

/// The 40 thresholds: the match scores, sorted descending, interpolated at the recall targets
/// `0.1 + i·0.9/39` (rounded to 12 decimals); NaN for a target above the recall reached.
fn thresholds(match_scores: &[f64], n_gt: usize) -> Vec<f64> {
    let mut s = match_scores.to_vec();
    s.sort_unstable_by(|a, b| b.total_cmp(a));
    let rec: Vec<f64> = (1..=s.len()).map(|k| k as f64 / n_gt as f64).collect();
    let max_rec = rec.last().copied().unwrap_or(0.0);
    (0..NUM_THRESHOLDS)
        .map(|i| {
            let r = MIN_RECALL + i as f64 * (1.0 - MIN_RECALL) / (NUM_THRESHOLDS - 1) as f64;
            let r = (r * 1e12).round() / 1e12;
            if s.is_empty() || r > max_rec {
                f64::NAN
            } else {
                interp(r, &rec, &s)
            }
        })
        .collect()
}

/// Linear interpolation of `ys` at `x` over strictly ascending `xs` (numpy's `interp`,
/// clamped to the first value below `xs[0]`).
fn interp(x: f64, xs: &[f64], ys: &[f64]) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    let k = xs.partition_point(|&v| v <= x);
    if k >= xs.len() {
        return ys[xs.len() - 1];
    }
    let (x0, x1, y0, y1) = (xs[k - 1], xs[k], ys[k - 1], ys[k]);
    // numpy's order of operations: a threshold an ulp off would keep or drop a whole track.
    let slope = (y1 - y0) / (x1 - x0);
    slope * (x - x0) + y0
}

/// The metrics of one accumulation (§3.4).
fn metrics(c: &Counts) -> ClassMetrics {
    let (tp, ids, fp, fn_) = (c.tp as f64, c.ids as f64, c.fp as f64, c.fn_ as f64);
    let gt = tp + ids + fn_;
    let d = tp + ids;
    let nan_if = |cond: bool, v: f64| if cond { f64::NAN } else { v };
    let mut mt = 0.0;
    let mut ml = 0.0;
    let mut frag = 0.0;
    let (mut tid, mut lgd, mut matched_tracks) = (0.0, 0.0, 0usize);
    for t in &c.tracks {
        let hits = t.frames.iter().filter(|f| f.1).count();
        let ratio = hits as f64 / t.frames.len().max(1) as f64;
        if ratio >= 0.8 {
            mt += 1.0;
        } else if ratio < 0.2 {
            ml += 1.0;
        }
        frag += fragmentations(&t.frames) as f64;
        if let Some((init, gap)) = durations(&t.frames) {
            tid += init;
            lgd += gap;
            matched_tracks += 1;
        }
    }
    let per_track = |v: f64| nan_if(matched_tracks == 0, v / matched_tracks as f64);
    ClassMetrics {
        amota: f64::NAN,
        amotp: f64::NAN,
        recall: nan_if(gt == 0.0, d / gt),
        motar: nan_if(tp == 0.0, (1.0 - fp / tp).max(0.0)),
        gt,
        mota: nan_if(gt == 0.0, (1.0 - (fn_ + ids + fp) / gt).max(0.0)),
        motp: nan_if(d == 0.0, c.dist / d),
        mt,
        ml,
        faf: nan_if(c.frames == 0, 100.0 * fp / c.frames as f64),
        tp,
        fp,
        fn_,
        ids,
        frag,
        tid: per_track(tid),
        lgd: per_track(lgd),
    }
}

/// Changes from matched to missed between a track's first and last matched frame.
fn fragmentations(frames: &[(u32, bool)]) -> usize {
    let (Some(first), Some(last)) = (
        frames.iter().position(|f| f.1),
        frames.iter().rposition(|f| f.1),
    ) else {
        return 0;
    };
    frames[first..=last]
        .windows(2)
        .filter(|w| w[0].1 && !w[1].1)
        .count()
}

/// For a track matched at least once: (time to its first match, longest run of frame numbers
/// between its first and last appearance without a match), s.
fn durations(frames: &[(u32, bool)]) -> Option<(f64, f64)> {
    let first_match = frames.iter().find(|f| f.1)?.0;
    let (start, end) = (frames.first()?.0, frames.last()?.0);
    let matched: std::collections::BTreeSet<u32> =
        frames.iter().filter(|f| f.1).map(|f| f.0).collect();
    let (mut run, mut longest) = (0u32, 0u32);
    for k in start..=end {
        if matched.contains(&k) {
            run = 0;
        } else {
            run += 1;
            longest = longest.max(run);
        }
    }
    Some((
        f64::from(first_match - start) * FRAME_SECONDS,
        f64::from(longest) * FRAME_SECONDS,
    ))
}

/// A class with ground truth but no recall target reached (§3.5 step 8).
fn worst(full: &Counts, n_gt: usize) -> ClassMetrics {
    ClassMetrics {
        amota: 0.0,
        amotp: 2.0,
        recall: 0.0,
        motar: 0.0,
        gt: n_gt as f64,
        mota: 0.0,
        motp: 2.0,
        mt: 0.0,
        ml: full.tracks.len() as f64,
        faf: 500.0,
        tp: 0.0,
        fp: f64::NAN,
        fn_: n_gt as f64,
        ids: f64::NAN,
        frag: f64::NAN,
        tid: 20.0,
        lgd: 20.0,
    }
}

/// The overall values (§3.6): sums of the counts, means of the rest, NaN ignored.
fn aggregate<'a>(classes: impl Iterator<Item = &'a ClassMetrics> + Clone) -> ClassMetrics {
    let vals = |f: fn(&ClassMetrics) -> f64| -> Vec<f64> {
        classes.clone().map(f).filter(|v| !v.is_nan()).collect()
    };
    let sum = |f: fn(&ClassMetrics) -> f64| -> f64 {
        let v = vals(f);
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum()
        }
    };
    let mean = |f: fn(&ClassMetrics) -> f64| -> f64 {
        let v = vals(f);
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    ClassMetrics {
        amota: mean(|m| m.amota),
        amotp: mean(|m| m.amotp),
        recall: mean(|m| m.recall),
        motar: mean(|m| m.motar),
        gt: mean(|m| m.gt),
        mota: mean(|m| m.mota),
        motp: mean(|m| m.motp),
        mt: sum(|m| m.mt),
        ml: sum(|m| m.ml),
        faf: mean(|m| m.faf),
        tp: sum(|m| m.tp),
        fp: sum(|m| m.fp),
        fn_: sum(|m| m.fn_),
        ids: sum(|m| m.ids),
        frag: sum(|m| m.frag),
        tid: mean(|m| m.tid),
        lgd: mean(|m| m.lgd),
    }
}
