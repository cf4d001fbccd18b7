//! The live web monitor in a real browser (issue 16): `eagermot demo --lockstep --web` serves
//! the page; headless Chromium (Debian's package, which `.ci/run` installs) opens it, driven over
//! the DevTools protocol. The page must show the frames and tracks the monitor received, draw
//! each track's box where the track is (a pixel check of a screenshot), and scrub the tracker's
//! history when paused. The screenshot is kept as `target/test-out/web-browser-*/web-monitor.png`.

mod common;

use base64::Engine as _;
use common::net::*;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Frames of the bundled KITTI sequence.
const FRAMES: u64 = 106;

/// Chromium: `$EAGERMOT_CHROMIUM`, or `chromium` on the PATH. Missing: `None` (the test skips),
/// unless `CI` is set.
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("EAGERMOT_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("chromium"))
            .find(|p| p.is_file())
    });
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but chromium is not on the PATH (.ci/run installs Debian's package)"
        );
        eprintln!("skipping: no chromium on the PATH and EAGERMOT_CHROMIUM unset");
    }
    found
}

/// One HTTP/1.1 GET on loopback; the body.
fn http_get(addr: &str, path: &str) -> String {
    let mut s = TcpStream::connect(addr).expect("connect to the web monitor");
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .expect("request");
    let mut resp = String::new();
    s.read_to_string(&mut resp).expect("response");
    let (head, body) = resp.split_once("\r\n\r\n").expect("an HTTP response");
    assert!(head.starts_with("HTTP/1.1 200"), "GET {path}: {head}");
    body.to_string()
}

fn get_json(addr: &str, path: &str) -> Value {
    serde_json::from_str(&http_get(addr, path)).expect("JSON")
}

