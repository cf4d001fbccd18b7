//! The recorder's queryables, answered from the database in the tracker's reply format
//! (docs/wire.md §5, §7): `<prefix>/<site>/recorder/tracks` (the latest frame of each site
//! asked for, or every frame of a window), `…/recorder/tracks/<id>` (one track's history) and
//! `<prefix>/@recorder/<name>/status`.

use super::Counters;
use super::config::RecorderConfig;
use super::store::{Store, StoreError, Window};
use crate::error::{Error, Result};
use crate::net::keys::Keys;
use crate::net::query::TrackQuery;
use crate::net::wire::{self, Limits, RecorderStatus, SCHEMA_VERSION, TrackFrame, TrackHistory};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::key_expr::KeyExpr;
use zenoh::query::{Query, Queryable};

type Channel = Queryable<FifoChannelHandler<Query>>;

/// One reply: its key and payload, or an error text.
type Reply = std::result::Result<(String, Vec<u8>), String>;

/// Replies waiting to be sent at most (a window is read while it is sent).
const REPLY_QUEUE: usize = 64;

/// What the queryables read: the database (a read-only connection) and the counters.
pub struct Ctx {
    keys: Keys,
    reader: Mutex<Store>,
    cfg: RecorderConfig,
    counters: Arc<Counters>,
}

impl Ctx {
    pub fn new(keys: Keys, reader: Store, cfg: RecorderConfig, counters: Arc<Counters>) -> Self {
        Ctx {
            keys,
            reader: Mutex::new(reader),
            cfg,
            counters,
        }
    }

    /// The keys of a site under this recorder's prefix.
    fn site(&self, site: &str) -> Keys {
        Keys::new(self.keys.prefix.clone(), site)
    }

    /// The stored sites whose key (`key_of` the site's keys) the query's key expression meets.
    fn sites_asked(
        &self,
        store: &Store,
        query: &KeyExpr<'_>,
        key_of: impl Fn(&Keys) -> String,
    ) -> std::result::Result<Vec<String>, StoreError> {
        Ok(store
            .sites()?
            .into_iter()
            .filter(|s| KeyExpr::try_from(key_of(&self.site(s))).is_ok_and(|k| k.intersects(query)))
            .collect())
    }
}

/// The queryables' tasks; aborted when dropped.
pub struct Queryables(Vec<JoinHandle<()>>);

impl std::ops::Drop for Queryables {
    fn drop(&mut self) {
        for t in &self.0 {
            t.abort();
        }
    }
}

/// Declares the three queryables and starts a task answering each.
pub async fn spawn(session: &zenoh::Session, ctx: Arc<Ctx>) -> Result<Queryables> {
    let declare =
        |key: String| async move { session.declare_queryable(key).await.map_err(Error::zenoh) };
    let tracks = declare(ctx.keys.recorded_tracks()).await?;
    let track = declare(ctx.keys.recorded_track("*")).await?;
    let status = declare(ctx.keys.recorder_status(&ctx.cfg.name)).await?;
    Ok(Queryables(vec![
        tokio::spawn(serve(tracks, ctx.clone(), answer_tracks)),
        tokio::spawn(serve(track, ctx.clone(), answer_track)),
        tokio::spawn(serve(status, ctx, answer_status)),
    ]))
}

/// Answers each query: `answer` reads the database on a blocking thread and sends the
/// replies, which are passed on to Zenoh as they come.
async fn serve(
    q: Channel,
    ctx: Arc<Ctx>,
    answer: fn(&Ctx, &Store, &Query, &mpsc::Sender<Reply>) -> std::result::Result<(), String>,
) {
    while let Ok(query) = q.recv_async().await {
        let (tx, mut rx) = mpsc::channel(REPLY_QUEUE);
        let (c, qq) = (ctx.clone(), query.clone());
        let reading = tokio::task::spawn_blocking(move || {
            let Ok(store) = c.reader.lock() else {
                return;
            };
            if let Err(e) = answer(&c, &store, &qq, &tx) {
                let _ = tx.blocking_send(Err(e));
            }
        });
        while let Some(r) = rx.recv().await {
            match r {
                Ok((key, bytes)) => {
                    let _ = query
                        .reply(key, bytes)
                        .encoding(Encoding::APPLICATION_CBOR)
                        .await;
                }
                Err(e) => {
                    let _ = query.reply_err(e).await;
                }
            }
        }
        let _ = reading.await;
    }
}

/// The limits of decoding a stored frame: it was checked when it arrived, so only its size
/// and item counts are not limited again (a smaller `max_message_bytes` later does not make
/// the old frames unreadable).
fn stored_limits() -> Limits {
    Limits {
        max_bytes: usize::MAX,
        max_items: usize::MAX,
        ..Limits::default()
    }
}

/// A stored frame, decoded; a row that does not decode is counted (`unreadable_row`).
fn decode_stored(ctx: &Ctx, payload: &[u8]) -> Option<TrackFrame> {
    match wire::decode::<TrackFrame>(payload, &stored_limits()) {
        Ok(f) => Some(f),
        Err(e) => {
            ctx.counters.reject("unreadable_row", 1, &e.to_string());
            None
        }
    }
}

/// The parsed selector parameters (the tracker's, docs/wire.md §5) and their window.
fn parse(query: &Query) -> std::result::Result<(TrackQuery, Window), String> {
    let tq = TrackQuery::parse(query.parameters().iter())?;
    let w = Window::of(&tq);
    Ok((tq, w))
}

