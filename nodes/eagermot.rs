//! `eagermot`: the offline and umbrella command line.
//!
//! - `eagermot track kitti --data DIR --split val --config FILE --out DIR [--no-2d]`
//! - `eagermot eval kitti --data DIR --results DIR --split val [--classes ..] [--json FILE]`
//! - `eagermot track sim --data SIMDIR [--data SIMDIR2 ..] --out DIR [--no-2d]`
//! - `eagermot eval sim --data SIMDIR [..] --results DIR`
//! - `eagermot track nuscenes --data ROOT --version V --split val --det3d FILE [--det2d FILE] --out FILE`
//! - `eagermot eval nuscenes --data ROOT --version V --split val --results FILE [--json FILE]`
//! - `eagermot sim --preset highway --seed 7 --frames 200 --out DIR [--rig FILE]`
//! - `eagermot sim --format nuscenes --preset P1,P2 --seed 101,102 --frames 40 --out ROOT`
//! - `eagermot demo [--lockstep] [--sim PRESET] [--mcap FILE] [--web ADDR]`
//! - `eagermot render kitti --data DIR --results DIR --seq 0014 --out PNGDIR [--gif FILE]`
//! - `eagermot render sim --data SIMDIR --results DIR --gif FILE`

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
    /// Track a dataset offline and write its result files (KITTI tracking files; for
    /// nuScenes one tracking submission JSON).
    Track {
        /// Dataset: `kitti`, `sim` (folders written by `eagermot sim`) or `nuscenes`.
        dataset: String,
        #[command(flatten)]
        args: TrackArgs,
    },
    /// The networked system on this host: LiDAR, camera, tracker and monitor as Zenoh peers on
    /// loopback, replaying the bundled KITTI sequence (or `--sim PRESET`: a simulated six-camera
    /// scene); ends with the evaluation table.
    Demo {
        #[command(flatten)]
        args: DemoArgs,
    },
    /// Simulate a scene (a preset of config/sim/) and write its detections and ground truth:
    /// a folder of KITTI-style files, or (`--format nuscenes`) several scenes as a nuScenes
    /// dataroot with detection files.
    Sim {
        #[command(flatten)]
        args: SimArgs,
    },
    /// Search tracker parameters on data with ground truth (KITTI-format or simulated
    /// folders): prints the table of tried points and writes the best as a configuration file.
    Tune {
        /// Dataset: `kitti` or `sim`.
        dataset: String,
        #[command(flatten)]
        args: TuneArgs,
    },
    /// Fuzz every decoder of untrusted input (wire messages, KITTI and nuScenes files,
    /// configurations, query selectors) with structure-aware mutations of real inputs; fails
    /// on a panic, a hang or memory over the bound, keeping the input.
    Fuzz {
        #[command(flatten)]
        args: FuzzArgs,
    },
    /// Draw a result folder from above, frame by frame (PNG files, an animated GIF): tracks
    /// with their ids against the ground truth, the 3D protocol's misses and false positives
    /// highlighted.
    Render {
        /// Dataset: `kitti` (a sequence of a folder laid out like `data/kitti`) or `sim` (one
        /// simulated scene folder).
        dataset: String,
        #[command(flatten)]
        args: RenderArgs,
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
struct RenderArgs {
    /// KITTI: the folder laid out like `data/kitti` (its `label_02/`); sim: the scene folder.
    #[arg(long)]
    data: PathBuf,
    /// The result folder (`eagermot track` output).
    #[arg(long)]
    results: PathBuf,
    /// KITTI: the sequence, e.g. `0014`.
    #[arg(long)]
    seq: Option<String>,
    /// Write one PNG per frame into this folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write an animated GIF of the frames.
    #[arg(long)]
    gif: Option<PathBuf>,
    /// Draw the tracks alone (no ground truth read, no errors marked).
    #[arg(long)]
    no_gt: bool,
    /// Frames to draw, `FIRST:END` (end excluded), e.g. `0:100`.
    #[arg(long)]
    frames: Option<String>,
    /// Picture width, pixels.
    #[arg(long, default_value_t = 720)]
    width: usize,
    /// Metres shown ahead (KITTI; half of it to each side) or around the ego (sim).
    #[arg(long, default_value_t = 60.0)]
    range: f64,
    /// Classes drawn and evaluated.
    #[arg(long, default_value = "car,pedestrian,cyclist")]
    classes: String,
    /// Seconds a GIF frame is shown.
    #[arg(long, default_value_t = 0.1)]
    frame_time: f64,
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
    /// `val`, `train`, `all` or a list like `0001,0006`; for `nuscenes`, `all`, a split of
    /// the devkit (`val`, `mini_val`, `mini_train`) or a name in `<version>/splits.json`.
    #[arg(long, default_value = "val")]
    split: String,
    /// Classes to evaluate.
    #[arg(long, default_value = "car,pedestrian,cyclist")]
    classes: String,
    /// Also write every number as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// `kitti` and `sim`: also draw the 3D protocol's score sweep (sMOTA and MOTA per recall
    /// threshold, per class) as a PNG to this file.
    #[arg(long)]
    plot: Option<PathBuf>,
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
    let classes = eagermot::eval::Class::parse_list(&a.classes)?;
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
    if let Some(p) = &a.plot {
        write_sweep_plot(&report, p)?;
    }
    Ok(())
}

/// `eval --plot`: the classes' sweeps of the 3D protocol as one picture.
fn write_sweep_plot(report: &eagermot::eval::Report, path: &std::path::Path) -> Result<()> {
    use eagermot::app::render::plot::{SweepCurve, sweep_plot};
    let curves: Vec<SweepCurve> = (report.classes.iter())
        .filter_map(|c| {
            let r = c.kitti3d.as_ref()?;
            Some(SweepCurve {
                label: format!("{} samota {:.2}", c.class.name(), 100.0 * r.samota),
                points: (r.sweep.iter())
                    .map(|p| (p.recall_label, p.smota, p.mota))
                    .collect(),
            })
        })
        .collect();
    let canvas = sweep_plot("3d mot score sweep", &curves);
    eagermot::app::render::output::write_png(path, &canvas)?;
    eprintln!("sweep plot in {}", path.display());
    Ok(())
}

/// `eval nuscenes`: a tracking submission (`--results FILE`) against the dataset's tables
/// (`--data ROOT --version V`), on the scenes of `--split` (`all`, a split of the devkit, or
/// a name in the version folder's splits.json).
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
    /// `sim`, one or more simulated scene folders; for `nuscenes`, the dataset root.
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// `val`, `train`, `all` or a list like `0001,0006`; for `nuscenes`, `all`, a split of
    /// the devkit (`val`, `mini_val`, ...) or a name in `<version>/splits.json`.
    #[arg(long, default_value = "val")]
    split: String,
    /// Tracker configuration (TOML); default: the shipped config/kitti.toml (for `nuscenes`,
    /// config/nuscenes.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder for NNNN.txt result files; for `nuscenes`, the submission JSON file.
    #[arg(long)]
    out: PathBuf,
    /// `nuscenes` only: the version folder under `--data`.
    #[arg(long, default_value = "v1.0-trainval")]
    version: String,
    /// Ignore the 2D detections (the paper's "No 2D info" ablation).
    #[arg(long)]
    no_2d: bool,
    /// 3D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/pointrcnn`);
    /// for `nuscenes`, a detection submission JSON (required).
    #[arg(long)]
    det3d: Option<PathBuf>,
    /// 2D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/rrc`); for
    /// `nuscenes`, a 2D detection JSON (docs/nuscenes.md §5.1; default: none).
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
        "nuscenes" => track_nuscenes_cmd(a),
        _ => bail!("unknown dataset {dataset:?}: `kitti`, `sim` or `nuscenes`"),
    }
}

