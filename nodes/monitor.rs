//! `eagermot-monitor`: watches or queries the tracks and status of one site or all
//! (`--site '*'`).

use clap::Parser;
use eagermot::app::node::init_logging;
use eagermot::net::ZenohArgs;
use eagermot::net::foxglove::FoxgloveServer;
use eagermot::net::mcap::McapRecorder;
use eagermot::net::monitor::{
    FrameCollector, StepGaps, format_recorder_status, format_status, format_tracks, query_recorded,
    query_recorder_status, query_status, query_tracks,
};
use eagermot::net::web::WebMonitor;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "eagermot-monitor",
    version,
    about = "Monitor: live table of tracks, or one query for scripts"
)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Answer once (a query) and exit.
    #[arg(long)]
    once: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Ask the status instead of the tracks.
    #[arg(long)]
    status: bool,
    /// With `--once`: ask the recorders (their recorded history, docs/wire.md §8) instead of
    /// the trackers; with `--status`, the status of the recorders named `--recorder-name`.
    #[arg(long, requires = "once")]
    recorder: bool,
    /// The recorder whose status `--recorder --status` asks (`*`: every one).
    #[arg(long, default_value = "*")]
    recorder_name: String,
    /// Selector parameters of the tracks query, e.g. `class=car;confirmed=true;near=10,0,20`.
    #[arg(long, default_value = "")]
    query: String,
    /// Query timeout, seconds.
    #[arg(long, default_value_t = 2.0)]
    timeout_s: f64,
    /// Live mode: stop after this many seconds.
    #[arg(long)]
    duration_s: Option<f64>,
    /// Live mode: stop after this many track frames.
    #[arg(long)]
    frames: Option<usize>,
    /// Live mode, on stopping: write the received track frames of a replayed simulated scene
    /// (this folder) as result files for `eagermot eval sim` into `--out`.
    #[arg(long, requires = "out")]
    write_sim: Option<std::path::PathBuf>,
    /// Where `--write-sim` writes.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Live mode: no table (for scripts).
    #[arg(long)]
    quiet: bool,
    /// Live mode, fault injection: when the first frame arrives the subscriber stops reading
    /// for this many seconds (a stuck consumer; the tracker must not notice).
    #[arg(long, default_value_t = 0.0)]
    stall_s: f64,
    /// Live mode: record the track frames received, and the sites' status every 2 s and at
    /// the end, as an MCAP file with Foxglove's schemas (docs/wire.md §9).
    #[arg(long)]
    mcap: Option<std::path::PathBuf>,
    /// Live mode: also serve the web monitor on this address (e.g. 127.0.0.1:8080; port 0: any
    /// free port, printed): the sites' tracks from above, their status, the recent history.
    #[arg(long, conflicts_with = "once")]
    web: Option<std::net::SocketAddr>,
    /// Live mode: also serve Foxglove's WebSocket protocol on this address (e.g.
    /// 127.0.0.1:8765; port 0: any free port, printed): open it in Foxglove as a "Foxglove
    /// WebSocket" connection; the channels of `--mcap` (docs/wire.md §9.1).
    #[arg(long, conflicts_with = "once")]
    foxglove: Option<std::net::SocketAddr>,
}

/// How often `--mcap` records the status.
const MCAP_STATUS_EVERY: Duration = Duration::from_secs(2);

/// `--mcap`: records the frames.
fn record_frames(
    file: &mut McapRecorder,
    frames: &[eagermot::net::wire::TrackFrame],
) -> anyhow::Result<()> {
    for f in frames {
        file.add_frame(f)?;
    }
    Ok(())
}

/// What live mode keeps of the frames it has dealt with: their number, the gaps in each site's
/// steps, the latest frame of each site, and every frame only for `--write-sim` (a monitor that
/// runs for days must not grow).
struct Watch {
    received: usize,
    gaps: StepGaps,
    latest: std::collections::BTreeMap<String, eagermot::net::wire::TrackFrame>,
    kept: Option<Vec<eagermot::net::wire::TrackFrame>>,
}

impl Watch {
    fn new(keep_all: bool) -> Self {
        Self {
            received: 0,
            gaps: StepGaps::default(),
            latest: Default::default(),
            kept: keep_all.then(Vec::new),
        }
    }

    fn add(&mut self, frames: Vec<eagermot::net::wire::TrackFrame>) {
        self.received += frames.len();
        for f in &frames {
            self.gaps.add(&f.site, f.step);
        }
        if let Some(kept) = &mut self.kept {
            kept.extend(frames.iter().cloned());
        }
        for f in frames {
            self.latest.insert(f.site.clone(), f);
        }
    }
}

