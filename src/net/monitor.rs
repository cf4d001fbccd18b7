//! Monitors: query or watch the tracks and the status of one site or all (`site = "*"`), and
//! ask the recorders for the recorded history.

use super::keys::Keys;
use crate::error::{Error, Result};
use crate::net::wire::{self, CameraCalib, Limits, RecorderStatus, Status, TrackFrame};
use std::fmt::Write as _;
use std::time::Duration;

/// Asks `<prefix>/<site>/tracks?<params>`; every answering site replies (one frame each, or
/// every frame of the window for `since=`/`until=`).
pub async fn query_tracks(
    session: &zenoh::Session,
    keys: &Keys,
    params: &str,
    timeout: Duration,
) -> Result<Vec<TrackFrame>> {
    get_frames(session, &keys.tracks(), params, timeout).await
}

/// Asks the recorders: `<prefix>/<site>/recorder/tracks?<params>`, the same parameters and
/// replies as [`query_tracks`], from the recorded history (docs/wire.md §8).
pub async fn query_recorded(
    session: &zenoh::Session,
    keys: &Keys,
    params: &str,
    timeout: Duration,
) -> Result<Vec<TrackFrame>> {
    get_frames(session, &keys.recorded_tracks(), params, timeout).await
}

/// The track frames answering `key?params`, by site and capture time; an error reply is an
/// error.
async fn get_frames(
    session: &zenoh::Session,
    key: &str,
    params: &str,
    timeout: Duration,
) -> Result<Vec<TrackFrame>> {
    let sel = if params.is_empty() {
        key.to_string()
    } else {
        format!("{key}?{params}")
    };
    // Every frame of a window is answered on the same key: keep them all.
    let replies = session
        .get(&sel)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .await
        .map_err(Error::zenoh)?;
    let mut out = Vec::new();
    let limits = Limits::default();
    while let Ok(r) = replies.recv_async().await {
        match r.result() {
            Ok(s) => match wire::decode::<TrackFrame>(&s.payload().to_bytes(), &limits) {
                Ok(f) => out.push(f),
                Err(e) => tracing::warn!("bad track frame from {}: {e}", s.key_expr()),
            },
            Err(e) => {
                let msg = e
                    .payload()
                    .try_to_string()
                    .map(|s| s.into_owned())
                    .unwrap_or_default();
                return Err(Error::Zenoh(format!("query {sel}: {msg}")));
            }
        }
    }
    out.sort_by(|a, b| (a.site.as_str(), a.capture_ns).cmp(&(b.site.as_str(), b.capture_ns)));
    Ok(out)
}

/// Asks `<prefix>/@recorder/<name>/status` (`name` may be `*`: every recorder).
pub async fn query_recorder_status(
    session: &zenoh::Session,
    keys: &Keys,
    name: &str,
    timeout: Duration,
) -> Result<Vec<RecorderStatus>> {
    let key = keys.recorder_status(name);
    let mut out: Vec<RecorderStatus> =
        get_statuses(session, &key, timeout, "recorder status").await?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// The replies on `key` that decode as `T`; a reply that does not is logged and left out.
async fn get_statuses<T: wire::Message>(
    session: &zenoh::Session,
    key: &str,
    timeout: Duration,
    what: &str,
) -> Result<Vec<T>> {
    let replies = get_keyed(session, key, timeout, what).await?;
    Ok(replies.into_iter().map(|(_, v)| v).collect())
}

/// The replies on `key` that decode as `T`, each with its reply key.
async fn get_keyed<T: wire::Message>(
    session: &zenoh::Session,
    key: &str,
    timeout: Duration,
    what: &str,
) -> Result<Vec<(String, T)>> {
    let replies = session
        .get(key)
        .timeout(timeout)
        .await
        .map_err(Error::zenoh)?;
    let mut out = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(s) = r.result() {
            match wire::decode::<T>(&s.payload().to_bytes(), &Limits::default()) {
                Ok(v) => out.push((s.key_expr().as_str().to_string(), v)),
                Err(e) => tracing::warn!("bad {what} from {}: {e}", s.key_expr()),
            }
        }
    }
    Ok(out)
}

