//! Track confidence (docs/algorithm.md §6.1): a track's score that rises with its 3D hits and
//! decays while it goes without one, instead of the latest detection's score.
//!
//! Detection scores are read as probabilities through the configured calibration (a quantile
//! `q`, or `fit_center + fit_spread · logit(q)` turned back into `q`). A track's confidence `p`
//! starts at its first detection's `q`; a 3D hit with `q` makes it `1 − (1 − p)(1 − q)` (the
//! track is false only if every detection of it was), a frame without a 3D hit makes it
//! `decay · p`. The reported score is `p` on the detections' own scale again, so thresholds and
//! the score rule apply to it unchanged.
//!
//! `p` is kept as `m = ln(1 − p)`: a long track's `p` is within an ulp of 1 long before its
//! logit stops growing, and `m` keeps telling such tracks apart.

use crate::tracking::config::{ScoreCalibration, ScoreModel, TrackerParams};

/// The smallest and largest probability a score is read as: scores on a quantile scale are
/// strictly inside (0, 1), these bounds only guard against a score at the scale's ends.
const P_MIN: f64 = 1e-12;
const P_MAX: f64 = 1.0 - 1e-12;

/// A track's confidence as `ln(1 − p)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Confidence {
    ln_miss: f64,
}

impl Confidence {
    /// A new track's confidence: its first detection's probability.
    pub fn born(p: f64) -> Self {
        Self {
            ln_miss: (-clamp(p)).ln_1p(),
        }
    }

    /// A 3D hit with probability `p`: `1 − (1 − conf)(1 − p)^gain`.
    pub fn hit(&mut self, p: f64, gain: f64) {
        self.ln_miss += gain * (-clamp(p)).ln_1p();
    }

    /// A frame without a 3D hit: `decay · conf`.
    pub fn decay(&mut self, decay: f64) {
        let p = -self.ln_miss.exp_m1();
        self.ln_miss = (-clamp(decay * p)).ln_1p();
    }

    /// The confidence's log-odds, `ln p − ln(1 − p)`.
    pub fn logit(&self) -> f64 {
        (-self.ln_miss.exp_m1()).ln() - self.ln_miss
    }
}

fn clamp(p: f64) -> f64 {
    p.clamp(P_MIN, P_MAX)
}

/// The probability a detection score stands for under the calibration: `q` itself (`fit`),
/// `q` recovered from `fit_center + fit_spread · logit(q)` (`fit_logit`); `None` for `none`,
/// whose scale the tracker does not know (the configuration check refuses that pairing).
pub fn probability(t: &TrackerParams, score: f64) -> Option<f64> {
    match t.score_calibration {
        ScoreCalibration::None => None,
        ScoreCalibration::Fit => Some(score),
        ScoreCalibration::FitLogit => {
            let z = (score - t.fit_center) / t.fit_spread;
            Some(1.0 / (1.0 + (-z).exp()))
        }
    }
}

/// The probability a 3D detection's score gives the track's confidence, when the tracker
/// keeps confidences (`score_model = "confidence"`); `None` otherwise, at no cost.
pub fn kept_probability(t: &TrackerParams, score: f64) -> Option<f64> {
    if t.score_model == ScoreModel::Confidence {
        probability(t, score)
    } else {
        None
    }
}

/// A confidence's log-odds as a score on the calibration's scale (`fit`: the probability,
/// `fit_logit`: `fit_center + fit_spread · logit`).
pub fn score(t: &TrackerParams, c: &Confidence) -> f64 {
    let logit = c.logit();
    match t.score_calibration {
        ScoreCalibration::FitLogit => t.fit_center + t.fit_spread * logit,
        _ => 1.0 / (1.0 + (-logit).exp()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_raise_and_misses_lower_the_confidence() {
        let mut c = Confidence::born(0.5);
        assert!((c.logit() - 0.0).abs() < 1e-12);
        c.hit(0.5, 1.0);
        // 1 − 0.5·0.5 = 0.75
        assert!((c.logit() - 3f64.ln()).abs() < 1e-12);
        c.decay(0.8);
        // 0.8·0.75 = 0.6
        assert!((c.logit() - 1.5f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn long_tracks_keep_rising_past_the_last_ulp() {
        let mut c = Confidence::born(0.9);
        let mut last = c.logit();
        for _ in 0..200 {
            c.hit(0.9, 1.0);
            let l = c.logit();
            assert!(l > last && l.is_finite(), "{l} after {last}");
            last = l;
        }
        // p = 1 − 0.1²⁰¹: its log-odds are 201·ln 10.
        assert!((last - 201.0 * 10f64.ln()).abs() < 1e-9);
    }

    #[test]
    fn scores_round_trip_through_the_calibration() {
        let mut t = crate::tracking::config::TrackerConfig::kitti().tracker;
        t.score_calibration = ScoreCalibration::FitLogit;
        for s in [-5.0, 0.0, 3.0, 7.5] {
            let p = probability(&t, s).unwrap();
            let back = score(&t, &Confidence::born(p));
            assert!((back - s).abs() < 1e-9, "{s} → {p} → {back}");
        }
        t.score_calibration = ScoreCalibration::Fit;
        let back = score(&t, &Confidence::born(0.25));
        assert!((back - 0.25).abs() < 1e-12);
        t.score_calibration = ScoreCalibration::None;
        assert_eq!(probability(&t, 0.3), None);
    }
}