fn load_config(a: &TrackArgs) -> Result<TrackerConfig> {
    tracker_config(a.config.as_deref(), a.no_2d)
}

/// The tracker parameters of `--config FILE` (default config/kitti.toml's) and `--no-2d`.
fn tracker_config(path: Option<&std::path::Path>, no_2d: bool) -> Result<TrackerConfig> {
    tracker_config_or(path, no_2d, TrackerConfig::kitti)
}

/// The tracker parameters of `--config FILE` (else `default()`) and `--no-2d`.
fn tracker_config_or(
    path: Option<&std::path::Path>,
    no_2d: bool,
    default: fn() -> TrackerConfig,
) -> Result<TrackerConfig> {
    let mut config = match path {
        Some(p) => TrackerConfig::from_file(p)?,
        None => default(),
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
    let mut all = eagermot::app::offline::sim::SimTrackSummary::default();
    for (name, ds) in read_scenes(&a.data)? {
        let scene = SimScene::new(name.clone(), &ds)?;
        let (frames, s) = track_scene(&scene, &config, &min_score);
        all.image_errors.extend_from_slice(&s.image_errors);
        let cams = eagermot::dataset::camera_names(&scene);
        scene.write_results(
            &a.out,
            &scene.results(output_tracks(&frames, &names, &cams)),
        )?;
        println!(
            "{name}: {} frames, {} cameras, {} tracks, {} reported track-frames: {} beyond the LiDAR range ({} m); \
             {} updated by a 2D box only, {} of them beyond the LiDAR range; {} image tracks started, {} continued by a 3D box, \
             {} continued in another camera beyond the overlap",
            s.frames,
            ds.rig.cameras.len(),
            s.tracks,
            s.reported_track_frames,
            s.beyond_lidar,
            scene.vis.lidar_range,
            s.from_2d_only,
            s.from_2d_only_beyond_lidar,
            s.stats.image_tracks_born,
            s.stats.image_handovers,
            s.stats.camera_handovers
        );
        println!(
            "{name}: tracker time {:.3} s, {:.0} frames/s",
            s.tracker_time.as_secs_f64(),
            s.frames_per_second()
        );
    }
    for ((lo, hi), n, median) in all.image_error_by_band() {
        if let Some(m) = median {
            println!(
                "image tracks, all scenes, {lo:.0}–{hi:.0} m from the LiDAR: {n} boxes, median distance to the nearest object of the class {m:.2} m"
            );
        }
    }
    println!("results in {}", a.out.display());
    Ok(())
}

fn track_nuscenes_cmd(a: TrackArgs) -> Result<()> {
    use eagermot::app::offline::nuscenes::{named_scenes, track_nuscenes};
    use eagermot::dataset::nuscenes::{det2d::Det2dFile, read_nuscenes, submission::Submission};
    use eagermot::eval::nuscenes::split_scenes;
    let config = tracker_config_or(a.config.as_deref(), a.no_2d, TrackerConfig::nuscenes)?;
    let Some(det3d) = &a.det3d else {
        bail!("nuscenes: give --det3d FILE (a detection submission JSON)");
    };
    let t0 = std::time::Instant::now();
    let ns = read_nuscenes(&one_data_dir("nuscenes", &a.data)?, &a.version)?;
    let scenes = named_scenes(&ns, &split_scenes(&ns, &a.split)?)?;
    let det3d = Submission::read(det3d)?;
    let det2d = match &a.det2d {
        Some(p) if config.tracker.use_2d => Some(Det2dFile::read(p)?),
        _ => None,
    };
    let loaded = t0.elapsed();
    let (sub, s) = track_nuscenes(&scenes, &det3d, det2d.as_ref(), &config);
    sub.write(&a.out)?;
    let u = s.unused;
    if u.samples_without_3d > 0 {
        eprintln!(
            "warning: {} samples have no entry in the 3D detections: tracked without 3D boxes",
            u.samples_without_3d
        );
    }
    for (n, what) in [
        (
            u.boxes_3d_other_class,
            "3D boxes of classes that are not tracked",
        ),
        (
            u.boxes_2d_other_class,
            "2D boxes of categories that are not tracked",
        ),
        (
            u.boxes_2d_unknown_image,
            "2D boxes of images not in the scenes",
        ),
    ] {
        if n > 0 {
            eprintln!("note: {n} {what}: not used");
        }
    }
    println!(
        "{} scenes, {} samples, {} tracks, {} boxes written ({} 2D-only updates); read in {:.2} s",
        s.scenes,
        s.frames,
        s.tracks,
        s.boxes,
        s.updates_2d,
        loaded.as_secs_f64()
    );
    println!(
        "tracker time {:.3} s: {:.0} frames/s (reading and writing excluded); results in {}",
        s.tracker_seconds,
        s.frames_per_second,
        a.out.display()
    );
    Ok(())
}

/// The KITTI layout of `data`, its detection folders replaced where given; no 2D when the
/// configuration does not use it.
fn kitti_sources(
    data: &std::path::Path,
    det3d: Option<&PathBuf>,
    det2d: Option<&PathBuf>,
    cfg: &TrackerConfig,
) -> Sources {
    let mut sources = Sources::kitti(data);
    if let Some(d) = det3d {
        sources.det3d = d.clone();
    }
    if let Some(d) = det2d {
        sources.det2d = Some(d.clone());
    }
    if !cfg.tracker.use_2d {
        sources.det2d = None;
    }
    sources
}

fn track_kitti_cmd(a: TrackArgs) -> Result<()> {
    let data = one_data_dir("kitti", &a.data)?;
    let config = load_config(&a)?;
    let sources = kitti_sources(&data, a.det3d.as_ref(), a.det2d.as_ref(), &config);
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
    if s.image_tracks_born > 0 {
        println!(
            "{} image tracks started, {} of them continued by a 3D box",
            s.image_tracks_born, s.image_handovers
        );
    }
    println!(
        "tracker time {:.3} s: {:.0} frames/s (parsing and writing excluded); results in {}",
        s.tracker_seconds,
        s.frames_per_second,
        a.out.display()
    );
    Ok(())
}

/// The layout `eagermot sim` writes.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SimFormat {
    /// The simulator's own folder of one scene (src/dataset/sim/io.rs).
    Kitti,
    /// A nuScenes dataroot of one scene per (preset, seed) (docs/nuscenes.md §5.2).
    Nuscenes,
}

