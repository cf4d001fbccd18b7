//! Whole-split checks of the evaluators on the real KITTI val ground truth
//! (`docs/evaluation.md` §C.3): a perfect copy of the ground truth and a deterministic
//! degraded tracker, under both protocols, to the last printed digit.
//!
//! The data is expected at `../shared/data/kitti` relative to the crate root. Without it the
//! tests are skipped with a message, unless `CI` is set, then they fail.

#[path = "common/degraded.rs"]
mod degraded;

use degraded::{GtBox, degraded_lines};
use eagermot::dataset::kitti::split;
use eagermot::eval::{Class, Report, evaluate_kitti};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn data_dir() -> Option<PathBuf> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti");
    if d.join("label_02").is_dir() {
        return Some(d);
    }
    if std::env::var_os("CI").is_some() {
        panic!("KITTI data missing at {} (CI is set)", d.display());
    }
    eprintln!("skipping: KITTI data missing at {}", d.display());
    None
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eagermot_eval_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn num(s: &str) -> f64 {
    s.parse().unwrap()
}

fn int(s: &str) -> i64 {
    num(s) as i64
}

fn is_target(kind: &str) -> bool {
    matches!(kind, "Car" | "Pedestrian" | "Cyclist")
}

/// Writes one result file per val sequence; `make` maps the fields of a GT line to the
/// (frame, line) pairs to emit. Lines are sorted by frame, keeping generation order.
fn write_results(data: &Path, out: &Path, make: impl Fn(&[&str]) -> Vec<String>) {
    for seq in split("val").unwrap() {
        let text =
            std::fs::read_to_string(data.join("label_02").join(format!("{seq}.txt"))).unwrap();
        let mut lines: Vec<(i64, String)> = Vec::new();
        for line in text.lines() {
            let f: Vec<&str> = line.split(' ').collect();
            if f.len() < 17 || !is_target(f[2]) {
                continue;
            }
            let frame = int(f[0]);
            lines.extend(make(&f).into_iter().map(|l| (frame, l)));
        }
        lines.sort_by_key(|(fr, _)| *fr);
        let mut s = String::new();
        for (_, l) in lines {
            s.push_str(&l);
            s.push('\n');
        }
        std::fs::write(out.join(format!("{seq}.txt")), s).unwrap();
    }
}

fn perfect_line(f: &[&str]) -> Vec<String> {
    let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
    g[13] = format!("{:.6}", num(f[13]) + 0.01);
    g[15] = format!("{:.6}", num(f[15]) + 0.013);
    g.truncate(17);
    g.push("1.0".into());
    vec![g.join(" ")]
}

fn degraded_of(f: &[&str]) -> Vec<String> {
    degraded_lines(&GtBox::parse(f).unwrap())
}

/// Collects mismatches so that one run shows all of them.
#[derive(Default)]
struct Check(String);

impl Check {
    /// `want` as printed: the value must print the same with as many decimals.
    fn f(&mut self, what: &str, got: f64, want: &str) {
        let dec = want.split('.').nth(1).map_or(0, str::len);
        let g = format!("{got:.dec$}");
        if g != want {
            let _ = writeln!(self.0, "{what}: got {g} ({got}), want {want}");
        }
    }
    fn u(&mut self, what: &str, got: u64, want: u64) {
        if got != want {
            let _ = writeln!(self.0, "{what}: got {got}, want {want}");
        }
    }
    fn done(self) {
        assert!(self.0.is_empty(), "mismatches:\n{}", self.0);
    }
}

fn run(data: &Path, results: &Path) -> Report {
    let seqs = split("val").unwrap();
    let t = std::time::Instant::now();
    let r = evaluate_kitti(data, results, &seqs, &Class::ALL).unwrap();
    eprintln!("evaluated in {:.2?}\n{}", t.elapsed(), r.table());
    assert!(r.missing_results.is_empty());
    assert_eq!(r.skipped_unknown_type_lines, 0);
    r
}

#[test]
fn val_frame_counts() {
    let Some(data) = data_dir() else { return };
    let want = [447, 270, 390, 294, 78, 340, 106, 376, 209, 339, 1059];
    for (seq, n) in split("val").unwrap().iter().zip(want) {
        let p = data.join("label_02").join(format!("{seq}.txt"));
        let text = std::fs::read_to_string(&p).unwrap();
        let (lines, _) = eagermot::eval::parse_eval_lines(&text, &p).unwrap();
        assert_eq!(eagermot::eval::frames_from_gt(&lines), n, "{seq}");
    }
    // The train sequences derive theirs the same way; they must all be non-empty.
    for seq in split("train").unwrap() {
        let p = data.join("label_02").join(format!("{seq}.txt"));
        let text = std::fs::read_to_string(&p).unwrap();
        let (lines, _) = eagermot::eval::parse_eval_lines(&text, &p).unwrap();
        assert!(eagermot::eval::frames_from_gt(&lines) > 0, "{seq}");
    }
}

