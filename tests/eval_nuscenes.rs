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
