//! Cooperative tracking on the simulator's `cooperative-intersection` preset (issue 15;
//! docs/algorithm.md §12): the vehicle alone, with the roadside unit's tracks, with them
//! delayed by 100 and 300 ms, and with the link cut for 3 s mid-scene. The vehicle is scored
//! against every object within 60 m of it, whether its own sensors saw it or not.
//!
//! `cargo run --release --example cooperative -- [val|train] [FRAMES] [KEY=VALUE ...]`
//! (default: val seeds 101–103, the preset's 200 frames; train: seeds 1–3; `KEY=VALUE`: a
//! `[tracker.remote]` setting over config/sim.toml's, e.g. `gate_m=4`; FRAMES may be `-`).

use eagermot::app::offline::cooperative::{
    Link, RemoteFeed, evaluate, live_reports, region_scene, track_vehicle, unseen_recall,
};
use eagermot::app::offline::sim::SimScene;
use eagermot::dataset::sim::Sim;
use eagermot::eval::{Class, Report};
use eagermot::tracking::config::TrackerConfig;
use std::path::Path;

const PRESET: &str = "cooperative-intersection";
const REGION_M: f64 = 60.0;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seeds: &[u64] = match args.first().map(String::as_str) {
        Some("train") => &[1, 2, 3],
        _ => &[101, 102, 103],
    };
    let mut cfg =
        TrackerConfig::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml"))?;
    let settings: Vec<&str> = (args.iter().skip(2))
        .filter(|a| a.contains('='))
        .map(String::as_str)
        .collect();
    if !settings.is_empty() {
        cfg.tracker.remote = toml::from_str(&settings.join("\n"))?;
        cfg.validate()?;
        println!("[tracker.remote] {settings:?}");
    }
    let mut vehicles = Vec::new();
    let mut units = Vec::new();
    let mut shifts = Vec::new();
    for &seed in seeds {
        let v = Sim::from_preset(PRESET, None, seed)?;
        let frames = args
            .get(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(v.config.frames);
        let u = v
            .roadside()?
            .ok_or_else(|| anyhow::anyhow!("{PRESET} has no roadside unit"))?;
        shifts.push(v.world_from_roadside(&u));
        vehicles.push(v.dataset(frames));
        units.push(u.dataset(frames));
    }
    let names: Vec<String> = seeds.iter().map(|s| format!("{PRESET}-{s}")).collect();
    let own: Vec<SimScene> = (names.iter().zip(&vehicles))
        .map(|(n, d)| SimScene::new(n.clone(), d))
        .collect::<Result<_, _>>()?;
    let region: Vec<SimScene> = (names.iter().zip(&vehicles))
        .map(|(n, d)| region_scene(n, d, REGION_M))
        .collect::<Result<_, _>>()?;
    let unit_reports: Vec<_> = (names.iter().zip(&units))
        .map(|(n, d)| SimScene::new(format!("{n}-unit"), d).map(|s| live_reports(&s, &cfg)))
        .collect::<Result<_, _>>()?;
    let n = vehicles[0].frames.len();
    let variants: Vec<(&str, Option<Link>)> = vec![
        ("vehicle alone", None),
        ("with the unit's tracks", Some(Link::default())),
        (
            "… delayed 100 ms",
            Some(Link {
                delay_frames: 1,
                cut: None,
            }),
        ),
        (
            "… delayed 300 ms",
            Some(Link {
                delay_frames: 3,
                cut: None,
            }),
        ),
        (
            "… link cut for 3 s mid-scene",
            Some(Link {
                delay_frames: 0,
                cut: Some(n / 2 - 15..n / 2 + 15),
            }),
        ),
    ];
    println!(
        "{PRESET}, seeds {seeds:?}, {n} frames each; the vehicle scored within {REGION_M} m (every object, seen or not)\n"
    );
    println!(
        "| variant | car MOTA | car HOTA | car IDS | pedestrian MOTA | pedestrian HOTA | pedestrian IDS | recall where the vehicle's sensors cannot see |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (label, link) in &variants {
        let reports: Vec<_> = (0..seeds.len())
            .map(|k| {
                let remote = link.as_ref().map(|l| RemoteFeed {
                    reports: &unit_reports[k],
                    world_from_unit: &shifts[k],
                    link: l,
                });
                track_vehicle(&own[k], &cfg, remote)
            })
            .collect();
        let report = evaluate(&region, &reports, &cfg)?;
        let (mut found, mut total) = (0, 0);
        for k in 0..seeds.len() {
            let (f, t) = unseen_recall(&own[k], REGION_M, &reports[k], &cfg);
            found += f;
            total += t;
        }
        println!(
            "| {label} | {} | {} | {} | {} | {} | {} | {:.3} ({found} of {total}) |",
            mota(&report, Class::Car),
            hota(&report, Class::Car),
            ids(&report, Class::Car),
            mota(&report, Class::Pedestrian),
            hota(&report, Class::Pedestrian),
            ids(&report, Class::Pedestrian),
            found as f64 / total.max(1) as f64,
        );
    }
    Ok(())
}

fn mota(r: &Report, c: Class) -> String {
    r.class(c)
        .and_then(|c| c.kitti3d.as_ref())
        .map_or("—".into(), |k| format!("{:.2}", 100.0 * k.mota))
}

fn hota(r: &Report, c: Class) -> String {
    r.class(c)
        .and_then(|c| c.kitti2d.as_ref())
        .map_or("—".into(), |k| format!("{:.2}", 100.0 * k.hota))
}

fn ids(r: &Report, c: Class) -> String {
    r.class(c)
        .and_then(|c| c.kitti3d.as_ref())
        .map_or("—".into(), |k| k.ids.to_string())
}
