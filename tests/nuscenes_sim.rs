//! `eagermot sim --format nuscenes` (docs/nuscenes.md §5.2): simulated scenes written in the
//! nuScenes layout and read back with the project's reader, compared with the simulation
//! itself (names, times, calibration, poses, every annotation, the detection files), the
//! writer's determinism, and the errors of what cannot be written.

mod common;

use eagermot::dataset::nuscenes::reader::{NuCamera, NuScenes, Pose};
use eagermot::dataset::nuscenes::splits::VAL;
use eagermot::dataset::nuscenes::submission::{DetectionBox, Submission};
use eagermot::dataset::nuscenes::{CameraChannel, read_nuscenes};
use eagermot::dataset::sim::nuscenes::{NuSimOptions, SceneSpec, key_frame_sim, write_nuscenes};
use eagermot::dataset::sim::{Sim, SimFrame};
use nalgebra::{Point3, Vector3};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

const VERSION: &str = "v1.0-trainval";
const SAMPLES: usize = 10;

/// Three scenes on two rigs: the surround rig driving, the roadside pole standing.
fn specs() -> Vec<SceneSpec> {
    [
        ("urban-intersection", 101),
        ("highway", 102),
        ("roadside", 103),
    ]
    .map(|(preset, seed)| SceneSpec {
        preset: preset.into(),
        seed,
    })
    .to_vec()
}

fn options() -> NuSimOptions<'static> {
    NuSimOptions {
        version: VERSION,
        split: "val",
        samples: SAMPLES,
        rig_file: None,
    }
}

/// Writes the three scenes under a fresh folder.
fn write(name: &str) -> PathBuf {
    let root = common::temp_dir(&format!("nuscenes-sim-{name}"));
    let summary = write_nuscenes(&root, &specs(), &options()).expect("write the scenes");
    assert_eq!(
        (summary.written.scenes, summary.written.samples),
        (3, 3 * SAMPLES)
    );
    root
}

/// The simulation of each scene, as the writer ran it.
fn simulations() -> Vec<(Sim, Vec<SimFrame>)> {
    specs()
        .iter()
        .map(|s| {
            let sim = key_frame_sim(&s.preset, None, s.seed).expect("preset");
            let frames = sim.frames(SAMPLES).collect();
            (sim, frames)
        })
        .collect()
}

fn read(root: &Path) -> NuScenes {
    read_nuscenes(root, VERSION).expect("read the written version folder")
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn scenes_samples_sensors_and_poses_are_as_simulated() {
    let root = write("layout");
    let nu = read(&root);
    let names: Vec<&str> = nu.scenes().iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, VAL[..3]);
    for (scene, (sim, _)) in nu.scenes().iter().zip(simulations()) {
        let rig = &sim.rig;
        assert_eq!(scene.samples.len(), SAMPLES, "{}", scene.name);
        for pair in scene.samples.windows(2) {
            assert_eq!(pair[1].timestamp - pair[0].timestamp, 500_000);
        }
        for s in &scene.samples {
            assert_eq!(s.lidar.timestamp, s.timestamp);
            let lidar_t = rig.lidar.pose.translation;
            assert_eq!(
                lidar_t, [0.0; 3],
                "the shipped rigs' ego frame is the LiDAR's"
            );
            let t = s.lidar.extrinsic.translation;
            assert!(close(t[2], -rig.ground_z, 1e-12), "LiDAR z {}", t[2]);
            assert!(close(t[0], 0.0, 1e-12) && close(t[1], 0.0, 1e-12));
            assert_eq!(s.lidar.ego_pose.translation[2], 0.0);
            assert_eq!(s.cameras.len(), 6);
            for cam in &s.cameras {
                let spec = rig
                    .cameras
                    .iter()
                    .find(|c| c.name.to_uppercase() == cam.channel.name())
                    .expect("a rig camera of this channel");
                let k = cam.intrinsic;
                assert_eq!(
                    [k[0][0], k[1][1], k[0][2], k[1][2]],
                    [spec.fx, spec.fy, spec.cx, spec.cy]
                );
                assert_eq!(
                    [k[0][1], k[1][0], k[2][0], k[2][1], k[2][2]],
                    [0., 0., 0., 0., 1.]
                );
                assert_eq!(
                    (f64::from(cam.width), f64::from(cam.height)),
                    (spec.width, spec.height)
                );
                assert_eq!(cam.ego_pose, s.lidar.ego_pose);
                assert_eq!(cam.timestamp, s.timestamp);
            }
        }
    }
}

