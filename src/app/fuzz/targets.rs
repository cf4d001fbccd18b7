//! The decoders under test and their seeds: real inputs of each kind — the wire messages the
//! nodes send (built from a simulated scene with the nodes' own conversions), the KITTI files
//! of a dataset folder, the nuScenes files the simulator writes in the dataset's layout, the
//! shipped configuration files, and track query selectors.

use super::mutate::Shape;
use crate::dataset::kitti::calib::Calib;
use crate::dataset::kitti::detections::{parse_det2d, parse_det3d};
use crate::dataset::kitti::label::parse_tracking_text;
use crate::dataset::kitti::oxts::parse_oxts;
use crate::dataset::nuscenes::det2d::Det2dFile;
use crate::dataset::nuscenes::submission::{DetectionBox, Submission};
use crate::dataset::nuscenes::tables::{SampleAnnotationRecord, read_table_from};
use crate::dataset::sim::Sim;
use crate::dataset::sim::config::SimConfig;
use crate::error::{Error, Result};
use crate::net::convert::{box2d_msg, box3d_msg, calib_from_camera, track_msg};
use crate::net::query::TrackQuery;
use crate::net::wire::{
    self, Boxes2DBatch, Boxes3DBatch, CameraStatus, LatencyStatus, Limits, MapFrame, Message, Pose,
    RemoteSiteStatus, SCHEMA_VERSION, Status, TrackFrame, TrackHistory,
};
use crate::tracking::config::TrackerConfig;
use crate::tracking::rig::Rig;
use crate::tracking::tracker::Tracker;
use std::collections::BTreeMap;
use std::path::Path;

/// One decoder: its name, its input's shape, its seeds, and the call (`true`: the input was
/// accepted, `false`: rejected with an error; a panic or a hang is a finding).
pub struct Target {
    pub name: &'static str,
    pub shape: Shape,
    pub seeds: Vec<Vec<u8>>,
    pub run: fn(&[u8]) -> bool,
}

/// Every target. `kitti`: a KITTI tracking folder for the KITTI targets' seeds (left out when
/// `None`); `work`: a scratch folder for the simulated nuScenes files.
pub fn all(kitti: Option<&Path>, work: &Path) -> Result<Vec<Target>> {
    let mut out = wire_targets()?;
    if let Some(k) = kitti {
        out.extend(kitti_targets(k)?);
    }
    out.extend(nuscenes_targets(work)?);
    out.extend(config_targets());
    out.push(Target {
        name: "query",
        shape: Shape::Text,
        seeds: [
            "class=car,pedestrian;confirmed=true",
            "since=1000;until=2000000000",
            "min_score=0.5;near=10,20,30",
            "confirmed=false;class=cyclist;min_score=-1",
            "",
        ]
        .map(|s| s.as_bytes().to_vec())
        .to_vec(),
        run: run_query,
    });
    Ok(out)
}

fn decodes<M: Message>(b: &[u8]) -> bool {
    wire::decode::<M>(b, &Limits::default()).is_ok()
}

