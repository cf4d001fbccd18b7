//! Tracker configuration: one TOML file per dataset or deployment, per-class values keyed by
//! class name (`[classes.car] fusion_iou = 0.01`). Checked at load time; an error names the
//! field. Every field is documented in `config/kitti.toml`.

use crate::error::{ConfigError, Result};
use crate::tracking::detection::ClassId;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The first association stage's affinity between a track's predicted box and a detection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FirstStageMetric {
    /// `‖ρ_i − ρ_j‖ · (2 − cos Δθ)`, accept when ≤ `first_stage_threshold`.
    ScaledDistance,
    /// 3D IoU, accept when ≥ `first_stage_threshold`. Written `iou_3d` (as the config files
    /// document it); `iou3d` is accepted too.
    #[serde(rename = "iou_3d", alias = "iou3d")]
    Iou3d,
    /// Distance between the centres on the ground plane, accept when ≤ `first_stage_threshold`.
    GroundDistance,
}

/// How pairs are matched in fusion and both association stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Matching {
    /// Best pairs first (the reference).
    Greedy,
    /// Optimal assignment over the admissible pairs.
    Hungarian,
}

/// Which score a reported track gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoreRule {
    /// The reference implementation's rule: `s` while `time_since_2d_update < Age_2d`, else
    /// `s / (2 · (time_since_2d_update + 1 − Age_2d))`. Only confirmed tracks are reported.
    Reference,
    /// The paper's text: unconfirmed tracks are reported too, with half the score.
    HalveUnconfirmed,
}

/// Which score a track carries (docs/algorithm.md §6.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoreModel {
    /// The latest 3D detection's score (the reference implementation).
    Latest,
    /// A confidence that rises with every 3D hit and decays by `confidence_decay` in each frame
    /// without one (`src/tracking/confidence.rs`); needs a `score_calibration` other than
    /// `none`.
    Confidence,
}

fn default_score_model() -> ScoreModel {
    ScoreModel::Latest
}

fn default_confidence_decay() -> f64 {
    0.9
}

/// How the tracker reads detection scores (docs/algorithm.md §0.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoreCalibration {
    /// Scores as the detector gives them (the reference implementation).
    None,
    /// Each score becomes its quantile among the scores the same detector gave the same class
    /// (fitted by the dataset adapter on the detector's output), in (0, 1), whatever the
    /// detector's scale; `det_score`, `seg_score` and the reported scores are on this scale.
    Fit,
    /// As `fit`, the quantile q then put on a logistic scale of the configuration's choosing,
    /// `fit_center + fit_spread · ln(q / (1 − q))`: a detector-independent scale shaped like a
    /// detector's logits, on which the score rule's halving and the thresholds act as they do
    /// on logits.
    FitLogit,
}

impl ScoreCalibration {
    /// True when scores are replaced by a fitted calibration.
    pub fn fits(self) -> bool {
        self != ScoreCalibration::None
    }
}

fn default_calibration() -> ScoreCalibration {
    ScoreCalibration::None
}

/// What happens to the other cameras' 2D detections when a 3D detection matched in several
/// cameras keeps the camera where its projection is largest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MultiCameraFusion {
    /// They go back to the 2D-only pool (ours).
    ReturnToPool,
    /// They are dropped (the reference).
    Drop,
}

