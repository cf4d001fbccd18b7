//! Detectors score on different scales (issue 10): with `score_calibration = "fit"` or
//! `"fit_logit"` (the default configuration's) the tracker's output does not depend on the
//! scale at all. The PointRCNN detections with their
//! scores mapped to sigmoid probabilities, by `3s + 20` and to a power of the sigmoid give the
//! same tracks, boxes and reported scores as the logits; with the detector's own scale
//! (`none`), the same changes give other tracks.

mod common;

use common::scales::{transforms, write_rescored};
use eagermot::dataset::kitti::{Sources, load_sequence, track_sequence};
use eagermot::tracking::config::{ScoreCalibration, TrackerConfig};
use eagermot::tracking::tracker::TrackReport;

const SEQS: [&str; 2] = ["0006", "0013"];

fn run(src: &Sources, cfg: &TrackerConfig) -> Vec<Vec<Vec<TrackReport>>> {
    SEQS.iter()
        .map(|s| track_sequence(&load_sequence(src, s, cfg).unwrap(), cfg).frames)
        .collect()
}

fn config(calibration: ScoreCalibration) -> TrackerConfig {
    let mut cfg = TrackerConfig::kitti_reference();
    cfg.tracker.score_calibration = calibration;
    cfg
}

#[test]
fn a_fitted_calibration_makes_the_output_independent_of_the_score_scale() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let original = Sources::kitti(&data);
    let (fit, none) = (
        config(ScoreCalibration::Fit),
        config(ScoreCalibration::None),
    );
    // The default configuration itself (fit_logit 3 / 2, thresholds on that scale).
    let logit = TrackerConfig::kitti();
    assert_eq!(logit.tracker.score_calibration, ScoreCalibration::FitLogit);
    let base_fit = run(&original, &fit);
    let base_none = run(&original, &none);
    let base_logit = run(&original, &logit);
    let reports: usize = base_fit.iter().flatten().map(Vec::len).sum();
    assert!(reports > 1000, "{reports} reported track frames");
    for (k, (name, f)) in transforms().into_iter().enumerate() {
        let dir = common::temp_dir(&format!("scales-{k}"));
        let lines = write_rescored(&original.det3d, &dir, f);
        assert!(lines > 10_000, "{name}: {lines} lines");
        let src = Sources {
            det3d: dir.clone(),
            ..original.clone()
        };
        assert!(
            run(&src, &fit) == base_fit,
            "{name}: the fitted calibration gives other tracks"
        );
        assert!(
            run(&src, &logit) == base_logit,
            "{name}: the fitted logistic calibration gives other tracks"
        );
        // On the detector's own scale the logit threshold det_score = 0 keeps every
        // probability and every 3s + 20, and the scores differ: other output.
        assert!(
            run(&src, &none) != base_none,
            "{name}: score_calibration = none ignores the scale?"
        );
    }
}

fn logit_config(center: f64, spread: f64) -> TrackerConfig {
    let mut cfg = config(ScoreCalibration::FitLogit);
    cfg.tracker.fit_center = center;
    cfg.tracker.fit_spread = spread;
    cfg
}

#[test]
fn the_logistic_scale_is_the_quantiles_centred_and_spread_as_configured() {
    let sim = eagermot::dataset::sim::Sim::from_preset("urban-intersection", None, 5).unwrap();
    let ds = sim.dataset(30);
    let scores = |cfg: &TrackerConfig| -> Vec<f64> {
        ds.inputs(cfg)
            .iter()
            .flat_map(|f| f.dets3d.iter().map(|d| d.score).collect::<Vec<_>>())
            .collect()
    };
    let q = scores(&config(ScoreCalibration::Fit));
    let unit = scores(&logit_config(0.0, 1.0));
    let moved = scores(&logit_config(3.0, 2.0));
    assert!(q.len() > 100 && q.len() == unit.len() && q.len() == moved.len());
    for ((&q, &u), &m) in q.iter().zip(&unit).zip(&moved) {
        assert!((u - (q / (1.0 - q)).ln()).abs() < 1e-12);
        assert!((m - (3.0 + 2.0 * u)).abs() < 1e-12);
    }
    // Negative and positive scores both occur: the scale is not (0, 1).
    assert!(unit.iter().any(|&s| s < -1.0) && unit.iter().any(|&s| s > 1.0));
    // The settings are checked.
    let text = eagermot::tracking::config::KITTI_REFERENCE_TOML.replace(
        "score_calibration = \"none\"",
        "score_calibration = \"fit_logit\"\nfit_spread = 0.0",
    );
    let err = TrackerConfig::from_toml(&text).unwrap_err().to_string();
    assert!(err.contains("tracker.fit_spread"), "{err}");
}

#[test]
fn simulated_scenes_are_calibrated_on_their_own_detections() {
    let sim = eagermot::dataset::sim::Sim::from_preset("urban-intersection", None, 5).unwrap();
    let ds = sim.dataset(30);
    let (fit, none) = (
        config(ScoreCalibration::Fit),
        config(ScoreCalibration::None),
    );
    let (a, b) = (ds.inputs(&fit), ds.inputs(&none));
    let scores = |f: &[eagermot::tracking::tracker::FrameInput]| -> Vec<f64> {
        f.iter()
            .flat_map(|f| {
                let d3 = f.dets3d.iter().map(|d| d.score);
                d3.chain(f.dets2d.iter().flatten().map(|d| d.score))
            })
            .collect()
    };
    let (sa, sb) = (scores(&a), scores(&b));
    assert!(sa.len() > 100 && sa.len() == sb.len());
    assert!(sa.iter().all(|&s| s > 0.0 && s < 1.0));
    assert_ne!(sa, sb);
    // Only the scores change, and their order within a class and kind is kept.
    let first = |f: &[eagermot::tracking::tracker::FrameInput]| f[0].dets3d.clone();
    for (x, y) in first(&a).iter().zip(first(&b).iter()) {
        assert_eq!((x.bbox, x.class), (y.bbox, y.class));
    }
}
