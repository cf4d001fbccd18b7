//! `eagermot demo`: the whole networked system on one host. LiDAR, camera, tracker and monitor
//! run as separate Zenoh peers on loopback (explicit endpoints, no multicast), replaying the
//! KITTI val sequence bundled in `data/demo/kitti` (CC BY-NC-SA 3.0, see its README); at the
//! end the monitor's recording is evaluated against the bundled ground truth, beside the
//! offline run of the same tracker.

use super::args::ZenohArgs;
use super::monitor::{Recorder, format_status, query_status};
use super::replay::{ReplayOptions, replay_camera, replay_lidar};
use super::service::{ServiceConfig, TrackerService};
use crate::eval::{Class, Report, evaluate_kitti};
use crate::kitti::sequence::format_track_frames;
use crate::kitti::{Sources, load_sequence};
use crate::offline::track_and_evaluate;
use crate::wire::Status;
use anyhow::{Context, Result, anyhow};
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
    pub progress: bool,
}

/// What the demo measured.
pub struct DemoReport {
    pub sequence: String,
    pub network: Report,
    pub offline: Report,
    pub status: Status,
    pub frames: usize,
}

/// Writes the bundled data into `dir` (laid out like `data/kitti`).
pub fn write_bundled_data(dir: &Path) -> Result<()> {
    for (name, text) in FILES {
        let p = dir.join(name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("binding a loopback port")?;
    Ok(l.local_addr()?.port())
}

/// Runs the demo; `work` is a scratch folder (the data copy and the results).
pub async fn run_demo(o: &DemoOptions, work: &Path) -> Result<DemoReport> {
    let (data, seq) = match &o.data {
        Some((d, s)) => (d.clone(), s.clone()),
        None => {
            let d = work.join("kitti");
            write_bundled_data(&d)?;
            (d, SEQ.to_string())
        }
    };
    let cfg = ServiceConfig::kitti();
    let sources = Sources::kitti(&data);
    let sequence = load_sequence(&sources, &seq, &cfg.tracker)?;
    let n = sequence.frames.len();
    let names = cfg.tracker.class_names();

    let port = free_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let site = "demo";
    let tracker_args = ZenohArgs::loopback(site, vec![ep.clone()], vec![]);
    let peer = || ZenohArgs::loopback(site, vec![], vec![ep.clone()]);
    let keys = tracker_args.keys();

    let mut scfg = cfg.clone();
    scfg.service.first_track_id = Some(1);
    if o.lockstep {
        scfg.sync.deadline_ms = 10_000.0;
    }
    let tracker_session = tracker_args.open().await?;
    let tracker = TrackerService::start(tracker_session.clone(), keys.clone(), scfg).await?;
    let monitor = peer().open().await?;
    let recorder = Recorder::start(&monitor, &keys).await?;
    let camera_session = peer().open().await?;
    let lidar_session = peer().open().await?;

    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)?
        .as_nanos() as u64;
    let ro = ReplayOptions {
        lockstep: o.lockstep,
        rate_hz: o.rate_hz,
        epoch_ns: if o.lockstep {
            None
        } else {
            Some((now / 1_000_000_000 + 3) * 1_000_000_000)
        },
        timeout: Duration::from_secs(30),
        ..Default::default()
    };
    let cam_opts = ReplayOptions {
        sensor: "image_02".into(),
        offset_ms: if o.lockstep { 0.0 } else { 30.0 },
        jitter_ms: if o.lockstep { 0.0 } else { 10.0 },
        ..ro.clone()
    };
    let lidar_opts = ReplayOptions {
        wait_cameras: 1,
        ..ro
    };
    let (k1, k2, s1, s2, n1, n2) = (
        keys.clone(),
        keys.clone(),
        sequence.clone(),
        sequence.clone(),
        names.clone(),
        names.clone(),
    );
    let cam_task = tokio::spawn(async move {
        let cam = s1.camera.clone();
        replay_camera(&camera_session, &k1, &s1.frames, 0, cam, &n1, &cam_opts).await
    });
    let lidar_task = tokio::spawn(async move {
        replay_lidar(&lidar_session, &k2, &s2.frames, &n2, &lidar_opts).await
    });

    let bar = if o.progress {
        let b = ProgressBar::new(n as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} track frames {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    while !lidar_task.is_finished() {
        bar.set_position(recorder.len() as u64);
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    lidar_task.await.map_err(|e| anyhow!("lidar task: {e}"))??;
    cam_task.await.map_err(|e| anyhow!("camera task: {e}"))??;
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
        .ok_or_else(|| anyhow!("the tracker did not answer the status query"))?;
    let frames = recorder.frames();
    tracker.stop().await?;
    for s in [&monitor, &tracker_session] {
        let _ = s.close().await;
    }

    let results = work.join("results");
    std::fs::create_dir_all(&results)?;
    std::fs::write(
        results.join(format!("{seq}.txt")),
        format_track_frames(&sequence, &frames),
    )?;
    let network = evaluate_kitti(&data, &results, std::slice::from_ref(&seq), &Class::ALL)?;
    let (offline, _) = track_and_evaluate(&sources, std::slice::from_ref(&seq), &cfg.tracker, &[])?;
    Ok(DemoReport {
        sequence: seq,
        network,
        offline,
        status,
        frames: frames.len(),
    })
}

/// Prints the demo's report.
pub fn print_report(r: &DemoReport) {
    println!(
        "KITTI sequence {}: {} track frames received by the monitor\n",
        r.sequence, r.frames
    );
    print!("{}", format_status(std::slice::from_ref(&r.status)));
    println!("\n== Networked run (LiDAR, camera, tracker, monitor as Zenoh peers on loopback)");
    print!("{}", r.network.table());
    println!("\n== The same tracker offline");
    print!("{}", r.offline.table());
}
