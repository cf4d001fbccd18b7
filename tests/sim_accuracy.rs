//! The tracker on simulated surround-rig scenes (six cameras, LiDAR range 40 m, cameras to
//! 100 m), scored with the project's evaluator through the KITTI conversion of
//! `eagermot::app::offline::sim`.
//!
//! - The conversion itself: the ground truth given as tracker output scores 100 on every
//!   protocol, and a tracker output shifted by a metre is no longer perfect.
//! - Fusion: with the 2D detections the tracker beats `--no-2d` on MOTA (3D) and HOTA (2D),
//!   and 2D-only updates keep tracks alive beyond the LiDAR range.

use eagermot::app::offline::sim::{
    SimScene, evaluate_scenes, gt_lines, scene_inputs, track_and_evaluate_scene,
};
use eagermot::dataset::kitti::label::{ResultFile, TrackingLine};
use eagermot::dataset::sim::{Dataset, Sim, SimConfig};
use eagermot::eval::{Class, Report};
use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::rig::Rig;

fn dataset(preset: &str, seed: u64, frames: usize) -> Dataset {
    let config = SimConfig::preset(preset).unwrap();
    let sim = Sim::new(config.clone(), Rig::surround(), seed);
    Dataset {
        rig: sim.rig.clone(),
        config: Some(config),
        frames: sim.frames(frames).collect(),
    }
}

/// The ground truth's lines as tracker lines (score 1), optionally moved along z_cam.
fn gt_as_results(scene: &SimScene, shift_m: f64) -> Vec<ResultFile> {
    let gt = gt_lines(scene);
    let convert = |lines: Vec<TrackingLine>| {
        let lines = lines.into_iter().map(|mut l| {
            l.xyz[2] += shift_m;
            l.score = Some(1.0);
            l.n_fields = 18;
            l
        });
        ResultFile::new("gt.txt", lines)
    };
    std::iter::once(gt.lines_3d)
        .chain(gt.lines_2d)
        .map(convert)
        .collect()
}

/// Asserts `a > b + margin`, saying what `a` and `b` are.
fn assert_above(what: &str, a: f64, b: f64, margin: f64) {
    assert!(a > b + margin, "{what} {a} vs {b}");
}

fn mota(rep: &Report, c: Class) -> f64 {
    rep.class(c).unwrap().kitti3d.as_ref().unwrap().mota
}

fn hota(rep: &Report, c: Class) -> f64 {
    rep.class(c).unwrap().kitti2d.as_ref().unwrap().hota
}

#[test]
fn ground_truth_as_results_is_perfect_and_a_shift_is_not() {
    let ds = dataset("urban-intersection", 3, 60);
    let scene = SimScene::new("urban", &ds).unwrap();
    let perfect = evaluate_scenes(
        vec![scene_inputs(&scene, &gt_as_results(&scene, 0.0)).unwrap()],
        &Class::ALL,
    )
    .unwrap();
    for c in Class::ALL {
        let a = perfect.class(c).unwrap().kitti3d.as_ref().unwrap();
        assert!(a.tp > 50, "{c}: {} matches", a.tp);
        assert_eq!((a.fp, a.fn_, a.ids), (0, 0, 0), "{c}");
        assert!(
            (a.mota - 1.0).abs() < 1e-9 && (a.samota - 1.0).abs() < 1e-9,
            "{c}"
        );
    }
    for c in [Class::Car, Class::Pedestrian] {
        assert!((hota(&perfect, c) - 1.0).abs() < 1e-9, "{c}");
    }
    // Moved by a metre in depth: pedestrians no longer overlap, cars overlap less.
    let shifted = evaluate_scenes(
        vec![scene_inputs(&scene, &gt_as_results(&scene, 1.0)).unwrap()],
        &Class::ALL,
    )
    .unwrap();
    assert!(mota(&shifted, Class::Pedestrian) < 0.0);
    let car = shifted.class(Class::Car).unwrap().kitti3d.as_ref().unwrap();
    assert!(car.motp < 0.8, "car MOTP {}", car.motp);
}

