//! Cooperative tracking (docs/algorithm.md §12; issue 15): the tracks another site reports,
//! brought into this tracker's world frame by the caller (the tracker node does it through the
//! shared map frame), as a third source of evidence after the two association stages.
//!
//! Per remote site, in the order the sites are given: each remote track is predicted over its
//! latency (constant velocity), then matched one-to-one to this tracker's tracks of its class by
//! ground distance within a gate (greedy, nearest first). A match with a track that this frame's
//! own sensors updated is not used; a match with a track that they did not update is a Kalman
//! update with the remote box as a weak measurement (its noise grows with the latency); a
//! remote track without a match starts a track (`source: remote`). Before that, every remote
//! box is compared with the nearest track of its class that our sensors updated in this frame
//! (within `trust_radius_m`): farther than `disagree_m` is a disagreement. A site is used once
//! it has been compared half a window's times, and ignored while most of its recent
//! comparisons disagree — a wrong pose or a clock off — until they agree again (it is still
//! compared meanwhile).

use crate::tracking::association::{Affinity, greedy};
use crate::tracking::detection::ClassId;
use crate::tracking::geometry::Box3D;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One track of another site, in this tracker's world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemoteTrack {
    /// The reporting site, as an index the caller keeps stable (trust is kept per index).
    pub site: usize,
    pub id: u64,
    pub class: ClassId,
    /// The box at the remote capture time, world frame.
    pub bbox: Box3D,
    /// m/s, world frame.
    pub velocity: [f64; 3],
    pub score: f64,
    /// This frame's time minus the remote capture time, s: the latency it is predicted over.
    pub age_s: f64,
    /// The remote filter's own standard deviation of the ground position (m; the root mean
    /// square of its x and y ones), when the site sends it (`position_sigma`).
    pub sigma_m: Option<f64>,
}

impl RemoteTrack {
    /// The box moved over its latency at its velocity.
    pub fn predicted(&self) -> Box3D {
        let mut b = self.bbox;
        for (c, v) in b.center.iter_mut().zip(self.velocity) {
            *c += v * self.age_s;
        }
        b
    }
}

/// A track's ground-position σ from its x, y, z ones (m): the root mean square of x and y,
/// which a turn between two sites' worlds does not change.
pub fn ground_sigma(position_sigma: [f64; 3]) -> f64 {
    (0.5 * (position_sigma[0].powi(2) + position_sigma[1].powi(2))).sqrt()
}

/// A remote track's own position σ is taken up to this (m): beyond, it carries no position.
const MAX_OWN_SIGMA_M: f64 = 100.0;

/// `[tracker.remote]`: how remote tracks are used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteParams {
    /// Association gate: ground distance between the predicted remote box and a track, m.
    pub gate_m: f64,
    /// Position standard deviation of a remote box as a measurement, m, at no latency …
    pub sigma_m: f64,
    /// … growing by this much per second of latency.
    pub sigma_per_s: f64,
    /// Remote tracks older than this (s) are not used; nor those more than this in the future.
    pub max_age_s: f64,
    /// Whether a remote track without a local counterpart starts a track.
    pub birth: bool,
    /// Whether a remote track's own position uncertainty (its `sigma_m`, from the site's
    /// filter) adds to its measurement noise: σ = √(sigma_m² + own²) + sigma_per_s · latency.
    pub own_sigma: bool,
    /// A remote track farther than this (m) from the nearest track of its class that our own
    /// sensors updated in this frame disagrees with it …
    pub disagree_m: f64,
    /// … when that track lies within this radius (m); farther, there is nothing to compare
    /// with. A site whose pose is off by more than this is not detected.
    pub trust_radius_m: f64,
    /// Comparisons remembered per site.
    pub trust_window: usize,
    /// A site is used once it has half a window of comparisons, and ignored while more than
    /// this share of its remembered comparisons disagree.
    pub max_disagreement: f64,
}