#[derive(clap::Args)]
struct SimArgs {
    /// `kitti`: the simulator's folder of one scene; `nuscenes`: a nuScenes dataroot that the
    /// devkit loads (tables, det3d.json, det2d.json).
    #[arg(long, value_enum, default_value = "kitti")]
    format: SimFormat,
    /// A shipped preset (highway, urban-intersection, roadside, crowd) or a TOML file; for
    /// `nuscenes`, a comma-separated list (scenes are presets × seeds, in that order).
    #[arg(long, default_value = "highway", value_delimiter = ',')]
    preset: Vec<String>,
    /// Random seed: the same seed gives the same files, byte for byte; for `nuscenes`, a
    /// comma-separated list.
    #[arg(long, default_value = "1", value_delimiter = ',')]
    seed: Vec<u64>,
    /// Number of frames (default: the preset's); for `nuscenes`, samples (2 Hz key frames)
    /// per scene (default 40, 20 s).
    #[arg(long)]
    frames: Option<usize>,
    /// Sensor rig (TOML); default: the preset's `rig` (a shipped config/rigs/ file), else
    /// config/rigs/surround.toml. For `nuscenes` its cameras must be named after the
    /// channels (cam_front, cam_front_left, ...).
    #[arg(long)]
    rig: Option<PathBuf>,
    /// `nuscenes` only: the split whose scene names the scenes take, in order (`val`,
    /// `mini_val` or `mini_train`).
    #[arg(long)]
    split: Option<String>,
    /// `nuscenes` only: the version folder (default: the split's, v1.0-trainval for `val`,
    /// v1.0-mini for the minis).
    #[arg(long)]
    version: Option<String>,
    /// Output folder (for `nuscenes`, the dataroot).
    #[arg(long)]
    out: PathBuf,
}

