//! Latency of the networked tracker: `cargo bench --bench network`.
//!
//! Replays KITTI val sequences through separate `eagermot-lidar`, `eagermot-camera` and
//! `eagermot-tracker` processes on loopback and reads the tracker's status: the latency from
//! the arrival of a step's last input (sweep or camera batch) to the publication of its track
//! frame, p50 and p99 per sequence. Lock-step for the whole val split (`EAGERMOT_BENCH_SEQS` to
//! choose), then 10 Hz real time with the camera +30 ms ± 10 ms for `EAGERMOT_BENCH_RT` (default
//! 0014). Data: `../shared/data/kitti`.

#[path = "../tests/common/net.rs"]
mod net;

use eagermot::app::offline::kitti::received_results;
use eagermot::app::offline::kitti::track_and_evaluate;
use eagermot::dataset::kitti::{Sources, load_sequence};
use eagermot::eval::{Class, evaluate_kitti};
use eagermot::net::Keys;
use eagermot::net::monitor::{FrameCollector, query_status};
use eagermot::tracking::config::TrackerConfig;
use net::*;
use std::path::PathBuf;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

fn run(
    data: &std::path::Path,
    seq: &str,
    realtime: bool,
    logs: &std::path::Path,
) -> (
    eagermot::net::wire::Status,
    Vec<eagermot::net::wire::TrackFrame>,
) {
    let port = free_port();
    let site = format!("bench{seq}");
    let mut t = zenoh_flags(&site, Some(port), &[]);
    t.extend(strings(&["--run-for-s", "600"]));
    if !realtime {
        t.extend(strings(&["--deadline-ms", "10000"]));
    }
    let _tracker = Proc::spawn(TRACKER, &t, &logs.join(format!("{seq}-tracker.log")));
    wait_listening(port);
    let rt = runtime();
    let (sess, rec) = rt.block_on(async {
        let s = session(&site, port).await;
        let r = FrameCollector::start(&s, &Keys::new("eagermot", site.clone()))
            .await
            .expect("recorder");
        (s, r)
    });
    let mut c = zenoh_flags(&site, None, &[port]);
    c.extend(strings(&[
        "--data",
        data.to_str().unwrap_or("."),
        "--seq",
        seq,
        "--timeout-s",
        "60",
    ]));
    let mut cam = c.clone();
    let mut lid = c;
    if realtime {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        let ep = ((now / 1_000_000_000 + 5) * 1_000_000_000).to_string();
        cam.extend(strings(&[
            "--epoch-ns",
            &ep,
            "--offset-ms",
            "30",
            "--jitter-ms",
            "10",
        ]));
        lid.extend(strings(&["--epoch-ns", &ep, "--wait-cameras", "1"]));
    } else {
        cam.push("--lockstep".into());
        lid.extend(strings(&["--lockstep", "--wait-cameras", "1"]));
    }
    let camera = Proc::spawn(CAMERA, &cam, &logs.join(format!("{seq}-camera.log")));
    let lidar = Proc::spawn(LIDAR, &lid, &logs.join(format!("{seq}-lidar.log")));
    assert_eq!(
        lidar.wait(Duration::from_secs(600)).0,
        0,
        "lidar replay failed: {}",
        logs.display()
    );
    let _ = camera.wait(Duration::from_secs(60));
    let st = rt.block_on(async {
        let st = query_status(
            &sess,
            &Keys::new("eagermot", site.clone()),
            Duration::from_secs(3),
        )
        .await;
        st.ok().and_then(|v| v.into_iter().next()).expect("status")
    });
    let frames = rec.frames();
    rt.block_on(async {
        let _ = sess.close().await;
    });
    (st, frames)
}

fn main() {
    // A test runner listing the targets (`cargo nextest run --all-targets`): no tests here.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti");
    if !data.is_dir() {
        eprintln!("no KITTI data at {}", data.display());
        return;
    }
    let logs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-network-logs");
    let _ = std::fs::create_dir_all(&logs);
    let lock: Vec<String> = std::env::var("EAGERMOT_BENCH_SEQS")
        .unwrap_or_else(|_| "0001,0006,0008,0010,0012,0013,0014,0015,0016,0018,0019".into())
        .split(',')
        .map(str::to_string)
        .collect();
    let rts: Vec<String> = std::env::var("EAGERMOT_BENCH_RT")
        .unwrap_or_else(|_| "0014".into())
        .split(',')
        .map(str::to_string)
        .collect();
    let cfg = TrackerConfig::kitti();
    let src = Sources::kitti(&data);
    for (mode, seqs, realtime) in [("lock-step", &lock, false), ("10 Hz real time", &rts, true)] {
        let (mut steps, mut wsum, mut p99max) = (0u64, 0.0, 0.0f64);
        let results = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!(
            "target/bench-network-results/{}",
            if realtime { "realtime" } else { "lockstep" }
        ));
        let _ = std::fs::create_dir_all(&results);
        for seq in seqs {
            let (st, frames) = run(&data, seq, realtime, &logs);
            if let Ok(s) = load_sequence(&src, seq, &cfg) {
                let _ = received_results(&s, &frames).write(&results);
            }
            let fused: u64 = st.cameras.iter().map(|c| c.fused).sum();
            println!(
                "{mode:>16} {seq}: {} steps, {fused} camera batches fused, latency p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms, rejected {:?}",
                st.steps, st.latency.p50_ms, st.latency.p99_ms, st.latency.max_ms, st.rejected
            );
            steps += st.steps;
            wsum += st.latency.p50_ms * st.steps as f64;
            p99max = p99max.max(st.latency.p99_ms);
        }
        if steps > 0 {
            println!(
                "{mode:>16} all: {steps} steps, step-weighted mean of p50 {:.3} ms, largest p99 {:.3} ms",
                wsum / steps as f64,
                p99max
            );
            // The recorded tracks against the ground truth, beside the offline run.
            let net = evaluate_kitti(&data, &results, seqs, &Class::ALL);
            let off = track_and_evaluate(&src, seqs, &cfg, &[]);
            if let (Ok(net), Ok((off, _))) = (net, off) {
                println!(
                    "{mode}, networked:\n{}\n{mode}, offline:\n{}",
                    net.table(),
                    off.table()
                );
            }
        }
    }
}
