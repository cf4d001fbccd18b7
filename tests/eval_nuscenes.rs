//! The nuScenes tracking evaluator on the known-answer case of docs/nuscenes.md §4 (two scenes
//! scored by nuscenes-devkit 1.2.0): a GT hole refilled by interpolation, range filters, a
//! prediction hole refilled, a reused track id, an identity switch, a false positive, the 2 m
//! gate, and a class with ground truth but no tracks. And hand scenes for the rules one by one.

use eagermot::dataset::nuscenes::NuClass;
use eagermot::eval::nuscenes::{ClassMetrics, EvalSample, EvalScene, GtBox, PredBox, evaluate};

fn gt(class: NuClass, instance: &str, x: f64, y: f64, num_pts: i64) -> GtBox {
    GtBox {
        class,
        instance: instance.into(),
        translation: [x, y, 1.0],
        num_pts,
    }
}

fn car(id: &str, x: f64, y: f64, score: f64) -> PredBox {
    PredBox {
        class: NuClass::Car,
        tracking_id: id.into(),
        translation: [x, y, 1.0],
        score,
        num_pts: None,
    }
}

fn sample(timestamp: i64, gt: Vec<GtBox>, pred: Vec<PredBox>) -> EvalSample {
    EvalSample {
        timestamp,
        ego: [0.0, 0.0, 0.0],
        gt,
        racks: Vec::new(),
        pred,
    }
}

/// docs/nuscenes.md §4.
fn known_case() -> Vec<EvalScene> {
    use NuClass::{Car, Pedestrian};
    let a = |k: usize| {
        let a1 = [10, 10, 0, 10][k];
        let mut g = vec![
            gt(Car, "instA1", 10.0, 0.0, a1),
            gt(Car, "instA2", 20.0, 5.0, 5),
            gt(Car, "instA3", 60.0, 0.0, 5),
        ];
        if k < 2 {
            g.push(gt(Pedestrian, "instA4", 5.0, -5.0, 3));
        }
        let mut p = vec![car("t1", 10.5, 0.0, 0.9)];
        match k {
            0 => {
                p.push(car("t2", 20.0, 5.3, 0.6));
                p.push(car("t5", 60.2, 0.0, 0.95));
            }
            1 => {
                p.push(car("t2", 20.0, 5.3, 0.8));
                p.push(car("t4", 30.0, -10.0, 0.65));
            }
            _ => p.push(car("t3", 20.0, 5.3, 0.8)),
        }
        sample(1_000_000 + 500_000 * k as i64, g, p)
    };
    let b = |k: usize| {
        let p = match k {
            0 => vec![car("t1", 5.0, 6.0, 0.7)],
            1 => vec![car("t6", 5.0, 7.0, 0.2)],
            _ => vec![car("t1", 5.0, 6.0, 0.5)],
        };
        sample(
            10_000_000 + 500_000 * k as i64,
            vec![gt(Car, "instB1", 5.0, 5.0, 8)],
            p,
        )
    };
    vec![
        EvalScene {
            name: "scene-0103".into(),
            samples: (0..4).map(a).collect(),
        },
        EvalScene {
            name: "scene-0916".into(),
            samples: (0..3).map(b).collect(),
        },
    ]
}

fn near(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() < 1e-6 || (got.is_nan() && want.is_nan()),
        "{what}: {got} (devkit {want})"
    );
}

fn class(r: &eagermot::eval::nuscenes::NuReport, c: NuClass) -> ClassMetrics {
    r.classes
        .iter()
        .find(|(k, _)| *k == c)
        .map(|(_, m)| *m)
        .unwrap()
}

