//! The soak run (docs/results.md, "Soak"): a simulated scene whose objects keep coming and
//! going, published to a running tracker by a LiDAR and six cameras in lock-step for as many
//! steps as asked, while the tracker's resident memory, open tracks and history size are
//! sampled. The sensors are Zenoh sessions of this process, one per sensor, publishing as the
//! node binaries do; the tracker is whatever answers on the site (a process of its own, so
//! that its memory is its own).
//!
//! Frames are simulated one at a time as they are published: a run of 10⁶ steps holds one
//! frame in memory, not 10⁶.

use crate::app::procfs::status_kib;
use crate::app::replay::{LOCKSTEP_EPOCH_NS, image_msgs, sweep_msgs, track_seqs, wait_track};
use crate::app::sensors::{Sensors, Sessions};
use crate::dataset::sim::{Sim, SimConfig};
use crate::error::{Error, Result};
use crate::net::ZenohArgs;
use crate::net::keys::Keys;
use crate::net::monitor::{query_status, query_tracks};
use crate::tracking::config::TrackerConfig;
use crate::tracking::rig::Rig;
use std::time::{Duration, Instant};

/// What to run.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    /// A simulator preset whose objects keep coming and going (`highway`: traffic that
    /// leaves the ego's surroundings re-enters as new objects).
    pub preset: String,
    pub seed: u64,
    pub steps: u64,
    /// Samples taken over the run (evenly spaced; the first after step 0).
    pub samples: u64,
    /// Give up when a step's track frame has not come within this.
    pub timeout: Duration,
}

impl Default for SoakOptions {
    fn default() -> Self {
        Self {
            preset: "highway".into(),
            seed: 1,
            steps: 1_000_000,
            samples: 50,
            timeout: Duration::from_secs(20),
        }
    }
}

/// The tracker as seen at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct SoakSample {
    pub step: u64,
    pub elapsed: Duration,
    /// The tracker process's resident memory (`VmRSS`), KiB, where its pid is known.
    pub rss_kib: Option<u64>,
    /// Open tracks (the status's `tracks_active`).
    pub tracks_active: u64,
    /// Track frames in the tracker's history (replies to a `tracks?since=0` query).
    pub history_frames: u64,
    /// Objects the simulator has made so far (each re-entry is a new one).
    pub objects: u64,
    /// Latency of the tracker's recent steps (status), ms.
    pub p99_ms: f64,
}

/// Runs the soak against the tracker of `keys`' site (`tracker_pid`: its process, for the
/// memory samples); `on_sample` sees each sample as it is taken. Returns the samples.
pub async fn soak(
    args: &ZenohArgs,
    keys: &Keys,
    tracker_pid: Option<u32>,
    o: &SoakOptions,
    mut on_sample: impl FnMut(&SoakSample),
) -> Result<Vec<SoakSample>> {
    let config = along_the_road(SimConfig::load(&o.preset)?);
    let period_ns = (config.frame_period * 1e9).round() as u64;
    let sim = Sim::new(config, Rig::surround(), o.seed);
    let cfg = TrackerConfig::kitti();
    let names = cfg.class_names();
    let lidar = &sim.rig.lidar.name;
    let mut sensors = Sensors::open(
        args,
        keys,
        lidar,
        sim.cameras(),
        Sessions::PerSensor,
        o.timeout,
    )
    .await?;
    let (_sub, mut tracks) = track_seqs(&sensors.sessions[0], keys).await?;
    let every = (o.steps / o.samples.max(1)).max(1);
    let t0 = Instant::now();
    let mut samples = Vec::new();
    let mut frames = sim.frames(usize::try_from(o.steps).unwrap_or(usize::MAX));
    for step in 0..o.steps {
        let Some(frame) = frames.next() else { break };
        let input = frame.to_input(&cfg);
        let capture = LOCKSTEP_EPOCH_NS + step * period_ns;
        for (c, cam) in sensors.cameras.iter_mut().enumerate() {
            cam.publish(capture, image_msgs(&input, c, &names)).await?;
        }
        let (pose, boxes) = sweep_msgs(&input, &names);
        let seq = sensors.lidar.publish(capture, pose, boxes).await?;
        wait_track(&mut tracks, seq, o.timeout).await?;
        if (step + 1) % every == 0 || step + 1 == o.steps {
            let s = sample(
                &sensors.sessions[0],
                keys,
                tracker_pid,
                step + 1,
                t0,
                frames.objects_made(),
            )
            .await?;
            on_sample(&s);
            samples.push(s);
        }
    }
    Ok(samples)
}

