//! A live Foxglove WebSocket server (`eagermot-monitor --foxglove ADDR`, docs/wire.md §9.1):
//! Foxglove's app connects to it and shows what the monitor receives as it comes, with the
//! channels and JSON schemas of the MCAP recordings (`crate::net::mcap`).
//!
//! The protocol is Foxglove's `foxglove.websocket.v1` (the ws-protocol specification), the
//! server side of its core: on connection a `serverInfo` and an `advertise` of every channel
//! known; an `advertise` of a site's three channels when the site first appears; the client's
//! `subscribe` and `unsubscribe`; and a binary message-data frame (opcode 1, subscription id,
//! time in ns, the JSON message) per message on a subscribed channel. No optional capability.

use crate::error::{Error, Result};
use crate::net::keys::Keys;
use crate::net::mcap::{frame_transform, scene_update, schemas, topics};
use crate::net::monitor::query_status;
use crate::net::wire::{self, Limits, TrackFrame};
use axum::extract::State;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use serde_json::{Value, json};
use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::broadcast;

/// The subprotocol of the Foxglove WebSocket protocol, version 1.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Messages queued per client before a slow one starts to lose them.
const QUEUE: usize = 256;
/// How often the sites' status is asked and sent on their status channels.
const STATUS_EVERY: Duration = Duration::from_secs(2);

/// What the server sends every client.
#[derive(Debug, Clone)]
enum Out {
    /// An `advertise` of these channels (JSON text).
    Advertise(Arc<str>),
    /// A message on a channel: its id, time (ns) and JSON payload.
    Data(u32, u64, Arc<[u8]>),
}

/// The channels advertised so far: per site the ids of its three, and their descriptions.
#[derive(Default)]
struct Channels {
    by_site: BTreeMap<String, [u32; 3]>,
    all: Vec<Value>,
}

struct Hub {
    channels: Mutex<Channels>,
    out: broadcast::Sender<Out>,
}

impl Hub {
    fn channels(&self) -> std::sync::MutexGuard<'_, Channels> {
        // Every change is one insert and one push: a poisoned lock holds a consistent map.
        self.channels.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The ids of `site`'s channels, advertised to every client when the site is new.
    fn site_channels(&self, site: &str) -> [u32; 3] {
        let mut ch = self.channels();
        if let Some(ids) = ch.by_site.get(site) {
            return *ids;
        }
        let first = ch.all.len() as u32 + 1;
        let ids = [first, first + 1, first + 2];
        let new: Vec<Value> = topics(site)
            .into_iter()
            .zip(schemas())
            .zip(ids)
            .map(|((topic, (name, schema)), id)| {
                json!({
                    "id": id, "topic": topic, "encoding": "json",
                    "schemaName": name, "schema": schema.to_string(), "schemaEncoding": "jsonschema",
                })
            })
            .collect();
        ch.all.extend(new.iter().cloned());
        ch.by_site.insert(site.to_string(), ids);
        drop(ch);
        let _ = self.out.send(Out::Advertise(advertise(&new).into()));
        ids
    }

    fn send(&self, channel: u32, time_ns: u64, body: &Value) {
        let _ = (self.out).send(Out::Data(
            channel,
            time_ns,
            body.to_string().into_bytes().into(),
        ));
    }

    fn add_frame(&self, f: &TrackFrame) {
        let [tracks, transforms, _] = self.site_channels(&f.site);
        self.send(tracks, f.capture_ns, &scene_update(f));
        self.send(transforms, f.capture_ns, &frame_transform(f));
    }
}

fn advertise(channels: &[Value]) -> String {
    json!({ "op": "advertise", "channels": channels }).to_string()
}

