//! Parameter experiments on a KITTI split, in process: `cargo run --release --example tune --
//! SPLIT KEY=VALUE...`, each argument a TOML override of config/kitti.toml such as
//! `classes.pedestrian.seg_score=0.5`; `|`-separated values (`classes.car.max_age=3|5`) make a
//! grid. Prints sAMOTA/MOTA (Protocol A) and HOTA (Protocol B) per class for each combination.
//! Tune on train; report on val. SPLIT `sim-train` (seeds 1–3) or `sim-val` (seeds 101–103)
//! runs the simulator's urban-intersection, highway and roadside presets instead.

use eagermot::app::offline::kitti::track_and_evaluate;
use eagermot::app::offline::sim::{SimScene, track_and_evaluate_scenes};
use eagermot::dataset::kitti::{Sources, split};
use eagermot::dataset::sim::{Dataset, Sim};
use eagermot::tracking::config::TrackerConfig;
use std::path::PathBuf;

fn set(doc: &mut toml::Table, key: &str, value: &str) {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = doc;
    for p in &parts[..parts.len() - 1] {
        t = t
            .get_mut(*p)
            .and_then(|v| v.as_table_mut())
            .unwrap_or_else(|| panic!("no table {p}"));
    }
    let v = format!("x = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("x"))
        .unwrap_or_else(|| toml::Value::String(value.into()));
    t.insert(parts[parts.len() - 1].to_string(), v);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(split_name) = args.first() else {
        eprintln!("usage: tune SPLIT [KEY=V1|V2 ...]");
        return;
    };
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti");
    let sim_seeds: Option<[u64; 3]> = match split_name.as_str() {
        "sim-train" => Some([1, 2, 3]),
        "sim-val" => Some([101, 102, 103]),
        _ => None,
    };
    let datasets: Vec<(String, Dataset)> = sim_seeds
        .map(|seeds| {
            ["urban-intersection", "highway", "roadside"]
                .iter()
                .flat_map(|p| seeds.iter().map(move |s| (*p, *s)))
                .map(|(p, s)| {
                    let sim = Sim::from_preset(p, None, s).expect("preset");
                    (format!("{p}-{s}"), sim.dataset(sim.config.frames))
                })
                .collect()
        })
        .unwrap_or_default();
    let scenes: Vec<SimScene> = datasets
        .iter()
        .map(|(n, d)| SimScene::new(n.clone(), d).expect("scene"))
        .collect();
    let seqs = if sim_seeds.is_some() {
        Vec::new()
    } else {
        split(split_name).expect("split")
    };
    let base = std::env::var("EAGERMOT_TUNE_BASE").unwrap_or_else(|_| "config/kitti.toml".into());
    let base_text = std::fs::read_to_string(&base).expect("base config");
    let mut combos: Vec<Vec<(String, String)>> = vec![vec![]];
    for a in &args[1..] {
        let (k, vs) = a.split_once('=').expect("KEY=VALUE");
        combos = combos
            .iter()
            .flat_map(|c| {
                vs.split('|').map(move |v| {
                    let mut c = c.clone();
                    c.push((k.to_string(), v.to_string()));
                    c
                })
            })
            .collect();
    }
    for c in combos {
        let mut doc: toml::Table = base_text.parse().expect("base config is TOML");
        for (k, v) in &c {
            set(&mut doc, k, v);
        }
        let cfg = TrackerConfig::from_toml(&toml::to_string(&doc).expect("toml")).expect("config");
        let mut src = Sources::kitti(&data);
        if !cfg.tracker.use_2d {
            src.det2d = None;
        }
        // EAGERMOT_MIN_SCORE=car=2,pedestrian=1: output thresholds (for the 2D protocol).
        let min = std::env::var("EAGERMOT_MIN_SCORE").unwrap_or_default();
        let min = eagermot::app::offline::kitti::parse_min_score(&min, &cfg).expect("min score");
        let rep = if scenes.is_empty() {
            track_and_evaluate(&src, &seqs, &cfg, &min).expect("run").0
        } else {
            track_and_evaluate_scenes(&scenes, &cfg, &min)
                .expect("run")
                .0
        };
        let mut line = c
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        for cr in &rep.classes {
            if let Some(a) = &cr.kitti3d {
                line += &format!(
                    " | {} {:.2}/{:.2}",
                    cr.class,
                    100.0 * a.samota,
                    100.0 * a.mota
                );
            }
            if let Some(b) = &cr.kitti2d {
                line += &format!(" H{:.2}", 100.0 * b.hota);
            }
        }
        println!("{line}");
    }
}
