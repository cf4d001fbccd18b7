//! The recorder (`eagermot-recorder`, docs/wire.md §8): real tracker, LiDAR, camera and
//! recorder processes on loopback, the test's own Zenoh session subscribing beside it.
//!
//! - killed with SIGKILL mid-run and restarted on the same file: every frame captured more
//!   than a second before the kill is in it, byte for byte, and the file passes SQLite's
//!   integrity check;
//! - its answers to the history queries (window, latest, class, area, site, `tracks/<id>`)
//!   are the test's own filtering of the frames a subscriber received, and the tracker's own
//!   answers; a bad parameter gets an error reply;
//! - a recorded KITTI sequence exported as a result file is the subscriber's frames' file and
//!   evaluates to the offline tracker's numbers;
//! - the retention settings (`retention_s`, `max_frames`) each take effect, bad input is
//!   counted and the recorder goes on;
//! - a tracker killed and restarted: the recorder's history holds both runs.

mod common;

use common::net::*;
use eagermot::app::offline::kitti::{received_results, track_and_evaluate};
use eagermot::dataset::kitti::{Sources, load_sequence};
use eagermot::eval::{Class, evaluate_kitti};
use eagermot::net::clock::wall_ns;
use eagermot::net::monitor::{query_recorded, query_recorder_status, query_tracks};
use eagermot::net::query::TrackQuery;
use eagermot::net::wire::{self, Limits, Pose, RecorderStatus, TrackFrame, TrackHistory, TrackMsg};
use eagermot::net::{Keys, ZenohArgs};
use eagermot::tracking::config::TrackerConfig;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const RECORDER: &str = env!("CARGO_BIN_EXE_eagermot-recorder");
const T: Duration = Duration::from_secs(3);

/// A recorder process of `site` listening on `listen`, connected to `connect`.
fn spawn_recorder(
    site: &str,
    listen: u16,
    connect: &[u16],
    db: &Path,
    extra: &[&str],
    log: &Path,
) -> Proc {
    let mut a = zenoh_flags(site, Some(listen), connect);
    a.extend(strings(&[
        "--db",
        db.to_str().unwrap(),
        "--run-for-s",
        "120",
    ]));
    a.extend(strings(extra));
    let p = Proc::spawn(RECORDER, &a, log);
    wait_listening(listen);
    p
}

/// The test's session, connected to each port.
async fn open(ports: &[u16]) -> zenoh::Session {
    let args = ZenohArgs::loopback("*", vec![], ports.iter().map(|p| endpoint(*p)).collect());
    ztimeout!(args.open()).expect("zenoh session")
}