/// The six wire messages, seeded with what the nodes send for a simulated scene.
fn wire_targets() -> Result<Vec<Target>> {
    let cfg = TrackerConfig::kitti();
    let names = cfg.class_names();
    let sim = Sim::from_preset("urban-intersection", None, 7)?;
    let cameras: Vec<String> = sim.cameras().iter().map(|c| c.name.clone()).collect();
    let mut tracker = Tracker::new(cfg.clone(), sim.cameras().to_vec());
    let (mut b3, mut b2, mut frames, mut history) = (vec![], vec![], vec![], vec![]);
    for (seq, f) in sim.frames(40).enumerate() {
        let input = f.to_input(&cfg);
        let capture_ns = (f.time * 1e9) as u64;
        let ego_pose = Pose::from_matrix(&f.ego_pose);
        b3.push(wire::encode(&Boxes3DBatch {
            version: SCHEMA_VERSION,
            sensor: "velodyne".into(),
            seq: seq as u64,
            capture_ns,
            frame_id: "base_link".into(),
            ego_pose,
            boxes: input
                .dets3d
                .iter()
                .filter_map(|d| box3d_msg(d, &names))
                .collect(),
            pose_frame: Some("world".into()),
        }));
        for (c, dets) in input.dets2d.iter().enumerate() {
            b2.push(wire::encode(&Boxes2DBatch {
                version: SCHEMA_VERSION,
                sensor: cameras[c].clone(),
                seq: seq as u64,
                capture_ns,
                boxes: dets.iter().filter_map(|d| box2d_msg(d, &names)).collect(),
            }));
        }
        let tracks: Vec<_> = (tracker.step(&input).iter())
            .map(|t| track_msg(t, &names, &cameras))
            .collect();
        history.extend(tracks.first().map(|t| (capture_ns, t.clone())));
        frames.push(wire::encode(&TrackFrame {
            version: SCHEMA_VERSION,
            site: "site".into(),
            step: seq as u64,
            capture_ns,
            lidar_seq: Some(seq as u64),
            cameras: cameras.clone(),
            frame_id: "world".into(),
            ego_pose,
            tracks,
            late: vec![],
            map: Some(MapFrame {
                frame_id: "map".into(),
                origin: [49.011, 8.4235, 112.9],
                from_world: ego_pose,
            }),
        }));
    }
    let calibs = sim
        .cameras()
        .iter()
        .map(|c| wire::encode(&calib_from_camera(c)));
    let hist = TrackHistory {
        version: SCHEMA_VERSION,
        site: "site".into(),
        id: 1,
        entries: history,
    };
    Ok(vec![
        wire_target("wire-boxes3d", b3, decodes::<Boxes3DBatch>),
        wire_target("wire-boxes2d", b2, decodes::<Boxes2DBatch>),
        wire_target("wire-calib", calibs.collect(), decodes::<wire::CameraCalib>),
        wire_target("wire-tracks", frames, decodes::<TrackFrame>),
        wire_target(
            "wire-history",
            vec![wire::encode(&hist)],
            decodes::<TrackHistory>,
        ),
        wire_target(
            "wire-status",
            vec![wire::encode(&status_seed())],
            decodes::<Status>,
        ),
    ])
}

fn wire_target(name: &'static str, seeds: Vec<Vec<u8>>, run: fn(&[u8]) -> bool) -> Target {
    Target {
        name,
        shape: Shape::Cbor,
        seeds,
        run,
    }
}

/// A status as a tracker with one camera answers it.
fn status_seed() -> Status {
    Status {
        version: SCHEMA_VERSION,
        site: "site".into(),
        uptime_s: 12.5,
        steps: 120,
        camera_only_steps: 3,
        tracks_active: 17,
        lidar_batches: 117,
        lidar_restarts: 0,
        lidar_gone: 0,
        lidar_missed: 0,
        cameras: vec![CameraStatus {
            sensor: "image_02".into(),
            alive: true,
            batches: 120,
            fused: 118,
            dropped: BTreeMap::from([("late".to_string(), 2)]),
            gone: 0,
            restarts: 0,
            missed: 0,
        }],
        rejected: BTreeMap::from([("malformed".to_string(), 4)]),
        latency: LatencyStatus {
            count: 117,
            p50_ms: 0.2,
            p99_ms: 0.9,
            max_ms: 1.4,
        },
        remote: [(
            "rsu-1".to_string(),
            RemoteSiteStatus {
                frames: 100,
                used: true,
                ignored: false,
                compared: 80,
                disagreed: 3,
                stale: 2,
            },
        )]
        .into(),
    }
}

/// Text of a file, or an error naming it.
fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// The first `n` lines of each of the files (whole lines), as seeds.
fn head(paths: &[std::path::PathBuf], n: usize) -> Result<Vec<Vec<u8>>> {
    paths
        .iter()
        .map(|p| {
            let text = String::from_utf8_lossy(&read(p)?).into_owned();
            let mut s: String = text.lines().take(n).collect::<Vec<_>>().join("\n");
            s.push('\n');
            Ok(s.into_bytes())
        })
        .collect()
}

fn text_target(name: &'static str, seeds: Vec<Vec<u8>>, run: fn(&[u8]) -> bool) -> Target {
    Target {
        name,
        shape: Shape::Text,
        seeds,
        run,
    }
}

