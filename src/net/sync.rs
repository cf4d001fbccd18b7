//! Time synchronisation of sensor batches (docs/wire.md §6).
//!
//! The tracker steps on LiDAR sweeps. For a sweep captured at `t` it waits, up to a deadline
//! after the sweep's arrival, for each live camera's batch whose capture time is within a
//! tolerance of `t`, then fuses what it has: a camera that is late or gone contributes nothing.
//! Batches that arrive for a time already stepped are late and dropped; duplicate and
//! out-of-order sequence numbers, and capture times far in the future, are rejected. With no
//! LiDAR for a while but camera batches coming, camera-only steps advance the tracks by
//! prediction and update them from 2D. Pure logic: no networking, no clock of its own (every
//! call is given the monotonic `now` and, where needed, the wall clock).

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

/// Synchronisation settings (the tracker configuration's `[sync]` table).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SyncConfig {
    /// A camera batch belongs to a sweep when |t_cam − t_sweep| ≤ this, ms.
    pub tolerance_ms: f64,
    /// How long a sweep waits for the cameras after its arrival, ms.
    pub deadline_ms: f64,
    /// A camera with no batch for this long is gone, ms.
    pub camera_timeout_ms: f64,
    /// With no LiDAR sweep for this long, camera batches drive steps on their own, ms.
    pub lidar_timeout_ms: f64,
    /// A capture time more than this ahead of the tracker host's clock is rejected, ms.
    pub max_future_ms: f64,
    /// Sweeps waiting at most; beyond, the oldest is dropped (the tracker cannot keep up).
    pub max_pending: usize,
}

impl Default for SyncConfig {
    fn default() -> Self {
        Self {
            tolerance_ms: 50.0,
            deadline_ms: 100.0,
            camera_timeout_ms: 1000.0,
            lidar_timeout_ms: 500.0,
            max_future_ms: 5000.0,
            max_pending: 20,
        }
    }
}

fn ms(v: f64) -> Duration {
    Duration::from_secs_f64(v.max(0.0) / 1000.0)
}

/// Why a batch was not used. Counted per kind in the status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DropReason {
    /// The same sequence number again.
    DuplicateSeq,
    /// A sequence number below the last one seen.
    OutOfOrderSeq,
    /// Arrived for a capture time already stepped.
    Late,
    /// Capture time too far ahead of the tracker host's clock.
    Future,
    /// From a camera without calibration.
    UnknownCamera,
    /// A camera batch that no sweep used.
    Unmatched,
    /// Dropped because too many sweeps were waiting.
    Overflow,
}

impl DropReason {
    /// The key under which the status counts it (`Status.rejected`, docs/wire.md §4.2).
    pub fn kind(self) -> &'static str {
        match self {
            DropReason::DuplicateSeq => "duplicate_seq",
            DropReason::OutOfOrderSeq => "out_of_order_seq",
            DropReason::Late => "late",
            DropReason::Future => "future",
            DropReason::UnknownCamera => "unknown_camera",
            DropReason::Unmatched => "unmatched",
            DropReason::Overflow => "overflow",
        }
    }
}

/// A batch with what the synchroniser needs to know of it.
#[derive(Debug, Clone)]
pub struct Stamped<T> {
    pub seq: u64,
    pub capture_ns: u64,
    pub arrival: Instant,
    pub msg: T,
}

/// What a step gets: the sweep (if any) and the chosen batch of each camera.
#[derive(Debug, Clone)]
pub struct SyncedFrame<L, C> {
    pub capture_ns: u64,
    pub lidar: Option<Stamped<L>>,
    /// `(camera index, batch)`.
    pub cameras: Vec<(usize, Stamped<C>)>,
    /// Arrival of the last input used: the start of the latency measurement.
    pub last_arrival: Instant,
}

/// Per-camera counters and state.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct CameraCounters {
    pub batches: u64,
    pub fused: u64,
    pub dropped: BTreeMap<String, u64>,
    /// Times its sequence started afresh without its token going away (see [`Restart`]).
    pub restarts: u64,
    /// Batches never received: gaps in its sequence numbers (see [`missed`]).
    pub missed: u64,
}