/// Lines of a child's pipe, sent as they come.
fn lines_of(pipe: impl Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits for a line containing `needle`; panics after `timeout`.
fn wait_line(rx: &mpsc::Receiver<String>, needle: &str, timeout: Duration) -> String {
    let t0 = Instant::now();
    loop {
        let left = timeout.saturating_sub(t0.elapsed());
        match rx.recv_timeout(left) {
            Ok(l) if l.contains(needle) => return l,
            Ok(_) => {}
            Err(e) => panic!("no line with {needle:?} within {timeout:?}: {e}"),
        }
    }
}

/// The `host:port` of the line `web monitor: http://host:port/` a node prints at start.
fn web_address(stdout: &mpsc::Receiver<String>) -> String {
    let line = wait_line(stdout, "web monitor: http://", Duration::from_secs(60));
    line.split("http://")
        .nth(1)
        .and_then(|s| s.split('/').next())
        .expect("the web monitor's address")
        .to_string()
}

/// A page of a headless Chromium, driven over the DevTools protocol.
struct Browser {
    child: std::process::Child,
    ws: tungstenite::WebSocket<TcpStream>,
    session: String,
    next_id: u64,
}

impl Browser {
    fn open(chromium: &Path, profile: &Path, url: &str) -> Browser {
        let mut child = Command::new(chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--hide-scrollbars",
                "--force-device-scale-factor=1",
                "--window-size=1280,800",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {}: {e}", chromium.display()));
        let stderr = lines_of(child.stderr.take().expect("stderr"));
        let line = wait_line(&stderr, "DevTools listening on ", Duration::from_secs(60));
        let ws_url = line
            .split("DevTools listening on ")
            .nth(1)
            .expect("the DevTools address")
            .trim()
            .to_string();
        // Keep draining its stderr so that it never blocks on a full pipe.
        std::thread::spawn(move || for _ in stderr.iter() {});
        let host = ws_url
            .trim_start_matches("ws://")
            .split('/')
            .next()
            .expect("host:port")
            .to_string();
        let stream = TcpStream::connect(&host).expect("connect to DevTools");
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .expect("timeout");
        let (ws, _) = tungstenite::client::client(ws_url.as_str(), stream).expect("handshake");
        let mut b = Browser {
            child,
            ws,
            session: String::new(),
            next_id: 1,
        };
        let target = b.call(
            "Target.createTarget",
            json!({ "url": "about:blank" }),
            false,
        );
        let id = target["targetId"].as_str().expect("targetId").to_string();
        let attached = b.call(
            "Target.attachToTarget",
            json!({ "targetId": id, "flatten": true }),
            false,
        );
        b.session = attached["sessionId"]
            .as_str()
            .expect("sessionId")
            .to_string();
        // The viewport is the screenshot: 1280×800 CSS pixels, one device pixel each.
        b.call(
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": 1280, "height": 800, "deviceScaleFactor": 1, "mobile": false }),
            true,
        );
        b.call("Page.navigate", json!({ "url": url }), true);
        b
    }

    /// Sends a command (to the page's session, or to the browser) and returns its result.
    fn call(&mut self, method: &str, params: Value, page: bool) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if page {
            msg["sessionId"] = json!(self.session);
        }
        self.ws
            .send(tungstenite::Message::text(msg.to_string()))
            .expect("send");
        loop {
            let m = self.ws.read().expect("a DevTools message");
            let Ok(text) = m.to_text() else { continue };
            let v: Value = serde_json::from_str(text).expect("DevTools JSON");
            if v["id"].as_u64() == Some(id) {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
        }
    }

    /// Evaluates a JavaScript expression in the page; its value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
            true,
        );
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    }

    fn text(&mut self, id: &str) -> String {
        // `null` while the page is still loading.
        self.eval(&format!(
            "(document.getElementById('{id}') || {{}}).textContent || ''"
        ))
        .as_str()
        .unwrap_or_default()
        .to_string()
    }

    /// Waits until the element `id` reads a text containing `want` ([`Browser::wait_exact`]:
    /// reads `want`).
    fn wait_text(&mut self, id: &str, want: &str, timeout: Duration) {
        self.wait_for(id, want, false, timeout)
    }

    fn wait_exact(&mut self, id: &str, want: &str, timeout: Duration) {
        self.wait_for(id, want, true, timeout)
    }

    fn wait_for(&mut self, id: &str, want: &str, whole: bool, timeout: Duration) {
        let t0 = Instant::now();
        let mut got = String::new();
        while t0.elapsed() < timeout {
            got = self.text(id);
            if (whole && got == want) || (!whole && got.contains(want)) {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("#{id} reads {got:?}, not {want:?}, after {timeout:?}");
    }

    fn screenshot(&mut self) -> Vec<u8> {
        let r = self.call("Page.captureScreenshot", json!({ "format": "png" }), true);
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().expect("screenshot data"))
            .expect("base64")
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An RGB image decoded from PNG.
struct Image {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

impl Image {
    fn decode(png_bytes: &[u8]) -> Image {
        let mut dec = png::Decoder::new(std::io::Cursor::new(png_bytes));
        dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = dec.read_info().expect("PNG header");
        let mut buf = vec![0; reader.output_buffer_size().expect("size")];
        let info = reader.next_frame(&mut buf).expect("PNG frame");
        let ch = info.color_type.samples();
        let rgb = buf[..info.buffer_size()]
            .chunks(ch)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Image {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
        }
    }

    fn at(&self, x: i64, y: i64) -> Option<[u8; 3]> {
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| self.rgb[y as usize * self.width + x as usize])
    }
}

fn near(a: [u8; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(&x, y)| (x as f64 - y).abs() <= tol)
}

/// The numbers of a JSON array.
fn numbers(v: &Value) -> Vec<f64> {
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    a.iter().filter_map(Value::as_f64).collect()
}

fn rgb_of(v: &Value) -> [f64; 3] {
    let c = numbers(v);
    [c[0], c[1], c[2]]
}

/// A track as the page placed it: centre and outer radius on the page (CSS px = screenshot px),
/// its box's fill and outline colours.
struct Placed {
    x: f64,
    y: f64,
    radius: f64,
    fill: [f64; 3],
    outline: [f64; 3],
}

fn placed_tracks(b: &mut Browser) -> Vec<Placed> {
    let v = b.eval(
        "(() => { const e = window.eagermot; const bg = [21, 24, 28]; \
           return e.ui.shown.tracks.map(t => { const c = e.toPage(t.x, t.y); \
             const r = e.toPage(t.x + Math.hypot(t.l, t.w) / 2, t.y); \
             return [c[0], c[1], Math.hypot(r[0] - c[0], r[1] - c[1]), e.colour(t.class)]; }); })()",
    );
    let alpha = b
        .eval("window.eagermot.FILL_ALPHA")
        .as_f64()
        .expect("alpha");
    let bg = [21.0, 24.0, 28.0];
    v.as_array()
        .expect("tracks")
        .iter()
        .map(|t| {
            let outline = rgb_of(&t[3]);
            let mut fill = [0.0; 3];
            for k in 0..3 {
                fill[k] = bg[k] * (1.0 - alpha) + outline[k] * alpha;
            }
            Placed {
                x: t[0].as_f64().expect("x"),
                y: t[1].as_f64().expect("y"),
                radius: t[2].as_f64().expect("radius"),
                fill,
                outline,
            }
        })
        .collect()
}

/// Of the tracks, those whose box colour (fill or outline) is drawn within 2 px of the centre.
fn drawn_at_centre(img: &Image, tracks: &[Placed]) -> usize {
    tracks
        .iter()
        .filter(|t| {
            (-2..=2).any(|dy| {
                (-2..=2).any(|dx| {
                    img.at(t.x.round() as i64 + dx, t.y.round() as i64 + dy)
                        .is_some_and(|p| near(p, t.fill, 10.0) || near(p, t.outline, 10.0))
                })
            })
        })
        .count()
}

/// Pixels of the canvas area (left of the side panel, below the header) that have some track's
/// fill colour: (inside some track's circle, outside every circle).
fn fill_pixels(img: &Image, tracks: &[Placed], canvas: [f64; 4]) -> (usize, usize) {
    let (mut inside, mut outside) = (0, 0);
    let [left, top, right, bottom] = canvas;
    for y in top as i64..bottom as i64 {
        for x in left as i64..right as i64 {
            let Some(p) = img.at(x, y) else { continue };
            if !tracks.iter().any(|t| near(p, t.fill, 6.0)) {
                continue;
            }
            let (fx, fy) = (x as f64, y as f64);
            if tracks
                .iter()
                .any(|t| (fx - t.x).hypot(fy - t.y) <= t.radius + 3.0)
            {
                inside += 1;
            } else {
                outside += 1;
            }
        }
    }
    (inside, outside)
}

#[test]
fn the_web_monitor_shows_the_demo_tracks_where_they_are() {
    let Some(chromium) = chromium() else { return };
    let out = common::temp_dir("web-browser");
    let mut demo = Proc::spawn(
        EAGERMOT,
        &strings(&[
            "demo",
            "--lockstep",
            "--web",
            "127.0.0.1:0",
            "--web-hold-s",
            "300",
        ]),
        &out.join("demo.log"),
    );
    let stdout = lines_of(demo.child.stdout.take().expect("stdout"));
    let addr = web_address(&stdout);
    // The replay is over (and the report printed) when it says it keeps serving.
    wait_line(&stdout, "serves for", Duration::from_secs(180));

    let snap = get_json(&addr, "/api/snapshot");
    let site = &snap["sites"][0];
    assert_eq!(site["site"], "demo", "{snap}");
    assert_eq!(site["frames_received"].as_u64(), Some(FRAMES), "{snap}");
    let latest = &site["latest"];
    let n_tracks = latest["tracks"].as_array().expect("tracks").len();
    assert!(n_tracks >= 5, "{latest}");

    let mut b = Browser::open(&chromium, &out.join("chromium"), &format!("http://{addr}/"));
    let wait = Duration::from_secs(30);
    b.wait_exact("frames-received", &FRAMES.to_string(), wait);
    b.wait_exact("site-step", &latest["step"].to_string(), wait);
    assert_eq!(b.text("tracks-shown"), n_tracks.to_string());
    // The status arrives once a second; the camera's fields of view with the calibrations.
    b.wait_text("status", "image_02", wait);
    let fov = b.eval("JSON.stringify(window.eagermot.sites.get('demo').cameras)");
    assert!(
        fov.as_str()
            .is_some_and(|s| s.contains("\"sensor\":\"image_02\"")),
        "the camera's field of view: {fov}"
    );

    let tracks = placed_tracks(&mut b);
    assert_eq!(tracks.len(), n_tracks);
    let canvas = b.eval(
        "(() => { const r = document.getElementById('bev').getBoundingClientRect(); \
           return [r.left, r.top, r.right, r.bottom]; })()",
    );
    let canvas = numbers(&canvas);
    // Only tracks inside the canvas can be checked; the demo's last frame has them all within
    // the default 60 m.
    let visible: Vec<Placed> = tracks
        .into_iter()
        .filter(|t| {
            t.x > canvas[0] + 5.0
                && t.x < canvas[2] - 5.0
                && t.y > canvas[1] + 5.0
                && t.y < canvas[3] - 5.0
        })
        .collect();
    assert!(visible.len() >= n_tracks - 1, "{} visible", visible.len());
    let png_bytes = b.screenshot();
    std::fs::write(out.join("web-monitor.png"), &png_bytes).expect("keep the screenshot");
    let img = Image::decode(&png_bytes);
    assert_eq!((img.width, img.height), (1280, 800));
    let at_centre = drawn_at_centre(&img, &visible);
    assert!(
        at_centre * 10 >= visible.len() * 9,
        "{at_centre} of {} tracks drawn at their centres (screenshot {})",
        visible.len(),
        out.join("web-monitor.png").display()
    );
    let (inside, outside) =
        fill_pixels(&img, &visible, [canvas[0], canvas[1], canvas[2], canvas[3]]);
    assert!(
        inside > 20 * visible.len() && outside * 20 <= inside,
        "box fill pixels: {inside} at tracks, {outside} elsewhere"
    );

    // Paused, the page scrubs over the tracker's history (the demo's 106 frames).
    let history = get_json(&addr, "/api/history?site=demo");
    assert_eq!(history["source"], "tracker");
    let frames = history["frames"].as_array().expect("frames");
    assert_eq!(frames.len() as u64, FRAMES);
    b.eval("document.getElementById('pause').click()");
    b.wait_text("history-info", "of 106 (tracker history)", wait);
    b.eval(
        "(() => { const s = document.getElementById('scrub'); s.value = '10'; \
           s.dispatchEvent(new Event('input')); })()",
    );
    b.wait_exact("site-step", &frames[10]["step"].to_string(), wait);
    assert_eq!(
        b.text("tracks-shown"),
        frames[10]["tracks"]
            .as_array()
            .expect("tracks")
            .len()
            .to_string()
    );
    drop(b);
    // Ctrl-C ends the demo's serving; it cleans up and exits by itself.
    let pid = demo.child.id().to_string();
    let sent = Command::new("kill").args(["-INT", &pid]).status();
    assert!(sent.is_ok_and(|s| s.success()), "kill -INT {pid}");
    let t0 = Instant::now();
    let status = loop {
        if let Ok(Some(s)) = demo.child.try_wait() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the demo did not stop after Ctrl-C"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "the demo exited with {status}");
}

/// A synthetic track frame of `site` with `n` tracks on a 3 m grid ahead of the ego; ids from
/// 2⁶⁰ (beyond what a JavaScript number holds exactly).
fn grid_frame(site: &str, step: u64, n: usize) -> eagermot::net::wire::TrackFrame {
    let tracks = (0..n)
        .map(|k| eagermot::net::wire::TrackMsg {
            id: (1u64 << 60) + k as u64,
            size: [2.0, 1.0, 1.5],
            velocity: [1.0, 0.0, 0.0],
            ..track_msg(
                0,
                ["car", "pedestrian", "cyclist"][k % 3],
                [
                    5.0 + 3.0 * (k / 40) as f64 + 0.1 * step as f64,
                    -58.5 + 3.0 * (k % 40) as f64,
                    0.0,
                ],
            )
        })
        .collect();
    track_frame(site, step, 1_000_000_000 + step * 100_000_000, tracks)
}

#[test]
fn a_fleet_monitor_keeps_up_with_a_thousand_tracks_at_10_hz() {
    const STEPS: u64 = 50;
    const N: usize = 1000;
    let Some(chromium) = chromium() else { return };
    let out = common::temp_dir("web-fleet");
    let port = free_port();
    let mut args = zenoh_flags("*", Some(port), &[]);
    args.extend(strings(&[
        "--web",
        "127.0.0.1:0",
        "--quiet",
        "--duration-s",
        "300",
    ]));
    let mut monitor = Proc::spawn(MONITOR, &args, &out.join("monitor.log"));
    let stdout = lines_of(monitor.child.stdout.take().expect("stdout"));
    let addr = web_address(&stdout);
    let mut b = Browser::open(&chromium, &out.join("chromium"), &format!("http://{addr}/"));
    let wait = Duration::from_secs(30);
    b.wait_exact("connection", "live", wait);

    // Two sites at 10 Hz: "a" with a thousand tracks, "b" with three.
    let rt = runtime();
    rt.block_on(async {
        let s = session("fleet-test", port).await;
        let keys = |site: &str| eagermot::net::Keys::new("eagermot", site);
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        for step in 0..STEPS {
            tick.tick().await;
            if step == STEPS / 2 {
                // A frame that does not decode is counted, and changes nothing else.
                let garbage = s
                    .put(keys("a").tracks(), vec![0xff_u8, 0x00, 0x13])
                    .congestion_control(zenoh::qos::CongestionControl::Block);
                ztimeout!(garbage).expect("put");
            }
            for (site, n) in [("a", N), ("b", 3)] {
                let bytes = eagermot::net::wire::encode(&grid_frame(site, step, n));
                // Blocking, not dropping, when the link is congested: every frame arrives.
                let put = s
                    .put(keys(site).tracks(), bytes)
                    .congestion_control(zenoh::qos::CongestionControl::Block);
                ztimeout!(put).expect("put");
            }
        }
        let _ = s.close().await;
    });

    b.wait_exact("frames-received", &STEPS.to_string(), wait);
    b.wait_exact("site-step", &(STEPS - 1).to_string(), wait);
    assert_eq!(b.text("tracks-shown"), N.to_string());
    let first_id = b.eval("window.eagermot.ui.shown.tracks[0].id");
    assert_eq!(
        first_id,
        json!((1u64 << 60).to_string()),
        "ids arrive exact"
    );
    let options = b.eval("[...document.getElementById('site').options].map(o => o.value)");
    assert_eq!(options, json!(["a", "b"]));
    let snap = get_json(&addr, "/api/snapshot");
    assert_eq!(snap["lagged_events"], 0, "{}", snap["lagged_events"]);
    assert_eq!(snap["bad_frames"], 1, "{snap}");
    b.wait_text("monitor-counts", "1 bad frames, 0 events lost", wait);
    let drawn: u64 = b.text("frames-drawn").parse().expect("frames drawn");
    let times = b.eval("window.eagermot.drawTimes()");
    eprintln!("{STEPS} frames of {N} tracks at 10 Hz: {drawn} drawn; drawing p50 / max {times} ms");
    let png_bytes = b.screenshot();
    std::fs::write(out.join("web-fleet.png"), &png_bytes).expect("keep the screenshot");

    // The site picker shows the other site.
    b.eval(
        "(() => { const s = document.getElementById('site'); s.value = 'b'; \
           s.dispatchEvent(new Event('change')); })()",
    );
    b.wait_exact("tracks-shown", "3", wait);
    // Site b's last frame was published just after site a's.
    b.wait_exact("frames-received", &STEPS.to_string(), wait);
    drop(b);
    monitor.kill();
}
