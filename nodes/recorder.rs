//! `eagermot-recorder`: records the track frames of one site or every site (`--site '*'`) in
//! a SQLite database and answers the history queries from it (docs/wire.md §8);
//! `eagermot-recorder export` writes a recorded window as KITTI result files,
//! `eagermot-recorder check` checks a database file.

use anyhow::Context as _;
use clap::Parser;
use eagermot::app::export::export_kitti;
use eagermot::app::node::init_logging;
use eagermot::net::ZenohArgs;
use eagermot::net::query::TrackQuery;
use eagermot::net::recorder::{RecorderConfig, RecorderNode, Store};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "eagermot-recorder",
    version,
    about = "Recorder node: stores track frames in a database and answers history queries",
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// The database file (created when missing; an existing one is continued).
    #[arg(long)]
    db: Option<PathBuf>,
    /// Recorder configuration (config/recorder.toml); default: its documented defaults.
    #[arg(long = "recorder-config")]
    recorder_config: Option<PathBuf>,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long)]
    run_for_s: Option<f64>,
}

#[derive(clap::Subcommand)]
enum Cmd {
    /// Write the frames of one site in a capture-time window as a KITTI tracking result file
    /// (`<out>/<seq>.txt`), projected with that KITTI sequence's calibration.
    Export {
        #[arg(long)]
        db: PathBuf,
        #[arg(long)]
        site: String,
        /// First capture time, ns (default: the oldest).
        #[arg(long)]
        since: Option<u64>,
        /// Last capture time, ns (default: the newest).
        #[arg(long)]
        until: Option<u64>,
        /// Track parameters of the history queries, e.g. `class=car;confirmed=true`.
        #[arg(long, default_value = "")]
        query: String,
        /// Folder laid out like `data/kitti` (its `calib/` and `image_sizes.txt` are read).
        #[arg(long)]
        data: PathBuf,
        /// The KITTI sequence the frames are of, e.g. 0014.
        #[arg(long)]
        seq: String,
        #[arg(long)]
        out: PathBuf,
    },
    /// Check a database file: SQLite's integrity check and what it holds.
    Check {
        #[arg(long)]
        db: PathBuf,
    },
}

/// Records until interrupted (or `--run-for-s`).
async fn record(a: RunArgs) -> anyhow::Result<()> {
    let db = a.db.context("--db FILE is required to record")?;
    let cfg = match &a.recorder_config {
        Some(p) => RecorderConfig::from_file(p)?,
        None => RecorderConfig::default(),
    };
    let session = a.zenoh.open().await?;
    let node = RecorderNode::start(session.clone(), a.zenoh.keys(), &db, cfg).await?;
    match a.run_for_s {
        Some(s) => tokio::time::sleep(std::time::Duration::from_secs_f64(s.max(0.0))).await,
        None => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
    node.stop().await?;
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

/// Parses `--query` as Zenoh and the queryables do, the flags' window over it.
fn export_query(query: &str, since: Option<u64>, until: Option<u64>) -> anyhow::Result<TrackQuery> {
    let params = zenoh::query::Parameters::from(query);
    let mut q = TrackQuery::parse(params.iter()).map_err(|e| anyhow::anyhow!("--query: {e}"))?;
    q.since = since.or(q.since);
    q.until = until.or(q.until);
    Ok(q)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    init_logging();
    let a = Args::parse();
    match a.cmd {
        None => record(a.run).await,
        Some(Cmd::Export {
            db,
            site,
            since,
            until,
            query,
            data,
            seq,
            out,
        }) => {
            let q = export_query(&query, since, until)?;
            let e = export_kitti(&db, &site, &q, &data, &seq, &out)?;
            println!(
                "{} frames of site {site} ({} sweeps) written to {}",
                e.frames,
                e.sweeps,
                e.path.display()
            );
            Ok(())
        }
        Some(Cmd::Check { db }) => {
            let s = Store::open_read(&db)?;
            let ok = s.integrity_check()?;
            let st = s.stats()?;
            println!(
                "{}: integrity {ok}; {} frames {:?}, capture {:?} … {:?} ns, {} bytes",
                db.display(),
                s.len(),
                st.frames,
                st.oldest_ns,
                st.newest_ns,
                s.file_bytes()
            );
            anyhow::ensure!(ok == "ok", "integrity check failed");
            Ok(())
        }
    }
}