/// Batches a sensor numbered but the tracker never received, when batch `seq` is accepted
/// after `seen` (the last accepted sequence number, kept across the sensor's token going
/// away): `seq − seen − 1` when `seq` goes on past `seen + 1` (lost in transit, e.g. while the
/// link was cut, or dropped by the network under congestion); 0 when the sequence continues,
/// starts, or starts afresh (a restarted node counts from 0 again).
pub fn missed(seen: Option<u64>, seq: u64) -> u64 {
    match seen {
        Some(s) if seq > s => seq - s - 1,
        _ => 0,
    }
}

/// The last accepted batch of a sensor: its sequence number and capture time.
///
/// The restart rule (docs/wire.md §6): the same `seq` again is a duplicate; a lower `seq` is a
/// *restart* of the sensor when its capture time is later than the last accepted one's — a
/// node that restarted counts from 0 again, with or without its liveliness token having gone
/// away — and is accepted; a lower `seq` with an earlier capture time is out of order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LastBatch {
    seq: u64,
    capture_ns: u64,
}

/// How a batch's sequence number relates to its sensor's last accepted batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Restart {
    /// The sequence goes on (or starts: no batch accepted yet).
    No,
    /// The sensor restarted its count (a lower `seq` with a later capture time).
    Yes,
}

impl LastBatch {
    /// Whether a batch `(seq, capture_ns)` continues, restarts, or is refused.
    fn follow(last: Option<LastBatch>, seq: u64, capture_ns: u64) -> Result<Restart, DropReason> {
        match last {
            Some(l) if seq == l.seq => Err(DropReason::DuplicateSeq),
            Some(l) if seq < l.seq && capture_ns > l.capture_ns => Ok(Restart::Yes),
            Some(l) if seq < l.seq => Err(DropReason::OutOfOrderSeq),
            _ => Ok(Restart::No),
        }
    }
}

#[derive(Debug)]
struct CameraState {
    /// Its liveliness token is present.
    token: bool,
    last: Option<LastBatch>,
    /// The last accepted sequence number, kept when the token goes (for [`missed`]).
    seen: Option<u64>,
    /// Its latest batch was refused as `future` (its clock is ahead): it is not waited for
    /// until a batch of it is accepted again.
    ahead: bool,
    last_arrival: Option<Instant>,
    pending: VecDeque<Stamped<()>>,
    counters: CameraCounters,
}

/// The synchroniser. `C` is the camera batch type, `L` the LiDAR batch type.
#[derive(Debug)]
pub struct Synchroniser<L, C> {
    cfg: SyncConfig,
    cams: Vec<CameraState>,
    cam_msgs: Vec<VecDeque<C>>,
    lidar_last: BTreeMap<String, LastBatch>,
    /// Each LiDAR's last accepted sequence number, kept when its token goes (for [`missed`]).
    lidar_seen: BTreeMap<String, u64>,
    lidar_last_arrival: Option<Instant>,
    sweeps: VecDeque<Stamped<L>>,
    last_step_ns: Option<u64>,
    /// Drops by kind, all sensors.
    pub drops: BTreeMap<DropReason, u64>,
    pub lidar_batches: u64,
    /// Times a LiDAR's sequence started afresh without its token going away.
    pub lidar_restarts: u64,
    /// Times a LiDAR's liveliness token went away (a LiDAR that had sent a batch).
    pub lidars_gone: u64,
    /// Sweeps never received: gaps in the LiDARs' sequence numbers (see [`missed`]).
    pub lidar_missed: u64,
}

/// LiDAR names whose last sequence number is remembered at most (the sensor names of one
/// site; beyond, a new name's gaps are not counted).
const MAX_LIDARS: usize = 1000;

impl<L, C> Synchroniser<L, C> {
    pub fn new(cfg: SyncConfig) -> Self {
        Self {
            cfg,
            cams: Vec::new(),
            cam_msgs: Vec::new(),
            lidar_last: BTreeMap::new(),
            lidar_seen: BTreeMap::new(),
            lidar_last_arrival: None,
            sweeps: VecDeque::new(),
            last_step_ns: None,
            drops: BTreeMap::new(),
            lidar_batches: 0,
            lidar_restarts: 0,
            lidars_gone: 0,
            lidar_missed: 0,
        }
    }

    pub fn config(&self) -> &SyncConfig {
        &self.cfg
    }

    /// Registers a camera (once its calibration is known); returns its index.
    pub fn add_camera(&mut self) -> usize {
        self.cams.push(CameraState {
            token: false,
            last: None,
            seen: None,
            ahead: false,
            last_arrival: None,
            pending: VecDeque::new(),
            counters: CameraCounters::default(),
        });
        self.cam_msgs.push(VecDeque::new());
        self.cams.len() - 1
    }

