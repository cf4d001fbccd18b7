//! `eagermot track nuscenes` on simulated scenes in the nuScenes layout, scored with the
//! project's nuScenes evaluator (equal to the devkit: tests/devkit/nuscenes_sim.py): the
//! submission covers every sample, the tracker is accurate on the scenes, and the 2D detections
//! help as the paper says they do on nuScenes.

mod common;

use eagermot::dataset::nuscenes::read_nuscenes;
use eagermot::dataset::nuscenes::submission::{Submission, TrackingBox};
use eagermot::eval::nuscenes::{NuReport, eval_scenes, evaluate, split_scenes};
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_eagermot");
const VERSION: &str = "v1.0-trainval";

fn run(args: &[&str]) -> String {
    let out = Command::new(BIN).args(args).output().expect("run eagermot");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "eagermot {args:?} failed: {}{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn track(root: &Path, out: &Path, extra: &[&str]) -> Submission<TrackingBox> {
    let (r, o) = (root.to_str().unwrap(), out.to_str().unwrap());
    let det3d = root.join("det3d.json");
    let mut args = vec![
        "track",
        "nuscenes",
        "--data",
        r,
        "--version",
        VERSION,
        "--split",
        "val",
        "--det3d",
        det3d.to_str().unwrap(),
        "--out",
        o,
    ];
    args.extend_from_slice(extra);
    run(&args);
    Submission::read(out).unwrap()
}

fn score(root: &Path, sub: &Submission<TrackingBox>) -> NuReport {
    let ns = read_nuscenes(root, VERSION).unwrap();
    let scenes = split_scenes(&ns, "val").unwrap();
    let (inputs, extra) = eval_scenes(&ns, &scenes, sub).unwrap();
    assert_eq!(extra, 0, "results for samples outside the scenes");
    evaluate(&inputs).unwrap()
}

#[test]
fn simulated_nuscenes_scenes_are_tracked_and_2d_helps() {
    let dir = common::temp_dir("nuscenes-track");
    let root = dir.join("data");
    run(&[
        "sim",
        "--format",
        "nuscenes",
        "--preset",
        "urban-intersection,highway,roadside",
        "--seed",
        "101",
        "--frames",
        "40",
        "--out",
        root.to_str().unwrap(),
    ]);
    let det2d = root.join("det2d.json");
    let with = track(
        &root,
        &dir.join("with-2d.json"),
        &["--det2d", det2d.to_str().unwrap()],
    );
    let without = track(&root, &dir.join("no-2d.json"), &["--no-2d"]);
    // Every sample of the three scenes, and the 2D run says it used the cameras.
    let ns = read_nuscenes(&root, VERSION).unwrap();
    assert_eq!(with.results.len(), 120);
    assert_eq!(with.results.len(), ns.num_samples());
    assert!(with.meta.use_camera && !without.meta.use_camera);
    let (a, b) = (score(&root, &with), score(&root, &without));
    eprintln!("with 2D:\n{}\nwithout 2D:\n{}", a.table(), b.table());
    assert!(
        a.overall.amota > b.overall.amota,
        "AMOTA with 2D {} vs without {}",
        a.overall.amota,
        b.overall.amota
    );
    let car = |r: &NuReport| {
        r.classes
            .iter()
            .find(|(c, _)| c.name() == "car")
            .map(|(_, m)| m.amota)
            .unwrap()
    };
    // Floors below what the scenes give (2026-12-16: overall 0.466, car 0.235 — highway cars
    // move 15 m between key frames and are hard to follow at 2 Hz); a wrong frame gives ~0.
    assert!(a.overall.amota > 0.40, "AMOTA with 2D {}", a.overall.amota);
    assert!(car(&a) > 0.2, "car AMOTA with 2D {}", car(&a));
    // The configuration's use_2d = false is the same as --no-2d.
    let cfg = dir.join("no2d.toml");
    let text = include_str!("../config/nuscenes.toml").replace("use_2d = true", "use_2d = false");
    std::fs::write(&cfg, text).unwrap();
    let via_config = track(
        &root,
        &dir.join("cfg-no-2d.json"),
        &[
            "--det2d",
            det2d.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
        ],
    );
    assert_eq!(via_config.results, without.results);
    let _ = std::fs::remove_dir_all(&dir);
}
