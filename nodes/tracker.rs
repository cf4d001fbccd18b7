//! `eagermot-tracker`: the tracking service of one site.

use clap::Parser;
use eagermot::app::node::init_logging;
use eagermot::net::ZenohArgs;
use eagermot::net::service::{ServiceConfig, TrackerService};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "eagermot-tracker",
    version,
    about = "Tracker node: sync, fuse, track, publish and answer queries"
)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Node configuration (config/tracker.toml: params, [sync], [service]); default: the KITTI
    /// parameters with default sync settings.
    #[arg(long = "tracker-config")]
    tracker_config: Option<PathBuf>,
    /// Lock-step replays: wait this long for the cameras of a sweep, ms (overrides [sync]).
    #[arg(long)]
    deadline_ms: Option<f64>,
    /// First track id (default: from the start time, unique across restarts).
    #[arg(long)]
    first_track_id: Option<u64>,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long)]
    run_for_s: Option<f64>,
    /// Take other sites' track frames on this key expression (e.g. 'eagermot/*/tracks';
    /// overrides [remote] tracks; needs [frames.map]; docs/wire.md §3.8).
    #[arg(long)]
    remote_tracks: Option<String>,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    init_logging();
    let a = Args::parse();
    let mut cfg = match &a.tracker_config {
        Some(p) => ServiceConfig::from_file(p)?,
        None => ServiceConfig::kitti(),
    };
    if let Some(d) = a.deadline_ms {
        cfg.sync.deadline_ms = d;
    }
    if a.first_track_id.is_some() {
        cfg.service.first_track_id = a.first_track_id;
    }
    if a.remote_tracks.is_some() {
        cfg.remote.tracks = a.remote_tracks;
        cfg.validate()
            .map_err(|e| anyhow::anyhow!("--remote-tracks: {e}"))?;
    }
    if a.zenoh.lowlatency()? {
        tracing::warn!(
            "Zenoh's low-latency transport is on: a subscriber that stops reading will stall \
             this tracker (docs/wire.md §3.4)"
        );
    }
    let session = a.zenoh.open().await?;
    let svc = TrackerService::start(session.clone(), a.zenoh.keys(), cfg).await?;
    match a.run_for_s {
        Some(s) => tokio::time::sleep(std::time::Duration::from_secs_f64(s.max(0.0))).await,
        None => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
    svc.stop().await?;
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
