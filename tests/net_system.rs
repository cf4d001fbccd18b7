//! The networked system under real-time pacing, bad input, a camera that dies and comes back,
//! and two sites watched by one monitor. Real binaries on loopback, ports chosen at run time.

mod common;

use common::net::*;
use eagermot::app::offline::kitti::received_results;
use eagermot::app::offline::kitti::track_and_evaluate;
use eagermot::dataset::kitti::{Sources, load_sequence};
use eagermot::eval::{Class, Report, evaluate_kitti};
use eagermot::net::Keys;
use eagermot::net::clock::wall_ns as now_ns;
use eagermot::net::monitor::{FrameCollector, query_status};
use eagermot::net::wire::{
    self, Box2DMsg, Box3DMsg, Boxes2DBatch, Boxes3DBatch, Pose, Status, TrackFrame,
};
use eagermot::tracking::config::TrackerConfig;
use std::path::Path;
use std::time::Duration;

fn samota(r: &Report, c: Class) -> f64 {
    100.0
        * r.class(c)
            .and_then(|c| c.kitti3d.as_ref())
            .map_or(f64::NAN, |a| a.samota)
}

fn evaluate_frames(data: &Path, seq: &str, frames: &[TrackFrame], dir: &Path) -> Report {
    let cfg = TrackerConfig::kitti();
    let s = load_sequence(&Sources::kitti(data), seq, &cfg).unwrap();
    received_results(&s, frames).write(dir).unwrap();
    evaluate_kitti(data, dir, &[seq.to_string()], &Class::ALL).unwrap()
}

fn offline(data: &Path, seq: &str) -> Report {
    track_and_evaluate(
        &Sources::kitti(data),
        &[seq.to_string()],
        &TrackerConfig::kitti(),
        &[],
    )
    .unwrap()
    .0
}

async fn status(s: &zenoh::Session, site: &str) -> Status {
    let st = ztimeout!(query_status(
        s,
        &Keys::new("eagermot", site),
        Duration::from_secs(2)
    ))
    .unwrap();
    st.into_iter().next().expect("a status reply")
}

struct Site {
    site: String,
    port: u16,
    _tracker: Proc,
}

fn start_tracker(site: &str, logs: &Path, extra: &[&str]) -> Site {
    let port = free_port();
    let mut a = zenoh_flags(site, Some(port), &[]);
    a.extend(strings(&["--first-track-id", "1", "--run-for-s", "90"]));
    a.extend(strings(extra));
    let t = Proc::spawn(TRACKER, &a, &logs.join(format!("{site}-tracker.log")));
    wait_listening(port);
    Site {
        site: site.to_string(),
        port,
        _tracker: t,
    }
}

fn replay_args(s: &Site, data: &Path, seq: &str, extra: &[&str]) -> Vec<String> {
    let mut a = zenoh_flags(&s.site, None, &[s.port]);
    a.extend(replay_data(data, seq, "30"));
    a.extend(strings(extra));
    a
}

