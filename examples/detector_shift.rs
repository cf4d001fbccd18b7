//! How the tracker fares on detectors it was not tuned on (issue 10, item 3): the PointRCNN
//! detections with their scores mapped to (a) sigmoid probabilities, (b) `3s + 20`, (c) the
//! sigmoid cubed, (d) 20 % of the boxes dropped and the centres moved by 0.2 m RMS, and (e) the
//! detector thresholded at its own 10 %, 30 % and 50 % score quantiles (each class's weakest
//! boxes removed, as a detector that publishes only what passes a threshold).
//! `cargo run --release --example detector_shift -- CONFIG SPLIT [key=value ...]` prints the
//! 3D sAMOTA/MOTA (and sAMOTA without the score drift) per class for the original and each
//! changed detector; `key=value` are TOML overrides of CONFIG
//! (`tracker.score_calibration="fit"`). The changed folders are written under
//! target/detector-shift/.

#[path = "../tests/common/scales.rs"]
mod scales;

use eagermot::app::offline::kitti::track_and_evaluate;
use eagermot::app::tune::point_config;
use eagermot::dataset::kitti::{Sources, split};
use eagermot::eval::{Class, Report};
use std::path::PathBuf;

fn row(name: &str, r: &Report) -> String {
    let mut s = format!("| {name} |");
    for c in Class::ALL {
        match r.class(c).and_then(|c| c.kitti3d.as_ref()) {
            Some(a) => {
                s += &format!(
                    " {:.2} / {:.2} ({:.2}) |",
                    100.0 * a.samota,
                    100.0 * a.mota,
                    100.0 * a.samota_without_drift
                )
            }
            None => s += " — |",
        }
    }
    s
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(config), Some(split_name)) = (args.first(), args.get(1)) else {
        anyhow::bail!("usage: detector_shift CONFIG SPLIT [key=value ...]");
    };
    // The overrides are applied as `eagermot tune` applies a point.
    let overrides = args[2..]
        .iter()
        .map(|kv| {
            kv.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .ok_or_else(|| anyhow::anyhow!("expected key=value, got {kv:?}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let cfg = point_config(&std::fs::read_to_string(config)?, &overrides)?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let data = root.join("../shared/data/kitti");
    let original = Sources::kitti(&data);
    let out = root.join("target/detector-shift");
    let seqs = split(split_name)?;
    println!("{config} {} on {split_name}", args[2..].join(" "));
    println!(
        "| detector | car sAMOTA / MOTA (sAMOTA without the drift) | pedestrian | cyclist |\n|---|---|---|---|"
    );
    let (r, _) = track_and_evaluate(&original, &seqs, &cfg, &[])?;
    println!("{}", row("PointRCNN (logits)", &r));
    let mut changed: Vec<(String, PathBuf)> = Vec::new();
    for (k, (name, f)) in scales::transforms().into_iter().enumerate() {
        let dir = out.join(format!("scale-{k}"));
        let _ = std::fs::remove_dir_all(&dir);
        scales::write_rescored(&original.det3d, &dir, f);
        changed.push((name.to_string(), dir));
    }
    let dir = out.join("degraded");
    let _ = std::fs::remove_dir_all(&dir);
    scales::write_degraded(&original.det3d, &dir, 7);
    changed.push(("20 % dropped, 0.2 m noise".into(), dir));
    for q in [0.1, 0.3, 0.5] {
        let dir = out.join(format!("thresholded-{q}"));
        let _ = std::fs::remove_dir_all(&dir);
        scales::write_thresholded(&original.det3d, &dir, q);
        changed.push((format!("weakest {:.0} % cut", 100.0 * q), dir));
    }
    for (name, dir) in changed {
        let src = Sources {
            det3d: dir,
            ..original.clone()
        };
        let (r, _) = track_and_evaluate(&src, &seqs, &cfg, &[])?;
        println!("{}", row(&name, &r));
    }
    Ok(())
}
