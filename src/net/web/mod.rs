//! The live web monitor (`eagermot-monitor --web ADDR`, `eagermot demo --web ADDR`): one page,
//! served from the binary, that draws each site's tracks from above and its status, updated
//! over server-sent events (docs/wire.md §10).
//!
//! - [`view`]: the JSON the page draws (frames cut to their bird's-eye view, fields of view).
//! - [`live`]: what the monitor holds per site and the events it sends.
//! - this file: the HTTP server (axum, on the monitor's Tokio runtime), the Zenoh subscriber and
//!   the pollers of status and calibrations.
//!
//! The page (`page/`) is plain HTML, CSS and JavaScript with no library: nothing to fetch from
//! the internet and no build step.

pub mod live;
pub mod view;

use crate::error::{Error, Result};
use crate::net::keys::Keys;
use crate::net::monitor::{query_calibrations, query_status, query_tracks};
use crate::net::ratelog::RateLimitedLog;
use crate::net::wire::{self, Limits, TrackFrame};
use axum::extract::{Query, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use futures_util::Stream;
use live::{Event, Live, json_array};
use std::collections::BTreeMap;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::broadcast::error::RecvError;
use view::{CameraView, ViewFrame};

const INDEX_HTML: &str = include_str!("page/index.html");
const MONITOR_JS: &str = include_str!("page/monitor.js");
const MONITOR_CSS: &str = include_str!("page/monitor.css");

/// Web monitor settings.
#[derive(Debug, Clone)]
pub struct WebOptions {
    /// Where to listen (port 0: any free port; [`WebMonitor::addr`] tells which).
    pub addr: SocketAddr,
    /// Frames kept per site for the page's history when the trackers' history is not there.
    pub keep_frames: usize,
    /// How often the sites' status is asked.
    pub status_every: Duration,
    /// How often the cameras' calibrations are asked (their fields of view).
    pub cameras_every: Duration,
    /// Timeout of those queries and of the history query.
    pub query_timeout: Duration,
}

impl WebOptions {
    pub fn new(addr: SocketAddr) -> Self {
        Self {
            addr,
            keep_frames: 600,
            status_every: Duration::from_secs(1),
            cameras_every: Duration::from_secs(5),
            query_timeout: Duration::from_millis(900),
        }
    }
}

/// What the HTTP handlers share.
struct App {
    live: Arc<Live>,
    session: zenoh::Session,
    keys: Keys,
    query_timeout: Duration,
}

/// A running web monitor; [`WebMonitor::stop`] (or dropping it) ends it.
pub struct WebMonitor {
    addr: SocketAddr,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    _sub: zenoh::pubsub::Subscriber<()>,
    _tokens: zenoh::pubsub::Subscriber<()>,
}

impl WebMonitor {
    /// Subscribes to the track frames of `keys` (a site, or `*`: every site), starts the
    /// pollers and serves the page on `o.addr`.
    pub async fn start(session: &zenoh::Session, keys: &Keys, o: &WebOptions) -> Result<Self> {
        let live = Live::new(o.keep_frames);
        let sub = subscribe_frames(session, keys, live.clone()).await?;
        let woken = Arc::new(tokio::sync::Notify::new());
        let tokens = watch_camera_tokens(session, keys, woken.clone()).await?;
        let app = Arc::new(App {
            live,
            session: session.clone(),
            keys: keys.clone(),
            query_timeout: o.query_timeout,
        });
        let router = axum::Router::new()
            .route(
                "/",
                get(|| async { asset(INDEX_HTML, "text/html; charset=utf-8") }),
            )
            .route(
                "/monitor.js",
                get(|| async { asset(MONITOR_JS, "text/javascript; charset=utf-8") }),
            )
            .route(
                "/monitor.css",
                get(|| async { asset(MONITOR_CSS, "text/css; charset=utf-8") }),
            )
            .route("/events", get(events))
            .route("/api/snapshot", get(snapshot))
            .route("/api/history", get(history))
            .with_state(app.clone());
        let (addr, server) = serve_http(o.addr, router, "web monitor").await?;
        let status = tokio::spawn(poll_status(app.clone(), o.status_every));
        let cameras = tokio::spawn(poll_cameras(app, o.cameras_every, woken));
        Ok(Self {
            addr,
            tasks: vec![server, status, cameras],
            _sub: sub,
            _tokens: tokens,
        })
    }

    /// With an address, [`WebMonitor::start`] with the default options, and prints the page's
    /// address (`web monitor: http://…/`, what scripts and tests wait for); without, nothing.
    pub async fn start_if(
        session: &zenoh::Session,
        keys: &Keys,
        addr: Option<SocketAddr>,
    ) -> Result<Option<Self>> {
        let Some(addr) = addr else { return Ok(None) };
        let w = Self::start(session, keys, &WebOptions::new(addr)).await?;
        println!("web monitor: {}", w.url());
        Ok(Some(w))
    }

    /// The page's address.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Closes the pages' connections and stops serving.
    pub async fn stop(mut self) {
        for t in self.tasks.drain(..) {
            t.abort();
            let _ = t.await;
        }
    }
}

impl Drop for WebMonitor {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Binds `addr` (port 0: any free port) and serves `router` on it in a task; the address bound
/// and the task. `what` names the server in the log line if it stops.
pub(crate) async fn serve_http(
    addr: SocketAddr,
    router: axum::Router,
    what: &'static str,
) -> Result<(SocketAddr, tokio::task::JoinHandle<()>)> {
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(Error::Socket)?;
    let addr = listener.local_addr().map_err(Error::Socket)?;
    let task = tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, router).await {
            tracing::warn!("{what}: the server stopped: {e}");
        }
    });
    Ok((addr, task))
}

