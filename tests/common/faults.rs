//! Fault injection for the network tests: a TCP proxy on loopback between a node and the
//! tracker that the test cuts and restores, and the reference a faulty run is held to — the
//! core tracker run on exactly the inputs its track frames say were used (which sweep, which
//! camera), so that every difference from the clean offline run is one the frames declare.
#![allow(dead_code)]

use eagermot::dataset::kitti::sequence::Sequence;
pub use eagermot::net::clock::wall_ns;
use eagermot::net::convert::{
    box2d_msg, box3d_msg, calib_from_camera, camera_from_calib, detection2d, detection3d, track_msg,
};
use eagermot::net::wire::{Pose, TrackFrame, TrackMsg};
use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::tracker::{FrameInput, Tracker};
use nalgebra::Matrix4;
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The replays' frame period at 10 Hz.
pub const PERIOD_NS: u64 = 100_000_000;

/// A TCP forwarder `127.0.0.1:port` → `127.0.0.1:target`, in threads of the test. `cut`
/// closes every forwarded connection and refuses new ones (accepted and closed at once) until
/// `restore`: the network between the two ends is down.
pub struct LinkProxy {
    pub port: u16,
    shared: Arc<ProxyShared>,
    accept: Option<JoinHandle<()>>,
}

struct ProxyShared {
    cut: AtomicBool,
    stop: AtomicBool,
    conns: Mutex<Vec<TcpStream>>,
    /// Connections forwarded so far.
    forwarded: AtomicU64,
}

impl LinkProxy {
    pub fn start(target: u16) -> LinkProxy {
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind the proxy");
        listener.set_nonblocking(true).unwrap();
        let port = listener.local_addr().unwrap().port();
        let shared = Arc::new(ProxyShared {
            cut: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            conns: Mutex::new(Vec::new()),
            forwarded: AtomicU64::new(0),
        });
        let sh = shared.clone();
        let accept = std::thread::spawn(move || {
            while !sh.stop.load(Ordering::SeqCst) {
                let Ok((down, _)) = listener.accept() else {
                    std::thread::sleep(Duration::from_millis(10));
                    continue;
                };
                if sh.cut.load(Ordering::SeqCst) {
                    let _ = down.shutdown(Shutdown::Both);
                    continue;
                }
                let _ = down.set_nonblocking(false);
                let Ok(up) = TcpStream::connect(("127.0.0.1", target)) else {
                    let _ = down.shutdown(Shutdown::Both);
                    continue;
                };
                let _ = (down.set_nodelay(true), up.set_nodelay(true));
                let mut conns = sh.conns.lock().unwrap();
                conns.push(down.try_clone().unwrap());
                conns.push(up.try_clone().unwrap());
                sh.forwarded.fetch_add(1, Ordering::SeqCst);
                let (d2, u2) = (down.try_clone().unwrap(), up.try_clone().unwrap());
                std::thread::spawn(move || pipe(down, up));
                std::thread::spawn(move || pipe(u2, d2));
            }
        });
        LinkProxy {
            port,
            shared,
            accept: Some(accept),
        }
    }

    /// The link goes down: every connection is closed, new ones are refused.
    pub fn cut(&self) {
        self.shared.cut.store(true, Ordering::SeqCst);
        for c in self.shared.conns.lock().unwrap().drain(..) {
            let _ = c.shutdown(Shutdown::Both);
        }
    }

    /// The link is back: new connections are forwarded again.
    pub fn restore(&self) {
        self.shared.cut.store(false, Ordering::SeqCst);
    }

    pub fn forwarded(&self) -> u64 {
        self.shared.forwarded.load(Ordering::SeqCst)
    }
}

impl Drop for LinkProxy {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.cut();
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

fn pipe(mut from: TcpStream, mut to: TcpStream) {
    let _ = std::io::copy(&mut from, &mut to);
    let _ = to.shutdown(Shutdown::Both);
    let _ = from.shutdown(Shutdown::Both);
}

/// What one step of a networked run declares it was given: the replay frame of its capture
/// time, whether a sweep drove it, whether the camera was fused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Declared {
    pub frame: usize,
    pub lidar: bool,
    pub camera: bool,
}

/// The declared inputs of a run's track frames (capture times on the 10 Hz grid from `epoch`).
pub fn declared(run: &[TrackFrame], epoch: u64) -> Vec<Declared> {
    run.iter()
        .map(|f| {
            let dt = f
                .capture_ns
                .checked_sub(epoch)
                .expect("capture after the epoch");
            assert_eq!(dt % PERIOD_NS, 0, "step {} off the frame grid", f.step);
            Declared {
                frame: (dt / PERIOD_NS) as usize,
                lidar: f.lidar_seq.is_some(),
                camera: !f.cameras.is_empty(),
            }
        })
        .collect()
}

/// A clean step of frame `frame`: its sweep with the camera fused.
pub fn clean(frame: usize) -> Declared {
    Declared {
        frame,
        lidar: true,
        camera: true,
    }
}

