//! What every node binary does first: logging, and the shared replay arguments.

use crate::dataset::kitti::{Sources, load_sequence};
use crate::error::{Error, Result};
use crate::tracking::config::TrackerConfig;
use std::path::PathBuf;
use std::time::Duration;

/// Logs to stderr; `RUST_LOG` sets the level (default `info`, zenoh at `warn`).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new("info,zenoh=warn,zenoh_transport=warn")
    });
    init_with(filter);
}

/// Logs warnings and errors only (for the demo, whose output is a report).
pub fn init_logging_quiet() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("error"));
    init_with(filter);
}

/// Colours only on a terminal: a log redirected to a file (a service's journal, a test's log)
/// stays plain text.
fn init_with(filter: tracing_subscriber::EnvFilter) {
    use std::io::IsTerminal;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .try_init();
}

/// The arguments of a replay node.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// Folder laid out like `data/kitti` ...
    #[arg(long, required_unless_present_any = ["sim", "sim_preset", "nuscenes"], requires = "seq")]
    pub data: Option<PathBuf>,
    /// ... and its sequence number, e.g. 0001.
    #[arg(long)]
    pub seq: Option<String>,
    /// Or a simulated scene folder (written by `eagermot sim`).
    #[arg(long, conflicts_with_all = ["data", "seq"])]
    pub sim: Option<PathBuf>,
    /// Or simulate live: a preset of config/sim/ (or a TOML file). Every node of a run
    /// simulates the same scene from the same seed and publishes its own sensor's part.
    #[arg(long, conflicts_with_all = ["data", "seq", "sim"])]
    pub sim_preset: Option<String>,
    /// Seed of the live simulation.
    #[arg(long, default_value_t = 1)]
    pub sim_seed: u64,
    /// Frames of the live simulation (default: the preset's).
    #[arg(long)]
    pub sim_frames: Option<usize>,
    /// Rig of the live simulation (TOML; default: the preset's).
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Or a nuScenes dataroot (with `--scene`; the LiDAR's `--det3d` is a detection
    /// submission, a camera's `--det2d` the 2D JSON of docs/nuscenes.md §5.1). Key frames are
    /// 0.5 s apart: give `--rate 2` so that capture times are theirs.
    #[arg(long, conflicts_with_all = ["data", "seq", "sim", "sim_preset"], requires = "scene")]
    pub nuscenes: Option<PathBuf>,
    /// The nuScenes version folder.
    #[arg(long, default_value = "v1.0-trainval")]
    pub nuscenes_version: String,
    /// The nuScenes scene (`scene-0003`).
    #[arg(long)]
    pub scene: Option<String>,
    /// Tracker parameters (the class names and `score_calibration` are used here: a replay
    /// publishes the scores the tracker would read offline); default config/kitti.toml
    /// (config/nuscenes.toml with `--nuscenes`).
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Sensor name (default: velodyne for a LiDAR, image_02 for a camera).
    #[arg(long)]
    pub sensor: Option<String>,
    /// Frames per second in real time.
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Next frame only after the tracks of the previous one are out.
    #[arg(long)]
    pub lockstep: bool,
    /// Capture time of frame 0, ns since the Unix epoch (share it between the replays of one run).
    #[arg(long)]
    pub epoch_ns: Option<u64>,
    /// A random delay in [0, this] ms before each publication.
    #[arg(long, default_value_t = 0.0)]
    pub publish_delay_ms: f64,
    /// Seed of the jitter and delays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Give up waiting for the tracker after this many seconds.
    #[arg(long, default_value_t = 20.0)]
    pub timeout_s: f64,
    /// Lock-step: at least this many ms between two sweeps (the results do not change).
    #[arg(long, default_value_t = 0.0)]
    pub min_interval_ms: f64,
    /// Fault injection: this node's clock runs fast by this many ms per minute from frame 0
    /// (negative: slow); batches are stamped with the drifted time, published on time.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub clock_drift_ms_per_min: f64,
}

/// What a replay node publishes: frames with their detections, and the cameras' calibrations
/// in the order of `FrameInput::dets2d`.
pub struct Replay {
    pub config: TrackerConfig,
    pub frames: Vec<crate::tracking::tracker::FrameInput>,
    pub cameras: Vec<crate::tracking::geometry::Camera>,
    /// The LiDAR's name (the default sensor name of a LiDAR node).
    pub lidar: String,
}