/// Parameters of one class (docs/algorithm.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassParams {
    /// A 3D detection is kept if `score > det_score`.
    pub det_score: f64,
    /// A 3D detection that fusion pairs with a 2D box is kept if `score > fused_det_score`
    /// (≤ `det_score`; default: `det_score`, the reference's single filter). Both detectors
    /// seeing a box is evidence of its own, so a weaker 3D score may pass — and a detector whose
    /// output is already thresholded loses fewer real boxes to a quantile threshold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fused_det_score: Option<f64>,
    /// A 2D detection is kept if `score > seg_score`.
    pub seg_score: f64,
    /// θ_fusion: a projected 3D box and a 2D box are fused when IoU ≥ this.
    pub fusion_iou: f64,
    /// θ_3d: first-stage acceptance (a distance upper bound, or an IoU lower bound).
    pub first_stage_threshold: f64,
    /// θ_2d: second-stage acceptance, IoU ≥ this.
    pub second_stage_iou: f64,
    /// Age_max: a track dies when `time_since_update ≥ max_age`.
    pub max_age: u32,
    /// min_hits: a track is confirmed when `hits ≥ min_hits`.
    pub min_hits: u32,
    /// Age_2d: the score is not decayed while `time_since_2d_update < max_age_2d`.
    pub max_age_2d: u32,
    /// Whether the reported score decays with `time_since_2d_update` (the reference's rule).
    /// Off for a class that no 2D detector reports (its tracks would all decay with age);
    /// always off when the 2D detections are not used.
    #[serde(default = "default_true")]
    pub score_decay_2d: bool,
    /// Also report a confirmed track that has gone unmatched for at most this many frames, at
    /// its predicted box (AB3DMOT reports such "coasting" tracks for Age_max − 1 frames). 0, the
    /// default, is the reference's rule: only tracks matched in the frame are reported.
    #[serde(default)]
    pub report_coasting: u32,
    /// When a track is confirmed, also report the frames before, since its birth, in which it
    /// was matched but not yet confirmed (default false: the reference reports from
    /// confirmation on). Offline runs write them into those frames' results; the networked
    /// tracker publishes them late (`TrackFrame::late`; see
    /// [`Tracker::take_backfill`](crate::tracking::tracker::Tracker::take_backfill)).
    #[serde(default)]
    pub backfill: bool,
    /// Added to the score a 3D detection gives its track when it is fused with a 2D box in
    /// that frame (default 0: the reference's rule). In the units of the tracker's scores: with
    /// a fitted `score_calibration`, the calibrated scale (`fit_spread` per logit of the
    /// quantile), the same for any detector.
    #[serde(default)]
    pub fused_bonus: f64,
    /// This class's Kalman numbers where they differ from `[kalman]` (default: none).
    #[serde(default, skip_serializing_if = "KalmanOverride::is_empty")]
    pub kalman: KalmanOverride,
    /// Image-first tracks of this class (`[classes.NAME.image]`; default: off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageTracks>,
}

/// Image-first tracks (docs/algorithm.md §10): a 2D-only detection that no track claims starts
/// a track whose 3D box is estimated from the image alone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageTracks {
    /// The class's size prior `[l, w, h]`, metres: the depth comes from the box's height and
    /// `h`, the 3D box has this size.
    pub size: [f64; 3],
    /// An image track is confirmed (reported) after this many 2D hits.
    #[serde(default = "default_image_min_hits")]
    pub min_hits: u32,
    /// The monocular depth's standard deviation as a fraction of the depth (the box height's
    /// noise and the spread of the class's heights).
    #[serde(default = "default_depth_sigma")]
    pub depth_sigma: f64,
    /// A box edge's standard deviation as a fraction of the box's height: the noise of the
    /// depth from the ground plane, where the rig gives it (docs/algorithm.md §10).
    #[serde(default = "default_edge_sigma")]
    pub edge_sigma: f64,
    /// No image track is started for an estimate nearer than this, metres from the camera (0:
    /// everywhere; e.g. the LiDAR's range, to start them only where the LiDAR cannot).
    #[serde(default)]
    pub min_depth: f64,
    /// Hand-over across cameras beyond their overlap (docs/algorithm.md §10): an image track
    /// leaving its camera's view is continued by a 2D-only box of another camera whose
    /// monocular estimate lies within this many standard deviations of the track's predicted
    /// place on the ground (0, the default: off; neutral on the simulator's train seeds,
    /// docs/results.md).
    #[serde(default)]
    pub handover_sigmas: f64,
}

fn default_image_min_hits() -> u32 {
    3
}

fn default_depth_sigma() -> f64 {
    0.1
}

fn default_edge_sigma() -> f64 {
    0.05
}

