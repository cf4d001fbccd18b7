//! Accuracy regression test: the tracker on the real KITTI val split (PointRCNN 3D + RRC 2D
//! detections), scored with the project's evaluator (AB3DMOT protocol, 3D IoU 0.25).
//!
//! Floors: AB3DMOT's published numbers with the same detections (car sAMOTA 93.34, MOTA
//! 86.47) for the reference parameters; pedestrian sAMOTA ≥ 80 with the train-tuned ones; the
//! default (config/kitti.toml, chosen on train) a little under what it reached on val when it
//! was chosen (car 95.85 / 91.91 — 96.66 without the protocol's score drift —, pedestrian
//! 83.92 / 78.50 — the 83 —, cyclist 79.62; since the score rule's decay acts on the
//! odds, car 96.22 / 91.86 — 96.54 —, pedestrian 85.08 / 78.49; with fused_det_score car
//! 96.54 / 92.00 — 96.72 —, pedestrian 85.08 / 79.00), and HOTA car ≥ 80,
//! pedestrian ≥ 50 (issue 10's floors). And fusion is the
//! point of the method: the 2D detections must improve car sAMOTA and MOTA over `--no-2d`.
//! A degraded detector (20 % of the boxes dropped, 0.2 m centre noise) must cost the default
//! less than it costs the AB3DMOT-like baseline (config/ab3dmot.toml), class by class, and a
//! detector that thresholds its own output must cost it little.

mod common;

use eagermot::app::offline::kitti::{parse_min_score, track_and_evaluate};
use eagermot::dataset::kitti::{Sources, split};
use eagermot::eval::{Class, Report};
use eagermot::tracking::config::TrackerConfig;

fn run(cfg: &TrackerConfig) -> Option<Report> {
    run_with(cfg, None)
}

/// As [`run`], the 3D detections read from `det3d` when given.
fn run_with(cfg: &TrackerConfig, det3d: Option<&std::path::Path>) -> Option<Report> {
    run_scored(cfg, det3d, "")
}

/// As [`run_with`], writing only tracks scoring at least `min_score` (`car=0.5,...`).
fn run_scored(
    cfg: &TrackerConfig,
    det3d: Option<&std::path::Path>,
    min_score: &str,
) -> Option<Report> {
    let data = common::kitti_data()?;
    let mut src = Sources::kitti(&data);
    if let Some(d) = det3d {
        src.det3d = d.to_path_buf();
    }
    if !cfg.tracker.use_2d {
        src.det2d = None;
    }
    let min_score = parse_min_score(min_score, cfg).unwrap();
    let (rep, sum) = track_and_evaluate(&src, &split("val").unwrap(), cfg, &min_score).unwrap();
    assert_eq!(sum.frames, 3908);
    eprintln!("{}", rep.table());
    Some(rep)
}

fn a(rep: &Report, c: Class) -> (f64, f64) {
    let r = rep
        .class(c)
        .and_then(|c| c.kitti3d.as_ref())
        .expect("3D result");
    (100.0 * r.samota, 100.0 * r.mota)
}

#[test]
fn reference_parameters_beat_ab3dmot_on_val_and_fusion_helps() {
    let cfg = TrackerConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/kitti-reference.toml"
    )))
    .unwrap();
    let Some(with2d) = run(&cfg) else { return };
    let (s, m) = a(&with2d, Class::Car);
    assert!(s >= 93.3 && m >= 86.5, "car sAMOTA {s:.2} MOTA {m:.2}");
    let mut no2d = cfg.clone();
    no2d.tracker.use_2d = false;
    let Some(without) = run(&no2d) else { return };
    let (s0, m0) = a(&without, Class::Car);
    assert!(
        s > s0 + 1.0 && m > m0 + 2.0,
        "2D: {s:.2}/{m:.2}, no 2D: {s0:.2}/{m0:.2}"
    );
    // 2D HOTA improves too.
    let h = |r: &Report| {
        r.class(Class::Car)
            .and_then(|c| c.kitti2d.as_ref())
            .map(|k| k.hota)
            .unwrap()
    };
    assert!(h(&with2d) > h(&without));
}

#[test]
fn tuned_parameters_meet_the_floors_on_val() {
    let cfg = TrackerConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/kitti-tuned.toml"
    )))
    .unwrap();
    let Some(rep) = run(&cfg) else { return };
    let (s, m) = a(&rep, Class::Car);
    assert!(s >= 93.3 && m >= 86.5, "car sAMOTA {s:.2} MOTA {m:.2}");
    let (ps, _) = a(&rep, Class::Pedestrian);
    assert!(ps >= 80.0, "pedestrian sAMOTA {ps:.2}");
    let (cs, _) = a(&rep, Class::Cyclist);
    assert!(cs >= 70.0, "cyclist sAMOTA {cs:.2}");
}

