//! Sites behind Zenoh routers (issue 14, item 1): real `eagermot-router` processes on loopback
//! in the deployment of the README ("Deploying"). Each site's tracker, LiDAR and camera are
//! clients of the site's router; the site routers connect to a cloud router; the operations
//! centre's monitor is a client of the cloud router, two routers away from every site.
//!
//! - a monitor two routers away receives every track frame of every site, exactly the core
//!   tracker's, and its status and history queries reach every site;
//! - a router restarting (a site's, or the cloud's) costs the frames of its outage and at most
//!   a second more (the clients' retry): the sessions reconnect by themselves, nothing stalls,
//!   and the tracker's history, asked through the routers afterwards, holds the frames the
//!   monitor missed;
//! - a tracker restarting behind its router publishes again within a second, under new ids.
//!
//! `cargo nextest run --test net_routers --no-capture` prints the measured outage costs.

mod common;
#[path = "common/faults.rs"]
mod faults;

use common::net::*;
use eagermot::app::replay::LOCKSTEP_EPOCH_NS;
use eagermot::dataset::kitti::{Sequence, Sources, load_sequence};
use eagermot::net::monitor::{FrameCollector, query_status, query_tracks};
use eagermot::net::wire::{Status, TrackFrame};
use eagermot::net::{Keys, ZenohArgs};
use eagermot::tracking::config::TrackerConfig;
use faults::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The operations centre: a client of the cloud router subscribed to every site's tracks.
struct Ops {
    rt: tokio::runtime::Runtime,
    sess: zenoh::Session,
    rec: FrameCollector,
}

impl Ops {
    fn connect(cloud: u16) -> Ops {
        let rt = runtime();
        let (sess, rec) = rt.block_on(async {
            let mut args = ZenohArgs::loopback("*", vec![], vec![endpoint(cloud)]);
            args.config = Some(zenoh_config("client.json5").into());
            let s = ztimeout!(args.open()).expect("operations centre session");
            let r = ztimeout!(FrameCollector::start(&s, &Keys::new("eagermot", "*")))
                .expect("recorder");
            (s, r)
        });
        Ops { rt, sess, rec }
    }

    /// The track frames of `site` received so far, in arrival order.
    fn frames_of(&self, site: &str) -> Vec<TrackFrame> {
        self.rec
            .frames()
            .into_iter()
            .filter(|f| f.site == site)
            .collect()
    }

    /// The statuses of the sites matching `site` (`*`: all) that answer within 2 s.
    fn status(&self, site: &str) -> Vec<Status> {
        let keys = Keys::new("eagermot", site);
        self.rt.block_on(async {
            ztimeout!(query_status(&self.sess, &keys, Duration::from_secs(2))).unwrap_or_default()
        })
    }

