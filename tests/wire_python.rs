//! The Python worked example of docs/wire.md §7 runs as written against the README's tracker:
//! the doc's two ```python blocks, with only the endpoint's port (and the camera loop's length)
//! replaced, talk to an `eagermot-tracker` on loopback. Needs the venv `.ci/run` makes
//! (`target/py-wire`, or `$EAGERMOT_PYTHON`); skips without it, fails without it when `CI` is set.

mod common;

use common::net::*;
use eagermot::net::Keys;
use eagermot::net::monitor::query_status;
use eagermot::net::wire::Status;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The endpoint the doc's scripts connect to (the README's `EP`).
const DOC_ENDPOINT: &str = "127.0.0.1:7447";
/// The doc's camera loop, and the shorter one the test runs.
const DOC_LOOP: &str = "range(100)";
const SENT: u64 = 30;
/// Batches that may arrive before the calibration (counted as `unknown_camera`).
const MARGIN: u64 = 3;
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(60);

#[test]
fn python_example_runs_against_the_readme_tracker() {
    let Some(python) = python() else { return };
    let t0 = Instant::now();
    let blocks = python_blocks(&section7(&read_doc()));
    assert_eq!(
        blocks.len(),
        2,
        "docs/wire.md §7 should have two ```python blocks (camera, receiver)"
    );
    let port = free_port();
    let camera = replace_once(
        &with_port(&blocks[0], port),
        DOC_LOOP,
        &format!("range({SENT})"),
    );
    let receiver = with_port(&blocks[1], port);

    let dir = common::temp_dir("wire_python");
    let mut tracker = start_tracker(port, &dir.join("tracker.log"));

    let (code, _) = run_script(&python, &camera, &dir, "camera");
    assert_eq!(
        code,
        0,
        "the camera script failed: {}",
        log_of(&dir, "camera")
    );
    let st = status_after_camera(port);
    eprintln!("status after the camera: {st:?}");
    assert_camera_accepted(&st);

    let (code, out) = run_script(&python, &receiver, &dir, "receiver");
    eprintln!("receiver output:\n{out}");
    assert_eq!(
        code,
        0,
        "the receiver script failed: {}",
        log_of(&dir, "receiver")
    );
    assert!(
        !out.contains("query error"),
        "the window query failed: {out}"
    );
    assert!(
        frames_in_window(&out) >= 1,
        "the window query returned no frame: {out}"
    );

    tracker.kill();
    eprintln!("wire_python took {:.1} s", t0.elapsed().as_secs_f64());
}

/// `$EAGERMOT_PYTHON`, else the project's venv; `None` (skip) when neither exists, unless `CI`
/// is set, where a missing interpreter is a failure.
fn python() -> Option<PathBuf> {
    common::python_venv()
}

fn read_doc() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/wire.md");
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()))
}

/// The text of §7, from its heading to the next `## ` heading or the end.
fn section7(doc: &str) -> String {
    let start = doc
        .find("\n## 7. ")
        .expect("docs/wire.md has no \"## 7. \" heading");
    let rest = &doc[start + 1..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |i| i + 3);
    rest[..end].to_string()
}

/// The contents of every ```python fenced block, in order.
fn python_blocks(text: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        match (&mut current, line.trim_end()) {
            (None, "```python") => current = Some(String::new()),
            (Some(_), "```") => blocks.extend(current.take()),
            (Some(b), _) => {
                b.push_str(line);
                b.push('\n');
            }
            (None, _) => {}
        }
    }
    assert!(current.is_none(), "an unclosed ```python block in §7");
    blocks
}

/// The script with the doc's endpoint port replaced by `port`; panics when the doc's endpoint
/// is not in it.
fn with_port(script: &str, port: u16) -> String {
    assert!(
        script.contains(DOC_ENDPOINT),
        "a ```python block of docs/wire.md §7 no longer connects to {DOC_ENDPOINT} (the README's \
         tracker); update tests/wire_python.rs with the doc:\n{script}"
    );
    script.replace(DOC_ENDPOINT, &format!("127.0.0.1:{port}"))
}

/// `text` with its single occurrence of `from` replaced; panics unless it occurs exactly once.
fn replace_once(text: &str, from: &str, to: &str) -> String {
    assert_eq!(
        text.matches(from).count(),
        1,
        "expected {from:?} exactly once in the docs/wire.md §7 camera script; update \
         tests/wire_python.rs with the doc:\n{text}"
    );
    text.replacen(from, to, 1)
}

/// The README's tracker (`--no-multicast-scouting --listen EP --tracker-config
/// config/tracker.toml`, default prefix and site) on `port`, stopping by itself after 120 s.
fn start_tracker(port: u16, log: &Path) -> Proc {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/tracker.toml");
    let mut args = strings(&["--no-multicast-scouting", "--listen"]);
    args.push(endpoint(port));
    args.push("--tracker-config".into());
    args.push(config.display().to_string());
    args.extend(strings(&["--run-for-s", "120"]));
    let p = Proc::spawn(TRACKER, &args, log);
    wait_listening(port);
    p
}

/// Writes `script` to `dir/<name>.py` and runs it (stderr to `dir/<name>.log`), killed after
/// [`SCRIPT_TIMEOUT`]; returns its exit code and stdout.
fn run_script(python: &Path, script: &str, dir: &Path, name: &str) -> (i32, String) {
    let file = dir.join(format!("{name}.py"));
    std::fs::write(&file, script).expect("write the script");
    let p = Proc::spawn(
        &python.display().to_string(),
        &[file.display().to_string()],
        &dir.join(format!("{name}.log")),
    );
    p.wait(SCRIPT_TIMEOUT)
}

fn log_of(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{name}.log"))).unwrap_or_default()
}

/// The tracker's status once it shows the camera's batches (the status is refreshed every
/// 200 ms), or the last one after 10 s.
fn status_after_camera(port: u16) -> Status {
    let rt = runtime();
    rt.block_on(async {
        let s = session("site", port).await;
        let keys = Keys::new("eagermot", "site");
        let t0 = Instant::now();
        loop {
            let st = ztimeout!(query_status(&s, &keys, Duration::from_secs(2))).expect("status");
            let st = st.into_iter().next().expect("a status reply");
            let batches = front(&st).map_or(0, |c| c.batches);
            if batches >= SENT - MARGIN || t0.elapsed() > Duration::from_secs(10) {
                ztimeout!(s.close()).expect("close");
                return st;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    })
}

fn front(st: &Status) -> Option<&eagermot::net::wire::CameraStatus> {
    st.cameras.iter().find(|c| c.sensor == "front")
}

/// Camera `front` calibrated, its batches accepted and none dropped; only batches sent before
/// the calibration arrived rejected.
fn assert_camera_accepted(st: &Status) {
    let cam = front(st).expect("camera front calibrated (in the status)");
    assert!(
        cam.batches >= SENT - MARGIN,
        "{} of {SENT} batches accepted",
        cam.batches
    );
    assert!(
        cam.dropped.is_empty(),
        "front's batches dropped: {:?}",
        cam.dropped
    );
    let early = st.rejected.get("unknown_camera").copied().unwrap_or(0);
    assert!(early <= MARGIN, "{early} batches before the calibration");
    assert!(
        st.rejected.keys().all(|k| k == "unknown_camera"),
        "rejected inputs: {:?}",
        st.rejected
    );
}

/// N of the receiver's closing line "N frames in the window".
fn frames_in_window(out: &str) -> usize {
    out.lines()
        .find_map(|l| l.strip_suffix(" frames in the window"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no \"N frames in the window\" line: {out}"))
}
