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
        /// A cooperative scene's roadside unit (`[roadside]`), with its own sensors.
        unit: Option<Unit>,
    },
}

/// A simulated roadside unit: its platform's frames and where its world lies in the vehicle's.
struct Unit {
    ds: Box<crate::dataset::sim::Dataset>,
    world_from_unit: nalgebra::Matrix4<f64>,
}

/// Where a cooperative simulated scene is put on the Earth (any place would do: the
/// simulator's world is flat and its own).
const SIM_MAP_ORIGIN: [f64; 3] = [48.137, 11.575, 520.0];
/// The roadside unit's site in a cooperative demo (the vehicle's is `demo`).
const UNIT_SITE: &str = "roadside";
/// The cooperative demo scores the vehicle against every object within this distance
/// (docs/results.md, "Cooperative tracking").
const REGION_M: f64 = 60.0;

/// What one platform replays: its frames, its cameras (in `dets2d` order), its LiDAR's name.
struct PlatformReplay {
    frames: std::sync::Arc<Vec<crate::tracking::tracker::FrameInput>>,
    cameras: Vec<crate::tracking::geometry::Camera>,
    lidar: String,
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
            let unit = sim.roadside()?.map(|u| Unit {
                world_from_unit: sim.world_from_roadside(&u),
                ds: Box::new(u.dataset(n)),
            });
            return Ok(Source::Sim {
                name: format!("{preset}-{seed}"),
                ds,
                unit,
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
            Source::Sim {
                name,
                unit: Some(_),
                ..
            } => format!(
                "simulated scene {name} (the vehicle, site demo, and a roadside unit, site \
                 {UNIT_SITE}; the vehicle scored against every object within {REGION_M} m)"
            ),
            Source::Sim { name, .. } => format!("simulated scene {name}"),
        }
    }

    /// The (vehicle's) platform's replay.
    fn replay(&self, cfg: &crate::tracking::config::TrackerConfig) -> PlatformReplay {
        match self {
            Source::Kitti { sequence, .. } => PlatformReplay {
                frames: std::sync::Arc::new(sequence.frames.clone()),
                cameras: vec![sequence.camera.clone()],
                lidar: "velodyne".into(),
            },
            Source::Sim { ds, .. } => sim_replay(ds, cfg),
        }
    }

    /// A cooperative scene's roadside unit.
    fn unit(&self) -> Option<&Unit> {
        match self {
            Source::Sim { unit, .. } => unit.as_ref(),
            Source::Kitti { .. } => None,
        }
    }

    /// The networked run's and the offline run's evaluations (and, for a cooperative scene, the
    /// vehicle's offline alone).
    /// `world_from_unit`: the unit's world → the vehicle's as the vehicle's tracker computes it
    /// from the two map frames (the offline run uses the same numbers).
    fn evaluate(
        &self,
        frames: &[crate::net::wire::TrackFrame],
        cfg: &crate::tracking::config::TrackerConfig,
        world_from_unit: &nalgebra::Matrix4<f64>,
    ) -> Result<(Report, Report, Option<Report>)> {
        match self {
            Source::Kitti { data, sequence, .. } => {
                let results = received_results(sequence, frames);
                let input = sequence_input(sequence, data, results)?;
                let network = evaluate_sequences(&[input], &Class::ALL)?;
                let loaded = std::slice::from_ref(sequence.as_ref());
                let (offline, _) = track_and_evaluate_loaded(loaded, data, cfg, &[])?;
                Ok((network, offline, None))
            }
            Source::Sim {
                name,
                ds,
                unit: Some(u),
            } => evaluate_cooperative(name, ds, (u, world_from_unit), frames, cfg),
            Source::Sim { name, ds, .. } => {
                use crate::app::offline::sim as se;
                let scene = se::SimScene::new(name.clone(), ds)?;
                let results = se::received_results(&scene, frames);
                let network =
                    se::evaluate_scenes(vec![se::scene_inputs(&scene, &results)?], &Class::ALL)?;
                let (offline, _) = se::track_and_evaluate_scene(&scene, cfg, &[])?;
                Ok((network, offline, None))
            }
        }
    }
}

/// A simulated platform's replay.
fn sim_replay(
    ds: &crate::dataset::sim::Dataset,
    cfg: &crate::tracking::config::TrackerConfig,
) -> PlatformReplay {
    PlatformReplay {
        frames: std::sync::Arc::new(ds.inputs(cfg)),
        cameras: ds.rig.cameras(),
        lidar: ds.rig.lidar.name.clone(),
    }
}