#[test]
fn the_devkit_known_answer_case() {
    let r = evaluate(&known_case()).unwrap();
    let c = class(&r, NuClass::Car);
    for (what, got, want) in [
        ("car AMOTA", c.amota, 0.872857142857143),
        ("car AMOTP", c.amotp, 0.6360606060605974),
        ("car MOTA", c.mota, 9.0 / 11.0),
        ("car MOTP", c.motp, 0.563636),
        ("car recall", c.recall, 1.0),
        ("car MOTAR", c.motar, 0.9),
        ("car GT", c.gt, 11.0),
        ("car TP", c.tp, 10.0),
        ("car FP", c.fp, 1.0),
        ("car FN", c.fn_, 0.0),
        ("car IDS", c.ids, 1.0),
        ("car FRAG", c.frag, 0.0),
        ("car MT", c.mt, 3.0),
        ("car ML", c.ml, 0.0),
        ("car FAF", c.faf, 100.0 / 7.0),
        ("car TID", c.tid, 0.0),
        ("car LGD", c.lgd, 0.0),
    ] {
        near(got, want, what);
    }
    let p = class(&r, NuClass::Pedestrian);
    for (what, got, want) in [
        ("ped AMOTA", p.amota, 0.0),
        ("ped AMOTP", p.amotp, 2.0),
        ("ped MOTA", p.mota, 0.0),
        ("ped MOTP", p.motp, 2.0),
        ("ped recall", p.recall, 0.0),
        ("ped GT", p.gt, 2.0),
        ("ped FN", p.fn_, 2.0),
        ("ped FP", p.fp, f64::NAN),
        ("ped IDS", p.ids, f64::NAN),
        ("ped ML", p.ml, 1.0),
        ("ped FAF", p.faf, 500.0),
        ("ped TID", p.tid, 20.0),
    ] {
        near(got, want, what);
    }
    for k in [NuClass::Bicycle, NuClass::Bus, NuClass::Truck] {
        assert!(class(&r, k).amota.is_nan(), "{k} has no GT");
    }
    let o = r.overall;
    for (what, got, want) in [
        ("AMOTA", o.amota, 0.436428571),
        ("AMOTP", o.amotp, 1.318030303),
        ("MOTA", o.mota, 0.409091),
        ("MOTP", o.motp, 1.281818),
        ("recall", o.recall, 0.5),
        ("MOTAR", o.motar, 0.45),
        ("GT", o.gt, 6.5),
        ("TP", o.tp, 10.0),
        ("FP", o.fp, 1.0),
        ("FN", o.fn_, 2.0),
        ("IDS", o.ids, 1.0),
        ("MT", o.mt, 3.0),
        ("ML", o.ml, 1.0),
        ("FAF", o.faf, 257.142857),
        ("TID", o.tid, 10.0),
        ("LGD", o.lgd, 10.0),
    ] {
        assert!(
            (got - want).abs() < 1e-5,
            "overall {what}: {got} (devkit {want})"
        );
    }
}

#[test]
fn a_perfect_tracker_scores_one_and_a_gate_of_two_metres_is_strict() {
    let scene = |dx: f64| EvalScene {
        name: "s".into(),
        samples: (0..10)
            .map(|k| {
                let x = 5.0 + k as f64;
                sample(
                    k as i64 * 500_000,
                    vec![gt(NuClass::Car, "g", x, 0.0, 5)],
                    vec![car("p", x + dx, 0.0, 0.5)],
                )
            })
            .collect(),
    };
    let perfect = class(&evaluate(&[scene(0.0)]).unwrap(), NuClass::Car);
    near(perfect.amota, 1.0, "AMOTA");
    near(perfect.motp, 0.0, "MOTP");
    near(perfect.mota, 1.0, "MOTA");
    // 1.99 m off: still matched, MOTP 1.99; 2 m off: never matched.
    let near_gate = class(&evaluate(&[scene(1.99)]).unwrap(), NuClass::Car);
    near(near_gate.mota, 1.0, "MOTA at 1.99 m");
    near(near_gate.motp, 1.99, "MOTP at 1.99 m");
    let at_gate = class(&evaluate(&[scene(2.0)]).unwrap(), NuClass::Car);
    assert_eq!((at_gate.amota, at_gate.amotp), (0.0, 2.0));
    assert!(at_gate.fp.is_nan() && at_gate.fn_ == 10.0);
}

