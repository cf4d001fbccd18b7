//! `eagermot-camera`: replays one camera's 2D detections (image_02 of a KITTI sequence, or one
//! camera of a simulated scene's rig: `--sim DIR --camera NAME`) on
//! `<prefix>/<site>/camera/<sensor>/boxes2d` and answers its calibration on `.../calib`.

use clap::Parser;
use eagermot::app::node::{ReplayArgs, init_logging};
use eagermot::app::replay;
use eagermot::net::ZenohArgs;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "eagermot-camera",
    version,
    about = "Camera node: replays 2D detections, answers its calibration"
)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(flatten)]
    replay: ReplayArgs,
    /// 2D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/rrc`); with
    /// `--nuscenes`, the 2D JSON of docs/nuscenes.md §5.1.
    #[arg(long)]
    det2d: Option<PathBuf>,
    /// Which camera of the rig (required when it has several; the default sensor name).
    #[arg(long)]
    camera: Option<String>,
    /// Capture times offset from the LiDAR's, ms.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    offset_ms: f64,
    /// Uniform jitter of the capture times, ± ms.
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// Fault injection, a burst of the camera's rate: from this frame ...
    #[arg(long, requires = "burst_frames")]
    burst_at: Option<usize>,
    /// ... for this many frames ...
    #[arg(long, requires = "burst_at")]
    burst_frames: Option<usize>,
    /// ... this many batches per frame, evenly over the period, each with the detections of
    /// the nearest frame.
    #[arg(long, default_value_t = 10)]
    burst_factor: u32,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    init_logging();
    let a = Args::parse();
    let r = a.replay.load(None, a.det2d.clone(), true)?;
    let c = r.camera(a.camera.as_deref())?;
    let camera = r.cameras[c].clone();
    let session = a.zenoh.open().await?;
    let mut o = a.replay.options(&camera.name);
    o.offset_ms = a.offset_ms;
    o.jitter_ms = a.jitter_ms;
    if let (Some(from), Some(frames)) = (a.burst_at, a.burst_frames) {
        o.burst = Some(replay::Burst {
            from,
            frames,
            factor: a.burst_factor.clamp(1, 1000),
        });
    }
    let names = r.config.class_names();
    let keys = a.zenoh.keys();
    let s = replay::replay_camera(&session, &keys, &r.frames, c, camera, &names, &o).await?;
    tracing::info!("published {} batches, {} boxes", s.frames, s.boxes);
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