/// A readable summary of recorder statuses.
pub fn format_recorder_status(st: &[RecorderStatus]) -> String {
    let mut s = String::new();
    for x in st {
        let frames: u64 = x.frames.values().sum();
        let _ = writeln!(
            s,
            "recorder {} (sites {}): up {:.1} s, {frames} frames stored ({} sites), capture {} … {} ns, {:.1} MiB on disk; {} received, {} committed, {} deleted",
            x.name,
            x.sites,
            x.uptime_s,
            x.frames.len(),
            x.oldest_capture_ns,
            x.newest_capture_ns,
            x.file_bytes as f64 / (1 << 20) as f64,
            x.received,
            x.committed,
            x.deleted
        );
        if !x.rejected.is_empty() {
            let _ = writeln!(s, "  rejected: {:?}", x.rejected);
        }
    }
    s
}

/// Asks the cameras' calibrations, `<prefix>/<site>/camera/*/calib` (docs/wire.md §3.3): each
/// with the site of its reply key.
pub async fn query_calibrations(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<Vec<(String, CameraCalib)>> {
    let replies = get_keyed(session, &keys.camera_calib("*"), timeout, "calibration").await?;
    Ok(replies
        .into_iter()
        .filter_map(|(key, c)| Some((keys.site_of(&key)?.to_string(), c)))
        .collect())
}

/// Asks `<prefix>/<site>/status`.
pub async fn query_status(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<Vec<Status>> {
    let mut out: Vec<Status> = get_statuses(session, &keys.status(), timeout, "status").await?;
    out.sort_by(|a, b| a.site.cmp(&b.site));
    Ok(out)
}

/// A readable table of track frames: one row per track.
pub fn format_tracks(frames: &[TrackFrame]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:>6} {:>20} {:<11} {:>7} {:>9} {:>9} {:>6} {:>6} {:<9} camera",
        "site", "step", "id", "class", "score", "x", "y", "yaw", "m/s", "update"
    );
    for f in frames {
        for t in &f.tracks {
            let speed = (t.velocity[0].powi(2) + t.velocity[1].powi(2)).sqrt();
            let _ = writeln!(
                s,
                "{:<12} {:>6} {:>20} {:<11} {:>7.2} {:>9.2} {:>9.2} {:>6.2} {:>6.1} {:<9} {}",
                f.site,
                f.step,
                t.id,
                t.class,
                t.score,
                t.center[0],
                t.center[1],
                t.yaw,
                speed,
                t.update.name(),
                t.camera.as_deref().unwrap_or("-")
            );
        }
    }
    s
}

/// A readable summary of statuses.
pub fn format_status(st: &[Status]) -> String {
    let mut s = String::new();
    for x in st {
        let _ = writeln!(
            s,
            "site {}: up {:.1} s, {} steps ({} camera-only), {} active tracks, {} LiDAR batches, latency p50 {:.2} ms p99 {:.2} ms",
            x.site,
            x.uptime_s,
            x.steps,
            x.camera_only_steps,
            x.tracks_active,
            x.lidar_batches,
            x.latency.p50_ms,
            x.latency.p99_ms
        );
        for c in &x.cameras {
            let _ = writeln!(
                s,
                "  camera {}: {}, {} batches, {} fused, dropped {:?}, gone {} times",
                c.sensor,
                if c.alive { "alive" } else { "gone" },
                c.batches,
                c.fused,
                c.dropped,
                c.gone
            );
        }
        for (site, r) in &x.remote {
            let _ = writeln!(
                s,
                "  remote site {site}: {} frames ({} steps stale), {}, {} of {} comparisons disagreed",
                r.frames,
                r.stale,
                match (r.used, r.ignored) {
                    (_, true) => "ignored",
                    (true, false) => "used",
                    (false, false) => "not yet vetted",
                },
                r.disagreed,
                r.compared
            );
        }
        if !x.rejected.is_empty() {
            let _ = writeln!(s, "  rejected: {:?}", x.rejected);
        }
    }
    s
}

