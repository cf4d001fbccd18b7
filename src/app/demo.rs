//! `eagermot demo`: the whole networked system on one host. LiDAR, camera, tracker and monitor
//! run as separate Zenoh peers on loopback (explicit endpoints, no multicast), replaying the
//! KITTI val sequence bundled in `data/demo/kitti` (CC BY-NC-SA 3.0, see its README); at the
//! end the monitor's recording is evaluated against the bundled ground truth, beside the
//! offline run of the same tracker. With `--sim PRESET` it runs a simulated scene instead: one
//! camera peer per camera of the preset's rig (six on the surround rig), evaluated with the
//! simulator's ground truth (`crate::app::offline::sim`).

use crate::app::offline::kitti::{received_results, sequence_input, track_and_evaluate_loaded};
use crate::app::replay::{ReplayOptions, replay_camera, replay_lidar};
use crate::dataset::kitti::oxts::geo_velo_poses;
use crate::dataset::kitti::{Sources, load_sequence};
use crate::error::{Error, Result};
use crate::eval::{Class, Report, evaluate_sequences};
use crate::net::args::ZenohArgs;
use crate::net::monitor::{FrameCollector, format_status, query_status};
use crate::net::service::frames::MapConfig;
use crate::net::service::{ServiceConfig, TrackerService};
use crate::net::web::WebMonitor;
use crate::net::wire::{Status, TrackFrame};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The bundled sequence, embedded so that the binary runs anywhere.
const SEQ: &str = "0014";
const FILES: [(&str, &str); 10] = [
    (
        "calib/0014.txt",
        include_str!("../../data/demo/kitti/calib/0014.txt"),
    ),
    (
        "oxts/0014.txt",
        include_str!("../../data/demo/kitti/oxts/0014.txt"),
    ),
    (
        "label_02/0014.txt",
        include_str!("../../data/demo/kitti/label_02/0014.txt"),
    ),
    (
        "image_sizes.txt",
        include_str!("../../data/demo/kitti/image_sizes.txt"),
    ),
    (
        "detections/pointrcnn/car/0014.txt",
        include_str!("../../data/demo/kitti/detections/pointrcnn/car/0014.txt"),
    ),
    (
        "detections/pointrcnn/pedestrian/0014.txt",
        include_str!("../../data/demo/kitti/detections/pointrcnn/pedestrian/0014.txt"),
    ),
    (
        "detections/pointrcnn/cyclist/0014.txt",
        include_str!("../../data/demo/kitti/detections/pointrcnn/cyclist/0014.txt"),
    ),
    (
        "detections/rrc/car/0014.txt",
        include_str!("../../data/demo/kitti/detections/rrc/car/0014.txt"),
    ),
    (
        "detections/rrc/pedestrian/0014.txt",
        include_str!("../../data/demo/kitti/detections/rrc/pedestrian/0014.txt"),
    ),
    ("README.md", include_str!("../../data/demo/kitti/README.md")),
];

/// Demo settings.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Lock-step instead of 10 Hz real time.
    pub lockstep: bool,
    pub rate_hz: f64,
    /// Another data folder and sequence instead of the bundled one.
    pub data: Option<(PathBuf, String)>,
    /// A simulated scene instead: (preset, seed, frames; `None` = the preset's).
    pub sim: Option<(String, u64, Option<usize>)>,
    /// Tracker parameters instead of config/kitti.toml's (both runs, networked and offline).
    pub tracker: Option<crate::tracking::config::TrackerConfig>,
    pub progress: bool,
    /// Record the track frames and the final status the monitor received as this MCAP file
    /// (src/net/mcap.rs).
    pub mcap: Option<PathBuf>,
    /// Serve the live web monitor (src/net/web/) on this address during the replay, and after
    /// it, with the tracker still answering history queries, for `web_hold` (`None`: until
    /// Ctrl-C).
    pub web: Option<std::net::SocketAddr>,
    pub web_hold: Option<Duration>,
    /// A shared map frame's origin (latitude °, longitude °, height m): the KITTI replay's
    /// poses come from the oxts on the ellipsoid and the tracker publishes the map frame
    /// (docs/wire.md §3.7).
    pub map_origin: Option<[f64; 3]>,
}

/// What the demo replays.
enum Source {
    Kitti {
        data: PathBuf,
        sequence: Box<crate::dataset::kitti::Sequence>,
        /// Where the sequence's world is on the Earth, when it is replayed geo-referenced.
        anchor: Option<crate::dataset::kitti::oxts::WorldAnchor>,
    },
    Sim {
        name: String,
        ds: Box<crate::dataset::sim::Dataset>,
    },
}

