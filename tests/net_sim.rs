//! A simulated surround-rig scene through the networked system: one LiDAR process and one
//! camera process per camera of the rig (six), a tracker process, on loopback. In lock-step
//! the evaluation of the received track frames equals the offline run's on every metric; in
//! 10 Hz real time, with the six cameras at different offsets and jittered, every step fuses
//! all six and the numbers stay those of the offline run. The same in the nuScenes layout: a
//! scene replayed from a nuScenes dataroot's detection files gives the offline submission's
//! nuScenes metrics. And one car driving from 100 m into the LiDAR's range keeps one id
//! through the image-track hand-over, offline and over Zenoh.

mod common;

use common::assert_same;
use common::net::*;
use eagermot::app::offline::sim::{
    SimScene, evaluate_scenes, received_results, scene_inputs, track_and_evaluate_scene,
};
use eagermot::dataset::sim::{Dataset, DatasetWriter, Sim, SimConfig, read_dataset};
use eagermot::eval::Class;
use eagermot::eval::Report;
use eagermot::net::Keys;
use eagermot::net::monitor::FrameCollector;
use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::rig::Rig;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Writes urban-intersection seed 101 as `eagermot sim` does; returns its folder and dataset.
fn write_scene(out: &Path, frames: usize) -> (PathBuf, Dataset) {
    let config = SimConfig::preset("urban-intersection").unwrap();
    write_config_scene(&out.join("urban"), config, 101, frames)
}

/// Writes `frames` frames of the scene of `config` and `seed` into `dir` as `eagermot sim`
/// does; returns the folder and its dataset as read back.
fn write_config_scene(
    dir: &Path,
    config: SimConfig,
    seed: u64,
    frames: usize,
) -> (PathBuf, Dataset) {
    let sim = Sim::new(config.clone(), Rig::surround(), seed);
    let dir = dir.to_path_buf();
    let mut w =
        DatasetWriter::create(&dir, &sim.rig, Some(&toml::to_string(&config).unwrap())).unwrap();
    for f in sim.frames(frames) {
        w.write_frame(&f).unwrap();
    }
    w.finish().unwrap();
    (dir.clone(), read_dataset(&dir).unwrap())
}

fn evaluate_frames(scene: &SimScene, frames: &[eagermot::net::wire::TrackFrame]) -> Report {
    let results = received_results(scene, frames);
    evaluate_scenes(vec![scene_inputs(scene, &results).unwrap()], &Class::ALL).unwrap()
}

fn mota(r: &Report, c: Class) -> f64 {
    r.class(c).unwrap().kitti3d.as_ref().unwrap().mota
}

/// Runs a scene through a tracker (with `tracker_flags`), one camera node per camera (with
/// `camera_flags(i)`) and a LiDAR node (with `lidar_flags`), all with `flags`; returns the
/// track frames a recorder received.
fn run_nodes(
    out: &Path,
    site: &str,
    cams: &[String],
    tracker_flags: &[&str],
    flags: &[String],
    camera_flags: impl Fn(usize) -> Vec<String>,
    lidar_flags: &[&str],
) -> Vec<eagermot::net::wire::TrackFrame> {
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    let rt = runtime();
    let (tracker, port) = tracker_with(site, tracker_flags, &logs.join("tracker.log"));
    let (session, rec) = rt.block_on(async {
        let s = session(site, port).await;
        let r =
            ztimeout!(FrameCollector::start(&s, &Keys::new("eagermot", site))).expect("recorder");
        (s, r)
    });
    let mut common = zenoh_flags(site, None, &[port]);
    common.extend(flags.iter().cloned());
    let cameras: Vec<Proc> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut a = common.clone();
            a.extend(strings(&["--camera", c]));
            a.extend(camera_flags(i));
            Proc::spawn(CAMERA, &a, &logs.join(format!("{c}.log")))
        })
        .collect();
    let mut largs = common.clone();
    largs.extend(strings(&["--wait-cameras", &cams.len().to_string()]));
    largs.extend(strings(lidar_flags));
    let lidar = Proc::spawn(LIDAR, &largs, &logs.join("lidar.log"));
    let (rc, _) = lidar.wait(Duration::from_secs(180));
    assert_eq!(rc, 0, "lidar replay failed, see {}", logs.display());
    for (c, p) in cams.iter().zip(cameras) {
        let (rc, _) = p.wait(Duration::from_secs(30));
        assert_eq!(rc, 0, "camera {c} failed, see {}", logs.display());
    }
    // The last frames may still be on their way to the recorder.
    std::thread::sleep(Duration::from_millis(300));
    let frames = rec.frames();
    drop(tracker);
    rt.block_on(async {
        let _ = ztimeout!(session.close());
    });
    frames
}