/// Samples per scene of `eagermot sim --format nuscenes` without `--frames` (20 s).
const NUSCENES_SAMPLES: usize = 40;

fn sim(a: SimArgs) -> Result<()> {
    match a.format {
        SimFormat::Kitti => sim_kitti(a),
        SimFormat::Nuscenes => sim_nuscenes(a),
    }
}

/// `eagermot sim --format kitti`: one scene in the simulator's own folder layout.
fn sim_kitti(a: SimArgs) -> Result<()> {
    use eagermot::dataset::sim::Sim;
    let (preset, seed) = match (a.preset.as_slice(), a.seed.as_slice()) {
        ([p], [s]) => (p, *s),
        _ => bail!(
            "--format kitti writes one scene: give one --preset and one --seed \
             (several are for --format nuscenes)"
        ),
    };
    if a.split.is_some() || a.version.is_some() {
        bail!("--split and --version are for --format nuscenes");
    }
    let sim = Sim::from_preset(preset, a.rig.as_deref(), seed)?;
    let frames = a.frames.unwrap_or(sim.config.frames);
    let record = format!("# eagermot sim --preset {preset} --seed {seed} --frames {frames}");
    write_sim_folder(&sim, frames, &a.out, &record)?;
    // A scene with a roadside unit: the unit's platform beside it (same world, own sensors).
    if let Some(unit) = sim.roadside()? {
        let out = a.out.join("roadside");
        write_sim_folder(
            &unit,
            frames,
            &out,
            &format!("{record} (its roadside unit)"),
        )?;
    }
    Ok(())
}

