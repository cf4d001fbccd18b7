//! The networked system gives the offline numbers: KITTI val sequences replayed through
//! separate LiDAR, camera and tracker processes on loopback, in lock-step, evaluated with the
//! project's evaluator, equal the offline `track` run (0.01 on every metric).

mod common;

use common::assert_same;
use common::net::*;
use eagermot::app::offline::kitti::received_results;
use eagermot::app::offline::kitti::track_and_evaluate;
use eagermot::dataset::kitti::{Sources, load_sequence, split};
use eagermot::eval::{Class, evaluate_kitti};
use eagermot::net::Keys;
use eagermot::net::monitor::FrameCollector;
use eagermot::tracking::config::TrackerConfig;
use std::time::Duration;

/// Replays one sequence in lock-step through three processes; returns its track frames.
fn replay_lockstep(
    rt: &tokio::runtime::Runtime,
    data: &std::path::Path,
    seq: &str,
    logs: &std::path::Path,
) -> Vec<eagermot::net::wire::TrackFrame> {
    let site = format!("eq{seq}");
    let (tracker, port) = lockstep_tracker(&site, &logs.join(format!("{seq}-tracker.log")));
    let rec = rt.block_on(async {
        let s = session(&site, port).await;
        let r = ztimeout!(FrameCollector::start(
            &s,
            &Keys::new("eagermot", site.clone())
        ))
        .expect("recorder");
        (s, r)
    });
    let mut common = zenoh_flags(&site, None, &[port]);
    common.extend(lockstep_replay(data, seq, "30"));
    let camera = Proc::spawn(CAMERA, &common, &logs.join(format!("{seq}-camera.log")));
    let mut largs = common.clone();
    largs.extend(strings(&["--wait-cameras", "1"]));
    let lidar = Proc::spawn(LIDAR, &largs, &logs.join(format!("{seq}-lidar.log")));
    let (rc, _) = lidar.wait(Duration::from_secs(120));
    assert_eq!(
        rc,
        0,
        "lidar replay of {seq} failed, see {}",
        logs.display()
    );
    let (rc, _) = camera.wait(Duration::from_secs(30));
    assert_eq!(
        rc,
        0,
        "camera replay of {seq} failed, see {}",
        logs.display()
    );
    let frames = rec.1.frames();
    drop(tracker);
    rt.block_on(async {
        let _ = ztimeout!(rec.0.close());
    });
    frames
}

#[test]
fn lockstep_replay_of_val_equals_offline() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("net-eq");
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    let results = out.join("results");
    std::fs::create_dir_all(&results).unwrap();
    let cfg = TrackerConfig::kitti();
    let seqs = split("val").unwrap();
    let rt = runtime();
    let src = Sources::kitti(&data);
    for seq in &seqs {
        let frames = replay_lockstep(&rt, &data, seq, &logs);
        let s = load_sequence(&src, seq, &cfg).unwrap();
        assert_eq!(
            frames.len(),
            s.frames.len(),
            "{seq}: one track frame per sweep"
        );
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f.lidar_seq, Some(i as u64), "{seq}: frames in order");
            assert_eq!(
                f.cameras,
                vec!["image_02".to_string()],
                "{seq} step {i}: camera fused"
            );
        }
        received_results(&s, &frames).write(&results).unwrap();
    }
    let net = evaluate_kitti(&data, &results, &seqs, &Class::ALL).unwrap();
    let (off, _) = track_and_evaluate(&src, &seqs, &cfg, &[]).unwrap();
    eprintln!("network:\n{}\noffline:\n{}", net.table(), off.table());
    assert_same(&net, &off);
}