impl Default for RemoteParams {
    fn default() -> Self {
        Self {
            gate_m: 4.0,
            sigma_m: 0.85,
            sigma_per_s: 2.0,
            max_age_s: 0.5,
            birth: true,
            own_sigma: true,
            disagree_m: 1.5,
            trust_radius_m: 10.0,
            trust_window: 20,
            max_disagreement: 0.8,
        }
    }
}

impl RemoteParams {
    /// The measurement noise (`x, y, z, θ, l, w, h` variances) of a remote track: the
    /// position's is `sigma_m`, with the track's own uncertainty (`own_sigma`) added in
    /// quadrature, growing with the latency; the yaw's and the size's are a box's.
    pub fn noise(&self, r: &RemoteTrack) -> [f64; 7] {
        let own = match r.sigma_m {
            Some(s) if self.own_sigma && s.is_finite() => s.min(MAX_OWN_SIGMA_M),
            _ => 0.0,
        };
        let pos = (self.sigma_m.hypot(own) + self.sigma_per_s * r.age_s.abs()).powi(2);
        [pos, pos, pos, 0.1, 0.25, 0.25, 0.25]
    }

    /// Numbers finite and positive where they must be; `Err` names the setting.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        for (name, v) in [
            ("gate_m", self.gate_m),
            ("sigma_m", self.sigma_m),
            ("max_age_s", self.max_age_s),
            ("disagree_m", self.disagree_m),
            ("trust_radius_m", self.trust_radius_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((name, format!("must be positive and finite, is {v}")));
            }
        }
        if !(self.sigma_per_s.is_finite() && self.sigma_per_s >= 0.0) {
            return Err(("sigma_per_s", "must be finite and not negative".into()));
        }
        if self.trust_window == 0 {
            return Err(("trust_window", "must be at least 1".into()));
        }
        if !(0.0..=1.0).contains(&self.max_disagreement) {
            return Err(("max_disagreement", "must be in [0, 1]".into()));
        }
        Ok(())
    }
}

/// How one remote site's tracks compare with this tracker's own sensors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SiteTrust {
    /// The latest comparisons, `true` = disagreed.
    recent: VecDeque<bool>,
    /// Its tracks are not used: they disagree too often.
    pub ignored: bool,
    /// It has been compared often enough (half a window) to be used.
    pub vetted: bool,
    pub compared: u64,
    pub disagreed: u64,
    /// Times it came to be ignored.
    pub times_ignored: u64,
}

impl SiteTrust {
    /// Records one comparison and decides whether the site is ignored.
    pub fn record(&mut self, disagreed: bool, p: &RemoteParams) {
        self.compared += 1;
        self.disagreed += u64::from(disagreed);
        self.recent.push_back(disagreed);
        while self.recent.len() > p.trust_window {
            self.recent.pop_front();
        }
        let n = self.recent.len();
        let bad = self.recent.iter().filter(|d| **d).count();
        self.vetted |= 2 * n >= p.trust_window;
        let ignored = self.vetted && bad as f64 > p.max_disagreement * n as f64;
        self.times_ignored += u64::from(ignored && !self.ignored);
        self.ignored = ignored;
    }

    /// Its tracks may update and start tracks: vetted and not ignored.
    pub fn usable(&self) -> bool {
        self.vetted && !self.ignored
    }
}

/// For each remote box, the distance to the nearest of `ours` of its class within `radius`
/// (`None`: none that near). `ours[k]` is `(class, centre x, y)`.
pub fn nearest_within(
    remote: &[(ClassId, [f64; 2])],
    ours: &[(ClassId, [f64; 2])],
    radius: f64,
) -> Vec<Option<f64>> {
    (remote.iter())
        .map(|(rc, rp)| {
            (ours.iter())
                .filter(|(c, _)| c == rc)
                .map(|(_, p)| (rp[0] - p[0]).hypot(rp[1] - p[1]))
                .filter(|d| *d <= radius)
                .min_by(f64::total_cmp)
        })
        .collect()
}