    pub fn camera_count(&self) -> usize {
        self.cams.len()
    }

    pub fn camera_counters(&self, cam: usize) -> Option<&CameraCounters> {
        self.cams.get(cam).map(|c| &c.counters)
    }

    /// Whether a camera is alive: its liveliness token is present, or it sent a batch within
    /// the camera timeout.
    pub fn camera_alive(&self, cam: usize, now: Instant) -> bool {
        self.cams.get(cam).is_some_and(|c| {
            c.token
                || c.last_arrival.is_some_and(|t| {
                    now.saturating_duration_since(t) <= ms(self.cfg.camera_timeout_ms)
                })
        })
    }

    /// A camera's liveliness token appeared.
    pub fn camera_present(&mut self, cam: usize) {
        if let Some(c) = self.cams.get_mut(cam) {
            c.token = true;
        }
    }

    /// A camera announced it is gone (its liveliness token went away): it is no longer waited
    /// for, and its sequence numbers start afresh when it comes back.
    pub fn camera_gone(&mut self, cam: usize) {
        if let Some(c) = self.cams.get_mut(cam) {
            c.token = false;
            c.last_arrival = None;
            c.last = None;
        }
    }

    /// A LiDAR's liveliness token went away: its sequence numbers start afresh when it
    /// comes back (a restarted node counts from 0 again).
    pub fn lidar_gone(&mut self, sensor: &str) {
        self.lidar_last.remove(sensor);
        if self.lidar_seen.contains_key(sensor) {
            self.lidars_gone += 1;
        }
    }

    fn count(&mut self, d: DropReason) {
        *self.drops.entry(d).or_insert(0) += 1;
    }

    fn count_cam(&mut self, cam: usize, d: DropReason) {
        self.count(d);
        if let Some(c) = self.cams.get_mut(cam) {
            *c.counters.dropped.entry(d.kind().to_string()).or_insert(0) += 1;
        }
    }

    fn check_time(&self, capture_ns: u64, wall_ns: u64) -> Result<(), DropReason> {
        let max_future = (self.cfg.max_future_ms * 1e6) as u64;
        if capture_ns > wall_ns.saturating_add(max_future) {
            return Err(DropReason::Future);
        }
        Ok(())
    }

    /// Counts a rejection that happened before the synchroniser (e.g. unknown camera).
    pub fn reject(&mut self, d: DropReason) {
        self.count(d);
    }

    /// A LiDAR sweep arrived.
    pub fn push_lidar(
        &mut self,
        sensor: &str,
        s: Stamped<L>,
        wall_ns: u64,
    ) -> Result<(), DropReason> {
        let restart = match self.accept_lidar(sensor, &s, wall_ns) {
            Ok(r) => r,
            Err(d) => {
                self.count(d);
                return Err(d);
            }
        };
        if restart == Restart::Yes {
            self.lidar_restarts += 1;
            tracing::info!("LiDAR {sensor} restarted its sequence at {}", s.seq);
        } else {
            let gap = missed(self.lidar_seen.get(sensor).copied(), s.seq);
            if gap > 0 {
                self.lidar_missed += gap;
                tracing::debug!(
                    "LiDAR {sensor}: {gap} sweeps never received before {}",
                    s.seq
                );
            }
        }
        if self.lidar_seen.len() < MAX_LIDARS || self.lidar_seen.contains_key(sensor) {
            self.lidar_seen.insert(sensor.to_string(), s.seq);
        }
        self.lidar_batches += 1;
        let last = LastBatch {
            seq: s.seq,
            capture_ns: s.capture_ns,
        };
        self.lidar_last.insert(sensor.to_string(), last);
        self.lidar_last_arrival = Some(s.arrival);
        // Keep the sweeps in capture order (arrival order may be mixed).
        let pos = self
            .sweeps
            .iter()
            .position(|x| x.capture_ns > s.capture_ns)
            .unwrap_or(self.sweeps.len());
        self.sweeps.insert(pos, s);
        while self.sweeps.len() > self.cfg.max_pending.max(1) {
            self.sweeps.pop_front();
            self.count(DropReason::Overflow);
        }
        Ok(())
    }