/// The status of the recorder `name`, once it answers (at most 20 s).
async fn recorder_status(s: &zenoh::Session, name: &str) -> RecorderStatus {
    let keys = Keys::new("eagermot", "*");
    let t0 = Instant::now();
    loop {
        let st = ztimeout!(query_recorder_status(s, &keys, name, T)).unwrap();
        if let Some(st) = st.into_iter().next() {
            return st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "recorder {name} does not answer"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Waits (at most 20 s) until the recorder has committed `n` frames; its status then.
async fn committed(s: &zenoh::Session, name: &str, n: u64) -> RecorderStatus {
    let t0 = Instant::now();
    loop {
        let st = recorder_status(s, name).await;
        if st.committed >= n {
            return st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "{n} frames not committed: {st:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// What a plain subscriber of `<prefix>/<site>/tracks` received: arrival time, payload and
/// the decoded frame.
type Received = Arc<Mutex<Vec<(u64, Vec<u8>, TrackFrame)>>>;

async fn subscribe(s: &zenoh::Session, site: &str) -> (zenoh::pubsub::Subscriber<()>, Received) {
    let got: Received = Arc::default();
    let g = got.clone();
    let sub = ztimeout!(
        s.declare_subscriber(Keys::new("eagermot", site).tracks())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes().into_owned();
                if let Ok(f) = wire::decode::<TrackFrame>(&bytes, &Limits::default()) {
                    g.lock().unwrap().push((wall_ns(), bytes, f));
                }
            })
    )
    .expect("subscriber");
    (sub, got)
}

fn frames_of(r: &Received) -> Vec<TrackFrame> {
    r.lock().unwrap().iter().map(|x| x.2.clone()).collect()
}

/// The track histories answering `key` (`…/tracks/<id>` of a tracker or a recorder).
async fn histories(s: &zenoh::Session, key: &str) -> Vec<TrackHistory> {
    let replies = ztimeout!(s.get(key).timeout(T)).expect("get");
    let mut out = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        let p = r.result().expect("a good reply").payload().to_bytes();
        out.push(wire::decode::<TrackHistory>(&p, &Limits::default()).unwrap());
    }
    out
}

/// The payloads stored in the database file, by `(site, capture_ns)`, read with SQLite.
fn stored_payloads(db: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let c = rusqlite::Connection::open(db).unwrap();
    let mut st = c
        .prepare(
            "SELECT s.name, f.capture_ns, f.payload FROM frames f JOIN sites s ON s.id = f.site \
             ORDER BY f.capture_ns, f.id",
        )
        .unwrap();
    st.query_map([], |r| {
        Ok((r.get(0)?, r.get::<_, i64>(1)? as u64, r.get(2)?))
    })
    .unwrap()
    .map(Result::unwrap)
    .collect()
}

fn integrity(db: &Path) -> String {
    let c = rusqlite::Connection::open(db).unwrap();
    c.query_row("PRAGMA integrity_check", [], |r| r.get(0))
        .unwrap()
}

/// The reference answer of a window query: the test's own filtering of received frames.
fn reference(frames: &[TrackFrame], params: &str) -> Vec<TrackFrame> {
    let p = zenoh::query::Parameters::from(params);
    let q = TrackQuery::parse(p.iter()).unwrap();
    let (since, until) = (q.since.unwrap_or(0), q.until.unwrap_or(u64::MAX));
    frames
        .iter()
        .filter(|f| f.capture_ns >= since && f.capture_ns <= until)
        .map(|f| q.filter(f))
        .collect()
}

/// Killed with SIGKILL while frames flow (a real-time replay at 20 Hz), restarted on the same
/// file: every frame captured more than 1 s before the kill is in the database byte for
/// byte, the frames after the restart too, and the file passes the integrity check.
#[test]
fn killed_mid_write_it_loses_at_most_the_last_second() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("recorder-kill");
    let db = out.join("tracks.sqlite");
    let rt = runtime();
    let site = "rk";
    let (_tracker, port) = tracker_with(site, &[], &out.join("tracker.log"));
    let rport = free_port();
    let mut rec = spawn_recorder(site, rport, &[port], &db, &[], &out.join("recorder1.log"));
    let (sess, _sub, got) = rt.block_on(async {
        let s = open(&[port, rport]).await;
        recorder_status(&s, "recorder").await;
        let (sub, got) = subscribe(&s, site).await;
        (s, sub, got)
    });
    let epoch = wall_ns() + 1_500_000_000;
    let mut largs = zenoh_flags(site, None, &[port]);
    largs.extend(strings(&[
        "--data",
        data.to_str().unwrap(),
        "--seq",
        "0014",
    ]));
    largs.extend(strings(&["--rate", "20", "--epoch-ns", &epoch.to_string()]));
    let lidar = Proc::spawn(LIDAR, &largs, &out.join("lidar.log"));
    let t0 = Instant::now();
    while got.lock().unwrap().len() < 40 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no frames flow");
        std::thread::sleep(Duration::from_millis(5));
    }
    let t_kill = wall_ns();
    rec.kill(); // SIGKILL
    let _rec2 = spawn_recorder(site, rport, &[port], &db, &[], &out.join("recorder2.log"));
    let t_restart = wall_ns();
    assert_eq!(
        lidar.wait(Duration::from_secs(60)).0,
        0,
        "see {}",
        out.display()
    );
    std::thread::sleep(Duration::from_millis(1500));
    let received = got.lock().unwrap().clone();
    assert_eq!(received.len(), 106, "the subscriber got every frame");

    let stored = stored_payloads(&db);
    assert_eq!(integrity(&db), "ok");
    let has = |bytes: &[u8]| stored.iter().any(|s| s.2 == bytes);
    let before: Vec<_> = received.iter().filter(|r| r.0 < t_kill).collect();
    let must: Vec<_> = received
        .iter()
        .filter(|r| r.2.capture_ns + 1_000_000_000 < t_kill)
        .collect();
    let lost_before = before.iter().filter(|r| !has(&r.1)).count();
    for r in &must {
        assert!(
            has(&r.1),
            "step {} (captured {} ms before the kill) is lost",
            r.2.step,
            (t_kill - r.2.capture_ns) / 1_000_000
        );
    }
    // Stored byte for byte as received, and answered as received.
    for s in &stored {
        assert!(
            received.iter().any(|r| r.1 == s.2),
            "a stored frame nobody published"
        );
    }
    let after_restart = received
        .iter()
        .filter(|r| r.0 > t_restart + 2_000_000_000)
        .collect::<Vec<_>>();
    assert!(
        after_restart.iter().all(|r| has(&r.1)),
        "frames after the restart"
    );
    let answered = rt.block_on(async {
        let s = open(&[rport]).await;
        let a = ztimeout!(query_recorded(
            &s,
            &Keys::new("eagermot", site),
            "since=0",
            T
        ))
        .unwrap();
        ztimeout!(s.close()).ok();
        a
    });
    assert_eq!(answered.len(), stored.len());
    for f in &answered {
        assert!(received.iter().any(|r| &r.2 == f));
    }
    eprintln!(
        "RECORDER-KILL | {} frames received before the kill, {} of them lost (bound: those of the last 1 s, {} frames); {} stored of 106; down {:.0} ms",
        before.len(),
        lost_before,
        before.len() - must.len(),
        stored.len(),
        (t_restart - t_kill) as f64 / 1e6
    );
    assert!(stored.len() >= must.len() + after_restart.len());
    rt.block_on(async { ztimeout!(sess.close()).ok() });
}

/// A lock-step replay (LiDAR and camera) of a KITTI sequence recorded beside a subscriber,
/// with a second site's frames published by the test: the recorder's answers are the
/// reference filtering of what the subscriber received and equal the tracker's own; the
/// exported result file is the subscriber's frames' file and evaluates to the offline numbers.
#[test]
fn queries_and_export_of_a_recorded_sequence() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("recorder-queries");
    let db = out.join("tracks.sqlite");
    let rt = runtime();
    let (site, seq) = ("rq", "0014");
    let (_tracker, port) = lockstep_tracker(site, &out.join("tracker.log"));
    let rport = free_port();
    let _rec = spawn_recorder("*", rport, &[port], &db, &[], &out.join("recorder.log"));
    let (sess, _sub, got) = rt.block_on(async {
        let s = open(&[port, rport]).await;
        recorder_status(&s, "recorder").await;
        let (sub, got) = subscribe(&s, site).await;
        (s, sub, got)
    });
    let mut common = zenoh_flags(site, None, &[port]);
    common.extend(lockstep_replay(&data, seq, "30"));
    let camera = Proc::spawn(CAMERA, &common, &out.join("camera.log"));
    let mut largs = common.clone();
    largs.extend(strings(&["--wait-cameras", "1"]));
    let lidar = Proc::spawn(LIDAR, &largs, &out.join("lidar.log"));
    assert_eq!(
        lidar.wait(Duration::from_secs(90)).0,
        0,
        "see {}",
        out.display()
    );
    assert_eq!(camera.wait(Duration::from_secs(30)).0, 0);
    let frames = frames_of(&got);
    assert_eq!(frames.len(), 106);
    let r = Recorded {
        rt,
        sess,
        frames,
        site,
        seq,
        data,
        db,
        out,
        rport,
    };
    r.publish_other_site();
    r.check_frame_queries();
    r.check_monitor();
    r.check_track_history();
    r.check_export();
    r.rt.block_on(async { ztimeout!(r.sess.close()).ok() });
}

