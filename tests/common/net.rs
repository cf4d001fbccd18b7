//! Process helpers for the network tests: real binaries on loopback, ports chosen at run time,
//! no multicast scouting, every wait bounded.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Awaits a future (or a Zenoh builder) for at most 30 s, the bound of one Zenoh operation
/// (open, declare, put, get, close) in the tests, and panics, naming the expression, when it
/// does not finish: a hung Zenoh session fails its test instead of hanging the run (Zenoh's own
/// tests do the same with their `ztimeout!`).
#[macro_export]
macro_rules! ztimeout {
    ($fut:expr) => {{
        const ZENOH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(30);
        match tokio::time::timeout(ZENOH_TIMEOUT, $fut).await {
            Ok(v) => v,
            Err(_) => panic!("timed out after {ZENOH_TIMEOUT:?}: {}", stringify!($fut)),
        }
    }};
}

/// A free TCP port on 127.0.0.1 (bound, then released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    l.local_addr().expect("local addr").port()
}

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// A child process killed when dropped.
pub struct Proc {
    pub name: String,
    pub child: Child,
}

impl Proc {
    pub fn spawn(bin: &str, args: &[String], log: &Path) -> Proc {
        let out = std::fs::File::create(log).expect("log file");
        let child = Command::new(bin)
            .args(args)
            .env("RUST_LOG", "info,zenoh=warn")
            .env_remove("RUST_BACKTRACE")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(out)
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {bin}: {e}"));
        Proc {
            name: bin.rsplit('/').next().unwrap_or(bin).to_string(),
            child,
        }
    }

    /// Waits for the process to exit by itself within `timeout`; returns its exit code and
    /// stdout (read while it runs, so that a child writing more than a pipe holds does not
    /// block). Kills it and panics on a time-out.
    pub fn wait(mut self, timeout: Duration) -> (i32, String) {
        let reader = self.child.stdout.take().map(|mut o| {
            std::thread::spawn(move || {
                use std::io::Read;
                let mut s = String::new();
                let _ = o.read_to_string(&mut s);
                s
            })
        });
        let t0 = Instant::now();
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    let out = reader.and_then(|r| r.join().ok()).unwrap_or_default();
                    return (status.code().unwrap_or(-1), out);
                }
                Ok(None) if t0.elapsed() < timeout => std::thread::sleep(Duration::from_millis(20)),
                _ => {
                    let _ = self.child.kill();
                    panic!("{} did not finish within {timeout:?}", self.name);
                }
            }
        }
    }

    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Common Zenoh flags: connect to (or listen on) one loopback endpoint, no multicast.
pub fn zenoh_flags(site: &str, listen: Option<u16>, connect: &[u16]) -> Vec<String> {
    let mut v = vec![
        "--no-multicast-scouting".to_string(),
        "--site".into(),
        site.into(),
    ];
    if let Some(p) = listen {
        v.push("--listen".into());
        v.push(endpoint(p));
    }
    for p in connect {
        v.push("--connect".into());
        v.push(endpoint(*p));
    }
    v
}

pub fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

pub const TRACKER: &str = env!("CARGO_BIN_EXE_eagermot-tracker");
pub const LIDAR: &str = env!("CARGO_BIN_EXE_eagermot-lidar");
pub const CAMERA: &str = env!("CARGO_BIN_EXE_eagermot-camera");
pub const MONITOR: &str = env!("CARGO_BIN_EXE_eagermot-monitor");
pub const EAGERMOT: &str = env!("CARGO_BIN_EXE_eagermot");
pub const ROUTER: &str = env!("CARGO_BIN_EXE_eagermot-router");

/// A shipped Zenoh configuration file (config/zenoh/NAME).
pub fn zenoh_config(name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/zenoh")
        .join(name);
    p.to_str().expect("UTF-8 path").to_string()
}

/// An `eagermot-router` process with the shipped router configuration, listening on `port`
/// (loopback) and connecting to the routers on `connect`; returns once it listens.
pub fn router(port: u16, connect: &[u16], log: &Path) -> Proc {
    let mut args = strings(&["--config", &zenoh_config("router.json5")]);
    args.extend(zenoh_flags("-", Some(port), connect));
    args.extend(strings(&["--run-for-s", "150"]));
    let p = Proc::spawn(ROUTER, &args, log);
    wait_listening(port);
    p
}

/// The Zenoh flags of a client of the router on `port`: the shipped client configuration.
pub fn client_of(site: &str, port: u16) -> Vec<String> {
    let mut v = strings(&["--config", &zenoh_config("client.json5")]);
    v.extend(zenoh_flags(site, None, &[port]));
    v
}

