//! The nuScenes reader on a small synthetic version folder written with the real layout
//! (`<root>/<version>/*.json`): scene and sample order, derived fields (category name and
//! class, channels, key frames), calibration and poses, and the errors of a broken folder.

use eagermot::dataset::nuscenes::{CameraChannel, NuClass, NuScenes, read_nuscenes};
use eagermot::error::Error;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

const VERSION: &str = "v1.0-synthetic";

/// A fresh dataset root under target/test-out/ for one test.
fn temp_root(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target/test-out")
        .join(format!("nuscenes-tables-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(p.join(VERSION)).expect("create test output folder");
    p
}

fn write_table(root: &Path, table: &str, rows: &Value) {
    let path = root.join(VERSION).join(format!("{table}.json"));
    let text = serde_json::to_string_pretty(rows).expect("serialise table");
    std::fs::write(&path, text).expect("write table");
}

/// Scene 1 has samples a, b, c; scene 2 has d, e.
const SCENES: [(&str, &str, &[&str]); 2] = [
    ("scene-tok-1", "scene-0001", &["s-a", "s-b", "s-c"]),
    ("scene-tok-2", "scene-0002", &["s-d", "s-e"]),
];

/// The i-th sample overall (0..5) in scene order: its timestamp and its lidar ego x.
fn sample_time(i: usize) -> i64 {
    1_532_402_927_647_951 + 500_000 * i as i64
}

fn lidar_ego_x(i: usize) -> f64 {
    400.0 + i as f64
}

fn cam_ego_x(i: usize, cam: &str) -> f64 {
    lidar_ego_x(i) + if cam == "front" { 0.01 } else { 0.02 }
}

const K_FRONT: [[f64; 3]; 3] = [[1266.4, 0.0, 816.3], [0.0, 1266.4, 491.5], [0.0, 0.0, 1.0]];
const K_BACK_LEFT: [[f64; 3]; 3] = [[1272.6, 0.0, 826.6], [0.0, 1272.6, 479.8], [0.0, 0.0, 1.0]];
const LIDAR_T: [f64; 3] = [0.943713, 0.0, 1.84023];
const LIDAR_Q: [f64; 4] = [
    0.7077955119163518,
    -0.006492242056004365,
    0.010646214713995808,
    -0.7063073142877817,
];

/// Writes the whole synthetic version folder. Extra fields of the real tables are included
/// where they exist, to check that they are ignored.
fn write_dataset(root: &Path) {
    write_table(
        root,
        "log",
        &json!([
            {"token": "log-1", "logfile": "n015-2018-07-24", "vehicle": "n015",
             "date_captured": "2018-07-24", "location": "singapore-onenorth"},
            {"token": "log-2", "logfile": "n008-2018-08-01", "vehicle": "n008",
             "date_captured": "2018-08-01", "location": "boston-seaport"},
        ]),
    );
    // The scene table's order is the reader's order: scene 1 first.
    let scenes: Vec<Value> = SCENES
        .iter()
        .enumerate()
        .map(|(k, (token, name, samples))| {
            json!({"token": token, "name": name, "description": "synthetic",
                   "log_token": format!("log-{}", k + 1), "nbr_samples": samples.len(),
                   "first_sample_token": samples[0],
                   "last_sample_token": samples[samples.len() - 1]})
        })
        .collect();
    write_table(root, "scene", &Value::Array(scenes));

    // Samples, listed deliberately out of order.
    let mut samples = Vec::new();
    let mut i = 0;
    for (scene, _, tokens) in SCENES {
        for (k, token) in tokens.iter().enumerate() {
            let prev = if k == 0 { "" } else { tokens[k - 1] };
            let next = tokens.get(k + 1).copied().unwrap_or("");
            samples.push(json!({"token": token, "timestamp": sample_time(i),
                                "scene_token": scene, "prev": prev, "next": next}));
            i += 1;
        }
    }
    let shuffled: Vec<Value> = [2, 4, 0, 3, 1]
        .iter()
        .map(|&k| samples[k].clone())
        .collect();
    write_table(root, "sample", &Value::Array(shuffled));

    write_table(
        root,
        "sensor",
        &json!([
            {"token": "sensor-lidar", "channel": "LIDAR_TOP", "modality": "lidar"},
            {"token": "sensor-front", "channel": "CAM_FRONT", "modality": "camera"},
            {"token": "sensor-back-left", "channel": "CAM_BACK_LEFT", "modality": "camera"},
            {"token": "sensor-radar", "channel": "RADAR_FRONT", "modality": "radar"},
        ]),
    );
    write_table(
        root,
        "calibrated_sensor",
        &json!([
            {"token": "cs-lidar", "sensor_token": "sensor-lidar", "translation": LIDAR_T,
             "rotation": LIDAR_Q, "camera_intrinsic": []},
            {"token": "cs-front", "sensor_token": "sensor-front",
             "translation": [1.70079, 0.0159, 1.51095],
             "rotation": [0.4998, -0.5030, 0.4998, -0.4974], "camera_intrinsic": K_FRONT},
            {"token": "cs-back-left", "sensor_token": "sensor-back-left",
             "translation": [1.03569, 0.48480, 1.59097],
             "rotation": [0.6924, -0.7031, -0.1102, 0.1119], "camera_intrinsic": K_BACK_LEFT},
            {"token": "cs-radar", "sensor_token": "sensor-radar",
             "translation": [3.412, 0.0, 0.5], "rotation": [1.0, 0.0, 0.0, 0.0],
             "camera_intrinsic": []},
        ]),
    );

    // Per sample: key frames of the back-left camera, the lidar, the front camera and the
    // radar (the cameras out of channel order), plus a lidar sweep that is not a key frame.
    let mut data = Vec::new();
    let mut poses = Vec::new();
    let mut i = 0;
    for (_, _, tokens) in SCENES {
        for token in tokens {
            let t = sample_time(i);
            let readings: [(&str, &str, f64, i64, u32, u32, bool); 5] = [
                (
                    "back-left",
                    "cs-back-left",
                    cam_ego_x(i, "back-left"),
                    t + 37_000,
                    1600,
                    900,
                    true,
                ),
                ("lidar", "cs-lidar", lidar_ego_x(i), t, 0, 0, true),
                (
                    "front",
                    "cs-front",
                    cam_ego_x(i, "front"),
                    t + 12_000,
                    1600,
                    900,
                    true,
                ),
                (
                    "radar",
                    "cs-radar",
                    lidar_ego_x(i) + 0.5,
                    t + 3_000,
                    0,
                    0,
                    true,
                ),
                (
                    "sweep",
                    "cs-lidar",
                    lidar_ego_x(i) - 0.5,
                    t - 50_000,
                    0,
                    0,
                    false,
                ),
            ];
            for (what, cs, x, ts, w, h, key) in readings {
                let sd = format!("sd-{token}-{what}");
                let pose = format!("ep-{token}-{what}");
                data.push(
                    json!({"token": sd, "sample_token": token, "ego_pose_token": pose,
                                 "calibrated_sensor_token": cs, "timestamp": ts,
                                 "fileformat": if w > 0 { "jpg" } else { "pcd" },
                                 "is_key_frame": key, "height": h, "width": w,
                                 "filename": format!("samples/{what}/{sd}"),
                                 "prev": "", "next": ""}),
                );
                poses.push(
                    json!({"token": pose, "timestamp": ts, "translation": [x, 1200.0, 0.0],
                                  "rotation": [0.5720, -0.0016, 0.0117, -0.8201]}),
                );
            }
            i += 1;
        }
    }
    write_table(root, "sample_data", &Value::Array(data));
    write_table(root, "ego_pose", &Value::Array(poses));

    write_table(
        root,
        "category",
        &json!([
            {"token": "cat-car", "name": "vehicle.car", "description": "car", "index": 17},
            {"token": "cat-adult", "name": "human.pedestrian.adult", "description": "adult"},
            {"token": "cat-rack", "name": "static_object.bicycle_rack", "description": "rack"},
            {"token": "cat-barrier", "name": "movable_object.barrier", "description": "barrier"},
        ]),
    );
    write_table(
        root,
        "instance",
        &json!([
            {"token": "inst-car", "category_token": "cat-car", "nbr_annotations": 2,
             "first_annotation_token": "ann-car-a", "last_annotation_token": "ann-car-b"},
            {"token": "inst-adult", "category_token": "cat-adult", "nbr_annotations": 1,
             "first_annotation_token": "ann-adult-b", "last_annotation_token": "ann-adult-b"},
            {"token": "inst-rack", "category_token": "cat-rack", "nbr_annotations": 1,
             "first_annotation_token": "ann-rack-a", "last_annotation_token": "ann-rack-a"},
            {"token": "inst-barrier", "category_token": "cat-barrier", "nbr_annotations": 1,
             "first_annotation_token": "ann-barrier-d", "last_annotation_token": "ann-barrier-d"},
        ]),
    );
    let ann = |token: &str, sample: &str, inst: &str, x: f64, lidar: u32, radar: u32| {
        json!({"token": token, "sample_token": sample, "instance_token": inst,
               "visibility_token": "4", "attribute_tokens": [],
               "translation": [x, 1210.0, 1.0], "size": [1.9, 4.6, 1.7],
               "rotation": [0.9, 0.0, 0.0, 0.4359], "prev": "", "next": "",
               "num_lidar_pts": lidar, "num_radar_pts": radar})
    };
    write_table(
        root,
        "sample_annotation",
        &json!([
            ann("ann-adult-b", "s-b", "inst-adult", 410.0, 12, 0),
            ann("ann-car-a", "s-a", "inst-car", 420.0, 250, 3),
            ann("ann-rack-a", "s-a", "inst-rack", 405.0, 30, 0),
            ann("ann-barrier-d", "s-d", "inst-barrier", 430.0, 0, 1),
            ann("ann-car-b", "s-b", "inst-car", 421.0, 240, 2),
        ]),
    );
}

fn read(root: &Path) -> NuScenes {
    read_nuscenes(root, VERSION).expect("the synthetic dataset reads")
}

#[test]
fn scenes_and_samples_come_in_table_and_linked_list_order() {
    let root = temp_root("order");
    write_dataset(&root);
    let nu = read(&root);
    assert_eq!(nu.version(), VERSION);
    let got: Vec<(&str, &str, &str, Vec<&str>)> = nu
        .scenes()
        .iter()
        .map(|s| {
            let samples = s.samples.iter().map(|x| x.token.as_str()).collect();
            (
                s.token.as_str(),
                s.name.as_str(),
                s.location.as_str(),
                samples,
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            (
                "scene-tok-1",
                "scene-0001",
                "singapore-onenorth",
                vec!["s-a", "s-b", "s-c"]
            ),
            (
                "scene-tok-2",
                "scene-0002",
                "boston-seaport",
                vec!["s-d", "s-e"]
            ),
        ]
    );
    let times: Vec<i64> = nu
        .scenes()
        .iter()
        .flat_map(|s| s.samples.iter().map(|x| x.timestamp))
        .collect();
    assert_eq!(times, (0..5).map(sample_time).collect::<Vec<_>>());
    assert_eq!(nu.num_samples(), 5);
    let (scene, sample) = nu.sample("s-d").expect("s-d is a sample");
    assert_eq!(
        (scene.name.as_str(), sample.timestamp),
        ("scene-0002", sample_time(3))
    );
    assert!(nu.sample("sd-s-d-lidar").is_none());
    assert_eq!(nu.scene("scene-0002").map(|s| s.samples.len()), Some(2));
}

/// An annotation as the test compares it: token, instance, category, class.
type AnnRow<'a> = (&'a str, &'a str, &'a str, Option<NuClass>);

#[test]
fn annotations_carry_their_derived_category_and_class_in_table_order() {
    let root = temp_root("annotations");
    write_dataset(&root);
    let nu = read(&root);
    let anns: Vec<Vec<AnnRow>> = nu
        .scenes()
        .iter()
        .flat_map(|s| &s.samples)
        .map(|x| {
            x.annotations
                .iter()
                .map(|a| {
                    (
                        a.token.as_str(),
                        a.instance_token.as_str(),
                        a.category.as_str(),
                        a.class,
                    )
                })
                .collect()
        })
        .collect();
    assert_eq!(
        anns,
        [
            vec![
                ("ann-car-a", "inst-car", "vehicle.car", Some(NuClass::Car)),
                (
                    "ann-rack-a",
                    "inst-rack",
                    "static_object.bicycle_rack",
                    None
                ),
            ],
            vec![
                (
                    "ann-adult-b",
                    "inst-adult",
                    "human.pedestrian.adult",
                    Some(NuClass::Pedestrian)
                ),
                ("ann-car-b", "inst-car", "vehicle.car", Some(NuClass::Car)),
            ],
            vec![],
            vec![(
                "ann-barrier-d",
                "inst-barrier",
                "movable_object.barrier",
                None
            )],
            vec![],
        ]
    );
    let car = &nu.scenes()[0].samples[0].annotations[0];
    assert_eq!(car.translation, [420.0, 1210.0, 1.0]);
    assert_eq!(car.size, [1.9, 4.6, 1.7]);
    assert_eq!(car.rotation, [0.9, 0.0, 0.0, 0.4359]);
    assert_eq!((car.num_lidar_pts, car.num_radar_pts), (250, 3));
}

#[test]
fn key_frames_give_the_lidar_and_cameras_with_their_own_poses() {
    let root = temp_root("sensors");
    write_dataset(&root);
    let nu = read(&root);
    for (i, sample) in nu.scenes().iter().flat_map(|s| &s.samples).enumerate() {
        let t = sample_time(i);
        let lidar = &sample.lidar;
        assert_eq!(lidar.token, format!("sd-{}-lidar", sample.token));
        assert_eq!(lidar.timestamp, t);
        assert_eq!(
            lidar.filename,
            format!("samples/lidar/sd-{}-lidar", sample.token)
        );
        assert_eq!(lidar.ego_pose.translation, [lidar_ego_x(i), 1200.0, 0.0]);
        assert_eq!(lidar.ego_pose.rotation, [0.5720, -0.0016, 0.0117, -0.8201]);
        assert_eq!(lidar.extrinsic.translation, LIDAR_T);
        assert_eq!(lidar.extrinsic.rotation, LIDAR_Q);
        // Two cameras, in channel order (front before back-left), radar and sweep left out.
        let channels: Vec<CameraChannel> = sample.cameras.iter().map(|c| c.channel).collect();
        assert_eq!(channels, [CameraChannel::Front, CameraChannel::BackLeft]);
        for (cam, what, k, dt) in [
            (CameraChannel::Front, "front", K_FRONT, 12_000),
            (CameraChannel::BackLeft, "back-left", K_BACK_LEFT, 37_000),
        ] {
            let c = sample.camera(cam).expect("the camera is there");
            assert_eq!(c.token, format!("sd-{}-{what}", sample.token));
            assert_eq!((c.width, c.height, c.timestamp), (1600, 900, t + dt));
            assert_eq!(c.intrinsic, k);
            assert_eq!(c.ego_pose.translation, [cam_ego_x(i, what), 1200.0, 0.0]);
        }
        let front = sample.camera(CameraChannel::Front).expect("front camera");
        assert_eq!(front.extrinsic.translation, [1.70079, 0.0159, 1.51095]);
        assert_eq!(front.extrinsic.rotation, [0.4998, -0.5030, 0.4998, -0.4974]);
        assert!(sample.camera(CameraChannel::Back).is_none());
    }
    // The isometry maps the lidar origin to its translation in the ego frame.
    let iso = nu.scenes()[0].samples[0].lidar.extrinsic.isometry();
    let origin = iso * nalgebra::Point3::origin();
    assert!((origin.coords - nalgebra::Vector3::from(LIDAR_T)).norm() < 1e-12);
}

/// Rewrites sample.json with `edit` applied to the sample `token`.
fn edit_sample(root: &Path, token: &str, edit: impl Fn(&mut Value)) {
    let path = root.join(VERSION).join("sample.json");
    let text = std::fs::read_to_string(&path).expect("read sample.json");
    let mut rows: Value = serde_json::from_str(&text).expect("parse sample.json");
    for row in rows.as_array_mut().expect("an array") {
        if row["token"] == token {
            edit(row);
        }
    }
    write_table(root, "sample", &rows);
}

fn data_error(root: &Path) -> String {
    match read_nuscenes(root, VERSION) {
        Err(e @ Error::Data(_)) => {
            eprintln!("{e}");
            e.to_string()
        }
        other => panic!("expected a data error, got {other:?}"),
    }
}

#[test]
fn a_dangling_next_names_the_file_the_scene_and_the_sample() {
    let root = temp_root("dangling-next");
    write_dataset(&root);
    edit_sample(&root, "s-d", |row| row["next"] = json!("s-nowhere"));
    let msg = data_error(&root);
    let file = root.join(VERSION).join("sample.json");
    assert!(msg.contains(&file.display().to_string()), "{msg}");
    for part in ["scene-tok-2", "scene-0002", "sample s-d", "s-nowhere"] {
        assert!(msg.contains(part), "{part:?} not in {msg}");
    }
}

#[test]
fn a_next_loop_is_an_error_not_a_hang() {
    let root = temp_root("loop");
    write_dataset(&root);
    edit_sample(&root, "s-b", |row| row["next"] = json!("s-a"));
    let msg = data_error(&root);
    assert!(msg.contains("sample s-a of scene scene-tok-1"), "{msg}");
    assert!(msg.contains("loop"), "{msg}");
}

#[test]
fn a_dangling_foreign_key_names_the_file_the_record_and_the_missing_token() {
    let root = temp_root("dangling-key");
    write_dataset(&root);
    write_table(
        &root,
        "instance",
        &json!([{"token": "inst-car", "category_token": "cat-gone"},
                {"token": "inst-adult", "category_token": "cat-adult"},
                {"token": "inst-rack", "category_token": "cat-rack"},
                {"token": "inst-barrier", "category_token": "cat-barrier"}]),
    );
    let msg = data_error(&root);
    let file = root.join(VERSION).join("instance.json");
    assert!(msg.contains(&file.display().to_string()), "{msg}");
    assert!(msg.contains("instance inst-car"), "{msg}");
    assert!(msg.contains("cat-gone"), "{msg}");
    assert!(msg.contains("category.json"), "{msg}");
}

#[test]
fn a_missing_table_file_is_an_io_error_naming_the_path() {
    let root = temp_root("missing");
    write_dataset(&root);
    let path = root.join(VERSION).join("calibrated_sensor.json");
    std::fs::remove_file(&path).expect("remove the table");
    match read_nuscenes(&root, VERSION) {
        Err(Error::Io { path: p, source }) => {
            assert_eq!(p, path);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected an I/O error, got {other:?}"),
    }
    // Tables the reader skips are not required (none of them was written).
    assert!(!root.join(VERSION).join("map.json").exists());
}

#[test]
fn a_malformed_table_names_the_file_and_the_line() {
    let root = temp_root("malformed");
    write_dataset(&root);
    let path = root.join(VERSION).join("sample_annotation.json");
    std::fs::write(
        &path,
        "[\n  {\"token\": \"ann-1\",\n   \"sample_token\": }\n]\n",
    )
    .expect("write the broken table");
    match read_nuscenes(&root, VERSION) {
        Err(e @ Error::Parse(_)) => {
            let msg = e.to_string();
            eprintln!("{msg}");
            let want = format!("{}:3: column ", path.display());
            assert!(msg.starts_with(&want), "{msg}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}