#[test]
fn two_d_detections_beat_no_2d_and_keep_far_tracks() {
    // The KITTI-train-tuned parameters (on the simulator's train seeds 1–3 the same
    // pedestrian values win: `eagermot tune sim` on them).
    let mut with = TrackerConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/kitti-tuned.toml"
    )))
    .unwrap();
    with.tracker.use_2d = true;
    let mut without = with.clone();
    without.tracker.use_2d = false;
    for (preset, seed) in [("urban-intersection", 101), ("highway", 101)] {
        let ds = dataset(preset, seed, 200);
        let scene = SimScene::new(preset, &ds).unwrap();
        let (r2, s2) = track_and_evaluate_scene(&scene, &with, &[]).unwrap();
        let (r3, s3) = track_and_evaluate_scene(&scene, &without, &[]).unwrap();
        eprintln!("{preset} with 2D\n{}\n{s2:?}", r2.table());
        eprintln!("{preset} --no-2d\n{}\n{s3:?}", r3.table());
        assert_above(
            &format!("{preset}: car MOTA"),
            mota(&r2, Class::Car),
            mota(&r3, Class::Car),
            0.03,
        );
        assert_above(
            &format!("{preset}: car HOTA"),
            hota(&r2, Class::Car),
            hota(&r3, Class::Car),
            0.03,
        );
        // Far objects: reported beyond the LiDAR range through 2D-only updates, never
        // without them.
        assert!(s2.from_2d_only_beyond_lidar >= 100, "{preset}: {s2:?}");
        assert_eq!(s3.from_2d_only, 0);
        assert!(s3.beyond_lidar * 10 < s2.beyond_lidar, "{preset}: {s3:?}");
        if preset == "urban-intersection" {
            for c in [Class::Pedestrian, Class::Cyclist] {
                assert_above(
                    &format!("{preset}: {c} MOTA"),
                    mota(&r2, c),
                    mota(&r3, c),
                    0.03,
                );
            }
            assert_above(
                &format!("{preset}: pedestrian HOTA"),
                hota(&r2, Class::Pedestrian),
                hota(&r3, Class::Pedestrian),
                0.03,
            );
        }
    }
}

/// Image-first tracks (config/sim.toml, docs/algorithm.md §10) on a highway scene: beyond the
/// LiDAR's range they add car tracks the 3D protocol counts, so the whole-range car MOTA and
/// HOTA rise; within the LiDAR's range nothing changes much; a 3D detection continues some of
/// them under their id. The same configuration without its `[classes.*.image]` tables is the
/// baseline.
#[test]
fn image_first_tracks_add_far_cars() {
    let with = TrackerConfig::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/config/sim.toml"
    )))
    .unwrap();
    assert!(with.classes["car"].image.is_some());
    let mut without = with.clone();
    for c in without.classes.values_mut() {
        c.image = None;
    }
    let ds = dataset("highway", 101, 200);
    let mut scene = SimScene::new("highway", &ds).unwrap();
    let (r_img, s_img) = track_and_evaluate_scene(&scene, &with, &[]).unwrap();
    let (r_base, s_base) = track_and_evaluate_scene(&scene, &without, &[]).unwrap();
    eprintln!("with image tracks\n{}\n{:?}", r_img.table(), s_img.stats);
    eprintln!("without\n{}\n{:?}", r_base.table(), s_base.stats);
    assert_above(
        "car MOTA",
        mota(&r_img, Class::Car),
        mota(&r_base, Class::Car),
        0.03,
    );
    assert_above(
        "car HOTA",
        hota(&r_img, Class::Car),
        hota(&r_base, Class::Car),
        0.02,
    );
    assert!(s_img.stats.image_tracks_born >= 50, "{:?}", s_img.stats);
    assert!(s_img.stats.image_handovers >= 5, "{:?}", s_img.stats);
    assert_eq!(s_base.stats.image_tracks_born, 0);
    // The monocular boxes are where the objects are, to about a metre or two.
    for ((lo, hi), n, median) in s_img.image_error_by_band() {
        if (40.0..100.0).contains(&lo) {
            let m = median.unwrap_or(f64::INFINITY);
            assert!(
                n >= 20 && m < 2.5,
                "{lo}–{hi} m: {n} boxes, median error {m}"
            );
        }
    }
    scene.max_range = Some(40.0);
    let (n_img, _) = track_and_evaluate_scene(&scene, &with, &[]).unwrap();
    let (n_base, _) = track_and_evaluate_scene(&scene, &without, &[]).unwrap();
    assert!(
        (mota(&n_img, Class::Car) - mota(&n_base, Class::Car)).abs() < 0.01,
        "car MOTA within 40 m {} vs {}",
        mota(&n_img, Class::Car),
        mota(&n_base, Class::Car)
    );
}
