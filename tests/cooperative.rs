//! Cooperative tracking in the core (docs/algorithm.md §12): another site's tracks, given in
//! this tracker's world frame, start tracks for objects our own sensors do not see, do not
//! duplicate the ones they do, and a site whose pose is off is found out and ignored.

use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::detection::{ClassId, Detection3D};
use eagermot::tracking::geometry::Box3D;
use eagermot::tracking::remote::RemoteTrack;
use eagermot::tracking::tracker::{FrameInput, TrackSource, Tracker};

const DT: f64 = 0.1;
const SPEED: f64 = 5.0;

/// Object `k`'s centre at time `t`: moving along +x.
fn centre(k: usize, t: f64) -> [f64; 3] {
    let start = [[10.0, 0.0], [20.0, 5.0], [30.0, -6.0]][k];
    [start[0] + SPEED * t, start[1], 0.0]
}

fn car_box(c: [f64; 3]) -> Box3D {
    Box3D::new(c, [4.2, 1.8, 1.5], 0.0)
}

/// A remote site's report of objects `objects` at `t − latency`, its pose off by `offset` m in x.
fn remote(
    site: usize,
    car: ClassId,
    objects: &[usize],
    t: f64,
    latency: f64,
    offset: f64,
) -> Vec<RemoteTrack> {
    objects
        .iter()
        .map(|&k| {
            let mut c = centre(k, t - latency);
            c[0] += offset;
            RemoteTrack {
                site,
                id: 1000 * site as u64 + k as u64,
                class: car,
                bbox: car_box(c),
                velocity: [SPEED, 0.0, 0.0],
                score: 5.0,
                age_s: latency,
                sigma_m: None,
            }
        })
        .collect()
}

/// Our LiDAR's boxes of objects `objects` at time `t`.
fn dets(car: ClassId, objects: &[usize], t: f64) -> Vec<Detection3D> {
    (objects.iter())
        .map(|&k| Detection3D {
            bbox: car_box(centre(k, t)),
            class: car,
            score: 5.0,
            velocity: None,
        })
        .collect()
}

struct Run {
    tracker: Tracker,
    car: ClassId,
}

impl Run {
    fn new() -> Self {
        let cfg = TrackerConfig::kitti();
        let car = cfg.class_id("car").expect("car");
        Self {
            tracker: Tracker::new(cfg, Vec::new()),
            car,
        }
    }

    /// One frame: our LiDAR sees objects 0 and 1; `remote` as given.
    fn step(
        &mut self,
        f: usize,
        remote: Vec<RemoteTrack>,
    ) -> Vec<eagermot::tracking::tracker::TrackReport> {
        let t = f as f64 * DT;
        self.tracker.step(&FrameInput {
            time: t,
            ego_pose: None,
            dets3d: dets(self.car, &[0, 1], t),
            dets2d: Vec::new(),
            remote,
        })
    }
}

#[test]
fn a_remote_site_adds_the_object_we_cannot_see_and_duplicates_none() {
    let mut run = Run::new();
    let car = run.car;
    let mut last = Vec::new();
    for f in 0..30 {
        let t = f as f64 * DT;
        last = run.step(f, remote(0, car, &[0, 1, 2], t, 0.1, 0.0));
    }
    let t = 29.0 * DT;
    // Exactly three tracks: ours two (LiDAR), and the third from the remote site.
    assert_eq!(run.tracker.tracks().len(), 3, "{:?}", run.tracker.tracks());
    let third = last
        .iter()
        .find(|r| r.source == TrackSource::Remote)
        .expect("a confirmed remote track");
    let c = centre(2, t);
    let err = (third.world.center[0] - c[0]).hypot(third.world.center[1] - c[1]);
    assert!(err < 0.3, "the remote track {err:.2} m from the object");
    assert!(third.confirmed);
    assert_eq!(
        last.iter()
            .filter(|r| r.source == TrackSource::Lidar)
            .count(),
        2
    );
    let trust = run.tracker.remote_trust(0).expect("site 0 compared");
    assert!(trust.usable() && trust.disagreed == 0, "{trust:?}");
    assert!(run.tracker.stats().remote_births >= 1);

    // The link is lost: nothing stalls, our two tracks go on, the remote one dies out.
    for f in 30..50 {
        last = run.step(f, Vec::new());
    }
    assert_eq!(last.len(), 2, "{last:?}");
    assert!(last.iter().all(|r| r.source == TrackSource::Lidar));
}

