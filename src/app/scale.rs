//! The fleet scale run (docs/results.md, "Scale"): N simulated sites behind one Zenoh router,
//! each a LiDAR and six cameras (the surround rig) publishing a live scene at 10 Hz in real
//! time to its own tracker process, and one fleet monitor subscribed to every site's tracks.
//!
//! It measures, per N, the track frames published and received by the monitor, the end-to-end
//! latency (the last input of a step published → the monitor holding its decoded track frame,
//! both on this machine's clock), and the CPU and memory of the trackers, the router and this
//! process (the sensors and the monitor). The sensors and the monitor are Zenoh sessions of
//! this process; the router and the trackers are processes of their own, so that their CPU and
//! memory are theirs.

use crate::app::procfs::{TICKS_PER_S, cpu_ticks, status_kib};
use crate::app::replay::{image_msgs, sleep_until_wall, sweep_msgs, wait_for_trackers};
use crate::app::sensors::{Sensors, Sessions};
use crate::dataset::sim::{Sim, SimConfig};
use crate::error::{Error, Result};
use crate::net::ZenohArgs;
use crate::net::clock::wall_ns;
use crate::net::keys::Keys;
use crate::net::monitor::query_status;
use crate::net::wire::{self, Box2DMsg, Box3DMsg, Limits, Pose, Status, TrackFrame};
use crate::tracking::config::TrackerConfig;
use crate::tracking::geometry::Camera;
use crate::tracking::rig::Rig;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const PERIOD_NS: u64 = 100_000_000;

/// What to run.
#[derive(Debug, Clone)]
pub struct ScaleOptions {
    pub sites: usize,
    /// Frames each site publishes (10 Hz).
    pub frames: u64,
    /// Each site's first frames, not measured (sessions settling).
    pub warmup: u64,
    /// The simulator preset of every site.
    pub preset: String,
    /// Distinct simulated scenes (site `i` publishes scene `i mod scenes`).
    pub scenes: usize,
    /// How the sensors of a site share sessions.
    pub sessions: Sessions,
    /// How the sites reach each other and the monitor.
    pub topology: Topology,
    /// Bound of every wait (start-up, a site's tracker, the last frames).
    pub timeout: Duration,
}

impl Default for ScaleOptions {
    fn default() -> Self {
        Self {
            sites: 10,
            frames: 300,
            warmup: 50,
            preset: "highway".into(),
            scenes: 10,
            sessions: Sessions::PerSensor,
            topology: Topology::Router,
            timeout: Duration::from_secs(60),
        }
    }
}

/// How the nodes connect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    /// Every node a client of one router (config/zenoh/router.json5, client.json5).
    Router,
    /// No router: each tracker listens as a peer (config/zenoh/peer-loopback.json5), its
    /// sensors connect to it, the monitor connects to every tracker (a vehicle's LAN).
    Direct,
}

/// The programs and configuration files the run starts.
#[derive(Debug, Clone)]
pub struct Programs {
    pub router: PathBuf,
    pub tracker: PathBuf,
    /// The repository's `config/` folder (tracker.toml, zenoh/router.json5, zenoh/client.json5).
    pub config: PathBuf,
    /// Where the processes' logs go.
    pub logs: PathBuf,
}

/// One row of the scale table.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleReport {
    pub sites: usize,
    pub sessions: Sessions,
    pub topology: Topology,
    /// Steps published after the warm-up, over all sites.
    pub published: u64,
    /// Of those, the track frames the monitor received.
    pub received: u64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    /// The trackers' own latency (input complete → track frame published, their status), p50,
    /// median over the sites, ms.
    pub tracker_p50_ms: f64,
    /// CPU of one tracker process, mean over the sites, % of one core.
    pub tracker_cpu_pct: f64,
    pub router_cpu_pct: f64,
    /// This process (every site's sensors and the monitor), % of one core.
    pub local_cpu_pct: f64,
    /// Resident memory of one tracker process, mean, MiB.
    pub tracker_rss_mib: f64,
    pub router_rss_mib: f64,
    /// Camera batches that missed their step (the trackers' `dropped` and `missed`).
    pub camera_misses: u64,
}