/// `tracks?…`: the latest frame of every site asked for, or every frame of the window
/// (refused as a whole when it holds more than `max_window_frames`); each filtered.
fn answer_tracks(
    ctx: &Ctx,
    store: &Store,
    query: &Query,
    tx: &mpsc::Sender<Reply>,
) -> std::result::Result<(), String> {
    let (tq, w) = parse(query)?;
    let err = |e: StoreError| e.to_string();
    let sites = ctx
        .sites_asked(store, query.key_expr(), Keys::recorded_tracks)
        .map_err(err)?;
    let send = |site: &str, payload: Vec<u8>| {
        let Some(f) = decode_stored(ctx, &payload) else {
            return true;
        };
        let reply = (
            ctx.site(site).recorded_tracks(),
            wire::encode(&tq.filter(&f)),
        );
        tx.blocking_send(Ok(reply)).is_ok()
    };
    if !tq.is_window() {
        for site in &sites {
            if let Some(p) = store.latest(site).map_err(err)? {
                send(site, p);
            }
        }
        return Ok(());
    }
    let mut total = 0;
    for site in &sites {
        total += store.count(site, w).map_err(err)?;
    }
    let max = ctx.cfg.max_window_frames;
    if total > max {
        return Err(format!(
            "the window holds {total} frames, more than max_window_frames = {max}: ask a \
             narrower one (since, until)"
        ));
    }
    for site in &sites {
        store.each_frame(site, w, |p| send(site, p)).map_err(err)?;
    }
    Ok(())
}

/// `tracks/<id>`: that track's history in the window (default: everything stored), its
/// entries filtered like a frame's tracks; `tracks/*`: the history of every track of each
/// site's latest frame.
fn answer_track(
    ctx: &Ctx,
    store: &Store,
    query: &Query,
    tx: &mpsc::Sender<Reply>,
) -> std::result::Result<(), String> {
    let (tq, w) = parse(query)?;
    let err = |e: StoreError| e.to_string();
    let last = query.key_expr().as_str().rsplit('/').next().unwrap_or("");
    let asked: Option<u64> = match last.parse() {
        Ok(id) => Some(id),
        Err(_) if !last.contains('*') => return Err(format!("not a track id: {last:?}")),
        Err(_) => None,
    };
    let key = |k: &Keys| k.recorded_track("*");
    for site in ctx.sites_asked(store, query.key_expr(), key).map_err(err)? {
        let ids = match asked {
            Some(id) => vec![id],
            None => (store.latest(&site).map_err(err)?)
                .and_then(|p| decode_stored(ctx, &p))
                .map(|f| f.tracks.iter().map(|t| t.id).collect())
                .unwrap_or_default(),
        };
        for id in ids {
            let h = history(ctx, store, &site, id, &tq, w)?;
            if h.entries.is_empty() {
                continue;
            }
            let reply = (
                ctx.site(&site).recorded_track(&id.to_string()),
                wire::encode(&h),
            );
            if tx.blocking_send(Ok(reply)).is_err() {
                return Ok(());
            }
        }
    }
    Ok(())
}

/// One track's history at one site: `(capture_ns, track)` for every stored frame in the
/// window that reports it (and that `tq` keeps), oldest first.
fn history(
    ctx: &Ctx,
    store: &Store,
    site: &str,
    id: u64,
    tq: &TrackQuery,
    w: Window,
) -> std::result::Result<TrackHistory, String> {
    let max = ctx.cfg.max_window_frames;
    let payloads = store
        .track_frames(site, id, w, max)
        .map_err(|e| e.to_string())?
        .map_err(|n| {
            format!(
                "track {id} is in {n} frames, more than max_window_frames = {max}: ask a window"
            )
        })?;
    let entries = payloads
        .iter()
        .filter_map(|p| decode_stored(ctx, p))
        .filter_map(|f| {
            let t = f.tracks.iter().find(|t| t.id == id && tq.matches(t))?;
            Some((f.capture_ns, t.clone()))
        })
        .collect();
    Ok(TrackHistory {
        version: SCHEMA_VERSION,
        site: site.to_string(),
        id,
        entries,
    })
}

/// `status`: the database's numbers and the counters.
fn answer_status(
    ctx: &Ctx,
    store: &Store,
    _query: &Query,
    tx: &mpsc::Sender<Reply>,
) -> std::result::Result<(), String> {
    let stats = store.stats().map_err(|e| e.to_string())?;
    let c = &ctx.counters;
    let st = RecorderStatus {
        version: SCHEMA_VERSION,
        name: ctx.cfg.name.clone(),
        sites: ctx.keys.site.clone(),
        uptime_s: c.started.elapsed().as_secs_f64(),
        frames: stats.frames,
        oldest_capture_ns: stats.oldest_ns.unwrap_or(0),
        newest_capture_ns: stats.newest_ns.unwrap_or(0),
        file_bytes: store.file_bytes(),
        received: c.received.load(Ordering::Relaxed),
        committed: c.committed.load(Ordering::Relaxed),
        deleted: c.deleted.load(Ordering::Relaxed),
        rejected: c.rejected(),
    };
    let key = ctx.keys.recorder_status(&ctx.cfg.name);
    let _ = tx.blocking_send(Ok((key, wire::encode(&st))));
    Ok(())
}