    /// Waits (at most 30 s) until every site of `sites` answers a status query.
    fn wait_sites(&self, sites: &[&str]) {
        for _ in 0..30 {
            let st = self.status("*");
            if sites.iter().all(|s| st.iter().any(|x| x.site == *s)) {
                return;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        panic!("not every site of {sites:?} answers through the routers");
    }

    /// `site`'s whole history, asked through the routers.
    fn history(&self, site: &str) -> Vec<TrackFrame> {
        let keys = Keys::new("eagermot", site);
        self.rt.block_on(async {
            ztimeout!(query_tracks(
                &self.sess,
                &keys,
                "since=0",
                Duration::from_secs(3)
            ))
            .expect("history query")
        })
    }

    fn wait_frames(&self, site: &str, n: usize, timeout: Duration) -> bool {
        self.rt.block_on(async {
            eventually(timeout, || {
                self.rec.frames().iter().filter(|f| f.site == site).count() >= n
            })
            .await
        })
    }
}

impl Drop for Ops {
    fn drop(&mut self) {
        let s = self.sess.clone();
        self.rt.block_on(async { ztimeout!(s.close()).ok() });
    }
}

/// One site: a KITTI sequence replayed by a LiDAR and a camera to a tracker, all three
/// clients of the site's router on `router`.
struct Site {
    name: String,
    data: PathBuf,
    seq_name: String,
    seq: Sequence,
    router: u16,
    out: PathBuf,
}

impl Site {
    fn new(data: &Path, name: &str, seq: &str, router: u16, out: &Path) -> Site {
        let s = load_sequence(&Sources::kitti(data), seq, &TrackerConfig::kitti()).unwrap();
        Site {
            name: name.into(),
            data: data.into(),
            seq_name: seq.into(),
            seq: s,
            router,
            out: out.into(),
        }
    }

    /// The tracker (ids from 1, a camera deadline of 1 s so that load does not make a camera
    /// batch miss its sweep).
    fn tracker(&self) -> Proc {
        self.tracker_with(&["--first-track-id", "1"], "tracker")
    }

    /// The tracker with `extra` flags, logging to `<site>-<log>.log`.
    fn tracker_with(&self, extra: &[&str], log: &str) -> Proc {
        let mut a = client_of(&self.name, self.router);
        a.extend(strings(&["--deadline-ms", "1000", "--run-for-s", "120"]));
        a.extend(strings(extra));
        let log = self.out.join(format!("{}-{log}.log", self.name));
        Proc::spawn(TRACKER, &a, &log)
    }

    /// The camera and LiDAR replays, with `timing` (`--lockstep`, or `--epoch-ns T`).
    fn replays(&self, timing: &[String]) -> (Proc, Proc) {
        let mut a = client_of(&self.name, self.router);
        a.extend(replay_data(&self.data, &self.seq_name, "30"));
        a.extend(timing.iter().cloned());
        let log = |n: &str| self.out.join(format!("{}-{n}.log", self.name));
        let cam = Proc::spawn(CAMERA, &a, &log("camera"));
        a.extend(strings(&["--wait-cameras", "1"]));
        let lidar = Proc::spawn(LIDAR, &a, &log("lidar"));
        (cam, lidar)
    }

    fn finish(&self, cam: Proc, lidar: Proc) {
        let (rc, _) = lidar.wait(Duration::from_secs(90));
        assert_eq!(
            rc, 0,
            "{}: LiDAR replay failed, see {:?}",
            self.name, self.out
        );
        let (rc, _) = cam.wait(Duration::from_secs(30));
        assert_eq!(
            rc, 0,
            "{}: camera replay failed, see {:?}",
            self.name, self.out
        );
    }
}

/// Two sites, each behind its own router, the routers behind a cloud router; lock-step
/// replays of 0012 and 0014. The monitor at the cloud router receives every frame of both
/// sites, each the core tracker's on the clean inputs, and its status and history queries
/// reach both.
#[test]
fn a_monitor_two_routers_away_gets_every_site() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("routers-chain");
    let (pc, pn, ps) = (free_port(), free_port(), free_port());
    let _cloud = router(pc, &[], &out.join("cloud.log"));
    let _north = router(pn, &[pc], &out.join("north-router.log"));
    let _south = router(ps, &[pc], &out.join("south-router.log"));
    let ops = Ops::connect(pc);
    let sites = [
        Site::new(&data, "north", "0012", pn, &out),
        Site::new(&data, "south", "0014", ps, &out),
    ];
    let _trackers: Vec<Proc> = sites.iter().map(Site::tracker).collect();
    ops.wait_sites(&["north", "south"]);
    let replays: Vec<_> = sites
        .iter()
        .map(|s| s.replays(&strings(&["--lockstep"])))
        .collect();
    for (s, (cam, lidar)) in sites.iter().zip(replays) {
        s.finish(cam, lidar);
    }
    let cfg = TrackerConfig::kitti();
    let statuses = ops.status("*");
    for s in &sites {
        let n = s.seq.frames.len();
        ops.wait_frames(&s.name, n, Duration::from_secs(5));
        let run = ops.frames_of(&s.name);
        assert_eq!(run.len(), n, "{}: every track frame received", s.name);
        for (i, d) in declared(&run, LOCKSTEP_EPOCH_NS).into_iter().enumerate() {
            assert_eq!(
                d,
                clean(i),
                "{}: step {i} used its sweep and camera",
                s.name
            );
        }
        assert_run_matches(&s.seq, &cfg, &run, LOCKSTEP_EPOCH_NS, &s.name);
        assert_eq!(ops.history(&s.name), run, "{}: history", s.name);
        let st = statuses.iter().find(|x| x.site == s.name);
        let st = st.unwrap_or_else(|| panic!("{}: no status in {statuses:?}", s.name));
        assert_eq!(st.steps, n as u64, "{}: status", s.name);
        eprintln!("{}: {n} of {n} track frames through two routers", s.name);
    }
}

/// Which router of the chain restarts.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Restarted {
    /// The site's: its tracker and sensors lose each other for the outage.
    Site,
    /// The cloud's: the site goes on; the operations centre misses the outage's frames.
    Cloud,
}