/// A frame of a simulated scene as its sensors publish it.
struct Step {
    images: Vec<Vec<Box2DMsg>>,
    pose: Pose,
    boxes: Vec<Box3DMsg>,
}

/// A simulated scene: the rig's sensors and the frames.
struct Scene {
    lidar: String,
    cameras: Vec<Camera>,
    steps: Vec<Step>,
}

/// Simulates `frames` frames of `preset` (seed `seed`) on the surround rig.
fn simulate(preset: &str, seed: u64, frames: u64) -> Result<Scene> {
    let sim = Sim::new(SimConfig::load(preset)?, Rig::surround(), seed);
    let cfg = TrackerConfig::kitti();
    let names = cfg.class_names();
    let n_cams = sim.cameras().len();
    let steps = sim
        .frames(usize::try_from(frames).unwrap_or(usize::MAX))
        .map(|f| {
            let input = f.to_input(&cfg);
            let (pose, boxes) = sweep_msgs(&input, &names);
            let images = (0..n_cams).map(|c| image_msgs(&input, c, &names)).collect();
            Step {
                images,
                pose,
                boxes,
            }
        })
        .collect();
    Ok(Scene {
        lidar: sim.rig.lidar.name.clone(),
        cameras: sim.cameras().to_vec(),
        steps,
    })
}

/// The router (if any) and the trackers, killed when dropped.
struct Fleet {
    router: Option<Child>,
    trackers: Vec<Child>,
    /// The endpoint each site's nodes connect to.
    endpoints: Vec<String>,
    topology: Topology,
}

