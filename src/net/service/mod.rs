//! The tracker service: subscribes to its site's `lidar/*/boxes3d` and `camera/*/boxes2d`,
//! synchronises by capture time, runs the tracker, publishes a track frame per step on
//! `tracks`, and answers queries on `tracks`, `tracks/<id>` and `status` from a bounded
//! history. Bad input never stops it: every rejected message is counted by kind in the status
//! and logged at a bounded rate.
//!
//! By concern: `config` (the node's settings), `inputs` (subscriptions, decoding, the
//! synchroniser's inputs), `state` (cameras, rejections, latencies, stepping the tracker),
//! `queries` (the queryables), and here the loop that ties them together.

mod config;
pub mod frames;
mod inputs;
mod queries;
pub mod remote;
mod state;

pub use config::{ServiceConfig, ServiceParams};

use crate::error::{Error, Result};
use crate::net::keys::Keys;
use crate::net::wire;
use inputs::{Inputs, ask_calib};
use queries::spawn_queryables;
use state::{Shared, State, wall_ns};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;

/// The service's fixed limits, in one place.
mod limits {
    use std::time::Duration;

    /// Cameras one tracker takes at most; more calibrations are rejected.
    pub const MAX_CAMERAS: usize = 64;
    /// Sensor names remembered at most (liveliness tokens, calibration requests).
    pub const MAX_SENSOR_NAMES: usize = 1000;
    /// Latencies kept for the status percentiles.
    pub const MAX_LATENCIES: usize = 10_000;
    /// The data queue holds at least this many messages, whatever `[service] queue` says.
    pub const MIN_QUEUE: usize = 16;
    /// An uncalibrated camera's calibration is asked for at most this often.
    pub const CALIB_RETRY: Duration = Duration::from_secs(2);
    /// How long a calibration query waits for replies.
    pub const CALIB_QUERY_TIMEOUT: Duration = Duration::from_secs(2);
    /// The loop wakes at least this often (status refresh, camera time-outs).
    pub const TICK: Duration = Duration::from_millis(200);
}

/// A running tracker service; dropping it does not stop it: call [`TrackerService::stop`].
pub struct TrackerService {
    stop: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<()>>,
}

impl TrackerService {
    /// Declares everything on `session` and starts the service's tasks.
    pub async fn start(session: zenoh::Session, keys: Keys, cfg: ServiceConfig) -> Result<Self> {
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(run(session, keys, cfg, stop_rx));
        Ok(Self { stop, task })
    }

    /// Stops the service and waits for it.
    pub async fn stop(self) -> Result<()> {
        let _ = self.stop.send(true);
        self.join().await
    }

    /// Waits until the service ends by itself (an error) or forever.
    pub async fn join(self) -> Result<()> {
        self.task.await.map_err(|e| Error::Task {
            task: "tracker",
            msg: e.to_string(),
        })?
    }
}

/// Declares the inputs, the track publisher, the liveliness token and the queryables, then
/// serves until `stop`.
async fn run(
    session: zenoh::Session,
    keys: Keys,
    cfg: ServiceConfig,
    stop: tokio::sync::watch::Receiver<bool>,
) -> Result<()> {
    let max_bytes = cfg.limits().max_bytes;
    let remote = cfg.remote.tracks.as_deref();
    let inputs = Inputs::declare(&session, &keys, cfg.service.queue, max_bytes, remote).await?;
    // Drop, never Block: a subscriber that stops reading (a stuck monitor) must not stall the
    // tracker. With Block a put waits while that subscriber's link queue is full (up to
    // Zenoh's `wait_before_close`, 5 s, then the link is closed); with Drop it waits at most
    // `wait_before_drop` (1 ms) and the frame is dropped for that subscriber only. Drop is
    // Zenoh's default for puts; it is set here so that it is not changed by accident
    // (tests/net_faults.rs, a monitor that stops reading for 10 s).
    let publisher = session
        .declare_publisher(keys.tracks())
        .encoding(Encoding::APPLICATION_CBOR)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .await
        .map_err(Error::zenoh)?;
    let _token = session
        .liveliness()
        .declare_token(keys.alive("tracker", &cfg.service.name))
        .await
        .map_err(Error::zenoh)?;
    let first_id = cfg
        .service
        .first_track_id
        .unwrap_or_else(|| (wall_ns() / 1_000_000) << 20);
    let shared = Arc::new(Mutex::new(Shared::new(
        &keys.site,
        cfg.service.history_frames,
    )));
    let _queryables = spawn_queryables(&session, &keys, shared.clone()).await?;
    let mut st = State::new(&cfg, keys.clone(), inputs.overflow.clone(), first_id);
    ask_calib(&session, &keys, "*", &inputs.control_tx);
    tracing::info!("tracker {} serving {}", cfg.service.name, keys.tracks());
    serve(&session, &mut st, inputs, &publisher, &shared, stop).await;
    Ok(())
}

/// The loop: each input or control event into the state, then every step that is ready
/// published, then the status refreshed for the queryables.
async fn serve(
    session: &zenoh::Session,
    st: &mut State,
    mut inputs: Inputs,
    publisher: &zenoh::pubsub::Publisher<'_>,
    shared: &Mutex<Shared>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) {
    let mut tick = tokio::time::interval(limits::TICK);
    loop {
        let sleep_until = st
            .sync
            .next_deadline()
            .map(tokio::time::Instant::from_std)
            .unwrap_or_else(|| tokio::time::Instant::now() + Duration::from_secs(3600));
        let ask = tokio::select! {
            _ = stop.changed() => break,
            _ = tick.tick() => None,
            _ = tokio::time::sleep_until(sleep_until) => None,
            c = inputs.control.recv() => match c {
                Some(c) => st.on_control(c),
                None => break,
            },
            m = inputs.data.recv() => match m {
                Some(m) => st.on_input(m),
                None => break,
            },
        };
        if let Some(sensor) = ask {
            ask_calib(session, &st.keys, &sensor, &inputs.control_tx);
        }
        publish_steps(st, publisher, shared).await;
        let status = st.status(Instant::now());
        if let Ok(mut sh) = shared.lock() {
            sh.status = status;
        }
    }
}

/// Steps the tracker on every synchronised frame that is ready, publishes each track frame,
/// records its latency and keeps it in the history.
async fn publish_steps(
    st: &mut State,
    publisher: &zenoh::pubsub::Publisher<'_>,
    shared: &Mutex<Shared>,
) {
    while let Some(frame) = st.sync.poll(Instant::now()) {
        let last_arrival = frame.last_arrival;
        let tf = st.step(frame);
        if let Err(e) = publisher.put(wire::encode(&tf)).await {
            tracing::warn!("publishing track frame: {e}");
        }
        let latency = Instant::now().saturating_duration_since(last_arrival);
        st.latencies.push(latency.as_secs_f64() * 1e3);
        if let Ok(mut sh) = shared.lock() {
            sh.history.push(tf);
        }
    }
}
