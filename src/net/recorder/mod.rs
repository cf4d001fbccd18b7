//! The recorder (`eagermot-recorder`): subscribes to the track frames of one site or every
//! site (`<prefix>/<site>/tracks`, `site` a name or `*`), stores them in a SQLite database
//! that survives the process being killed, keeps it within a retention, and answers the
//! history queries on its own keys (`<prefix>/<site>/recorder/tracks`, `…/tracks/<id>`,
//! `<prefix>/@recorder/<name>/status`; docs/wire.md §8) from the database.
//!
//! By concern: `config` (the node's settings), `store` (the database: schema, inserts,
//! retention, reads), `writer` (the thread that batches frames into transactions), `queries`
//! (the queryables), and here the subscription and the loop that ties them together. A window
//! exported as KITTI result files is an application (`app::export`): it needs the dataset layer.

mod config;
mod queries;
mod store;
mod writer;

pub use config::RecorderConfig;
pub use store::{
    APPLICATION_ID, NewFrame, Retention, SCHEMA_VERSION, Stats, Store, StoreError, Window,
};

use crate::error::{Error, Result};
use crate::net::clock::wall_ns;
use crate::net::keys::Keys;
use crate::net::ratelog::RateLimitedLog;
use crate::net::wire::{self, Limits, TrackFrame};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Instant;
use writer::ToWriter;

/// Frames waiting for the writer at most; more are dropped and counted (`queue_full`).
const QUEUE: usize = 4096;

/// What the subscription, the writer and the status share: counts since the start, and the
/// refused messages by kind (logged at a bounded rate).
pub(crate) struct Counters {
    started: Instant,
    received: AtomicU64,
    committed: AtomicU64,
    deleted: AtomicU64,
    rejected: Mutex<(BTreeMap<String, u64>, RateLimitedLog)>,
}

impl Counters {
    fn new(log_interval: std::time::Duration) -> Self {
        Counters {
            started: Instant::now(),
            received: AtomicU64::new(0),
            committed: AtomicU64::new(0),
            deleted: AtomicU64::new(0),
            rejected: Mutex::new((BTreeMap::new(), RateLimitedLog::new(log_interval))),
        }
    }

    /// Counts `n` messages refused or lost for `kind` and logs it (rate-limited).
    fn reject(&self, kind: &str, n: u64, detail: &str) {
        if let Ok(mut g) = self.rejected.lock() {
            let (counts, log) = &mut *g;
            *counts.entry(kind.to_string()).or_insert(0) += n;
            if let Some(line) = log.record(kind, detail, Instant::now()) {
                tracing::warn!("recorder: {line}");
            }
        }
    }

    fn rejected(&self) -> BTreeMap<String, u64> {
        self.rejected
            .lock()
            .map(|g| g.0.clone())
            .unwrap_or_default()
    }
}

/// A running recorder; dropping it does not stop it: call [`RecorderNode::stop`].
pub struct RecorderNode {
    stop: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<()>>,
}

impl RecorderNode {
    /// Opens (or creates) the database `db` — an error here, such as a file of another schema
    /// version, is returned before anything is declared — and starts recording `keys.site`.
    pub async fn start(
        session: zenoh::Session,
        keys: Keys,
        db: &Path,
        cfg: RecorderConfig,
    ) -> Result<Self> {
        let cfg = cfg.checked()?;
        let mut store = Store::open(db)?;
        // What the previous run left beyond the retention goes first.
        store.retain(&cfg.retention())?;
        let reader = Store::open_read(db)?;
        tracing::info!(
            "recorder {}: {} frames in {}",
            cfg.name,
            store.len(),
            db.display()
        );
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(run(session, keys, store, reader, cfg, stop_rx));
        Ok(Self { stop, task })
    }

    /// Stops the recorder: commits what it holds and waits for it.
    pub async fn stop(self) -> Result<()> {
        let _ = self.stop.send(true);
        self.task.await.map_err(|e| Error::Task {
            task: "recorder",
            msg: e.to_string(),
        })?
    }
}