/// A real-time replay of 0017 (14.5 s) at a site behind a router behind the cloud router;
/// `which` router is killed after 25 received frames and restarted on its port 2 s later.
fn router_restarted(which: Restarted) {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let name = format!("{which:?}").to_lowercase();
    let out = common::temp_dir(&format!("routers-restart-{name}"));
    let (pc, pr) = (free_port(), free_port());
    let mut cloud = Some(router(pc, &[], &out.join("cloud1.log")));
    let mut site_router = Some(router(pr, &[pc], &out.join("router1.log")));
    let ops = Ops::connect(pc);
    let site = Site::new(&data, &name, "0017", pr, &out);
    let _tracker = site.tracker();
    ops.wait_sites(&[&name]);
    let epoch = (wall_ns() / 1_000_000_000 + 4) * 1_000_000_000;
    let (cam, lidar) = site.replays(&strings(&["--epoch-ns", &epoch.to_string()]));
    assert!(ops.wait_frames(&name, 25, Duration::from_secs(30)));
    let t_kill = wall_ns();
    match which {
        Restarted::Site => drop(site_router.take()),
        Restarted::Cloud => drop(cloud.take()),
    }
    std::thread::sleep(Duration::from_secs(2));
    let t_restart = wall_ns();
    match which {
        Restarted::Site => site_router = Some(router(pr, &[pc], &out.join("router2.log"))),
        Restarted::Cloud => cloud = Some(router(pc, &[], &out.join("cloud2.log"))),
    }
    eprintln!(
        "{name}: the new router listens {:.2} s after its start",
        (wall_ns() - t_restart) as f64 / 1e9
    );
    site.finish(cam, lidar);
    std::thread::sleep(Duration::from_millis(500));
    let live = ops.frames_of(&name);
    let hist = ops.history(&name);
    let st = ops.status(&name);
    let st = st.first().unwrap_or_else(|| panic!("{name}: no status"));
    check_restart(&site, which, &live, &hist, st, (t_kill, t_restart), epoch);
    drop((cloud, site_router));
}

/// The checks of [`router_restarted`]: the tracker's run (its history) is the core tracker's
/// on the inputs it declares, clean before the kill and after the recovery; what the monitor
/// missed and the sweeps no step used lie in the outage; nothing stalls.
fn check_restart(
    site: &Site,
    which: Restarted,
    live: &[TrackFrame],
    hist: &[TrackFrame],
    st: &Status,
    (t_kill, t_restart): (u64, u64),
    epoch: u64,
) {
    let what = &site.name;
    assert_eq!(hist[0].step, 0, "{what}: the history holds the whole run");
    assert_run_matches(&site.seq, &TrackerConfig::kitti(), hist, epoch, what);
    let d = declared(hist, epoch);
    let frame_ns = |f: usize| epoch + f as u64 * 100_000_000;
    // The steps of the history that the monitor did not receive live.
    let missed: Vec<&TrackFrame> = hist.iter().filter(|f| !live.contains(f)).collect();
    let lost = lost_sweeps(&d);
    let after = hist
        .iter()
        .zip(&d)
        .find(|(f, x)| f.capture_ns > t_kill && **x == clean(x.frame) && live.contains(f));
    let (first_after, _) = after.unwrap_or_else(|| panic!("{what}: no clean frame after"));
    let recovery = (first_after.capture_ns as f64 - t_restart as f64) / 1e9;
    let outage = (t_restart - t_kill) as f64 / 1e9;
    eprintln!(
        "{what}: router down {outage:.2} s; monitor missed {} frames, {} sweeps lost \
         (lidar_missed {}), recovery {recovery:.2} s after the restart",
        missed.len(),
        lost.len(),
        st.lidar_missed
    );
    let window = t_kill.saturating_sub(200_000_000)..first_after.capture_ns;
    for f in &missed {
        assert!(window.contains(&f.capture_ns), "{what}: missed {f:?}");
    }
    for f in &lost {
        assert!(window.contains(&frame_ns(*f)), "{what}: sweep {f} lost");
    }
    assert_clean_from(&d, hist, first_after.capture_ns, what);
    // The cost: the outage and the sessions' reconnection, a few seconds at most.
    assert!(recovery < 3.0, "{what}: recovery {recovery:.2} s");
    assert!(
        missed.len() as f64 <= (outage + 4.0) * 10.0,
        "{what}: missed"
    );
    match which {
        Restarted::Site => assert_eq!(st.lidar_missed, lost.len() as u64, "{what}: counted"),
        Restarted::Cloud => assert!(lost.is_empty(), "{what}: the site lost nothing"),
    }
}

