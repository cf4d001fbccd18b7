//! The writer thread: gathers the received frames and commits them in one transaction per
//! `commit_interval_ms`, then applies the retention. It owns the database's only writing
//! connection; a failed commit is counted (`write_failed`) and the recorder goes on.

use super::Counters;
use super::config::RecorderConfig;
use super::store::{NewFrame, Retention, Store};
use crate::error::{Error, Result};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the writer is sent.
pub enum ToWriter {
    Frame(NewFrame),
    /// Commit what is gathered and end.
    Stop,
}

/// Starts the writer thread on `store`.
pub fn spawn(
    store: Store,
    rx: Receiver<ToWriter>,
    cfg: &RecorderConfig,
    counters: Arc<Counters>,
) -> Result<JoinHandle<()>> {
    let (interval, retention) = (cfg.commit_interval(), cfg.retention());
    std::thread::Builder::new()
        .name("recorder-writer".into())
        .spawn(move || write_loop(store, rx, interval, retention, &counters))
        .map_err(|e| Error::Task {
            task: "recorder writer",
            msg: e.to_string(),
        })
}

/// Gathers frames until the interval since the batch's first frame has passed, commits
/// them, applies the retention; until told to stop (or every sender is gone).
fn write_loop(
    mut store: Store,
    rx: Receiver<ToWriter>,
    interval: Duration,
    retention: Retention,
    counters: &Counters,
) {
    let mut batch: Vec<NewFrame> = Vec::new();
    let mut due: Option<Instant> = None;
    loop {
        let wait = due.map_or(Duration::from_secs(3600), |d| {
            d.saturating_duration_since(Instant::now())
        });
        let stop = match rx.recv_timeout(wait) {
            Ok(ToWriter::Frame(f)) => {
                due.get_or_insert_with(|| Instant::now() + interval);
                batch.push(f);
                false
            }
            Ok(ToWriter::Stop) | Err(RecvTimeoutError::Disconnected) => true,
            Err(RecvTimeoutError::Timeout) => false,
        };
        if stop || due.is_some_and(|d| Instant::now() >= d) {
            commit(&mut store, &mut batch, &retention, counters);
            due = None;
        }
        if stop {
            break;
        }
    }
}

/// Commits the batch (emptied either way) and applies the retention; counts both once the
/// retention is done, so that a status never shows a commit without its retention.
fn commit(store: &mut Store, batch: &mut Vec<NewFrame>, r: &Retention, counters: &Counters) {
    if batch.is_empty() {
        return;
    }
    let n = batch.len() as u64;
    let inserted = store.insert(batch);
    batch.clear();
    let retained = store.retain(r);
    match inserted {
        Ok(()) => {
            counters.committed.fetch_add(n, Ordering::Relaxed);
        }
        Err(e) => counters.reject("write_failed", n, &e.to_string()),
    }
    match retained {
        Ok(d) => {
            counters.deleted.fetch_add(d, Ordering::Relaxed);
        }
        Err(e) => counters.reject("retention_failed", 1, &e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::recorder::store::Window;

    fn temp_db(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("eagermot-writer-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("r.sqlite")
    }

    fn row(capture_ns: u64) -> NewFrame {
        NewFrame {
            site: "s".into(),
            capture_ns,
            step: capture_ns,
            received_ns: 0,
            track_ids: vec![1],
            payload: vec![1, 2, 3],
        }
    }

    /// `commit_interval_ms` takes effect: a frame is committed within the interval after it
    /// arrived, not before it, and what is gathered is committed on stop.
    #[test]
    fn frames_are_committed_once_per_interval() {
        let db = temp_db("interval");
        let store = Store::open(&db).unwrap();
        let reader = Store::open_read(&db).unwrap();
        let cfg = RecorderConfig {
            commit_interval_ms: 400.0,
            ..RecorderConfig::default()
        };
        let counters = Arc::new(Counters::new(Duration::from_secs(1)));
        let (tx, rx) = std::sync::mpsc::sync_channel(16);
        let w = spawn(store, rx, &cfg, counters.clone()).unwrap();
        let visible = || reader.count("s", Window::ALL).unwrap_or(0);
        tx.send(ToWriter::Frame(row(1))).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(visible(), 0, "committed before the interval");
        std::thread::sleep(Duration::from_millis(600));
        assert_eq!(visible(), 1, "not committed within the interval");
        tx.send(ToWriter::Frame(row(2))).unwrap();
        tx.send(ToWriter::Stop).unwrap();
        w.join().unwrap();
        assert_eq!(visible(), 2, "stop commits the gathered frames");
        assert_eq!(counters.committed.load(Ordering::Relaxed), 2);
    }
}