/// A KITTI sequence recorded beside a subscriber: the subscriber's frames, the test's session,
/// the recorder's file and port.
struct Recorded {
    rt: tokio::runtime::Runtime,
    sess: zenoh::Session,
    frames: Vec<TrackFrame>,
    site: &'static str,
    seq: &'static str,
    data: std::path::PathBuf,
    db: std::path::PathBuf,
    out: std::path::PathBuf,
    rport: u16,
}

impl Recorded {
    fn keys(&self) -> Keys {
        Keys::new("eagermot", self.site)
    }

    /// The recorder's answer to `k`'s tracks with `p`.
    fn ask(&self, k: &Keys, p: &str) -> eagermot::error::Result<Vec<TrackFrame>> {
        self.rt
            .block_on(async { ztimeout!(query_recorded(&self.sess, k, p, T)) })
    }

    /// A second site's three frames, published by the test itself; waits until the recorder
    /// has committed all 109.
    fn publish_other_site(&self) {
        let (frames, sess) = (&self.frames, &self.sess);
        let other = Keys::new("eagermot", "other");
        self.rt.block_on(async {
            for i in 0..3 {
                let f = TrackFrame {
                    site: "other".into(),
                    step: i,
                    ..frames[i as usize].clone()
                };
                ztimeout!(sess.put(other.tracks(), wire::encode(&f))).unwrap();
            }
            committed(sess, "recorder", 109).await;
        });
    }

