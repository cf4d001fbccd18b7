//! `eagermot`: the offline and umbrella command line.
//!
//! - `eagermot track kitti --data DIR --split val --config FILE --out DIR [--no-2d]`
//! - `eagermot eval kitti --data DIR --results DIR --split val [--classes ..] [--json FILE]`
//! - `eagermot track sim --data SIMDIR [--data SIMDIR2 ..] --out DIR [--no-2d]`
//! - `eagermot eval sim --data SIMDIR [..] --results DIR`
//! - `eagermot sim --preset highway --seed 7 --frames 200 --out DIR [--rig FILE]`

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use eagermot::app::offline::kitti::{TrackOptions, track_kitti};
use eagermot::dataset::kitti::{Sources, split};
use eagermot::tracking::config::TrackerConfig;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "eagermot",
    version,
    about = "EagerMOT 3D multi-object tracking: offline runs, evaluation, demo"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Track a dataset offline and write KITTI tracking result files.
    Track {
        /// Dataset: `kitti`, or `sim` (folders written by `eagermot sim`).
        dataset: String,
        #[command(flatten)]
        args: TrackArgs,
    },
    /// The networked system on this host: LiDAR, camera, tracker and monitor as Zenoh peers on
    /// loopback, replaying the bundled KITTI sequence (or `--sim PRESET`: a simulated six-camera
    /// scene); ends with the evaluation table.
    Demo {
        /// Lock-step (reproducible, as fast as possible) instead of 10 Hz real time.
        #[arg(long)]
        lockstep: bool,
        /// Real-time rate, Hz.
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Use this data folder (laid out like data/kitti) instead of the bundled sequence ...
        #[arg(long, requires = "seq")]
        data: Option<PathBuf>,
        /// ... and this sequence of it.
        #[arg(long)]
        seq: Option<String>,
        /// A simulated scene instead (a preset of config/sim/, e.g. urban-intersection): one
        /// camera peer per camera of its rig.
        #[arg(long, conflicts_with = "data")]
        sim: Option<String>,
        /// Seed of the simulated scene.
        #[arg(long, default_value_t = 101)]
        seed: u64,
        /// Frames of the simulated scene (default: the preset's).
        #[arg(long)]
        frames: Option<usize>,
        /// Tracker parameters (TOML, like config/kitti.toml) instead of the default.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Without the 2D detections (the cameras still publish; the tracker ignores them).
        #[arg(long)]
        no_2d: bool,
    },
    /// Simulate a scene (a preset of config/sim/) and write its detections and ground truth.
    Sim {
        #[command(flatten)]
        args: SimArgs,
    },
    /// Evaluate tracking results against the ground truth: KITTI (3D MOT and 2D HOTA), the
    /// simulator, or nuScenes (the devkit's AMOTA and CLEAR metrics).
    Eval {
        /// Dataset: `kitti`, `sim` (3D MOT over the whole scene, HOTA per camera) or
        /// `nuscenes` (`--results` is a tracking submission JSON).
        dataset: String,
        #[command(flatten)]
        args: EvalArgs,
    },
}

#[derive(clap::Args)]
struct EvalArgs {
    /// Folder laid out like `data/kitti` (reads `label_02/`); for `sim`, one or more
    /// simulated scene folders.
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// Folder of result files `NNNN.txt` (all classes in one file).
    #[arg(long)]
    results: PathBuf,
    /// `val`, `train`, `all` or a list like `0001,0006`.
    #[arg(long, default_value = "val")]
    split: String,
    /// Classes to evaluate.
    #[arg(long, default_value = "car,pedestrian,cyclist")]
    classes: String,
    /// Also write every number as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// `sim` only: evaluate within this distance of the LiDAR, metres (farther ground truth
    /// is ignored, farther tracker boxes dropped).
    #[arg(long)]
    max_range: Option<f64>,
    /// `nuscenes` only: the version folder under `--data` (`v1.0-trainval`, `v1.0-mini`, ...).
    #[arg(long, default_value = "v1.0-trainval")]
    version: String,
}

