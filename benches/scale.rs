//! The fleet scale run (issue 14 item 2): `cargo bench --bench scale`.
//!
//! For each N of `EAGERMOT_SCALE_SITES` (default `1,10,50,100`): an `eagermot-router` on a
//! loopback port, N `eagermot-tracker` processes (clients of it, config/tracker.toml), and in
//! this process N sites' sensors — a LiDAR and six cameras each, publishing a simulated
//! `highway` scene at 10 Hz in real time — and one fleet monitor subscribed to every site's
//! tracks (`eagermot::app::scale`). Each site publishes `EAGERMOT_SCALE_FRAMES` frames
//! (default 300, 30 s; the first 50 not measured). `EAGERMOT_SCALE_SESSIONS` is `per-sensor`
//! (default: one Zenoh session per sensor, as separate node processes), `per-site` (one
//! session for a site's sensors) or `both`; `EAGERMOT_SCALE_TOPOLOGY=direct` runs without the
//! router (each tracker a listening peer, the monitor connected to every tracker: a vehicle's
//! LAN). Prints one table row per run.

use eagermot::app::scale::{Programs, ScaleOptions, TABLE_HEADER, Topology, scale, table_row};
use eagermot::app::sensors::Sessions;
use std::path::PathBuf;

fn env_or(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.to_string())
}

fn main() {
    // A test runner listing the targets (`cargo nextest run --all-targets`): no tests here.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let sites: Vec<usize> = env_or("EAGERMOT_SCALE_SITES", "1,10,50,100")
        .split(',')
        .map(|s| {
            s.trim()
                .parse()
                .unwrap_or_else(|e| panic!("EAGERMOT_SCALE_SITES {s:?}: {e}"))
        })
        .collect();
    let frames: u64 = env_or("EAGERMOT_SCALE_FRAMES", "300")
        .parse()
        .unwrap_or_else(|e| panic!("EAGERMOT_SCALE_FRAMES: {e}"));
    let sessions = match env_or("EAGERMOT_SCALE_SESSIONS", "per-sensor").as_str() {
        "per-sensor" => vec![Sessions::PerSensor],
        "per-site" => vec![Sessions::PerSite],
        "both" => vec![Sessions::PerSensor, Sessions::PerSite],
        s => panic!("EAGERMOT_SCALE_SESSIONS: per-sensor, per-site or both, not {s:?}"),
    };
    let topology = match env_or("EAGERMOT_SCALE_TOPOLOGY", "router").as_str() {
        "router" => Topology::Router,
        "direct" => Topology::Direct,
        s => panic!("EAGERMOT_SCALE_TOPOLOGY: router or direct, not {s:?}"),
    };
    let logs = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("scale-logs");
    std::fs::create_dir_all(&logs).unwrap_or_else(|e| panic!("{}: {e}", logs.display()));
    let programs = Programs {
        router: env!("CARGO_BIN_EXE_eagermot-router").into(),
        tracker: env!("CARGO_BIN_EXE_eagermot-tracker").into(),
        config: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config"),
        logs,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap_or_else(|e| panic!("runtime: {e}"));
    println!("scale: {frames} frames a site at 10 Hz, the first 50 not measured");
    println!("{TABLE_HEADER}");
    for s in &sessions {
        for &n in &sites {
            let o = ScaleOptions {
                sites: n,
                frames,
                warmup: 50.min(frames / 2),
                sessions: *s,
                topology,
                ..ScaleOptions::default()
            };
            match rt.block_on(scale(&programs, &o)) {
                Ok(r) => println!("{}", table_row(&r)),
                Err(e) => println!("| {n} | {s:?} | failed: {e} |"),
            }
        }
    }
}