impl Replay {
    /// The index of the camera named `name`, or the only camera when `name` is `None`.
    pub fn camera(&self, name: Option<&str>) -> Result<usize> {
        let names: Vec<&str> = self.cameras.iter().map(|c| c.name.as_str()).collect();
        match name {
            Some(n) => names.iter().position(|c| *c == n).ok_or_else(|| {
                Error::Usage(format!(
                    "no camera {n:?} in the rig (cameras: {})",
                    names.join(", ")
                ))
            }),
            None if names.len() == 1 => Ok(0),
            None => Err(Error::Usage(format!(
                "the rig has {} cameras: choose one with --camera ({})",
                names.len(),
                names.join(", ")
            ))),
        }
    }
}

impl ReplayArgs {
    /// The tracker parameters and the frames to publish (3D, 2D or both detections).
    pub fn load(
        &self,
        det3d: Option<PathBuf>,
        det2d: Option<PathBuf>,
        with_2d: bool,
    ) -> Result<Replay> {
        let cfg = match &self.params {
            Some(p) => TrackerConfig::from_file(p)?,
            None if self.nuscenes.is_some() => TrackerConfig::nuscenes(),
            None => TrackerConfig::kitti(),
        };
        if let Some(root) = &self.nuscenes {
            let det2d = det2d.filter(|_| with_2d);
            return self.load_nuscenes(root, det3d.as_deref(), det2d.as_deref(), cfg);
        }
        if let Some(dir) = &self.sim {
            let ds = crate::dataset::sim::read_dataset(dir)?;
            let frames = ds.inputs(&cfg);
            return Ok(Replay {
                frames,
                cameras: ds.rig.cameras(),
                lidar: ds.rig.lidar.name.clone(),
                config: cfg,
            });
        }
        if let Some(preset) = &self.sim_preset {
            let sim =
                crate::dataset::sim::Sim::from_preset(preset, self.rig.as_deref(), self.sim_seed)?;
            let n = self.sim_frames.unwrap_or(sim.config.frames);
            return Ok(Replay {
                frames: sim.dataset(n).inputs(&cfg),
                cameras: sim.rig.cameras(),
                lidar: sim.rig.lidar.name.clone(),
                config: cfg,
            });
        }
        let (Some(data), Some(seq)) = (&self.data, &self.seq) else {
            return Err(Error::Usage("give --data and --seq, or --sim".into()));
        };
        let mut src = Sources::kitti(data);
        if let Some(d) = det3d {
            src.det3d = d;
        }
        if let Some(d) = det2d {
            src.det2d = Some(d);
        }
        if !with_2d {
            src.det2d = None;
        }
        let seq = load_sequence(&src, seq, &cfg)?;
        for w in &seq.warnings {
            tracing::warn!("{w}");
        }
        Ok(Replay {
            cameras: vec![seq.camera.clone()],
            frames: seq.frames,
            lidar: "velodyne".into(),
            config: cfg,
        })
    }

    /// A nuScenes scene's frames (`det3d`: a detection submission, `det2d`: the 2D JSON;
    /// either may be absent, for a node that publishes only the other).
    fn load_nuscenes(
        &self,
        root: &std::path::Path,
        det3d: Option<&std::path::Path>,
        det2d: Option<&std::path::Path>,
        cfg: TrackerConfig,
    ) -> Result<Replay> {
        use crate::dataset::Scene;
        use crate::dataset::nuscenes::det2d::Det2dFile;
        use crate::dataset::nuscenes::frames::{NuTrackScene, Unused};
        use crate::dataset::nuscenes::reader::LIDAR_CHANNEL;
        use crate::dataset::nuscenes::submission::{Meta, Submission};
        let ns = crate::dataset::nuscenes::read_nuscenes(root, &self.nuscenes_version)?;
        let name = self.scene.as_deref().unwrap_or_default();
        let scene = ns
            .scene(name)
            .ok_or_else(|| Error::Usage(format!("no scene {name:?} in {}", root.display())))?;
        let det3d = match det3d {
            Some(p) => Submission::read(p)?,
            None => Submission {
                meta: Meta::default(),
                results: Default::default(),
            },
        };
        let det2d = det2d.map(Det2dFile::read).transpose()?;
        let s = NuTrackScene::new(scene, &det3d, det2d.as_ref(), &mut Unused::default());
        Ok(Replay {
            frames: s.inputs(&cfg).into_owned(),
            cameras: s.cameras(),
            lidar: LIDAR_CHANNEL.to_string(),
            config: cfg,
        })
    }

