//! Replay nodes: a recorded or simulated sequence's 3D detections (with its ego poses) or one
//! camera's 2D detections, published as a LiDAR or camera node would, paced in real time or in lock-step
//! with the tracker (the next frame only after the tracks of the previous one are out), so that
//! a networked run is exactly reproducible.

use crate::error::{Error, Result};
use crate::net::clock::wall_ns;
use crate::net::convert::{box2d_msg, box3d_msg};
use crate::net::keys::Keys;
use crate::net::monitor::query_status;
use crate::net::publish::{CameraPublisher, LidarPublisher};
use crate::net::wire::{self, Box2DMsg, Box3DMsg, Limits, Pose, TrackFrame};
use crate::tracking::geometry::Camera;
use crate::tracking::tracker::FrameInput;
use std::time::{Duration, Instant};
use tokio::sync::mpsc;

/// How a replay is paced.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    pub sensor: String,
    /// Frames per second in real time.
    pub rate_hz: f64,
    /// Lock-step: frame N+1 only after the track frame of sweep N.
    pub lockstep: bool,
    /// Capture time of frame 0 (ns since the Unix epoch); shared by the LiDAR and camera
    /// replays of one run. Default: in lock-step a fixed time in the past
    /// ([`LOCKSTEP_EPOCH_NS`], so that runs are reproducible and never "in the future"); in
    /// real time the next whole second at least 1 s from now.
    pub epoch_ns: Option<u64>,
    /// Camera capture times are the LiDAR's plus this offset, ms (may be negative).
    pub offset_ms: f64,
    /// Plus a uniform jitter in ±this, ms.
    pub jitter_ms: f64,
    /// A random delay in [0, this] ms before each publication (mixes the arrival order of the
    /// streams without changing capture times).
    pub publish_delay_ms: f64,
    pub seed: u64,
    /// LiDAR only: wait until the tracker reports this many live cameras before frame 0.
    pub wait_cameras: usize,
    /// Give up waiting for the tracker (or a track frame in lock-step) after this.
    pub timeout: Duration,
    /// Lock-step: at least this long between two sweeps (slows a replay down, e.g. to keep it
    /// running while something else happens; the results do not change).
    pub min_interval: Duration,
    /// LiDAR only: hold a liveliness token (a detector may declare none; the tracker then
    /// learns of a restart from the sequence numbers alone).
    pub liveliness: bool,
    /// The node's clock runs fast by this many ms per minute from frame 0 (negative: slow): a
    /// batch taken at time t is stamped t + drift·(t − epoch)/60 s. It is still published at
    /// t (fault injection: a sensor whose clock drifts).
    pub clock_drift_ms_per_min: f64,
    /// Camera only: a burst of its rate (fault injection), see [`Burst`].
    pub burst: Option<Burst>,
    /// LiDAR only, lock-step: before sweep N, wait until the tracker has taken N + 1 track
    /// frames of this remote site (`[remote] tracks`), so that each step uses the other
    /// site's frame of the same time, as an offline run does.
    pub wait_remote: Option<String>,
    /// LiDAR only, lock-step: sweep N only once the track frame of sweep N − 1 of this other
    /// site is out too (another platform's tracker that takes this one's frames).
    pub pace_by: Option<Keys>,
}

/// A camera's burst: frames `from .. from + frames` are sent `factor` times each, evenly over
/// the frame period (a camera suddenly running at `factor` times its rate); the batch at time
/// t carries the detections of the frame nearest to t.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Burst {
    pub from: usize,
    pub frames: usize,
    pub factor: u32,
}

/// The batches a camera sends for frame `f` of `n`: `(offset from the frame's time in ns,
/// frame whose detections it carries)`; one, `(0, f)`, outside a burst.
fn camera_batches(f: usize, n: usize, period: u64, burst: Option<Burst>) -> Vec<(u64, usize)> {
    match burst {
        Some(b) if b.factor > 1 && f >= b.from && f - b.from < b.frames => (0..b.factor)
            .map(|j| {
                let nearest = if 2 * j >= b.factor { f + 1 } else { f };
                (
                    period * u64::from(j) / u64::from(b.factor),
                    nearest.min(n.saturating_sub(1)),
                )
            })
            .collect(),
        _ => vec![(0, f)],
    }
}

