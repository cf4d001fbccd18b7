//! Detectors on other score scales, made from the PointRCNN detections: every
//! `<class>/NNNN.txt` of a comma-format folder (`frame,type,x1,y1,x2,y2,score,...`) copied
//! with its score column changed, with boxes dropped and moved (issue 10, item 3), or cut at a
//! score as a detector that thresholds its own output.

use std::path::Path;

/// A named change of a detector's score.
pub type Rescore = (&'static str, fn(f64) -> f64);

/// The score changes of item 3: (a) sigmoid probabilities, (b) an affine map, (c) a power of
/// the sigmoid.
pub fn transforms() -> [Rescore; 3] {
    fn sigmoid(s: f64) -> f64 {
        1.0 / (1.0 + (-s).exp())
    }
    [
        ("sigmoid", sigmoid),
        ("affine 3s+20", |s| 3.0 * s + 20.0),
        ("sigmoid^3", |s| sigmoid(s).powi(3)),
    ]
}

/// Copies the folder `src` (`<class>/NNNN.txt`) to `out`, each line passed through `line`
/// (`None` drops it). Returns the number of lines written.
pub fn copy_lines(src: &Path, out: &Path, mut line: impl FnMut(&str) -> Option<String>) -> usize {
    let mut n = 0;
    let mut classes: Vec<_> = std::fs::read_dir(src).unwrap().flatten().collect();
    classes.sort_by_key(|e| e.path());
    for class in classes {
        let dir = out.join(class.file_name());
        std::fs::create_dir_all(&dir).unwrap();
        let mut files: Vec<_> = std::fs::read_dir(class.path()).unwrap().flatten().collect();
        files.sort_by_key(|e| e.path());
        for f in files {
            let text = std::fs::read_to_string(f.path()).unwrap();
            let mut o = String::new();
            for l in text.lines().filter(|l| !l.trim().is_empty()) {
                if let Some(new) = line(l) {
                    o.push_str(&new);
                    o.push('\n');
                    n += 1;
                }
            }
            std::fs::write(dir.join(f.file_name()), o).unwrap();
        }
    }
    n
}

/// The folder with every score `s` replaced by `f(s)` (17 significant digits).
pub fn write_rescored(src: &Path, out: &Path, f: fn(f64) -> f64) -> usize {
    copy_lines(src, out, |l| {
        let mut p: Vec<String> = l.split(',').map(str::to_string).collect();
        let s: f64 = p[6].trim().parse().unwrap();
        p[6] = format!("{:.17e}", f(s));
        Some(p.join(","))
    })
}

/// The folder with 20 % of the boxes dropped at random and the ground-plane centre (camera x
/// and z) moved by Gaussian noise of 0.2 m RMS (σ = 0.2/√2 per axis); deterministic (`seed`).
pub fn write_degraded(src: &Path, out: &Path, seed: u64) -> usize {
    let mut state = seed | 1;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    copy_lines(src, out, |l| {
        if uniform() < 0.2 {
            return None;
        }
        let mut p: Vec<String> = l.split(',').map(str::to_string).collect();
        for k in [10, 12] {
            // Box–Muller.
            let g = (-2.0 * uniform().ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
            let v: f64 = p[k].trim().parse().unwrap();
            p[k] = format!("{:.4}", v + g * 0.2 / std::f64::consts::SQRT_2);
        }
        Some(p.join(","))
    })
}

/// The folder with each class's boxes scoring at most its `q`-quantile dropped (`q` in [0, 1)):
/// a detector that publishes only what passes its own threshold. Classes are told apart by
/// the type column.
pub fn write_thresholded(src: &Path, out: &Path, q: f64) -> usize {
    let fields = |l: &str| -> (String, f64) {
        let p: Vec<&str> = l.split(',').collect();
        (p[1].trim().to_string(), p[6].trim().parse().unwrap())
    };
    let mut by_type: std::collections::HashMap<String, Vec<f64>> = Default::default();
    copy_lines(src, &out.join("scan"), |l| {
        let (t, s) = fields(l);
        by_type.entry(t).or_default().push(s);
        None
    });
    std::fs::remove_dir_all(out.join("scan")).unwrap();
    let cut: std::collections::HashMap<String, f64> = by_type
        .into_iter()
        .map(|(t, mut v)| {
            v.sort_by(f64::total_cmp);
            let k = ((v.len() as f64 * q) as usize).min(v.len() - 1);
            (t, v[k])
        })
        .collect();
    copy_lines(src, out, |l| {
        let (t, s) = fields(l);
        (s > cut[&t]).then(|| l.to_string())
    })
}
