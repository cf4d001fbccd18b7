//! `eagermot tune` on two short KITTI train sequences: the search finds the value the
//! evaluator scores best, writes it as a configuration with its origin, and every setting of the
//! search (coordinate search, the point budget, the objective) takes effect.

mod common;

use eagermot::app::offline::kitti::track_and_evaluate;
use eagermot::app::tune::{Metric, Param, Search, TuneOptions, point_config, tune};
use eagermot::dataset::kitti::Sources;
use eagermot::eval::{Class, Report};
use eagermot::tracking::config::{KITTI_TOML, TrackerConfig};
use std::process::Command;
use std::time::Duration;

const BIN: &str = env!("CARGO_BIN_EXE_eagermot");
const SEQS: [&str; 2] = ["0000", "0003"];
const THETA: &str = "classes.car.first_stage_threshold=0.01|3.5";
const AGE: &str = "classes.car.max_age=1|3";

fn evaluate(data: &std::path::Path, cfg: &TrackerConfig) -> eagermot::Result<Report> {
    let seqs: Vec<String> = SEQS.iter().map(|s| s.to_string()).collect();
    Ok(track_and_evaluate(&Sources::kitti(data), &seqs, cfg, &[])?.0)
}

fn options(search: Search, metric: Metric, max_points: usize) -> TuneOptions {
    TuneOptions {
        base: KITTI_TOML.to_string(),
        params: vec![Param::parse(THETA).unwrap(), Param::parse(AGE).unwrap()],
        search,
        metric,
        classes: vec![Class::Car],
        max_points,
        max_time: Duration::from_secs(600),
    }
}

#[test]
fn the_command_writes_the_best_point_with_its_origin() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("tune").join("best.toml");
    let run = Command::new(BIN)
        .args(["tune", "kitti", "--data"])
        .arg(&data)
        .args(["--split", "0000,0003", "--param", THETA, "--param", AGE])
        .args(["--classes", "car", "--quiet", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // Four points in the table, the best marked once.
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| #"))
        .collect();
    assert_eq!(rows.len(), 4, "{stdout}");
    let best: Vec<&&str> = rows.iter().filter(|r| r.contains("**best**")).collect();
    assert_eq!(best.len(), 1);
    // The marked row is the one with the highest mean (last column), and θ 0.01 loses.
    let cells = |r: &str| -> Vec<String> { r.split('|').map(|c| c.trim().to_string()).collect() };
    let mean = |r: &str| -> f64 { cells(r)[cells(r).len() - 2].parse().unwrap() };
    let top = rows.iter().map(|r| mean(r)).fold(f64::MIN, f64::max);
    assert_eq!(mean(best[0]), top, "{stdout}");
    let (theta, age): (f64, u32) = {
        let c = cells(best[0]);
        (c[2].parse().unwrap(), c[3].parse().unwrap())
    };
    assert_eq!(theta, 3.5, "{stdout}");
    // The file is a configuration with the chosen values and says where they come from.
    let cfg = TrackerConfig::from_file(&out).unwrap();
    let car = &cfg.classes["car"];
    assert_eq!((car.first_stage_threshold, car.max_age), (theta, age));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("split 0000,0003") && text.contains("sAMOTA of car"),
        "{text}"
    );
    // The score it names is the evaluator's for that configuration.
    let r = evaluate(&data, &cfg).unwrap();
    let samota = r
        .class(Class::Car)
        .unwrap()
        .kitti3d
        .as_ref()
        .unwrap()
        .samota;
    assert!(
        text.contains(&format!("= {samota:.4}")),
        "{text} vs {samota}"
    );
    // A parameter that is not in the configuration fails before anything runs.
    let bad = Command::new(BIN)
        .args(["tune", "kitti", "--data"])
        .arg(&data)
        .args([
            "--split",
            "0000",
            "--param",
            "classes.car.max_agee=1|3",
            "--quiet",
            "--out",
        ])
        .arg(out.with_file_name("bad.toml"))
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("max_agee"));
    assert!(!out.with_file_name("bad.toml").exists());
}