#[test]
fn val_perfect_copy() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("perfect");
    write_results(&data, &dir, perfect_line);
    let r = run(&data, &dir);
    let mut c = Check::default();
    for (class, motp, tp, itp, ifn, n_gt) in [
        (Class::Car, "0.9810", 9550, 1171, 1300, 8379),
        (Class::Pedestrian, "0.9467", 10124, 337, 0, 9787),
        (Class::Cyclist, "0.9619", 1409, 61, 0, 1348),
    ] {
        let a = r.class(class).unwrap().kitti3d.as_ref().unwrap();
        let n = class.name();
        for (what, v) in [("sAMOTA", a.samota), ("AMOTA", a.amota), ("MOTA", a.mota)] {
            c.f(&format!("{n} A {what}"), v, "1.0000");
        }
        c.f(&format!("{n} A AMOTP"), a.amotp, motp);
        c.f(&format!("{n} A MOTP"), a.motp, motp);
        c.u(&format!("{n} A FP"), a.fp, 0);
        c.u(&format!("{n} A FN"), a.fn_, 0);
        c.u(&format!("{n} A IDS"), a.ids, 0);
        c.u(&format!("{n} A FRAG"), a.frag, 0);
        c.u(&format!("{n} A TP"), a.tp, tp);
        c.u(&format!("{n} A ignored TP"), a.ignored_tp, itp);
        c.u(&format!("{n} A ignored FN"), a.ignored_fn, ifn);
        c.u(&format!("{n} A n_gt"), a.n_gt, n_gt);
    }
    for (class, frag, mt, kept) in [
        (Class::Car, 4, 185, 8379),
        (Class::Pedestrian, 4, 142, 9787),
    ] {
        let b = r.class(class).unwrap().kitti2d.as_ref().unwrap();
        let n = class.name();
        c.f(&format!("{n} B HOTA"), b.hota, "1.0000");
        c.f(&format!("{n} B MOTA"), b.mota, "1.0000");
        c.f(&format!("{n} B IDF1"), b.idf1, "1.0000");
        c.u(&format!("{n} B Frag"), b.frag, frag);
        c.u(&format!("{n} B MT"), b.mt, mt);
        c.u(&format!("{n} B TP+FN"), b.clr_tp + b.clr_fn, kept);
    }
    c.done();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn val_degraded_tracker() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("degraded");
    write_results(&data, &dir, degraded_of);
    let r = run(&data, &dir);
    let mut c = Check::default();
    #[allow(clippy::type_complexity)]
    // The last number: sAMOTA without the score drift (evaluation.md §C.3).
    let rows: [(Class, [&str; 6], [u64; 6]); 3] = [
        (
            Class::Car,
            ["0.8609", "0.3901", "0.7157", "0.8426", "0.8181", "0.8654"],
            [29, 1162, 102, 1188, 8190, 999],
        ),
        (
            Class::Pedestrian,
            ["0.8495", "0.3861", "0.4982", "0.8421", "0.5613", "0.8721"],
            [14, 1347, 0, 1531, 8535, 279],
        ),
        (
            Class::Cyclist,
            ["0.7422", "0.3733", "0.6080", "0.8383", "0.6717", "0.8742"],
            [3, 181, 0, 215, 1187, 54],
        ),
    ];
    for (class, f, u) in rows {
        let a = r.class(class).unwrap().kitti3d.as_ref().unwrap();
        let n = class.name();
        c.f(&format!("{n} A sAMOTA"), a.samota, f[0]);
        c.f(&format!("{n} A AMOTA"), a.amota, f[1]);
        c.f(&format!("{n} A AMOTP"), a.amotp, f[2]);
        c.f(&format!("{n} A MOTA"), a.mota, f[3]);
        c.f(&format!("{n} A MOTP"), a.motp, f[4]);
        c.f(
            &format!("{n} A sAMOTA without drift"),
            a.samota_without_drift,
            f[5],
        );
        c.u(&format!("{n} A IDS"), a.ids, u[0]);
        c.u(&format!("{n} A FRAG"), a.frag, u[1]);
        c.u(&format!("{n} A FP"), a.fp, u[2]);
        c.u(&format!("{n} A FN"), a.fn_, u[3]);
        c.u(&format!("{n} A TP"), a.tp, u[4]);
        c.u(&format!("{n} A ignored TP"), a.ignored_tp, u[5]);
        c.u(&format!("{n} A sweep points"), a.n_sweep_points as u64, 35);
    }
    #[allow(clippy::type_complexity)]
    let rows: [(Class, [&str; 7], [u64; 11], &str); 2] = [
        (
            Class::Car,
            [
                "0.6998", "0.7131", "0.6912", "0.9073", "0.7649", "0.7695", "0.89995",
            ],
            [42, 992, 178, 6, 1, 7195, 1184, 705, 6377, 2002, 1523],
            "0.7835",
        ),
        (
            Class::Pedestrian,
            [
                "0.6599", "0.6624", "0.6615", "0.8624", "0.7761", "0.7712", "0.8445",
            ],
            [44, 1314, 139, 3, 0, 8377, 1410, 785, 7620, 2167, 1542],
            "0.8043",
        ),
    ];
    for (class, f, u, idf1) in rows {
        let b = r.class(class).unwrap().kitti2d.as_ref().unwrap();
        let n = class.name();
        c.f(&format!("{n} B HOTA"), b.hota, f[0]);
        c.f(&format!("{n} B DetA"), b.deta, f[1]);
        c.f(&format!("{n} B AssA"), b.assa, f[2]);
        c.f(&format!("{n} B LocA"), b.loca, f[3]);
        c.f(&format!("{n} B HOTA(0)"), b.hota0, f[4]);
        c.f(&format!("{n} B MOTA"), b.mota, f[5]);
        c.f(&format!("{n} B MOTP"), b.motp, f[6]);
        c.f(&format!("{n} B IDF1"), b.idf1, idf1);
        let got = [
            b.idsw, b.frag, b.mt, b.pt, b.ml, b.clr_tp, b.clr_fn, b.clr_fp, b.idtp, b.idfn, b.idfp,
        ];
        let names = [
            "IDSW", "Frag", "MT", "PT", "ML", "TP", "FN", "FP", "IDTP", "IDFN", "IDFP",
        ];
        for i in 0..11 {
            c.u(&format!("{n} B {}", names[i]), got[i], u[i]);
        }
    }
    c.done();
    let _ = std::fs::remove_dir_all(&dir);
}
