//! The fuzzer's short run (the long one is `eagermot fuzz --inputs 10000000`, README): every
//! decoder of untrusted input gets 3 000 mutated real inputs without a panic, a hang (10 s) or
//! memory over 1 GiB, and the mutations reach both sides of every decoder (some inputs
//! accepted, some rejected) — a fuzzer whose inputs all fail at the first byte tests nothing.

mod common;

use common::net::EAGERMOT;
use std::process::Command;

const TARGETS: [&str; 13] = [
    "wire-boxes3d",
    "wire-boxes2d",
    "wire-calib",
    "wire-tracks",
    "wire-history",
    "wire-status",
    "nuscenes-det3d",
    "nuscenes-det2d",
    "nuscenes-annotations",
    "config-tracker",
    "config-rig",
    "config-sim",
    "query",
];
const KITTI_TARGETS: [&str; 5] = [
    "kitti-det3d",
    "kitti-det2d",
    "kitti-labels",
    "kitti-calib",
    "kitti-oxts",
];

#[test]
fn every_decoder_survives_mutated_real_inputs() {
    let out = common::temp_dir("fuzz");
    let mut cmd = Command::new(EAGERMOT);
    // The hang bound is generous here: the suite shares the machine with other tests.
    cmd.args(["fuzz", "--inputs", "3000", "--hang-ms", "10000", "--out"])
        .arg(&out);
    let kitti = common::kitti_data();
    if let Some(k) = &kitti {
        cmd.arg("--kitti").arg(k);
    }
    let o = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    let mut want: Vec<&str> = TARGETS.to_vec();
    if kitti.is_some() {
        want.extend(KITTI_TARGETS);
    }
    for t in want {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {t} |")))
            .unwrap_or_else(|| panic!("no row for {t}: {stdout}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let n = |k: usize| -> u64 { cells[k].parse().unwrap() };
        assert_eq!(n(2), 3000, "{row}");
        assert!(n(3) > 0 && n(4) > 0, "accepted and rejected: {row}");
        assert_eq!(
            (n(5), n(6), n(7)),
            (0, 0, 0),
            "panics, hangs, over memory: {row}"
        );
    }
}

#[test]
fn an_unknown_target_is_refused_by_name() {
    let o = Command::new(EAGERMOT)
        .args([
            "fuzz",
            "--inputs",
            "1",
            "--targets",
            "wire-nothing",
            "--out",
        ])
        .arg(common::temp_dir("fuzz-unknown"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("wire-nothing") && err.contains("wire-boxes3d"),
        "{err}"
    );
}

/// The bounds take effect: with a 0 ms hang bound every input is a hang, kept as a finding;
/// with a 1 MiB memory bound the first input is over it, kept as a finding; `--targets`
/// runs only the one named.
#[test]
fn the_hang_and_memory_bounds_take_effect() {
    let run = |extra: &[&str], dir: &str| {
        let out = common::temp_dir(dir);
        let o = Command::new(EAGERMOT)
            .args(["fuzz", "--inputs", "50", "--targets", "query", "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        (o.status.success(), text, out)
    };
    let (ok, text, _) = run(&[], "fuzz-bounds-none");
    assert!(ok, "{text}");
    assert_eq!(text.matches("| query |").count(), 1, "{text}");
    assert!(!text.contains("| wire-"), "only the named target: {text}");
    let (ok, text, out) = run(&["--hang-ms", "0"], "fuzz-bounds-hang");
    assert!(!ok && text.contains("finding"), "{text}");
    assert!(out.join("query-hang-1.bin").exists(), "{text}");
    let (ok, text, out) = run(&["--max-rss-mib", "1"], "fuzz-bounds-rss");
    assert!(!ok && text.contains("finding"), "{text}");
    assert!(out.join("query-memory-1.bin").exists(), "{text}");
}
