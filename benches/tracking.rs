//! Tracking speed on the KITTI val split: `cargo bench --bench tracking`.
//!
//! Loads the 11 val sequences (PointRCNN + RRC detections) once, then runs a fresh tracker over
//! all of them `EAGERMOT_BENCH_REPEAT` times (default 20) on one thread, and prints frames per
//! second of the time inside the tracker (parsing excluded), best and median, with and without
//! the 2D detections. Data: `../shared/data/kitti` or `EAGERMOT_KITTI`.

use eagermot::config::TrackerConfig;
use eagermot::kitti::sequence::VAL;
use eagermot::kitti::{Sources, load_sequence, track_sequence};
use std::path::PathBuf;
use std::time::Duration;

fn main() {
    let data = std::env::var_os("EAGERMOT_KITTI")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti"));
    if !data.is_dir() {
        eprintln!("no KITTI data at {}: set EAGERMOT_KITTI", data.display());
        return;
    }
    let repeat: usize = std::env::var("EAGERMOT_BENCH_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    for use_2d in [true, false] {
        let mut cfg = TrackerConfig::kitti();
        cfg.tracker.use_2d = use_2d;
        let mut src = Sources::kitti(&data);
        if !use_2d {
            src.det2d = None;
        }
        let seqs: Vec<_> = VAL
            .iter()
            .map(|s| load_sequence(&src, s, &cfg).unwrap_or_else(|e| panic!("{e}")))
            .collect();
        let frames: usize = seqs.iter().map(|s| s.frames.len()).sum();
        let dets: usize = seqs
            .iter()
            .flat_map(|s| &s.frames)
            .map(|f| f.dets3d.len() + f.dets2d.iter().map(Vec::len).sum::<usize>())
            .sum();
        let mut times: Vec<Duration> = (0..repeat)
            .map(|_| {
                seqs.iter()
                    .map(|s| track_sequence(s, &cfg).tracker_time)
                    .sum()
            })
            .collect();
        times.sort();
        let fps = |d: Duration| frames as f64 / d.as_secs_f64();
        println!(
            "tracking KITTI val ({} 2D): {frames} frames, {dets} detections, {repeat} runs: best {:.0} frames/s, median {:.0} frames/s ({:.1} µs/frame)",
            if use_2d { "with" } else { "without" },
            fps(times[0]),
            fps(times[times.len() / 2]),
            times[times.len() / 2].as_secs_f64() * 1e6 / frames as f64
        );
    }
}