/// The time a clock drifting by `ms_per_min` from `epoch` shows at true time `t` (ns).
fn drifted(t: u64, epoch: u64, ms_per_min: f64) -> u64 {
    if ms_per_min == 0.0 || !ms_per_min.is_finite() {
        return t;
    }
    let elapsed = t.saturating_sub(epoch) as f64;
    let d = elapsed * ms_per_min / 60_000.0;
    (t as f64 + d).clamp(0.0, u64::MAX as f64) as u64
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            sensor: "velodyne".into(),
            rate_hz: 10.0,
            lockstep: false,
            epoch_ns: None,
            offset_ms: 0.0,
            jitter_ms: 0.0,
            publish_delay_ms: 0.0,
            seed: 1,
            wait_cameras: 0,
            timeout: Duration::from_secs(20),
            min_interval: Duration::ZERO,
            liveliness: true,
            clock_drift_ms_per_min: 0.0,
            burst: None,
            wait_remote: None,
            pace_by: None,
        }
    }
}

/// The default epoch of lock-step replays: 2020-09-13T12:26:40Z.
pub const LOCKSTEP_EPOCH_NS: u64 = 1_600_000_000_000_000_000;

fn epoch(o: &ReplayOptions) -> u64 {
    o.epoch_ns.unwrap_or_else(|| {
        if o.lockstep {
            LOCKSTEP_EPOCH_NS
        } else {
            (wall_ns() / 1_000_000_000 + 2) * 1_000_000_000
        }
    })
}

/// What a replay did.
#[derive(Debug, Clone, Default)]
pub struct ReplayStats {
    pub frames: u64,
    pub boxes: u64,
}