/// Starts the writer, the subscription and the queryables, then records until `stop`.
async fn run(
    session: zenoh::Session,
    keys: Keys,
    store: Store,
    reader: Store,
    cfg: RecorderConfig,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    let counters = Arc::new(Counters::new(cfg.log_interval()));
    let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
    let writer = writer::spawn(store, rx, &cfg, counters.clone())?;
    let sub = subscribe(&session, &keys, cfg.limits(), tx.clone(), counters.clone()).await?;
    let ctx = queries::Ctx::new(keys.clone(), reader, cfg.clone(), counters);
    let queryables = queries::spawn(&session, Arc::new(ctx)).await?;
    tracing::info!(
        "recorder {} recording {}, answering {}",
        cfg.name,
        keys.tracks(),
        keys.recorded_tracks()
    );
    let _ = stop.changed().await;
    drop(queryables);
    let _ = sub.undeclare().await;
    let _ = tx.send(ToWriter::Stop);
    tokio::task::spawn_blocking(move || writer.join())
        .await
        .map_err(|e| Error::Task {
            task: "recorder writer",
            msg: e.to_string(),
        })?
        .map_err(|_| Error::Task {
            task: "recorder writer",
            msg: "panicked".into(),
        })
}

/// Subscribes to `<prefix>/<site>/tracks`; every frame that decodes goes to the writer.
async fn subscribe(
    session: &zenoh::Session,
    keys: &Keys,
    limits: Limits,
    tx: SyncSender<ToWriter>,
    counters: Arc<Counters>,
) -> Result<zenoh::pubsub::Subscriber<()>> {
    let k = keys.clone();
    session
        .declare_subscriber(keys.tracks())
        .callback(move |s: zenoh::sample::Sample| {
            let key = s.key_expr().as_str();
            let bytes = s.payload().to_bytes();
            match accept(&k, key, &bytes, &limits) {
                Ok(f) => match tx.try_send(ToWriter::Frame(f)) {
                    Ok(()) => {
                        counters.received.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(TrySendError::Full(_)) => counters.reject("queue_full", 1, key),
                    Err(TrySendError::Disconnected(_)) => {}
                },
                Err((kind, detail)) => counters.reject(kind, 1, &format!("{key}: {detail}")),
            }
        })
        .await
        .map_err(Error::zenoh)
}

/// A received track frame as a row to store, or why it is refused (its kind, as the
/// tracker's status names them, and the detail): it must decode strictly, its `site` must be
/// its key's site, and its capture time must fit SQLite's integers.
fn accept(
    keys: &Keys,
    key: &str,
    bytes: &[u8],
    limits: &Limits,
) -> std::result::Result<NewFrame, (&'static str, String)> {
    let f = wire::decode::<TrackFrame>(bytes, limits).map_err(|e| (e.kind(), e.to_string()))?;
    if keys.site_of(key) != Some(f.site.as_str()) {
        return Err(("invalid_value", format!("site {:?} on this key", f.site)));
    }
    if i64::try_from(f.capture_ns).is_err() {
        return Err(("invalid_value", format!("capture_ns {}", f.capture_ns)));
    }
    Ok(NewFrame::new(&f, bytes.to_vec(), wall_ns()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::wire::{Pose, SCHEMA_VERSION as WIRE_VERSION};

    fn frame(site: &str, capture_ns: u64) -> TrackFrame {
        TrackFrame {
            version: WIRE_VERSION,
            site: site.into(),
            step: 3,
            capture_ns,
            lidar_seq: None,
            cameras: vec![],
            frame_id: "world".into(),
            ego_pose: Pose::IDENTITY,
            tracks: vec![],
            late: vec![],
            map: None,
        }
    }

    #[test]
    fn a_frame_is_accepted_only_from_its_own_sites_key_and_whole() {
        let k = Keys::new("eagermot", "*");
        let l = Limits::default();
        let ok = wire::encode(&frame("north", 5));
        let f = accept(&k, "eagermot/north/tracks", &ok, &l).unwrap();
        assert_eq!(
            (f.site.as_str(), f.capture_ns, f.payload),
            ("north", 5, ok.clone())
        );
        let kind = |key: &str, b: &[u8]| accept(&k, key, b, &l).unwrap_err().0;
        assert_eq!(kind("eagermot/south/tracks", &ok), "invalid_value");
        assert_eq!(
            kind("eagermot/north/tracks", &ok[..ok.len() - 1]),
            "malformed"
        );
        assert_eq!(kind("eagermot/north/tracks", b"\xff\x00"), "malformed");
        let late = wire::encode(&frame("north", u64::MAX));
        assert_eq!(kind("eagermot/north/tracks", &late), "invalid_value");
        let small = Limits {
            max_bytes: 4,
            ..Limits::default()
        };
        assert_eq!(
            accept(&k, "eagermot/north/tracks", &ok, &small)
                .unwrap_err()
                .0,
            "too_large"
        );
    }
}