/// One platform's frames in the simulator's folder layout, with its configuration recorded
/// under `record` (a comment line), and its summary printed.
fn write_sim_folder(
    sim: &eagermot::dataset::sim::Sim,
    frames: usize,
    out: &std::path::Path,
    record: &str,
) -> Result<()> {
    use eagermot::dataset::sim::{DatasetWriter, SimSummary};
    let record = format!(
        "{record}\n{}",
        toml::to_string(&sim.config).unwrap_or_default()
    );
    let mut w = DatasetWriter::create(out, &sim.rig, Some(&record))?;
    let mut summary = SimSummary::new(&sim.rig, sim.objects.len());
    for f in sim.frames(frames) {
        summary.add(&f, sim.config.lidar.range);
        w.write_frame(&f)?;
    }
    w.finish()?;
    println!(
        "preset {} on rig {}, seed {}",
        sim.config.name, sim.rig.name, sim.seed
    );
    print!("{summary}");
    println!("written to {}", out.display());
    Ok(())
}

/// `eagermot sim --format nuscenes`: presets × seeds as scenes of a nuScenes dataroot.
fn sim_nuscenes(a: SimArgs) -> Result<()> {
    use eagermot::dataset::nuscenes::splits;
    use eagermot::dataset::sim::nuscenes::{NuSimOptions, SceneSpec, write_nuscenes};
    let split = a.split.as_deref().unwrap_or("val");
    let version = match (&a.version, splits::version_of(split)) {
        (Some(v), _) => v.as_str(),
        (None, Some(v)) => v,
        (None, None) => bail!(
            "split {split:?}: simulated scenes take the names of one of {}",
            splits::known().join(", ")
        ),
    };
    let scenes: Vec<SceneSpec> = a
        .preset
        .iter()
        .flat_map(|p| {
            a.seed.iter().map(|&seed| SceneSpec {
                preset: p.clone(),
                seed,
            })
        })
        .collect();
    let opts = NuSimOptions {
        version,
        split,
        samples: a.frames.unwrap_or(NUSCENES_SAMPLES),
        rig_file: a.rig.as_deref(),
    };
    let summary = write_nuscenes(&a.out, &scenes, &opts)?;
    print!("{summary}");
    println!(
        "written to {} (version {version}, split {split}; splits.json: sim)",
        a.out.display()
    );
    Ok(())
}