/// Every step from the one captured at `t_ns` on is clean and consecutive.
fn assert_clean_from(d: &[Declared], run: &[TrackFrame], t_ns: u64, what: &str) {
    let k = run.iter().position(|f| f.capture_ns >= t_ns).unwrap();
    let tail = &d[k..];
    assert!(tail.len() >= 10, "{what}: only {} steps after", tail.len());
    for (i, x) in tail.iter().enumerate() {
        assert_eq!(*x, clean(tail[0].frame + i), "{what}: step {} after", k + i);
    }
}

#[test]
fn a_site_router_restarting_costs_the_frames_of_its_outage() {
    router_restarted(Restarted::Site);
}

#[test]
fn the_cloud_router_restarting_costs_the_frames_of_its_outage() {
    router_restarted(Restarted::Cloud);
}

/// A site's tracker killed after 25 frames of a real-time replay of 0017 and started again
/// 1.5 s later, behind the site's router (issue 14 item 4): the sensors stay connected to the
/// router, so the new tracker publishes within a second of starting (its sensors publish every
/// 100 ms); its run is the core tracker's from its first frame on, and its ids (from its start
/// time, docs/wire.md §3.5) are all above the old run's.
#[test]
fn a_tracker_restarted_behind_its_router_resumes_within_a_second() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("routers-tracker-restart");
    let (pc, pr) = (free_port(), free_port());
    let _cloud = router(pc, &[], &out.join("cloud.log"));
    let _site_router = router(pr, &[pc], &out.join("router.log"));
    let ops = Ops::connect(pc);
    let site = Site::new(&data, "trk", "0017", pr, &out);
    let mut tracker = site.tracker_with(&[], "tracker1");
    ops.wait_sites(&["trk"]);
    let epoch = (wall_ns() / 1_000_000_000 + 4) * 1_000_000_000;
    let (cam, lidar) = site.replays(&strings(&["--epoch-ns", &epoch.to_string()]));
    assert!(ops.wait_frames("trk", 25, Duration::from_secs(30)));
    tracker.kill();
    let run1 = ops.frames_of("trk");
    std::thread::sleep(Duration::from_millis(1500));
    let t_restart = wall_ns();
    let _tracker2 = site.tracker_with(&[], "tracker2");
    site.finish(cam, lidar);
    std::thread::sleep(Duration::from_millis(500));
    let hist = ops.history("trk");
    assert_eq!(
        hist[0].step, 0,
        "the new tracker's history holds its whole run"
    );
    let cfg = TrackerConfig::kitti();
    assert_run_matches(&site.seq, &cfg, &run1, epoch, "first run");
    assert_run_matches(&site.seq, &cfg, &hist, epoch, "second run");
    assert_clean_from(
        &declared(&hist, epoch),
        &hist,
        hist[0].capture_ns,
        "second run",
    );
    let resumed = (hist[0].capture_ns as f64 - t_restart as f64) / 1e9;
    let ids = |r: &[TrackFrame]| -> Vec<u64> {
        r.iter()
            .flat_map(|f| f.tracks.iter().map(|t| t.id))
            .collect()
    };
    let (max1, min2) = (ids(&run1).into_iter().max(), ids(&hist).into_iter().min());
    eprintln!(
        "trk: the new tracker's first frame {resumed:.2} s after its start; ids ..{max1:?} then {min2:?}.."
    );
    assert!(resumed < 1.0, "resumed {resumed:.2} s after the restart");
    assert!(
        max1.is_some() && min2 > max1,
        "new ids above the old: {max1:?} {min2:?}"
    );
}
