//! The README's first command, `eagermot demo`, as a user runs it (here in lock-step, so that
//! it is quick and exact): it runs on the sequence built into the binary, and the networked
//! run's evaluation table equals the offline one. And `--sim`: the six-camera simulated scene.

mod common;

use common::net::*;
use std::time::Duration;

/// The two evaluation tables the demo prints: (networked, offline).
fn tables(out: &str) -> (String, String) {
    let net = out
        .split("== Networked run")
        .nth(1)
        .and_then(|s| s.split("== The same tracker offline").next())
        .expect("networked table");
    let off = out
        .split("== The same tracker offline")
        .nth(1)
        .expect("offline table");
    // Drop the heading lines; keep the rows.
    let rows = |s: &str| {
        s.lines()
            .filter(|l| {
                l.starts_with("car ") || l.starts_with("pedestrian ") || l.starts_with("cyclist ")
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    (rows(net), rows(off))
}

fn run(args: &[&str], name: &str) -> String {
    let out = common::temp_dir(name);
    let (rc, stdout) =
        Proc::spawn(EAGERMOT, &strings(args), &out.join("demo.log")).wait(Duration::from_secs(120));
    assert_eq!(rc, 0, "eagermot {args:?} failed, see {}", out.display());
    stdout
}

#[test]
fn kitti_demo_runs_on_its_bundled_sequence_and_matches_offline() {
    let out = run(&["demo", "--lockstep"], "demo-kitti");
    assert!(
        out.contains("KITTI sequence 0014: 106 track frames"),
        "{out}"
    );
    let (net, off) = tables(&out);
    assert_eq!(net.lines().count(), 5, "{out}");
    assert_eq!(net, off, "{out}");
}

/// `--map-origin`: the replay's poses come from the oxts on the ellipsoid, every track frame
/// carries the map frame, and the networked run still equals the offline one (which tracks the
/// same geo-referenced poses). The world's origin (sequence 0014's first Velodyne pose) is
/// where the oxts put it, seen from the map's origin.
#[test]
fn kitti_demo_publishes_the_map_frame_of_its_oxts() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/demo/kitti");
    let origin = [49.011, 8.4235, 112.9];
    let arg = format!("{},{},{}", origin[0], origin[1], origin[2]);
    let out = run(&["demo", "--lockstep", "--map-origin", &arg], "demo-map");
    let (net, off) = tables(&out);
    assert_eq!(net.lines().count(), 5, "{out}");
    assert_eq!(net, off, "{out}");
    let line = out
        .lines()
        .find(|l| l.starts_with("map frame \"map\""))
        .unwrap_or_else(|| panic!("no map frame line: {out}"));
    let num = |after: &str| -> f64 {
        let rest = line.split(after).nth(1).expect(after).trim_start();
        rest.split(' ')
            .next()
            .and_then(|v| v.parse().ok())
            .expect(after)
    };
    // The first oxts record is the IMU; the Velodyne sits within 2 m of it.
    use eagermot::dataset::kitti::oxts::read_oxts;
    use eagermot::tracking::geodesy::{EnuFrame, Geodetic};
    let o = read_oxts(&data.join("oxts/0014.txt")).unwrap()[0];
    let imu = EnuFrame::new(Geodetic::new(origin[0], origin[1], origin[2]))
        .to_enu(&Geodetic::new(o.lat, o.lon, o.alt));
    let world = [num(" east "), num(" north "), num(" up ")];
    let d = ((world[0] - imu.x).powi(2) + (world[1] - imu.y).powi(2) + (world[2] - imu.z).powi(2))
        .sqrt();
    assert!(
        d < 2.0 && imu.norm() > 100.0,
        "world origin {world:?}, IMU {imu}: {line}"
    );
    // A simulated scene has no place on the Earth: a clear error.
    let e = run_fails(&[
        "demo",
        "--lockstep",
        "--map-origin",
        &arg,
        "--sim",
        "highway",
    ]);
    assert!(
        e.contains("map-origin") || e.contains("cannot be used with"),
        "{e}"
    );
}

#[test]
fn simulated_demo_fuses_six_cameras_and_matches_offline() {
    let out = run(
        &[
            "demo",
            "--sim",
            "urban-intersection",
            "--frames",
            "40",
            "--lockstep",
        ],
        "demo-sim",
    );
    assert!(out.contains("40 track frames"), "{out}");
    assert_eq!(out.matches("40 batches, 40 fused").count(), 6, "{out}");
    let (net, off) = tables(&out);
    assert_eq!(net.lines().count(), 5, "{out}");
    assert_eq!(net, off, "{out}");
}

#[test]
fn demo_takes_tracker_parameters_and_no_2d() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let tuned = format!("{dir}/config/kitti-tuned.toml");
    let default = tables(&run(&["demo", "--lockstep"], "demo-default")).0;
    for (args, name) in [
        (vec!["--config", tuned.as_str()], "demo-tuned"),
        (vec!["--no-2d"], "demo-no2d"),
    ] {
        let mut a = vec!["demo", "--lockstep"];
        a.extend(args.iter().copied());
        let out = run(&a, name);
        let (net, off) = tables(&out);
        assert_eq!(net.lines().count(), 5, "{out}");
        assert_eq!(net, off, "{out}");
        assert_ne!(net, default, "{args:?} changed nothing: {out}");
    }
    let bad = run_fails(&["demo", "--lockstep", "--config", "/nonexistent.toml"]);
    assert!(bad.contains("/nonexistent.toml"), "{bad}");
}

/// Image-first tracks over Zenoh (config/sim.toml on a highway scene): the cameras' calibration
/// messages carry the rig's ground, so the networked tracker starts, updates and hands over the
/// same image tracks as offline; without the image tables the tables differ.
#[test]
fn simulated_demo_with_image_tracks_matches_offline() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let with = format!("{dir}/config/sim.toml");
    let mut cfg =
        eagermot::tracking::config::TrackerConfig::from_file(std::path::Path::new(&with)).unwrap();
    assert!(cfg.classes["car"].image.is_some());
    for c in cfg.classes.values_mut() {
        c.image = None;
    }
    let without = common::temp_dir("demo-image-cfg").join("no-image.toml");
    std::fs::write(&without, toml::to_string(&cfg).unwrap()).unwrap();
    let scene = ["demo", "--sim", "highway", "--frames", "60", "--lockstep"];
    let tables_of = |config: &str, name: &str| {
        let mut a = scene.to_vec();
        a.extend(["--config", config]);
        let out = run(&a, name);
        assert!(out.contains("60 track frames"), "{out}");
        let (net, off) = tables(&out);
        assert_eq!(net.lines().count(), 5, "{out}");
        assert_eq!(net, off, "{out}");
        net
    };
    let img = tables_of(&with, "demo-image");
    let base = tables_of(without.to_str().unwrap(), "demo-no-image");
    assert_ne!(img, base, "the image tables changed nothing");
}