#[test]
fn coordinate_search_budget_and_objective_take_effect() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let grid = tune(
        &options(Search::Grid, Metric::Samota, 100),
        |c| evaluate(&data, c),
        |_| {},
    )
    .unwrap();
    assert_eq!(grid.points.len(), 4);
    assert!(!grid.stopped_early);
    // Coordinate search: from (0.01, 1), θ first, then the age at the best θ; the same best,
    // in the order it was reached.
    let coord = tune(
        &options(Search::Coordinate, Metric::Samota, 100),
        |c| evaluate(&data, c),
        |_| {},
    )
    .unwrap();
    let order: Vec<(String, String)> = coord
        .points
        .iter()
        .map(|p| (p.values[0].1.clone(), p.values[1].1.clone()))
        .collect();
    assert_eq!(
        order[..3],
        [
            ("0.01".into(), "1".into()),
            ("3.5".into(), "1".into()),
            ("3.5".into(), "3".into())
        ]
    );
    assert_eq!(coord.best_point().values, grid.best_point().values);
    assert_eq!(coord.best_point().score, grid.best_point().score);
    // The point budget stops the search.
    let two = tune(
        &options(Search::Grid, Metric::Samota, 2),
        |c| evaluate(&data, c),
        |_| {},
    )
    .unwrap();
    assert_eq!(two.points.len(), 2);
    assert!(two.stopped_early);
    // The objective is the metric asked for.
    let mota = tune(
        &options(Search::Grid, Metric::Mota, 1),
        |c| evaluate(&data, c),
        |_| {},
    )
    .unwrap();
    let cfg = point_config(KITTI_TOML, &mota.points[0].values).unwrap();
    let r = evaluate(&data, &cfg).unwrap();
    let want = r.class(Class::Car).unwrap().kitti3d.as_ref().unwrap().mota;
    assert_eq!(mota.points[0].score, want);
    assert_ne!(mota.points[0].score, grid.points[0].score);
}

/// `--det3d` and `--det2d` tune on the user's own detections: the score the written
/// configuration names is the evaluator's on those folders, not on the default ones.
#[test]
fn tune_reads_the_detections_given_by_det3d_and_det2d() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let dir = common::temp_dir("tune-det");
    let default = Sources::kitti(&data);
    let det3d = dir.join("det3d");
    assert!(common::scales::write_thresholded(&default.det3d, &det3d, 0.5) > 1000);
    // Every other 2D box.
    let det2d = dir.join("det2d");
    let mut k = 0;
    common::scales::copy_lines(default.det2d.as_ref().unwrap(), &det2d, |l| {
        k += 1;
        (k % 2 == 0).then(|| l.to_string())
    });
    let out = dir.join("best.toml");
    let run = Command::new(BIN)
        .args(["tune", "kitti", "--data"])
        .arg(&data)
        .args(["--split", "0000,0003", "--param", "classes.car.max_age=3"])
        .args(["--classes", "car", "--quiet", "--det3d"])
        .arg(&det3d)
        .arg("--det2d")
        .arg(&det2d)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let cfg = TrackerConfig::from_file(&out).unwrap();
    let seqs: Vec<String> = SEQS.iter().map(|s| s.to_string()).collect();
    let samota = |src: &Sources| {
        let r = track_and_evaluate(src, &seqs, &cfg, &[]).unwrap().0;
        r.class(Class::Car)
            .unwrap()
            .kitti3d
            .as_ref()
            .unwrap()
            .samota
    };
    let own = samota(&Sources {
        det3d,
        det2d: Some(det2d),
        ..default.clone()
    });
    let theirs = samota(&default);
    assert!((own - theirs).abs() > 1e-3, "{own} vs {theirs}");
    assert!(text.contains(&format!("= {own:.4}")), "{text} vs {own}");
}
