//! `eagermot-lidar`: replays a KITTI sequence's 3D detections (PointRCNN or KITTI label format)
//! or a simulated scene's (`--sim DIR`) with its ego poses on
//! `<prefix>/<site>/lidar/<sensor>/boxes3d`.

use clap::Parser;
use eagermot::app::node::{ReplayArgs, init_logging};
use eagermot::app::replay;
use eagermot::net::ZenohArgs;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "eagermot-lidar",
    version,
    about = "LiDAR node: replays 3D detections"
)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
    #[command(flatten)]
    replay: ReplayArgs,
    /// 3D detections laid out as `<class>/NNNN.txt` (default `<data>/detections/pointrcnn`);
    /// with `--nuscenes`, a detection submission JSON.
    #[arg(long)]
    det3d: Option<PathBuf>,
    /// Before frame 0, wait until the tracker sees this many live cameras.
    #[arg(long, default_value_t = 0)]
    wait_cameras: usize,
    /// Hold no liveliness token (as a detector that declares none): the tracker learns of a
    /// restart from the sequence numbers alone (docs/wire.md §6).
    #[arg(long)]
    no_liveliness: bool,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    init_logging();
    let a = Args::parse();
    let r = a.replay.load(a.det3d.clone(), None, false)?;
    let session = a.zenoh.open().await?;
    let mut o = a.replay.options(&r.lidar);
    o.wait_cameras = a.wait_cameras;
    o.liveliness = !a.no_liveliness;
    let names = r.config.class_names();
    let s = replay::replay_lidar(&session, &a.zenoh.keys(), &r.frames, &names, &o).await?;
    tracing::info!("published {} sweeps, {} boxes", s.frames, s.boxes);
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