/// Greedy one-to-one matching of remote boxes to tracks by ground distance within `gate`,
/// nearest first (ties: lower remote, then lower track index): `(remote, track)` pairs.
/// `tracks[k]` is `(class, centre x, y)`.
pub fn match_nearest(
    remote: &[(ClassId, [f64; 2])],
    tracks: &[(ClassId, [f64; 2])],
    gate: f64,
) -> Vec<(usize, usize)> {
    // The greedy matching of the association stages, on negated distances.
    let a = Affinity::build(remote.len(), tracks.len(), |i, k| {
        let ((rc, rp), (tc, tp)) = (remote[i], tracks[k]);
        let d = (rp[0] - tp[0]).hypot(rp[1] - tp[1]);
        (rc == tc && d <= gate).then_some(-d)
    });
    greedy(&a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_remote_box_is_predicted_over_its_latency() {
        let r = RemoteTrack {
            site: 0,
            id: 7,
            class: ClassId::from_index(0),
            bbox: Box3D::new([10.0, 0.0, 0.0], [4.0, 1.8, 1.5], 0.0),
            velocity: [10.0, -2.0, 0.0],
            score: 1.0,
            age_s: 0.3,
            sigma_m: None,
        };
        let p = r.predicted();
        assert!((p.center[0] - 13.0).abs() < 1e-12 && (p.center[1] + 0.6).abs() < 1e-12);
        let p = RemoteParams::default();
        let n = p.noise(&r);
        assert!((n[0] - (p.sigma_m + 0.3 * p.sigma_per_s).powi(2)).abs() < 1e-12);
        // Its own uncertainty adds in quadrature, unless `own_sigma` is off.
        let unsure = RemoteTrack {
            sigma_m: Some(2.0),
            ..r
        };
        let n = p.noise(&unsure);
        let want = ((p.sigma_m.powi(2) + 4.0).sqrt() + 0.3 * p.sigma_per_s).powi(2);
        assert!((n[0] - want).abs() < 1e-12, "{n:?}");
        let off = RemoteParams {
            own_sigma: false,
            ..p
        };
        assert_eq!(off.noise(&unsure), off.noise(&r));
    }

    #[test]
    fn nearest_first_one_to_one_within_the_gate_and_the_class() {
        let (car, ped) = (ClassId::from_index(0), ClassId::from_index(1));
        let remote = [(car, [0.0, 0.0]), (car, [1.0, 0.0]), (ped, [5.0, 0.0])];
        let tracks = [(car, [0.9, 0.0]), (car, [-0.5, 0.0]), (car, [5.0, 0.0])];
        let m = match_nearest(&remote, &tracks, 2.0);
        // remote 1 takes track 0 (0.1 m), remote 0 takes track 1 (0.5 m); the pedestrian does
        // not take the car at 0 m.
        assert_eq!(m, vec![(1, 0), (0, 1)]);
    }

    #[test]
    fn a_site_that_keeps_disagreeing_is_ignored_until_it_agrees_again() {
        let p = RemoteParams {
            trust_window: 10,
            max_disagreement: 0.5,
            ..RemoteParams::default()
        };
        let mut t = SiteTrust::default();
        for _ in 0..4 {
            t.record(true, &p);
        }
        assert!(
            !t.ignored && !t.usable(),
            "fewer than half a window of comparisons"
        );
        t.record(true, &p);
        assert!(t.ignored && !t.usable());
        for _ in 0..4 {
            t.record(false, &p);
        }
        assert!(t.ignored, "5 of 9 disagree");
        t.record(false, &p);
        assert!(
            !t.ignored && t.usable(),
            "5 of 10 disagree: not more than half"
        );
        assert_eq!((t.compared, t.disagreed, t.times_ignored), (10, 5, 1));
        assert!(RemoteParams::default().check().is_ok());
        let bad = RemoteParams {
            gate_m: f64::NAN,
            ..RemoteParams::default()
        };
        assert_eq!(bad.check().map_err(|e| e.0), Err("gate_m"));
    }
}