/// A running Foxglove WebSocket server; stopped when dropped.
pub struct FoxgloveServer {
    addr: SocketAddr,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl FoxgloveServer {
    /// Subscribes to the track frames of `keys` (a site or `*`), asks the status every 2 s,
    /// and serves Foxglove's clients on `addr` (port 0: any free port).
    pub async fn start(session: &zenoh::Session, keys: &Keys, addr: SocketAddr) -> Result<Self> {
        let (out, _) = broadcast::channel(QUEUE);
        let hub = Arc::new(Hub {
            channels: Mutex::new(Channels::default()),
            out,
        });
        let h = hub.clone();
        let sub = session
            .declare_subscriber(keys.tracks())
            .callback(move |s: zenoh::sample::Sample| {
                // A frame that does not decode is left out (`--web` counts them).
                if let Ok(f) =
                    wire::decode::<TrackFrame>(&s.payload().to_bytes(), &Limits::default())
                {
                    h.add_frame(&f);
                }
            })
            .await
            .map_err(Error::zenoh)?;
        let router = axum::Router::new()
            .route("/", axum::routing::get(upgrade))
            .with_state(hub.clone());
        let (addr, server) = crate::net::web::serve_http(addr, router, "foxglove server").await?;
        let status = tokio::spawn(poll_status(session.clone(), keys.clone(), hub));
        Ok(Self {
            addr,
            tasks: vec![server, status],
            _sub: sub,
        })
    }

    /// With an address, [`FoxgloveServer::start`], printing `foxglove server: ws://…/`.
    pub async fn start_if(
        session: &zenoh::Session,
        keys: &Keys,
        addr: Option<SocketAddr>,
    ) -> Result<Option<Self>> {
        let Some(addr) = addr else { return Ok(None) };
        let s = Self::start(session, keys, addr).await?;
        println!("foxglove server: ws://{}/", s.addr);
        Ok(Some(s))
    }
}

impl Drop for FoxgloveServer {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

async fn poll_status(session: zenoh::Session, keys: Keys, hub: Arc<Hub>) {
    let mut tick = tokio::time::interval(STATUS_EVERY);
    loop {
        tick.tick().await;
        for st in query_status(&session, &keys, Duration::from_secs(1))
            .await
            .unwrap_or_default()
        {
            let [_, _, status] = hub.site_channels(&st.site);
            if let Ok(body) = serde_json::to_value(&st) {
                hub.send(status, crate::net::clock::wall_ns(), &body);
            }
        }
    }
}

async fn upgrade(State(hub): State<Arc<Hub>>, ws: WebSocketUpgrade) -> Response {
    ws.protocols([SUBPROTOCOL])
        .on_upgrade(move |socket| serve_client(socket, hub))
}

/// One client: the server info and the channels, then its subscriptions served until it
/// goes. A client that falls more than the queue behind loses the oldest messages.
async fn serve_client(mut socket: WebSocket, hub: Arc<Hub>) {
    let mut rx = hub.out.subscribe();
    let known = advertise(&hub.channels().all);
    let info = json!({
        "op": "serverInfo", "name": concat!("eagermot ", env!("CARGO_PKG_VERSION")),
        "capabilities": [], "sessionId": crate::net::clock::wall_ns().to_string(),
    });
    for text in [info.to_string(), known] {
        if socket.send(Message::Text(text.into())).await.is_err() {
            return;
        }
    }
    // channel id → subscription id
    let mut subs: HashMap<u32, u32> = HashMap::new();
    loop {
        tokio::select! {
            m = socket.recv() => match m {
                Some(Ok(Message::Text(t))) => client_request(&t, &mut subs),
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            },
            o = rx.recv() => {
                let msg = match o {
                    Ok(Out::Advertise(text)) => Message::Text((*text).into()),
                    Ok(Out::Data(channel, time, payload)) => match subs.get(&channel) {
                        Some(&sub) => Message::Binary(message_data(sub, time, &payload).into()),
                        None => continue,
                    },
                    Err(broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(broadcast::error::RecvError::Closed) => return,
                };
                if socket.send(msg).await.is_err() {
                    return;
                }
            }
        }
    }
}

/// A client's `subscribe` or `unsubscribe`; anything else (or malformed) is ignored.
fn client_request(text: &str, subs: &mut HashMap<u32, u32>) {
    let Ok(v) = serde_json::from_str::<Value>(text) else {
        return;
    };
    let id = |x: &Value| x.as_u64().and_then(|n| u32::try_from(n).ok());
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                if let (Some(sub), Some(channel)) = (id(&s["id"]), id(&s["channelId"])) {
                    subs.insert(channel, sub);
                }
            }
        }
        Some("unsubscribe") => {
            for sub in v["subscriptionIds"].as_array().into_iter().flatten() {
                if let Some(sub) = id(sub) {
                    subs.retain(|_, s| *s != sub);
                }
            }
        }
        _ => {}
    }
}

/// The binary message-data frame: opcode 1, subscription id and time little-endian, payload.
fn message_data(sub: u32, time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(13 + payload.len());
    out.push(1);
    out.extend_from_slice(&sub.to_le_bytes());
    out.extend_from_slice(&time_ns.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_frame_is_opcode_subscription_time_payload() {
        let m = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(m[0], 1);
        assert_eq!(&m[1..5], &[7, 0, 0, 0]);
        assert_eq!(&m[5..13], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&m[13..], b"{}");
    }

    #[test]
    fn subscriptions_follow_the_client() {
        let mut subs = HashMap::new();
        client_request(
            r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":5}]}"#,
            &mut subs,
        );
        assert_eq!(subs.get(&3), Some(&0));
        assert_eq!(subs.get(&5), Some(&1));
        client_request(r#"{"op":"unsubscribe","subscriptionIds":[0]}"#, &mut subs);
        assert_eq!(subs.get(&3), None);
        // Malformed requests change nothing.
        for bad in [
            "",
            "{",
            r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":2}]}"#,
        ] {
            client_request(bad, &mut subs);
        }
        assert_eq!(subs.len(), 1);
    }
}