    fn accept_lidar(
        &self,
        sensor: &str,
        s: &Stamped<L>,
        wall_ns: u64,
    ) -> Result<Restart, DropReason> {
        let last = self.lidar_last.get(sensor).copied();
        let restart = LastBatch::follow(last, s.seq, s.capture_ns)?;
        self.check_time(s.capture_ns, wall_ns)?;
        if self.last_step_ns.is_some_and(|t| s.capture_ns <= t) {
            return Err(DropReason::Late);
        }
        Ok(restart)
    }

    /// A camera batch arrived from the camera with index `cam`.
    pub fn push_camera(
        &mut self,
        cam: usize,
        s: Stamped<C>,
        wall_ns: u64,
    ) -> Result<(), DropReason> {
        let Some(state) = self.cams.get(cam) else {
            self.count(DropReason::UnknownCamera);
            return Err(DropReason::UnknownCamera);
        };
        let tol = (self.cfg.tolerance_ms * 1e6) as u64;
        let verdict = LastBatch::follow(state.last, s.seq, s.capture_ns).and_then(|r| {
            self.check_time(s.capture_ns, wall_ns)?;
            if self
                .last_step_ns
                .is_some_and(|t| s.capture_ns.saturating_add(tol) < t)
            {
                return Err(DropReason::Late);
            }
            Ok(r)
        });
        let restart = match verdict {
            Ok(r) => r,
            Err(d) => {
                if d == DropReason::Future {
                    self.cams[cam].ahead = true;
                }
                self.count_cam(cam, d);
                return Err(d);
            }
        };
        let c = &mut self.cams[cam];
        c.ahead = false;
        if restart == Restart::Yes {
            c.counters.restarts += 1;
            tracing::info!("camera {cam} restarted its sequence at {}", s.seq);
        } else {
            let gap = missed(c.seen, s.seq);
            if gap > 0 {
                c.counters.missed += gap;
                tracing::debug!(
                    "camera {cam}: {gap} batches never received before {}",
                    s.seq
                );
            }
        }
        c.seen = Some(s.seq);
        c.last = Some(LastBatch {
            seq: s.seq,
            capture_ns: s.capture_ns,
        });
        c.last_arrival = Some(s.arrival);
        c.counters.batches += 1;
        let pos = c
            .pending
            .iter()
            .position(|x| x.capture_ns > s.capture_ns)
            .unwrap_or(c.pending.len());
        c.pending.insert(
            pos,
            Stamped {
                seq: s.seq,
                capture_ns: s.capture_ns,
                arrival: s.arrival,
                msg: (),
            },
        );
        self.cam_msgs[cam].insert(pos, s.msg);
        // Bounded: a camera far ahead of the sweeps cannot pile batches up without limit.
        let cap = self.cfg.max_pending.max(1) * 4;
        while self.cams[cam].pending.len() > cap {
            self.cams[cam].pending.pop_front();
            self.cam_msgs[cam].pop_front();
            self.count_cam(cam, DropReason::Overflow);
        }
        Ok(())
    }

    /// When `poll` should be called again at the latest, if something is waiting.
    pub fn next_deadline(&self) -> Option<Instant> {
        let d = ms(self.cfg.deadline_ms);
        if let Some(s) = self.sweeps.front() {
            return Some(s.arrival + d);
        }
        self.cams
            .iter()
            .filter_map(|c| c.pending.front().map(|p| p.arrival + d))
            .min()
    }

    /// Whether camera `cam` can still send a batch for time `t`: it is alive, its latest
    /// batch was not refused as `future` (a camera whose clock runs ahead would only make
    /// every sweep wait the whole deadline for a batch that will be refused too), and it has
    /// nothing pending at or after `t − tolerance`.
    fn waiting_for(&self, cam: usize, t: u64, now: Instant) -> bool {
        let tol = (self.cfg.tolerance_ms * 1e6) as u64;
        if !self.camera_alive(cam, now) || self.cams[cam].ahead {
            return false;
        }
        !self.cams[cam]
            .pending
            .iter()
            .any(|p| p.capture_ns + tol >= t)
    }