#[test]
fn the_default_meets_its_floors_on_val() {
    let cfg = TrackerConfig::kitti();
    let file = TrackerConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/kitti.toml"
    )))
    .unwrap();
    assert_eq!(cfg, file);
    let Some(rep) = run(&cfg) else { return };
    let (s, m) = a(&rep, Class::Car);
    assert!(s >= 95.5 && m >= 91.5, "car sAMOTA {s:.2} MOTA {m:.2}");
    let (ps, pm) = a(&rep, Class::Pedestrian);
    assert!(
        ps >= 83.0 && pm >= 78.0,
        "pedestrian sAMOTA {ps:.2} MOTA {pm:.2}"
    );
    let (cs, _) = a(&rep, Class::Cyclist);
    assert!(cs >= 75.0, "cyclist sAMOTA {cs:.2}");
    // Without the protocol's score drift (evaluation.md A.10.1) the cyclists are above
    // AB3DMOT's 93.78 (val: 95.44), and the cars keep what the drift takes from them at
    // random (val: 96.54).
    let without_drift = |c: Class| {
        rep.class(c)
            .and_then(|c| c.kitti3d.as_ref())
            .unwrap()
            .samota_without_drift
    };
    let (cyc, car) = (without_drift(Class::Cyclist), without_drift(Class::Car));
    assert!(cyc >= 0.94 && car >= 0.96, "cyclist {cyc}, car {car}");
}

/// HOTA with the output threshold chosen on train (`--min-score car=-3,pedestrian=2`, since
/// 2026-12-24; 0.5 for both before): the floors, car ≥ 80 and pedestrian ≥ 50 (val:
/// 85.45 and 54.07; with 0.5 before fused_det_score 84.93 and 54.29; with the 2D
/// match's image box in the result files; 79.88 and 48.53 with the projections).
#[test]
fn the_default_meets_the_hota_floors_on_val() {
    let cfg = TrackerConfig::kitti();
    let Some(rep) = run_scored(&cfg, None, "car=-3,pedestrian=2") else {
        return;
    };
    let h = |c: Class| 100.0 * rep.class(c).and_then(|c| c.kitti2d.as_ref()).unwrap().hota;
    let (car, ped) = (h(Class::Car), h(Class::Pedestrian));
    assert!(
        car >= 80.0 && ped >= 50.0,
        "HOTA car {car:.2} pedestrian {ped:.2}"
    );
}

#[test]
fn a_degraded_detector_costs_the_default_less_than_the_baseline() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let dir = common::temp_dir("degraded");
    let lines = common::scales::write_degraded(&Sources::kitti(&data).det3d, &dir, 7);
    assert!(lines > 10_000, "{lines} lines");
    let ab3dmot = TrackerConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/ab3dmot.toml"
    )))
    .unwrap();
    let default = TrackerConfig::kitti();
    let loss = |cfg: &TrackerConfig, c: Class| {
        let (s0, m0) = a(&run_with(cfg, None).unwrap(), c);
        let (s1, m1) = a(&run_with(cfg, Some(&dir)).unwrap(), c);
        (s0 - s1, m0 - m1)
    };
    for c in Class::ALL {
        let (ds, dm) = loss(&default, c);
        let (bs, bm) = loss(&ab3dmot, c);
        eprintln!("{c}: default loses {ds:.2} / {dm:.2}, baseline {bs:.2} / {bm:.2}");
        assert!(ds > 0.0 && bs > 0.0, "{c}: the degradation must hurt");
        assert!(
            ds < bs && dm < bm,
            "{c}: default {ds:.2}/{dm:.2}, baseline {bs:.2}/{bm:.2}"
        );
    }
}

/// A detector that publishes only what passes its own threshold: the PointRCNN boxes with each
/// class's weakest 10 % (and, for cars, 30 %) removed. A quantile score filter would drop the
/// weakest part of what is left — real boxes; with `fused_det_score` the boxes RRC also sees
/// pass, so the default loses at most 1.0 of sAMOTA without the drift and of MOTA (val: car
/// +0.17 / −0.38 and pedestrian −0.07 / −0.16 at 10 %, car +0.21 / −0.81 at 30 %; the default
/// before fused_det_score lost 2.17 pedestrian sAMOTA at 10 % and 1.84 car at 30 %).
#[test]
fn a_detector_thresholded_at_its_own_weakest_boxes_costs_the_default_little() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let cfg = TrackerConfig::kitti();
    let drift_free = |rep: &Report, c: Class| {
        let r = rep.class(c).and_then(|c| c.kitti3d.as_ref()).unwrap();
        (100.0 * r.samota_without_drift, 100.0 * r.mota)
    };
    let original = run(&cfg).unwrap();
    for (q, classes) in [
        (0.1, &[Class::Car, Class::Pedestrian][..]),
        (0.3, &[Class::Car][..]),
    ] {
        let dir = common::temp_dir(&format!("thresholded-{q}"));
        let lines = common::scales::write_thresholded(&Sources::kitti(&data).det3d, &dir, q);
        assert!(lines > 10_000, "{lines} lines");
        let cut = run_with(&cfg, Some(&dir)).unwrap();
        for &c in classes {
            let ((s0, m0), (s1, m1)) = (drift_free(&original, c), drift_free(&cut, c));
            eprintln!("{c}, weakest {q} cut: {s0:.2} / {m0:.2} -> {s1:.2} / {m1:.2}");
            assert!(
                s0 - s1 <= 1.0 && m0 - m1 <= 1.0,
                "{c}, weakest {q} cut: {s0:.2} / {m0:.2} -> {s1:.2} / {m1:.2}"
            );
        }
    }
}
