//! The fault matrix (issue 13, item 3): real tracker, LiDAR, camera and monitor processes on
//! loopback, one fault each — a LiDAR killed and restarted (with and without its liveliness
//! token), the tracker killed and restarted, a monitor that stops reading for 10 s, a camera
//! whose clock drifts by +200 ms a minute, a 10× burst of a camera's rate, the link between a
//! camera and the tracker cut for 5 s. Each test asserts that
//!
//! - the tracker's output is exactly the core tracker's on the inputs its track frames declare
//!   (which sweep, whether the camera was fused): outside the fault's window these are the
//!   clean frames, so the tracks there are the offline ones (`faults::assert_run_matches`);
//! - every loss is counted in the tracker's status (or, where the tracker was down, visible to
//!   monitors in the frames' `step` and `lidar_seq`);
//! - the system recovers, within a generous bound; the measured time is printed.
//!
//! Each prints its row of the fault-matrix table (`FAULT-MATRIX | ...`, docs/results.md):
//! `cargo nextest run --test net_faults --no-capture`.

mod common;
#[path = "common/faults.rs"]
mod faults;

use common::net::*;
use eagermot::dataset::kitti::{Sequence, Sources, load_sequence};
use eagermot::net::Keys;
use eagermot::net::monitor::{FrameCollector, query_status, query_tracks};
use eagermot::net::wire::{Status, TrackFrame};
use eagermot::tracking::config::TrackerConfig;
use faults::*;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// One site under test: its tracker, the test's own session with a recorder of the track
/// frames, the KITTI sequence replayed and the epoch of its frame 0.
struct Site {
    name: String,
    out: PathBuf,
    data: PathBuf,
    seq_name: String,
    seq: Sequence,
    cfg: TrackerConfig,
    rt: tokio::runtime::Runtime,
    port: u16,
    tracker: Option<Proc>,
    tracker_flags: Vec<String>,
    sess: zenoh::Session,
    rec: FrameCollector,
    epoch: u64,
    /// Zenoh flags every node of the site gets besides its endpoints.
    zenoh_extra: Vec<String>,
    /// Lock-step replays (frame 0 at the lock-step epoch) instead of real time.
    lockstep: bool,
}

/// The tracker's flags: a long camera deadline, so that a loaded machine does not make a
/// camera batch miss its sweep (the faults, not the load, are under test).
const TRACKER_FLAGS: &[&str] = &["--deadline-ms", "1000", "--run-for-s", "150"];

impl Site {
    /// A tracker (ids from 1 unless `first_id` is `None`: from the start time), the test's
    /// recorder, and an epoch `lead_s` seconds ahead for the real-time replays.
    fn start(name: &str, seq: &str, first_id: Option<u64>, extra: &[&str]) -> Option<Site> {
        let data = common::kitti_data()?;
        let out = common::temp_dir(&format!("faults-{name}"));
        let cfg = TrackerConfig::kitti();
        let s = load_sequence(&Sources::kitti(&data), seq, &cfg).unwrap();
        let rt = runtime();
        let port = free_port();
        let mut zenoh_extra = Vec::new();
        let mut tracker_flags = strings(TRACKER_FLAGS);
        if extra.contains(&"--deadline-ms") {
            tracker_flags.drain(..2);
        }
        if let Some(id) = first_id {
            tracker_flags.extend(strings(&["--first-track-id", &id.to_string()]));
        }
        for e in extra {
            if let Some(cfg) = e.strip_prefix("zenoh:") {
                zenoh_extra.extend(strings(&["--cfg", cfg]));
            } else {
                tracker_flags.push(e.to_string());
            }
        }
        let tracker = spawn_tracker(name, port, &zenoh_extra, &tracker_flags, &out, "tracker1");
        let (sess, rec) = rt.block_on(async {
            let mut args = eagermot::net::ZenohArgs::loopback(name, vec![], vec![endpoint(port)]);
            args.cfg = zenoh_extra.chunks(2).map(|c| c[1].clone()).collect();
            let s = ztimeout!(args.open()).unwrap();
            let r = ztimeout!(FrameCollector::start(&s, &Keys::new("eagermot", name))).unwrap();
            (s, r)
        });
        Some(Site {
            name: name.to_string(),
            out,
            data,
            seq_name: seq.to_string(),
            seq: s,
            cfg,
            rt,
            port,
            tracker: Some(tracker),
            tracker_flags,
            sess,
            rec,
            epoch: (wall_ns() / 1_000_000_000 + 5) * 1_000_000_000,
            zenoh_extra,
            lockstep: false,
        })
    }

