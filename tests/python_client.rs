//! The Python client package (clients/python) under pytest: its codec on the golden wire
//! messages of tests/fixtures/wire/, and its client against this build's `eagermot-tracker` on
//! loopback. Needs the venv `.ci/run` makes (`target/py-wire`, with pytest); skips without it,
//! fails without it when `CI` is set.

mod common;

use std::path::Path;

#[test]
fn the_python_package_passes_its_tests_against_the_tracker() {
    let Some(python) = common::python_venv() else {
        return;
    };
    let pkg = Path::new(env!("CARGO_MANIFEST_DIR")).join("clients/python");
    let out = std::process::Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"])
        .current_dir(&pkg)
        .env("EAGERMOT_TRACKER", env!("CARGO_BIN_EXE_eagermot-tracker"))
        .output()
        .expect("run pytest");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "pytest failed:\n{text}");
    // Every test ran: none skipped (the tracker test skips without EAGERMOT_TRACKER).
    assert!(
        text.contains(" passed") && !text.contains("skipped"),
        "{text}"
    );
}