    /// Takes camera `cam`'s batch closest to `t` within the tolerance; batches at or before
    /// `t + tolerance` not taken are dropped as unmatched.
    fn take_camera(&mut self, cam: usize, t: u64) -> Option<Stamped<C>> {
        let tol = (self.cfg.tolerance_ms * 1e6) as u64;
        let c = &self.cams[cam];
        let best = c
            .pending
            .iter()
            .enumerate()
            .filter(|(_, p)| p.capture_ns.abs_diff(t) <= tol)
            .min_by_key(|(_, p)| p.capture_ns.abs_diff(t))
            .map(|(i, _)| i);
        let mut out = None;
        let mut unmatched = 0;
        let mut i = 0;
        let mut k = 0;
        while i < self.cams[cam].pending.len() {
            let p = &self.cams[cam].pending[i];
            if p.capture_ns <= t.saturating_add(tol) {
                let p = self.cams[cam].pending.remove(i);
                let m = self.cam_msgs[cam].remove(i);
                if let (Some(p), Some(m)) = (p, m) {
                    if Some(k) == best {
                        out = Some(Stamped {
                            seq: p.seq,
                            capture_ns: p.capture_ns,
                            arrival: p.arrival,
                            msg: m,
                        });
                    } else {
                        unmatched += 1;
                    }
                }
            } else {
                i += 1;
            }
            k += 1;
        }
        for _ in 0..unmatched {
            self.count_cam(cam, DropReason::Unmatched);
        }
        if out.is_some() {
            self.cams[cam].counters.fused += 1;
        }
        out
    }

    /// Returns the next frame to track, if one is ready at `now`.
    pub fn poll(&mut self, now: Instant) -> Option<SyncedFrame<L, C>> {
        let deadline = ms(self.cfg.deadline_ms);
        if let Some(s) = self.sweeps.front() {
            let t = s.capture_ns;
            let waiting = (0..self.cams.len()).any(|c| self.waiting_for(c, t, now));
            if waiting && now < s.arrival + deadline {
                return None;
            }
            let sweep = self.sweeps.pop_front()?;
            let arrival = sweep.arrival;
            return Some(self.assemble(t, Some(sweep), arrival));
        }
        // No sweep waiting: camera-only steps while the LiDAR is silent.
        let lidar_silent = self
            .lidar_last_arrival
            .is_none_or(|t| now.saturating_duration_since(t) > ms(self.cfg.lidar_timeout_ms));
        if !lidar_silent {
            return None;
        }
        let (t, arrival) = self
            .cams
            .iter()
            .filter_map(|c| c.pending.front().map(|p| (p.capture_ns, p.arrival)))
            .min_by_key(|x| x.0)?;
        // A camera batch waits the whole deadline: a sweep may still be on its way.
        if now < arrival + deadline {
            return None;
        }
        Some(self.assemble(t, None, arrival))
    }