impl Source {
    fn load(
        o: &DemoOptions,
        work: &Path,
        cfg: &crate::tracking::config::TrackerConfig,
    ) -> Result<Self> {
        if let Some((preset, seed, frames)) = &o.sim {
            let sim = crate::dataset::sim::Sim::from_preset(preset, None, *seed)?;
            let n = frames.unwrap_or(sim.config.frames);
            let ds = Box::new(sim.dataset(n));
            return Ok(Source::Sim {
                name: format!("{preset}-{seed}"),
                ds,
            });
        }
        let (data, seq) = match &o.data {
            Some((d, s)) => (d.clone(), s.clone()),
            None => {
                let d = work.join("kitti");
                write_bundled_data(&d)?;
                (d, SEQ.to_string())
            }
        };
        let mut sequence = Box::new(load_sequence(&Sources::kitti(&data), &seq, cfg)?);
        let anchor = match o.map_origin {
            Some(_) => Some(geo_reference(&mut sequence, &data)?),
            None => None,
        };
        Ok(Source::Kitti {
            data,
            sequence,
            anchor,
        })
    }

    /// The shared map frame of `[frames.map]` for this source's world, at `origin`.
    fn map_config(&self, origin: [f64; 3]) -> Result<MapConfig> {
        let Source::Kitti {
            anchor: Some(a), ..
        } = self
        else {
            return Err(Error::Config(
                "--map-origin: only a KITTI replay (its oxts) has a place on the Earth".into(),
            ));
        };
        Ok(MapConfig {
            name: "map".into(),
            origin,
            world_origin: [a.origin.lat_deg, a.origin.lon_deg, a.origin.alt_m],
            world_rpy_deg: a.rpy.map(f64::to_degrees),
        })
    }

    fn name(&self) -> String {
        match self {
            Source::Kitti { sequence, .. } => format!("KITTI sequence {}", sequence.name),
            Source::Sim { name, .. } => format!("simulated scene {name}"),
        }
    }

    /// The frames, the cameras (in `dets2d` order) and the LiDAR's name.
    fn replay(
        &self,
        cfg: &crate::tracking::config::TrackerConfig,
    ) -> (
        Vec<crate::tracking::tracker::FrameInput>,
        Vec<crate::tracking::geometry::Camera>,
        String,
    ) {
        match self {
            Source::Kitti { sequence, .. } => (
                sequence.frames.clone(),
                vec![sequence.camera.clone()],
                "velodyne".into(),
            ),
            Source::Sim { ds, .. } => (ds.inputs(cfg), ds.rig.cameras(), ds.rig.lidar.name.clone()),
        }
    }

    /// The networked run's and the offline run's evaluations.
    fn evaluate(
        &self,
        frames: &[crate::net::wire::TrackFrame],
        cfg: &crate::tracking::config::TrackerConfig,
    ) -> Result<(Report, Report)> {
        match self {
            Source::Kitti { data, sequence, .. } => {
                let results = received_results(sequence, frames);
                let input = sequence_input(sequence, data, results)?;
                let network = evaluate_sequences(&[input], &Class::ALL)?;
                let loaded = std::slice::from_ref(sequence.as_ref());
                let (offline, _) = track_and_evaluate_loaded(loaded, data, cfg, &[])?;
                Ok((network, offline))
            }
            Source::Sim { name, ds } => {
                use crate::app::offline::sim as se;
                let scene = se::SimScene::new(name.clone(), ds)?;
                let results = se::received_results(&scene, frames);
                let network =
                    se::evaluate_scenes(vec![se::scene_inputs(&scene, &results)?], &Class::ALL)?;
                let (offline, _) = se::track_and_evaluate_scene(&scene, cfg, &[])?;
                Ok((network, offline))
            }
        }
    }
}

/// What the demo measured.
pub struct DemoReport {
    pub sequence: String,
    pub network: Report,
    pub offline: Report,
    pub status: Status,
    pub frames: usize,
    /// The map frame of the last track frame received (with `map_origin`).
    pub map: Option<crate::net::wire::MapFrame>,
}

/// Replaces a KITTI sequence's poses by the geo-referenced ones from its oxts
/// ([`geo_velo_poses`]; the offline comparison then uses the same) and returns where its world
/// is on the Earth.
fn geo_reference(
    sequence: &mut crate::dataset::kitti::Sequence,
    data: &Path,
) -> Result<crate::dataset::kitti::oxts::WorldAnchor> {
    let path = data.join("oxts").join(format!("{}.txt", sequence.name));
    let oxts = crate::dataset::kitti::oxts::read_oxts(&path)?;
    let (poses, anchor) = geo_velo_poses(&oxts, &sequence.calib.tr_imu_velo)
        .ok_or_else(|| Error::Data(format!("{}: no usable record", path.display())))?;
    for (k, f) in sequence.frames.iter_mut().enumerate() {
        f.ego_pose = poses.get(k).or(poses.last()).copied();
    }
    sequence.poses = poses;
    Ok(anchor)
}