/// The first (3D protocol) row of `class` in a table section: its MOTA (the fifth column).
fn mota_3d(section: &str, class: &str) -> f64 {
    section
        .lines()
        .find(|l| l.starts_with(&format!("{class} ")))
        .and_then(|l| l.split_whitespace().nth(4))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no {class} row: {section}"))
}

/// `--sim cooperative-intersection`: two platforms on one peer mesh, the roadside unit's
/// tracker and sensors and the vehicle's, in one map frame; the vehicle's tracker takes the
/// unit's track frames. In lock-step the vehicle, scored against every object within 60 m of
/// it, gets exactly what the offline cooperative run gets, and over 10 MOTA more than alone.
#[test]
fn cooperative_demo_runs_the_vehicle_and_the_roadside_unit_over_zenoh() {
    let args = [
        "demo",
        "--sim",
        "cooperative-intersection",
        "--frames",
        "60",
        "--lockstep",
    ];
    let out = run(&args, "demo-cooperative");
    assert!(out.contains("60 track frames"), "{out}");
    assert!(
        out.contains("remote site roadside: 60 frames (0 steps stale), used"),
        "{out}"
    );
    let section = |from: &str, to: Option<&str>| {
        let rest = out
            .split(from)
            .nth(1)
            .unwrap_or_else(|| panic!("{from}: {out}"));
        to.map_or(rest, |t| rest.split(t).next().unwrap_or(rest))
            .to_string()
    };
    let net = section("== Networked run", Some("== The same tracker offline"));
    let off = section("== The same tracker offline", Some("== The vehicle alone"));
    let alone = section("== The vehicle alone", None);
    let rows = |s: &str| {
        (s.lines())
            .filter(|l| l.starts_with("car ") || l.starts_with("pedestrian "))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(rows(&net).lines().count(), 4, "{out}");
    assert_eq!(rows(&net), rows(&off), "{out}");
    for class in ["car", "pedestrian"] {
        let (n, a) = (mota_3d(&net, class), mota_3d(&alone, class));
        assert!(
            n >= a + 10.0,
            "{class}: with the unit {n}, alone {a}: {out}"
        );
    }
}

/// Runs eagermot expecting failure; returns its stderr.
fn run_fails(args: &[&str]) -> String {
    let out = std::process::Command::new(EAGERMOT)
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("run eagermot");
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn demo_records_an_mcap_file_with_foxglove_channels() {
    let dir = common::temp_dir("demo-mcap");
    let file = dir.join("demo.mcap");
    let out = run(
        &["demo", "--lockstep", "--mcap", file.to_str().unwrap()],
        "demo-mcap-run",
    );
    assert!(out.contains("106 track frames"), "{out}");
    let bytes = std::fs::read(&file).unwrap();
    let mut count = std::collections::BTreeMap::<(String, String), usize>::new();
    let mut entities = 0;
    let mut status = None;
    let mut last_time = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap().name.clone();
        *count
            .entry((m.channel.topic.clone(), schema.clone()))
            .or_default() += 1;
        let body: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match schema.as_str() {
            "foxglove.SceneUpdate" => {
                assert!(m.log_time >= last_time, "log times in order");
                last_time = m.log_time;
                let es = body["entities"].as_array().unwrap();
                let mut ids: Vec<&str> = es.iter().map(|e| e["id"].as_str().unwrap()).collect();
                ids.sort();
                ids.dedup();
                assert_eq!(ids.len(), es.len(), "entity ids unique in an update");
                for e in es {
                    assert_eq!(e["frame_id"], "demo/world");
                    let size = &e["cubes"][0]["size"];
                    for k in ["x", "y", "z"] {
                        assert!(size[k].as_f64().unwrap() > 0.0, "{e}");
                    }
                }
                entities += es.len();
            }
            "eagermot.Status" => status = Some(body),
            _ => {}
        }
    }
    let key = |t: &str, s: &str| (t.to_string(), s.to_string());
    assert_eq!(count[&key("/demo/tracks", "foxglove.SceneUpdate")], 106);
    assert_eq!(
        count[&key("/demo/transforms", "foxglove.FrameTransform")],
        106
    );
    assert_eq!(count[&key("/demo/status", "eagermot.Status")], 1);
    assert_eq!(count.len(), 3);
    assert!(entities > 500, "{entities} track entities");
    let status = status.unwrap();
    assert_eq!(status["site"], "demo");
    assert_eq!(status["steps"], 106);
}