#[derive(clap::Args)]
struct DemoArgs {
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
    /// Also record what the monitor received as an MCAP file (Foxglove's schemas).
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Serve the live web monitor on this address (e.g. 127.0.0.1:8080; port 0: any free
    /// port, printed) during the replay and after it, until Ctrl-C.
    #[arg(long)]
    web: Option<std::net::SocketAddr>,
    /// With `--web`: stop serving this many seconds after the replay (or at Ctrl-C).
    #[arg(long, requires = "web")]
    web_hold_s: Option<f64>,
    /// Geo-reference the KITTI replay: its poses from the oxts on the WGS-84 ellipsoid, and
    /// the tracker publishes a shared map frame, east-north-up at this origin, in every track
    /// frame (docs/wire.md §3.7): LAT,LON,ALT (degrees, degrees, metres).
    #[arg(long, value_parser = parse_lat_lon_alt, conflicts_with = "sim")]
    map_origin: Option<[f64; 3]>,
}

/// `LAT,LON,ALT` → `[lat, lon, alt]` (checked further by the tracker's `[frames.map]` rules).
fn parse_lat_lon_alt(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<std::result::Result<_, _>>()?;
    <[f64; 3]>::try_from(v).map_err(|v| format!("3 numbers LAT,LON,ALT, got {}", v.len()))
}

fn demo(a: DemoArgs) -> Result<()> {
    eagermot::app::node::init_logging_quiet();
    let tracker = Some(tracker_config(a.config.as_deref(), a.no_2d)?);
    let work = std::env::temp_dir().join(format!("eagermot-demo-{}", std::process::id()));
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let opts = eagermot::app::demo::DemoOptions {
        lockstep: a.lockstep,
        rate_hz: a.rate,
        data: a.data.zip(a.seq),
        sim: a.sim.map(|p| (p, a.seed, a.frames)),
        tracker,
        progress: true,
        mcap: a.mcap,
        web: a.web,
        web_hold: a
            .web_hold_s
            .map(|s| std::time::Duration::from_secs_f64(s.clamp(0.0, 1e6))),
        map_origin: a.map_origin,
    };
    println!(
        "eagermot demo: LiDAR, camera(s), tracker and monitor nodes as Zenoh peers on 127.0.0.1, {}",
        if opts.lockstep {
            "lock-step".to_string()
        } else {
            format!("{} Hz real time", opts.rate_hz)
        }
    );
    let r = rt.block_on(eagermot::app::demo::run_demo(&opts, &work));
    let _ = std::fs::remove_dir_all(&work);
    let r = r?;
    // With the web monitor, the report was printed when the replay ended.
    if opts.web.is_none() {
        eagermot::app::demo::print_report(&r);
    }
    Ok(())
}

#[derive(clap::Args)]
struct TuneArgs {
    /// Folder laid out like `data/kitti` (with `label_02/`); for `sim`, scene folders written
    /// by `eagermot sim`.
    #[arg(long, required = true, num_args = 1..)]
    data: Vec<PathBuf>,
    /// `kitti`: the sequences to tune on (`train`, `all` or a list like `0000,0002`). Tune on
    /// data you do not report on.
    #[arg(long, default_value = "train")]
    split: String,
    /// The base configuration the parameters change (default: the shipped config/kitti.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// A parameter and its values, `KEY=V1|V2|...` with KEY a dotted path of the configuration
    /// (`classes.car.max_age=3|5|7`); repeat for more.
    #[arg(long = "param", required = true)]
    params: Vec<String>,
    /// `grid` (every combination) or `coordinate` (one parameter at a time, from each one's
    /// first value, rounds until none improves).
    #[arg(long, default_value = "grid")]
    search: String,
    /// The metric to maximise, averaged over --classes: `samota`, `samota_without_drift` (the
    /// same without the protocol's score drift, docs/evaluation.md A.10.1), `mota` (3D protocol)
    /// or `hota` (2D protocol).
    #[arg(long, default_value = "samota")]
    objective: String,
    #[arg(long, default_value = "car,pedestrian")]
    classes: String,
    /// Write only tracks scoring at least this, per class (matters for `hota`).
    #[arg(long, default_value = "")]
    min_score: String,
    /// `kitti`: 3D detections laid out as `<class>/NNNN.txt` (default
    /// `<data>/detections/pointrcnn`): your own detector's.
    #[arg(long)]
    det3d: Option<PathBuf>,
    /// `kitti`: 2D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/rrc`).
    #[arg(long)]
    det2d: Option<PathBuf>,
    /// Start no point after this many ...
    #[arg(long, default_value_t = 200)]
    max_points: usize,
    /// ... or after this many seconds.
    #[arg(long, default_value_t = 3600.0)]
    max_seconds: f64,
    /// Where to write the best configuration (TOML).
    #[arg(long)]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct FuzzArgs {
    /// Inputs per target.
    #[arg(long, default_value_t = 100_000)]
    inputs: u64,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Only these targets, comma-separated (default: all).
    #[arg(long, default_value = "")]
    targets: String,
    /// A KITTI tracking folder whose files seed the KITTI targets (left out without it).
    #[arg(long)]
    kitti: Option<PathBuf>,
    /// Where the simulated seeds and any finding's input are written.
    #[arg(long, default_value = "target/fuzz")]
    out: PathBuf,
    /// An input taking more CPU time than this (the decoding thread's) is a hang, ms.
    #[arg(long, default_value_t = 1000)]
    hang_ms: u64,
    /// Peak resident memory over this is a finding, MiB.
    #[arg(long, default_value_t = 1024)]
    max_rss_mib: u64,
}

fn render(dataset: &str, a: RenderArgs) -> Result<()> {
    use eagermot::app::render::{
        Layout, RenderOptions, kitti_sequence, render_sequence, results_only,
    };
    let frames = match &a.frames {
        Some(f) => {
            let (x, y) = f
                .split_once(':')
                .with_context(|| format!("--frames {f:?}: expected FIRST:END"))?;
            let parse = |v: &str| {
                v.trim()
                    .parse::<u32>()
                    .with_context(|| format!("--frames {f:?}: {v:?} is not a frame number"))
            };
            Some((parse(x)?, parse(y)?))
        }
        None => None,
    };
    let opts = RenderOptions {
        png_dir: a.out.clone(),
        gif: a.gif.clone(),
        frames,
        width: a.width,
        range: a.range,
        classes: eagermot::eval::Class::parse_list(&a.classes)?,
        frame_time: a.frame_time,
    };
    let (seq, layout) = match dataset {
        "kitti" => {
            let seq = a
                .seq
                .as_deref()
                .context("render kitti: --seq is required")?;
            (
                kitti_sequence(&a.data, &a.results, seq, !a.no_gt)?,
                Layout::Forward,
            )
        }
        "sim" => {
            use eagermot::app::offline::sim::{SimScene, scene_inputs};
            use eagermot::dataset::SceneResults;
            let [(name, ds)]: [_; 1] = read_scenes(std::slice::from_ref(&a.data))?
                .try_into()
                .map_err(|_| anyhow::anyhow!("render sim: one scene folder"))?;
            let scene = SimScene::new(name.clone(), &ds)?;
            let files = scene.read_results(&a.results)?;
            let seq = if a.no_gt {
                let f = files.first().context("render sim: no result file")?;
                results_only(&name, f.path.clone(), f.lines.clone().unwrap_or_default())
            } else {
                scene_inputs(&scene, &files)?.0
            };
            (seq, Layout::Around)
        }
        other => bail!("render: unknown dataset {other:?} (kitti or sim)"),
    };
    let s = render_sequence(&seq, layout, &opts)?;
    println!(
        "{}: {} frames drawn, {} track boxes ({} false positives), {} ground-truth boxes ({} missed){}{}",
        seq.name,
        s.frames,
        s.track_boxes,
        s.false_positives,
        s.gt_boxes,
        s.missed,
        opts.png_dir
            .as_ref()
            .map(|d| format!("; PNG in {}", d.display()))
            .unwrap_or_default(),
        opts.gif
            .as_ref()
            .map(|g| format!("; GIF {}", g.display()))
            .unwrap_or_default(),
    );
    Ok(())
}

fn fuzz(a: FuzzArgs) -> Result<()> {
    use eagermot::app::fuzz::{FuzzOptions, peak_rss, run, table};
    let o = FuzzOptions {
        inputs: a.inputs,
        seed: a.seed,
        only: (a.targets.split(','))
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect(),
        kitti: a.kitti,
        out: a.out,
        hang: std::time::Duration::from_millis(a.hang_ms),
        max_rss: a.max_rss_mib << 20,
    };
    let reports = run(&o, |r| {
        eprintln!(
            "{}: {} inputs, {} findings, {:.1} s",
            r.name,
            r.inputs,
            r.findings(),
            r.elapsed.as_secs_f64()
        )
    })?;
    print!("{}", table(&reports));
    let rss = peak_rss();
    if let Some(b) = rss {
        println!("peak resident memory: {} MiB", b >> 20);
    }
    let findings: u64 = reports.iter().map(|r| r.findings()).sum();
    if findings > 0 {
        bail!(
            "{findings} finding(s); their inputs are in {}",
            o.out.display()
        );
    }
    if rss.is_some_and(|b| b > o.max_rss) {
        bail!("peak resident memory over {} MiB", a.max_rss_mib);
    }
    Ok(())
}

fn tune(dataset: &str, a: TuneArgs) -> Result<()> {
    use eagermot::app::tune::{Metric, Param, Search, TuneOptions, best_config_text, table};
    let base = match &a.config {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
        }
        None => eagermot::tracking::config::KITTI_TOML.to_string(),
    };
    let opts = TuneOptions {
        base,
        params: a
            .params
            .iter()
            .map(|p| Param::parse(p))
            .collect::<eagermot::Result<_>>()?,
        search: match a.search.as_str() {
            "grid" => Search::Grid,
            "coordinate" => Search::Coordinate,
            s => bail!("--search {s:?}: `grid` or `coordinate`"),
        },
        metric: Metric::parse(&a.objective)?,
        classes: eagermot::eval::Class::parse_list(&a.classes)?,
        max_points: a.max_points,
        max_time: std::time::Duration::from_secs_f64(a.max_seconds.max(0.0)),
    };
    let bar = if a.quiet || opts.search == Search::Coordinate {
        indicatif::ProgressBar::new_spinner()
    } else {
        let n: usize = opts.params.iter().map(|p| p.values.len()).product();
        indicatif::ProgressBar::new(n.min(opts.max_points) as u64)
    };
    if a.quiet {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let on_point = |p: &eagermot::app::tune::Point| {
        bar.inc(1);
        bar.set_message(format!("last {:.2}", 100.0 * p.score));
    };
    let result = match dataset {
        "kitti" => {
            let data = one_data_dir("kitti", &a.data)?;
            let seqs = split(&a.split)?;
            eagermot::app::tune::tune(
                &opts,
                |cfg| {
                    let sources = kitti_sources(&data, a.det3d.as_ref(), a.det2d.as_ref(), cfg);
                    let min = eagermot::app::offline::kitti::parse_min_score(&a.min_score, cfg)?;
                    Ok(eagermot::app::offline::kitti::track_and_evaluate(
                        &sources, &seqs, cfg, &min,
                    )?
                    .0)
                },
                on_point,
            )?
        }
        "sim" => {
            use eagermot::app::offline::sim::{SimScene, track_and_evaluate_scenes};
            let datasets = read_scenes(&a.data)?;
            let scenes: Vec<SimScene> = datasets
                .iter()
                .map(|(n, d)| SimScene::new(n.clone(), d))
                .collect::<eagermot::Result<_>>()?;
            eagermot::app::tune::tune(
                &opts,
                |cfg| {
                    let min = eagermot::app::offline::kitti::parse_min_score(&a.min_score, cfg)?;
                    Ok(track_and_evaluate_scenes(&scenes, cfg, &min)?.0)
                },
                on_point,
            )?
        }
        _ => bail!("unknown dataset {dataset:?}: `kitti` or `sim`"),
    };
    bar.finish_and_clear();
    print!("{}", table(&result, &opts));
    let origin = match dataset {
        "kitti" => format!("KITTI {}, split {}", a.data[0].display(), a.split),
        _ => format!("{} simulated scenes", a.data.len()),
    };
    let text = best_config_text(&result, &opts, &origin)?;
    std::fs::write(&a.out, text).with_context(|| format!("writing {}", a.out.display()))?;
    if result.stopped_early {
        eprintln!("note: the budget (--max-points, --max-seconds) stopped the search early");
    }
    println!("best configuration written to {}", a.out.display());
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Track { dataset, args } => track(&dataset, args),
        Cmd::Eval { dataset, args } => eval(&dataset, args),
        Cmd::Tune { dataset, args } => tune(&dataset, args),
        Cmd::Fuzz { args } => fuzz(args),
        Cmd::Render { dataset, args } => render(&dataset, args),
        Cmd::Sim { args } => sim(args),
        Cmd::Demo { args } => demo(args),
    }
}