    /// Windows, the latest frame, classes, confirmed, score, area, sites: the reference
    /// filtering of the subscriber's frames, and the tracker's own answers.
    fn check_frame_queries(&self) {
        let (rt, sess, frames, keys) = (&self.rt, &self.sess, &self.frames, self.keys());
        let other = Keys::new("eagermot", "other");
        let ask = |k: &Keys, p: &str| self.ask(k, p);
        let mid = &frames[50].tracks[0];
        let (t1, t2) = (frames[20].capture_ns, frames[60].capture_ns);
        let near = format!("near={},{},8", mid.center[0], mid.center[1]);
        for params in [
            "since=0".to_string(),
            format!("since={t1};until={t2}"),
            format!("until={t1}"),
            "since=0;class=pedestrian".into(),
            "since=0;class=car;confirmed=true;min_score=2.5".into(),
            format!("since=0;{near}"),
        ] {
            let want = reference(frames, &params);
            assert_eq!(ask(&keys, &params).unwrap(), want, "{params}");
            let tracker = rt.block_on(async { ztimeout!(query_tracks(sess, &keys, &params, T)) });
            assert_eq!(tracker.unwrap(), want, "the tracker's answer to {params}");
        }
        let near_tracks: usize = reference(frames, &format!("since=0;{near}"))
            .iter()
            .map(|f| f.tracks.len())
            .sum();
        assert!(
            near_tracks > 0 && near_tracks < frames.iter().map(|f| f.tracks.len()).sum::<usize>()
        );
        assert_eq!(
            ask(&keys, "").unwrap(),
            vec![frames[105].clone()],
            "the latest frame"
        );
        // Sites: one, the other, every one.
        assert_eq!(ask(&other, "since=0").unwrap().len(), 3);
        let all = ask(&Keys::new("eagermot", "*"), "since=0").unwrap();
        assert_eq!(all.len(), 109);
        assert_eq!(
            ask(&Keys::new("eagermot", "nosuch"), "since=0").unwrap(),
            vec![]
        );
        // A bad parameter: an error reply, as from the tracker.
        let e = ask(&keys, "since=0;colour=red").unwrap_err().to_string();
        assert!(e.contains("unknown parameter \"colour\""), "{e}");
    }

    /// `eagermot-monitor --once --recorder`: its history, and its status.
    fn check_monitor(&self) {
        let (frames, site, out, rport) = (&self.frames, self.site, &self.out, self.rport);
        let t1 = frames[20].capture_ns;
        let monitor = |extra: &[&str]| {
            let mut m = zenoh_flags(site, None, &[rport]);
            m.extend(strings(&["--once", "--json", "--recorder"]));
            m.extend(strings(extra));
            let (rc, json) =
                Proc::spawn(MONITOR, &m, &out.join("monitor.log")).wait(Duration::from_secs(30));
            assert_eq!(rc, 0, "monitor {extra:?}: see {}", out.display());
            json
        };
        // 41 frames: more JSON than a pipe holds (the monitor must not block on its output).
        let window = format!("since={t1};until={}", frames[60].capture_ns);
        let json = monitor(&["--query", &window]);
        assert!(json.len() > 64 * 1024, "{} bytes", json.len());
        let answered: Vec<TrackFrame> = serde_json::from_str(&json).unwrap();
        assert_eq!(
            answered,
            frames[20..61],
            "eagermot-monitor --once --recorder"
        );
        let st: Vec<RecorderStatus> = serde_json::from_str(&monitor(&["--status"])).unwrap();
        assert_eq!(st.len(), 1);
        assert_eq!(
            (st[0].name.as_str(), st[0].frames.get(site)),
            ("recorder", Some(&106))
        );
    }