#[test]
fn a_site_whose_pose_is_off_is_ignored_and_starts_no_ghosts() {
    let mut run = Run::new();
    let car = run.car;
    let mut last = Vec::new();
    for f in 0..30 {
        let t = f as f64 * DT;
        // Site 1 sees what we see, 5 m ahead of where it is.
        last = run.step(f, remote(1, car, &[0, 1], t, 0.1, 5.0));
    }
    let trust = run.tracker.remote_trust(1).expect("site 1 compared");
    assert!(trust.ignored && !trust.usable(), "{trust:?}");
    assert_eq!(run.tracker.tracks().len(), 2, "no ghost track");
    assert_eq!(run.tracker.stats().remote_births, 0);
    assert!(last.iter().all(|r| r.source == TrackSource::Lidar));
}

#[test]
fn remote_updates_keep_a_track_we_lose_sight_of() {
    // Our LiDAR sees object 0 for 10 frames, then not (occluded); the remote site keeps seeing
    // it and object 1 (which we see throughout, for the comparisons).
    let cfg = TrackerConfig::kitti();
    let car = cfg.class_id("car").expect("car");
    let mut tracker = Tracker::new(cfg, Vec::new());
    let mut id0 = None;
    for f in 0..40 {
        let t = f as f64 * DT;
        let seen: &[usize] = if f < 10 { &[0, 1] } else { &[1] };
        let out = tracker.step(&FrameInput {
            time: t,
            ego_pose: None,
            dets3d: dets(car, seen, t),
            dets2d: Vec::new(),
            remote: remote(0, car, &[0, 1], t, 0.05, 0.0),
        });
        let near0 = out.iter().find(|r| {
            let c = centre(0, t);
            (r.world.center[0] - c[0]).hypot(r.world.center[1] - c[1]) < 0.5
        });
        let near0 = near0.unwrap_or_else(|| panic!("frame {f}: object 0 lost: {out:?}"));
        if f >= 5 {
            assert_eq!(
                *id0.get_or_insert(near0.id),
                near0.id,
                "frame {f}: object 0 changed id"
            );
        }
    }
    assert!(tracker.stats().remote_updates >= 25);
}