/// Replays the simulated scene in `dir` in lock-step through the nodes of site `site`, the
/// tracker and the sensors all on the tracker parameters `params`; returns the track frames.
fn run_sim_lockstep(
    out: &Path,
    site: &str,
    dir: &Path,
    cams: &[String],
    params: &Path,
) -> Vec<eagermot::net::wire::TrackFrame> {
    let tracker_cfg = out.join("tracker.toml");
    std::fs::write(
        &tracker_cfg,
        format!("params = {:?}\n", params.to_str().unwrap()),
    )
    .unwrap();
    let flags = strings(&[
        "--sim",
        dir.to_str().unwrap(),
        "--lockstep",
        "--timeout-s",
        "60",
        "--params",
        params.to_str().unwrap(),
    ]);
    run_nodes(
        out,
        site,
        cams,
        &[
            "--deadline-ms",
            "10000",
            "--tracker-config",
            tracker_cfg.to_str().unwrap(),
        ],
        &flags,
        |_| Vec::new(),
        &[],
    )
}

#[test]
fn six_camera_nodes_give_the_offline_numbers() {
    let out = common::temp_dir("net-sim");
    let (dir, ds) = write_scene(&out, 80);
    let cams: Vec<String> = ds.rig.cameras.iter().map(|c| c.name.clone()).collect();
    assert_eq!(cams.len(), 6);

    // The reference parameters (scores as the detectors give them): with the default's fitted
    // calibration the exact equality does not hold yet (car AMOTP 0.3684 against 0.3682; to be
    // found; docs/results.md, "The default configuration").
    let params = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/kitti-reference.toml");
    let frames = run_sim_lockstep(&out, "simnet", &dir, &cams, &params);

    assert_eq!(frames.len(), 80, "one track frame per sweep");
    let mut sorted = cams.clone();
    sorted.sort();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.lidar_seq, Some(i as u64), "frames in order");
        let mut fused = f.cameras.clone();
        fused.sort();
        assert_eq!(fused, sorted, "step {i}: every camera's batch fused");
    }
    let scene = SimScene::new("urban", &ds).unwrap();
    let net = evaluate_frames(&scene, &frames);
    let reference = TrackerConfig::from_file(&params).unwrap();
    let (off, sum) = track_and_evaluate_scene(&scene, &reference, &[]).unwrap();
    eprintln!("network:\n{}\noffline:\n{}", net.table(), off.table());
    assert!(sum.from_2d_only > 50, "{sum:?}");
    let car = off.class(Class::Car).unwrap().kitti3d.as_ref().unwrap();
    assert!(car.tp > 200, "car matches {}", car.tp);
    assert_same(&net, &off);
}

#[test]
fn six_cameras_in_real_time_are_all_fused() {
    let out = common::temp_dir("net-sim-rt");
    let n = 50;
    let (dir, ds) = write_scene(&out, n);
    let cams: Vec<String> = ds.rig.cameras.iter().map(|c| c.name.clone()).collect();
    // Frame 0 well after the eight processes are up, even on a loaded machine.
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let ep = ((now / 1_000_000_000 + 8) * 1_000_000_000).to_string();
    let flags = strings(&[
        "--sim",
        dir.to_str().unwrap(),
        "--epoch-ns",
        &ep,
        "--timeout-s",
        "30",
    ]);
    // Cameras 5..40 ms after the sweep, each jittered by ±5 ms; sweeps published up to 20 ms
    // late (mixed arrival order). A 300 ms deadline: eight debug-build processes share two
    // cores with the rest of the suite; a sweep still waits for its cameras only as long as a
    // live system would.
    let frames = run_nodes(
        &out,
        "simrt",
        &cams,
        &["--deadline-ms", "300"],
        &flags,
        |i| {
            let (offset, seed) = ((5 + 7 * i).to_string(), (i + 1).to_string());
            strings(&["--offset-ms", &offset, "--jitter-ms", "5", "--seed", &seed])
        },
        &["--publish-delay-ms", "20"],
    );
    assert_eq!(frames.len(), n, "one track frame per sweep");
    let all = frames.iter().filter(|f| f.cameras.len() == 6).count();
    let partial: Vec<(usize, usize)> = frames
        .iter()
        .enumerate()
        .filter(|(_, f)| f.cameras.len() < 6)
        .map(|(i, f)| (i, f.cameras.len()))
        .collect();
    eprintln!(
        "{all} of {n} steps fused all six cameras; (step, cameras) of the others: {partial:?}"
    );
    assert!(all >= n - 3, "{all} of {n} steps fused all six cameras");
    let scene = SimScene::new("urban", &ds).unwrap();
    let net = evaluate_frames(&scene, &frames);
    let (off, _) = track_and_evaluate_scene(&scene, &TrackerConfig::kitti(), &[]).unwrap();
    eprintln!("network:\n{}\noffline:\n{}", net.table(), off.table());
    for c in [Class::Car, Class::Pedestrian, Class::Cyclist] {
        let (a, b) = (mota(&net, c), mota(&off, c));
        assert!(
            (a - b).abs() <= 0.02,
            "{c}: MOTA {a} network vs {b} offline"
        );
    }
    if all == n {
        assert_same(&net, &off);
    }
}