    pub fn options(&self, default_sensor: &str) -> crate::app::replay::ReplayOptions {
        crate::app::replay::ReplayOptions {
            sensor: self
                .sensor
                .clone()
                .unwrap_or_else(|| default_sensor.to_string()),
            rate_hz: self.rate,
            lockstep: self.lockstep,
            epoch_ns: self.epoch_ns,
            publish_delay_ms: self.publish_delay_ms,
            seed: self.seed,
            timeout: Duration::from_secs_f64(self.timeout_s.clamp(0.1, 86_400.0)),
            min_interval: Duration::from_secs_f64(
                self.min_interval_ms.clamp(0.0, 60_000.0) / 1000.0,
            ),
            clock_drift_ms_per_min: if self.clock_drift_ms_per_min.is_finite() {
                self.clock_drift_ms_per_min.clamp(-60_000.0, 60_000.0)
            } else {
                0.0
            },
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        r: ReplayArgs,
    }

    fn load(args: &[&str]) -> Result<Replay> {
        let cli = Cli::try_parse_from(std::iter::once("node").chain(args.iter().copied()))
            .map_err(|e| Error::Usage(e.to_string()))?;
        cli.r.load(None, None, true)
    }

    /// A live simulation publishes exactly what the same scene's folder holds.
    #[test]
    fn live_simulation_equals_its_folder() {
        use crate::dataset::sim::{DatasetWriter, Sim, SimConfig};
        let dir = std::env::temp_dir().join(format!("eagermot-live-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config = SimConfig::preset("highway").unwrap();
        let sim = Sim::new(config, crate::tracking::rig::Rig::surround(), 7);
        let mut w = DatasetWriter::create(&dir, &sim.rig, None).unwrap();
        for f in sim.frames(15) {
            w.write_frame(&f).unwrap();
        }
        w.finish().unwrap();
        let live = load(&[
            "--sim-preset",
            "highway",
            "--sim-seed",
            "7",
            "--sim-frames",
            "15",
        ])
        .unwrap();
        let file = load(&["--sim", dir.to_str().unwrap()]).unwrap();
        assert_eq!(live.frames.len(), 15);
        assert_eq!(live.frames, file.frames);
        assert_eq!(live.cameras, file.cameras);
        assert_eq!(live.lidar, "lidar_top");
        assert_eq!(live.camera(Some("cam_back")).unwrap(), 3);
        assert!(live.camera(None).is_err() && live.camera(Some("nope")).is_err());
        // A different seed is a different scene; a source is required.
        let other = load(&[
            "--sim-preset",
            "highway",
            "--sim-seed",
            "8",
            "--sim-frames",
            "15",
        ]);
        assert_ne!(other.unwrap().frames, file.frames);
        assert!(load(&[]).is_err());
        assert!(load(&["--sim-preset", "nope"]).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// `--clock-drift-ms-per-min` reaches the replay's options (negative values too); without
    /// it the clock does not drift.
    #[test]
    fn the_clock_drift_flag_takes_effect() {
        let opts = |args: &[&str]| {
            let base = ["node", "--sim-preset", "highway"];
            let cli = Cli::try_parse_from(base.iter().chain(args.iter()).copied()).unwrap();
            cli.r.options("cam")
        };
        assert_eq!(opts(&[]).clock_drift_ms_per_min, 0.0);
        let o = opts(&["--clock-drift-ms-per-min", "200"]);
        assert_eq!(o.clock_drift_ms_per_min, 200.0);
        assert!(o.liveliness && o.burst.is_none());
        let o = opts(&["--clock-drift-ms-per-min", "-50"]);
        assert_eq!(o.clock_drift_ms_per_min, -50.0);
    }
}
