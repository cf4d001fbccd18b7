//! Parameter experiments on a KITTI split, in process: `cargo run --release --example tune --
//! SPLIT KEY=VALUE...` where each argument is a TOML override of config/kitti.toml, e.g.
//! `classes.pedestrian.seg_score=0.5`; several values `classes.car.max_age=2|3|4` make a grid.
//! Prints sAMOTA and MOTA (Protocol A) and HOTA (Protocol B) per class for each combination.

use eagermot::config::TrackerConfig;
use eagermot::eval::{Class, SequenceInput, evaluate_sequences, parse_eval_lines};
use eagermot::kitti::sequence::format_results;
use eagermot::kitti::{Sources, load_sequence, split, track_sequence};
use std::path::PathBuf;

fn set(doc: &mut toml::Table, key: &str, value: &str) {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = doc;
    for p in &parts[..parts.len() - 1] {
        t = t.get_mut(*p).and_then(|v| v.as_table_mut()).unwrap_or_else(|| panic!("no table {p}"));
    }
    let v: toml::Value = format!("x = {value}").parse::<toml::Table>().map(|mut t| t.remove("x").unwrap()).unwrap_or_else(|_| toml::Value::String(value.into()));
    t.insert(parts[parts.len() - 1].to_string(), v);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti");
    let seqs = split(&args[0]).unwrap();
    // The grid: every combination of the `|`-separated values.
    let mut combos: Vec<Vec<(String, String)>> = vec![vec![]];
    for a in &args[1..] {
        let (k, vs) = a.split_once('=').unwrap();
        let mut next = Vec::new();
        for c in &combos {
            for v in vs.split('|') {
                let mut c = c.clone();
                c.push((k.to_string(), v.to_string()));
                next.push(c);
            }
        }
        combos = next;
    }
    let gts: Vec<_> = seqs
        .iter()
        .map(|s| {
            let p = data.join("label_02").join(format!("{s}.txt"));
            parse_eval_lines(&std::fs::read_to_string(&p).unwrap(), &p).unwrap().0
        })
        .collect();
    for c in combos {
        let mut doc: toml::Table = include_str!("../config/kitti.toml").parse().unwrap();
        for (k, v) in &c {
            set(&mut doc, k, v);
        }
        let cfg = TrackerConfig::from_toml(&toml::to_string(&doc).unwrap()).unwrap();
        let mut src = Sources::kitti(&data);
        if !cfg.tracker.use_2d {
            src.det2d = None;
        }
        let names = cfg.class_names();
        let inputs: Vec<SequenceInput> = seqs
            .iter()
            .zip(&gts)
            .map(|(s, gt)| {
                let seq = load_sequence(&src, s, &cfg).unwrap();
                let r = track_sequence(&seq, &cfg);
                let text = format_results(&seq, &r, &names);
                let (lines, _) = parse_eval_lines(&text, std::path::Path::new(s)).unwrap();
                SequenceInput::new(s.clone(), s.clone(), gt.clone(), s.clone(), Some(lines))
            })
            .collect();
        let rep = evaluate_sequences(&inputs, &Class::ALL).unwrap();
        let mut line = c.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
        for cr in &rep.classes {
            if let Some(a) = &cr.kitti3d {
                line += &format!(" | {} {:.2}/{:.2}", cr.class, 100.0 * a.samota, 100.0 * a.mota);
            }
            if let Some(b) = &cr.kitti2d {
                line += &format!(" H{:.2}", 100.0 * b.hota);
            }
        }
        println!("{line}");
    }
}