/// Each `[tracker.remote]` setting takes effect.
#[test]
fn each_remote_setting_takes_effect() {
    use eagermot::tracking::remote::RemoteParams;
    // Frames until the first remote birth (None: none in 30), and the tracker after 30 frames,
    // with site 0 reporting objects 0, 1, 2 (latency 0.1 s, pose off by `offset`).
    let run = |p: RemoteParams, offset: f64| {
        let mut cfg = TrackerConfig::kitti();
        cfg.tracker.remote = p;
        let car = cfg.class_id("car").expect("car");
        let mut r = Run {
            tracker: Tracker::new(cfg, Vec::new()),
            car,
        };
        let mut first = None;
        for f in 0..30 {
            r.step(f, remote(0, car, &[0, 1, 2], f as f64 * DT, 0.1, offset));
            if first.is_none() && r.tracker.stats().remote_births > 0 {
                first = Some(f);
                if offset == 0.0 {
                    // Born with the variance of its latency: (σ + σ/s · age)².
                    let t = (r.tracker.tracks().iter())
                        .find(|t| t.source == TrackSource::Remote)
                        .expect("the remote track");
                    let s = p.sigma_m + p.sigma_per_s * 0.1;
                    assert!((t.kf.covariance()[(0, 0)] - s * s).abs() < 1e-9);
                }
            }
        }
        (first, r.tracker)
    };
    let d = RemoteParams::default();
    let (first, _) = run(d, 0.0);
    // Frame 0 has no track of ours to compare with; from frame 1, two comparisons a frame
    // (objects 0 and 1; object 2 has none of ours within 10 m): half a window of 20 by frame 5.
    assert_eq!(first, Some(5));
    let (first, _) = run(
        RemoteParams {
            trust_window: 4,
            ..d
        },
        0.0,
    );
    assert_eq!(first, Some(1), "trust_window");
    assert_eq!(
        run(RemoteParams { birth: false, ..d }, 0.0).0,
        None,
        "birth"
    );
    assert_eq!(
        run(
            RemoteParams {
                max_age_s: 0.05,
                ..d
            },
            0.0
        )
        .0,
        None,
        "max_age_s"
    );
    let (_, t) = run(
        RemoteParams {
            sigma_m: 2.0,
            sigma_per_s: 0.0,
            ..d
        },
        0.0,
    );
    assert!(t.stats().remote_births > 0, "sigma_m");
    // Off by 5 m: ignored by default; not with disagree_m 6 or max_disagreement 1 (ghosts);
    // never compared (so never used) with trust_radius_m 4.
    assert_eq!(run(d, 5.0).0, None);
    assert!(
        run(
            RemoteParams {
                disagree_m: 6.0,
                ..d
            },
            5.0
        )
        .0
        .is_some(),
        "disagree_m"
    );
    assert!(
        run(
            RemoteParams {
                max_disagreement: 1.0,
                ..d
            },
            5.0
        )
        .0
        .is_some(),
        "max_disagreement"
    );
    let (first, t) = run(
        RemoteParams {
            trust_radius_m: 4.0,
            ..d
        },
        5.0,
    );
    assert_eq!(first, None, "trust_radius_m");
    assert_eq!(t.remote_trust(0).map(|s| s.compared), Some(0));
    // gate_m: we see objects 0–2 for 10 frames, then object 2 no more; the site reports all
    // three, object 2 4 m to the side. A 3 m gate cannot match that report to our track and
    // starts a second one; a 6 m gate keeps our track with it.
    let gated = |gate_m: f64| {
        let mut cfg = TrackerConfig::kitti();
        cfg.tracker.remote = RemoteParams { gate_m, ..d };
        let car = cfg.class_id("car").expect("car");
        let mut tracker = Tracker::new(cfg, Vec::new());
        for f in 0..30 {
            let t = f as f64 * DT;
            let seen: &[usize] = if f < 10 { &[0, 1, 2] } else { &[0, 1] };
            let mut rem = remote(0, car, &[0, 1, 2], t, 0.0, 0.0);
            rem[2].bbox.center[1] += 4.0;
            tracker.step(&FrameInput {
                time: t,
                ego_pose: None,
                dets3d: dets(car, seen, t),
                dets2d: Vec::new(),
                remote: rem,
            });
        }
        tracker.stats()
    };
    let (narrow, wide) = (gated(3.0), gated(6.0));
    assert!(narrow.remote_births >= 1, "{narrow:?}");
    assert_eq!(wide.remote_births, 0, "{wide:?}");
    assert!(wide.remote_updates >= 15, "{wide:?}");
}

/// `own_sigma`: a remote track's own position σ (its site's filter) adds to its measurement
/// noise in quadrature, so a track born from it starts with that variance; with `own_sigma` off
/// only `sigma_m` and the latency count.
#[test]
fn a_remote_tracks_own_uncertainty_weighs_it_when_own_sigma_is_on() {
    use eagermot::tracking::remote::RemoteParams;
    let born_variance = |own_sigma: bool| {
        let mut cfg = TrackerConfig::kitti();
        cfg.tracker.remote = RemoteParams {
            own_sigma,
            ..RemoteParams::default()
        };
        let car = cfg.class_id("car").expect("car");
        let mut r = Run {
            tracker: Tracker::new(cfg, Vec::new()),
            car,
        };
        for f in 0..30 {
            let mut rem = remote(0, car, &[0, 1, 2], f as f64 * DT, 0.1, 0.0);
            for t in &mut rem {
                t.sigma_m = Some(3.0);
            }
            r.step(f, rem);
            if let Some(t) = (r.tracker.tracks().iter()).find(|t| t.source == TrackSource::Remote) {
                return t.kf.covariance()[(0, 0)];
            }
        }
        panic!("no remote birth (own_sigma {own_sigma})");
    };
    let p = RemoteParams::default();
    let with = (p.sigma_m.hypot(3.0) + p.sigma_per_s * 0.1).powi(2);
    let without = (p.sigma_m + p.sigma_per_s * 0.1).powi(2);
    assert!(
        (born_variance(true) - with).abs() < 1e-9,
        "{} vs {with}",
        born_variance(true)
    );
    assert!((born_variance(false) - without).abs() < 1e-9);
}

