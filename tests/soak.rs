//! A short soak (issue 13 item 5; the long one is `cargo bench --bench soak`): a tracker
//! process fed by a LiDAR and six cameras in lock-step with highway traffic that keeps coming
//! and going. After the warm-up its memory, open tracks and history stay flat.

mod common;

use common::net::*;
use eagermot::app::soak::{SoakOptions, drift, sample_line, soak};
use eagermot::net::{Keys, ZenohArgs};

/// The tracker's node configuration with a history of `frames` track frames.
fn tracker_config(frames: usize, dir: &std::path::Path) -> String {
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/tracker.toml"))
        .unwrap();
    let params = concat!(env!("CARGO_MANIFEST_DIR"), "/config/kitti.toml");
    let text = base
        .replace(
            "history_frames = 600",
            &format!("history_frames = {frames}"),
        )
        .replace("params = \"kitti.toml\"", &format!("params = {params:?}"));
    assert_ne!(text, base, "config/tracker.toml sets history_frames = 600");
    let p = dir.join("tracker.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn memory_tracks_and_history_stay_flat_while_objects_come_and_go() {
    let out = common::temp_dir("soak");
    let cfg = tracker_config(200, &out);
    let (tracker, port) = tracker_with(
        "soak",
        &["--deadline-ms", "10000", "--tracker-config", &cfg],
        &out.join("tracker.log"),
    );
    let args = ZenohArgs::loopback("soak", vec![], vec![endpoint(port)]);
    let o = SoakOptions {
        steps: 3000,
        samples: 20,
        ..SoakOptions::default()
    };
    let rt = runtime();
    let samples = rt
        .block_on(soak(
            &args,
            &Keys::new("eagermot", "soak"),
            Some(tracker.child.id()),
            &o,
            |s| eprintln!("{}", sample_line(s)),
        ))
        .unwrap();
    assert_eq!(samples.len(), 20);
    assert_eq!(samples[19].step, 3000);
    let d = drift(&samples, 0.25).unwrap();
    eprintln!("after the warm-up: {d:?}");
    assert!(d.new_objects >= 50, "traffic came and went: {d:?}");
    assert_eq!(
        d.history_frames,
        (200, 200),
        "the history is full and bounded"
    );
    let (lo, hi) = d.tracks_active;
    assert!(lo > 0 && hi <= 2 * lo + 10, "open tracks stay level: {d:?}");
    let (lo, hi) = d.rss_kib;
    assert!(
        lo > 0 && hi - lo <= 4096,
        "memory stays flat (≤ 4 MiB): {d:?}"
    );
    drop(tracker);
}