/// 10 Hz real time, the camera's capture times +30 ms ± 10 ms from the LiDAR's and the LiDAR's
/// publications delayed by up to 40 ms (mixed arrival order); meanwhile a second site runs a
/// lock-step replay, and one monitor asking `--site '*'` gets both sites' tracks.
#[test]
fn real_time_with_offset_jitter_and_two_sites() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-rt");
    let rt = runtime();
    let a = start_tracker("rt_a", &out, &[]);
    let b = start_tracker("rt_b", &out, &["--deadline-ms", "10000"]);
    let (sess, rec) = rt.block_on(async {
        let s = session("rt_a", a.port).await;
        let r = ztimeout!(FrameCollector::start(&s, &Keys::new("eagermot", "rt_a"))).unwrap();
        (s, r)
    });
    // Frame 0 well after the nodes are up, even on a loaded machine: a camera that reaches its
    // loop after its frame times skips those frames (as a restarted camera does).
    let epoch = (now_ns() / 1_000_000_000 + 8) * 1_000_000_000;
    let ep = epoch.to_string();
    let seq = "0014";
    let cam = Proc::spawn(
        CAMERA,
        &replay_args(
            &a,
            &data,
            seq,
            &["--epoch-ns", &ep, "--offset-ms", "30", "--jitter-ms", "10"],
        ),
        &out.join("a-camera.log"),
    );
    let lidar = Proc::spawn(
        LIDAR,
        &replay_args(
            &a,
            &data,
            seq,
            &[
                "--epoch-ns",
                &ep,
                "--publish-delay-ms",
                "40",
                "--wait-cameras",
                "1",
            ],
        ),
        &out.join("a-lidar.log"),
    );
    // Site b, lock-step, at the same time.
    let cam_b = Proc::spawn(
        CAMERA,
        &replay_args(&b, &data, "0012", &["--lockstep"]),
        &out.join("b-camera.log"),
    );
    let lidar_b = Proc::spawn(
        LIDAR,
        &replay_args(&b, &data, "0012", &["--lockstep", "--wait-cameras", "1"]),
        &out.join("b-lidar.log"),
    );
    assert_eq!(lidar_b.wait(Duration::from_secs(60)).0, 0);
    assert_eq!(cam_b.wait(Duration::from_secs(30)).0, 0);
    assert_eq!(
        lidar.wait(Duration::from_secs(60)).0,
        0,
        "see {}",
        out.display()
    );
    assert_eq!(cam.wait(Duration::from_secs(30)).0, 0);
    let frames = rec.frames();
    assert_eq!(frames.len(), 106, "one track frame per sweep");

    // Both sites answer a fleet monitor asking every site (the monitor connects to site a's
    // tracker and b's).
    let mut m = zenoh_flags("*", None, &[a.port, b.port]);
    m.extend(strings(&["--once", "--json", "--timeout-s", "3"]));
    let (rc, json) =
        Proc::spawn(MONITOR, &m, &out.join("monitor.log")).wait(Duration::from_secs(30));
    assert_eq!(rc, 0);
    let answered: Vec<TrackFrame> = serde_json::from_str(&json).unwrap();
    let mut sites: Vec<&str> = answered.iter().map(|f| f.site.as_str()).collect();
    sites.sort();
    assert_eq!(sites, vec!["rt_a", "rt_b"]);

    let st = rt.block_on(status(&sess, "rt_a"));
    let c = &st.cameras[0];
    eprintln!("status: {st:?}");
    assert_eq!(st.steps, 106);
    // Nearly every batch fused; what was not is counted as late or unmatched.
    assert!(c.fused >= 100, "{c:?}");
    assert_eq!(
        c.batches, 106,
        "the camera skipped frames (started late?): {c:?}"
    );
    let dropped: u64 = c.dropped.values().sum();
    assert_eq!(c.fused + dropped, c.batches, "{c:?}");

    let net = evaluate_frames(&data, seq, &frames, &out);
    let off = offline(&data, seq);
    for cl in [Class::Car, Class::Pedestrian] {
        let (n, o) = (samota(&net, cl), samota(&off, cl));
        eprintln!("{cl}: real time {n:.2}, offline {o:.2}");
        assert!(
            (n - o).abs() <= 0.5,
            "{cl}: real time {n:.2} vs offline {o:.2}"
        );
    }
    rt.block_on(async { ztimeout!(sess.close()).ok() });
}

fn batch3(sensor: &str, seq: u64, capture_ns: u64, boxes: Vec<Box3DMsg>) -> Boxes3DBatch {
    Boxes3DBatch {
        version: 1,
        sensor: sensor.into(),
        seq,
        capture_ns,
        frame_id: "base_link".into(),
        pose_frame: None,
        ego_pose: Pose::IDENTITY,
        boxes,
    }
}

fn car(x: f64) -> Box3DMsg {
    Box3DMsg {
        class: "car".into(),
        score: 5.0,
        center: [x, 1.0, 0.8],
        size: [4.0, 1.8, 1.5],
        yaw: 0.0,
        velocity: None,
    }
}