#[test]
fn bicycles_in_a_rack_and_boxes_without_points_are_not_evaluated() {
    use eagermot::eval::nuscenes::RackBox;
    let mut s = sample(
        0,
        vec![
            gt(NuClass::Bicycle, "parked", 11.0, 0.0, 4),
            gt(NuClass::Bicycle, "riding", 20.0, 0.0, 4),
            gt(NuClass::Car, "empty", 30.0, 0.0, 0),
        ],
        Vec::new(),
    );
    // A rack 3 m wide and 1 m long, turned by 90° about z: it covers x ∈ [8.5, 11.5] and
    // y ∈ [−0.5, 0.5] (unturned it would miss the bicycle at x = 11).
    let half = std::f64::consts::FRAC_PI_4;
    s.racks.push(RackBox {
        translation: [10.0, 0.0, 1.0],
        size: [3.0, 1.0, 2.0],
        rotation: [half.cos(), 0.0, 0.0, half.sin()],
    });
    let r = evaluate(&[EvalScene {
        name: "racks".into(),
        samples: vec![s],
    }])
    .unwrap();
    assert_eq!(
        class(&r, NuClass::Bicycle).gt,
        1.0,
        "only the riding bicycle"
    );
    assert!(
        class(&r, NuClass::Car).amota.is_nan(),
        "the empty car is not GT"
    );
}

