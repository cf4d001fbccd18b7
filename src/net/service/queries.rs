//! The service's queryables: `tracks` (a selection of the recent track frames), `tracks/<id>`
//! (one track's history) and `status`, answered from [`Shared`].

use super::state::Shared;
use crate::error::{Error, Result};
use crate::net::keys::Keys;
use crate::net::query::TrackQuery;
use crate::net::wire::{self, SCHEMA_VERSION, TrackHistory};
use std::sync::{Arc, Mutex};
use tokio::task::JoinHandle;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{Query, Queryable};

/// A declared queryable whose queries arrive on a channel.
type Channel = Queryable<FifoChannelHandler<Query>>;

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
pub async fn spawn_queryables(
    session: &zenoh::Session,
    keys: &Keys,
    shared: Arc<Mutex<Shared>>,
) -> Result<Queryables> {
    let declare =
        |key: String| async move { session.declare_queryable(key).await.map_err(Error::zenoh) };
    let tracks = declare(keys.tracks()).await?;
    let track = declare(keys.track("*")).await?;
    let status = declare(keys.status()).await?;
    Ok(Queryables(vec![
        tokio::spawn(serve_tracks(tracks, keys.tracks(), shared.clone())),
        tokio::spawn(serve_track(track, keys.clone(), shared.clone())),
        tokio::spawn(serve_status(status, keys.status(), shared)),
    ]))
}

/// `tracks?class=…;since=…`: the selected track frames, each filtered, one reply per frame;
/// a selector that does not parse gets an error reply.
async fn serve_tracks(q: Channel, key: String, sh: Arc<Mutex<Shared>>) {
    while let Ok(query) = q.recv_async().await {
        let parsed = TrackQuery::parse(query.parameters().iter());
        let replies: std::result::Result<Vec<Vec<u8>>, String> = parsed.map(|tq| {
            sh.lock()
                .map(|s| {
                    tq.select(s.history.frames())
                        .into_iter()
                        .map(|f| wire::encode(&tq.filter(f)))
                        .collect()
                })
                .unwrap_or_default()
        });
        match replies {
            Ok(rs) => {
                for r in rs {
                    let _ = query
                        .reply(&key, r)
                        .encoding(Encoding::APPLICATION_CBOR)
                        .await;
                }
            }
            Err(e) => {
                let _ = query.reply_err(e).await;
            }
        }
    }
}

/// `tracks/<id>`: that track's recent history; `tracks/*`: every track of the latest frame.
async fn serve_track(q: Channel, k: Keys, sh: Arc<Mutex<Shared>>) {
    while let Ok(query) = q.recv_async().await {
        let last = query.key_expr().as_str().rsplit('/').next();
        let last = last.unwrap_or("").to_string();
        let ids: Vec<u64> = match last.parse::<u64>() {
            Ok(id) => vec![id],
            Err(_) if !last.contains('*') => {
                let _ = query.reply_err(format!("not a track id: {last:?}")).await;
                continue;
            }
            Err(_) => sh
                .lock()
                .map(|s| {
                    s.history
                        .frames()
                        .back()
                        .map(|f| f.tracks.iter().map(|t| t.id).collect())
                        .unwrap_or_default()
                })
                .unwrap_or_default(),
        };
        for id in ids {
            let entries = sh.lock().map(|s| s.history.track(id)).unwrap_or_default();
            if entries.is_empty() {
                continue;
            }
            let h = TrackHistory {
                version: SCHEMA_VERSION,
                site: k.site.clone(),
                id,
                entries,
            };
            let _ = query
                .reply(k.track(&id.to_string()), wire::encode(&h))
                .encoding(Encoding::APPLICATION_CBOR)
                .await;
        }
    }
}

/// `status`: the latest status.
async fn serve_status(q: Channel, key: String, sh: Arc<Mutex<Shared>>) {
    while let Ok(query) = q.recv_async().await {
        let bytes = sh
            .lock()
            .map(|s| wire::encode(&s.status))
            .unwrap_or_default();
        let _ = query
            .reply(&key, bytes)
            .encoding(Encoding::APPLICATION_CBOR)
            .await;
    }
}