/// The settings of class `name` checked, its image settings included (its Kalman numbers are
/// checked merged with `[kalman]`, by the caller); the error names the field.
fn check_class(name: &str, c: &ClassParams) -> std::result::Result<(), ConfigError> {
    for (field, v) in [
        ("det_score", c.det_score),
        ("seg_score", c.seg_score),
        ("fusion_iou", c.fusion_iou),
        ("first_stage_threshold", c.first_stage_threshold),
        ("second_stage_iou", c.second_stage_iou),
        ("fused_bonus", c.fused_bonus),
    ] {
        if !v.is_finite() {
            return Err(ConfigError::invalid(
                format!("classes.{name}.{field}"),
                "must be finite",
            ));
        }
    }
    for (field, v) in [
        ("fusion_iou", c.fusion_iou),
        ("second_stage_iou", c.second_stage_iou),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(ConfigError::invalid(
                format!("classes.{name}.{field}"),
                format!("is an IoU in [0, 1], is {v}"),
            ));
        }
    }
    if c.first_stage_threshold < 0.0 {
        return Err(ConfigError::invalid(
            format!("classes.{name}.first_stage_threshold"),
            "must be ≥ 0",
        ));
    }
    if c.report_coasting >= c.max_age {
        return Err(ConfigError::invalid(
            format!("classes.{name}.report_coasting"),
            format!(
                "must be < max_age (a track unmatched for max_age frames is dead), is {}",
                c.report_coasting
            ),
        ));
    }
    if c.max_age == 0 {
        return Err(ConfigError::invalid(
            format!("classes.{name}.max_age"),
            "must be ≥ 1",
        ));
    }
    if let Some(f) = c.fused_det_score
        && !(f.is_finite() && f <= c.det_score)
    {
        return Err(ConfigError::invalid(
            format!("classes.{name}.fused_det_score"),
            format!(
                "must be a finite number ≤ det_score ({}), is {f}",
                c.det_score
            ),
        ));
    }
    if let Some(i) = &c.image {
        check_image(name, i)?;
    }
    Ok(())
}

/// The image settings of class `name` checked; the error names the field.
fn check_image(name: &str, i: &ImageTracks) -> std::result::Result<(), ConfigError> {
    let at = |f: &str| format!("classes.{name}.image.{f}");
    if !i.size.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(ConfigError::invalid(
            at("size"),
            format!("must be three positive lengths [l, w, h], is {:?}", i.size),
        ));
    }
    for (field, v) in [("depth_sigma", i.depth_sigma), ("edge_sigma", i.edge_sigma)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ConfigError::invalid(
                at(field),
                format!("must be a positive fraction, is {v}"),
            ));
        }
    }
    if !(i.min_depth.is_finite() && i.min_depth >= 0.0) {
        return Err(ConfigError::invalid(
            at("min_depth"),
            format!("must be ≥ 0 metres, is {}", i.min_depth),
        ));
    }
    if !(i.handover_sigmas.is_finite() && i.handover_sigmas >= 0.0) {
        return Err(ConfigError::invalid(
            at("handover_sigmas"),
            format!("must be ≥ 0 standard deviations, is {}", i.handover_sigmas),
        ));
    }
    if i.min_hits == 0 {
        return Err(ConfigError::invalid(at("min_hits"), "must be ≥ 1"));
    }
    Ok(())
}

/// Per-class replacements of `[kalman]` values (`[classes.NAME.kalman]`); a missing key keeps
/// the `[kalman]` value.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KalmanOverride {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p0_state: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p0_velocity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_state: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_velocity: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<f64>,
}

impl KalmanOverride {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `base` with this override's values put in.
    pub fn over(&self, base: &KalmanParams) -> KalmanParams {
        KalmanParams {
            p0_state: self.p0_state.unwrap_or(base.p0_state),
            p0_velocity: self.p0_velocity.unwrap_or(base.p0_velocity),
            q_state: self.q_state.unwrap_or(base.q_state),
            q_velocity: self.q_velocity.unwrap_or(base.q_velocity),
            r: self.r.unwrap_or(base.r),
            detection_velocity_sigma: base.detection_velocity_sigma,
        }
    }
}