    /// One track's history: the reference, and the tracker's own answer; windowed; every
    /// track of the latest frame.
    fn check_track_history(&self) {
        let (rt, sess, frames, keys) = (&self.rt, &self.sess, &self.frames, self.keys());
        let (mid, t1, t2) = (
            &frames[50].tracks[0],
            frames[20].capture_ns,
            frames[60].capture_ns,
        );
        let id = mid.id;
        let want: Vec<(u64, TrackMsg)> = frames
            .iter()
            .filter_map(|f| {
                f.tracks
                    .iter()
                    .find(|t| t.id == id)
                    .map(|t| (f.capture_ns, t.clone()))
            })
            .collect();
        assert!(want.len() > 5);
        rt.block_on(async {
            let rec = histories(sess, &keys.recorded_track(&id.to_string())).await;
            let trk = histories(sess, &keys.track(&id.to_string())).await;
            assert_eq!(rec.len(), 1);
            assert_eq!(rec[0].entries, want);
            assert_eq!(rec, trk, "the tracker's history of track {id}");
            let windowed = histories(
                sess,
                &format!(
                    "{}?since={t1};until={t2}",
                    keys.recorded_track(&id.to_string())
                ),
            )
            .await;
            let in_window = want.iter().filter(|e| e.0 >= t1 && e.0 <= t2).count();
            assert_eq!(
                windowed.iter().map(|h| h.entries.len()).sum::<usize>(),
                in_window
            );
            let latest = histories(sess, &keys.recorded_track("*")).await;
            assert_eq!(
                latest.len(),
                frames[105].tracks.len(),
                "a history per track of the latest frame"
            );
        });
    }

    /// Export: the subscriber's frames' result file, and the offline numbers; a window.
    fn check_export(&self) {
        let (frames, seq) = (&self.frames, self.seq);
        let (data, out) = (&self.data, &self.out);
        let exported = out.join("exported");
        let (rc, text) = self.export(&[], &exported, "export.log");
        assert_eq!(rc, 0, "export: see {}", out.display());
        assert!(text.contains("106 frames"), "{text}");
        let cfg = TrackerConfig::kitti();
        let src = Sources::kitti(data);
        let s = load_sequence(&src, seq, &cfg).unwrap();
        let direct = out.join("direct");
        received_results(&s, frames).write(&direct).unwrap();
        let file = format!("{seq}.txt");
        let (a, b) = (
            std::fs::read(exported.join(&file)).unwrap(),
            std::fs::read(direct.join(&file)).unwrap(),
        );
        assert!(!a.is_empty());
        assert!(
            a == b,
            "the exported file differs from the subscriber's frames' file"
        );
        let net = evaluate_kitti(data, &exported, &[seq.to_string()], &Class::ALL).unwrap();
        let (off, _) = track_and_evaluate(&src, &[seq.to_string()], &cfg, &[]).unwrap();
        common::assert_same(&net, &off);
        // A window: the frames of the first 3 s only.
        let until = frames[29].capture_ns.to_string();
        let (rc, text) = self.export(&["--until", &until], &out.join("window"), "export2.log");
        assert_eq!(rc, 0);
        assert!(text.contains("30 frames"), "{text}");
    }

    /// `eagermot-recorder export` of this site's sequence from the database into `dir`, with
    /// `extra` flags; its exit code and output (logged to `log`).
    fn export(&self, extra: &[&str], dir: &std::path::Path, log: &str) -> (i32, String) {
        let db = self.db.to_str().unwrap();
        let mut ex = strings(&["export", "--db", db, "--site", self.site]);
        ex.extend(strings(extra));
        ex.extend(strings(&[
            "--data",
            self.data.to_str().unwrap(),
            "--seq",
            self.seq,
        ]));
        ex.extend(strings(&["--out", dir.to_str().unwrap()]));
        Proc::spawn(RECORDER, &ex, &self.out.join(log)).wait(Duration::from_secs(30))
    }
}

