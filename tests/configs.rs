//! The shipped configuration files load.

use std::path::Path;

#[test]
fn shipped_configs_load() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    for f in ["peer-loopback.json5", "client.json5", "router.json5"] {
        let p = root.join("zenoh").join(f);
        zenoh::Config::from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
    let s = eagermot::net::service::ServiceConfig::from_file(&root.join("tracker.toml")).unwrap();
    assert_eq!(s.sync.deadline_ms, 100.0);
    assert_eq!(s.service.history_frames, 600);
    assert_eq!(
        s.tracker,
        eagermot::tracking::config::TrackerConfig::kitti()
    );
    let n = eagermot::net::service::ServiceConfig::from_file(&root.join("tracker-nuscenes.toml"))
        .unwrap();
    assert_eq!(
        n.tracker,
        eagermot::tracking::config::TrackerConfig::nuscenes()
    );
    assert_eq!(n.sync.lidar_timeout_ms, 1500.0);
    for f in [
        "kitti.toml",
        "kitti-tuned.toml",
        "kitti-reference.toml",
        "sim.toml",
    ] {
        eagermot::tracking::config::TrackerConfig::from_file(&root.join(f)).unwrap();
    }
    // The AB3DMOT-like baseline: 3D only, 3D IoU 0.01, optimal assignment, Age_max 2,
    // min_hits 3, no ego-motion compensation, every detection kept.
    use eagermot::tracking::config::{FirstStageMetric, Matching};
    let ab =
        eagermot::tracking::config::TrackerConfig::from_file(&root.join("ab3dmot.toml")).unwrap();
    assert!(!ab.tracker.use_2d && !ab.tracker.ego_motion);
    assert_eq!(ab.tracker.first_stage_metric, FirstStageMetric::Iou3d);
    assert_eq!(ab.tracker.matching, Matching::Hungarian);
    for c in ab.classes.values() {
        assert_eq!(
            (c.first_stage_threshold, c.max_age, c.min_hits),
            (0.01, 2, 3)
        );
        assert!(c.det_score < -1e6);
    }
    let nu = eagermot::tracking::config::TrackerConfig::from_file(&root.join("nuscenes.toml"));
    assert_eq!(
        nu.unwrap(),
        eagermot::tracking::config::TrackerConfig::nuscenes()
    );
    let classes = eagermot::tracking::config::TrackerConfig::nuscenes().class_names();
    let mut nu_classes: Vec<String> = eagermot::dataset::nuscenes::NuClass::ALL
        .iter()
        .map(|c| c.name().to_string())
        .collect();
    nu_classes.sort();
    assert_eq!(
        classes, nu_classes,
        "config/nuscenes.toml tracks the 7 classes"
    );
    // A wrong key is an error that names it.
    let dir = std::env::temp_dir().join(format!("eagermot-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[sync]\ndeadline = 3\n").unwrap();
    let e = eagermot::net::service::ServiceConfig::from_file(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("deadline"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `[frames]`: the shipped files name base_link and world; a map section is read (its
/// commented example, uncommented) and a bad one is an error naming the file.
#[test]
fn the_frames_section_loads_and_is_checked() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    let shipped = std::fs::read_to_string(root.join("tracker.toml")).unwrap();
    let s = eagermot::net::service::ServiceConfig::from_file(&root.join("tracker.toml")).unwrap();
    assert_eq!(
        (s.frames.ego.as_str(), s.frames.world.as_str()),
        ("base_link", "world")
    );
    assert!(s.frames.map.is_none());
    let dir = std::env::temp_dir().join(format!("eagermot-frames-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(root.join("kitti.toml"), dir.join("kitti.toml")).unwrap();
    let with_map = shipped
        .lines()
        .map(|l| match l.strip_prefix("# ") {
            Some(rest)
                if rest.starts_with("[frames.map]")
                    || rest.starts_with("name =")
                    || rest.starts_with("origin")
                    || rest.starts_with("world_") =>
            {
                rest
            }
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let good = dir.join("map.toml");
    std::fs::write(&good, &with_map).unwrap();
    let m = eagermot::net::service::ServiceConfig::from_file(&good).unwrap();
    let map = m.frames.map.as_ref().expect("[frames.map]");
    assert_eq!(map.world_rpy_deg, [0.0, 0.0, 35.0]);
    let frame = m.frames.map_frame().expect("a map frame");
    // The example's world origin is 167 m east and 167 m north of the map's (0.0015° each).
    let t = frame.from_world.translation;
    assert!(
        (t[0] - 109.7).abs() < 1.0 && (t[1] - 166.8).abs() < 1.0,
        "{t:?}"
    );
    // [remote] tracks needs [frames.map].
    let remote = dir.join("remote.toml");
    let with_remote = shipped.replace("# tracks = \"eagermot", "tracks = \"eagermot");
    std::fs::write(&remote, &with_remote).unwrap();
    let e = eagermot::net::service::ServiceConfig::from_file(&remote)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("remote.toml") && e.contains("[frames.map]"),
        "{e}"
    );
    let both = dir.join("both.toml");
    std::fs::write(
        &both,
        with_map.replace("# tracks = \"eagermot", "tracks = \"eagermot"),
    )
    .unwrap();
    let b = eagermot::net::service::ServiceConfig::from_file(&both).unwrap();
    assert_eq!(b.remote.tracks.as_deref(), Some("eagermot/*/tracks"));
    let bad = dir.join("bad-map.toml");
    std::fs::write(
        &bad,
        with_map.replace("[49.011, 8.4235", "[149.011, 8.4235"),
    )
    .unwrap();
    let e = eagermot::net::service::ServiceConfig::from_file(&bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad-map.toml") && e.contains("origin"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