/// A tokio runtime for the test's own Zenoh session (Zenoh needs the multi-threaded one).
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime")
}

/// Opens a Zenoh session connected to `port` on loopback.
pub async fn session(site: &str, port: u16) -> zenoh::Session {
    let args = eagermot::net::ZenohArgs::loopback(site, vec![], vec![endpoint(port)]);
    crate::ztimeout!(args.open()).expect("zenoh session")
}

/// A replay's data flags: `--data D --seq S --timeout-s T` (the LiDAR or camera node waits at
/// most T seconds for the tracker).
pub fn replay_data(data: &Path, seq: &str, timeout_s: &str) -> Vec<String> {
    strings(&[
        "--data",
        data.to_str().unwrap(),
        "--seq",
        seq,
        "--timeout-s",
        timeout_s,
    ])
}

/// A lock-step replay's data flags: [`replay_data`] and `--lockstep`.
pub fn lockstep_replay(data: &Path, seq: &str, timeout_s: &str) -> Vec<String> {
    let mut v = replay_data(data, seq, timeout_s);
    v.push("--lockstep".into());
    v
}

/// The status of `site`'s tracker, read through a session opened with `args` (empty when
/// no tracker answers within 3 s, or the session is refused).
pub fn site_status(
    rt: &tokio::runtime::Runtime,
    args: &eagermot::net::ZenohArgs,
    site: &str,
) -> Vec<eagermot::net::wire::Status> {
    rt.block_on(async {
        let Ok(s) = crate::ztimeout!(args.open()) else {
            return Vec::new();
        };
        let keys = eagermot::net::Keys::new("eagermot", site);
        let st = crate::ztimeout!(eagermot::net::monitor::query_status(
            &s,
            &keys,
            Duration::from_secs(3)
        ))
        .unwrap_or_default();
        crate::ztimeout!(s.close()).ok();
        st
    })
}

/// Waits until `cond` holds, polling, for at most `timeout`.
pub async fn eventually(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if cond() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    cond()
}

/// Waits until something listens on 127.0.0.1:`port` (a node that just started), at most 20 s.
pub fn wait_listening(port: u16) {
    let t0 = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "nothing listens on port {port}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A tracker process on `site` listening on a fresh port, ids from 1, stopping by itself after
/// 120 s, with `extra` flags; returns it and its port once it listens.
pub fn tracker_with(site: &str, extra: &[&str], log: &Path) -> (Proc, u16) {
    let port = free_port();
    let mut args = zenoh_flags(site, Some(port), &[]);
    args.extend(strings(&["--first-track-id", "1", "--run-for-s", "120"]));
    args.extend(strings(extra));
    let p = Proc::spawn(TRACKER, &args, log);
    wait_listening(port);
    (p, port)
}

/// A tracker for lock-step replays: [`tracker_with`] and a long deadline.
pub fn lockstep_tracker(site: &str, log: &Path) -> (Proc, u16) {
    tracker_with(site, &["--deadline-ms", "10000"], log)
}

/// A confirmed, just-updated 3D track at `center` (size 4 × 1.8 × 1.5 m, heading 0, 3 m/s
/// along x), as a tracker publishes it.
pub fn track_msg(id: u64, class: &str, center: [f64; 3]) -> eagermot::net::wire::TrackMsg {
    eagermot::net::wire::TrackMsg {
        id,
        class: class.into(),
        score: 0.9,
        confirmed: true,
        center,
        size: [4.0, 1.8, 1.5],
        yaw: 0.0,
        velocity: [3.0, 0.0, 0.0],
        hits: 3,
        age: 3,
        time_since_update: 0,
        time_since_2d_update: 0,
        update: eagermot::net::wire::UpdateMsg::ThreeD,
        camera: None,
        bbox2d: None,
        source: None,
        position_sigma: None,
    }
}

/// A track frame of `site` at `step` (capture time `capture_ns`, world frame, identity pose).
pub fn track_frame(
    site: &str,
    step: u64,
    capture_ns: u64,
    tracks: Vec<eagermot::net::wire::TrackMsg>,
) -> eagermot::net::wire::TrackFrame {
    eagermot::net::wire::TrackFrame {
        version: 1,
        site: site.into(),
        step,
        capture_ns,
        lidar_seq: Some(step),
        cameras: Vec::new(),
        frame_id: "world".into(),
        ego_pose: eagermot::net::wire::Pose::IDENTITY,
        tracks,
        late: Vec::new(),
        map: None,
    }
}
