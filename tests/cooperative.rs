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
            }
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
        let dets3d = (0..2)
            .map(|k| Detection3D {
                bbox: car_box(centre(k, t)),
                class: self.car,
                score: 5.0,
                velocity: None,
            })
            .collect();
        self.tracker.step(&FrameInput {
            time: t,
            ego_pose: None,
            dets3d,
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
        let dets3d = seen
            .iter()
            .map(|&k| Detection3D {
                bbox: car_box(centre(k, t)),
                class: car,
                score: 5.0,
                velocity: None,
            })
            .collect();
        let out = tracker.step(&FrameInput {
            time: t,
            ego_pose: None,
            dets3d,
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
            let dets3d = (seen.iter())
                .map(|&k| Detection3D {
                    bbox: car_box(centre(k, t)),
                    class: car,
                    score: 5.0,
                    velocity: None,
                })
                .collect();
            let mut rem = remote(0, car, &[0, 1, 2], t, 0.0, 0.0);
            rem[2].bbox.center[1] += 4.0;
            tracker.step(&FrameInput {
                time: t,
                ego_pose: None,
                dets3d,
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
