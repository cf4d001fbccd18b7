//! Score calibration (docs/algorithm.md §0.1). Detectors score on different scales: PointRCNN
//! gives logits (negative for weak boxes), others probabilities in [0, 1], others unbounded
//! positive numbers. With `score_calibration = "fit"` every score becomes its quantile among
//! the scores the same detector gave the same class — a number in (0, 1) that any strictly
//! increasing change of the detector's scale leaves exactly as it was — before the tracker
//! compares, decays or reports it. The table is fitted on the detector's own output (the
//! dataset adapters say which: every sequence of a KITTI detection folder, a simulated scene).

use crate::tracking::config::{TrackerConfig, TrackerParams};
use crate::tracking::detection::ClassId;
use crate::tracking::tracker::FrameInput;

/// The scores one detector gave one class, sorted: its empirical distribution.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScoreTable {
    sorted: Vec<f64>,
}

impl ScoreTable {
    /// The table of these scores (NaN is left out: the tracker rejects such detections).
    pub fn fit(scores: impl IntoIterator<Item = f64>) -> Self {
        let mut sorted: Vec<f64> = scores.into_iter().filter(|s| !s.is_nan()).collect();
        sorted.sort_unstable_by(f64::total_cmp);
        Self { sorted }
    }

    /// How many scores the table holds.
    pub fn len(&self) -> usize {
        self.sorted.len()
    }

    pub fn is_empty(&self) -> bool {
        self.sorted.is_empty()
    }

    /// The mid-rank quantile of `s`: `(below + (equal + 1) / 2) / (n + 1)`, in (0, 1) (0.5 for
    /// an empty table, NaN stays NaN).
    pub fn quantile(&self, s: f64) -> f64 {
        if s.is_nan() {
            return s;
        }
        let below = self.sorted.partition_point(|&x| x < s);
        let not_above = self.sorted.partition_point(|&x| x <= s);
        (below + not_above + 1) as f64 / (2 * self.sorted.len() + 2) as f64
    }
}

/// When `cfg` asks for a fitted calibration, calibrates the frames' scores with tables fitted
/// on these frames' own detections (a simulated or a nuScenes scene).
pub fn calibrate_own(frames: &mut [FrameInput], cfg: &TrackerConfig) {
    if cfg.tracker.score_calibration.fits() {
        ScoreTables::fit_frames(frames, cfg.classes.len()).apply(frames, &cfg.tracker);
    }
}

/// Per class, the tables of a detector's 3D and 2D scores.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScoreTables {
    pub d3: Vec<ScoreTable>,
    pub d2: Vec<ScoreTable>,
}

impl ScoreTables {
    /// The tables fitted on the frames' own detections (all cameras' 2D detections together).
    pub fn fit_frames(frames: &[FrameInput], classes: usize) -> Self {
        let class_scores = |c: usize, all: &mut dyn Iterator<Item = (ClassId, f64)>| {
            ScoreTable::fit(all.filter(|(k, _)| k.index() == c).map(|(_, s)| s))
        };
        let d3 = (0..classes)
            .map(|c| {
                let mut it = frames
                    .iter()
                    .flat_map(|f| &f.dets3d)
                    .map(|d| (d.class, d.score));
                class_scores(c, &mut it)
            })
            .collect();
        let d2 = (0..classes)
            .map(|c| {
                let mut it = frames
                    .iter()
                    .flat_map(|f| f.dets2d.iter().flatten())
                    .map(|d| (d.class, d.score));
                class_scores(c, &mut it)
            })
            .collect();
        Self { d3, d2 }
    }

    /// Replaces every detection's score by its calibrated value under `params`
    /// ([`TrackerParams::calibrated`] of its quantile in its class's table; a class without a
    /// table keeps its score).
    pub fn apply(&self, frames: &mut [FrameInput], params: &TrackerParams) {
        let scale = |q| params.calibrated(q);
        for f in frames {
            for d in &mut f.dets3d {
                if let Some(t) = d.class.of(&self.d3) {
                    d.score = scale(t.quantile(d.score));
                }
            }
            for d in f.dets2d.iter_mut().flatten() {
                if let Some(t) = d.class.of(&self.d2) {
                    d.score = scale(t.quantile(d.score));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_monotone_change_of_scale_changes_nothing() {
        let logits: Vec<f64> = (0..500)
            .map(|i| (f64::from(i) * 0.37).sin() * 6.0 - 1.0)
            .collect();
        let q = |scores: &[f64]| {
            let t = ScoreTable::fit(scores.iter().copied());
            scores.iter().map(|&s| t.quantile(s)).collect::<Vec<_>>()
        };
        let base = q(&logits);
        let sigmoid = |x: f64| 1.0 / (1.0 + (-x).exp());
        for f in [
            &(|x: f64| 3.0 * x + 20.0) as &dyn Fn(f64) -> f64,
            &|x| sigmoid(x),
            &|x| sigmoid(x).powf(3.0),
        ] {
            let t: Vec<f64> = logits.iter().map(|&x| f(x)).collect();
            assert_eq!(q(&t), base);
        }
        assert!(base.iter().all(|&v| v > 0.0 && v < 1.0));
    }

    #[test]
    fn quantiles_order_scores() {
        let t = ScoreTable::fit([3.0, 1.0, 2.0, 2.0, f64::NAN]);
        assert_eq!(t.len(), 4);
        assert!(t.quantile(1.0) < t.quantile(2.0) && t.quantile(2.0) < t.quantile(3.0));
        assert_eq!(t.quantile(2.0), 0.5);
        assert_eq!(t.quantile(100.0), 0.9);
        assert_eq!(t.quantile(-100.0), 0.1);
        assert_eq!(ScoreTable::default().quantile(7.0), 0.5);
        assert!(t.quantile(f64::NAN).is_nan());
    }
}