    /// The frame of a step at `t`: the sweep (if any) and each camera's batch for `t`.
    fn assemble(
        &mut self,
        t: u64,
        lidar: Option<Stamped<L>>,
        arrival: Instant,
    ) -> SyncedFrame<L, C> {
        let mut last = arrival;
        let mut cams = Vec::new();
        for c in 0..self.cams.len() {
            if let Some(b) = self.take_camera(c, t) {
                last = last.max(b.arrival);
                cams.push((c, b));
            }
        }
        self.last_step_ns = Some(t);
        SyncedFrame {
            capture_ns: t,
            lidar,
            cameras: cams,
            last_arrival: last,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const WALL: u64 = 1_000_000 * MS;

    fn st<T>(seq: u64, t_ms: u64, arrival: Instant, msg: T) -> Stamped<T> {
        Stamped {
            seq,
            capture_ns: WALL + t_ms * MS,
            arrival,
            msg,
        }
    }

    #[test]
    fn waits_for_live_cameras_then_fuses() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        let c = s.add_camera();
        // The camera is alive (sent a batch at t = 0).
        s.push_camera(c, st(0, 0, t0, 100), WALL).unwrap();
        s.push_lidar("l", st(0, 0, t0, 1), WALL).unwrap();
        let f = s.poll(t0).unwrap();
        assert_eq!(f.cameras.len(), 1);
        assert_eq!(f.cameras[0].1.msg, 100);
        // Next sweep at 100 ms: the camera's batch (+30 ms) is not there yet: wait ...
        let t1 = t0 + Duration::from_millis(100);
        s.push_lidar("l", st(1, 100, t1, 2), WALL).unwrap();
        assert!(s.poll(t1).is_none());
        // ... it arrives 40 ms later, within the tolerance: fused.
        let t2 = t1 + Duration::from_millis(40);
        s.push_camera(c, st(1, 130, t2, 101), WALL).unwrap();
        let f = s.poll(t2).unwrap();
        assert_eq!(f.cameras[0].1.msg, 101);
        assert_eq!(f.last_arrival, t2);
        // Sweep at 200 ms, camera silent: after the deadline, 3D only.
        let t3 = t0 + Duration::from_millis(200);
        s.push_lidar("l", st(2, 200, t3, 3), WALL).unwrap();
        assert!(s.poll(t3 + Duration::from_millis(50)).is_none());
        let f = s.poll(t3 + Duration::from_millis(101)).unwrap();
        assert!(f.cameras.is_empty());
        // The camera's batch for 200 ms arrives now: late.
        assert_eq!(
            s.push_camera(c, st(2, 140, t3, 102), WALL),
            Err(DropReason::Late)
        );
        assert_eq!(s.drops[&DropReason::Late], 1);
    }

    #[test]
    fn rejects_duplicates_out_of_order_and_future() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        let c = s.add_camera();
        s.push_lidar("l", st(5, 10, t0, 1), WALL).unwrap();
        assert_eq!(
            s.push_lidar("l", st(5, 10, t0, 1), WALL),
            Err(DropReason::DuplicateSeq)
        );
        assert_eq!(
            s.push_lidar("l", st(4, 5, t0, 1), WALL),
            Err(DropReason::OutOfOrderSeq)
        );
        assert_eq!(
            s.push_lidar("l", st(6, 3_600_000, t0, 1), WALL),
            Err(DropReason::Future)
        );
        s.push_camera(c, st(1, 0, t0, 1), WALL).unwrap();
        assert_eq!(
            s.push_camera(c, st(1, 0, t0, 1), WALL),
            Err(DropReason::DuplicateSeq)
        );
        assert_eq!(
            s.push_camera(9, st(1, 0, t0, 1), WALL),
            Err(DropReason::UnknownCamera)
        );
        // A camera that went away starts its sequence numbers afresh.
        s.camera_gone(c);
        s.push_camera(c, st(0, 20, t0, 1), WALL).unwrap();
    }

    /// A sensor that restarts counts from 0 again, whether or not its token went away: a lower
    /// `seq` with a later capture time is a restart, accepted and counted; a lower `seq` with
    /// an earlier capture time is a batch out of order.
    #[test]
    fn a_sensor_restarting_without_its_token_is_accepted_and_counted() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        let c = s.add_camera();
        for k in 0..=900u64 {
            s.push_lidar("l", st(k, k, t0, 1), WALL).unwrap();
        }
        s.push_camera(c, st(900, 900, t0, 1), WALL).unwrap();
        // Both restart at seq 1 (no token ever went away), 100 ms later.
        s.push_lidar("l", st(1, 1000, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(2, 1100, t0, 1), WALL).unwrap();
        s.push_camera(c, st(1, 1000, t0, 1), WALL).unwrap();
        assert_eq!(s.lidar_restarts, 1);
        assert_eq!(s.camera_counters(c).unwrap().restarts, 1);
        assert!(!s.drops.contains_key(&DropReason::OutOfOrderSeq));
        // Stale batches are still refused: the last one again, and one from before it.
        assert_eq!(
            s.push_lidar("l", st(2, 1100, t0, 1), WALL),
            Err(DropReason::DuplicateSeq)
        );
        assert_eq!(
            s.push_lidar("l", st(1, 1000, t0, 1), WALL),
            Err(DropReason::OutOfOrderSeq)
        );
        assert_eq!(s.lidar_restarts, 1);
    }

