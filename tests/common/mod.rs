//! Shared helpers of the integration tests.
#![allow(dead_code)]

pub mod net;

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