/// A synthetic frame of site `ret` with one track.
fn synthetic(step: u64, capture_ns: u64) -> TrackFrame {
    TrackFrame {
        version: 1,
        site: "ret".into(),
        step,
        capture_ns,
        lidar_seq: Some(step),
        cameras: vec![],
        frame_id: "world".into(),
        ego_pose: Pose::IDENTITY,
        tracks: vec![TrackMsg {
            score: 1.5,
            size: [4.0, 2.0, 1.5],
            velocity: [1.0, 0.0, 0.0],
            ..track_msg(7, "car", [step as f64, 0.0, 0.0])
        }],
        late: vec![],
        map: None,
    }
}

/// `retention_s` and `max_frames` each take effect (whichever keeps fewer), the rows in the
/// file stay bounded, `max_window_frames` refuses a larger window, `max_message_bytes` a larger
/// frame; malformed frames are counted and the recorder goes on.
#[test]
fn retention_bounds_the_store_and_bad_input_is_counted() {
    let out = common::temp_dir("recorder-retention");
    let db = out.join("tracks.sqlite");
    let cfg = out.join("recorder.toml");
    std::fs::write(
        &cfg,
        "name = \"ret\"\ncommit_interval_ms = 100.0\nretention_s = 5.0\nmax_frames = 15\n\
         max_window_frames = 10\nmax_message_bytes = 20000\n",
    )
    .unwrap();
    let rport = free_port();
    let extra = ["--recorder-config", cfg.to_str().unwrap()];
    let _rec = spawn_recorder("*", rport, &[], &db, &extra, &out.join("recorder.log"));
    let rt = runtime();
    rt.block_on(async {
        let s = open(&[rport]).await;
        recorder_status(&s, "ret").await;
        let keys = Keys::new("eagermot", "ret");
        let put = |b: Vec<u8>| {
            let (s, k) = (s.clone(), keys.tracks());
            async move { ztimeout!(s.put(k, b)).unwrap() }
        };
        let base = 1_600_000_000_000_000_000u64;
        // Bad input first: garbage, a frame of another site on this key, a frame too large.
        put(b"not cbor".to_vec()).await;
        put(wire::encode(&TrackFrame {
            site: "x".into(),
            ..synthetic(0, base)
        }))
        .await;
        let mut big = synthetic(0, base);
        big.tracks = vec![big.tracks[0].clone(); 200];
        put(wire::encode(&big)).await;
        // 30 frames 1 s apart: retention_s keeps the last 5 s (6 frames), max_frames does not bind.
        for i in 0..30 {
            put(wire::encode(&synthetic(i, base + i * 1_000_000_000))).await;
        }
        let st = committed(&s, "ret", 30).await;
        assert_eq!(st.frames.get("ret"), Some(&6), "{st:?}");
        let kept: Vec<u64> = ztimeout!(query_recorded(&s, &keys, "since=0", T))
            .unwrap()
            .iter()
            .map(|f| f.step)
            .collect();
        assert_eq!(kept, (24..30).collect::<Vec<_>>(), "retention_s");
        // 40 frames 10 ms apart: retention_s keeps 44, max_frames the newest 15.
        let b2 = base + 30 * 1_000_000_000;
        for j in 0..40 {
            put(wire::encode(&synthetic(100 + j, b2 + j * 10_000_000))).await;
        }
        let st = committed(&s, "ret", 70).await;
        assert_eq!(st.frames.get("ret"), Some(&15), "max_frames: {st:?}");
        assert_eq!(
            (st.oldest_capture_ns, st.newest_capture_ns),
            (b2 + 25 * 10_000_000, b2 + 39 * 10_000_000)
        );
        assert_eq!(st.deleted, 55);
        assert_eq!(st.rejected.get("malformed"), Some(&1), "{st:?}");
        assert_eq!(st.rejected.get("invalid_value"), Some(&1), "{st:?}");
        assert_eq!(st.rejected.get("too_large"), Some(&1), "{st:?}");
        assert!(st.file_bytes > 0);
        // max_window_frames: 15 frames are more than 10.
        let e = ztimeout!(query_recorded(&s, &keys, "since=0", T))
            .unwrap_err()
            .to_string();
        assert!(e.contains("max_window_frames = 10"), "{e}");
        let since = b2 + 30 * 10_000_000;
        let w = ztimeout!(query_recorded(&s, &keys, &format!("since={since}"), T)).unwrap();
        assert_eq!(
            w.iter().map(|f| f.step).collect::<Vec<_>>(),
            (130..140).collect::<Vec<_>>()
        );
        ztimeout!(s.close()).ok();
    });
    assert_eq!(stored_payloads(&db).len(), 15, "rows in the file");
    assert_eq!(integrity(&db), "ok");
}