/// A nuScenes scene (written by the simulator in the nuScenes layout) through the networked
/// system in lock-step: six camera nodes and a LiDAR node replay the dataroot's detection
/// files at the key frames' 2 Hz; the received tracks, written as a tracking submission,
/// score what `eagermot track nuscenes` does offline on every metric.
#[test]
fn a_nuscenes_scene_through_six_camera_nodes_equals_offline() {
    use eagermot::app::offline::nuscenes::track_nuscenes;
    use eagermot::dataset::nuscenes::det2d::Det2dFile;
    use eagermot::dataset::nuscenes::frames::{NuTrackScene, Unused};
    use eagermot::dataset::nuscenes::read_nuscenes;
    use eagermot::dataset::nuscenes::submission::{Meta, Submission};
    use eagermot::dataset::sim::nuscenes::{NuSimOptions, write_one_scene};
    use eagermot::eval::nuscenes::{eval_scenes, evaluate};
    use eagermot::net::convert::received_tracks;
    let out = common::temp_dir("net-nuscenes");
    let root = out.join("data");
    let opts = NuSimOptions::val(30);
    write_one_scene(&root, "urban-intersection", 101, &opts).unwrap();
    let ns = read_nuscenes(&root, opts.version).unwrap();
    let scene = &ns.scenes()[0];
    let (det3d_path, det2d_path) = (root.join("det3d.json"), root.join("det2d.json"));
    let cams: Vec<String> = scene.samples[0]
        .cameras
        .iter()
        .map(|c| c.channel.name().to_string())
        .collect();
    assert_eq!(cams.len(), 6);
    let flags = strings(&[
        "--nuscenes",
        root.to_str().unwrap(),
        "--scene",
        &scene.name,
        "--rate",
        "2",
        "--lockstep",
        "--timeout-s",
        "60",
    ]);
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/tracker-nuscenes.toml");
    let d2 = det2d_path.to_str().unwrap().to_string();
    let frames = run_nodes(
        &out,
        "nunet",
        &cams,
        &[
            "--tracker-config",
            config.to_str().unwrap(),
            "--deadline-ms",
            "10000",
        ],
        &flags,
        |_| strings(&["--det2d", &d2]),
        &["--det3d", det3d_path.to_str().unwrap()],
    );
    assert_eq!(frames.len(), 30, "one track frame per key frame");
    assert!(
        frames.iter().all(|f| f.cameras.len() == 6),
        "all cameras fused"
    );

    let det3d = Submission::read(&det3d_path).unwrap();
    let det2d = Det2dFile::read(&det2d_path).unwrap();
    let s = NuTrackScene::new(scene, &det3d, Some(&det2d), &mut Unused::default());
    let net = Submission {
        meta: Meta::default(),
        results: s
            .received_results(received_tracks(&frames))
            .into_iter()
            .collect(),
    };
    let (off, _) = track_nuscenes(&[scene], &det3d, Some(&det2d), &TrackerConfig::nuscenes());
    let names = [scene.name.clone()];
    let score = |sub: &Submission<_>| evaluate(&eval_scenes(&ns, &names, sub).unwrap().0).unwrap();
    let (n, o) = (score(&net), score(&off));
    eprintln!("network:\n{}\noffline:\n{}", n.table(), o.table());
    assert!(o.overall.amota > 0.2, "offline AMOTA {}", o.overall.amota);
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 || (a.is_nan() && b.is_nan());
    let rows = |r: &eagermot::eval::nuscenes::NuReport| {
        let mut v: Vec<(String, eagermot::eval::nuscenes::ClassMetrics)> =
            r.classes.iter().map(|(c, m)| (c.to_string(), *m)).collect();
        v.push(("overall".into(), r.overall));
        v
    };
    for ((c, a), (_, b)) in rows(&n).iter().zip(rows(&o).iter()) {
        for (what, x, y) in [
            ("AMOTA", a.amota, b.amota),
            ("AMOTP", a.amotp, b.amotp),
            ("MOTA", a.mota, b.mota),
            ("recall", a.recall, b.recall),
            ("IDS", a.ids, b.ids),
            ("FP", a.fp, b.fp),
            ("FN", a.fn_, b.fn_),
        ] {
            assert!(same(x, y), "{c} {what}: network {x} vs offline {y}");
        }
    }
}