/// Over Zenoh: a roadside unit's tracker and a vehicle's, each with its own world frame placed
/// in one shared map (`[frames.map]`), the vehicle's taking the unit's track frames
/// (`[remote] tracks`). The vehicle's LiDAR sees objects 0 and 1; the unit's sees 0, 1 and 2.
/// The vehicle reports object 2 (`source: remote`) where it is in the vehicle's world, without
/// duplicating 0 and 1, its status shows the unit used; when the unit goes silent the vehicle
/// steps on, on its own, and object 2 fades out.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_tracks_what_the_roadside_unit_sees_over_zenoh() {
    use eagermot::net::args::{ZenohArgs, free_loopback_port};
    use eagermot::net::monitor::{FrameCollector, query_status};
    use eagermot::net::publish::LidarPublisher;
    use eagermot::net::service::frames::MapConfig;
    use eagermot::net::service::{ServiceConfig, TrackerService};
    use eagermot::net::wire::{Box3DMsg, Pose};
    use nalgebra::Vector4;
    use std::time::Duration;

    let map = |world_origin: [f64; 3], yaw_deg: f64| MapConfig {
        name: "map".into(),
        origin: [49.0, 8.4, 110.0],
        world_origin,
        world_rpy_deg: [0.0, 0.0, yaw_deg],
    };
    // The unit's world: 33 m north of the map's origin, turned 90°; the vehicle's: at the origin.
    let (rsu_map, car_map) = (
        map([49.0003, 8.4, 110.0], 90.0),
        map([49.0, 8.4, 110.0], 0.0),
    );
    let in_world = |m: &MapConfig, p: [f64; 3]| {
        let w =
            m.map_from_world().try_inverse().expect("rigid") * Vector4::new(p[0], p[1], p[2], 1.0);
        [w.x, w.y, w.z]
    };
    let port = free_loopback_port().expect("a port");
    let ep = format!("tcp/127.0.0.1:{port}");
    let args = |site: &str, listen: bool| {
        if listen {
            ZenohArgs::loopback(site, vec![ep.clone()], vec![])
        } else {
            ZenohArgs::loopback(site, vec![], vec![ep.clone()])
        }
    };
    let (rsu_args, car_args) = (args("rsu", true), args("car", false));
    let mut rsu_cfg = ServiceConfig::kitti();
    rsu_cfg.service.first_track_id = Some(1);
    rsu_cfg.frames.map = Some(rsu_map.clone());
    let mut car_cfg = ServiceConfig::kitti();
    car_cfg.service.first_track_id = Some(1_000_000);
    car_cfg.frames.map = Some(car_map.clone());
    car_cfg.remote.tracks = Some("eagermot/*/tracks".into());
    car_cfg.validate().expect("a valid configuration");
    let rsu_session = rsu_args.open().await.expect("rsu session");
    let rsu = TrackerService::start(rsu_session.clone(), rsu_args.keys(), rsu_cfg)
        .await
        .expect("rsu");
    let car_session = car_args.open().await.expect("car session");
    let car = TrackerService::start(car_session.clone(), car_args.keys(), car_cfg)
        .await
        .expect("car");
    let monitor = args("car", false).open().await.expect("monitor");
    let frames = FrameCollector::start(&monitor, &car_args.keys())
        .await
        .expect("collector");
    let rsu_lidar_session = args("rsu", false).open().await.expect("session");
    let car_lidar_session = args("car", false).open().await.expect("session");
    let mut rsu_lidar = LidarPublisher::new(&rsu_lidar_session, &rsu_args.keys(), "velodyne")
        .await
        .unwrap();
    let mut car_lidar = LidarPublisher::new(&car_lidar_session, &car_args.keys(), "velodyne")
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;

    let boxes = |m: &MapConfig, objects: &[usize], t: f64| -> Vec<Box3DMsg> {
        let yaw = -m.world_rpy_deg[2].to_radians();
        (objects.iter())
            .map(|&k| Box3DMsg {
                class: "car".into(),
                score: 5.0,
                center: in_world(m, centre(k, t)),
                size: [4.2, 1.8, 1.5],
                yaw,
                velocity: None,
            })
            .collect()
    };
    let t0 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("after 1970")
        .as_nanos() as u64;
    let (steps, silent_from) = (60, 35);
    for k in 0..steps {
        let t = k as f64 * DT;
        let capture = t0 + k as u64 * 100_000_000;
        if k < silent_from {
            rsu_lidar
                .publish(capture, Pose::IDENTITY, boxes(&rsu_map, &[0, 1, 2], t))
                .await
                .unwrap();
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
        car_lidar
            .publish(capture, Pose::IDENTITY, boxes(&car_map, &[0, 1], t))
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(30)).await;
        if k == silent_from - 1 {
            let status = query_status(&monitor, &car_args.keys(), Duration::from_secs(2))
                .await
                .unwrap();
            let remote = &status[0].remote;
            assert!(
                remote.get("rsu").is_some_and(|r| r.used && r.frames >= 20),
                "{remote:?}"
            );
            assert!(!remote.contains_key("car"), "its own frames are not remote");
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let got = frames.frames();
    assert_eq!(got.len(), steps, "the vehicle stepped every sweep");
    let at = |step: usize| {
        got.iter()
            .find(|f| f.step == step as u64)
            .expect("the step")
    };
    // While the unit speaks: object 2 in the vehicle's world, from the unit; 0 and 1 ours.
    for step in 15..silent_from {
        let f = at(step);
        let c = in_world(&car_map, centre(2, step as f64 * DT));
        let remote: Vec<_> = f
            .tracks
            .iter()
            .filter(|t| t.source == Some(TrackSource::Remote))
            .collect();
        assert_eq!(remote.len(), 1, "step {step}: {:?}", f.tracks);
        let d = (remote[0].center[0] - c[0]).hypot(remote[0].center[1] - c[1]);
        assert!(d < 0.5, "step {step}: object 2 {d:.2} m off");
        assert_eq!(
            f.tracks.iter().filter(|t| t.source.is_none()).count(),
            2,
            "step {step}"
        );
        assert!(f.map.is_some());
    }
    // Silent: on its own, object 2 gone within the track's max_age.
    let last = at(steps - 1);
    assert!(
        last.tracks.iter().all(|t| t.source.is_none()),
        "{:?}",
        last.tracks
    );
    assert_eq!(last.tracks.len(), 2);
    car.stop().await.unwrap();
    rsu.stop().await.unwrap();
    for s in [
        &monitor,
        &car_session,
        &rsu_session,
        &rsu_lidar_session,
        &car_lidar_session,
    ] {
        let _ = s.close().await;
    }
}

/// The simulator's `cooperative-intersection` (a vehicle and a roadside unit in one world,
/// each with its own sensors): with the unit's tracks the vehicle, scored against every object
/// within 60 m of it, gains over 10 car MOTA and finds many of the objects its own sensors
/// cannot see at the moment (train seed 1, the first 80 frames).
#[test]
fn the_roadside_unit_lifts_the_vehicles_mota_on_the_cooperative_preset() {
    use eagermot::app::offline::cooperative::{
        Link, RemoteFeed, evaluate, live_reports, region_scene, track_vehicle, unseen_recall,
    };
    use eagermot::app::offline::sim::SimScene;
    use eagermot::dataset::sim::Sim;
    use eagermot::eval::Class;
    let cfg = TrackerConfig::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml"),
    )
    .unwrap();
    let v = Sim::from_preset("cooperative-intersection", None, 1).unwrap();
    let u = v.roadside().unwrap().expect("the preset's roadside unit");
    assert_eq!(u.objects, v.objects, "one world");
    assert_eq!(u.ego_pose(3.0), u.ego_pose(0.0), "static");
    let (vd, ud) = (v.dataset(80), u.dataset(80));
    let own = SimScene::new("vehicle", &vd).unwrap();
    let region = region_scene("vehicle", &vd, 60.0).unwrap();
    let unit = live_reports(&SimScene::new("unit", &ud).unwrap(), &cfg);
    let shift = v.world_from_roadside(&u);
    let alone = track_vehicle(&own, &cfg, None);
    let link = Link::default();
    let feed = RemoteFeed {
        reports: &unit,
        world_from_unit: &shift,
        link: &link,
    };
    let with = track_vehicle(&own, &cfg, Some(feed));
    let mota = |reports: &Vec<Vec<_>>| {
        let r = evaluate(
            std::slice::from_ref(&region),
            std::slice::from_ref(reports),
            &cfg,
        )
        .unwrap();
        r.class(Class::Car)
            .and_then(|c| c.kitti3d.as_ref())
            .expect("car")
            .mota
    };
    let (a, w) = (mota(&alone), mota(&with));
    assert!(w > a + 0.10, "car MOTA alone {a:.3}, with the unit {w:.3}");
    let (fa, n) = unseen_recall(&own, 60.0, &alone, &cfg);
    let (fw, n2) = unseen_recall(&own, 60.0, &with, &cfg);
    assert_eq!(n, n2);
    assert!(
        n > 100 && fw > 3 * fa.max(1),
        "unseen recall {fa}/{n} alone, {fw}/{n} with"
    );
}

