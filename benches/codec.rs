//! The wire codec's cost per message: `cargo bench --bench codec`.
//!
//! Encodes and decodes (with the tracker's checks, `wire::decode` and the default limits) a
//! LiDAR batch of 100 boxes, a camera batch of 100 boxes and a track frame of 100 tracks, each
//! `EAGERMOT_BENCH_CODEC_N` times (default 20 000) on one thread, and prints the median of
//! five rounds in µs per message, with the message's size.

use eagermot::net::wire::{
    self, Box2DMsg, Box3DMsg, Boxes2DBatch, Boxes3DBatch, Limits, Message, Pose, SCHEMA_VERSION,
    TrackFrame, TrackMsg, UpdateMsg,
};
use std::time::Instant;

fn lidar(n: usize) -> Boxes3DBatch {
    Boxes3DBatch {
        version: SCHEMA_VERSION,
        sensor: "velodyne".into(),
        seq: 12_345,
        capture_ns: 1_600_000_000_123_456_789,
        frame_id: "base_link".into(),
        pose_frame: None,
        ego_pose: Pose::IDENTITY,
        boxes: (0..n)
            .map(|k| Box3DMsg {
                class: "car".into(),
                score: 0.5 + k as f64 * 1e-3,
                center: [10.0 + k as f64 * 0.37, -2.0 + k as f64 * 0.11, 0.8],
                size: [4.2, 1.8, 1.5],
                yaw: 0.1 + k as f64 * 0.01,
                velocity: None,
            })
            .collect(),
    }
}

fn camera(n: usize) -> Boxes2DBatch {
    Boxes2DBatch {
        version: SCHEMA_VERSION,
        sensor: "cam_front".into(),
        seq: 12_345,
        capture_ns: 1_600_000_000_123_456_789,
        boxes: (0..n)
            .map(|k| Box2DMsg {
                class: "pedestrian".into(),
                score: 0.5 + k as f64 * 1e-3,
                bbox: [10.0 + k as f64, 20.0, 110.5 + k as f64, 90.25],
                mask: None,
            })
            .collect(),
    }
}

fn tracks(n: usize) -> TrackFrame {
    TrackFrame {
        version: SCHEMA_VERSION,
        site: "site-1".into(),
        step: 12_345,
        capture_ns: 1_600_000_000_123_456_789,
        lidar_seq: Some(12_345),
        cameras: vec!["cam_front".into()],
        frame_id: "world".into(),
        ego_pose: Pose::IDENTITY,
        tracks: (0..n)
            .map(|k| TrackMsg {
                id: 1_000 + k as u64,
                class: "car".into(),
                score: 0.9,
                confirmed: true,
                center: [10.0 + k as f64 * 0.37, -2.0, 0.8],
                size: [4.2, 1.8, 1.5],
                yaw: 0.1,
                velocity: [5.0, 0.1, 0.0],
                hits: 12,
                age: 14,
                time_since_update: 0,
                time_since_2d_update: 0,
                update: UpdateMsg::ThreeD,
                camera: Some("cam_front".into()),
                bbox2d: Some([10.0, 20.0, 110.0, 90.0]),
                source: None,
                position_sigma: None,
            })
            .collect(),
        late: Vec::new(),
        map: None,
    }
}

/// Median over five rounds of `n` calls, µs per call.
fn time_us(n: usize, mut f: impl FnMut()) -> f64 {
    let mut rounds: Vec<f64> = (0..5)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..n {
                f();
            }
            t0.elapsed().as_secs_f64() * 1e6 / n as f64
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    rounds[2]
}

fn measure<M: Message + PartialEq + std::fmt::Debug>(what: &str, m: &M, n: usize) {
    let bytes = wire::encode(m);
    let limits = Limits::default();
    let back: M = wire::decode(&bytes, &limits).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_eq!(&back, m, "{what} round trip");
    let enc = time_us(n, || {
        std::hint::black_box(wire::encode(std::hint::black_box(m)));
    });
    let dec = time_us(n, || {
        let r: Result<M, _> = wire::decode(std::hint::black_box(&bytes), &limits);
        std::hint::black_box(r.is_ok());
    });
    println!(
        "{what} ({} bytes): encode {enc:.2} µs, decode {dec:.2} µs",
        bytes.len()
    );
}

/// The time to reject `bytes` as a LiDAR batch (the decoder's two readers both fail on it:
/// minicbor-serde first, then ciborium, which names the error).
fn measure_rejected(what: &str, bytes: &[u8], n: usize) {
    let limits = Limits::default();
    assert!(
        wire::decode::<Boxes3DBatch>(bytes, &limits).is_err(),
        "{what}: must be rejected"
    );
    let dec = time_us(n, || {
        let r: Result<Boxes3DBatch, _> = wire::decode(std::hint::black_box(bytes), &limits);
        std::hint::black_box(r.is_err());
    });
    println!("{what} ({} bytes): rejected in {dec:.2} µs", bytes.len());
}

fn main() {
    // A test runner listing the targets (`cargo nextest run --all-targets`): no tests here.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let n: usize = std::env::var("EAGERMOT_BENCH_CODEC_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_000);
    measure("LiDAR batch, 100 boxes", &lidar(100), n);
    measure("camera batch, 100 boxes", &camera(100), n);
    measure("track frame, 100 tracks", &tracks(100), n);
    measure("LiDAR batch, 1 box", &lidar(1), n);
    // Malformed payloads: cut by its last byte (both readers read it all), and its first
    // byte not a map (both stop at once).
    let whole = wire::encode(&lidar(100));
    measure_rejected(
        "LiDAR batch, 100 boxes, last byte cut",
        &whole[..whole.len() - 1],
        n,
    );
    let mut bad_head = whole.clone();
    bad_head[0] = 0x00;
    measure_rejected("LiDAR batch, 100 boxes, first byte 0", &bad_head, n);
}