/// Collects the track frames published on `<prefix>/<site>/tracks` while it lives.
pub struct FrameCollector {
    frames: std::sync::Arc<std::sync::Mutex<Vec<TrackFrame>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl FrameCollector {
    pub async fn start(session: &zenoh::Session, keys: &Keys) -> Result<Self> {
        Self::start_stalling(session, keys, Duration::ZERO).await
    }

    /// A recorder whose subscriber callback blocks for `stall` when the first frame arrives
    /// (fault injection: a consumer that stops reading; Zenoh's reception for this session
    /// stops meanwhile, and the publisher's queue towards it fills up).
    pub async fn start_stalling(
        session: &zenoh::Session,
        keys: &Keys,
        stall: Duration,
    ) -> Result<Self> {
        let frames = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let f2 = frames.clone();
        let stalled = std::sync::atomic::AtomicBool::new(stall.is_zero());
        let sub = session
            .declare_subscriber(keys.tracks())
            .callback(move |s: zenoh::sample::Sample| {
                if !stalled.swap(true, std::sync::atomic::Ordering::Relaxed) {
                    tracing::warn!("stalling the subscriber for {stall:?}");
                    std::thread::sleep(stall);
                    tracing::warn!("reading again");
                }
                if let Ok(f) =
                    wire::decode::<TrackFrame>(&s.payload().to_bytes(), &Limits::default())
                {
                    if let Ok(mut v) = f2.lock() {
                        v.push(f);
                    }
                }
            })
            .await
            .map_err(Error::zenoh)?;
        Ok(Self { frames, _sub: sub })
    }

    /// The frames received since the last call (or the start), taken out: a long-running
    /// monitor keeps nothing it has dealt with.
    pub fn take(&self) -> Vec<TrackFrame> {
        self.frames
            .lock()
            .map(|mut v| std::mem::take(&mut *v))
            .unwrap_or_default()
    }

    /// The frames received so far.
    pub fn frames(&self) -> Vec<TrackFrame> {
        self.frames.lock().map(|v| v.clone()).unwrap_or_default()
    }

    pub fn len(&self) -> usize {
        self.frames.lock().map(|v| v.len()).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Steps missing from received track frames: per site and tracker run (a run's `step`
/// counts from 0), the steps between its first and last received frame that never arrived.
pub fn missing_steps(frames: &[TrackFrame]) -> u64 {
    let mut gaps = StepGaps::default();
    for f in frames {
        gaps.add(&f.site, f.step);
    }
    gaps.missing()
}

/// [`missing_steps`] counted as the frames come, without keeping them: per site its current
/// run's first and last step and frames received, and the gaps of its earlier runs.
#[derive(Debug, Default)]
pub struct StepGaps {
    runs: std::collections::BTreeMap<String, (u64, u64, u64)>,
    closed: u64,
}

impl StepGaps {
    pub fn add(&mut self, site: &str, step: u64) {
        let e = match self.runs.get_mut(site) {
            Some(e) => e,
            None => self.runs.entry(site.to_string()).or_insert((step, step, 0)),
        };
        if step < e.1 {
            // A new run of that site's tracker (restarted): count the old run's gaps.
            self.closed += (e.1 - e.0 + 1).saturating_sub(e.2);
            *e = (step, step, 0);
        }
        e.1 = e.1.max(step);
        e.2 += 1;
    }

    pub fn missing(&self) -> u64 {
        self.closed
            + self
                .runs
                .values()
                .map(|(a, b, n)| (b - a + 1).saturating_sub(*n))
                .sum::<u64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(site: &str, step: u64) -> TrackFrame {
        TrackFrame {
            version: 1,
            site: site.into(),
            step,
            capture_ns: 0,
            lidar_seq: None,
            cameras: Vec::new(),
            frame_id: "world".into(),
            ego_pose: wire::Pose::IDENTITY,
            tracks: Vec::new(),
            late: Vec::new(),
            map: None,
        }
    }

    #[test]
    fn missing_steps_are_the_gaps_of_each_site_and_run() {
        let f = |v: &[(&str, u64)]| v.iter().map(|(s, k)| frame(s, *k)).collect::<Vec<_>>();
        assert_eq!(missing_steps(&[]), 0);
        assert_eq!(missing_steps(&f(&[("a", 0), ("a", 1), ("a", 2)])), 0);
        assert_eq!(missing_steps(&f(&[("a", 3), ("a", 4), ("a", 7)])), 2);
        assert_eq!(
            missing_steps(&f(&[("a", 0), ("b", 5), ("a", 2), ("b", 6)])),
            1
        );
        // A restarted tracker counts from 0 again.
        assert_eq!(
            missing_steps(&f(&[("a", 0), ("a", 2), ("a", 0), ("a", 1), ("a", 3)])),
            2
        );
    }
}