/// Bad input published raw on the tracker's keys while a good lock-step replay runs: the
/// tracker neither panics nor stalls, counts each kind, logs at a bounded rate, and the good
/// stream's tracks are the offline ones.
#[test]
fn bad_network_input_is_counted_and_changes_nothing() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-bad");
    let rt = runtime();
    // The longest val sequence, so that the flood happens while the good replay runs.
    let seq = "0019";
    let s = start_tracker(
        "bad",
        &out,
        &[
            "--deadline-ms",
            "10000",
            "--tracker-config",
            concat!(env!("CARGO_MANIFEST_DIR"), "/config/tracker.toml"),
        ],
    );
    let keys = Keys::new("eagermot", "bad");
    let (sess, rec) = rt.block_on(async {
        let x = session("bad", s.port).await;
        let r = ztimeout!(FrameCollector::start(&x, &keys)).unwrap();
        (x, r)
    });
    let cam = Proc::spawn(
        CAMERA,
        &replay_args(&s, &data, seq, &["--lockstep", "--rate", "10"]),
        &out.join("camera.log"),
    );
    // Paced to at least 8 ms a sweep (8.5 s for 0019), so that the flood surely happens
    // while it runs; lock-step results do not depend on the pace.
    let mut lidar = Some(Proc::spawn(
        LIDAR,
        &replay_args(
            &s,
            &data,
            seq,
            &[
                "--lockstep",
                "--wait-cameras",
                "1",
                "--min-interval-ms",
                "8",
            ],
        ),
        &out.join("lidar.log"),
    ));
    // Wait for the good stream to be under way, then flood.
    let (lk, ck) = (keys.lidar_boxes("velodyne"), keys.camera_boxes("image_02"));
    let injected = rt.block_on(async {
        assert!(
            eventually(Duration::from_secs(30), || rec.len() >= 5).await,
            "good stream did not start"
        );
        let far = now_ns() + 3_600_000_000_000;
        let mut nan = car(5.0);
        nan.center[0] = f64::NAN;
        let mut inf = car(5.0);
        inf.size[1] = f64::INFINITY;
        let mut neg = car(5.0);
        neg.size[0] = -4.0;
        let mut absurd = car(5.0);
        absurd.size[0] = 1e5;
        let mut wrong_version = batch3("velodyne", 1_000_000, 0, vec![car(5.0)]);
        wrong_version.version = 99;
        let huge = wire::encode(&batch3("velodyne", 1_000_001, 0, vec![car(5.0); 300_000]));
        let many = wire::encode(&batch3("velodyne", 1_000_002, 0, vec![car(5.0); 20_000]));
        let mut trailing = wire::encode(&batch3("velodyne", 1_000_003, 0, vec![]));
        trailing.extend_from_slice(b"junk");
        let ghost = Boxes2DBatch {
            version: 1,
            sensor: "ghost".into(),
            seq: 0,
            capture_ns: 0,
            boxes: vec![Box2DMsg {
                class: "car".into(),
                score: 0.9,
                bbox: [0.0, 0.0, 10.0, 10.0],
                mask: None,
            }],
        };
        let old_cam = Boxes2DBatch {
            version: 1,
            sensor: "image_02".into(),
            seq: 0,
            capture_ns: 0,
            boxes: vec![],
        };
        let payloads: Vec<(String, Vec<u8>)> = vec![
            (lk.clone(), b"not cbor at all".to_vec()),
            (ck.clone(), vec![0xff, 0x00, 0x13]),
            (lk.clone(), wire::encode(&wrong_version)),
            (
                lk.clone(),
                wire::encode(&batch3("velodyne", 1_000_010, 0, vec![nan])),
            ),
            (
                lk.clone(),
                wire::encode(&batch3("velodyne", 1_000_011, 0, vec![inf])),
            ),
            (
                lk.clone(),
                wire::encode(&batch3("velodyne", 1_000_012, 0, vec![neg])),
            ),
            (
                lk.clone(),
                wire::encode(&batch3("velodyne", 1_000_013, 0, vec![absurd])),
            ),
            (lk.clone(), huge),
            (lk.clone(), many),
            (lk.clone(), trailing),
            (keys.camera_boxes("ghost"), wire::encode(&ghost)),
            // Duplicate and out-of-order sequence numbers of the good streams.
            (
                lk.clone(),
                wire::encode(&batch3("velodyne", 0, 0, vec![car(5.0)])),
            ),
            (
                lk.clone(),
                wire::encode(&batch3("velodyne", 1, 0, vec![car(5.0)])),
            ),
            (ck.clone(), wire::encode(&old_cam)),
            // A capture time an hour in the future, from another LiDAR name.
            (
                keys.lidar_boxes("velodyne2"),
                wire::encode(&batch3("velodyne2", 0, far, vec![car(5.0)])),
            ),
        ];
        let mut n = 0u64;
        for round in 0..20 {
            // Duplicates of the good streams' latest sequence numbers. The good LiDAR and
            // camera publish sweep N+1 as soon as the track frame of N is out, so N+1 is the
            // newest seen by the tracker (duplicate) or not seen yet: a capture time in the
            // future makes sure the copy is rejected either way and never taken for the real one.
            let next = rec.frames().last().and_then(|f| f.lidar_seq).unwrap_or(0) + 1;
            let dup_l = batch3("velodyne", next, far, vec![car(5.0)]);
            let dup_c = Boxes2DBatch {
                version: 1,
                sensor: "image_02".into(),
                seq: next,
                capture_ns: far,
                boxes: vec![],
            };
            for (k, p) in [
                (lk.clone(), wire::encode(&dup_l)),
                (ck.clone(), wire::encode(&dup_c)),
            ] {
                ztimeout!(
                    sess.put(k, p)
                        .congestion_control(zenoh::qos::CongestionControl::Block)
                )
                .unwrap();
                n += 1;
            }
            for (k, p) in &payloads {
                if round > 0 && p.len() > 1_000_000 {
                    continue; // the huge batch once is enough
                }
                ztimeout!(
                    sess.put(k, p.clone())
                        .congestion_control(zenoh::qos::CongestionControl::Block)
                )
                .unwrap();
                n += 1;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        // The flood is over while the good stream still runs (else the test proves nothing).
        assert!(
            rec.len() < 1059,
            "the good replay ended before the flood did"
        );
        n
    });
    let (rc, _) = lidar.take().unwrap().wait(Duration::from_secs(60));
    assert_eq!(rc, 0, "the good replay finished, see {}", out.display());
    assert_eq!(cam.wait(Duration::from_secs(30)).0, 0);
    let frames = rec.frames();
    assert_eq!(frames.len(), 1059);
    let st = rt.block_on(status(&sess, "bad"));
    eprintln!("{injected} bad messages; status: {st:?}");
    for kind in [
        "malformed",
        "wrong_version",
        "non_finite",
        "invalid_value",
        "too_large",
        "too_many_items",
        "trailing_bytes",
        "unknown_camera",
        "duplicate_seq",
        "out_of_order_seq",
        "future",
    ] {
        assert!(
            st.rejected.get(kind).copied().unwrap_or(0) >= 1,
            "{kind} not counted: {:?}",
            st.rejected
        );
    }
    // The good stream: every sweep fused with its camera, and the same numbers as offline.
    assert!(
        frames
            .iter()
            .all(|f| f.cameras == vec!["image_02".to_string()])
    );
    let net = evaluate_frames(&data, seq, &frames, &out);
    let off = offline(&data, seq);
    for cl in [Class::Car, Class::Pedestrian] {
        assert!((samota(&net, cl) - samota(&off, cl)).abs() < 1e-6, "{cl}");
    }
    // Logged at a bounded rate: a line per kind and interval, not per message.
    drop(s);
    let log = std::fs::read_to_string(out.join("bad-tracker.log")).unwrap();
    let warn_lines = log
        .lines()
        .filter(|l| l.contains("rejected input") || l.contains("dropped input"))
        .count();
    assert!(
        (5..=60).contains(&warn_lines),
        "{warn_lines} log lines for {injected} bad messages"
    );
    rt.block_on(async { ztimeout!(sess.close()).ok() });
}

/// A camera process killed mid-run: the tracker goes on 3D-only, reports the camera gone, and
/// fuses it again when it restarts.
#[test]
fn camera_killed_and_restarted() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-kill");
    let rt = runtime();
    let seq = "0014";
    let s = start_tracker("kill", &out, &[]);
    let keys = Keys::new("eagermot", "kill");
    let (sess, rec) = rt.block_on(async {
        let x = session("kill", s.port).await;
        let r = ztimeout!(FrameCollector::start(&x, &keys)).unwrap();
        (x, r)
    });
    let epoch = (now_ns() / 1_000_000_000 + 8) * 1_000_000_000;
    let ep = epoch.to_string();
    let cam_args = replay_args(&s, &data, seq, &["--epoch-ns", &ep, "--offset-ms", "20"]);
    let mut cam = Proc::spawn(CAMERA, &cam_args, &out.join("camera1.log"));
    let lidar = Proc::spawn(
        LIDAR,
        &replay_args(&s, &data, seq, &["--epoch-ns", &ep, "--wait-cameras", "1"]),
        &out.join("lidar.log"),
    );
    rt.block_on(async {
        assert!(eventually(Duration::from_secs(30), || rec.len() >= 30).await);
    });
    cam.kill();
    let gone = rt.block_on(async {
        let mut st = status(&sess, "kill").await;
        for _ in 0..100 {
            if !st.cameras[0].alive {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
            st = status(&sess, "kill").await;
        }
        st
    });
    assert!(!gone.cameras[0].alive, "camera reported gone: {gone:?}");
    assert!(gone.cameras[0].gone >= 1);
    rt.block_on(async {
        let n = rec.len();
        assert!(
            eventually(Duration::from_secs(10), || rec.len() >= n + 15).await,
            "tracker goes on without the camera"
        );
    });
    let cam2 = Proc::spawn(CAMERA, &cam_args, &out.join("camera2.log"));
    assert_eq!(lidar.wait(Duration::from_secs(60)).0, 0);
    let _ = cam2.wait(Duration::from_secs(30));
    let frames = rec.frames();
    assert_eq!(frames.len(), 106);
    let fused: Vec<bool> = frames.iter().map(|f| !f.cameras.is_empty()).collect();
    // A camera that came up after its frame-0 time would skip frames (and say so): then the
    // first steps are 3D-only for a reason that is not the kill.
    let log = std::fs::read_to_string(out.join("camera1.log")).unwrap_or_default();
    assert!(
        !log.contains("skipping"),
        "the camera started late, not a kill gap: {log}"
    );
    let first_gap = fused
        .iter()
        .position(|f| !f)
        .expect("3D-only steps while the camera was gone");
    let back = fused[first_gap..]
        .iter()
        .position(|f| *f)
        .map(|p| p + first_gap)
        .expect("fused again after the restart");
    assert!(
        first_gap >= 25 && back > first_gap + 10,
        "gap {first_gap}..{back}"
    );
    assert!(
        fused[back..].iter().filter(|f| **f).count() >= 10,
        "{fused:?}"
    );
    let st = rt.block_on(status(&sess, "kill"));
    assert_eq!(
        st.cameras.len(),
        1,
        "the restarted camera is the same camera"
    );
    eprintln!(
        "status after restart: {st:?}, 3D-only steps {}..{back}",
        first_gap
    );
    rt.block_on(async { ztimeout!(sess.close()).ok() });
}

/// `eagermot-monitor --mcap`: a live monitor records every track frame it receives and the
/// tracker's status as an MCAP file.
#[test]
fn a_live_monitor_records_mcap() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-mcap");
    let a = start_tracker("mc", &out, &["--deadline-ms", "10000"]);
    let file = out.join("live.mcap");
    let mut m = zenoh_flags("mc", None, &[a.port]);
    m.extend(strings(&[
        "--frames",
        "106",
        "--duration-s",
        "40",
        "--quiet",
        "--mcap",
    ]));
    m.push(file.to_string_lossy().into_owned());
    let monitor = Proc::spawn(MONITOR, &m, &out.join("monitor.log"));
    std::thread::sleep(Duration::from_millis(1500));
    let cam = Proc::spawn(
        CAMERA,
        &replay_args(&a, &data, "0014", &["--lockstep"]),
        &out.join("camera.log"),
    );
    let lidar = Proc::spawn(
        LIDAR,
        &replay_args(&a, &data, "0014", &["--lockstep", "--wait-cameras", "1"]),
        &out.join("lidar.log"),
    );
    assert_eq!(lidar.wait(Duration::from_secs(60)).0, 0);
    assert_eq!(cam.wait(Duration::from_secs(30)).0, 0);
    let (rc, stdout) = monitor.wait(Duration::from_secs(60));
    assert_eq!(rc, 0, "see {}", out.display());
    let received: usize = stdout
        .lines()
        .find_map(|l| l.strip_suffix(" steps missing"))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count in {stdout}"));
    assert!(received >= 100, "{stdout}");
    let bytes = std::fs::read(&file).unwrap();
    let mut updates = 0;
    let mut statuses = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        match msg.channel.topic.as_str() {
            "/mc/tracks" => updates += 1,
            "/mc/status" => {
                statuses.push(serde_json::from_slice::<serde_json::Value>(&msg.data).unwrap())
            }
            _ => {}
        }
    }
    assert_eq!(
        updates, received,
        "one scene update per track frame received"
    );
    let last = statuses.last().expect("the status at the end");
    assert_eq!(last["steps"], 106);
}