/// `eagermot sim --preset cooperative-intersection` writes the roadside unit's platform beside
/// the vehicle's (`OUT/roadside`): its own rig, static, the same objects in its ground truth.
#[test]
fn the_sim_command_writes_both_platforms() {
    use eagermot::dataset::sim::read_dataset;
    let out = std::env::temp_dir().join(format!("eagermot-coop-sim-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_eagermot"))
        .args([
            "sim",
            "--preset",
            "cooperative-intersection",
            "--seed",
            "1",
            "--frames",
            "10",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run eagermot sim");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let vehicle = read_dataset(&out).expect("the vehicle's folder");
    let unit = read_dataset(&out.join("roadside")).expect("the unit's folder");
    assert_eq!(
        (vehicle.rig.name.as_str(), unit.rig.name.as_str()),
        ("surround", "pole")
    );
    assert_eq!(unit.frames.len(), 10);
    assert!(
        unit.frames
            .iter()
            .all(|f| f.ego_pose == unit.frames[0].ego_pose),
        "static"
    );
    assert!((unit.frames[0].ego_pose[(0, 3)] - 48.0).abs() < 1e-9);
    let ids = |d: &eagermot::dataset::sim::Dataset| {
        let mut v: Vec<u64> = d.frames[0].gt.iter().map(|g| g.id).collect();
        v.sort_unstable();
        v
    };
    assert_eq!(ids(&vehicle), ids(&unit), "one world: the same objects");
    let _ = std::fs::remove_dir_all(&out);
}

/// A site whose clock runs 0.45 s ahead: its boxes are right, but their stamps say they are
/// 0.45 s younger than they are, so predicted over that "latency" they land 2.25 m behind the
/// moving objects. Its tracks disagree with ours, it is ignored, and its object 2 starts no
/// track; the same site with a right clock is used.
#[test]
fn a_site_whose_clock_is_off_is_ignored() {
    let run = |clock_ahead_s: f64| {
        let mut run = Run::new();
        let car = run.car;
        for f in 0..30 {
            let t = f as f64 * DT;
            let mut rem = remote(2, car, &[0, 1, 2], t, 0.0, 0.0);
            for r in &mut rem {
                r.age_s = -clock_ahead_s;
            }
            run.step(f, rem);
        }
        run.tracker
    };
    let wrong = run(0.45);
    let trust = wrong.remote_trust(2).expect("compared");
    assert!(trust.ignored, "{trust:?}");
    assert_eq!(wrong.stats().remote_births, 0);
    let right = run(0.0);
    assert!(right.remote_trust(2).is_some_and(|t| t.usable()));
    assert!(right.stats().remote_births > 0);
}
