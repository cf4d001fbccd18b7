//! Times the recorder's database (src/net/recorder/store.rs) on synthetic track frames of 20
//! tracks each: inserts in the writer's batches (5 frames: 0.5 s at 10 Hz, one transaction
//! each), the file's size, a window query (read, decode, filter, encode as the queryable
//! does), a track's history, and the retention cutting the file to a tenth.
//!
//! `cargo run --example recorder_bench [FRAMES [BATCH]]` (default 36000 frames, one hour at
//! 10 Hz, in batches of 5; a fleet of 100 sites at 10 Hz gives batches of 500).

use eagermot::net::query::TrackQuery;
use eagermot::net::recorder::{NewFrame, Retention, Store, Window};
use eagermot::net::wire::{self, Limits, Pose, TrackFrame, TrackMsg, UpdateMsg};
use std::time::Instant;

const TRACKS: u64 = 20;
const PERIOD_NS: u64 = 100_000_000;

fn frame(step: u64) -> TrackFrame {
    let track = |k: u64| TrackMsg {
        id: 1_000 + (step / 50) * TRACKS + k,
        class: if k % 4 == 0 { "pedestrian" } else { "car" }.into(),
        score: 1.0 + k as f64 * 0.1,
        confirmed: true,
        center: [step as f64 * 0.1 + k as f64, k as f64 * 3.0, 0.8],
        size: [4.2, 1.8, 1.6],
        yaw: 0.1 * k as f64,
        velocity: [10.0, 0.0, 0.0],
        hits: 10,
        age: 12,
        time_since_update: 0,
        time_since_2d_update: 0,
        update: UpdateMsg::ThreeD,
        camera: Some("image_02".into()),
        bbox2d: Some([100.0, 120.0, 260.0, 210.0]),
        source: None,
        position_sigma: None,
    };
    TrackFrame {
        version: wire::SCHEMA_VERSION,
        site: "bench".into(),
        step,
        capture_ns: 1_700_000_000_000_000_000 + step * PERIOD_NS,
        lidar_seq: Some(step),
        cameras: vec!["image_02".into()],
        frame_id: "world".into(),
        ego_pose: Pose::IDENTITY,
        tracks: (0..TRACKS).map(track).collect(),
        late: vec![],
        map: None,
    }
}

fn main() -> anyhow::Result<()> {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(36_000);
    let batch: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(5);
    let dir = std::env::temp_dir().join(format!("eagermot-recorder-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let db = dir.join("bench.sqlite");
    let mut store = Store::open(&db)?;
    let rows: Vec<NewFrame> = (0..n)
        .map(|s| {
            let f = frame(s);
            NewFrame::new(&f, wire::encode(&f), 0)
        })
        .collect();
    let bytes: usize = rows.iter().map(|r| r.payload.len()).sum();
    let t = Instant::now();
    for b in rows.chunks(batch as usize) {
        store.insert(b)?;
    }
    let secs = t.elapsed().as_secs_f64();
    println!(
        "insert: {n} frames of {TRACKS} tracks ({:.0} B each) in {batch}-frame transactions: {secs:.2} s, {:.0} frames/s ({:.1} ms per commit)",
        bytes as f64 / n as f64,
        n as f64 / secs,
        secs * 1e3 / n.div_ceil(batch) as f64
    );
    let (db_bytes, wal_bytes) = store.file_sizes();
    println!(
        "file: {:.1} MiB ({:.0} B per frame), WAL {:.1} MiB",
        db_bytes as f64 / (1 << 20) as f64,
        db_bytes as f64 / n as f64,
        wal_bytes as f64 / (1 << 20) as f64
    );

    let reader = Store::open_read(&db)?;
    let start = frame(n / 2).capture_ns;
    let w = Window {
        since: start,
        until: start + 999 * PERIOD_NS,
    };
    let q = TrackQuery::parse([("class", "car")]).map_err(anyhow::Error::msg)?;
    let limits = Limits::default();
    let t = Instant::now();
    let mut replies = 0;
    reader.each_frame("bench", w, |p| {
        if let Ok(f) = wire::decode::<TrackFrame>(&p, &limits) {
            replies += usize::from(!wire::encode(&q.filter(&f)).is_empty());
        }
        true
    })?;
    println!(
        "window of 1000 frames (class=car): {:.1} ms read, decoded, filtered, encoded",
        t.elapsed().as_secs_f64() * 1e3
    );
    assert_eq!(replies, 1000);
    let t = Instant::now();
    let h = reader
        .track_frames("bench", frame(n / 2).tracks[0].id, Window::ALL, 100_000)?
        .map_err(|n| anyhow::anyhow!("{n} frames"))?;
    println!(
        "a track's history ({} frames): {:.2} ms",
        h.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let t = Instant::now();
    let stats = reader.stats()?;
    println!(
        "status (frames by site, oldest, newest): {:.1} ms, {:?}",
        t.elapsed().as_secs_f64() * 1e3,
        stats.frames
    );
    drop(reader);
    let t = Instant::now();
    let deleted = store.retain(&Retention {
        max_age_ns: None,
        max_frames: Some(n / 10),
    })?;
    let (db_bytes, wal_bytes) = store.file_sizes();
    let mib = |b: u64| b as f64 / (1 << 20) as f64;
    println!(
        "retention to {} frames: {deleted} deleted in {:.2} s, file {:.1} MiB and WAL {:.1} MiB",
        n / 10,
        t.elapsed().as_secs_f64(),
        mib(db_bytes),
        mib(wal_bytes)
    );
    // The writer's next commits: the log starts over and is cut to its size limit.
    for b in (n..n + 50)
        .map(|s| {
            let f = frame(s);
            NewFrame::new(&f, wire::encode(&f), 0)
        })
        .collect::<Vec<_>>()
        .chunks(5)
    {
        store.insert(b)?;
    }
    let (db_bytes, wal_bytes) = store.file_sizes();
    println!(
        "after 10 more commits: file {:.1} MiB and WAL {:.1} MiB",
        mib(db_bytes),
        mib(wal_bytes)
    );
    drop(store);
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}
