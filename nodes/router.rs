//! `eagermot-router`: a Zenoh router (a site's hub, a vehicle's uplink, the cloud between
//! sites), built from the same Zenoh as the nodes, with the same flags and config files.

use clap::Parser;
use eagermot::app::node::init_logging;
use eagermot::net::ZenohArgs;

#[derive(Parser)]
#[command(
    name = "eagermot-router",
    version,
    about = "Zenoh router: routes the sites' data to each other and to the operations centre"
)]
struct Args {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long)]
    run_for_s: Option<f64>,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> anyhow::Result<()> {
    init_logging();
    let mut a = Args::parse();
    match a.zenoh.mode.as_deref() {
        None | Some("router") => a.zenoh.mode = Some("router".into()),
        Some(m) => anyhow::bail!("eagermot-router runs in router mode, not {m:?}"),
    }
    let session = a.zenoh.open().await?;
    let info = session.info();
    tracing::info!(
        "router {} listening on {:?}",
        info.zid().await,
        a.zenoh.listen
    );
    match a.run_for_s {
        Some(s) => tokio::time::sleep(std::time::Duration::from_secs_f64(s.max(0.0))).await,
        None => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
    session.close().await.map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