fn asset(body: &'static str, content_type: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

fn json(body: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

/// The subscriber of track frames: decodes each, keeps its view; a frame that does not decode
/// is counted and logged at most once a second.
async fn subscribe_frames(
    session: &zenoh::Session,
    keys: &Keys,
    live: Arc<Live>,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    let log = Mutex::new(RateLimitedLog::new(Duration::from_secs(1)));
    session
        .declare_subscriber(keys.tracks())
        .callback(move |s: zenoh::sample::Sample| {
            match wire::decode::<TrackFrame>(&s.payload().to_bytes(), &Limits::default()) {
                Ok(f) => live.add_frame(ViewFrame::from_frame(&f)),
                Err(e) => {
                    live.add_bad_frame();
                    let line = log
                        .lock()
                        .ok()
                        .and_then(|mut l| l.record("malformed", &e.to_string(), Instant::now()));
                    if let Some(line) = line {
                        tracing::warn!("web monitor: track frame on {}: {line}", s.key_expr());
                    }
                }
            }
        })
        .await
        .map_err(Error::zenoh)
}

/// Asks the sites' status every `every`, and sends the monitor's own counts with it.
async fn poll_status(app: Arc<App>, every: Duration) {
    let mut tick = tokio::time::interval(every);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        match query_status(&app.session, &app.keys, app.query_timeout).await {
            Ok(st) => st.iter().for_each(|s| app.live.set_status(s)),
            Err(e) => tracing::debug!("web monitor: status query: {e}"),
        }
        app.live.send_counts();
    }
}

/// Asks the cameras' calibrations every `every`; also as soon as a camera's liveliness
/// token appears (`woken`), and every second while a site's status lists a camera whose field
/// of view is not known. Keeps the fields of view by site.
async fn poll_cameras(app: Arc<App>, every: Duration, woken: Arc<tokio::sync::Notify>) {
    let mut tick = tokio::time::interval(Duration::from_secs(1).min(every));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut last: Option<Instant> = None;
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            // The project's camera nodes declare the calibration's queryable before the
            // token (src/net/publish.rs); another that does not is asked again every second
            // while the status lists it without a field of view.
            _ = woken.notified() => last = None,
        }
        let due = last.is_none_or(|t| t.elapsed() >= every);
        if !due && !app.live.cameras_missing() {
            continue;
        }
        last = Some(Instant::now());
        match query_calibrations(&app.session, &app.keys, app.query_timeout).await {
            Ok(calibs) => keep_cameras(&app.live, &calibs),
            Err(e) => tracing::debug!("web monitor: calibration query: {e}"),
        }
    }
}