/// The 8 corners of a nuScenes box (centre, [w, l, h], quaternion) in the global frame.
fn corners(translation: [f64; 3], size: [f64; 3], rotation: [f64; 4]) -> Vec<Point3<f64>> {
    let pose = Pose {
        translation,
        rotation,
    }
    .isometry();
    let [w, l, h] = size;
    let mut out = Vec::new();
    for sx in [-0.5, 0.5] {
        for sy in [-0.5, 0.5] {
            for sz in [-0.5, 0.5] {
                out.push(pose * Point3::new(sx * l, sy * w, sz * h));
            }
        }
    }
    out
}

/// A global point's pixel in a camera image (`None` behind it), through the camera's own
/// ego pose and calibration, as the devkit projects.
fn project(cam: &NuCamera, p: &Point3<f64>) -> Option<[f64; 2]> {
    let in_cam = cam.extrinsic.isometry().inverse() * cam.ego_pose.isometry().inverse() * p;
    if in_cam.z <= 0.0 {
        return None;
    }
    let k = cam.intrinsic;
    let v = Vector3::new(in_cam.x, in_cam.y, in_cam.z);
    let row = |r: usize| k[r][0] * v.x + k[r][1] * v.y + k[r][2] * v.z;
    Some([row(0) / row(2), row(1) / row(2)])
}

#[test]
fn every_annotation_is_the_simulated_box_in_the_global_frame() {
    let root = write("annotations");
    let nu = read(&root);
    let mut projected = 0;
    for (scene, (sim, frames)) in nu.scenes().iter().zip(simulations()) {
        let ground_z = sim.rig.ground_z;
        let simulated: usize = frames.iter().map(|f| f.gt.len()).sum();
        let written: usize = scene.samples.iter().map(|s| s.annotations.len()).sum();
        assert_eq!(written, simulated, "{}", scene.name);
        let mut instances = HashSet::new();
        for (s, f) in scene.samples.iter().zip(&frames) {
            for (a, g) in s.annotations.iter().zip(&f.gt) {
                let b = &g.world;
                let expect = [b.center[0], b.center[1], b.center[2] - ground_z];
                for (got, want) in a.translation.iter().zip(expect) {
                    assert!(close(*got, want, 1e-9), "{a:?} vs {b:?}");
                }
                assert_eq!(a.size, [b.size[1], b.size[0], b.size[2]]);
                let yaw = 2.0 * a.rotation[3].atan2(a.rotation[0]);
                assert!(
                    close(yaw.sin(), b.yaw.sin(), 1e-12) && close(yaw.cos(), b.yaw.cos(), 1e-12)
                );
                assert_eq!(a.num_radar_pts, 0);
                instances.insert((a.instance_token.clone(), g.id));
                // The annotation seen through the written calibration lands where the
                // simulator projected the object, for boxes wholly inside an image.
                for (c, spec) in sim.rig.cameras.iter().enumerate() {
                    let Some(b2) = g.boxes2d[c] else { continue };
                    if b2.x1 <= 1.0
                        || b2.y1 <= 1.0
                        || b2.x2 >= spec.width - 1.0
                        || b2.y2 >= spec.height - 1.0
                    {
                        continue;
                    }
                    let channel =
                        CameraChannel::from_name(&spec.name.to_uppercase()).expect("channel");
                    let cam = s.camera(channel).expect("camera image");
                    let px: Option<Vec<[f64; 2]>> = corners(a.translation, a.size, a.rotation)
                        .iter()
                        .map(|p| project(cam, p))
                        .collect();
                    let Some(px) = px else { continue };
                    let x1 = px.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
                    let x2 = px.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
                    let y1 = px.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
                    let y2 = px.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
                    for (u, v) in [(x1, b2.x1), (y1, b2.y1), (x2, b2.x2), (y2, b2.y2)] {
                        assert!(close(u, v, 1e-6), "{}: {u} vs {v}", spec.name);
                    }
                    projected += 1;
                }
            }
        }
        // One instance per simulated object, none shared.
        let tokens: HashSet<&String> = instances.iter().map(|(t, _)| t).collect();
        let ids: HashSet<u64> = instances.iter().map(|(_, id)| *id).collect();
        assert_eq!(
            (tokens.len(), ids.len()),
            (instances.len(), instances.len())
        );
    }
    assert!(
        projected > 100,
        "only {projected} boxes compared in the images"
    );
}

