//! The soak run (issue 13 item 5): `cargo bench --bench soak`.
//!
//! Starts an `eagermot-tracker` process on a loopback port (lock-step deadline, ids from 1,
//! the shipped config/tracker.toml) and feeds it, through `eagermot::app::soak`, a LiDAR and
//! six cameras (the surround rig) publishing the `highway` preset in lock-step, whose traffic
//! keeps leaving and re-entering as new objects, for `EAGERMOT_SOAK_STEPS` steps (default
//! 1 000 000; the tracker stops by itself after 120 s + 5 ms per step), sampling the tracker's
//! resident memory, open tracks and history 50 times. Prints the samples as a table and the
//! ranges after the first fifth.

use eagermot::app::soak::{SoakOptions, drift, sample_line, soak};
use eagermot::net::{Keys, ZenohArgs};
use std::process::{Command, Stdio};
use std::time::Duration;

fn main() {
    // A test runner listing the targets (`cargo nextest run --all-targets`): no tests here.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let steps: u64 = std::env::var("EAGERMOT_SOAK_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let port =
        eagermot::net::args::free_loopback_port().unwrap_or_else(|e| panic!("a free port: {e}"));
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let root = env!("CARGO_MANIFEST_DIR");
    let mut tracker = Command::new(env!("CARGO_BIN_EXE_eagermot-tracker"))
        .args([
            "--no-multicast-scouting",
            "--site",
            "soak",
            "--listen",
            &endpoint,
        ])
        .args(["--deadline-ms", "10000", "--first-track-id", "1"])
        // It stops by itself even if this process is killed (at least 200 steps/s expected).
        .args(["--run-for-s", &(120 + steps / 200).to_string()])
        .args(["--tracker-config", &format!("{root}/config/tracker.toml")])
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("start the tracker: {e}"));
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap_or_else(|e| panic!("runtime: {e}"));
    let args = ZenohArgs::loopback("soak", vec![], vec![endpoint]);
    let o = SoakOptions {
        steps,
        timeout: Duration::from_secs(30),
        ..SoakOptions::default()
    };
    println!(
        "soak: {steps} lock-step steps of `{}`, seed {}",
        o.preset, o.seed
    );
    println!(
        "| step | s | tracker RSS MiB | open tracks | history frames | objects made | p99 ms |"
    );
    println!("|---|---|---|---|---|---|---|");
    let result = rt.block_on(soak(
        &args,
        &Keys::new("eagermot", "soak"),
        Some(tracker.id()),
        &o,
        |s| println!("{}", sample_line(s)),
    ));
    let _ = tracker.kill();
    let _ = tracker.wait();
    let samples = result.unwrap_or_else(|e| panic!("soak: {e}"));
    if let (Some(d), Some(last)) = (drift(&samples, 0.2), samples.last()) {
        println!(
            "after the first fifth: RSS {:.1}–{:.1} MiB, open tracks {}–{}, history {}–{} frames, {} objects made; {:.0} steps/s",
            d.rss_kib.0 as f64 / 1024.0,
            d.rss_kib.1 as f64 / 1024.0,
            d.tracks_active.0,
            d.tracks_active.1,
            d.history_frames.0,
            d.history_frames.1,
            d.new_objects,
            last.step as f64 / last.elapsed.as_secs_f64()
        );
    }
}
