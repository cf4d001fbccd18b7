//! Tracking speed: `cargo bench --bench tracking`.
//!
//! KITTI val: loads the 11 val sequences (PointRCNN + RRC detections) once, then runs a fresh
//! tracker over all of them `EAGERMOT_BENCH_REPEAT` times (default 20) on one thread, and
//! prints frames per second of the time inside the tracker (parsing excluded), best and
//! median, with and without the 2D detections. Data: `../shared/data/kitti` or
//! `EAGERMOT_KITTI` (skipped when absent).
//!
//! Crowd: the simulator's `crowd` preset (1000 objects around a roadside pole with six
//! cameras), `EAGERMOT_BENCH_CROWD_FRAMES` frames (default 100), simulated once, tracked
//! `EAGERMOT_BENCH_REPEAT / 4` times; then one profiled run of each workload prints where the
//! time goes, phase by phase.
//!
//! nuScenes: the `crowd` preset written as a nuScenes dataroot (40 key frames at 2 Hz, six
//! cameras, at most 500 3D boxes per sample as the submission format allows) under
//! target/bench-nuscenes, read back through the tables, the detection submission and the 2D
//! file as `eagermot track nuscenes` reads them, then tracked `EAGERMOT_BENCH_REPEAT` times
//! with config/nuscenes.toml, with and without 2D.
//!
//! `EAGERMOT_BENCH_ONLY=kitti,crowd,nuscenes` (any of them, comma-separated) runs only those.

use eagermot::dataset::kitti::VAL;
use eagermot::dataset::kitti::{Sources, load_sequence, track_sequence};
use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::tracker::{FrameInput, PhaseTimes, Tracker};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Runs a fresh tracker over the frames; returns the time inside `step` and, when profiled,
/// where it went.
fn run(
    cfg: &TrackerConfig,
    cams: &[eagermot::tracking::geometry::Camera],
    frames: &[FrameInput],
    profile: bool,
) -> (Duration, Option<PhaseTimes>, usize) {
    let mut t = Tracker::new(cfg.clone(), cams.to_vec());
    t.set_profiling(profile);
    let mut out = Vec::new();
    let mut live = 0;
    let t0 = Instant::now();
    for f in frames {
        t.step_into(f, &mut out);
        live += t.tracks().len();
    }
    (t0.elapsed(), t.phase_times(), live)
}

/// Mean 3D and 2D (all cameras) detections per frame.
fn detections_per_frame(frames: &[FrameInput]) -> (f64, f64) {
    let n = frames.len().max(1) as f64;
    let d3 = frames.iter().map(|f| f.dets3d.len()).sum::<usize>() as f64;
    let d2 = frames
        .iter()
        .map(|f| f.dets2d.iter().map(Vec::len).sum::<usize>())
        .sum::<usize>() as f64;
    (d3 / n, d2 / n)
}

fn print_phases(what: &str, p: &PhaseTimes, frames: usize) {
    let total = p.total().as_secs_f64();
    let parts: Vec<String> = p
        .phases()
        .iter()
        .map(|(n, d)| {
            format!(
                "{n} {:.1} µs ({:.0} %)",
                d.as_secs_f64() * 1e6 / frames as f64,
                100.0 * d.as_secs_f64() / total.max(1e-12)
            )
        })
        .collect();
    println!("  {what}, per frame: {}", parts.join(", "));
}

fn crowd(repeat: usize) {
    use eagermot::dataset::sim::Sim;
    let n: usize = std::env::var("EAGERMOT_BENCH_CROWD_FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let sim = Sim::from_preset("crowd", None, 1).unwrap_or_else(|e| panic!("{e}"));
    let sim_frames: Vec<_> = sim.frames(n).collect();
    let cfg = TrackerConfig::kitti();
    let frames: Vec<FrameInput> = sim_frames.iter().map(|f| f.to_input(&cfg)).collect();
    let in_view = sim_frames
        .iter()
        .map(|f| {
            f.gt.iter()
                .filter(|g| g.boxes2d.iter().any(Option::is_some))
                .count()
        })
        .sum::<usize>() as f64
        / n as f64;
    let (d3, d2) = detections_per_frame(&frames);
    let cams = sim.cameras().to_vec();
    let runs = (repeat / 4).max(3);
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| run(&cfg, &cams, &frames, false).0)
        .collect();
    times.sort();
    let (_, phases, live) = run(&cfg, &cams, &frames, true);
    let fps = |d: Duration| n as f64 / d.as_secs_f64();
    println!(
        "tracking crowd ({} objects, {in_view:.0} in some camera's view per frame; {d3:.0} 3D and {d2:.0} 2D detections, {:.0} live tracks per frame), {n} frames, {runs} runs: best {:.0} frames/s, median {:.0} frames/s ({:.2} ms/frame)",
        sim.objects.len(),
        live as f64 / n as f64,
        fps(times[0]),
        fps(times[times.len() / 2]),
        times[times.len() / 2].as_secs_f64() * 1e3 / n as f64
    );
    if let Some(p) = phases {
        print_phases("crowd", &p, n);
    }
}