/// Reads simulated dataset folders (distinct names: they name the result files).
fn read_scenes(dirs: &[PathBuf]) -> Result<Vec<(String, eagermot::dataset::sim::Dataset)>> {
    let mut out: Vec<(String, eagermot::dataset::sim::Dataset)> = Vec::new();
    for d in dirs {
        let name = eagermot::app::offline::sim::scene_name(d)?;
        if out.iter().any(|(n, _)| *n == name) {
            bail!("two scene folders named {name:?}: their result files would collide");
        }
        out.push((name, eagermot::dataset::sim::read_dataset(d)?));
    }
    Ok(out)
}

fn one_data_dir(dataset: &str, data: &[PathBuf]) -> Result<PathBuf> {
    match data {
        [d] => Ok(d.clone()),
        _ => bail!("{dataset}: give exactly one --data folder"),
    }
}

fn eval(dataset: &str, a: EvalArgs) -> Result<()> {
    if dataset == "nuscenes" {
        return eval_nuscenes(&a);
    }
    let classes = a
        .classes
        .split(',')
        .map(eagermot::eval::Class::parse)
        .collect::<eagermot::Result<Vec<_>>>()?;
    let t0 = std::time::Instant::now();
    let report = match dataset {
        "kitti" => eagermot::eval::evaluate_kitti(
            &one_data_dir(dataset, &a.data)?,
            &a.results,
            &split(&a.split)?,
            &classes,
        )?,
        "sim" => {
            use eagermot::app::offline::sim::{SimScene, evaluate_scenes, scene_inputs};
            use eagermot::dataset::SceneResults;
            let scenes = read_scenes(&a.data)?;
            let mut inputs = Vec::new();
            for (name, ds) in &scenes {
                let mut scene = SimScene::new(name.clone(), ds)?;
                scene.max_range = a.max_range;
                inputs.push(scene_inputs(&scene, &scene.read_results(&a.results)?)?);
            }
            evaluate_scenes(inputs, &classes)?
        }
        _ => bail!("unknown dataset {dataset:?}: `kitti`, `sim` or `nuscenes`"),
    };
    let secs = t0.elapsed().as_secs_f64();
    for m in &report.missing_results {
        eprintln!("warning: no result file for sequence {m}: counted as an empty tracker output");
    }
    if report.skipped_unknown_type_lines > 0 {
        eprintln!(
            "warning: {} lines with an unknown type skipped",
            report.skipped_unknown_type_lines
        );
    }
    print!("{}", report.table());
    eprintln!(
        "evaluated {} sequences in {secs:.2} s",
        report.sequences.len()
    );
    if let Some(p) = &a.json {
        std::fs::write(p, report.to_json()?).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

/// `eval nuscenes`: a tracking submission (`--results FILE`) against the dataset's tables
/// (`--data ROOT --version V`), on the scenes of `--split` (`all`, or a name in the version
/// folder's splits.json).
fn eval_nuscenes(a: &EvalArgs) -> Result<()> {
    use eagermot::dataset::nuscenes::{read_nuscenes, submission::Submission};
    use eagermot::eval::nuscenes::{eval_scenes, evaluate, split_scenes};
    let t0 = std::time::Instant::now();
    let ns = read_nuscenes(&one_data_dir("nuscenes", &a.data)?, &a.version)?;
    let scenes = split_scenes(&ns, &a.split)?;
    let sub = Submission::read(&a.results)?;
    let (inputs, extra) = eval_scenes(&ns, &scenes, &sub)?;
    if extra > 0 {
        eprintln!("warning: {extra} result samples are not in the evaluated scenes: ignored");
    }
    let report = evaluate(&inputs)?;
    print!("{}", report.table());
    eprintln!(
        "evaluated {} scenes in {:.2} s",
        scenes.len(),
        t0.elapsed().as_secs_f64()
    );
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(p, text).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}

#[derive(clap::Args)]
struct TrackArgs {
    /// Folder laid out like `data/kitti` (calib/, oxts/, image_sizes.txt, detections/); for
    /// `sim`, one or more simulated scene folders.
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// `val`, `train`, `all` or a list like `0001,0006`.
    #[arg(long, default_value = "val")]
    split: String,
    /// Tracker configuration (TOML); default: the shipped config/kitti.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder for NNNN.txt result files.
    #[arg(long)]
    out: PathBuf,
    /// Ignore the 2D detections (the paper's "No 2D info" ablation).
    #[arg(long)]
    no_2d: bool,
    /// 3D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/pointrcnn`).
    #[arg(long)]
    det3d: Option<PathBuf>,
    /// 2D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/rrc`).
    #[arg(long)]
    det2d: Option<PathBuf>,
    /// Write only tracks scoring at least this, per class: `car=2.5,pedestrian=1` (the 3D
    /// protocol sweeps scores itself; this matters for the 2D HOTA protocol).
    #[arg(long, default_value = "")]
    min_score: String,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn track(dataset: &str, a: TrackArgs) -> Result<()> {
    match dataset {
        "kitti" => track_kitti_cmd(a),
        "sim" => track_sim_cmd(a),
        _ => bail!("unknown dataset {dataset:?}: `kitti` or `sim`"),
    }
}

fn load_config(a: &TrackArgs) -> Result<TrackerConfig> {
    tracker_config(a.config.as_deref(), a.no_2d)
}

/// The tracker parameters of `--config FILE` (default config/kitti.toml's) and `--no-2d`.
fn tracker_config(path: Option<&std::path::Path>, no_2d: bool) -> Result<TrackerConfig> {
    let mut config = match path {
        Some(p) => TrackerConfig::from_file(p)?,
        None => TrackerConfig::kitti(),
    };
    if no_2d {
        config.tracker.use_2d = false;
    }
    Ok(config)
}

fn track_sim_cmd(a: TrackArgs) -> Result<()> {
    use eagermot::app::offline::sim::{SimScene, track_scene};
    use eagermot::dataset::SceneResults;
    use eagermot::tracking::tracker::output_tracks;
    let config = load_config(&a)?;
    let min_score = eagermot::app::offline::kitti::parse_min_score(&a.min_score, &config)?;
    let names = config.class_names();
    for (name, ds) in read_scenes(&a.data)? {
        let scene = SimScene::new(name.clone(), &ds)?;
        let (frames, s) = track_scene(&scene, &config, &min_score);
        scene.write_results(&a.out, &scene.results(output_tracks(&frames, &names)))?;
        println!(
            "{name}: {} frames, {} cameras, {} tracks, {} reported track-frames: {} beyond the LiDAR range ({} m); \
             {} updated by a 2D box only, {} of them beyond the LiDAR range",
            s.frames,
            ds.rig.cameras.len(),
            s.tracks,
            s.reported_track_frames,
            s.beyond_lidar,
            scene.vis.lidar_range,
            s.from_2d_only,
            s.from_2d_only_beyond_lidar
        );
        println!(
            "{name}: tracker time {:.3} s, {:.0} frames/s",
            s.tracker_time.as_secs_f64(),
            s.frames_per_second()
        );
    }
    println!("results in {}", a.out.display());
    Ok(())
}

fn track_kitti_cmd(a: TrackArgs) -> Result<()> {
    let data = one_data_dir("kitti", &a.data)?;
    let config = load_config(&a)?;
    let mut sources = Sources::kitti(&data);
    if let Some(d) = a.det3d {
        sources.det3d = d;
    }
    if let Some(d) = a.det2d {
        sources.det2d = Some(d);
    }
    if !config.tracker.use_2d {
        sources.det2d = None;
    }
    let min_score = eagermot::app::offline::kitti::parse_min_score(&a.min_score, &config)?;
    let opts = TrackOptions {
        min_score,
        sources,
        sequences: split(&a.split)?,
        config,
        out: a.out.clone(),
        progress: !a.quiet,
    };
    let s = track_kitti(&opts).context("tracking failed")?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "{} sequences, {} frames, {} tracks, {} reported track-frames ({} 2D-only updates), {} lines skipped",
        s.sequences, s.frames, s.tracks, s.reported_track_frames, s.updates_2d, s.skipped_lines
    );
    println!(
        "tracker time {:.3} s: {:.0} frames/s (parsing and writing excluded); results in {}",
        s.tracker_seconds,
        s.frames_per_second,
        a.out.display()
    );
    Ok(())
}

#[derive(clap::Args)]
struct SimArgs {
    /// A shipped preset (highway, urban-intersection, roadside, crowd) or a TOML file.
    #[arg(long, default_value = "highway")]
    preset: String,
    /// Random seed: the same seed gives the same files, byte for byte.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of frames (default: the preset's).
    #[arg(long)]
    frames: Option<usize>,
    /// Sensor rig (TOML); default: the preset's `rig` (a shipped config/rigs/ file), else
    /// config/rigs/surround.toml.
    #[arg(long)]
    rig: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

fn sim(a: SimArgs) -> Result<()> {
    use eagermot::dataset::sim::{DatasetWriter, Sim, SimSummary};
    let sim = Sim::from_preset(&a.preset, a.rig.as_deref(), a.seed)?;
    let config = &sim.config;
    let frames = a.frames.unwrap_or(config.frames);
    let record = format!(
        "# eagermot sim --preset {} --seed {} --frames {frames}\n{}",
        a.preset,
        a.seed,
        toml::to_string(&config).unwrap_or_default()
    );
    let mut w = DatasetWriter::create(&a.out, &sim.rig, Some(&record))?;
    let mut summary = SimSummary::new(&sim.rig, sim.objects.len());
    for f in sim.frames(frames) {
        summary.add(&f, sim.config.lidar.range);
        w.write_frame(&f)?;
    }
    w.finish()?;
    println!(
        "preset {} on rig {}, seed {}",
        sim.config.name, sim.rig.name, a.seed
    );
    print!("{summary}");
    println!("written to {}", a.out.display());
    Ok(())
}

fn demo(
    lockstep: bool,
    rate: f64,
    data: Option<(PathBuf, String)>,
    sim: Option<(String, u64, Option<usize>)>,
    config: Option<PathBuf>,
    no_2d: bool,
) -> Result<()> {
    eagermot::app::node::init_logging_quiet();
    let tracker = Some(tracker_config(config.as_deref(), no_2d)?);
    let work = std::env::temp_dir().join(format!("eagermot-demo-{}", std::process::id()));
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let opts = eagermot::app::demo::DemoOptions {
        lockstep,
        rate_hz: rate,
        data,
        sim,
        tracker,
        progress: true,
    };
    println!(
        "eagermot demo: LiDAR, camera(s), tracker and monitor nodes as Zenoh peers on 127.0.0.1, {}",
        if lockstep {
            "lock-step".to_string()
        } else {
            format!("{rate} Hz real time")
        }
    );
    let r = rt.block_on(eagermot::app::demo::run_demo(&opts, &work));
    let _ = std::fs::remove_dir_all(&work);
    eagermot::app::demo::print_report(&r?);
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Track { dataset, args } => track(&dataset, args),
        Cmd::Eval { dataset, args } => eval(&dataset, args),
        Cmd::Sim { args } => sim(args),
        Cmd::Demo {
            lockstep,
            rate,
            data,
            seq,
            sim,
            seed,
            frames,
            config,
            no_2d,
        } => demo(
            lockstep,
            rate,
            data.zip(seq),
            sim.map(|p| (p, seed, frames)),
            config,
            no_2d,
        ),
    }
}