/// The KITTI parsers, seeded with two sequences' files.
fn kitti_targets(k: &Path) -> Result<Vec<Target>> {
    let seqs = ["0000", "0011"];
    let files = |dir: &str, ext: &str| -> Vec<std::path::PathBuf> {
        seqs.iter()
            .map(|s| k.join(dir).join(format!("{s}.{ext}")))
            .collect()
    };
    Ok(vec![
        text_target(
            "kitti-det3d",
            head(&files("detections/pointrcnn/car", "txt"), 200)?,
            |b| text_of(b).is_some_and(|t| parse_det3d(t, Path::new("fuzz")).is_ok()),
        ),
        text_target(
            "kitti-det2d",
            head(&files("detections/rrc/car", "txt"), 200)?,
            |b| text_of(b).is_some_and(|t| parse_det2d(t, Path::new("fuzz")).is_ok()),
        ),
        text_target("kitti-labels", head(&files("label_02", "txt"), 200)?, |b| {
            text_of(b).is_some_and(|t| parse_tracking_text(t, Path::new("fuzz")).is_ok())
        }),
        text_target("kitti-calib", head(&files("calib", "txt"), 20)?, |b| {
            text_of(b).is_some_and(|t| Calib::parse(t, Path::new("fuzz")).is_ok())
        }),
        text_target("kitti-oxts", head(&files("oxts", "txt"), 50)?, |b| {
            text_of(b).is_some_and(|t| parse_oxts(t, Path::new("fuzz")).is_ok())
        }),
    ])
}

/// UTF-8 text, as the file readers require (anything else is their I/O error).
fn text_of(b: &[u8]) -> Option<&str> {
    std::str::from_utf8(b).ok()
}

/// The nuScenes files, seeded with what the simulator writes in the dataset's layout.
fn nuscenes_targets(work: &Path) -> Result<Vec<Target>> {
    use crate::dataset::sim::nuscenes::{NuSimOptions, write_one_scene};
    let root = work.join("nuscenes");
    let opts = NuSimOptions::val(3);
    write_one_scene(&root, "urban-intersection", 3, &opts)?;
    let json = |name, seeds, run| Target {
        name,
        shape: Shape::Json,
        seeds,
        run,
    };
    Ok(vec![
        json(
            "nuscenes-det3d",
            vec![json_head(&read(&root.join("det3d.json"))?, 4)],
            |b| Submission::<DetectionBox>::from_reader(b, Path::new("fuzz")).is_ok(),
        ),
        json(
            "nuscenes-det2d",
            vec![json_head(&read(&root.join("det2d.json"))?, 6)],
            |b| Det2dFile::from_reader(b, Path::new("fuzz")).is_ok(),
        ),
        json(
            "nuscenes-annotations",
            vec![json_head(
                &read(&root.join(opts.version).join("sample_annotation.json"))?,
                30,
            )],
            |b| read_table_from::<SampleAnnotationRecord>(b, Path::new("fuzz"), |_| true).is_ok(),
        ),
    ])
}

/// A smaller seed of a JSON file: the first `n` records of a top-level array, or of the
/// `results` map (a submission); the file itself when it is neither.
fn json_head(bytes: &[u8], n: usize) -> Vec<u8> {
    use serde_json::Value;
    let Ok(mut v) = serde_json::from_slice::<Value>(bytes) else {
        return bytes.to_vec();
    };
    match &mut v {
        Value::Array(a) => a.truncate(n),
        Value::Object(m) => {
            if let Some(Value::Object(r)) = m.get_mut("results") {
                let keep: Vec<String> = r.keys().take(n).cloned().collect();
                r.retain(|k, _| keep.contains(k));
            }
        }
        _ => {}
    }
    serde_json::to_vec(&v).unwrap_or_else(|_| bytes.to_vec())
}

/// The configuration readers, seeded with the shipped files.
fn config_targets() -> Vec<Target> {
    let seeds = |v: &[&str]| v.iter().map(|s| s.as_bytes().to_vec()).collect();
    vec![
        text_target(
            "config-tracker",
            seeds(&[
                include_str!("../../../config/kitti.toml"),
                include_str!("../../../config/nuscenes.toml"),
                include_str!("../../../config/ab3dmot.toml"),
            ]),
            |b| text_of(b).is_some_and(|t| TrackerConfig::from_toml(t).is_ok()),
        ),
        text_target(
            "config-rig",
            seeds(&[
                include_str!("../../../config/rigs/surround.toml"),
                include_str!("../../../config/rigs/pole.toml"),
            ]),
            |b| text_of(b).is_some_and(|t| Rig::from_toml(t).is_ok()),
        ),
        text_target(
            "config-sim",
            seeds(&[include_str!("../../../config/sim/urban-intersection.toml")]),
            |b| text_of(b).is_some_and(|t| SimConfig::from_toml(t).is_ok()),
        ),
    ]
}

/// A selector as Zenoh parses it (`k=v;k=v`), then the tracks query.
fn run_query(b: &[u8]) -> bool {
    let Some(t) = text_of(b) else { return false };
    let p = zenoh::query::Parameters::from(t);
    TrackQuery::parse(p.iter()).is_ok()
}
