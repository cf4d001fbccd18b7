//! A small fleet (issue 14 item 2; the table is `cargo bench --bench scale`): two sites
//! behind a router, each a LiDAR and six cameras publishing a simulated scene at 10 Hz in real
//! time to its own tracker process, and a fleet monitor subscribed to every site's tracks.
//! The monitor receives the track frames of both sites, every latency is measured, and the
//! trackers' and the router's CPU and memory are read.

mod common;

use eagermot::app::scale::{Programs, ScaleOptions, scale, table_row};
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

fn two_sites(sessions: Sessions) {
    let o = ScaleOptions {
        sites: 2,
        frames: 60,
        warmup: 10,
        scenes: 2,
        sessions,
        timeout: Duration::from_secs(30),
        ..ScaleOptions::default()
    };
    let rt = common::net::runtime();
    let r = rt
        .block_on(scale(&programs(&format!("scale-{sessions:?}")), &o))
        .unwrap();
    eprintln!("{}", table_row(&r));
    assert_eq!(r.published, 2 * 50);
    // Real time on a machine shared with the other tests: allow a sweep or two to miss.
    assert!(r.received >= 98, "{r:?}");
    assert!(
        r.p50_ms > 0.0 && r.p50_ms <= r.p99_ms && r.p99_ms <= r.max_ms,
        "{r:?}"
    );
    assert!(r.tracker_cpu_pct > 0.0 && r.router_cpu_pct > 0.0, "{r:?}");
    assert!(r.tracker_rss_mib > 1.0 && r.router_rss_mib > 1.0, "{r:?}");
}

#[test]
fn a_fleet_monitor_receives_every_site_one_session_per_sensor() {
    two_sites(Sessions::PerSensor);
}

#[test]
fn a_fleet_monitor_receives_every_site_one_session_per_site() {
    two_sites(Sessions::PerSite);
}