/// A small deterministic generator (xorshift64*), for jitter.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [−1, 1].
    fn symmetric(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        (v as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// Waits until a tracker's liveliness token is visible on this site.
pub async fn wait_for_tracker(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<()> {
    wait_for_trackers(session, keys, 1, timeout).await
}

/// Waits until `n` trackers' liveliness tokens are visible on `keys`' site (`*`: every site).
pub(crate) async fn wait_for_trackers(
    session: &zenoh::Session,
    keys: &Keys,
    n: usize,
    timeout: Duration,
) -> Result<()> {
    let t0 = Instant::now();
    let key = keys.alive("tracker", "*");
    loop {
        let replies = session
            .liveliness()
            .get(&key)
            .timeout(Duration::from_millis(500))
            .await
            .map_err(Error::zenoh)?;
        let mut up = 0;
        while let Ok(r) = replies.recv_async().await {
            up += usize::from(r.result().is_ok());
            if up >= n {
                return Ok(());
            }
        }
        if t0.elapsed() > timeout {
            return Err(Error::Timeout(format!(
                "{up} of {n} trackers on {key} after {timeout:?}"
            )));
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Polls the tracker's status until `ready` holds for one answering tracker, or `timeout`.
pub(crate) async fn wait_for_status(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
    what: &str,
    ready: impl Fn(&crate::net::wire::Status) -> bool,
) -> Result<()> {
    poll_status(
        session,
        keys,
        timeout,
        Duration::from_millis(50),
        what,
        ready,
    )
    .await
}

/// [`wait_for_status`], asking every `poll`.
async fn poll_status(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
    poll: Duration,
    what: &str,
    ready: impl Fn(&crate::net::wire::Status) -> bool,
) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let st = query_status(session, keys, Duration::from_millis(500)).await?;
        if st.iter().any(&ready) {
            return Ok(());
        }
        if t0.elapsed() > timeout {
            return Err(Error::Timeout(format!(
                "the tracker did not report {what} within {timeout:?}"
            )));
        }
        tokio::time::sleep(poll).await;
    }
}

/// Subscribes to the tracks and forwards the LiDAR sequence numbers of the track frames.
pub(crate) async fn track_seqs(
    session: &zenoh::Session,
    keys: &Keys,
) -> Result<(
    zenoh::pubsub::Subscriber<()>,
    mpsc::UnboundedReceiver<Option<u64>>,
)> {
    let (tx, rx) = mpsc::unbounded_channel();
    let sub = session
        .declare_subscriber(keys.tracks())
        .callback(move |s: zenoh::sample::Sample| {
            if let Ok(f) = wire::decode::<TrackFrame>(&s.payload().to_bytes(), &Limits::default()) {
                let _ = tx.send(f.lidar_seq);
            }
        })
        .await
        .map_err(Error::zenoh)?;
    Ok((sub, rx))
}

pub(crate) async fn wait_track(
    rx: &mut mpsc::UnboundedReceiver<Option<u64>>,
    seq: u64,
    timeout: Duration,
) -> Result<()> {
    let until = tokio::time::Instant::now() + timeout;
    loop {
        match tokio::time::timeout_at(until, rx.recv()).await {
            Ok(Some(Some(s))) if s >= seq => return Ok(()),
            Ok(Some(_)) => {}
            Ok(None) => return Err(Error::zenoh("the track subscription closed")),
            Err(_) => {
                return Err(Error::Timeout(format!(
                    "no track frame for sweep {seq} within {timeout:?}"
                )));
            }
        }
    }
}

/// The first frame a replay publishes: 0 in lock-step; in real time the first frame whose
/// capture time (`epoch + f·period + offset`) has not passed yet. A sensor started late (the
/// tracker or the other nodes were slow to come up, or it was restarted) does not publish
/// frames whose time is over; it says how many it skips.
fn first_frame(o: &ReplayOptions, epoch: u64, period: u64, offset_ms: f64, what: &str) -> usize {
    if o.lockstep {
        return 0;
    }
    let first = epoch as i128 + (offset_ms * 1e6) as i128;
    let now = i128::from(wall_ns());
    if now <= first {
        return 0;
    }
    let late = ((now - first) as u128).div_ceil(u128::from(period.max(1))) as usize;
    tracing::warn!(
        "{what}: started {:.0} ms after the capture time of frame 0: skipping {late} frames",
        (now - first) as f64 / 1e6
    );
    late
}

fn period_ns(rate_hz: f64) -> u64 {
    (1e9 / rate_hz.clamp(0.01, 10_000.0)).round() as u64
}

/// Sleeps until the wall clock reads `target_ns` (not at all when it has passed).
pub(crate) async fn sleep_until_wall(target_ns: u64) {
    let now = wall_ns();
    if target_ns > now {
        tokio::time::sleep(Duration::from_nanos(target_ns - now)).await;
    }
}

/// A frame's sweep as a LiDAR publishes it: the ego pose and the boxes of known classes.
pub(crate) fn sweep_msgs(frame: &FrameInput, class_names: &[String]) -> (Pose, Vec<Box3DMsg>) {
    let boxes = frame
        .dets3d
        .iter()
        .filter_map(|d| box3d_msg(d, class_names))
        .collect();
    let pose = frame
        .ego_pose
        .map_or(Pose::IDENTITY, |m| Pose::from_matrix(&m));
    (pose, boxes)
}

/// A frame's image of camera `cam` as the camera publishes it: the boxes of known classes.
pub(crate) fn image_msgs(frame: &FrameInput, cam: usize, class_names: &[String]) -> Vec<Box2DMsg> {
    frame
        .dets2d
        .get(cam)
        .map(|v| v.iter().filter_map(|d| box2d_msg(d, class_names)).collect())
        .unwrap_or_default()
}

/// Replays the 3D detections and ego poses of a sequence of frames (a KITTI sequence's or a
/// simulated scene's) as a LiDAR node; frame `f` is sweep `f`.
pub async fn replay_lidar(
    session: &zenoh::Session,
    keys: &Keys,
    frames: &[FrameInput],
    class_names: &[String],
    o: &ReplayOptions,
) -> Result<ReplayStats> {
    let mut publ = if o.liveliness {
        LidarPublisher::new(session, keys, &o.sensor).await?
    } else {
        LidarPublisher::without_token(session, keys, &o.sensor).await?
    };
    let (_sub, mut tracks) = track_seqs(session, keys).await?;
    let mut paced = match &o.pace_by {
        Some(k) if o.lockstep => Some(track_seqs(session, k).await?),
        _ => None,
    };
    wait_for_tracker(session, keys, o.timeout).await?;
    if o.wait_cameras > 0 {
        let n = o.wait_cameras;
        wait_for_status(
            session,
            keys,
            o.timeout,
            &format!("{n} live cameras"),
            |s| s.cameras.iter().filter(|c| c.alive).count() >= n,
        )
        .await?;
    }
    let epoch = epoch(o);
    let period = period_ns(o.rate_hz);
    let mut rng = Rng::new(o.seed ^ 0x11);
    let mut stats = ReplayStats::default();
    let start = first_frame(o, epoch, period, 0.0, &format!("LiDAR {}", o.sensor));
    for (f, frame) in frames.iter().enumerate().skip(start) {
        let capture = epoch + f as u64 * period;
        if !o.lockstep {
            sleep_until_wall(capture).await;
        }
        if o.publish_delay_ms > 0.0 {
            let d = (rng.symmetric() + 1.0) / 2.0 * o.publish_delay_ms;
            tokio::time::sleep(Duration::from_secs_f64(d / 1000.0)).await;
        }
        if let (Some((_, other)), true) = (&mut paced, f > 0) {
            wait_track(other, f as u64 - 1, o.timeout).await?;
        }
        if let (true, Some(site)) = (o.lockstep, &o.wait_remote) {
            // Asked often: each sweep waits for it.
            let n = f as u64 + 1;
            let what = format!("{n} frames of remote site {site} taken");
            let taken =
                |s: &crate::net::wire::Status| s.remote.get(site).is_some_and(|r| r.frames >= n);
            poll_status(
                session,
                keys,
                o.timeout,
                Duration::from_millis(2),
                &what,
                taken,
            )
            .await?;
        }
        let (pose, boxes) = sweep_msgs(frame, class_names);
        stats.boxes += boxes.len() as u64;
        let t_pub = tokio::time::Instant::now();
        let stamp = drifted(capture, epoch, o.clock_drift_ms_per_min);
        let s = publ.publish(stamp, pose, boxes).await?;
        stats.frames += 1;
        if o.lockstep {
            wait_track(&mut tracks, s, o.timeout).await?;
            tokio::time::sleep_until(t_pub + o.min_interval).await;
        }
    }
    Ok(stats)
}

/// Replays the 2D detections of camera `cam_index` of a sequence of frames as a camera node
/// with calibration `camera` (which it answers). In lock-step it publishes frame N+1 when the
/// track frame of sweep N is out; in real time at the LiDAR's capture times plus the offset
/// and jitter, resuming at the current frame when started late (a restarted camera).
pub async fn replay_camera(
    session: &zenoh::Session,
    keys: &Keys,
    frames: &[FrameInput],
    cam_index: usize,
    camera: Camera,
    class_names: &[String],
    o: &ReplayOptions,
) -> Result<ReplayStats> {
    let mut publ = CameraPublisher::new(session, keys, &o.sensor, camera).await?;
    let (_sub, mut tracks) = track_seqs(session, keys).await?;
    wait_for_tracker(session, keys, o.timeout).await?;
    // Publish only once the tracker has this camera's calibration (else the first batches
    // would be dropped as from an unknown camera).
    let sensor = o.sensor.clone();
    wait_for_status(
        session,
        keys,
        o.timeout,
        &format!("camera {sensor} registered"),
        |s| s.cameras.iter().any(|c| c.sensor == sensor && c.alive),
    )
    .await?;
    let epoch = epoch(o);
    let period = period_ns(o.rate_hz);
    let mut rng = Rng::new(o.seed ^ 0x22);
    let mut stats = ReplayStats::default();
    // Jitter is at most ±jitter_ms: a frame is skipped only when even its earliest capture
    // time has passed.
    let start = first_frame(
        o,
        epoch,
        period,
        o.offset_ms - o.jitter_ms.abs(),
        &format!("camera {}", o.sensor),
    );
    for (f, frame) in frames.iter().enumerate().skip(start) {
        let jitter = rng.symmetric() * o.jitter_ms;
        let delay = (rng.symmetric() + 1.0) / 2.0 * o.publish_delay_ms;
        let capture =
            (epoch as i128 + (f as u64 * period) as i128 + ((o.offset_ms + jitter) * 1e6) as i128)
                .max(0) as u64;
        if o.lockstep && f > 0 {
            wait_track(&mut tracks, f as u64 - 1, o.timeout).await?;
        }
        for (k, (dt, src)) in camera_batches(f, frames.len(), period, o.burst)
            .into_iter()
            .enumerate()
        {
            let at = capture + dt;
            if !o.lockstep {
                sleep_until_wall(at).await;
            }
            if delay > 0.0 && k == 0 {
                tokio::time::sleep(Duration::from_secs_f64(delay / 1000.0)).await;
            }
            let boxes = image_msgs(frames.get(src).unwrap_or(frame), cam_index, class_names);
            stats.boxes += boxes.len() as u64;
            publ.publish(drifted(at, epoch, o.clock_drift_ms_per_min), boxes)
                .await?;
            stats.frames += 1;
        }
    }
    // Stay reachable (calibration) until the last sweep's tracks are out.
    if let Some(last) = frames.len().checked_sub(1) {
        let _ = wait_track(&mut tracks, last as u64, o.timeout).await;
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_start_skips_only_frames_whose_time_is_over() {
        let rt = ReplayOptions::default();
        let period = 100_000_000;
        let now = wall_ns();
        // Frame 0 was 1 s ago: frames 0..=9 are over (10 at the latest if this ran slowly).
        let late = first_frame(&rt, now - 1_000_000_000, period, 0.0, "test");
        assert!((10..=11).contains(&late), "{late}");
        // With a +30 ms offset frame 9 (at −70 ms) is still over; an offset of +1.5 s puts
        // frame 0 in the future.
        let late = first_frame(&rt, now - 1_000_000_000, period, 30.0, "test");
        assert!((10..=11).contains(&late), "{late}");
        assert_eq!(
            first_frame(&rt, now - 1_000_000_000, period, 1500.0, "test"),
            0
        );
        assert_eq!(
            first_frame(&rt, now + 1_000_000_000, period, 0.0, "test"),
            0
        );
        let lockstep = ReplayOptions {
            lockstep: true,
            ..ReplayOptions::default()
        };
        assert_eq!(first_frame(&lockstep, 0, period, 0.0, "test"), 0);
    }

    /// `clock_drift_ms_per_min`: +200 ms per minute stamps a batch taken 60 s after frame 0
    /// 200 ms late, one taken 30 s after 100 ms late, frame 0 exactly; negative drifts stamp
    /// early; none changes nothing.
    #[test]
    fn a_drifting_clock_stamps_batches_ahead_by_the_elapsed_share() {
        let e = LOCKSTEP_EPOCH_NS;
        let s = 1_000_000_000;
        assert_eq!(drifted(e, e, 200.0), e);
        assert_eq!(drifted(e + 60 * s, e, 200.0), e + 60 * s + 200_000_000);
        assert_eq!(drifted(e + 30 * s, e, 200.0), e + 30 * s + 100_000_000);
        assert_eq!(drifted(e + 60 * s, e, -200.0), e + 60 * s - 200_000_000);
        assert_eq!(drifted(e + 60 * s, e, 0.0), e + 60 * s);
        assert_eq!(drifted(e + 60 * s, e, f64::NAN), e + 60 * s);
    }

    /// A burst sends `factor` batches per frame, evenly over the period, each with the
    /// detections of the frame nearest to its time; outside the burst one batch per frame.
    #[test]
    fn a_burst_sends_factor_batches_per_frame_with_the_nearest_frames_detections() {
        let p = 100_000_000;
        let b = Some(Burst {
            from: 10,
            frames: 2,
            factor: 10,
        });
        assert_eq!(camera_batches(9, 100, p, b), vec![(0, 9)]);
        assert_eq!(camera_batches(12, 100, p, b), vec![(0, 12)]);
        let in_burst = camera_batches(11, 100, p, b);
        assert_eq!(in_burst.len(), 10);
        assert_eq!(in_burst[0], (0, 11));
        assert_eq!(in_burst[4], (40_000_000, 11));
        assert_eq!(in_burst[5], (50_000_000, 12));
        assert_eq!(in_burst[9], (90_000_000, 12));
        // The last frame has no next one; no burst with factor 1.
        assert_eq!(
            camera_batches(
                99,
                100,
                p,
                Some(Burst {
                    from: 99,
                    frames: 1,
                    factor: 2
                })
            )[1],
            (50_000_000, 99)
        );
        assert_eq!(
            camera_batches(
                10,
                100,
                p,
                Some(Burst {
                    from: 10,
                    frames: 1,
                    factor: 1
                })
            ),
            vec![(0, 10)]
        );
        assert_eq!(camera_batches(10, 100, p, None), vec![(0, 10)]);
    }
}
