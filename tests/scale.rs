//! A small fleet (issue 14 item 2; the table is `cargo bench --bench scale`): two sites
//! behind a router, each a LiDAR and six cameras publishing a simulated scene at 10 Hz in real
//! time to its own tracker process, and a fleet monitor subscribed to every site's tracks.
//! The monitor receives the track frames of both sites, every latency is measured, and the
//! trackers' and the router's CPU and memory are read. And one site without a router.

mod common;

use eagermot::app::scale::{Programs, ScaleOptions, Topology, scale, table_row};
use eagermot::app::sensors::Sessions;
use std::path::PathBuf;
use std::time::Duration;

fn programs(name: &str) -> Programs {
    Programs {
        router: common::net::ROUTER.into(),
        tracker: common::net::TRACKER.into(),
        config: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config"),
        logs: common::temp_dir(name),
    }
}

fn run(sites: usize, sessions: Sessions, topology: Topology) {
    let o = ScaleOptions {
        sites,
        frames: 60,
        warmup: 10,
        scenes: 2,
        sessions,
        topology,
        timeout: Duration::from_secs(30),
        ..ScaleOptions::default()
    };
    let rt = common::net::runtime();
    let r = rt
        .block_on(scale(
            &programs(&format!("scale-{sessions:?}-{topology:?}")),
            &o,
        ))
        .unwrap();
    eprintln!("{}", table_row(&r));
    let n = sites as u64 * 50;
    assert_eq!(r.published, n);
    // Real time on a machine shared with the other tests: allow a sweep or two to miss.
    assert!(r.received + 2 >= n, "{r:?}");
    assert!(
        r.p50_ms > 0.0 && r.p50_ms <= r.p99_ms && r.p99_ms <= r.max_ms,
        "{r:?}"
    );
    assert!(r.tracker_cpu_pct > 0.0 && r.tracker_rss_mib > 1.0, "{r:?}");
    assert!(
        r.tracker_p50_ms > 0.0 && r.tracker_p50_ms < r.p50_ms,
        "{r:?}"
    );
    // The router's share is measured, and there is none without one.
    let router = topology == Topology::Router;
    assert_eq!(
        r.router_cpu_pct > 0.0 && r.router_rss_mib > 1.0,
        router,
        "{r:?}"
    );
}

#[test]
fn a_fleet_monitor_receives_every_site_one_session_per_sensor() {
    run(2, Sessions::PerSensor, Topology::Router);
}

#[test]
fn a_fleet_monitor_receives_every_site_one_session_per_site() {
    run(2, Sessions::PerSite, Topology::Router);
}

#[test]
fn a_single_site_without_a_router() {
    run(1, Sessions::PerSensor, Topology::Direct);
}
