//! Tests of the simulator: determinism, ground-truth projection, the detector models, the
//! dataset round trip, and tracking across the cameras of the surround rig.

use eagermot::dataset::sim::*;
use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::geometry::Box3D;
use eagermot::tracking::rig::Rig;
use eagermot::tracking::tracker::{Tracker, UpdateKind};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eagermot-sim-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Every file under `dir`, relative path → bytes.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, d: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn write_preset(preset: &str, seed: u64, frames: usize, dir: &Path) -> Vec<SimFrame> {
    let sim = Sim::new(SimConfig::preset(preset).unwrap(), Rig::surround(), seed);
    let mut w = DatasetWriter::create(dir, &sim.rig, None).unwrap();
    let v: Vec<SimFrame> = sim.frames(frames).collect();
    for f in &v {
        w.write_frame(f).unwrap();
    }
    assert_eq!(w.finish().unwrap(), frames);
    v
}

/// A static object at `(x, y)` on the ground (world = ego frame for a static platform).
fn object(id: u64, class: SimClass, x: f64, y: f64) -> SimObject {
    SimObject {
        id,
        class,
        size: class.typical_size(),
        x,
        y,
        yaw: 0.3,
        speed: 0.0,
        motion: Motion::Static,
        yaw_rate: 0.0,
        stop_time: 0.0,
        decel: 1.0,
        wrap: None,
    }
}

/// A static platform with no false positives.
fn quiet_config() -> SimConfig {
    let mut c = SimConfig::preset("roadside").unwrap();
    c.lidar.false_positives = 0.0;
    c.camera.false_positives = 0.0;
    c
}

