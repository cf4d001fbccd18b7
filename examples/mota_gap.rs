//! Where a class's MOTA is lost (issue 10, item 1): the FN and FP boxes of the 3D protocol's
//! final pass (the one its MOTA comes from), each put in one cause and one distance bin.
//!
//! `cargo run --release --example mota_gap -- DATA RESULTS SPLIT CLASS` with RESULTS a folder
//! `eagermot track kitti` wrote. Causes, first that applies:
//! - FN *box off*: a FP box of the same frame has its centre within 2 m (the object is tracked,
//!   the box misses IoU 0.25);
//! - FN *detected*: a 3D detection (`DATA/detections/pointrcnn`) has IoU ≥ 0.25 with it, yet no
//!   reported box does (not confirmed yet, dropped by the threshold, or lost); *score ≤ 0* when
//!   the best such detection's score is at most 0 (below kitti.toml's `det_score` for logits);
//! - FN *2D only*: no such 3D detection, but an RRC box (`DATA/detections/rrc`) has image IoU
//!   ≥ 0.5 with the GT's box; FN *unseen*: neither.
//! - FP *box off*: within 2 m of a FN of the frame; FP *near GT*: within 2 m of another GT box
//!   (a duplicate, or a van neighbour); FP *detection touching DontCare*: a 3D detection with
//!   IoU ≥ 0.5 whose image box overlaps a DontCare region (mostly an unlabelled far car the
//!   region does not cover to the protocol's 50 %); FP *false detection*: the same elsewhere
//!   (the detector's own FP, followed); FP *prediction*: none of these (a box the tracker
//!   predicted without a 3D detection, e.g. after a 2D-only update).

use eagermot::dataset::kitti::detections::{CamDetection3D, read_det2d, read_det3d};
use eagermot::dataset::kitti::split;
use eagermot::eval::kitti3d::{KittiBox3, final_pass_errors, iou3d};
use eagermot::eval::{Class, SequenceInput};
use eagermot::tracking::geometry::Box2D;
use std::collections::BTreeMap;
use std::path::PathBuf;

const BINS: [f64; 6] = [10.0, 20.0, 30.0, 40.0, 50.0, f64::INFINITY];

