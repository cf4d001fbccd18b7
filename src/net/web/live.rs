//! The web monitor's live state: what it has received per site (the recent frames, the latest
//! status, the cameras' fields of view), and the events it sends to every open page.
//!
//! The Zenoh callbacks only add to this state and put an event on a broadcast channel; a page
//! that reads slowly loses events (counted in [`Live::lagged`]) and never holds up the
//! subscriber or the other pages.

use super::view::{CameraView, ViewFrame};
use crate::net::wire::Status;
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::broadcast;

/// Events queued per page before the slowest page starts to lose them.
const EVENT_QUEUE: usize = 64;
/// Frames per site an opening page gets at once: its trails (the page's `TRAIL`).
const OPENING_FRAMES: usize = 30;

/// One server-sent event: its name (`frame`, `status`, `cameras`) and its JSON data.
#[derive(Debug, Clone)]
pub struct Event {
    pub name: &'static str,
    pub data: Arc<str>,
}

/// What the monitor holds of one site.
#[derive(Debug, Default)]
struct Site {
    /// The most recent frames, oldest first, as view frames and as their JSON.
    frames: VecDeque<(Arc<ViewFrame>, Arc<str>)>,
    received: u64,
    status: Option<Arc<str>>,
    cameras: Option<Arc<str>>,
    /// The cameras its status lists, and those whose field of view is known.
    status_cameras: Vec<String>,
    view_cameras: Vec<String>,
}

/// The state shared by the subscriber, the pollers and the HTTP handlers.
pub struct Live {
    sites: Mutex<BTreeMap<String, Site>>,
    keep: usize,
    events: broadcast::Sender<Event>,
    lagged: AtomicU64,
    bad_frames: AtomicU64,
}

/// A site as the snapshot reports it (`GET /api/snapshot`).
#[derive(Debug, Serialize)]
pub struct SiteSnapshot {
    pub site: String,
    /// Track frames received since the monitor started.
    pub frames_received: u64,
    /// Frames kept for the page's history.
    pub frames_kept: usize,
    pub latest: Option<Arc<ViewFrame>>,
}

impl Live {
    /// Keeps the last `keep` frames of every site (at least one).
    pub fn new(keep: usize) -> Arc<Self> {
        let (events, _) = broadcast::channel(EVENT_QUEUE);
        Arc::new(Self {
            sites: Mutex::new(BTreeMap::new()),
            keep: keep.max(1),
            events,
            lagged: AtomicU64::new(0),
            bad_frames: AtomicU64::new(0),
        })
    }

    fn with_sites<T>(&self, f: impl FnOnce(&mut BTreeMap<String, Site>) -> T) -> T {
        // A poisoned lock only means another thread panicked while holding it; the map itself
        // is always consistent (every change is one insert or push).
        let mut g = self.sites.lock().unwrap_or_else(|e| e.into_inner());
        f(&mut g)
    }

    fn send(&self, name: &'static str, data: Arc<str>) {
        // No page open: nobody to tell.
        let _ = self.events.send(Event { name, data });
    }