/// Writes the bundled data into `dir` (laid out like `data/kitti`).
pub fn write_bundled_data(dir: &Path) -> Result<()> {
    for (name, text) in FILES {
        let p = dir.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        std::fs::write(&p, text).map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

/// Runs the demo; `work` is a scratch folder (the data copy and the results).
pub async fn run_demo(o: &DemoOptions, work: &Path) -> Result<DemoReport> {
    let mut cfg = ServiceConfig::kitti();
    if let Some(t) = &o.tracker {
        cfg.tracker = t.clone();
    }
    let source = Source::load(o, work, &cfg.tracker)?;
    let (frames_in, cameras, lidar_name) = source.replay(&cfg.tracker);
    let n = frames_in.len();
    let names = cfg.tracker.class_names();

    let port = crate::net::args::free_loopback_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let site = "demo";
    let tracker_args = ZenohArgs::loopback(site, vec![ep.clone()], vec![]);
    let peer = || ZenohArgs::loopback(site, vec![], vec![ep.clone()]);
    let keys = tracker_args.keys();

    let mut scfg = cfg.clone();
    scfg.service.first_track_id = Some(1);
    if let Some(origin) = o.map_origin {
        scfg.frames.map = Some(source.map_config(origin)?);
        scfg.frames.validate().map_err(Error::Config)?;
    }
    if o.lockstep {
        scfg.sync.deadline_ms = 10_000.0;
    }
    let tracker_session = tracker_args.open().await?;
    let tracker = TrackerService::start(tracker_session.clone(), keys.clone(), scfg).await?;
    let monitor = peer().open().await?;
    let recorder = FrameCollector::start(&monitor, &keys).await?;
    let web = WebMonitor::start_if(&monitor, &keys, o.web).await?;
    let mut camera_sessions = Vec::with_capacity(cameras.len());
    for _ in &cameras {
        camera_sessions.push(peer().open().await?);
    }
    let lidar_session = peer().open().await?;

    let ro = replay_options(o);
    let frames_in = std::sync::Arc::new(frames_in);
    let names = std::sync::Arc::new(names);
    let replay = CameraReplays {
        keys: &keys,
        frames: &frames_in,
        names: &names,
        options: &ro,
        kitti: matches!(source, Source::Kitti { .. }),
    };
    let cam_tasks = replay.spawn(&cameras, camera_sessions);
    let lidar_opts = ReplayOptions {
        sensor: lidar_name,
        wait_cameras: cameras.len(),
        ..ro
    };
    let (k2, f2, n2) = (keys.clone(), frames_in.clone(), names.clone());
    let lidar_task =
        tokio::spawn(async move { replay_lidar(&lidar_session, &k2, &f2, &n2, &lidar_opts).await });

    let bar = progress_bar(o.progress, n);
    while !lidar_task.is_finished() {
        bar.set_position(recorder.len() as u64);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    lidar_task.await.map_err(|e| Error::Task {
        task: "lidar",
        msg: e.to_string(),
    })??;
    for t in cam_tasks {
        t.await.map_err(|e| Error::Task {
            task: "camera",
            msg: e.to_string(),
        })??;
    }
    // The last frames may still be in flight to the monitor.
    for _ in 0..50 {
        if recorder.len() >= n {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    bar.set_position(recorder.len() as u64);
    bar.finish_and_clear();
    let status = query_status(&monitor, &keys, Duration::from_secs(2))
        .await?
        .into_iter()
        .next()
        .ok_or_else(|| Error::Timeout("the tracker did not answer the status query".into()))?;
    let frames = recorder.frames();
    if let Some(path) = &o.mcap {
        record_mcap(path, &frames, &status)?;
    }
    let (network, offline) = source.evaluate(&frames, &cfg.tracker)?;
    let report = DemoReport {
        sequence: source.name(),
        network,
        offline,
        status,
        frames: frames.len(),
        map: frames.last().and_then(|f| f.map.clone()),
    };
    if let Some(w) = web {
        print_report(&report);
        hold_web(&w, o.web_hold).await;
        w.stop().await;
    }
    tracker.stop().await?;
    for s in [&monitor, &tracker_session] {
        let _ = s.close().await;
    }
    Ok(report)
}

/// Keeps the web monitor serving after the replay: until Ctrl-C, or for `hold` at most.
async fn hold_web(w: &WebMonitor, hold: Option<Duration>) {
    let interrupted = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::warn!("waiting for Ctrl-C: {e}");
            std::future::pending::<()>().await;
        }
    };
    match hold {
        Some(d) => {
            println!(
                "\nweb monitor: {} serves for {:.0} s more (or until Ctrl-C)",
                w.url(),
                d.as_secs_f64()
            );
            tokio::select! {
                _ = tokio::time::sleep(d) => {}
                _ = interrupted => {}
            }
        }
        None => {
            println!("\nweb monitor: {} serves until Ctrl-C", w.url());
            interrupted.await;
        }
    }
}

/// Writes the monitor's track frames and the status it got as an MCAP file.
fn record_mcap(path: &Path, frames: &[TrackFrame], status: &Status) -> Result<()> {
    let mut rec = crate::net::mcap::McapRecorder::create(path)?;
    for f in frames {
        rec.add_frame(f)?;
    }
    rec.add_status(status, crate::net::clock::wall_ns())?;
    rec.finish()
}

/// The replay options shared by the demo's LiDAR and cameras: lock-step, or real time from an
/// epoch 3 s ahead (so that every replay is up before its first frame).
fn replay_options(o: &DemoOptions) -> ReplayOptions {
    let now = crate::net::clock::wall_ns();
    ReplayOptions {
        lockstep: o.lockstep,
        rate_hz: o.rate_hz,
        epoch_ns: if o.lockstep {
            None
        } else {
            Some((now / 1_000_000_000 + 3) * 1_000_000_000)
        },
        timeout: Duration::from_secs(30),
        ..Default::default()
    }
}

/// What the demo's camera replays share.
struct CameraReplays<'a> {
    keys: &'a crate::net::keys::Keys,
    frames: &'a std::sync::Arc<Vec<crate::tracking::tracker::FrameInput>>,
    names: &'a std::sync::Arc<Vec<String>>,
    options: &'a ReplayOptions,
    /// The KITTI camera (else a simulated rig's).
    kitti: bool,
}

impl CameraReplays<'_> {
    /// One replay task per camera, each on its own session (closed when it ends). In real
    /// time the KITTI camera comes 30 ms ± 10 ms after the sweep, the simulated rig's cameras
    /// 10–30 ms ± 5 ms: within the 50 ms tolerance of config/tracker.toml.
    fn spawn(
        &self,
        cameras: &[crate::tracking::geometry::Camera],
        sessions: Vec<zenoh::Session>,
    ) -> Vec<tokio::task::JoinHandle<Result<crate::app::replay::ReplayStats>>> {
        let mut tasks = Vec::with_capacity(cameras.len());
        for (c, (cam, session)) in cameras.iter().zip(sessions).enumerate() {
            let (offset_ms, jitter_ms) = match (self.options.lockstep, self.kitti) {
                (true, _) => (0.0, 0.0),
                (false, true) => (30.0, 10.0),
                (false, false) => (10.0 + 4.0 * c as f64, 5.0),
            };
            let opts = ReplayOptions {
                sensor: cam.name.clone(),
                offset_ms,
                jitter_ms,
                seed: 1 + c as u64,
                ..self.options.clone()
            };
            let (k, f, nm) = (self.keys.clone(), self.frames.clone(), self.names.clone());
            let cam = cam.clone();
            tasks.push(tokio::spawn(async move {
                let r = replay_camera(&session, &k, &f, c, cam, &nm, &opts).await;
                let _ = session.close().await;
                r
            }));
        }
        tasks
    }
}

/// A progress bar of `n` track frames, hidden when `show` is off.
fn progress_bar(show: bool, n: usize) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(n as u64);
    b.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} track frames {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

/// Prints the demo's report.
pub fn print_report(r: &DemoReport) {
    println!(
        "{}: {} track frames received by the monitor\n",
        r.sequence, r.frames
    );
    print!("{}", format_status(std::slice::from_ref(&r.status)));
    if let Some(m) = &r.map {
        let t = m.from_world.translation;
        println!(
            "map frame {:?} (east-north-up at {:.6}°, {:.6}°, {:.2} m): the world's origin at \
             east {:.3} m, north {:.3} m, up {:.3} m",
            m.frame_id, m.origin[0], m.origin[1], m.origin[2], t[0], t[1], t[2]
        );
    }
    println!("\n== Networked run (LiDAR, camera(s), tracker, monitor as Zenoh peers on loopback)");
    print!("{}", r.network.table());
    println!("\n== The same tracker offline");
    print!("{}", r.offline.table());
}