    /// The replays run in lock-step (give them `--lockstep`).
    fn set_lockstep(&mut self) {
        self.lockstep = true;
        self.epoch = eagermot::app::replay::LOCKSTEP_EPOCH_NS;
    }

    fn spawn_tracker(&mut self, log: &str) {
        let t = spawn_tracker(
            &self.name,
            self.port,
            &self.zenoh_extra,
            &self.tracker_flags,
            &self.out,
            log,
        );
        self.tracker = Some(t);
    }

    /// A replay node's flags: connect to `port` (the tracker's, or a proxy's), the sequence in
    /// real time from the site's epoch, and `extra`.
    fn node_args(&self, port: u16, extra: &[&str]) -> Vec<String> {
        let mut a = zenoh_flags(&self.name, None, &[port]);
        a.extend(self.zenoh_extra.iter().cloned());
        a.extend(replay_data(&self.data, &self.seq_name, "30"));
        if !self.lockstep {
            a.extend(strings(&["--epoch-ns", &self.epoch.to_string()]));
        }
        a.extend(strings(extra));
        a
    }

    fn camera(&self, port: u16, extra: &[&str], log: &str) -> Proc {
        Proc::spawn(CAMERA, &self.node_args(port, extra), &self.out.join(log))
    }

    fn lidar(&self, extra: &[&str], log: &str) -> Proc {
        let mut e = strings(&["--wait-cameras", "1"]);
        e.extend(strings(extra));
        let e: Vec<&str> = e.iter().map(String::as_str).collect();
        Proc::spawn(LIDAR, &self.node_args(self.port, &e), &self.out.join(log))
    }