/// A tracker killed and restarted while the recorder runs (ids of the new run from its start
/// time, docs/wire.md §3.5): the recorder's history holds both runs, every frame of each.
#[test]
fn the_recorded_history_spans_a_tracker_restart() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("recorder-restart");
    let db = out.join("tracks.sqlite");
    let rt = runtime();
    let site = "rr";
    let rport = free_port();
    let _rec = spawn_recorder(site, rport, &[], &db, &[], &out.join("recorder.log"));
    // The tracker connects to the recorder: a restarted tracker finds it at once.
    let port = free_port();
    let tracker = |log: &str| {
        let mut a = zenoh_flags(site, Some(port), &[rport]);
        a.extend(strings(&["--run-for-s", "120", "--deadline-ms", "10000"]));
        let p = Proc::spawn(TRACKER, &a, &out.join(log));
        wait_listening(port);
        p
    };
    let replay = |epoch: u64, log: &str| {
        let mut a = zenoh_flags(site, None, &[port]);
        a.extend(lockstep_replay(&data, "0014", "30"));
        a.extend(strings(&["--epoch-ns", &epoch.to_string()]));
        let (rc, _) = Proc::spawn(LIDAR, &a, &out.join(log)).wait(Duration::from_secs(60));
        assert_eq!(rc, 0, "see {}", out.display());
    };
    let sess = rt.block_on(async {
        let s = open(&[rport]).await;
        recorder_status(&s, "recorder").await;
        s
    });
    let keys = Keys::new("eagermot", site);
    let mut t1 = tracker("tracker1.log");
    let e1 = 1_700_000_000_000_000_000u64;
    replay(e1, "lidar1.log");
    rt.block_on(committed(&sess, "recorder", 106));
    t1.kill();
    std::thread::sleep(Duration::from_millis(20));
    let _t2 = tracker("tracker2.log");
    let e2 = e1 + 60_000_000_000;
    replay(e2, "lidar2.log");
    rt.block_on(committed(&sess, "recorder", 212));
    let frames = rt
        .block_on(async { ztimeout!(query_recorded(&sess, &keys, "since=0", T)) })
        .unwrap();
    assert_eq!(frames.len(), 212, "both runs, every frame");
    let (run1, run2) = frames.split_at(106);
    for (i, (a, b)) in run1.iter().zip(run2).enumerate() {
        assert_eq!(
            (a.step, b.step),
            (i as u64, i as u64),
            "each run's steps from 0"
        );
        assert_eq!(
            (a.capture_ns, b.capture_ns),
            (e1 + i as u64 * 100_000_000, e2 + i as u64 * 100_000_000)
        );
    }
    let ids = |r: &[TrackFrame]| -> std::collections::BTreeSet<u64> {
        r.iter()
            .flat_map(|f| f.tracks.iter().map(|t| t.id))
            .collect()
    };
    let (i1, i2) = (ids(run1), ids(run2));
    assert!(!i1.is_empty() && !i2.is_empty());
    assert!(
        i1.last() < i2.first(),
        "the new run's ids are later: {i1:?} {i2:?}"
    );
    // The first run's tracks are still answered after the restart.
    let first = *i1.first().unwrap();
    let h = rt.block_on(histories(&sess, &keys.recorded_track(&first.to_string())));
    assert_eq!(h.len(), 1);
    assert!(h[0].entries.iter().all(|e| e.0 < e2));
    rt.block_on(async { ztimeout!(sess.close()).ok() });
}