fn main() {
    // A test runner listing the targets (`cargo nextest run --all-targets`): no tests here.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let repeat: usize = std::env::var("EAGERMOT_BENCH_REPEAT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let data = std::env::var_os("EAGERMOT_KITTI")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti"));
    let only = std::env::var("EAGERMOT_BENCH_ONLY").unwrap_or_default();
    let wanted = |w: &str| only.is_empty() || only.split(',').any(|o| o == w);
    if wanted("kitti") {
        if data.is_dir() {
            kitti(&data, repeat);
        } else {
            eprintln!("no KITTI data at {}: set EAGERMOT_KITTI", data.display());
        }
    }
    if wanted("crowd") {
        crowd(repeat);
    }
    if wanted("nuscenes") {
        nuscenes(repeat);
    }
}

fn nuscenes(repeat: usize) {
    use eagermot::dataset::Scene;
    use eagermot::dataset::nuscenes::det2d::Det2dFile;
    use eagermot::dataset::nuscenes::frames::{NuTrackScene, Unused};
    use eagermot::dataset::nuscenes::read_nuscenes;
    use eagermot::dataset::nuscenes::submission::Submission;
    use eagermot::dataset::sim::nuscenes::{NuSimOptions, write_one_scene};
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-nuscenes");
    let opts = NuSimOptions::val(40);
    write_one_scene(&root, "crowd", 1, &opts).unwrap_or_else(|e| panic!("{e}"));
    let t0 = Instant::now();
    let ns = read_nuscenes(&root, opts.version).unwrap_or_else(|e| panic!("{e}"));
    let det3d = Submission::read(&root.join("det3d.json")).unwrap_or_else(|e| panic!("{e}"));
    let det2d = Det2dFile::read(&root.join("det2d.json")).unwrap_or_else(|e| panic!("{e}"));
    let read = t0.elapsed();
    for use_2d in [true, false] {
        let mut cfg = TrackerConfig::nuscenes();
        cfg.tracker.use_2d = use_2d;
        let scene = NuTrackScene::new(
            &ns.scenes()[0],
            &det3d,
            use_2d.then_some(&det2d),
            &mut Unused::default(),
        );
        let frames = scene.inputs(&cfg).into_owned();
        let cams = scene.cameras();
        let n = frames.len();
        let (d3, d2) = detections_per_frame(&frames);
        let mut times: Vec<Duration> = (0..repeat.max(3))
            .map(|_| run(&cfg, &cams, &frames, false).0)
            .collect();
        times.sort();
        let fps = |d: Duration| n as f64 / d.as_secs_f64();
        println!(
            "tracking a nuScenes-sized scene ({} 2D; {n} key frames, {} cameras, {d3:.0} 3D and {d2:.0} 2D detections per frame; tables and detections read in {:.2} s), {} runs: best {:.0} frames/s, median {:.0} frames/s ({:.2} ms/frame)",
            if use_2d { "with" } else { "without" },
            cams.len(),
            read.as_secs_f64(),
            times.len(),
            fps(times[0]),
            fps(times[times.len() / 2]),
            times[times.len() / 2].as_secs_f64() * 1e3 / n as f64
        );
        if let (_, Some(p), _) = run(&cfg, &cams, &frames, true) {
            print_phases(
                if use_2d {
                    "nuScenes with 2D"
                } else {
                    "nuScenes without 2D"
                },
                &p,
                n,
            );
        }
    }
}

fn kitti(data: &std::path::Path, repeat: usize) {
    for use_2d in [true, false] {
        let mut cfg = TrackerConfig::kitti();
        cfg.tracker.use_2d = use_2d;
        let mut src = Sources::kitti(data);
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
        if use_2d {
            let mut sum = PhaseTimes::default();
            for sq in &seqs {
                let (_, p, _) = run(&cfg, std::slice::from_ref(&sq.camera), &sq.frames, true);
                sum.add(&p.unwrap_or_default());
            }
            print_phases("KITTI val with 2D", &sum, frames);
        }
    }
}