/// Wakes the calibration poller when a camera's liveliness token appears.
async fn watch_camera_tokens(
    session: &zenoh::Session,
    keys: &Keys,
    woken: Arc<tokio::sync::Notify>,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    session
        .liveliness()
        .declare_subscriber(keys.alive("camera", "*"))
        .callback(move |s: zenoh::sample::Sample| {
            if s.kind() == zenoh::sample::SampleKind::Put {
                woken.notify_one();
            }
        })
        .await
        .map_err(Error::zenoh)
}

/// The fields of view of the calibrations that answered, by site, sorted by camera.
fn keep_cameras(live: &Live, calibs: &[(String, wire::CameraCalib)]) {
    let mut by_site: BTreeMap<&str, Vec<CameraView>> = BTreeMap::new();
    for (site, c) in calibs {
        if let Some(v) = CameraView::from_calib(c) {
            by_site.entry(site).or_default().push(v);
        }
    }
    for (site, mut views) in by_site {
        views.sort_by(|a, b| a.sensor.cmp(&b.sensor));
        views.dedup_by(|a, b| a.sensor == b.sensor);
        live.set_cameras(site, &views);
    }
}

/// `GET /events`: the opening events (each site's latest frame, status and cameras), then
/// every event as it comes. A page that falls more than the queue behind skips the events it
/// missed (counted) and goes on with the newest.
async fn events(
    State(app): State<Arc<App>>,
) -> Sse<impl Stream<Item = std::result::Result<SseEvent, Infallible>>> {
    use futures_util::StreamExt;
    let rx = app.live.subscribe();
    let opening = futures_util::stream::iter(app.live.opening_events());
    let live = app.live.clone();
    let rest = futures_util::stream::unfold((rx, live), |(mut rx, live)| async move {
        loop {
            match rx.recv().await {
                Ok(e) => return Some((e, (rx, live))),
                Err(RecvError::Lagged(n)) => live.add_lagged(n),
                Err(RecvError::Closed) => return None,
            }
        }
    });
    let stream = opening
        .chain(rest)
        .map(|e: Event| Ok(SseEvent::default().event(e.name).data(&*e.data)));
    Sse::new(stream).keep_alive(KeepAlive::default())
}

/// `GET /api/snapshot`: per site the frames received and kept and the latest frame; the events
/// pages lost; the frames that did not decode.
async fn snapshot(State(app): State<Arc<App>>) -> Response {
    let body = serde_json::json!({
        "sites": app.live.snapshot(),
        "lagged_events": app.live.lagged(),
        "bad_frames": app.live.bad_frames(),
    });
    json(body.to_string())
}

#[derive(serde::Deserialize)]
struct HistoryParams {
    site: String,
}

/// `GET /api/history?site=S`: the site's recent frames, oldest first, from its tracker's
/// history query (docs/wire.md §5) or, when the tracker does not answer, from the frames this
/// monitor kept: `{"source": "tracker" | "monitor", "frames": [...]}`.
async fn history(State(app): State<Arc<App>>, Query(p): Query<HistoryParams>) -> Response {
    // Only a site the monitor has seen: the name goes into a key expression.
    if !app.live.site_names().contains(&p.site) {
        return (StatusCode::NOT_FOUND, format!("no site {:?}", p.site)).into_response();
    }
    let keys = Keys::new(app.keys.prefix.clone(), p.site.clone());
    let asked = query_tracks(&app.session, &keys, "since=0", app.query_timeout).await;
    let (source, frames) = match asked {
        Ok(frames) if !frames.is_empty() => {
            let views: Vec<String> = frames
                .iter()
                .filter(|f| f.site == p.site)
                .filter_map(|f| serde_json::to_string(&ViewFrame::from_frame(f)).ok())
                .collect();
            ("tracker", json_array(views.iter().map(String::as_str)))
        }
        _ => ("monitor", app.live.kept_frames_json(&p.site)),
    };
    json(format!("{{\"source\":\"{source}\",\"frames\":{frames}}}"))
}