/// Constant-velocity Kalman filter numbers, at the nominal frame period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KalmanParams {
    /// Initial variance of x y z θ l w h.
    pub p0_state: f64,
    /// Initial variance of the velocity, in (m / frame)².
    pub p0_velocity: f64,
    /// Process noise of x y z θ l w h per frame.
    pub q_state: f64,
    /// Process noise of the velocity per frame, in (m / frame)².
    pub q_velocity: f64,
    /// Measurement noise of x y z θ l w h.
    pub r: f64,
    /// Where a 3D detection carries a velocity (nuScenes detectors estimate one), a track born
    /// from it starts with that velocity and this standard deviation, m/s, instead of velocity 0
    /// with `p0_velocity`. Absent: detection velocities are not used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_velocity_sigma: Option<f64>,
}

impl Default for KalmanParams {
    fn default() -> Self {
        Self {
            p0_state: 10.0,
            p0_velocity: 10_000.0,
            q_state: 1.0,
            q_velocity: 0.01,
            r: 0.01,
            detection_velocity_sigma: None,
        }
    }
}

fn default_true() -> bool {
    true
}

/// Settings that apply to every class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerParams {
    pub first_stage_metric: FirstStageMetric,
    pub matching: Matching,
    pub score_rule: ScoreRule,
    pub multi_camera_fusion: MultiCameraFusion,
    /// Nominal frame period in seconds (KITTI: 0.1). The Kalman numbers are per this period.
    pub frame_period: f64,
    /// Track in a world frame (ego-motion compensation) when ego poses are given.
    #[serde(default = "default_true")]
    pub ego_motion: bool,
    /// Use the 2D detections at all (false: the paper's "No 2D info" ablation).
    #[serde(default = "default_true")]
    pub use_2d: bool,
    /// `time_since_2d_update` of a track born without a 2D box ("long ago").
    #[serde(default = "default_long_ago")]
    pub long_ago_2d: u32,
    /// How scores are read (default `none`: the detector's own scale).
    #[serde(default = "default_calibration")]
    pub score_calibration: ScoreCalibration,
    /// `fit_logit`: the score of the median detection (default 0).
    #[serde(default)]
    pub fit_center: f64,
    /// `fit_logit`: the scale's spread, > 0 (default 1).
    #[serde(default = "default_spread")]
    pub fit_spread: f64,
    /// Which score a track carries (default `latest`).
    #[serde(default = "default_score_model")]
    pub score_model: ScoreModel,
    /// `confidence`: the factor on a track's confidence in a frame without a 3D hit, in (0, 1]
    /// (default 0.9).
    #[serde(default = "default_confidence_decay")]
    pub confidence_decay: f64,
    /// `confidence`: the weight of a 3D hit, > 0 (default 1).
    #[serde(default = "default_spread")]
    pub confidence_gain: f64,
    /// How other sites' tracks are used, where the caller gives any (docs/algorithm.md §12).
    #[serde(default)]
    pub remote: crate::tracking::remote::RemoteParams,
}

fn default_spread() -> f64 {
    1.0
}

impl ClassParams {
    /// The 3D score filter before fusion: the weaker of `det_score` and `fused_det_score`.
    pub fn det_score_before_fusion(&self) -> f64 {
        self.fused_det_score
            .unwrap_or(self.det_score)
            .min(self.det_score)
    }
}

impl TrackerParams {
    /// The score a detection of quantile `q` gets under the configured calibration.
    pub fn calibrated(&self, q: f64) -> f64 {
        match self.score_calibration {
            ScoreCalibration::FitLogit => self.fit_center + self.fit_spread * (q / (1.0 - q)).ln(),
            _ => q,
        }
    }
}

fn default_long_ago() -> u32 {
    10
}