    fn status(&self) -> Status {
        self.rt.block_on(async {
            for _ in 0..50 {
                let keys = Keys::new("eagermot", self.name.clone());
                let st = ztimeout!(query_status(&self.sess, &keys, Duration::from_secs(2)));
                if let Some(s) = st.ok().and_then(|v| v.into_iter().next()) {
                    return s;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            panic!("no status from {}", self.name)
        })
    }

    fn wait_frames(&self, n: usize, timeout: Duration) {
        let rec = &self.rec;
        let ok = self
            .rt
            .block_on(async { eventually(timeout, || rec.len() >= n).await });
        assert!(ok, "{}: {n} track frames within {timeout:?}", self.name);
    }

    /// Waits for the replays to end by themselves.
    fn finish(&self, lidar: Proc, camera: Proc) {
        let (rc, _) = lidar.wait(Duration::from_secs(90));
        assert_eq!(rc, 0, "LiDAR replay failed, see {}", self.out.display());
        let (rc, _) = camera.wait(Duration::from_secs(30));
        assert_eq!(rc, 0, "camera replay failed, see {}", self.out.display());
        std::thread::sleep(Duration::from_millis(300));
    }

    fn check(&self, run: &[TrackFrame], what: &str) -> u64 {
        assert_run_matches(&self.seq, &self.cfg, run, self.epoch, what)
    }
}

fn spawn_tracker(
    site: &str,
    port: u16,
    zenoh_extra: &[String],
    flags: &[String],
    out: &Path,
    log: &str,
) -> Proc {
    let mut a = zenoh_flags(site, Some(port), &[]);
    a.extend(zenoh_extra.iter().cloned());
    a.extend(flags.iter().cloned());
    let p = Proc::spawn(TRACKER, &a, &out.join(format!("{log}.log")));
    wait_listening(port);
    p
}

impl Drop for Site {
    fn drop(&mut self) {
        let s = self.sess.clone();
        self.rt.block_on(async { ztimeout!(s.close()).ok() });
    }
}

/// Steps before `t_ns` (capture time) are clean: consecutive frames, sweep and camera each.
fn assert_clean_before(d: &[Declared], run: &[TrackFrame], t_ns: u64, what: &str) -> usize {
    let n = run.iter().take_while(|f| f.capture_ns < t_ns).count();
    assert!(n >= 10, "{what}: only {n} steps before the fault");
    let first = d[0].frame;
    for (i, x) in d[..n].iter().enumerate() {
        assert_eq!(*x, clean(first + i), "{what}: step {i} before the fault");
    }
    n
}

/// Steps from the first one at or after `t_ns` on are clean and consecutive.
fn assert_clean_after(d: &[Declared], run: &[TrackFrame], t_ns: u64, what: &str) -> usize {
    let k = run
        .iter()
        .position(|f| f.capture_ns >= t_ns)
        .unwrap_or(run.len());
    let tail = &d[k..];
    assert!(tail.len() >= 10, "{what}: only {} steps after", tail.len());
    for (i, x) in tail.iter().enumerate() {
        assert_eq!(*x, clean(tail[0].frame + i), "{what}: step {} after", k + i);
    }
    tail.len()
}

fn secs(ns: i128) -> f64 {
    ns as f64 / 1e9
}

fn dropped(st: &Status) -> u64 {
    st.cameras[0].dropped.values().sum()
}

/// A LiDAR process killed after 2.5 s and restarted 2 s later, in real time (0014): while it
/// is down the camera drives camera-only steps; the restarted node counts from `seq` 0 and
/// resumes at the current frame. With its token the tracker sees it go (`lidar_gone`); without
/// one it sees the sequence start afresh (`lidar_restarts`). Either way nothing it sent is
/// refused, and every camera batch is fused, used in a camera-only step or counted.
fn lidar_killed_and_restarted(token: bool) {
    let name = if token { "lidar_tok" } else { "lidar_notok" };
    let Some(s) = Site::start(name, "0014", Some(1), &[]) else {
        return;
    };
    let flags: &[&str] = if token { &[] } else { &["--no-liveliness"] };
    let cam = s.camera(s.port, &[], "camera.log");
    let mut lidar = s.lidar(flags, "lidar1.log");
    s.wait_frames(25, Duration::from_secs(40));
    lidar.kill();
    let t_kill = wall_ns();
    std::thread::sleep(Duration::from_secs(2));
    let t_restart = wall_ns();
    let lidar2 = s.lidar(flags, "lidar2.log");
    let (rc, _) = lidar2.wait(Duration::from_secs(90));
    assert_eq!(rc, 0, "LiDAR replay failed, see {}", s.out.display());
    // The camera replay would wait for the track frame of sweep 105 by `lidar_seq`, which
    // the restarted LiDAR (counting from 0) never reaches: its batches are all out; stop it.
    std::thread::sleep(Duration::from_millis(1500));
    drop(cam);
    let run = s.rec.frames();
    let st = s.status();
    eprintln!("{name}: status {st:?}");
    s.check(&run, name);
    let d = declared(&run, s.epoch);
    assert_clean_before(&d, &run, t_kill - 200_000_000, name);
    let back = run
        .iter()
        .find(|f| f.lidar_seq.is_some() && f.capture_ns >= t_restart)
        .expect("sweeps after the restart");
    let after = assert_clean_after(&d, &run, back.capture_ns, name);
    let lost = lost_sweeps(&d);
    let camera_only = d.iter().filter(|x| !x.lidar).count() as u64;
    let recovery = secs(i128::from(back.capture_ns) - i128::from(t_restart));
    eprintln!(
        "{name}: {} sweeps lost (frames {:?}..{:?}), {camera_only} camera-only steps, {after} clean steps after, recovery {recovery:.2} s",
        lost.len(),
        lost.first(),
        lost.last()
    );
    // 2 s down plus the new node's start: about 20–40 sweeps never published.
    assert!((15..=60).contains(&lost.len()), "{lost:?}");
    assert!(recovery < 10.0, "recovery {recovery:.2} s");
    // Counted: the LiDAR's going (token) or its fresh sequence (no token), once; the steps
    // without it; every camera batch fused or dropped by kind; nothing refused.
    if token {
        // The kill, and the restarted node's end.
        assert_eq!((st.lidar_gone, st.lidar_restarts), (2, 0), "{st:?}");
    } else {
        assert_eq!((st.lidar_gone, st.lidar_restarts), (0, 1), "{st:?}");
    }
    assert_eq!(st.camera_only_steps, camera_only);
    assert!(
        camera_only >= 5,
        "the camera drives steps while the LiDAR is down"
    );
    assert_eq!(st.steps, run.len() as u64);
    assert_eq!(
        st.lidar_batches,
        d.iter().filter(|x| x.lidar).count() as u64
    );
    let c = &st.cameras[0];
    assert_eq!(c.fused + dropped(&st), c.batches, "{c:?}");
    assert_eq!((c.missed, st.lidar_missed), (0, 0));
    for k in [
        "late",
        "out_of_order_seq",
        "duplicate_seq",
        "queue_full",
        "overflow",
    ] {
        assert!(!st.rejected.contains_key(k), "{k}: {:?}", st.rejected);
    }
    let counted = if token {
        "`lidar_gone` 1 (+1 at the replay's end)"
    } else {
        "`lidar_restarts` 1"
    };
    row(
        &format!(
            "LiDAR killed, restarted 2 s later ({} token)",
            if token { "with" } else { "without" }
        ),
        &format!(
            "{} sweeps never published; {camera_only} camera-only steps instead",
            lost.len()
        ),
        &format!(
            "{counted}, `camera_only_steps` {camera_only}, `unmatched` {}",
            c.dropped.get("unmatched").copied().unwrap_or(0)
        ),
        &format!("{recovery:.2} s (restart → first sweep stepped)"),
    );
}

#[test]
fn lidar_killed_and_restarted_with_its_token() {
    lidar_killed_and_restarted(true);
}

#[test]
fn lidar_killed_and_restarted_without_a_token() {
    lidar_killed_and_restarted(false);
}

/// The tracker process killed after 3 s and restarted on the same endpoint 1.5 s later (0014,
/// real time): the nodes reconnect by themselves; the new tracker's ids come from its start
/// time (no `--first-track-id`), so no id of the first run is reused; each run equals the core
/// tracker on its own inputs from a fresh start.
#[test]
fn tracker_killed_and_restarted() {
    let Some(mut s) = Site::start("trk", "0014", None, &[]) else {
        return;
    };
    let cam = s.camera(s.port, &[], "camera.log");
    let lidar = s.lidar(&[], "lidar.log");
    s.wait_frames(30, Duration::from_secs(40));
    let run1 = {
        let mut t = s.tracker.take().unwrap();
        t.kill();
        s.rec.frames()
    };
    let t_kill = wall_ns();
    std::thread::sleep(Duration::from_millis(1500));
    let t_restart = wall_ns();
    s.spawn_tracker("tracker2");
    s.finish(lidar, cam);
    // The second run from the new tracker's history (the recorder may reconnect after its
    // first frames).
    let keys = Keys::new("eagermot", "trk");
    let hist = s.rt.block_on(async {
        ztimeout!(query_tracks(
            &s.sess,
            &keys,
            "since=0",
            Duration::from_secs(3)
        ))
        .unwrap()
    });
    let st = s.status();
    eprintln!("trk: status of the new tracker {st:?}");
    assert!(run1.len() >= 30 && !hist.is_empty());
    assert_eq!(
        hist[0].step, 0,
        "the new tracker's history holds its whole run"
    );
    s.check(&run1, "first run");
    s.check(&hist, "second run");
    let d1 = declared(&run1, s.epoch);
    let d2 = declared(&hist, s.epoch);
    assert_clean_before(&d1, &run1, t_kill, "first run");
    assert_clean_after(&d2, &hist, hist[0].capture_ns, "second run");
    // The lost sweeps are the lidar_seq gap a monitor sees.
    let (last1, first2) = (run1.last().unwrap(), &hist[0]);
    let lost = d2[0].frame - d1.last().unwrap().frame - 1;
    let seq_gap = first2.lidar_seq.unwrap() - last1.lidar_seq.unwrap() - 1;
    assert_eq!(lost as u64, seq_gap);
    assert!((10..=80).contains(&lost), "{lost} sweeps lost");
    // Ids: each run's own, none reused.
    let ids = |r: &[TrackFrame]| -> std::collections::BTreeSet<u64> {
        r.iter()
            .flat_map(|f| f.tracks.iter().map(|t| t.id))
            .collect()
    };
    let (i1, i2) = (ids(&run1), ids(&hist));
    assert!(!i1.is_empty() && !i2.is_empty());
    assert!(
        i1.last() < i2.first(),
        "ids of the new run after the old: {i1:?} {i2:?}"
    );
    let recovery = secs(i128::from(first2.capture_ns) - i128::from(t_restart));
    let down = secs(i128::from(t_restart) - i128::from(t_kill));
    eprintln!(
        "trk: {lost} sweeps lost, down {down:.2} s, recovery {recovery:.2} s, ids {:?}..{:?} then {:?}..{:?}",
        i1.first(),
        i1.last(),
        i2.first(),
        i2.last()
    );
    assert!(recovery < 10.0, "recovery {recovery:.2} s");
    assert_eq!(st.steps, hist.len() as u64);
    row(
        "tracker killed, restarted 1.5 s later",
        &format!("{lost} sweeps (no tracker); tracks restart (new ids)"),
        &format!(
            "monitors: `step` back to 0, `lidar_seq` gap {seq_gap}; ids of the new run from its start time, none reused"
        ),
        &format!("{recovery:.2} s (restart → first track frame)"),
    );
}

/// A monitor process whose subscriber stops reading for 10 s while a lock-step replay of 0019
/// runs (paced to at least 14 ms a sweep, about 18 s): the tracker's publication never blocks (its
/// publisher drops frames for that subscriber only), so the replay's pace, the tracker's
/// latency and memory, and the test's own (reading) monitor are unaffected, and the tracks
/// equal the offline run's.
#[test]
fn a_monitor_that_stops_reading_does_not_slow_the_tracker() {
    // The tracker's socket send buffers bounded (64 KiB, no autotuning), and below the slow
    // monitor's receive buffer too: else the kernel absorbs the 10 s of frames (about 3 MB)
    // and the tracker's queue never fills.
    let tracker = [
        "--deadline-ms",
        "10000",
        "--cfg",
        "transport/link/tcp/so_sndbuf:65536",
    ];
    let Some(mut s) = Site::start("slow", "0019", Some(1), &tracker) else {
        return;
    };
    s.set_lockstep();
    let lock = ["--lockstep", "--min-interval-ms", "14"];
    let cam = s.camera(s.port, &["--lockstep"], "camera.log");
    let lidar = s.lidar(&lock, "lidar.log");
    s.wait_frames(150, Duration::from_secs(60));
    let pid = s.tracker.as_ref().unwrap().child.id();
    let (rss0, st0, n0, t0) = (rss_kib(pid), s.status(), s.rec.len(), Instant::now());
    // Its socket's receive buffer small (4 KiB), so that the kernel does not absorb 10 s of
    // frames: the tracker's queue towards it fills within a second of the stall.
    let ep = format!("{}#so_rcvbuf=4096", endpoint(s.port));
    let mut m = zenoh_flags("slow", None, &[]);
    m.extend(strings(&["--connect", &ep, "--stall-s", "10"]));
    m.extend(strings(&["--duration-s", "16", "--quiet"]));
    let slow = Proc::spawn(MONITOR, &m, &s.out.join("slow-monitor.log"));
    // The monitor connects and stalls at its first frame; sample during its stall.
    std::thread::sleep(Duration::from_secs(8));
    let (rss1, st1, n1, t1) = (rss_kib(pid), s.status(), s.rec.len(), Instant::now());
    s.finish(lidar, cam);
    let (rc, said) = slow.wait(Duration::from_secs(60));
    let run = s.rec.frames();
    let st = s.status();
    eprintln!("slow: status {st:?}; slow monitor: {said}");
    assert_eq!(rc, 0, "the slow monitor ran to its end");
    assert_eq!(run.len(), 1059, "the reading monitor got every frame");
    s.check(&run, "slow monitor");
    let d = declared(&run, s.epoch);
    assert!(d.iter().enumerate().all(|(i, x)| *x == clean(i)));
    let bytes: usize = run
        .iter()
        .map(|f| eagermot::net::wire::encode(f).len())
        .sum();
    eprintln!(
        "slow: {} frames, {} bytes each on average",
        run.len(),
        bytes / run.len()
    );
    let rate0 = n0 as f64 / st0.uptime_s.max(1e-3);
    let rate1 = (n1 - n0) as f64 / (t1 - t0).as_secs_f64();
    eprintln!(
        "slow: {rate0:.0} steps/s before, {rate1:.0} during the stall; latency p50/p99 {:.2}/{:.2} ms before, {:.2}/{:.2} during, {:.2}/{:.2} at the end; RSS {rss0} → {rss1} KiB",
        st0.latency.p50_ms,
        st0.latency.p99_ms,
        st1.latency.p50_ms,
        st1.latency.p99_ms,
        st.latency.p50_ms,
        st.latency.p99_ms
    );
    // The replay's pace is the tracker's: a blocked publisher would stall it. With Block a
    // put waits for the stalled monitor's queue until Zenoh closes that link (5 s): that
    // step's latency was 5001 ms and the replay fell from 54 to 25 steps/s (measured).
    assert!(n1 - n0 >= 150, "{} steps in 8 s of the stall", n1 - n0);
    assert!(st.latency.p99_ms < 50.0, "{:?}", st.latency);
    assert!(st.latency.max_ms < 1000.0, "{:?}", st.latency);
    assert!(rss1 < rss0 + 64 * 1024, "RSS {rss0} → {rss1} KiB");
    assert!(st.rejected.is_empty(), "{:?}", st.rejected);
    let got: Vec<u64> = said
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    // The slow monitor read again before the end and saw the frames dropped for it: the
    // queue towards it did fill (else this test would prove nothing).
    assert!(got.len() == 2 && got[1] > 0, "the slow monitor: {said}");
    row(
        "a monitor stops reading for 10 s",
        &format!(
            "0 for the tracker and the other monitor; the slow monitor got {} frames, {} steps missing",
            got.first().copied().unwrap_or(0),
            got.get(1).copied().unwrap_or(0)
        ),
        "the slow monitor: gaps in `step`; tracker: nothing to count (its publisher drops for that subscriber only)",
        &format!(
            "none needed: {rate1:.0} steps/s during the stall ({rate0:.0} before), p99 {:.2} ms",
            st.latency.p99_ms
        ),
    );
}

/// A camera whose clock runs fast by 200 ms a minute (`--clock-drift-ms-per-min 200`), 0006 in
/// real time (27 s: its stamps reach +90 ms). The tracker is configured for synchronised
/// clocks (`max_future_ms = 40`, below the pairing tolerance of 50 ms): while the drift is
/// within 40 ms the camera is fused with the right sweep; beyond it every batch is refused as
/// `future` and the steps are 3D-only — never paired with the wrong sweep.
#[test]
fn a_camera_whose_clock_drifts() {
    let dir = common::temp_dir("faults-drift-config");
    let config = dir.join("tracker.toml");
    std::fs::write(&config, "[sync]\nmax_future_ms = 40.0\n").unwrap();
    let flags = ["--tracker-config", config.to_str().unwrap()];
    let Some(s) = Site::start("drift", "0006", Some(1), &flags) else {
        return;
    };
    let cam = s.camera(s.port, &["--clock-drift-ms-per-min", "200"], "camera.log");
    let lidar = s.lidar(&[], "lidar.log");
    s.finish(lidar, cam);
    let run = s.rec.frames();
    let st = s.status();
    eprintln!("drift: status {st:?}");
    s.check(&run, "drift");
    let d = declared(&run, s.epoch);
    assert!(lost_sweeps(&d).is_empty() && d.iter().all(|x| x.lidar));
    // Fused up to the frame whose stamp is 40 ms ahead (frame 120: 120 · 100 ms · 200/60 000),
    // 3D-only from there on.
    // Near the boundary the arrival latency's jitter (a few ms) can let a batch through
    // after one was refused: allow 30 frames (10 ms of drift) of that, none after.
    let k = d.iter().position(|x| !x.camera).expect("3D-only steps");
    let l = d.iter().rposition(|x| x.camera).unwrap();
    assert!(l < k + 30, "fused again at step {l}, 3D-only from {k}");
    let boundary = d[k].frame;
    let ahead_ms = boundary as f64 * 100.0 * 200.0 / 60_000.0;
    eprintln!(
        "drift: fused up to frame {}, stamps {ahead_ms:.1} ms ahead there",
        boundary - 1
    );
    // Frame 120 plus 3 frames per ms of arrival latency.
    assert!(
        (115..=160).contains(&boundary),
        "boundary at frame {boundary}"
    );
    let c = &st.cameras[0];
    let lost = d.iter().filter(|x| !x.camera).count() as u64;
    let future = c.dropped.get("future").copied().unwrap_or(0);
    let unmatched = c.dropped.get("unmatched").copied().unwrap_or(0);
    // Each 3D-only step's batch refused as `future`, or, near the boundary, accepted after the
    // sweep had stepped without waiting for it (the camera's previous batch was refused) and
    // then too far from the next sweep: `unmatched`.
    assert_eq!(future + unmatched, lost, "{c:?}");
    assert!(unmatched <= 30, "{c:?}");
    assert_eq!(c.fused, d.len() as u64 - lost);
    assert_eq!(c.fused + dropped(&st), c.batches + future, "{c:?}");
    // A camera whose batches are refused is not waited for: no step waits the deadline.
    assert!(st.latency.p99_ms < 100.0, "{:?}", st.latency);
    row(
        "camera clock drifts +200 ms/min (27 s: to +90 ms), tracker `max_future_ms = 40`",
        &format!(
            "{lost} steps 3D-only, from frame {boundary} (stamps {ahead_ms:.0} ms ahead); none paired with the wrong sweep"
        ),
        &format!("`future` {future}, `unmatched` {unmatched}"),
        &format!(
            "none while the clock is off; steps not delayed (p99 {:.2} ms)",
            st.latency.p99_ms
        ),
    );
}

/// One camera sends 10 batches per frame for 2 s (frames 30–49, 100 Hz), in real time (0014):
/// each sweep still fuses the batch of its time, the 180 extra ones are counted `unmatched`,
/// and the run equals the offline one.
#[test]
fn a_burst_of_ten_times_a_cameras_rate() {
    let Some(s) = Site::start("burst", "0014", Some(1), &[]) else {
        return;
    };
    let cam = s.camera(
        s.port,
        &[
            "--burst-at",
            "30",
            "--burst-frames",
            "20",
            "--burst-factor",
            "10",
        ],
        "camera.log",
    );
    let lidar = s.lidar(&[], "lidar.log");
    s.finish(lidar, cam);
    let run = s.rec.frames();
    let st = s.status();
    eprintln!("burst: status {st:?}");
    s.check(&run, "burst");
    let d = declared(&run, s.epoch);
    let first = d[0].frame;
    assert!(d.iter().enumerate().all(|(i, x)| *x == clean(first + i)));
    assert!(first < 30, "the burst happened while the tracker ran");
    let c = &st.cameras[0];
    let extra = 9 * 20;
    assert_eq!(c.batches, (106 - first) as u64 + extra, "{c:?}");
    assert_eq!(c.fused, run.len() as u64);
    assert_eq!(c.dropped.get("unmatched").copied(), Some(extra), "{c:?}");
    assert_eq!(c.fused + dropped(&st), c.batches);
    assert!(st.latency.p99_ms < 50.0, "{:?}", st.latency);
    row(
        "10× burst of one camera's rate for 2 s",
        "0 (every sweep fused with its frame's batch)",
        &format!("`unmatched` {extra} (the extra batches)"),
        &format!("none needed (p99 latency {:.2} ms)", st.latency.p99_ms),
    );
}

/// The network between the camera and the tracker cut for 5 s (a proxy process-thread on
/// loopback closes every connection and refuses new ones), 0016 in real time: the camera is
/// reported gone, the steps are 3D-only, every batch published meanwhile is counted `missed`
/// when the camera is back, and it is fused again after Zenoh reconnects. Gossip is off so
/// that the camera cannot reach the tracker around the proxy.
#[test]
fn the_link_between_a_camera_and_the_tracker_cut_for_5_s() {
    let gossip = "zenoh:scouting/gossip/enabled:false";
    let Some(s) = Site::start("cut", "0016", Some(1), &[gossip]) else {
        return;
    };
    let proxy = LinkProxy::start(s.port);
    let cam = s.camera(proxy.port, &[], "camera.log");
    let lidar = s.lidar(&[], "lidar.log");
    s.wait_frames(40, Duration::from_secs(40));
    proxy.cut();
    let t_cut = wall_ns();
    std::thread::sleep(Duration::from_secs(5));
    proxy.restore();
    let t_restore = wall_ns();
    let mid = s.status();
    // Back: a step with the camera fused after the restore, and the status then.
    let rec = &s.rec;
    let fused_again = s.rt.block_on(async {
        eventually(Duration::from_secs(15), || {
            rec.frames()
                .iter()
                .any(|f| f.capture_ns >= t_restore && !f.cameras.is_empty())
        })
        .await
    });
    assert!(
        fused_again,
        "the camera is fused again within 15 s of the restore"
    );
    let after = s.status();
    s.finish(lidar, cam);
    let run = s.rec.frames();
    let st = s.status();
    eprintln!("cut: status during the cut {mid:?}; after {after:?}; at the end {st:?}");
    s.check(&run, "cut");
    let d = declared(&run, s.epoch);
    assert_clean_before(&d, &run, t_cut - 200_000_000, "cut");
    let back = run
        .iter()
        .find(|f| !f.cameras.is_empty() && f.capture_ns >= t_cut)
        .expect("the camera fused again");
    assert_clean_after(&d, &run, back.capture_ns, "cut");
    assert!(lost_sweeps(&d).is_empty(), "the LiDAR's stream is whole");
    let lost = d.iter().filter(|x| !x.camera).count() as u64;
    let recovery = secs(i128::from(back.capture_ns) - i128::from(t_restore));
    let c = &st.cameras[0];
    eprintln!(
        "cut: {lost} 3D-only steps, {} missed, recovery {recovery:.2} s, {} connections forwarded",
        c.missed,
        proxy.forwarded()
    );
    assert!(!mid.cameras[0].alive, "the camera is gone during the cut");
    let ca = &after.cameras[0];
    assert!(ca.gone == 1 && ca.alive, "{ca:?}");
    assert!(
        (45..=150).contains(&lost),
        "{lost} frames without the camera"
    );
    // Every 3D-only step's camera batch is counted: never received (missed) or dropped.
    assert!(c.missed + dropped(&st) >= lost - 2, "{c:?} for {lost}");
    assert!(c.missed >= 40, "{c:?}");
    assert!(recovery < 10.0, "recovery {recovery:.2} s");
    assert!(
        proxy.forwarded() >= 2,
        "the camera reconnected through the proxy"
    );
    row(
        "camera ↔ tracker link cut for 5 s",
        &format!("{lost} steps 3D-only (the camera's batches of the cut and the reconnection)"),
        &format!(
            "`gone` {}, `missed` {}, `unmatched` {}",
            ca.gone,
            c.missed,
            c.dropped.get("unmatched").copied().unwrap_or(0)
        ),
        &format!("{recovery:.2} s (link restored → camera fused again)"),
    );
}