/// Writes the known-answer case as a nuScenes version folder and a submission file, the way
/// the devkit read them (docs/nuscenes.md §4); returns (root, submission path).
fn write_known_case(name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    use serde_json::{Value, json};
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("target/test-out")
        .join(format!("nuscenes-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let dir = root.join("v1.0-mini");
    std::fs::create_dir_all(&dir).unwrap();
    let write = |table: &str, v: Value| {
        std::fs::write(dir.join(format!("{table}.json")), v.to_string()).unwrap();
    };
    let scenes = known_case();
    write(
        "log",
        json!([{"token": "log", "location": "singapore-onenorth"}]),
    );
    write(
        "sensor",
        json!([{"token": "lidar", "channel": "LIDAR_TOP", "modality": "lidar"}]),
    );
    write(
        "calibrated_sensor",
        json!([{"token": "cs", "sensor_token": "lidar", "translation": [0, 0, 1.8],
                "rotation": [1, 0, 0, 0], "camera_intrinsic": []}]),
    );
    write(
        "category",
        json!([{"token": "c-car", "name": "vehicle.car"},
               {"token": "c-ped", "name": "human.pedestrian.adult"}]),
    );
    let (mut scene_rows, mut samples, mut sd, mut poses, mut anns) =
        (vec![], vec![], vec![], vec![], vec![]);
    let mut instances: Vec<(String, &str)> = Vec::new();
    let mut results = serde_json::Map::new();
    for (si, scene) in scenes.iter().enumerate() {
        let tok = |k: usize| format!("{}{k}", ["A", "B"][si]);
        let n = scene.samples.len();
        scene_rows.push(json!({"token": format!("scene{si}"), "name": scene.name,
            "log_token": "log", "first_sample_token": tok(0), "last_sample_token": tok(n - 1)}));
        for (k, s) in scene.samples.iter().enumerate() {
            let next = if k + 1 < n { tok(k + 1) } else { String::new() };
            let prev = if k > 0 { tok(k - 1) } else { String::new() };
            samples.push(json!({"token": tok(k), "timestamp": s.timestamp,
                "scene_token": format!("scene{si}"), "prev": prev, "next": next}));
            poses.push(
                json!({"token": format!("ep-{}", tok(k)), "translation": [0, 0, 0],
                "rotation": [1, 0, 0, 0], "timestamp": s.timestamp}),
            );
            sd.push(
                json!({"token": format!("sd-{}", tok(k)), "sample_token": tok(k),
                "ego_pose_token": format!("ep-{}", tok(k)), "calibrated_sensor_token": "cs",
                "filename": "", "fileformat": "pcd", "width": 0, "height": 0,
                "timestamp": s.timestamp, "is_key_frame": true, "prev": "", "next": ""}),
            );
            for (a, g) in s.gt.iter().enumerate() {
                let cat = if g.class == NuClass::Car {
                    "c-car"
                } else {
                    "c-ped"
                };
                if !instances.iter().any(|(i, _)| *i == g.instance) {
                    instances.push((g.instance.clone(), cat));
                }
                let size = if g.class == NuClass::Car {
                    [1.9, 4.5, 1.6]
                } else {
                    [0.7, 0.7, 1.8]
                };
                anns.push(
                    json!({"token": format!("ann-{}-{a}", tok(k)), "sample_token": tok(k),
                    "instance_token": g.instance, "translation": g.translation, "size": size,
                    "rotation": [1, 0, 0, 0], "num_lidar_pts": g.num_pts, "num_radar_pts": 0,
                    "attribute_tokens": [], "visibility_token": "", "prev": "", "next": ""}),
                );
            }
            let boxes: Vec<Value> = s
                .pred
                .iter()
                .map(|p| {
                    json!({"sample_token": tok(k),
                "translation": p.translation, "size": [1.9, 4.5, 1.6], "rotation": [1, 0, 0, 0],
                "velocity": [0, 0], "tracking_id": p.tracking_id, "tracking_name": "car",
                "tracking_score": p.score})
                })
                .collect();
            results.insert(tok(k), Value::Array(boxes));
        }
    }
    write("scene", Value::Array(scene_rows));
    write("sample", Value::Array(samples));
    write("sample_data", Value::Array(sd));
    write("ego_pose", Value::Array(poses));
    write("sample_annotation", Value::Array(anns));
    write(
        "instance",
        Value::Array(
            instances
                .iter()
                .map(|(i, c)| json!({"token": i, "category_token": c}))
                .collect(),
        ),
    );
    let sub = root.join("submission.json");
    let meta = json!({"use_camera": false, "use_lidar": true, "use_radar": false,
                      "use_map": false, "use_external": false});
    std::fs::write(&sub, json!({"meta": meta, "results": results}).to_string()).unwrap();
    (root, sub)
}

#[test]
fn tables_and_submission_files_give_the_devkit_numbers() {
    use eagermot::dataset::nuscenes::read_nuscenes;
    use eagermot::dataset::nuscenes::submission::Submission;
    use eagermot::eval::nuscenes::{eval_scenes, split_scenes};
    let (root, sub_path) = write_known_case("files");
    let ns = read_nuscenes(&root, "v1.0-mini").unwrap();
    let scenes = split_scenes(&ns, "all").unwrap();
    assert_eq!(scenes, ["scene-0103", "scene-0916"]);
    let sub = Submission::read(&sub_path).unwrap();
    let (inputs, extra) = eval_scenes(&ns, &scenes, &sub).unwrap();
    assert_eq!(extra, 0);
    let r = evaluate(&inputs).unwrap();
    near(
        class(&r, NuClass::Car).amota,
        0.872857142857143,
        "car AMOTA",
    );
    near(r.overall.amotp, 1.318030303, "overall AMOTP");
    assert!(r.table().contains("overall"), "{}", r.table());
    // A split file selects scenes; a submission without one of their samples is an error.
    std::fs::write(
        root.join("v1.0-mini/splits.json"),
        r#"{"one": ["scene-0916"], "bad": ["scene-9999"]}"#,
    )
    .unwrap();
    let one = split_scenes(&ns, "one").unwrap();
    let (inputs, extra) = eval_scenes(&ns, &one, &sub).unwrap();
    assert_eq!((inputs.len(), extra), (1, 4));
    assert!(
        split_scenes(&ns, "bad")
            .unwrap_err()
            .to_string()
            .contains("scene-9999")
    );
    let mut partial = sub.clone();
    partial.results.remove("B1");
    let e = eval_scenes(&ns, &one, &partial).unwrap_err().to_string();
    assert!(e.contains("B1") && e.contains("scene-0916"), "{e}");
}