#[test]
fn the_detection_files_cover_every_sample_and_camera_image() {
    let root = write("detections");
    let nu = read(&root);
    let sims = simulations();
    let det3d = Submission::<DetectionBox>::read(&root.join("det3d.json")).expect("det3d.json");
    let samples: HashSet<&str> = nu
        .scenes()
        .iter()
        .flat_map(|s| s.samples.iter().map(|x| x.token.as_str()))
        .collect();
    let keys: HashSet<&str> = det3d.results.keys().map(String::as_str).collect();
    assert_eq!(keys, samples);
    for (token, boxes) in &det3d.results {
        assert!(boxes.iter().all(|b| &b.place.sample_token == token));
    }
    let simulated_3d: usize = sims
        .iter()
        .flat_map(|(_, f)| f)
        .map(|f| f.dets3d.len())
        .sum();
    assert_eq!(
        det3d.results.values().map(Vec::len).sum::<usize>(),
        simulated_3d
    );
    let text = std::fs::read_to_string(root.join("det2d.json")).expect("det2d.json");
    let det2d: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let results = det2d["results"].as_object().expect("results object");
    let images: HashSet<&str> = nu
        .scenes()
        .iter()
        .flat_map(|s| &s.samples)
        .flat_map(|s| s.cameras.iter().map(|c| c.token.as_str()))
        .collect();
    let keys: HashSet<&str> = results.keys().map(String::as_str).collect();
    assert_eq!(keys, images);
    let mut boxes_2d = 0;
    for boxes in results.values() {
        for b in boxes.as_array().expect("a list of boxes") {
            let bbox: Vec<f64> = b["bbox"]
                .as_array()
                .expect("bbox")
                .iter()
                .filter_map(|v| v.as_f64())
                .collect();
            assert!(bbox.len() == 4 && bbox[2] >= 0.0 && bbox[3] >= 0.0, "{b}");
            let name = b["category_name"].as_str().expect("category_name");
            assert!(
                [
                    "vehicle.car",
                    "vehicle.truck",
                    "human.pedestrian.adult",
                    "vehicle.bicycle"
                ]
                .contains(&name),
                "{name}"
            );
            boxes_2d += 1;
        }
    }
    let simulated_2d: usize = sims
        .iter()
        .flat_map(|(_, f)| f)
        .flat_map(|f| &f.dets2d)
        .map(Vec::len)
        .sum();
    assert_eq!(boxes_2d, simulated_2d);
}

/// Every file of a folder, by relative path.
fn files(root: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).expect("read dir") {
            let p = e.expect("dir entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(root).expect("under root").to_path_buf();
                out.push((rel, std::fs::read(&p).expect("read file")));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn two_runs_write_byte_identical_files() {
    let a = files(&write("twice-a"));
    let b = files(&write("twice-b"));
    let names: Vec<&Path> = a.iter().map(|(p, _)| p.as_path()).collect();
    assert_eq!(names.len(), 13 + 1 + 1 + 2, "{names:?}");
    assert_eq!(a, b);
}

#[test]
fn what_cannot_be_written_is_refused_with_a_reason() {
    let root = common::temp_dir("nuscenes-sim-refused");
    let kitti_rig = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/rigs/kitti.toml");
    let opts = NuSimOptions {
        rig_file: Some(&kitti_rig),
        ..options()
    };
    let e = write_nuscenes(&root, &specs()[..1], &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"image_02\"") && e.contains("cam_front"), "{e}");
    let mini = NuSimOptions {
        split: "mini_val",
        version: "v1.0-mini",
        ..options()
    };
    let e = write_nuscenes(&root, &specs(), &mini)
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 scenes") && e.contains("2 scene names"), "{e}");
    let wrong_version = NuSimOptions {
        version: "v1.0-mini",
        ..options()
    };
    let e = write_nuscenes(&root, &specs(), &wrong_version)
        .unwrap_err()
        .to_string();
    assert!(e.contains("v1.0-trainval"), "{e}");
    let custom = NuSimOptions {
        split: "train",
        ..options()
    };
    let e = write_nuscenes(&root, &specs(), &custom)
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"train\""), "{e}");
    assert!(
        !root.join(VERSION).exists(),
        "nothing is written on an error"
    );
}