/// Every Kalman number positive and finite; `at` names the section in the error.
fn check_kalman(at: &str, k: &KalmanParams) -> std::result::Result<(), ConfigError> {
    for (name, v) in [
        ("p0_state", k.p0_state),
        ("p0_velocity", k.p0_velocity),
        ("q_state", k.q_state),
        ("q_velocity", k.q_velocity),
        ("r", k.r),
        (
            "detection_velocity_sigma",
            k.detection_velocity_sigma.unwrap_or(1.0),
        ),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ConfigError::invalid(
                format!("{at}.{name}"),
                format!("must be positive and finite, is {v}"),
            ));
        }
    }
    Ok(())
}

/// The whole tracker configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerConfig {
    pub tracker: TrackerParams,
    #[serde(default)]
    pub kalman: KalmanParams,
    /// Per-class parameters, keyed by class name. The class index used inside the tracker is
    /// the position in this (sorted) map.
    pub classes: BTreeMap<String, ClassParams>,
}

/// config/kitti.toml, the default configuration, as shipped.
pub const KITTI_TOML: &str = include_str!("../../config/kitti.toml");
/// config/kitti-reference.toml, the reference implementation's values, as shipped.
pub const KITTI_REFERENCE_TOML: &str = include_str!("../../config/kitti-reference.toml");