    /// A page's subscription to the events from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Event> {
        self.events.subscribe()
    }

    /// Counts events a slow page lost.
    pub fn add_lagged(&self, n: u64) {
        self.lagged.fetch_add(n, Ordering::Relaxed);
    }

    pub fn lagged(&self) -> u64 {
        self.lagged.load(Ordering::Relaxed)
    }

    /// Sends the monitor's own counts to the pages: `{"lagged_events", "bad_frames"}`.
    pub fn send_counts(&self) {
        let counts = serde_json::json!({
            "lagged_events": self.lagged(),
            "bad_frames": self.bad_frames(),
        });
        self.send("monitor", counts.to_string().into());
    }

    /// Counts a track frame that did not decode.
    pub fn add_bad_frame(&self) {
        self.bad_frames.fetch_add(1, Ordering::Relaxed);
    }

    pub fn bad_frames(&self) -> u64 {
        self.bad_frames.load(Ordering::Relaxed)
    }

    /// A track frame arrived.
    pub fn add_frame(&self, mut frame: ViewFrame) {
        let keep = self.keep;
        let json = self.with_sites(|sites| {
            let s = sites.entry(frame.site.clone()).or_default();
            s.received += 1;
            frame.received = Some(s.received);
            let json: Arc<str> = match serde_json::to_string(&frame) {
                Ok(j) => j.into(),
                Err(e) => {
                    tracing::warn!("web monitor: frame of {} not encoded: {e}", frame.site);
                    return None;
                }
            };
            if s.frames.len() >= keep {
                s.frames.pop_front();
            }
            s.frames.push_back((Arc::new(frame), json.clone()));
            Some(json)
        });
        if let Some(json) = json {
            self.send("frame", json);
        }
    }

    /// A site's status arrived.
    pub fn set_status(&self, st: &Status) {
        let Ok(json) = serde_json::to_string(st) else {
            return;
        };
        let json: Arc<str> = json.into();
        self.with_sites(|sites| {
            let s = sites.entry(st.site.clone()).or_default();
            s.status = Some(json.clone());
            s.status_cameras = st.cameras.iter().map(|c| c.sensor.clone()).collect();
        });
        self.send("status", json);
    }

    /// A site's cameras' fields of view (sent only when they changed).
    pub fn set_cameras(&self, site: &str, cameras: &[CameraView]) {
        #[derive(Serialize)]
        struct Cameras<'a> {
            site: &'a str,
            cameras: &'a [CameraView],
        }
        let Ok(json) = serde_json::to_string(&Cameras { site, cameras }) else {
            return;
        };
        let json: Arc<str> = json.into();
        let changed = self.with_sites(|sites| {
            let s = sites.entry(site.to_string()).or_default();
            let changed = s.cameras.as_deref() != Some(&*json);
            s.cameras = Some(json.clone());
            s.view_cameras = cameras.iter().map(|c| c.sensor.clone()).collect();
            changed
        });
        if changed {
            self.send("cameras", json);
        }
    }

    /// Whether some site's status lists a camera whose field of view is not known yet.
    pub fn cameras_missing(&self) -> bool {
        self.with_sites(|sites| {
            sites
                .values()
                .any(|s| s.status_cameras.iter().any(|c| !s.view_cameras.contains(c)))
        })
    }

    /// The sites seen so far.
    pub fn site_names(&self) -> Vec<String> {
        self.with_sites(|sites| sites.keys().cloned().collect())
    }

    /// What a page needs when it opens, as events: per site its cameras, status and latest
    /// frames (enough for the trails), oldest first.
    pub fn opening_events(&self) -> Vec<Event> {
        self.with_sites(|sites| {
            let mut out = Vec::new();
            for s in sites.values() {
                if let Some(c) = &s.cameras {
                    out.push(Event {
                        name: "cameras",
                        data: c.clone(),
                    });
                }
                if let Some(st) = &s.status {
                    out.push(Event {
                        name: "status",
                        data: st.clone(),
                    });
                }
                let skip = s.frames.len().saturating_sub(OPENING_FRAMES);
                for (_, f) in s.frames.iter().skip(skip) {
                    out.push(Event {
                        name: "frame",
                        data: f.clone(),
                    });
                }
            }
            out
        })
    }

    /// Every site's counts and latest frame.
    pub fn snapshot(&self) -> Vec<SiteSnapshot> {
        self.with_sites(|sites| {
            sites
                .iter()
                .map(|(name, s)| SiteSnapshot {
                    site: name.clone(),
                    frames_received: s.received,
                    frames_kept: s.frames.len(),
                    latest: s.frames.back().map(|(f, _)| f.clone()),
                })
                .collect()
        })
    }

    /// The kept frames of a site, oldest first, as a JSON array.
    pub fn kept_frames_json(&self, site: &str) -> String {
        self.with_sites(|sites| {
            let frames = sites.get(site).map(|s| &s.frames);
            json_array(frames.into_iter().flatten().map(|(_, j)| &**j))
        })
    }
}

/// `[a,b,...]` of JSON texts.
pub fn json_array<'a>(items: impl Iterator<Item = &'a str>) -> String {
    let mut out = String::from("[");
    for (i, j) in items.enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push_str(j);
    }
    out.push(']');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(site: &str, step: u64) -> ViewFrame {
        ViewFrame {
            site: site.into(),
            step,
            capture_ns: step * 100,
            frame_id: "world".into(),
            ego: [0.0; 3],
            cameras: Vec::new(),
            tracks: Vec::new(),
            received: None,
        }
    }

    #[test]
    fn each_site_keeps_its_last_frames() {
        let live = Live::new(3);
        for k in 0..5 {
            live.add_frame(frame("a", k));
        }
        live.add_frame(frame("b", 7));
        let snap = live.snapshot();
        assert_eq!(snap.len(), 2);
        assert_eq!((snap[0].frames_received, snap[0].frames_kept), (5, 3));
        assert_eq!(snap[0].latest.as_ref().map(|f| f.step), Some(4));
        let kept: Vec<serde_json::Value> =
            serde_json::from_str(&live.kept_frames_json("a")).expect("json");
        let steps: Vec<u64> = kept.iter().filter_map(|f| f["step"].as_u64()).collect();
        assert_eq!(steps, [2, 3, 4]);
        assert_eq!(live.kept_frames_json("nowhere"), "[]");
    }

    #[test]
    fn pages_get_events_and_a_slow_one_only_loses_its_own() {
        let live = Live::new(10);
        let mut fast = live.subscribe();
        let mut slow = live.subscribe();
        for k in 0..(EVENT_QUEUE as u64 + 10) {
            live.add_frame(frame("a", k));
            assert!(fast.try_recv().is_ok());
        }
        assert!(matches!(
            slow.try_recv(),
            Err(broadcast::error::TryRecvError::Lagged(10))
        ));
        // An opening page gets the kept frames of each site at once (up to 30; 10 kept here),
        // oldest first.
        let opening = live.opening_events();
        assert_eq!(opening.len(), 10);
        assert!(
            opening[0].data.contains("\"step\":64"),
            "{}",
            opening[0].data
        );
        assert!(
            opening[9].data.contains("\"step\":73"),
            "{}",
            opening[9].data
        );
    }

    #[test]
    fn the_cameras_are_sent_only_when_they_change() {
        let live = Live::new(1);
        let mut rx = live.subscribe();
        let v = CameraView {
            sensor: "front".into(),
            origin: [0.0, 0.0],
            left: [0.7, 0.7],
            right: [0.7, -0.7],
        };
        live.set_cameras("a", std::slice::from_ref(&v));
        live.set_cameras("a", std::slice::from_ref(&v));
        assert_eq!(rx.try_recv().map(|e| e.name).ok(), Some("cameras"));
        assert!(rx.try_recv().is_err());
    }
}
