//! The floor of the networked pipeline's latency: `cargo bench --bench hop`.
//!
//! Two processes on loopback, Zenoh peers connected directly (no scouting). The first publishes
//! a message and waits for the answer; the second, the relay, answers each message it receives
//! by publishing it again on another key. A round trip is therefore the shape of a step of the
//! networked tracker with no tracking in it: sensor → tracker (hop 1, a wake-up of the relay)
//! → monitor (hop 2, a wake-up of the first process), the latency the scale bench measures
//! from the last input published to the monitor receiving the track frame.
//!
//! Each variant sends `EAGERMOT_HOP_N` messages (default 2000) one at a time,
//! `EAGERMOT_HOP_GAP_MS` apart (default 1 ms; 100 is a tracker's pace at 10 Hz, the machine
//! idle between messages: a step at a time, not a flood), and prints p50 / p99 / max of the round trip:
//! - payload 200 B or 20 kB (a one-box batch; a 100-track frame);
//! - the relay answering from Zenoh's callback, or handing the sample to a Tokio task first (as
//!   the tracker does: its callback queues the batch and the tracking task publishes);
//! - Zenoh's default transport, or its low-latency transport (`transport/unicast/lowlatency`
//!   with `qos/enabled: false`; docs/wire.md says why a tracker does not ship with it).
//!
//! Congestion control is Drop, as for the nodes' publishers.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

const PING: &str = "eagermot/bench/hop/ping";
const PONG: &str = "eagermot/bench/hop/pong";

/// One variant of the measurement.
#[derive(Debug, Clone, Copy)]
struct Variant {
    payload: usize,
    via_task: bool,
    lowlatency: bool,
}

/// A Zenoh configuration for loopback: a peer, listening on or connecting to `port`.
fn config(port: u16, listen: bool, lowlatency: bool) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    let endpoint = format!("[\"tcp/127.0.0.1:{port}\"]");
    let sets = [
        ("mode", "\"peer\"".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        (
            if listen {
                "listen/endpoints"
            } else {
                "connect/endpoints"
            },
            endpoint,
        ),
        ("transport/unicast/lowlatency", lowlatency.to_string()),
        ("transport/unicast/qos/enabled", (!lowlatency).to_string()),
    ];
    for (k, v) in sets {
        c.insert_json5(k, &v)
            .unwrap_or_else(|e| panic!("zenoh config {k}: {e}"));
    }
    c
}

/// The relay: answers every ping with a pong carrying the same payload, until killed.
async fn relay(port: u16, v: Variant) {
    let session = zenoh::open(config(port, true, v.lowlatency))
        .await
        .unwrap_or_else(|e| panic!("relay: {e}"));
    let publisher = session
        .declare_publisher(PONG)
        .congestion_control(CongestionControl::Drop)
        .await
        .unwrap_or_else(|e| panic!("relay: {e}"));
    if v.via_task {
        let (tx, mut rx) = tokio::sync::mpsc::channel::<zenoh::bytes::ZBytes>(64);
        let _sub = session
            .declare_subscriber(PING)
            .callback(move |s| {
                let _ = tx.try_send(s.payload().clone());
            })
            .await
            .unwrap_or_else(|e| panic!("relay: {e}"));
        while let Some(p) = rx.recv().await {
            let _ = publisher.put(p).await;
        }
    } else {
        let _sub = session
            .declare_subscriber(PING)
            .callback(move |s| {
                let _ = publisher.put(s.payload().clone()).wait();
            })
            .await
            .unwrap_or_else(|e| panic!("relay: {e}"));
        std::future::pending::<()>().await;
    }
}

/// Starts this executable again as the relay of `v` on `port`.
fn spawn_relay(port: u16, v: Variant) -> Child {
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("{e}"));
    Command::new(exe)
        .env(
            "EAGERMOT_HOP_RELAY",
            format!("{port},{},{},{}", v.payload, v.via_task, v.lowlatency),
        )
        .stdout(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("relay: {e}"))
}

/// The relay's variant from its environment variable.
fn relay_args(s: &str) -> (u16, Variant) {
    let f: Vec<&str> = s.split(',').collect();
    let parse = |k: usize| f.get(k).copied().unwrap_or_default();
    (
        parse(0).parse().unwrap_or_else(|e| panic!("{s}: {e}")),
        Variant {
            payload: parse(1).parse().unwrap_or_else(|e| panic!("{s}: {e}")),
            via_task: parse(2) == "true",
            lowlatency: parse(3) == "true",
        },
    )
}

/// Round trips of `n` messages through a relay of `v`, in µs, sorted.
async fn measure(v: Variant, n: usize, gap: Duration) -> Vec<f64> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut child = spawn_relay(port, v);
    let session = loop {
        tokio::time::sleep(Duration::from_millis(100)).await;
        if let Ok(s) = zenoh::open(config(port, false, v.lowlatency)).await {
            break s;
        }
    };
    let publisher = session
        .declare_publisher(PING)
        .congestion_control(CongestionControl::Drop)
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let pongs = session
        .declare_subscriber(PONG)
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    let payload = vec![7u8; v.payload];
    // Until the relay answers (its subscriber declared and seen here).
    let t0 = Instant::now();
    loop {
        let _ = publisher.put(payload.clone()).await;
        if tokio::time::timeout(Duration::from_millis(200), pongs.recv_async())
            .await
            .is_ok()
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the relay never answered"
        );
    }
    let mut rtt = Vec::with_capacity(n);
    while rtt.len() < n {
        tokio::time::sleep(gap).await;
        while pongs.try_recv().ok().flatten().is_some() {}
        let s = Instant::now();
        let _ = publisher.put(payload.clone()).await;
        match tokio::time::timeout(Duration::from_secs(1), pongs.recv_async()).await {
            Ok(Ok(_)) => rtt.push(s.elapsed().as_secs_f64() * 1e6),
            _ => eprintln!("a message was lost ({v:?})"),
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    rtt.sort_by(f64::total_cmp);
    rtt
}

fn main() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    if let Ok(s) = std::env::var("EAGERMOT_HOP_RELAY") {
        let (port, v) = relay_args(&s);
        rt.block_on(relay(port, v));
        return;
    }
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let n: usize = std::env::var("EAGERMOT_HOP_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let gap = Duration::from_millis(
        std::env::var("EAGERMOT_HOP_GAP_MS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(1),
    );
    println!("| transport | relay answers from | payload | round trip p50 | p99 | max |");
    println!("|---|---|---:|---:|---:|---:|");
    for lowlatency in [false, true] {
        for via_task in [false, true] {
            for payload in [200, 20_000] {
                let v = Variant {
                    payload,
                    via_task,
                    lowlatency,
                };
                let r = rt.block_on(measure(v, n, gap));
                let q = |p: f64| r[((r.len() - 1) as f64 * p).round() as usize];
                println!(
                    "| {} | {} | {payload} B | {:.0} µs | {:.0} µs | {:.0} µs |",
                    if lowlatency { "low-latency" } else { "default" },
                    if via_task {
                        "a Tokio task"
                    } else {
                        "the callback"
                    },
                    q(0.5),
                    q(0.99),
                    r[r.len() - 1]
                );
            }
        }
    }
}