impl TrackerConfig {
    /// Reads and checks a TOML file.
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::error::read_config(path, Self::from_toml)
    }

    /// Parses and checks TOML text; the error names the field.
    pub fn from_toml(text: &str) -> std::result::Result<Self, ConfigError> {
        let cfg: TrackerConfig = toml::from_str(text).map_err(ConfigError::syntax)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The default KITTI parameters (the same as `config/kitti.toml`, chosen on train).
    pub fn kitti() -> Self {
        // The file is embedded so that the default and the shipped file cannot disagree.
        match Self::from_toml(KITTI_TOML) {
            Ok(c) => c,
            Err(e) => panic!("config/kitti.toml shipped with the crate is invalid: {e}"),
        }
    }

    /// The reference implementation's KITTI parameters (`config/kitti-reference.toml`).
    pub fn kitti_reference() -> Self {
        match Self::from_toml(KITTI_REFERENCE_TOML) {
            Ok(c) => c,
            Err(e) => panic!("config/kitti-reference.toml shipped with the crate is invalid: {e}"),
        }
    }

    /// The reference's nuScenes parameters (the same as `config/nuscenes.toml`).
    pub fn nuscenes() -> Self {
        match Self::from_toml(include_str!("../../config/nuscenes.toml")) {
            Ok(c) => c,
            Err(e) => panic!("config/nuscenes.toml shipped with the crate is invalid: {e}"),
        }
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        let t = &self.tracker;
        if !(t.frame_period.is_finite() && t.frame_period > 0.0) {
            return Err(ConfigError::invalid(
                "tracker.frame_period",
                "must be a positive number of seconds",
            ));
        }
        if !t.fit_center.is_finite() {
            return Err(ConfigError::invalid("tracker.fit_center", "must be finite"));
        }
        if !(t.fit_spread.is_finite() && t.fit_spread > 0.0) {
            return Err(ConfigError::invalid(
                "tracker.fit_spread",
                "must be a positive number",
            ));
        }
        if !(t.confidence_decay > 0.0 && t.confidence_decay <= 1.0) {
            return Err(ConfigError::invalid(
                "tracker.confidence_decay",
                format!("must be in (0, 1], is {}", t.confidence_decay),
            ));
        }
        if !(t.confidence_gain.is_finite() && t.confidence_gain > 0.0) {
            return Err(ConfigError::invalid(
                "tracker.confidence_gain",
                format!("must be a positive number, is {}", t.confidence_gain),
            ));
        }
        if let Err((name, why)) = t.remote.check() {
            return Err(ConfigError::invalid(format!("tracker.remote.{name}"), why));
        }
        if t.score_model == ScoreModel::Confidence && !t.score_calibration.fits() {
            return Err(ConfigError::invalid(
                "tracker.score_model",
                "\"confidence\" reads scores as probabilities: it needs score_calibration \"fit\" or \"fit_logit\"",
            ));
        }
        check_kalman("kalman", &self.kalman)?;
        for (name, c) in &self.classes {
            check_kalman(
                &format!("classes.{name}.kalman"),
                &c.kalman.over(&self.kalman),
            )?;
        }
        if self.classes.is_empty() {
            return Err(ConfigError::invalid(
                "classes",
                "must hold at least one class",
            ));
        }
        for (name, c) in &self.classes {
            check_class(name, c)?;
        }
        Ok(())
    }

    /// The class of a name, if configured.
    pub fn class_id(&self, name: &str) -> Option<ClassId> {
        self.classes
            .keys()
            .position(|k| k == name)
            .map(ClassId::from_index)
    }

    /// The configured classes with their names, in [`ClassId`] order.
    pub fn class_ids(&self) -> impl Iterator<Item = (ClassId, &str)> {
        self.classes
            .keys()
            .enumerate()
            .map(|(i, k)| (ClassId::from_index(i), k.as_str()))
    }

    /// Class names in [`ClassId`] order.
    pub fn class_names(&self) -> Vec<String> {
        self.classes.keys().cloned().collect()
    }

    /// Class parameters in index order.
    pub fn class_params(&self) -> Vec<ClassParams> {
        self.classes.values().copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_kitti_config_is_valid() {
        let c = TrackerConfig::kitti_reference();
        assert_eq!(c.class_names(), vec!["car", "cyclist", "pedestrian"]);
        // The default: the same classes, scores through the fitted logistic scale.
        let d = TrackerConfig::kitti();
        assert_eq!(d.class_names(), c.class_names());
        assert_eq!(d.tracker.score_calibration, ScoreCalibration::FitLogit);
        assert_eq!((d.tracker.fit_center, d.tracker.fit_spread), (3.0, 2.0));
        assert_eq!(c.tracker.score_calibration, ScoreCalibration::None);
        let car = c.classes["car"];
        assert_eq!(car.first_stage_threshold, 3.5);
        assert_eq!(c.classes["pedestrian"].seg_score, 0.5);
        assert_eq!(c.classes["pedestrian"].min_hits, 2);
        // Cyclists use the car values, but no 2D score decay (no 2D detector).
        let cyc = c.classes["cyclist"];
        assert_eq!(
            ClassParams {
                score_decay_2d: true,
                ..cyc
            },
            car
        );
        assert!(!cyc.score_decay_2d);
        let tuned =
            TrackerConfig::from_toml(include_str!("../../config/kitti-tuned.toml")).unwrap();
        assert_eq!(tuned.classes["car"].max_age, 5);
    }

    /// `fused_bonus`: 0 unless set; a non-finite one is refused by name.
    #[test]
    fn the_fused_bonus_is_read_and_checked() {
        let c = TrackerConfig::from_toml(KITTI_REFERENCE_TOML).unwrap();
        assert!(c.classes.values().all(|p| p.fused_bonus == 0.0));
        let with = |v: &str| {
            let text = KITTI_REFERENCE_TOML.replacen(
                "[classes.pedestrian]\n",
                &format!("[classes.pedestrian]\nfused_bonus = {v}\n"),
                1,
            );
            assert_ne!(text, KITTI_REFERENCE_TOML);
            TrackerConfig::from_toml(&text)
        };
        assert_eq!(with("4.0").unwrap().classes["pedestrian"].fused_bonus, 4.0);
        let e = with("inf").unwrap_err().to_string();
        assert!(e.contains("classes.pedestrian.fused_bonus"), "{e}");
    }

    /// `[classes.NAME.image]`: its defaults, and each bad value named in the error.
    #[test]
    fn image_track_settings_are_read_and_checked() {
        let with = |body: &str| {
            TrackerConfig::from_toml(&format!(
                "{KITTI_REFERENCE_TOML}\n[classes.car.image]\n{body}"
            ))
        };
        let c = with("size = [4.5, 1.9, 1.6]").unwrap();
        let i = c.classes["car"].image.unwrap();
        assert_eq!(
            (i.min_hits, i.depth_sigma, i.edge_sigma, i.min_depth),
            (3, 0.1, 0.05, 0.0)
        );
        assert_eq!(i.handover_sigmas, 0.0);
        assert!(c.classes["pedestrian"].image.is_none());
        let c = with("size = [4.5, 1.9, 1.6]\nmin_hits = 5\ndepth_sigma = 0.2\nedge_sigma = 0.03\nmin_depth = 40.0\nhandover_sigmas = 3.0")
            .unwrap();
        let i = c.classes["car"].image.unwrap();
        assert_eq!(
            (i.min_hits, i.depth_sigma, i.edge_sigma, i.min_depth),
            (5, 0.2, 0.03, 40.0)
        );
        assert_eq!(i.handover_sigmas, 3.0);
        for (body, field) in [
            ("size = [4.5, 0.0, 1.6]", "size"),
            ("size = [4.5, 1.9, 1.6]\nmin_hits = 0", "min_hits"),
            ("size = [4.5, 1.9, 1.6]\ndepth_sigma = -1.0", "depth_sigma"),
            ("size = [4.5, 1.9, 1.6]\nedge_sigma = nan", "edge_sigma"),
            ("size = [4.5, 1.9, 1.6]\nmin_depth = -3.0", "min_depth"),
            (
                "size = [4.5, 1.9, 1.6]\nhandover_sigmas = -1.0",
                "handover_sigmas",
            ),
            ("min_hits = 3", "size"),
            ("size = [4.5, 1.9, 1.6]\nmin_hit = 3", "min_hit"),
        ] {
            let e = with(body).unwrap_err().to_string();
            assert!(e.contains(field), "{body}: {e}");
        }
    }

    #[test]
    fn first_stage_metric_names_as_documented() {
        for (text, m) in [
            ("scaled_distance", FirstStageMetric::ScaledDistance),
            ("iou_3d", FirstStageMetric::Iou3d),
            ("iou3d", FirstStageMetric::Iou3d),
            ("ground_distance", FirstStageMetric::GroundDistance),
        ] {
            let toml = KITTI_REFERENCE_TOML.replace(
                "first_stage_metric = \"scaled_distance\"",
                &format!("first_stage_metric = \"{text}\""),
            );
            let c = TrackerConfig::from_toml(&toml).unwrap();
            assert_eq!(c.tracker.first_stage_metric, m, "{text}");
        }
    }

    #[test]
    fn errors_name_the_field() {
        let text = KITTI_REFERENCE_TOML.replace("fusion_iou = 0.01", "fusion_iou = 1.5");
        let e = TrackerConfig::from_toml(&text).unwrap_err();
        assert!(
            matches!(&e, ConfigError::Invalid { field, .. } if field.ends_with(".fusion_iou")),
            "{e}"
        );
        let text = KITTI_REFERENCE_TOML.replace("max_age = 3", "max_agee = 3");
        let e = TrackerConfig::from_toml(&text).unwrap_err();
        assert!(
            matches!(&e, ConfigError::Syntax(m) if m.contains("max_agee")),
            "{e}"
        );
    }

    #[test]
    fn the_confidence_model_needs_a_calibration_and_a_decay_in_range() {
        let field = |text: &str| match TrackerConfig::from_toml(text) {
            Err(ConfigError::Invalid { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        // kitti-reference.toml reads scores on the detector's own scale.
        let text = KITTI_REFERENCE_TOML
            .replace("[tracker]\n", "[tracker]\nscore_model = \"confidence\"\n");
        assert_eq!(field(&text), "tracker.score_model");
        let confidence =
            KITTI_TOML.replace("score_model = \"latest\"", "score_model = \"confidence\"");
        let text = confidence.replace("confidence_decay = 0.9", "confidence_decay = 1.5");
        assert_eq!(field(&text), "tracker.confidence_decay");
        let text = confidence.replace("confidence_gain = 1.0", "confidence_gain = 0");
        assert_eq!(field(&text), "tracker.confidence_gain");
        let c = TrackerConfig::from_toml(&confidence).unwrap();
        assert_eq!(c.tracker.score_model, ScoreModel::Confidence);
    }
}