#[test]
fn same_seed_same_bytes_different_seed_different() {
    let (a, b, c) = (tmp("det-a"), tmp("det-b"), tmp("det-c"));
    write_preset("urban-intersection", 7, 30, &a);
    write_preset("urban-intersection", 7, 30, &b);
    write_preset("urban-intersection", 8, 30, &c);
    let (ta, tb, tc) = (tree(&a), tree(&b), tree(&c));
    // 1 rig + poses + times + 30 × (gt + det3d + 6 × (gt2d + det2d)).
    assert_eq!(ta.len(), 3 + 30 * 14);
    assert_eq!(ta, tb, "same seed, different output");
    assert_ne!(ta, tc, "different seeds, same output");
    // The scenes differ, not only the noise.
    assert_ne!(ta[Path::new("gt/0000.txt")], tc[Path::new("gt/0000.txt")]);
    // A shorter run is a prefix of a longer one.
    let short: Vec<SimFrame> = Sim::new(
        SimConfig::preset("urban-intersection").unwrap(),
        Rig::surround(),
        7,
    )
    .frames(10)
    .collect();
    let long: Vec<SimFrame> = Sim::new(
        SimConfig::preset("urban-intersection").unwrap(),
        Rig::surround(),
        7,
    )
    .frames(30)
    .collect();
    assert_eq!(short[..], long[..10]);
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn gt_boxes_project_into_the_cameras_that_see_them() {
    let rig = Rig::surround();
    // One car at 20 m at each camera's bearing (60° apart, the rig's yaws), at 30° offsets
    // between them, nothing elsewhere.
    let objects: Vec<SimObject> = (0..6)
        .map(|k| {
            let a = (60.0 * k as f64).to_radians();
            object(k + 1, SimClass::Car, 20.0 * a.cos(), 20.0 * a.sin())
        })
        .collect();
    let sim = Sim::from_objects(quiet_config(), rig.clone(), 1, objects);
    let f = sim.frames(1).next().unwrap();
    for g in &f.gt {
        let k = (g.id - 1) as usize;
        let bearing = 60.0 * k as f64;
        for (c, spec) in rig.cameras.iter().enumerate() {
            let yaw = spec.pose.ypr_deg.unwrap()[0];
            let diff = ((bearing - yaw).rem_euclid(360.0) + 180.0).rem_euclid(360.0) - 180.0;
            let b = g.boxes2d[c];
            if diff.abs() < 1.0 {
                let b = b.unwrap_or_else(|| panic!("car {k} not in {}", spec.name));
                // Near the image centre, fully inside the image.
                let (u, v) = ((b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0);
                assert!((u - spec.cx).abs() < 60.0, "{} u {u}", spec.name);
                assert!(v > spec.cy, "below the horizon: {v}");
                assert!(b.x1 > 0.0 && b.x2 < spec.width);
            } else if diff.abs() > 90.0 {
                assert!(b.is_none(), "car {k} seen by {} ({diff}°)", spec.name);
            }
        }
    }
    // Projected with the rig's camera, the GT box equals what the frame stores.
    let cams = rig.cameras();
    assert_eq!(f.gt[0].boxes2d[0], cams[0].project_box(&f.gt_ego(&f.gt[0])));
}

/// The detection rate of a set of objects: a detection within 1.5 m of the GT centre.
fn lidar_rate(frames: &[SimFrame], ids: &[u64]) -> f64 {
    let mut hit = 0;
    let mut n = 0;
    for f in frames {
        for g in f.gt.iter().filter(|g| ids.contains(&g.id)) {
            n += 1;
            let e = f.gt_ego(g);
            if f.dets3d.iter().any(|d| {
                (d.bbox.center[0] - e.center[0]).hypot(d.bbox.center[1] - e.center[1]) < 1.5
            }) {
                hit += 1;
            }
        }
    }
    f64::from(hit) / f64::from(n.max(1))
}

fn camera_rate(frames: &[SimFrame], ids: &[u64]) -> f64 {
    let mut hit = 0;
    let mut n = 0;
    for f in frames {
        for g in f.gt.iter().filter(|g| ids.contains(&g.id)) {
            for (c, b) in g.boxes2d.iter().enumerate() {
                let Some(b) = b else { continue };
                n += 1;
                if f.dets2d[c].iter().any(|d| d.bbox.iou(b) > 0.5) {
                    hit += 1;
                }
            }
        }
    }
    f64::from(hit) / f64::from(n.max(1))
}

/// Pedestrians on rays 10° apart (no occlusion) at 8, 16, …, 120 m.
fn range_ladder() -> (Vec<SimObject>, Vec<f64>) {
    let mut objects = Vec::new();
    let mut ranges = Vec::new();
    for k in 0..15 {
        let r = 8.0 * (k + 1) as f64;
        let a = (10.0 * k as f64 + 5.0).to_radians();
        objects.push(object(
            k as u64 + 1,
            SimClass::Pedestrian,
            r * a.cos(),
            r * a.sin(),
        ));
        ranges.push(r);
    }
    (objects, ranges)
}

#[test]
fn lidar_detection_rate_falls_with_range() {
    let (objects, ranges) = range_ladder();
    let cfg = quiet_config();
    let lidar_range = cfg.lidar.range;
    let sim = Sim::from_objects(cfg, Rig::surround(), 3, objects);
    let frames: Vec<SimFrame> = sim.frames(400).collect();
    let ids = |lo: f64, hi: f64| -> Vec<u64> {
        (0..ranges.len())
            .filter(|&i| ranges[i] >= lo && ranges[i] < hi)
            .map(|i| i as u64 + 1)
            .collect()
    };
    let near = lidar_rate(&frames, &ids(0.0, 20.0));
    let mid = lidar_rate(&frames, &ids(20.0, lidar_range + 0.5));
    let far = lidar_rate(&frames, &ids(lidar_range + 1.0, 1e9));
    assert!(near > 0.8, "near {near}");
    assert!(mid < near - 0.1, "near {near} mid {mid}");
    assert!(mid > 0.5, "mid {mid}");
    assert_eq!(far, 0.0, "detections beyond the LiDAR range");
}

#[test]
fn cameras_detect_objects_beyond_the_lidar_range() {
    let (objects, ranges) = range_ladder();
    let cfg = quiet_config();
    let (lr, cr) = (cfg.lidar.range, cfg.camera.range);
    let sim = Sim::from_objects(cfg, Rig::surround(), 4, objects);
    let frames: Vec<SimFrame> = sim.frames(200).collect();
    let beyond: Vec<u64> = (0..ranges.len())
        .filter(|&i| ranges[i] > lr + 5.0 && ranges[i] < cr - 5.0)
        .map(|i| i as u64 + 1)
        .collect();
    assert!(beyond.len() >= 5);
    assert_eq!(lidar_rate(&frames, &beyond), 0.0);
    let rate = camera_rate(&frames, &beyond);
    assert!(rate > 0.5, "camera rate beyond the LiDAR range {rate}");
    let past: Vec<u64> = (0..ranges.len())
        .filter(|&i| ranges[i] > cr)
        .map(|i| i as u64 + 1)
        .collect();
    assert_eq!(camera_rate(&frames, &past), 0.0);
}

#[test]
fn occlusion_hides_objects_behind_others() {
    // A truck at 10 m hides a car right behind it at 20 m; a car beside it is free. A car
    // at 10 m to the right hides most of a pedestrian behind it, only the lower part of a truck
    // behind it (the LiDAR sees over the car).
    let mut objects = vec![
        object(1, SimClass::Truck, 10.0, 0.0),
        object(2, SimClass::Car, 20.0, 0.0),
        object(3, SimClass::Car, 0.0, 20.0),
        object(4, SimClass::Car, 0.0, -10.0),
        object(5, SimClass::Pedestrian, 0.0, -14.0),
        object(6, SimClass::Truck, -0.0, -24.0),
    ];
    for o in &mut objects {
        o.yaw = PI / 2.0;
    }
    let boxes: Vec<Box3D> = objects.iter().map(|o| o.world_box(-1.8)).collect();
    let occ = occlusion(&boxes, [0.0, 0.0, 0.0]);
    assert_eq!(occ[0], 0.0);
    assert!(occ[1] > 0.9, "{occ:?}");
    assert_eq!(occ[2], 0.0);
    assert_eq!(occ[3], 0.0);
    assert!(occ[4] > 0.6 && occ[4] < 1.0, "{occ:?}");
    assert!(occ[5] > 0.1 && occ[5] < 0.5, "{occ:?}");
    let sim = Sim::from_objects(quiet_config(), Rig::surround(), 5, objects);
    let frames: Vec<SimFrame> = sim.frames(100).collect();
    assert!(lidar_rate(&frames, &[1]) > 0.8);
    assert_eq!(lidar_rate(&frames, &[2]), 0.0);
}

/// Each camera sees occlusion from where it is: with the front camera moved 12 m to the left
/// and turned 30° right, the car hidden from the LiDAR behind the truck is in plain view of that
/// camera, and only the camera detects it.
#[test]
fn cameras_see_occlusion_from_their_own_position() {
    let mut objects = vec![
        object(1, SimClass::Truck, 10.0, 0.0),
        object(2, SimClass::Car, 20.0, 0.0),
    ];
    for o in &mut objects {
        o.yaw = PI / 2.0;
    }
    let mut rig = Rig::surround();
    rig.cameras[0].pose.translation = [0.0, 12.0, -0.34];
    rig.cameras[0].pose.ypr_deg = Some([-30.0, 0.0, 0.0]);
    let sim = Sim::from_objects(quiet_config(), rig, 5, objects);
    let frames: Vec<SimFrame> = sim.frames(100).collect();
    let car = &frames[0].gt[1];
    assert!(
        car.boxes2d[0].is_some(),
        "the car is in the moved camera's image"
    );
    assert!(
        car.occluded > 0.9,
        "hidden from the LiDAR: {}",
        car.occluded
    );
    assert!(
        car.occluded_cam[0] < 0.3,
        "seen by the camera: {:?}",
        car.occluded_cam
    );
    assert_eq!(lidar_rate(&frames, &[2]), 0.0);
    assert!(
        camera_rate(&frames, &[2]) > 0.5,
        "{}",
        camera_rate(&frames, &[2])
    );
}

#[test]
fn writer_reader_round_trip_and_errors_name_file_and_line() {
    let dir = tmp("roundtrip");
    let frames = write_preset("highway", 11, 12, &dir);
    assert!(frames.iter().map(|f| f.dets3d.len()).sum::<usize>() > 50);
    let ds = read_dataset(&dir).unwrap();
    assert_eq!(ds.rig, Rig::surround());
    // The KITTI-style files have no velocity column: it reads back as 0.
    let mut written = frames.clone();
    for d in written.iter_mut().flat_map(|f| f.dets3d.iter_mut()) {
        d.velocity = [0.0, 0.0];
    }
    assert_eq!(ds.frames, written);

    // A bad number names the file and the line.
    let p = dir.join("det3d").join("0003.txt");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    assert!(lines.len() >= 2);
    lines[1] = {
        let mut t: Vec<&str> = lines[1].split(' ').collect();
        t[4] = "nan";
        t.join(" ")
    };
    std::fs::write(&p, lines.join("\n")).unwrap();
    let e = read_dataset(&dir).unwrap_err().to_string();
    assert!(e.contains("0003.txt:2:"), "{e}");
    // A missing field, an unknown class, a wrong frame number, a missing file.
    std::fs::write(&p, "3 car 0.5 1 2 3 4 5 6\n").unwrap();
    let e = read_dataset(&dir).unwrap_err().to_string();
    assert!(e.contains("0003.txt:1:") && e.contains("fields"), "{e}");
    std::fs::write(&p, "3 bus 0.5 1 2 3 4 5 6 0\n").unwrap();
    let e = read_dataset(&dir).unwrap_err().to_string();
    assert!(e.contains("bus"), "{e}");
    std::fs::write(&p, "\n\n4 car 0.5 1 2 3 4 5 6 0\n").unwrap();
    let e = read_dataset(&dir).unwrap_err().to_string();
    assert!(e.contains("0003.txt:3:") && e.contains("frame"), "{e}");
    std::fs::remove_file(&p).unwrap();
    let e = read_dataset(&dir).unwrap_err().to_string();
    assert!(e.contains("0003.txt"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn presets_make_busy_scenes() {
    // The crowd preset: 1000 objects, almost all in some camera's view at frame 0.
    let sim = Sim::new(SimConfig::preset("crowd").unwrap(), Rig::surround(), 1);
    assert_eq!(sim.objects.len(), 1000);
    let f = sim.frames(1).next().unwrap();
    let seen =
        f.gt.iter()
            .filter(|g| g.boxes2d.iter().any(Option::is_some))
            .count();
    assert!(seen >= 950, "{seen} of 1000 in view");
    // Highway: the ego moves 25 m/s.
    let sim = Sim::new(SimConfig::preset("highway").unwrap(), Rig::surround(), 1);
    let f: Vec<SimFrame> = sim.frames(11).collect();
    assert!((f[10].ego_pose[(0, 3)] - 25.0).abs() < 1e-9);
    // The KITTI rig works too: one camera.
    let sim = Sim::new(
        SimConfig::preset("urban-intersection").unwrap(),
        Rig::kitti(),
        1,
    );
    let f = sim.frames(1).next().unwrap();
    assert_eq!(f.dets2d.len(), 1);
    assert!(f.gt.iter().any(|g| g.boxes2d[0].is_some()));
}

/// Highway traffic keeps coming: after two minutes (a few kilometres) as many vehicles are
/// within the cameras' 100 m as at the start, the ones that re-entered have new ids, and no
/// vehicle vanishes in view. Without `wrap` the road empties.
#[test]
fn highway_traffic_keeps_coming() {
    let near = |f: &SimFrame| {
        let e = f.ego_from_world();
        f.gt.iter()
            .filter(|g| {
                let b = g.world.transformed(&e);
                b.center[0].hypot(b.center[1]) < 100.0
            })
            .map(|g| g.id)
            .collect::<std::collections::BTreeSet<u64>>()
    };
    let run = |wrap: bool| {
        let mut c = SimConfig::preset("highway").unwrap();
        if !wrap {
            for g in &mut c.groups {
                g.wrap = None;
            }
        }
        let sim = Sim::new(c, Rig::surround(), 1);
        let n0 = sim.objects.len() as u64;
        let frames: Vec<SimFrame> = sim.frames(1200).collect();
        (n0, frames)
    };
    let (n0, frames) = run(true);
    let (first, last) = (near(&frames[0]), near(&frames[1199]));
    // The six braking cars stay behind, and the wrap ranges are a little longer than the spawn
    // areas: the density settles a little lower.
    eprintln!(
        "{} near at the start, {} after 2 min",
        first.len(),
        last.len()
    );
    assert!(
        last.len() * 10 >= first.len() * 6,
        "{} near at the start, {} after 2 min",
        first.len(),
        last.len()
    );
    assert!(
        last.iter().any(|&id| id > n0),
        "re-entered objects get new ids"
    );
    for w in frames.windows(2) {
        // An id that leaves the 100 m circle was near its edge, not in the middle of the view.
        let e = w[0].ego_from_world();
        let now = near(&w[1]);
        for g in &w[0].gt {
            let b = g.world.transformed(&e);
            if b.center[0].hypot(b.center[1]) < 90.0 {
                assert!(now.contains(&g.id), "object {} vanished in view", g.id);
            }
        }
        let ids: std::collections::BTreeSet<u64> = w[1].gt.iter().map(|g| g.id).collect();
        assert_eq!(ids.len(), w[1].gt.len(), "ids are unique");
    }
    let (_, frames) = run(false);
    eprintln!("without wrap: {} after 2 min", near(&frames[1199]).len());
    assert!(
        near(&frames[1199]).len() * 4 < first.len(),
        "without wrap the road empties"
    );
}

/// One car driving around the static ego on a 15 m circle: it passes through every camera's
/// view, and keeps one track id with 2D matches in several cameras.
#[test]
fn track_keeps_its_id_across_cameras() {
    let rig = Rig::surround();
    let mut cfg = quiet_config();
    cfg.lidar.flip_prob = 0.0;
    let (r, v) = (15.0, 8.0);
    let car = SimObject {
        yaw: PI / 2.0,
        speed: v,
        motion: Motion::Turning,
        yaw_rate: v / r,
        ..object(1, SimClass::Car, r, 0.0)
    };
    let sim = Sim::from_objects(cfg, rig.clone(), 9, vec![car]);
    let tcfg = TrackerConfig::kitti();
    let mut tracker = Tracker::new(tcfg.clone(), rig.cameras());
    // One and a half turns.
    let n = (1.5 * 2.0 * PI * r / v / sim.config.frame_period) as usize;
    let mut ids: BTreeMap<u64, usize> = BTreeMap::new();
    let mut cams = std::collections::BTreeSet::new();
    let mut reported = 0;
    let mut gt_bearings = std::collections::BTreeSet::new();
    for f in sim.frames(n) {
        let e = f.gt_ego(&f.gt[0]);
        gt_bearings.insert(
            (e.center[1]
                .atan2(e.center[0])
                .to_degrees()
                .rem_euclid(360.0)
                / 60.0) as u32,
        );
        let out = tracker.step(&f.to_input(&tcfg));
        // The report nearest the car.
        let Some(t) = out.iter().min_by(|a, b| {
            let da = (a.ego.center[0] - e.center[0]).hypot(a.ego.center[1] - e.center[1]);
            let db = (b.ego.center[0] - e.center[0]).hypot(b.ego.center[1] - e.center[1]);
            da.total_cmp(&db)
        }) else {
            continue;
        };
        if (t.ego.center[0] - e.center[0]).hypot(t.ego.center[1] - e.center[1]) > 2.0 {
            continue;
        }
        reported += 1;
        *ids.entry(t.id).or_default() += 1;
        if let Some((c, _)) = t.matched2d {
            cams.insert(c);
        }
        if let UpdateKind::TwoD { camera } = t.last_update {
            cams.insert(camera);
        }
    }
    assert_eq!(gt_bearings.len(), 6, "the car went round: {gt_bearings:?}");
    assert!(reported as f64 > 0.8 * n as f64, "{reported} of {n} frames");
    let (best, count) = ids
        .iter()
        .max_by_key(|(_, c)| **c)
        .map(|(i, c)| (*i, *c))
        .unwrap();
    assert_eq!(ids.len(), 1, "the car's track changed id: {ids:?}");
    assert_eq!(count, reported, "track {best}");
    assert!(cams.len() >= 4, "2D matches in cameras {cams:?}");
}

/// The simulated 3D detections' velocities: the object's along its heading, with noise of
/// `[lidar] velocity_sigma` (0: exact).
#[test]
fn detection_velocities_follow_the_object_with_the_configured_noise() {
    let moving = |id: u64, y: f64| SimObject {
        speed: 12.0,
        motion: Motion::Straight,
        ..object(id, SimClass::Car, 15.0, y)
    };
    let spread = |sigma: f64| {
        let mut cfg = quiet_config();
        cfg.lidar.velocity_sigma = sigma;
        let sim = Sim::from_objects(
            cfg,
            Rig::surround(),
            5,
            vec![moving(1, -4.0), moving(2, 4.0)],
        );
        let errs: Vec<f64> = sim
            .frames(20)
            .flat_map(|f| f.dets3d)
            .map(|d| {
                // Both objects head along yaw 0.3 at 12 m/s (the platform is static).
                let want = [12.0 * 0.3f64.cos(), 12.0 * 0.3f64.sin()];
                (d.velocity[0] - want[0]).hypot(d.velocity[1] - want[1])
            })
            .collect();
        assert!(errs.len() > 20, "{} detections", errs.len());
        errs.iter().sum::<f64>() / errs.len() as f64
    };
    assert!(spread(0.0) < 1e-9);
    let noisy = spread(0.5);
    assert!(
        noisy > 0.3 && noisy < 1.5,
        "mean error {noisy} m/s at σ 0.5"
    );
}