/// `--mcap`: records the sites' status as they answer now (no answer: nothing recorded).
async fn record_status(
    file: &mut McapRecorder,
    session: &zenoh::Session,
    keys: &eagermot::net::Keys,
    timeout: Duration,
) -> anyhow::Result<()> {
    for st in query_status(session, keys, timeout)
        .await
        .unwrap_or_default()
    {
        file.add_status(&st, eagermot::net::clock::wall_ns())?;
    }
    Ok(())
}

/// Writes the track frames of a replayed simulated scene as result files.
fn write_sim(
    scene_dir: &std::path::Path,
    out: &std::path::Path,
    frames: &[eagermot::net::wire::TrackFrame],
) -> anyhow::Result<()> {
    use eagermot::app::offline::sim::{SimScene, received_results, scene_name};
    use eagermot::dataset::SceneResults;
    let ds = eagermot::dataset::sim::read_dataset(scene_dir)?;
    let name = scene_name(scene_dir)?;
    let scene = SimScene::new(name.clone(), &ds)?;
    scene.write_results(out, &received_results(&scene, frames))?;
    println!(
        "{} track frames of scene {name} written to {}",
        frames.len(),
        out.display()
    );
    Ok(())
}

/// Prints a query's answer: as JSON, or as the readable table `table` makes of it.
fn print_answer<T: serde::Serialize>(
    json: bool,
    answer: &[T],
    table: impl Fn(&[T]) -> String,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(answer)?);
    } else {
        print!("{}", table(answer));
    }
    Ok(())
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    init_logging();
    let a = Args::parse();
    let session = a.zenoh.open().await?;
    let keys = a.zenoh.keys();
    let timeout = Duration::from_secs_f64(a.timeout_s.clamp(0.05, 3600.0));
    if a.once {
        match (a.recorder, a.status) {
            (true, true) => {
                let st = query_recorder_status(&session, &keys, &a.recorder_name, timeout).await?;
                print_answer(a.json, &st, format_recorder_status)?;
            }
            (true, false) => {
                let frames = query_recorded(&session, &keys, &a.query, timeout).await?;
                print_answer(a.json, &frames, format_tracks)?;
            }
            (false, true) => {
                let st = query_status(&session, &keys, timeout).await?;
                print_answer(a.json, &st, format_status)?;
            }
            (false, false) => {
                let frames = query_tracks(&session, &keys, &a.query, timeout).await?;
                print_answer(a.json, &frames, format_tracks)?;
            }
        }
    } else {
        let stall = Duration::from_secs_f64(a.stall_s.clamp(0.0, 3600.0));
        let rec = FrameCollector::start_stalling(&session, &keys, stall).await?;
        let t0 = Instant::now();
        let web = WebMonitor::start_if(&session, &keys, a.web).await?;
        let foxglove = FoxgloveServer::start_if(&session, &keys, a.foxglove).await?;
        let mut mcap = match &a.mcap {
            Some(p) => Some((McapRecorder::create(p)?, t0)),
            None => None,
        };
        let mut watch = Watch::new(a.write_sim.is_some());
        loop {
            tokio::time::sleep(Duration::from_millis(500)).await;
            let new = rec.take();
            if let Some((file, status_at)) = &mut mcap {
                record_frames(file, &new)?;
                if status_at.elapsed() >= MCAP_STATUS_EVERY {
                    *status_at = Instant::now();
                    record_status(file, &session, &keys, timeout).await?;
                }
            }
            let fresh = !new.is_empty();
            watch.add(new);
            if fresh && !a.quiet {
                let latest: Vec<_> = watch.latest.values().cloned().collect();
                print!("\x1b[2J\x1b[H{}", format_tracks(&latest));
                println!("{} track frames received", watch.received);
            }
            if a.duration_s
                .is_some_and(|d| t0.elapsed().as_secs_f64() >= d)
                || a.frames.is_some_and(|n| watch.received >= n)
            {
                break;
            }
        }
        if let Some(w) = web {
            w.stop().await;
        }
        drop(foxglove);
        let new = rec.take();
        if let Some((mut file, _)) = mcap {
            record_frames(&mut file, &new)?;
            // The status as the recording ends.
            record_status(&mut file, &session, &keys, timeout).await?;
            file.finish()?;
        }
        watch.add(new);
        println!(
            "{} track frames received, {} steps missing",
            watch.received,
            watch.gaps.missing()
        );
        if let (Some(dir), Some(out), Some(frames)) = (&a.write_sim, &a.out, &watch.kept) {
            write_sim(dir, out, frames)?;
        }
    }
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