/// Counts per cause and distance bin.
#[derive(Default)]
struct Table(BTreeMap<&'static str, [u64; BINS.len()]>);

impl Table {
    fn add(&mut self, cause: &'static str, dist: f64) {
        let bin = BINS
            .iter()
            .position(|&b| dist < b)
            .unwrap_or(BINS.len() - 1);
        self.0.entry(cause).or_default()[bin] += 1;
    }

    fn print(&self, what: &str) {
        let total: u64 = self.0.values().flatten().sum();
        println!(
            "\n{what}: {total}\n| cause | <10 m | 10–20 | 20–30 | 30–40 | 40–50 | ≥50 | all |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for (cause, n) in &self.0 {
            let cells: Vec<String> = n.iter().map(u64::to_string).collect();
            let sum: u64 = n.iter().sum();
            println!("| {cause} | {} | {sum} |", cells.join(" | "));
        }
    }
}

fn ground_distance(a: &KittiBox3, b: &KittiBox3) -> f64 {
    (a.x - b.x).hypot(a.z - b.z)
}

fn range(b: &KittiBox3) -> f64 {
    b.x.hypot(b.z)
}

fn det_box(d: &CamDetection3D) -> KittiBox3 {
    KittiBox3::new(d.hwl, d.xyz, d.ry)
}

fn image_box(b: [f64; 4]) -> Box2D {
    Box2D::new(b[0], b[1], b[2], b[3])
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [data, results, split_name, class] = args.as_slice() else {
        anyhow::bail!("usage: mota_gap DATA RESULTS SPLIT CLASS");
    };
    let (data, results) = (PathBuf::from(data), PathBuf::from(results));
    let class = Class::parse(class)?;
    let seqs = split(split_name)?;
    let inputs: Vec<SequenceInput> = seqs
        .iter()
        .map(|s| SequenceInput::load(&data, &results, s))
        .collect::<eagermot::Result<_>>()?;
    let Some(errors) = final_pass_errors(&inputs, class, 0.25)? else {
        anyhow::bail!("the protocol skips {class} on these results");
    };
    let name = class.name();
    let mut det3: Vec<Vec<CamDetection3D>> = Vec::new();
    let mut det2: Vec<Vec<(u32, Box2D)>> = Vec::new();
    for s in &seqs {
        let d = read_det3d(&data.join("detections/pointrcnn"), name, s)?;
        det3.push(d.map(|d| d.0).unwrap_or_default());
        let d = read_det2d(&data.join("detections/rrc"), name, s)?;
        let boxes = d.map(|d| d.0.iter().map(|b| (b.frame, image_box(b.bbox))).collect());
        det2.push(boxes.unwrap_or_default());
    }
    let gt_box = |s: usize, l: usize| KittiBox3::from_line(&inputs[s].gt[l].line);
    let trk_box = |s: usize, l: usize| KittiBox3::from_line(&inputs[s].tracker[l].line);
    let gt_frame = |s: usize, l: usize| inputs[s].gt[l].line.frame;
    let trk_frame = |s: usize, l: usize| inputs[s].tracker[l].line.frame;

    let mut fn_table = Table::default();
    let mut per_seq: BTreeMap<&str, (u64, u64)> = BTreeMap::new();
    for &(s, l) in &errors.missed {
        let b = gt_box(s, l);
        let f = gt_frame(s, l);
        per_seq.entry(seqs[s].as_str()).or_default().0 += 1;
        let off = errors.false_positives.iter().any(|&(ts, tl)| {
            ts == s && trk_frame(ts, tl) == f && ground_distance(&trk_box(ts, tl), &b) < 2.0
        });
        let detected = det3[s]
            .iter()
            .filter(|d| d.frame == f && iou3d(&det_box(d), &b) >= 0.25)
            .map(|d| d.score)
            .reduce(f64::max);
        let gt2 = image_box(inputs[s].gt[l].line.bbox);
        let in_2d = det2[s].iter().any(|(df, d)| *df == f && d.iou(&gt2) >= 0.5);
        let cause = if off {
            "box off"
        } else if detected.is_some_and(|s| s <= 0.0) {
            "detected, score ≤ 0"
        } else if detected.is_some() {
            "detected"
        } else if in_2d {
            "2D only"
        } else {
            "unseen"
        };
        fn_table.add(cause, range(&b));
    }
    let mut fp_table = Table::default();
    for &(s, l) in &errors.false_positives {
        let b = trk_box(s, l);
        let f = trk_frame(s, l);
        per_seq.entry(seqs[s].as_str()).or_default().1 += 1;
        let off = errors.missed.iter().any(|&(gs, gl)| {
            gs == s && gt_frame(gs, gl) == f && ground_distance(&gt_box(gs, gl), &b) < 2.0
        });
        let near_gt = inputs[s].gt.iter().any(|g| {
            g.line.frame == f
                && g.kind != "dontcare"
                && ground_distance(&KittiBox3::from_line(&g.line), &b) < 2.0
        });
        let bb = image_box(inputs[s].tracker[l].line.bbox);
        let in_dontcare = inputs[s].gt.iter().any(|g| {
            g.line.frame == f
                && g.kind == "dontcare"
                && image_box(g.line.bbox).intersection(&bb) > 0.0
        });
        let false_det = det3[s]
            .iter()
            .any(|d| d.frame == f && iou3d(&det_box(d), &b) >= 0.5);
        let cause = if off {
            "box off"
        } else if near_gt {
            "near GT"
        } else if in_dontcare && false_det {
            "detection touching DontCare"
        } else if false_det {
            "false detection"
        } else {
            "prediction"
        };
        fp_table.add(cause, range(&b));
    }
    println!(
        "{name} on {split_name}, final pass at threshold {:.4}: {} FN, {} FP",
        errors.threshold,
        errors.missed.len(),
        errors.false_positives.len()
    );
    fn_table.print("FN (missed GT boxes) by cause and range");
    fp_table.print("FP (tracker boxes) by cause and range");
    println!("\n| sequence | FN | FP |\n|---|---|---|");
    for (s, (n, p)) in per_seq {
        println!("| {s} | {n} | {p} |");
    }
    Ok(())
}