/// The sweeps of `[first, last]` LiDAR frame that no step used.
pub fn lost_sweeps(d: &[Declared]) -> Vec<usize> {
    let lidar: std::collections::BTreeSet<usize> =
        d.iter().filter(|x| x.lidar).map(|x| x.frame).collect();
    let (Some(&a), Some(&b)) = (lidar.first(), lidar.last()) else {
        return Vec::new();
    };
    (a..=b).filter(|f| !lidar.contains(f)).collect()
}

/// Asserts that one tracker run's track frames (steps 0, 1, 2, ... in order) are exactly what
/// the core tracker gives on the declared inputs: the sweep's detections and ego pose when a
/// sweep drove the step, the camera's 2D detections of that frame when the camera was fused,
/// camera-only steps with the last pose — each as it went over the wire. Ids may be offset
/// (a tracker whose first id is not 1); every other field must agree. Returns the id offset.
pub fn assert_run_matches(
    seq: &Sequence,
    cfg: &TrackerConfig,
    run: &[TrackFrame],
    epoch: u64,
    what: &str,
) -> u64 {
    assert!(!run.is_empty(), "{what}: no track frames");
    for (i, f) in run.iter().enumerate() {
        assert_eq!(f.step, i as u64, "{what}: steps in order, none missing");
    }
    let names = cfg.class_names();
    let mut camera = seq.camera.clone();
    camera.name = "image_02".into();
    let cam_names = vec![camera.name.clone()];
    let mut tracker = Tracker::new(cfg.clone(), Vec::new()).with_first_id(1);
    tracker.add_camera(camera_from_calib(&calib_from_camera(&camera)));
    let t0 = run[0].capture_ns;
    let mut pose = Matrix4::identity();
    let mut offset: Option<u64> = None;
    for (f, d) in run.iter().zip(declared(run, epoch)) {
        let src = &seq.frames[d.frame];
        let dets3d = if d.lidar {
            pose = Pose::from_matrix(&src.ego_pose.unwrap_or_else(Matrix4::identity)).to_matrix();
            src.dets3d
                .iter()
                .filter_map(|x| Some(detection3d(&box3d_msg(x, &names)?, x.class)))
                .collect()
        } else {
            Vec::new()
        };
        let dets2d = if d.camera {
            src.dets2d[0]
                .iter()
                .filter_map(|x| Some(detection2d(&box2d_msg(x, &names)?, x.class)))
                .collect()
        } else {
            Vec::new()
        };
        let input = FrameInput {
            time: (i128::from(f.capture_ns) - i128::from(t0)) as f64 / 1e9,
            ego_pose: Some(pose),
            dets3d,
            dets2d: vec![dets2d],
            remote: Vec::new(),
        };
        let want: Vec<TrackMsg> = tracker
            .step(&input)
            .iter()
            .map(|r| track_msg(r, &names, &cam_names))
            .collect();
        let want_late: Vec<(u64, TrackMsg)> = tracker
            .take_backfill()
            .iter()
            .filter_map(|(n, r)| Some((n.checked_sub(1)?, track_msg(r, &names, &cam_names))))
            .collect();
        let ctx = format!("{what}, step {} (frame {}, {d:?})", f.step, d.frame);
        assert_eq!(f.tracks.len(), want.len(), "{ctx}: number of tracks");
        for (n, w) in f.tracks.iter().zip(&want) {
            let off = *offset.get_or_insert(n.id.wrapping_sub(w.id));
            same_track(n, w, off, &ctx);
        }
        assert_eq!(
            f.late.len(),
            want_late.len(),
            "{ctx}: number of late tracks"
        );
        for (n, (step, w)) in f.late.iter().zip(&want_late) {
            assert_eq!(n.step, *step, "{ctx}: late track's step");
            let off = *offset.get_or_insert(n.track.id.wrapping_sub(w.id));
            same_track(&n.track, w, off, &ctx);
        }
    }
    offset.unwrap_or(0)
}

fn same_track(n: &TrackMsg, w: &TrackMsg, id_offset: u64, ctx: &str) {
    assert_eq!(n.id.wrapping_sub(id_offset), w.id, "{ctx}: id");
    assert_eq!(
        (
            &n.class,
            n.confirmed,
            n.hits,
            n.age,
            n.time_since_update,
            n.time_since_2d_update,
            n.update,
            &n.camera
        ),
        (
            &w.class,
            w.confirmed,
            w.hits,
            w.age,
            w.time_since_update,
            w.time_since_2d_update,
            w.update,
            &w.camera
        ),
        "{ctx}: track {}",
        n.id
    );
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-6)
    };
    let mut a = vec![n.score, n.yaw];
    a.extend(n.center.iter().chain(&n.size).chain(&n.velocity));
    a.extend(n.bbox2d.iter().flatten());
    let mut b = vec![w.score, w.yaw];
    b.extend(w.center.iter().chain(&w.size).chain(&w.velocity));
    b.extend(w.bbox2d.iter().flatten());
    assert!(close(&a, &b), "{ctx}: track {}: {n:?} vs {w:?}", n.id);
}

/// The resident memory of a process, KiB (from /proc; 0 when unreadable).
pub fn rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

/// One row of the fault-matrix table, printed for docs/results.md.
pub fn row(fault: &str, lost: &str, counted: &str, recovery: &str) {
    eprintln!("FAULT-MATRIX | {fault} | {lost} | {counted} | {recovery} |");
}