/// A cooperative scene's evaluations (docs/algorithm.md §12): the vehicle scored against every
/// object within [`REGION_M`] of it, networked (with the unit's track frames over Zenoh), offline
/// with the unit's reports of the same step, and offline alone.
fn evaluate_cooperative(
    name: &str,
    ds: &crate::dataset::sim::Dataset,
    (unit, world_from_unit): (&Unit, &nalgebra::Matrix4<f64>),
    frames: &[TrackFrame],
    cfg: &crate::tracking::config::TrackerConfig,
) -> Result<(Report, Report, Option<Report>)> {
    use crate::app::offline::cooperative as co;
    use crate::app::offline::sim as se;
    let region = co::region_scene(name, ds, REGION_M)?;
    let results = se::received_results(&region, frames);
    let network = se::evaluate_scenes(vec![se::scene_inputs(&region, &results)?], &Class::ALL)?;
    let own = se::SimScene::new(name, ds)?;
    let unit_reports = co::live_reports(&se::SimScene::new(UNIT_SITE, &unit.ds)?, cfg);
    let link = co::Link::default();
    let feed = co::RemoteFeed {
        reports: &unit_reports,
        world_from_unit,
        link: &link,
    };
    let with_unit = co::track_vehicle(&own, cfg, Some(feed));
    let offline = co::evaluate(std::slice::from_ref(&region), &[with_unit], cfg)?;
    let alone = co::track_vehicle(&own, cfg, None);
    let alone = co::evaluate(std::slice::from_ref(&region), &[alone], cfg)?;
    Ok((network, offline, Some(alone)))
}

