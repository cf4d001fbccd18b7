//! Shared helpers of the integration tests.
#![allow(dead_code)]

pub mod net;
pub mod scales;

use std::path::PathBuf;

/// `../shared/data/kitti` beside the project. Missing: `None` (the test skips), unless `CI` is
/// set, where a missing data folder is a failure.
pub fn kitti_data() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/kitti");
    if p.join("label_02").is_dir() {
        return Some(p);
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "CI is set but the KITTI data folder {} is missing",
            p.display()
        );
    }
    eprintln!("skipping: {} not found", p.display());
    None
}

/// The Python with eclipse-zenoh, cbor2 and pytest: `$EAGERMOT_PYTHON`, or the venv `.ci/run`
/// makes (`target/py-wire`). Missing: `None` (the test skips), unless `CI` is set.
pub fn python_venv() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("EAGERMOT_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/py-wire/bin/python");
    if venv.exists() {
        return Some(venv);
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "CI is set but {} is missing and EAGERMOT_PYTHON is unset: run .ci/run, which \
             makes the venv with eclipse-zenoh, cbor2 and pytest",
            venv.display()
        );
    }
    eprintln!(
        "skipping: no Python with eclipse-zenoh ({} missing, EAGERMOT_PYTHON unset; .ci/run makes it)",
        venv.display()
    );
    None
}

/// A fresh temporary folder under target/ for a test's outputs.
pub fn temp_dir(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join("test-out")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).expect("create test output folder");
    p
}

pub fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-4 || (a.is_nan() && b.is_nan())
}

/// Every metric of both protocols equal to 0.01 (percent), counts exactly.
pub fn assert_same(net: &eagermot::eval::Report, off: &eagermot::eval::Report) {
    for c in eagermot::eval::Class::ALL {
        let (n, o) = (net.class(c).unwrap(), off.class(c).unwrap());
        match (&n.kitti3d, &o.kitti3d) {
            (Some(n), Some(o)) => {
                for (name, x, y) in [
                    ("sAMOTA", n.samota, o.samota),
                    ("AMOTA", n.amota, o.amota),
                    ("AMOTP", n.amotp, o.amotp),
                    ("MOTA", n.mota, o.mota),
                    ("MOTP", n.motp, o.motp),
                    ("recall", n.recall, o.recall),
                    ("precision", n.precision, o.precision),
                ] {
                    assert!(close(x, y), "{c} {name}: network {x} vs offline {y}");
                }
                assert_eq!(
                    (n.ids, n.frag, n.fp, n.fn_),
                    (o.ids, o.frag, o.fp, o.fn_),
                    "{c} counts"
                );
            }
            (None, None) => {}
            _ => panic!("{c}: one run has no 3D result"),
        }
        if let (Some(n), Some(o)) = (&n.kitti2d, &o.kitti2d) {
            for (name, x, y) in [
                ("HOTA", n.hota, o.hota),
                ("DetA", n.deta, o.deta),
                ("AssA", n.assa, o.assa),
                ("MOTA", n.mota, o.mota),
                ("IDF1", n.idf1, o.idf1),
            ] {
                assert!(close(x, y), "{c} 2D {name}: network {x} vs offline {y}");
            }
            assert_eq!(n.idsw, o.idsw, "{c} IDSW");
        }
    }
}