/// The scene with the re-entering groups' headings set to the middle of their range. A
/// straight line at 1° off the road leaves its lane at up to 0.5 m/s, and a re-entering object keeps
/// its lateral position: over hours every car of `highway` would drift out of the sensors'
/// reach, and the soak would end with an empty road.
fn along_the_road(mut config: SimConfig) -> SimConfig {
    for g in config.groups.iter_mut().filter(|g| g.wrap.is_some()) {
        let h = 0.5 * (g.heading_deg[0] + g.heading_deg[1]);
        g.heading_deg = [h, h];
    }
    config
}

/// Reads the tracker's status, history size and memory.
async fn sample(
    session: &zenoh::Session,
    keys: &Keys,
    pid: Option<u32>,
    step: u64,
    t0: Instant,
    objects: u64,
) -> Result<SoakSample> {
    let st = query_status(session, keys, Duration::from_secs(5))
        .await?
        .into_iter()
        .next()
        .ok_or_else(|| Error::Timeout("no status reply".into()))?;
    // The whole window (without one, a `tracks` query answers the latest frame only).
    let history_frames = query_tracks(session, keys, "since=0", Duration::from_secs(5))
        .await?
        .len() as u64;
    Ok(SoakSample {
        step,
        elapsed: t0.elapsed(),
        rss_kib: pid.and_then(|p| status_kib(&p.to_string(), "VmRSS")),
        tracks_active: st.tracks_active,
        history_frames,
        objects,
        p99_ms: st.latency.p99_ms,
    })
}

/// How much the sampled quantities moved after the warm-up (the first `warmup` fraction of
/// the samples): the ranges of memory, open tracks and history over the rest.
#[derive(Debug, Clone, PartialEq)]
pub struct Drift {
    pub rss_kib: (u64, u64),
    pub tracks_active: (u64, u64),
    pub history_frames: (u64, u64),
    /// Objects made during the measured part (coming and going really happened).
    pub new_objects: u64,
}

/// The ranges after the warm-up; `None` with fewer than two samples after it.
pub fn drift(samples: &[SoakSample], warmup: f64) -> Option<Drift> {
    let skip = ((samples.len() as f64) * warmup.clamp(0.0, 1.0)).ceil() as usize;
    let rest = samples.get(skip.min(samples.len().saturating_sub(2))..)?;
    if rest.len() < 2 {
        return None;
    }
    let range = |f: &dyn Fn(&SoakSample) -> u64| {
        let v = rest.iter().map(f);
        (v.clone().min().unwrap_or(0), v.max().unwrap_or(0))
    };
    Some(Drift {
        rss_kib: range(&|s| s.rss_kib.unwrap_or(0)),
        tracks_active: range(&|s| s.tracks_active),
        history_frames: range(&|s| s.history_frames),
        new_objects: rest[rest.len() - 1].objects - rest[0].objects,
    })
}

/// One line per sample, for the bench's table.
pub fn sample_line(s: &SoakSample) -> String {
    format!(
        "| {} | {:.0} | {} | {} | {} | {} | {:.2} |",
        s.step,
        s.elapsed.as_secs_f64(),
        s.rss_kib
            .map_or("-".into(), |k| format!("{:.1}", k as f64 / 1024.0)),
        s.tracks_active,
        s.history_frames,
        s.objects,
        s.p99_ms
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(step: u64, rss: u64, tracks: u64, objects: u64) -> SoakSample {
        SoakSample {
            step,
            elapsed: Duration::ZERO,
            rss_kib: Some(rss),
            tracks_active: tracks,
            history_frames: 600,
            objects,
            p99_ms: 0.1,
        }
    }

    #[test]
    fn drift_is_measured_after_the_warm_up() {
        let v = vec![
            s(1, 100, 5, 10),
            s(2, 900, 40, 20),
            s(3, 1000, 38, 30),
            s(4, 1010, 41, 45),
        ];
        let d = drift(&v, 0.25).unwrap();
        assert_eq!(d.rss_kib, (900, 1010));
        assert_eq!(d.tracks_active, (38, 41));
        assert_eq!(d.history_frames, (600, 600));
        assert_eq!(d.new_objects, 25);
        assert_eq!(drift(&v[..1], 0.0), None);
    }

    #[test]
    fn re_entering_groups_drive_along_the_road() {
        let c = along_the_road(SimConfig::load("highway").unwrap());
        assert!(c.groups.iter().any(|g| g.wrap.is_some()));
        for g in &c.groups {
            assert!(
                g.wrap.is_none() || g.heading_deg[0] == g.heading_deg[1],
                "{g:?}"
            );
        }
        // The stopping cars (no re-entry) keep the preset's headings.
        assert!(
            c.groups
                .iter()
                .any(|g| g.wrap.is_none() && g.heading_deg[0] != g.heading_deg[1])
        );
    }
}