/// The shared map frames of a cooperative scene: the vehicle's world at [`SIM_MAP_ORIGIN`],
/// the unit's where `world_from_unit` puts it (its translation; the simulator's worlds are
/// not turned against each other).
fn sim_maps(world_from_unit: &nalgebra::Matrix4<f64>) -> (MapConfig, MapConfig) {
    use crate::tracking::geodesy::{EnuFrame, Geodetic};
    let [lat, lon, alt] = SIM_MAP_ORIGIN;
    let t = world_from_unit.fixed_view::<3, 1>(0, 3).into_owned();
    let g = EnuFrame::new(Geodetic::new(lat, lon, alt)).to_geodetic(&t);
    let map = |world_origin: [f64; 3]| MapConfig {
        name: "map".into(),
        origin: SIM_MAP_ORIGIN,
        world_origin,
        world_rpy_deg: [0.0; 3],
    };
    (map(SIM_MAP_ORIGIN), map([g.lat_deg, g.lon_deg, g.alt_m]))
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
    /// A cooperative scene's vehicle tracked offline without the roadside unit.
    pub alone: Option<Report>,
    /// A cooperative scene's roadside unit's tracker status.
    pub unit_status: Option<Status>,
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

/// Runs the demo; `work` is a scratch folder (the data copy and the results). A cooperative
/// simulated scene (a preset with `[roadside]`) runs two platforms on the one peer mesh: the
/// roadside unit (site `roadside`) and the vehicle (site `demo`), each with its tracker and
/// sensors, both in one map frame, the vehicle's tracker taking the unit's track frames
/// (`[remote] tracks`); the monitor records the vehicle.
pub async fn run_demo(o: &DemoOptions, work: &Path) -> Result<DemoReport> {
    let mut cfg = ServiceConfig::kitti();
    if let Some(t) = &o.tracker {
        cfg.tracker = t.clone();
    }
    let source = Source::load(o, work, &cfg.tracker)?;
    let vehicle = source.replay(&cfg.tracker);
    let n = vehicle.frames.len();
    let names = std::sync::Arc::new(cfg.tracker.class_names());

    let port = crate::net::args::free_loopback_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let site = "demo";
    let tracker_args = ZenohArgs::loopback(site, vec![ep.clone()], vec![]);
    let peer = |site: &str| ZenohArgs::loopback(site, vec![], vec![ep.clone()]);
    let keys = tracker_args.keys();

    let unit_tracks = peer(UNIT_SITE).keys().tracks();
    let (scfg, unit_cfg, world_from_unit) = service_configs(o, &source, &cfg, unit_tracks)?;
    let tracker_session = tracker_args.open().await?;
    let tracker = TrackerService::start(tracker_session.clone(), keys.clone(), scfg).await?;
    let unit = match source.unit() {
        Some(u) => {
            let args = peer(UNIT_SITE);
            let session = args.open().await?;
            let service = TrackerService::start(session.clone(), args.keys(), unit_cfg).await?;
            Some((u, args, session, service))
        }
        None => None,
    };
    let monitor = peer(site).open().await?;
    let recorder = FrameCollector::start(&monitor, &keys).await?;
    let web = WebMonitor::start_if(&monitor, &keys, o.web).await?;

    let ro = replay_options(o);
    let kitti = matches!(source, Source::Kitti { .. });
    let mut tasks = Vec::new();
    if let Some((u, args, ..)) = &unit {
        // In lock-step the two platforms step in turn: the unit's sweep N after the vehicle's
        // step N − 1, the vehicle's after its tracker took the unit's frame N.
        let replay = sim_replay(&u.ds, &cfg.tracker);
        let unit_ro = ReplayOptions {
            pace_by: Some(keys.clone()),
            ..ro.clone()
        };
        let unit_keys = args.keys();
        let peer = || peer(UNIT_SITE);
        tasks.extend(spawn_replays(&peer, &unit_keys, &replay, &names, &unit_ro, kitti).await?);
    }
    let wait_remote = unit.as_ref().map(|_| UNIT_SITE.to_string());
    let vehicle_ro = ReplayOptions { wait_remote, ..ro };
    let mut vehicle_tasks =
        spawn_replays(&|| peer(site), &keys, &vehicle, &names, &vehicle_ro, kitti).await?;
    let lidar_task = vehicle_tasks.remove(0);

    let others = vehicle_tasks.into_iter().chain(tasks).collect();
    finish_replays(
        lidar_task,
        others,
        &recorder,
        progress_bar(o.progress, n),
        n,
    )
    .await?;
    let status = site_status(&monitor, &keys)
        .await?
        .ok_or_else(|| Error::Timeout("the tracker did not answer the status query".into()))?;
    let unit_status = match &unit {
        Some((_, args, ..)) => site_status(&monitor, &args.keys()).await?,
        None => None,
    };
    let frames = recorder.frames();
    if let Some(path) = &o.mcap {
        record_mcap(path, &frames, &status)?;
    }
    let (network, offline, alone) = source.evaluate(&frames, &cfg.tracker, &world_from_unit)?;
    let report = DemoReport {
        sequence: source.name(),
        network,
        offline,
        status,
        frames: frames.len(),
        map: frames.last().and_then(|f| f.map.clone()),
        alone,
        unit_status,
    };
    if let Some(w) = web {
        print_report(&report);
        hold_web(&w, o.web_hold).await;
        w.stop().await;
    }
    tracker.stop().await?;
    if let Some((_, _, session, service)) = unit {
        service.stop().await?;
        let _ = session.close().await;
    }
    for s in [&monitor, &tracker_session] {
        let _ = s.close().await;
    }
    Ok(report)
}

/// A site's tracker status, asked once (2 s to answer; `None`: no answer).
async fn site_status(
    session: &zenoh::Session,
    keys: &crate::net::keys::Keys,
) -> Result<Option<Status>> {
    Ok(query_status(session, keys, Duration::from_secs(2))
        .await?
        .into_iter()
        .next())
}

/// The trackers' service configurations: the vehicle's (a cooperative scene's with its map
/// frame and the unit's tracks, `unit_tracks`, as remote input), the unit's, and the unit's
/// world → the vehicle's as the vehicle's tracker computes it from the two map frames.
fn service_configs(
    o: &DemoOptions,
    source: &Source,
    cfg: &ServiceConfig,
    unit_tracks: String,
) -> Result<(ServiceConfig, ServiceConfig, nalgebra::Matrix4<f64>)> {
    let mut scfg = cfg.clone();
    scfg.service.first_track_id = Some(1);
    if o.lockstep {
        scfg.sync.deadline_ms = 10_000.0;
    }
    let mut unit_cfg = scfg.clone();
    if let Some(origin) = o.map_origin {
        scfg.frames.map = Some(source.map_config(origin)?);
    }
    let mut world_from_unit = nalgebra::Matrix4::identity();
    if let Some(u) = source.unit() {
        let (vehicle_map, unit_map) = sim_maps(&u.world_from_unit);
        scfg.frames.map = Some(vehicle_map);
        scfg.remote.tracks = Some(unit_tracks);
        unit_cfg.frames.map = Some(unit_map);
        if let (Some(ours), Some(theirs)) = (scfg.frames.map_frame(), unit_cfg.frames.map_frame()) {
            world_from_unit = crate::net::service::remote::world_from_world(&ours, &theirs);
        }
    }
    scfg.validate().map_err(Error::Config)?;
    Ok((scfg, unit_cfg, world_from_unit))
}

type ReplayTask = tokio::task::JoinHandle<Result<crate::app::replay::ReplayStats>>;

/// Waits for the vehicle's LiDAR replay (showing the frames received on `bar`), then for the
/// other replays, then up to a second for the last of the `n` track frames in flight.
async fn finish_replays(
    lidar: ReplayTask,
    others: Vec<ReplayTask>,
    recorder: &FrameCollector,
    bar: ProgressBar,
    n: usize,
) -> Result<()> {
    while !lidar.is_finished() {
        bar.set_position(recorder.len() as u64);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let tasks = std::iter::once(("lidar", lidar)).chain(others.into_iter().map(|t| ("sensor", t)));
    for (what, t) in tasks {
        t.await.map_err(|e| Error::Task {
            task: what,
            msg: e.to_string(),
        })??;
    }
    for _ in 0..50 {
        if recorder.len() >= n {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    bar.set_position(recorder.len() as u64);
    bar.finish_and_clear();
    Ok(())
}

/// Starts one platform's sensor replays, each on its own session: the LiDAR (the first task)
/// and one per camera.
async fn spawn_replays(
    peer: &dyn Fn() -> ZenohArgs,
    keys: &crate::net::keys::Keys,
    p: &PlatformReplay,
    names: &std::sync::Arc<Vec<String>>,
    ro: &ReplayOptions,
    kitti: bool,
) -> Result<Vec<ReplayTask>> {
    let mut camera_sessions = Vec::with_capacity(p.cameras.len());
    for _ in &p.cameras {
        camera_sessions.push(peer().open().await?);
    }
    let lidar_session = peer().open().await?;
    let replay = CameraReplays {
        keys,
        frames: &p.frames,
        names,
        options: ro,
        kitti,
    };
    let cam_tasks = replay
        .spawn(&p.cameras, camera_sessions, &lidar_session)
        .await?;
    let lidar_opts = ReplayOptions {
        sensor: p.lidar.clone(),
        wait_cameras: p.cameras.len(),
        ..ro.clone()
    };
    let (k2, f2, n2) = (keys.clone(), p.frames.clone(), names.clone());
    let lidar = tokio::spawn(async move {
        let r = replay_lidar(&lidar_session, &k2, &f2, &n2, &lidar_opts).await;
        let _ = lidar_session.close().await;
        r
    });
    let mut tasks = vec![lidar];
    tasks.extend(cam_tasks);
    Ok(tasks)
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
    /// 10–30 ms ± 5 ms: within the 50 ms tolerance of config/tracker.toml. In lock-step each
    /// camera starts once the tracker has the one before (`watch`: a session to ask it), so
    /// that the tracker numbers its cameras in the rig's order, as the offline run does (its
    /// ties between cameras go to the lower number).
    async fn spawn(
        &self,
        cameras: &[crate::tracking::geometry::Camera],
        sessions: Vec<zenoh::Session>,
        watch: &zenoh::Session,
    ) -> Result<Vec<tokio::task::JoinHandle<Result<crate::app::replay::ReplayStats>>>> {
        let mut tasks = Vec::with_capacity(cameras.len());
        for (c, (cam, session)) in cameras.iter().zip(sessions).enumerate() {
            if self.options.lockstep && c > 0 {
                let before = cameras[c - 1].name.clone();
                crate::app::replay::wait_for_status(
                    watch,
                    self.keys,
                    self.options.timeout,
                    &format!("camera {before} registered"),
                    |s| s.cameras.iter().any(|x| x.sensor == before),
                )
                .await?;
            }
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
        Ok(tasks)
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
    if let Some(u) = &r.unit_status {
        print!("{}", format_status(std::slice::from_ref(u)));
    }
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
    if let Some(a) = &r.alone {
        println!("\n== The vehicle alone, offline (without the roadside unit's tracks)");
        print!("{}", a.table());
    }
}
