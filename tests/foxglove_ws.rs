//! The monitor's live Foxglove server (`eagermot-monitor --foxglove`, issue 16 item 2): a
//! client speaking `foxglove.websocket.v1` gets the server info and the channels, subscribes to
//! a site's tracks and receives each frame as a `foxglove.SceneUpdate` in a message-data frame.

mod common;

use common::net::*;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;

fn frame(step: u64, n: usize) -> eagermot::net::wire::TrackFrame {
    let tracks = (0..n)
        .map(|k| track_msg(100 + k as u64, "car", [10.0 + 5.0 * k as f64, 2.0, 0.5]))
        .collect();
    track_frame("a", step, 5_000_000_000 + step, tracks)
}

#[test]
fn a_foxglove_client_subscribes_to_a_sites_tracks() {
    let out = common::temp_dir("foxglove-ws");
    let port = free_port();
    let mut args = zenoh_flags("*", Some(port), &[]);
    args.extend(strings(&[
        "--foxglove",
        "127.0.0.1:0",
        "--quiet",
        "--duration-s",
        "120",
    ]));
    let mut monitor = Proc::spawn(MONITOR, &args, &out.join("monitor.log"));
    let mut lines = BufReader::new(monitor.child.stdout.take().expect("stdout")).lines();
    let addr = loop {
        let l = lines.next().expect("a line").expect("stdout");
        if let Some(rest) = l.strip_prefix("foxglove server: ws://") {
            break rest.trim_end_matches('/').to_string();
        }
    };
    let stream = TcpStream::connect(&addr).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .expect("timeout");
    let mut req = format!("ws://{addr}/")
        .into_client_request()
        .expect("request");
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().expect("header"),
    );
    let (mut ws, resp) = tungstenite::client::client(req, stream).expect("handshake");
    assert_eq!(
        resp.headers()
            .get("sec-websocket-protocol")
            .map(|v| v.as_bytes()),
        Some(&b"foxglove.websocket.v1"[..])
    );
    let mut text = || -> Value {
        loop {
            if let tungstenite::Message::Text(t) = ws.read().expect("a message") {
                return serde_json::from_str(t.as_str()).expect("JSON");
            }
        }
    };
    let (info, first) = (text(), text());
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(first, json!({"op": "advertise", "channels": []}));

    let rt = runtime();
    let s = rt.block_on(session("foxglove-test", port));
    let publish = |step: u64| {
        rt.block_on(async {
            let bytes = eagermot::net::wire::encode(&frame(step, 3));
            let keys = eagermot::net::Keys::new("eagermot", "a");
            ztimeout!(s.put(keys.tracks(), bytes)).expect("put");
        })
    };
    // The site's channels are advertised with its first frame.
    publish(0);
    let t0 = Instant::now();
    let channels = loop {
        assert!(t0.elapsed() < Duration::from_secs(20), "no advertise");
        if let tungstenite::Message::Text(t) = ws.read().expect("a message") {
            let v: Value = serde_json::from_str(t.as_str()).expect("JSON");
            if v["op"] == "advertise" {
                break v["channels"].as_array().expect("channels").clone();
            }
        }
    };
    let topics: Vec<&str> = channels
        .iter()
        .filter_map(|c| c["topic"].as_str())
        .collect();
    assert_eq!(topics, ["/a/tracks", "/a/transforms", "/a/status"]);
    assert_eq!(channels[0]["schemaName"], "foxglove.SceneUpdate");
    assert_eq!(channels[0]["encoding"], "json");
    let tracks_channel = channels[0]["id"].clone();
    let sub =
        json!({"op": "subscribe", "subscriptions": [{"id": 42, "channelId": tracks_channel}]});
    ws.send(tungstenite::Message::text(sub.to_string()))
        .expect("subscribe");

    // Frames arrive as message data on subscription 42 (the first may be one sent before the
    // subscription, still queued for this client when it took effect).
    let t0 = Instant::now();
    let mut step = 1;
    let (time, body) = loop {
        assert!(t0.elapsed() < Duration::from_secs(20), "no message data");
        publish(step);
        step += 1;
        match ws.read() {
            Ok(tungstenite::Message::Binary(b)) => {
                assert_eq!(b[0], 1, "opcode");
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().expect("4")), 42);
                let time = u64::from_le_bytes(b[5..13].try_into().expect("8"));
                let body: Value = serde_json::from_slice(&b[13..]).expect("JSON payload");
                break (time, body);
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => panic!("{e}"),
        }
    };
    assert!(
        (5_000_000_000..5_000_000_000 + step).contains(&time),
        "time {time}"
    );
    let entities = body["entities"].as_array().expect("entities");
    assert_eq!(entities.len(), 3, "{body}");
    assert_eq!(entities[0]["id"], "track-100");
    monitor.kill();
}