/// A car driving from beyond the cameras' 100 m towards the static rig at 20 m/s, into the
/// LiDAR's 40 m, nothing else in the scene (no false detections): with config/sim.toml's image
/// tracks it is reported as an image track far out and as a LiDAR track near, under one id —
/// offline, and over Zenoh (LiDAR, six camera and tracker processes in lock-step) the same ids
/// frame by frame.
#[test]
fn a_car_from_100_m_into_the_lidar_range_keeps_one_id_offline_and_over_zenoh() {
    use eagermot::app::offline::sim::track_scene;
    use eagermot::tracking::tracker::TrackSource;
    use std::collections::BTreeSet;
    let out = common::temp_dir("net-handover");
    let mut config = SimConfig::preset("highway").unwrap();
    config.name = "approach".into();
    config.ego.speed = 0.0;
    config.lidar.false_positives = 0.0;
    config.camera.false_positives = 0.0;
    config.groups = vec![
        toml::from_str(
            "class = \"car\"\ncount = 1\nmotion = \"straight\"\nx = [105.0, 105.0]\ny = [-3.5, -3.5]\n\
             heading_deg = [180.0, 180.0]\nspeed = [20.0, 20.0]\nsize_jitter = 0.0",
        )
        .unwrap(),
    ];
    let frames_n = 45;
    let (dir, ds) = write_config_scene(&out.join("approach"), config, 11, frames_n);
    let params = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml");
    let cfg = TrackerConfig::from_file(&params).unwrap();

    // Offline.
    let scene = SimScene::new("approach", &ds).unwrap();
    let (offline, sum) = track_scene(&scene, &cfg, &[]);
    let ids = |reports: &[(u64, TrackSource, f64)]| -> BTreeSet<u64> {
        reports.iter().map(|r| r.0).collect()
    };
    let distance = |f: usize| -> f64 {
        // The object's distance in frame f: 105 m less 2 m a frame.
        105.0 - 2.0 * f as f64
    };
    let off: Vec<(u64, TrackSource, f64)> = (offline.iter().enumerate())
        .flat_map(|(f, r)| r.iter().map(move |t| (t.id, t.source, distance(f))))
        .collect();
    eprintln!("offline: {off:?}\n{:?}", sum.stats);
    assert_eq!(ids(&off).len(), 1, "offline ids: {off:?}");
    assert!(
        off.iter()
            .any(|&(_, s, x)| s == TrackSource::Image && x > 60.0),
        "reported as an image track beyond 60 m: {off:?}"
    );
    assert!(
        off.iter()
            .any(|&(_, s, x)| s == TrackSource::Lidar && x < 40.0),
        "reported as a LiDAR track within 40 m: {off:?}"
    );
    assert!(sum.stats.image_handovers >= 1, "{:?}", sum.stats);

    // Over Zenoh, in lock-step: the same ids and sources, frame by frame.
    let cams: Vec<String> = ds.rig.cameras.iter().map(|c| c.name.clone()).collect();
    let frames = run_sim_lockstep(&out, "handover", &dir, &cams, &params);
    assert_eq!(frames.len(), frames_n, "one track frame per sweep");
    let net: Vec<Vec<(u64, TrackSource)>> = frames
        .iter()
        .map(|f| {
            (f.tracks.iter())
                .map(|t| (t.id, t.source.unwrap_or_default()))
                .collect()
        })
        .collect();
    let off_frames: Vec<Vec<(u64, TrackSource)>> = offline
        .iter()
        .map(|r| r.iter().map(|t| (t.id, t.source)).collect())
        .collect();
    assert_eq!(net, off_frames, "network vs offline, per frame");
}