    #[test]
    fn camera_gone_is_not_waited_for_and_cameras_drive_without_lidar() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        let c = s.add_camera();
        s.push_camera(c, st(0, 0, t0, 1), WALL).unwrap();
        s.poll(t0 + Duration::from_millis(600));
        // Camera gone: a sweep does not wait for it.
        s.camera_gone(c);
        s.push_lidar("l", st(0, 100, t0 + Duration::from_millis(700), 1), WALL)
            .unwrap();
        assert!(s.poll(t0 + Duration::from_millis(700)).is_some());
        // LiDAR silent for over 500 ms; camera batches drive camera-only steps.
        let t = t0 + Duration::from_millis(1300);
        s.push_camera(c, st(1, 700, t, 7), WALL).unwrap();
        assert!(s.poll(t).is_none(), "waits the deadline for a sweep");
        let f = s.poll(t + Duration::from_millis(100)).unwrap();
        assert!(f.lidar.is_none());
        assert_eq!(f.cameras[0].1.msg, 7);
    }

    #[test]
    fn sweeps_out_of_arrival_order_are_stepped_in_capture_order() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        s.push_lidar("a", st(1, 100, t0, 2), WALL).unwrap();
        s.push_lidar("b", st(1, 50, t0, 1), WALL).unwrap();
        assert_eq!(s.poll(t0).unwrap().lidar.unwrap().msg, 1);
        assert_eq!(s.poll(t0).unwrap().lidar.unwrap().msg, 2);
    }

    /// Gaps in a sensor's sequence numbers are counted as missed, also across its token going
    /// away and coming back (the same node, reconnected); a node that restarts (its count
    /// starts again lower) misses nothing; a LiDAR's token going away is counted.
    #[test]
    fn sequence_gaps_are_counted_as_missed_and_a_lidar_going_away_is_counted() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        let c = s.add_camera();
        s.push_lidar("l", st(0, 0, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(1, 100, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(5, 500, t0, 1), WALL).unwrap();
        assert_eq!(s.lidar_missed, 3);
        s.push_camera(c, st(0, 0, t0, 1), WALL).unwrap();
        s.push_camera(c, st(2, 200, t0, 1), WALL).unwrap();
        assert_eq!(s.camera_counters(c).unwrap().missed, 1);
        // The camera's link is cut: its token goes, it comes back with seq 10: 7 missed.
        s.camera_gone(c);
        s.push_camera(c, st(10, 1000, t0, 1), WALL).unwrap();
        assert_eq!(s.camera_counters(c).unwrap().missed, 8);
        // Restarted (from 0 again): nothing missed, and 1, 2 follow.
        s.camera_gone(c);
        s.push_camera(c, st(0, 1100, t0, 1), WALL).unwrap();
        s.push_camera(c, st(1, 1200, t0, 1), WALL).unwrap();
        assert_eq!(s.camera_counters(c).unwrap().missed, 8);
        // The LiDAR goes away (counted) and a new node starts from 0: nothing missed; a
        // restart without the token going away neither.
        assert_eq!(s.lidars_gone, 0);
        s.lidar_gone("l");
        s.lidar_gone("never-sent");
        assert_eq!(s.lidars_gone, 1);
        s.push_lidar("l", st(0, 600, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(1, 700, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(0, 800, t0, 1), WALL).unwrap();
        assert_eq!((s.lidar_missed, s.lidar_restarts), (3, 1));
        // Rejected batches are not a gap's end: a duplicate changes nothing.
        assert!(s.push_lidar("l", st(0, 800, t0, 1), WALL).is_err());
        s.push_lidar("l", st(1, 900, t0, 1), WALL).unwrap();
        assert_eq!(s.lidar_missed, 3);
    }

    /// A camera whose clock runs ahead (its batches refused as `future`) keeps its token, but
    /// a sweep does not wait the deadline for it; once a batch of it is accepted it is waited
    /// for again.
    #[test]
    fn a_camera_refused_as_future_is_not_waited_for() {
        let t0 = Instant::now();
        let mut s: Synchroniser<u32, u32> = Synchroniser::new(SyncConfig::default());
        let c = s.add_camera();
        s.camera_present(c);
        let ahead = 6_000; // ms, beyond max_future_ms
        assert_eq!(
            s.push_camera(c, st(0, ahead, t0, 1), WALL),
            Err(DropReason::Future)
        );
        s.push_lidar("l", st(0, 0, t0, 1), WALL).unwrap();
        let f = s
            .poll(t0)
            .expect("no wait for a camera whose batches are refused");
        assert!(f.cameras.is_empty());
        // Its clock is right again: its next batch is accepted, and it is waited for again.
        s.push_camera(c, st(1, 50, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(1, 100, t0, 1), WALL).unwrap();
        s.push_lidar("l", st(2, 200, t0, 1), WALL).unwrap();
        assert_eq!(
            s.poll(t0).unwrap().cameras.len(),
            1,
            "the batch at 50 ms, for 100 ms"
        );
        assert!(
            s.poll(t0).is_none(),
            "waits for the camera's batch for 200 ms"
        );
        assert!(s.poll(t0 + Duration::from_millis(101)).is_some());
    }
}
