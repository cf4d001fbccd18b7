//! Times the evaluation of the KITTI val split.
//!
//! `cargo run --release --example eval_time [DATA_DIR [RESULTS_DIR]]`: without RESULTS_DIR, the
//! deterministic degraded tracker of `docs/evaluation.md` §C.3 is generated into a temporary
//! directory first. DATA_DIR defaults to `../shared/data/kitti`.

#[path = "../tests/common/degraded.rs"]
mod degraded;

use degraded::{GtBox, degraded_lines};
use eagermot::dataset::kitti::split;
use eagermot::eval::{Class, evaluate_kitti};
use std::path::PathBuf;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let data = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti"));
    let seqs = split("val")?;
    let mut generated = None;
    let results = match args.next() {
        Some(r) => PathBuf::from(r),
        None => {
            let dir =
                std::env::temp_dir().join(format!("eagermot_eval_time_{}", std::process::id()));
            std::fs::create_dir_all(&dir)?;
            for seq in &seqs {
                let text =
                    std::fs::read_to_string(data.join("label_02").join(format!("{seq}.txt")))?;
                std::fs::write(dir.join(format!("{seq}.txt")), degraded(&text)?)?;
            }
            generated = Some(dir.clone());
            dir
        }
    };
    let t = Instant::now();
    let report = evaluate_kitti(&data, &results, &seqs, &Class::ALL)?;
    let secs = t.elapsed().as_secs_f64();
    println!("{}", report.table());
    println!("evaluated {} sequences in {secs:.3} s", seqs.len());
    if let Some(dir) = generated {
        let _ = std::fs::remove_dir_all(dir);
    }
    Ok(())
}

/// The degraded tracker of §C.3 from one ground-truth file.
fn degraded(text: &str) -> anyhow::Result<String> {
    let mut lines: Vec<(i64, String)> = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.split(' ').collect();
        if f.len() < 17 || !matches!(f[2], "Car" | "Pedestrian" | "Cyclist") {
            continue;
        }
        let g = GtBox::parse(&f).map_err(anyhow::Error::msg)?;
        lines.extend(degraded_lines(&g).into_iter().map(|l| (g.frame, l)));
    }
    lines.sort_by_key(|(fr, _)| *fr);
    Ok(lines.into_iter().map(|(_, l)| l + "\n").collect())
}