impl Fleet {
    /// The Zenoh flags of site `i`'s sensors (`None`: the monitor's, reaching every site).
    fn client(&self, p: &Programs, site: Option<usize>) -> ZenohArgs {
        let file = match self.topology {
            Topology::Router => "client.json5",
            Topology::Direct => "peer-loopback.json5",
        };
        let connect = match (site, self.topology) {
            (Some(i), _) => vec![self.endpoints[i].clone()],
            (None, Topology::Router) => self.endpoints.iter().take(1).cloned().collect(),
            (None, Topology::Direct) => self.endpoints.clone(),
        };
        ZenohArgs {
            config: Some(p.config.join("zenoh").join(file)),
            connect,
            no_multicast_scouting: true,
            site: site.map_or("*".into(), site_name),
            ..ZenohArgs::default()
        }
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        for c in self.trackers.iter_mut().chain(self.router.as_mut()) {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn site_name(i: usize) -> String {
    format!("s{i:03}")
}

/// A program with its log file and its Zenoh configuration (`config/zenoh/<zenoh>`).
fn spawn(p: &Programs, program: &Path, zenoh: &str, log: &str, args: &[String]) -> Result<Child> {
    let log_path = p.logs.join(log);
    let log = std::fs::File::create(&log_path).map_err(|e| Error::io(&log_path, e))?;
    Command::new(program)
        .arg("--config")
        .arg(p.config.join("zenoh").join(zenoh))
        .args(["--no-multicast-scouting"])
        .args(args)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .map_err(|e| Error::io(program, e))
}

fn free_endpoint() -> Result<(u16, String)> {
    let port = crate::net::args::free_loopback_port()?;
    Ok((port, format!("tcp/127.0.0.1:{port}")))
}

fn flags(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Starts the router (with [`Topology::Router`]) on a free loopback port, then one tracker per
/// site, a client of the router or a peer listening on its own port; every process stops by
/// itself after `run_for_s`.
fn start_fleet(p: &Programs, sites: usize, topology: Topology, run_for_s: u64) -> Result<Fleet> {
    let run_for = run_for_s.to_string();
    let mut fleet = Fleet {
        router: None,
        trackers: Vec::new(),
        endpoints: Vec::new(),
        topology,
    };
    let (port, endpoint) = free_endpoint()?;
    if topology == Topology::Router {
        let args = flags(&["--listen", &endpoint, "--run-for-s", &run_for]);
        fleet.router = Some(spawn(p, &p.router, "router.json5", "router.log", &args)?);
        wait_listening(port, Duration::from_secs(20))?;
    }
    let tracker_toml = p.config.join("tracker.toml");
    for i in 0..sites {
        let site = site_name(i);
        let mut args = flags(&["--site", &site, "--run-for-s", &run_for, "--tracker-config"]);
        args.push(tracker_toml.to_string_lossy().into_owned());
        let log = format!("tracker-{site}.log");
        let (file, port, endpoint) = match topology {
            Topology::Router => ("client.json5", None, endpoint.clone()),
            Topology::Direct => {
                let (port, endpoint) = free_endpoint()?;
                ("peer-loopback.json5", Some(port), endpoint)
            }
        };
        let role = if port.is_some() {
            "--listen"
        } else {
            "--connect"
        };
        args.extend(flags(&[role, &endpoint]));
        fleet
            .trackers
            .push(spawn(p, &p.tracker, file, &log, &args)?);
        if let Some(port) = port {
            wait_listening(port, Duration::from_secs(20))?;
        }
        fleet.endpoints.push(endpoint);
    }
    Ok(fleet)
}

fn wait_listening(port: u16, timeout: Duration) -> Result<()> {
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        if t0.elapsed() > timeout {
            return Err(Error::Timeout(format!("nothing listens on port {port}")));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

/// What the fleet monitor received: (site, capture time, wall time of arrival).
type Arrivals = Arc<Mutex<Vec<(String, u64, u64)>>>;

/// The fleet monitor: subscribes to every site's tracks and notes each decoded frame's arrival.
async fn subscribe_all(
    session: &zenoh::Session,
) -> Result<(zenoh::pubsub::Subscriber<()>, Arrivals)> {
    let arrivals: Arrivals = Arc::default();
    let a = arrivals.clone();
    let sub = session
        .declare_subscriber(Keys::new("eagermot", "*").tracks())
        .callback(move |s: zenoh::sample::Sample| {
            let bytes = s.payload().to_bytes();
            if let Ok(f) = wire::decode::<TrackFrame>(&bytes, &Limits::default()) {
                let now = wall_ns();
                if let Ok(mut v) = a.lock() {
                    v.push((f.site, f.capture_ns, now));
                }
            }
        })
        .await
        .map_err(Error::zenoh)?;
    Ok((sub, arrivals))
}

/// Publishes a site's frames in real time: frame `k` at `start + offset + k · 100 ms`, the six
/// cameras' batches then the sweep, stamped with that time. Returns each frame's capture time
/// and when its last input was published (wall ns).
async fn publish_site(
    sensors: &mut Sensors,
    scene: &Scene,
    start_ns: u64,
    frames: u64,
) -> Result<Vec<(u64, u64)>> {
    let mut done = Vec::with_capacity(frames as usize);
    for k in 0..frames {
        let step = &scene.steps[k as usize % scene.steps.len().max(1)];
        let capture = start_ns + k * PERIOD_NS;
        sleep_until_wall(capture).await;
        for (cam, boxes) in sensors.cameras.iter_mut().zip(&step.images) {
            cam.publish(capture, boxes.clone()).await?;
        }
        sensors
            .lidar
            .publish(capture, step.pose, step.boxes.clone())
            .await?;
        done.push((capture, wall_ns()));
    }
    Ok(done)
}

/// CPU ticks and memory of the router, the trackers and this process at one moment.
#[derive(Debug, Clone, Default)]
struct Usage {
    at: Option<Instant>,
    router: u64,
    trackers: Vec<u64>,
    local: u64,
}

fn usage(fleet: &Fleet) -> Usage {
    let ticks = |c: &Child| cpu_ticks(&c.id().to_string()).unwrap_or(0);
    Usage {
        at: Some(Instant::now()),
        router: fleet.router.as_ref().map_or(0, ticks),
        trackers: fleet.trackers.iter().map(ticks).collect(),
        local: cpu_ticks("self").unwrap_or(0),
    }
}

fn rss_mib(c: &Child) -> f64 {
    status_kib(&c.id().to_string(), "VmRSS").unwrap_or(0) as f64 / 1024.0
}

/// Runs the fleet of `o.sites` sites; returns the table row.
pub async fn scale(p: &Programs, o: &ScaleOptions) -> Result<ScaleReport> {
    let scenes = (0..o.scenes.clamp(1, o.sites.max(1)))
        .map(|i| simulate(&o.preset, i as u64 + 1, o.frames))
        .collect::<Result<Vec<_>>>()?;
    let run_for = o.timeout.as_secs() * 3 + o.frames / 10 + o.sites as u64;
    let fleet = start_fleet(p, o.sites, o.topology, run_for)?;
    let monitor = fleet.client(p, None).open().await?;
    let (_sub, arrivals) = subscribe_all(&monitor).await?;
    // Every tracker has opened its session: the sensors then connect to a router that is not
    // busy accepting them.
    wait_for_trackers(&monitor, &Keys::new("eagermot", "*"), o.sites, o.timeout).await?;
    let mut sensors = Vec::with_capacity(o.sites);
    let scenes = Arc::new(scenes);
    for i in 0..o.sites {
        let (args, sc) = (fleet.client(p, Some(i)), &scenes[i % scenes.len()]);
        let keys = args.keys();
        sensors.push(
            Sensors::open(&args, &keys, &sc.lidar, &sc.cameras, o.sessions, o.timeout).await?,
        );
    }
    let start = wall_ns() + 500_000_000;
    let (sensors, published, before, after) = run_sites(&fleet, sensors, scenes, start, o).await?;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let statuses = query_status(&monitor, &Keys::new("eagermot", "*"), o.timeout).await?;
    let report = report(
        o,
        &fleet,
        &published,
        &arrivals,
        (&before, &after),
        &statuses,
    );
    for s in sensors {
        s.close().await;
    }
    let _ = monitor.close().await;
    Ok(report)
}

/// What each site published: (capture time, last input published) per frame.
type Published = Vec<Vec<(u64, u64)>>;

/// Every site publishing its frames at once, one task each (site `i` offset by `i/N` of a
/// period); the usage sampled after the warm-up and at the end. Gives the sensors back.
async fn run_sites(
    fleet: &Fleet,
    sensors: Vec<Sensors>,
    scenes: Arc<Vec<Scene>>,
    start: u64,
    o: &ScaleOptions,
) -> Result<(Vec<Sensors>, Published, Usage, Usage)> {
    let n = sensors.len().max(1) as u64;
    let frames = o.frames;
    let tasks: Vec<_> = sensors
        .into_iter()
        .enumerate()
        .map(|(i, mut s)| {
            let scenes = scenes.clone();
            let t0 = start + i as u64 * PERIOD_NS / n;
            tokio::spawn(async move {
                let r = publish_site(&mut s, &scenes[i % scenes.len()], t0, frames).await;
                (s, r)
            })
        })
        .collect();
    let at = |f: u64| start + f * PERIOD_NS;
    sleep_until_wall(at(o.warmup)).await;
    let before = usage(fleet);
    sleep_until_wall(at(o.frames)).await;
    let after = usage(fleet);
    let mut back = Vec::new();
    let mut published = Vec::new();
    for t in tasks {
        let (s, r) = t
            .await
            .map_err(|e| Error::Timeout(format!("a site's publisher: {e}")))?;
        back.push(s);
        published.push(r?);
    }
    Ok((back, published, before, after))
}

/// The table row from what was published, what arrived, the usage and the trackers' statuses.
fn report(
    o: &ScaleOptions,
    fleet: &Fleet,
    published: &Published,
    arrivals: &Arrivals,
    (before, after): (&Usage, &Usage),
    statuses: &[Status],
) -> ScaleReport {
    let arrived: HashMap<(String, u64), u64> = arrivals
        .lock()
        .map(|v| v.iter().map(|(s, c, t)| ((s.clone(), *c), *t)).collect())
        .unwrap_or_default();
    let mut lat = Vec::new();
    let mut count = 0;
    for (i, done) in published.iter().enumerate() {
        for (capture, t_pub) in done.iter().skip(o.warmup as usize) {
            count += 1;
            if let Some(t) = arrived.get(&(site_name(i), *capture)) {
                lat.push((*t as f64 - *t_pub as f64) / 1e6);
            }
        }
    }
    lat.sort_by(f64::total_cmp);
    let secs = match (before.at, after.at) {
        (Some(a), Some(b)) => b.duration_since(a).as_secs_f64().max(1e-3),
        _ => 1.0,
    };
    let pct = |b: u64, a: u64| (a.saturating_sub(b)) as f64 / TICKS_PER_S / secs * 100.0;
    let trackers: f64 = before
        .trackers
        .iter()
        .zip(&after.trackers)
        .map(|(b, a)| pct(*b, *a))
        .sum();
    let k = fleet.trackers.len().max(1) as f64;
    ScaleReport {
        sites: o.sites,
        sessions: o.sessions,
        topology: o.topology,
        published: count,
        received: lat.len() as u64,
        p50_ms: percentile(&lat, 0.50),
        p99_ms: percentile(&lat, 0.99),
        max_ms: lat.last().copied().unwrap_or(f64::NAN),
        tracker_p50_ms: median_tracker_p50(statuses),
        tracker_cpu_pct: trackers / k,
        router_cpu_pct: pct(before.router, after.router),
        local_cpu_pct: pct(before.local, after.local),
        tracker_rss_mib: fleet.trackers.iter().map(rss_mib).sum::<f64>() / k,
        router_rss_mib: fleet.router.as_ref().map_or(0.0, rss_mib),
        camera_misses: statuses.iter().map(camera_misses).sum(),
    }
}

/// Camera batches of a site that missed their step: dropped (every reason) or lost in transit.
fn camera_misses(st: &Status) -> u64 {
    st.cameras
        .iter()
        .map(|c| c.dropped.values().sum::<u64>() + c.missed)
        .sum()
}

fn median_tracker_p50(statuses: &[Status]) -> f64 {
    let mut v: Vec<f64> = statuses.iter().map(|s| s.latency.p50_ms).collect();
    v.sort_by(f64::total_cmp);
    percentile(&v, 0.5)
}

/// The `q` quantile of sorted values (nearest rank); NaN when there are none.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

/// The scale table's header.
pub const TABLE_HEADER: &str = "| sites | sessions | topology | published | received | p50 ms | p99 ms | max ms | tracker's own p50 ms | tracker CPU %/site | router CPU % | sensors+monitor CPU % | tracker RSS MiB | router RSS MiB | camera batches missed |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|";

/// One row of the scale table.
pub fn table_row(r: &ScaleReport) -> String {
    format!(
        "| {} | {:?} | {:?} | {} | {} | {:.2} | {:.2} | {:.1} | {:.2} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
        r.sites,
        r.sessions,
        r.topology,
        r.published,
        r.received,
        r.p50_ms,
        r.p99_ms,
        r.max_ms,
        r.tracker_p50_ms,
        r.tracker_cpu_pct,
        r.router_cpu_pct,
        r.local_cpu_pct,
        r.tracker_rss_mib,
        r.router_rss_mib,
        r.camera_misses
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 50.0);
        assert_eq!(percentile(&v, 0.99), 99.0);
        assert_eq!(percentile(&v[..1], 0.99), 1.0);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn a_scene_is_simulated_for_every_sensor() {
        let s = simulate("highway", 1, 5).unwrap();
        assert_eq!(s.steps.len(), 5);
        assert_eq!(s.cameras.len(), 6);
        assert!(s.steps.iter().all(|f| f.images.len() == 6));
        assert!(s.steps.iter().any(|f| !f.boxes.is_empty()));
    }
}
