//! The hand-computable scenes of `docs/evaluation.md` §C.2, under both protocols, plus a few
//! cases pinning the input handling.

use eagermot::eval::*;
use std::path::Path;

/// One object line: KITTI tracking fields, the score appended when given.
#[derive(Clone)]
struct Obj {
    frame: u32,
    id: i64,
    kind: &'static str,
    trunc: i32,
    occ: i32,
    bbox: [f64; 4],
    x: f64,
    z: f64,
    score: Option<f64>,
}

impl Obj {
    fn text(&self) -> String {
        let mut s = format!(
            "{} {} {} {} {} -1.000000 {:.6} {:.6} {:.6} {:.6} 1.500000 1.600000 3.900000 {:.6} 1.600000 {:.6} 0.000000",
            self.frame,
            self.id,
            self.kind,
            self.trunc,
            self.occ,
            self.bbox[0],
            self.bbox[1],
            self.bbox[2],
            self.bbox[3],
            self.x,
            self.z
        );
        if let Some(sc) = self.score {
            s.push_str(&format!(" {sc:.6}"));
        }
        s
    }
}

const CAR_BOX: [f64; 4] = [500.0, 150.0, 600.0, 220.0];
const OBJ7_BOX: [f64; 4] = [660.0, 150.0, 760.0, 220.0];

/// The ground-truth car (id 1) or another object at `x` with `bbox` in frame f.
fn gt(f: u32, id: i64, kind: &'static str, x: f64, bbox: [f64; 4]) -> Obj {
    Obj {
        frame: f,
        id,
        kind,
        trunc: 0,
        occ: 0,
        bbox,
        x,
        z: 10.0 + f as f64,
        score: None,
    }
}

/// A tracker box on the object at `x`: 3D offset (0.03, 0.04), IoU3D 0.937046.
fn trk(f: u32, id: i64, x: f64, bbox: [f64; 4], score: f64) -> Obj {
    Obj {
        frame: f,
        id,
        kind: "Car",
        trunc: 0,
        occ: 0,
        bbox,
        x: x + 0.03,
        z: 10.0 + f as f64 + 0.04,
        score: Some(score),
    }
}

fn lines(objs: &[Obj]) -> Vec<EvalLine> {
    let text: String = objs.iter().map(|o| o.text() + "\n").collect();
    parse_eval_lines(&text, Path::new("scene.txt")).unwrap().0
}

fn eval(gts: &[Obj], trks: &[Obj]) -> Report {
    let seq = SequenceInput::new(
        "0000",
        "gt/0000.txt",
        lines(gts),
        "res/0000.txt",
        Some(lines(trks)),
    );
    evaluate_sequences(&[seq], &[Class::Car]).unwrap()
}

fn a(r: &Report) -> &Kitti3dResult {
    r.class(Class::Car).unwrap().kitti3d.as_ref().unwrap()
}

fn b(r: &Report) -> &Kitti2dResult {
    r.class(Class::Car).unwrap().kitti2d.as_ref().unwrap()
}

/// Equal to the 4 printed decimals.
#[track_caller]
fn near(got: f64, want: f64) {
    assert!((got - want).abs() < 5e-5, "got {got}, want {want}");
}

#[track_caller]
fn exact(got: f64, want: f64) {
    assert!((got - want).abs() < 1e-9, "got {got}, want {want}");
}

fn car_gt(n: u32) -> Vec<Obj> {
    (0..n).map(|f| gt(f, 1, "Car", 0.0, CAR_BOX)).collect()
}

fn obj7_gt(n: u32) -> Vec<Obj> {
    (0..n).map(|f| gt(f, 7, "Car", 8.0, OBJ7_BOX)).collect()
}

fn perfect(n: u32) -> Vec<Obj> {
    (0..n).map(|f| trk(f, 1, 0.0, CAR_BOX, 1.0)).collect()
}

/// A's MOTP, IoU3D of the fixture.
const IOU: f64 = 3.87 * 1.56 * 1.5 / (2.0 * 9.36 - 3.87 * 1.56 * 1.5);

#[test]
fn perfect_tracker() {
    let r = eval(&car_gt(50), &perfect(50));
    let x = a(&r);
    exact(x.samota, 1.0);
    exact(x.amota, 1.0);
    exact(x.mota, 1.0);
    exact(x.amotp, IOU);
    exact(x.motp, IOU);
    near(x.motp, 0.9370);
    assert_eq!((x.ids, x.frag, x.fp, x.fn_, x.tp), (0, 0, 0, 0, 50));
    assert_eq!(x.n_sweep_points, 40);
    assert_eq!(x.mt_count, 1);
    let y = b(&r);
    exact(y.hota, 1.0);
    exact(y.mota, 1.0);
    exact(y.idf1, 1.0);
    exact(y.deta, 1.0);
    exact(y.assa, 1.0);
    exact(y.loca, 1.0);
    assert_eq!((y.idsw, y.frag, y.mt, y.ml), (0, 0, 1, 0));
}

#[test]
fn perfect_short_sequences() {
    for (n, samota, points) in [(10, 0.225, 9), (39, 0.95, 38), (40, 0.975, 39)] {
        let r = eval(&car_gt(n), &perfect(n));
        let x = a(&r);
        exact(x.samota, samota);
        exact(x.amota, samota);
        exact(x.mota, 1.0);
        assert_eq!(x.n_sweep_points, points);
        let y = b(&r);
        exact(y.hota, 1.0);
        exact(y.mota, 1.0);
        exact(y.idf1, 1.0);
    }
}

#[test]
fn id_switch_from_frame_25() {
    let t: Vec<Obj> = (0..50)
        .map(|f| trk(f, if f < 25 { 1 } else { 2 }, 0.0, CAR_BOX, 1.0))
        .collect();
    let r = eval(&car_gt(50), &t);
    let x = a(&r);
    near(x.samota, 0.9995);
    near(x.amota, 0.98);
    near(x.mota, 0.98);
    assert_eq!((x.ids, x.frag), (1, 1));
    let y = b(&r);
    near(y.hota, std::f64::consts::FRAC_1_SQRT_2);
    near(y.deta, 1.0);
    near(y.assa, 0.5);
    near(y.mota, 0.98);
    assert_eq!((y.idsw, y.frag), (1, 0));
    near(y.idf1, 0.5);
}

#[test]
fn id_switch_at_last_frame() {
    let t: Vec<Obj> = (0..50)
        .map(|f| trk(f, if f < 49 { 1 } else { 2 }, 0.0, CAR_BOX, 1.0))
        .collect();
    let r = eval(&car_gt(50), &t);
    let x = a(&r);
    near(x.samota, 0.9995);
    near(x.mota, 0.98);
    assert_eq!((x.ids, x.frag), (1, 1));
    let y = b(&r);
    near(y.hota, 0.9802);
    near(y.assa, 0.9608);
    near(y.mota, 0.98);
    near(y.idf1, 0.98);
}

fn gap_tracker(new_id: bool, id7: bool) -> Vec<Obj> {
    let mut t = Vec::new();
    for f in 0..50 {
        if !(20..25).contains(&f) {
            let id = if new_id && f >= 25 { 2 } else { 1 };
            t.push(trk(f, id, 0.0, CAR_BOX, 1.0));
        }
        if id7 {
            t.push(trk(f, 7, 8.0, OBJ7_BOX, 1.0));
        }
    }
    t
}

fn with_obj7() -> Vec<Obj> {
    let mut g = car_gt(50);
    g.extend(obj7_gt(50));
    g.sort_by_key(|o| o.frame);
    g
}

#[test]
fn gap_same_id() {
    let r = eval(&car_gt(50), &gap_tracker(false, false));
    let x = a(&r);
    exact(x.samota, 0.9);
    exact(x.amota, 0.81);
    exact(x.mota, 0.9);
    assert_eq!(x.n_sweep_points, 36);
    assert_eq!((x.fn_, x.ids, x.frag), (5, 0, 1));
    let y = b(&r);
    near(y.hota, 0.9);
    near(y.mota, 0.9);
    assert_eq!((y.idsw, y.frag), (0, 0));
    near(y.idf1, 0.9474);
}

#[test]
fn gap_new_id() {
    let r = eval(&car_gt(50), &gap_tracker(true, false));
    let x = a(&r);
    exact(x.samota, 0.9);
    exact(x.amota, 0.81);
    exact(x.mota, 0.9);
    assert_eq!(x.n_sweep_points, 36);
    // Lost then found with a new id: no ID switch under Protocol A.
    assert_eq!((x.fn_, x.ids, x.frag), (5, 0, 1));
    let y = b(&r);
    near(y.hota, 0.6403);
    near(y.assa, 0.4556);
    near(y.mota, 0.88);
    assert_eq!((y.idsw, y.frag), (1, 0));
    near(y.idf1, 0.5263);
}

#[test]
fn gap_same_id_with_object_7() {
    let r = eval(&with_obj7(), &gap_tracker(false, true));
    let x = a(&r);
    near(x.samota, 0.95);
    near(x.amota, 0.9025);
    near(x.mota, 0.95);
    assert_eq!(x.frag, 1);
    let y = b(&r);
    near(y.hota, 0.9513);
    near(y.mota, 0.95);
    assert_eq!(y.frag, 1);
    near(y.idf1, 0.9744);
}

#[test]
fn gap_new_id_with_object_7() {
    let r = eval(&with_obj7(), &gap_tracker(true, true));
    let x = a(&r);
    near(x.samota, 0.95);
    near(x.amota, 0.9025);
    near(x.mota, 0.95);
    assert_eq!((x.ids, x.frag), (0, 1));
    let y = b(&r);
    near(y.hota, 0.8396);
    near(y.assa, 0.7421);
    near(y.mota, 0.94);
    assert_eq!((y.idsw, y.frag), (1, 1));
    near(y.idf1, 0.7692);
}

fn with_false_positive(fp_score: f64) -> Vec<Obj> {
    let mut t = Vec::new();
    for f in 0..50 {
        t.push(trk(f, 1, 0.0, CAR_BOX, 5.0));
        t.push(trk(f, 9, 30.0, [1100.0, 150.0, 1200.0, 220.0], fp_score));
    }
    t
}

#[test]
fn false_positive_track_low_score() {
    let r = eval(&car_gt(50), &with_false_positive(1.0));
    let x = a(&r);
    exact(x.samota, 1.0);
    exact(x.amota, 1.0);
    exact(x.mota, 1.0);
    assert_eq!(x.fp, 0);
    let y = b(&r);
    near(y.hota, std::f64::consts::FRAC_1_SQRT_2);
    near(y.deta, 0.5);
    near(y.assa, 1.0);
    near(y.mota, 0.0);
    near(y.idf1, 0.6667);
}

#[test]
fn false_positive_track_high_score() {
    let r = eval(&car_gt(50), &with_false_positive(9.0));
    let x = a(&r);
    exact(x.samota, 0.0);
    exact(x.amota, 0.0);
    exact(x.mota, 0.0);
    assert_eq!(x.fp, 50);
    assert_eq!(x.best_threshold, -10000.0);
    let y = b(&r);
    near(y.hota, std::f64::consts::FRAC_1_SQRT_2);
    near(y.deta, 0.5);
    near(y.mota, 0.0);
    near(y.idf1, 0.6667);
}

#[test]
fn shifted_2d_box() {
    let t: Vec<Obj> = (0..50)
        .map(|f| trk(f, 1, 0.0, [525.0, 150.0, 625.0, 220.0], 1.0))
        .collect();
    let r = eval(&car_gt(50), &t);
    let x = a(&r);
    exact(x.samota, 1.0);
    exact(x.mota, 1.0);
    let y = b(&r);
    exact(y.hota, 12.0 / 19.0);
    exact(y.deta, 12.0 / 19.0);
    exact(y.assa, 12.0 / 19.0);
    exact(y.loca, (12.0 * 0.6 + 7.0) / 19.0);
    exact(y.hota0, 1.0);
    exact(y.mota, 1.0);
    exact(y.motp, 0.6);
}

#[test]
fn dontcare_region_and_small_box() {
    let mut g = car_gt(50);
    let mut t = perfect(50);
    for f in 0..50 {
        let mut d = gt(f, -1, "DontCare", -1000.0, [100.0, 100.0, 300.0, 200.0]);
        d.trunc = -1;
        d.occ = -1;
        g.push(d);
        t.push(trk(f, 20, -20.0, [120.0, 110.0, 280.0, 190.0], 1.0));
        t.push(trk(f, 21, 20.0, [900.0, 100.0, 930.0, 120.0], 1.0));
    }
    g.sort_by_key(|o| o.frame);
    t.sort_by_key(|o| o.frame);
    let r = eval(&g, &t);
    let x = a(&r);
    exact(x.mota, 1.0);
    assert_eq!(x.fp, 0);
    let y = b(&r);
    exact(y.hota, 1.0);
    exact(y.mota, 1.0);
    exact(y.idf1, 1.0);
    assert_eq!(y.clr_fp, 0);
}

#[test]
fn truncated_frames_and_missed_start() {
    let mut g = car_gt(50);
    for o in g.iter_mut().take(10) {
        o.trunc = 1;
    }
    let t: Vec<Obj> = (5..50).map(|f| trk(f, 1, 0.0, CAR_BOX, 1.0)).collect();
    let r = eval(&g, &t);
    let x = a(&r);
    exact(x.mota, 1.0);
    exact(x.samota, 1.0);
    assert_eq!((x.tp, x.fn_, x.ignored_tp, x.n_gt), (45, 0, 5, 40));
    let y = b(&r);
    assert_eq!((y.clr_tp, y.clr_fn), (40, 0));
    exact(y.mota, 1.0);
}

#[test]
fn van_tracked_by_car_track() {
    let mut g = car_gt(50);
    g.extend((0..50).map(|f| gt(f, 3, "Van", 8.0, OBJ7_BOX)));
    g.sort_by_key(|o| o.frame);
    let mut t = perfect(50);
    t.extend((0..50).map(|f| trk(f, 3, 8.0, OBJ7_BOX, 1.0)));
    t.sort_by_key(|o| o.frame);
    let r = eval(&g, &t);
    let x = a(&r);
    exact(x.mota, 1.0);
    assert_eq!((x.tp, x.ignored_tp, x.n_gt), (100, 50, 50));
    let y = b(&r);
    assert_eq!(y.clr_tp, 50);
    exact(y.mota, 1.0);
}

/// Neighbour class: an unmatched tracker box typed Van is ignored by A and discarded by B.
#[test]
fn van_typed_tracker_box_is_not_a_false_positive() {
    let mut t = perfect(50);
    for f in 0..50 {
        let mut v = trk(f, 30, -15.0, [100.0, 150.0, 200.0, 220.0], 1.0);
        v.kind = "Van";
        t.push(v);
    }
    t.sort_by_key(|o| o.frame);
    let r = eval(&car_gt(50), &t);
    let x = a(&r);
    assert_eq!(x.fp, 0);
    exact(x.mota, 1.0);
    assert_eq!(b(&r).clr_fp, 0);
    // The same box typed Car is a false positive in both.
    let mut t = perfect(50);
    t.extend((0..50).map(|f| trk(f, 30, -15.0, [100.0, 150.0, 200.0, 220.0], 1.0)));
    t.sort_by_key(|o| o.frame);
    let r = eval(&car_gt(50), &t);
    assert_eq!(a(&r).fp, 50);
    assert_eq!(b(&r).clr_fp, 50);
}

/// Sitting persons ("Person") are not loaded by A (a box on one is a FP) but are B's
/// distractor (a matched box is removed).
#[test]
fn person_is_distractor_for_b_only() {
    let mut g: Vec<Obj> = (0..50)
        .map(|f| {
            let mut o = gt(f, 1, "Pedestrian", 0.0, CAR_BOX);
            o.kind = "Pedestrian";
            o
        })
        .collect();
    g.extend((0..50).map(|f| gt(f, 2, "Person", 8.0, OBJ7_BOX)));
    g.sort_by_key(|o| o.frame);
    let mut t: Vec<Obj> = Vec::new();
    for f in 0..50 {
        let mut p = trk(f, 1, 0.0, CAR_BOX, 1.0);
        p.kind = "Pedestrian";
        t.push(p);
        let mut q = trk(f, 2, 8.0, OBJ7_BOX, 1.0);
        q.kind = "Pedestrian";
        t.push(q);
    }
    let seq = SequenceInput::new("0000", "g", lines(&g), "t", Some(lines(&t)));
    let r = evaluate_sequences(&[seq], &[Class::Pedestrian]).unwrap();
    let c = r.class(Class::Pedestrian).unwrap();
    let x = c.kitti3d.as_ref().unwrap();
    assert_eq!((x.tp, x.fp, x.n_gt), (50, 50, 50));
    let y = c.kitti2d.as_ref().unwrap();
    assert_eq!((y.clr_tp, y.clr_fp, y.clr_fn), (50, 0, 0));
    exact(y.mota, 1.0);
}

#[test]
fn two_tracks_swapping_ids() {
    let mut g = with_obj7();
    g.sort_by_key(|o| o.frame);
    let mut t = Vec::new();
    for f in 0..50 {
        let (ia, ib) = if f < 25 { (1, 7) } else { (7, 1) };
        t.push(trk(f, ia, 0.0, CAR_BOX, 1.0));
        t.push(trk(f, ib, 8.0, OBJ7_BOX, 1.0));
    }
    let r = eval(&g, &t);
    assert_eq!(a(&r).ids, 2);
    assert_eq!(b(&r).idsw, 2);
}

#[test]
fn empty_tracker() {
    let r = eval(&car_gt(50), &[]);
    let c = r.class(Class::Car).unwrap();
    // The reference skips the class; we score it as an empty tracker and say so.
    assert!(c.kitti3d_note.is_some());
    let x = c.kitti3d.as_ref().unwrap();
    exact(x.mota, 0.0);
    exact(x.recall, 0.0);
    exact(x.samota, 0.0);
    assert_eq!((x.tp, x.fn_, x.fp, x.n_sweep_points), (0, 50, 0, 0));
    let y = b(&r);
    exact(y.hota, 0.0);
    exact(y.mota, 0.0);
    exact(y.detre, 0.0);
    assert_eq!((y.clr_fn, y.ml), (50, 1));
}

#[test]
fn missing_result_file_is_empty_and_reported() {
    let seq = SequenceInput::new("0003", "g", lines(&car_gt(5)), "t", None);
    let r = evaluate_sequences(&[seq], &Class::ALL).unwrap();
    assert_eq!(r.missing_results, vec!["0003".to_string()]);
    assert_eq!(
        r.class(Class::Car)
            .unwrap()
            .kitti2d
            .as_ref()
            .unwrap()
            .clr_fn,
        5
    );
    assert!(r.class(Class::Cyclist).unwrap().kitti2d.is_none());
    assert!(r.table().contains("Missing result files"));
    let j = r.to_json().unwrap();
    assert!(j.contains("\"missing_results\""));
}

#[test]
fn duplicate_track_id_in_a_frame() {
    let mut t = perfect(5);
    t.push(trk(3, 1, 5.0, OBJ7_BOX, 1.0));
    t.sort_by_key(|o| o.frame);
    let seq = SequenceInput::new("0000", "g", lines(&car_gt(5)), "t.txt", Some(lines(&t)));
    // Protocol A skips the class like the reference; Protocol B reports an error.
    let (res, note) =
        kitti3d::evaluate_class(std::slice::from_ref(&seq), Class::Car, 0.25).unwrap();
    assert!(res.is_none());
    assert!(note.unwrap().contains("t.txt:"));
    let e = evaluate_sequences(&[seq], &[Class::Car]).unwrap_err();
    assert!(e.to_string().starts_with("t.txt:"), "{e}");
}

#[test]
fn tracker_frame_beyond_sequence() {
    let mut t = perfect(5);
    t.push(trk(5, 1, 0.0, CAR_BOX, 1.0));
    let seq = SequenceInput::new("0000", "g", lines(&car_gt(5)), "t.txt", Some(lines(&t)));
    // Protocol A evaluates frame END (= 5) too: an unmatched box there is a FP.
    let (res, _) = kitti3d::evaluate_class(std::slice::from_ref(&seq), Class::Car, 0.25).unwrap();
    assert_eq!(res.unwrap().fp, 1);
    let e = evaluate_sequences(&[seq], &[Class::Car]).unwrap_err();
    assert!(e.to_string().starts_with("t.txt:6:"), "{e}");
}

#[test]
fn lines_beyond_end_count_for_score_averages_only() {
    // Frame 7 > END = 5: not evaluated, but its score is part of the track average.
    let mut t = perfect(5);
    t.push(trk(7, 1, 0.0, CAR_BOX, 7.0));
    let seq = SequenceInput::new("0000", "g", lines(&car_gt(5)), "t.txt", Some(lines(&t)));
    let (res, _) = kitti3d::evaluate_class(&[seq], Class::Car, 0.25).unwrap();
    let r = res.unwrap();
    assert_eq!(r.fp, 0);
    assert_eq!(r.sweep[0].threshold, 2.0);
}

#[test]
fn table_has_both_protocols() {
    let r = eval(&car_gt(50), &perfect(50));
    let t = r.table();
    assert!(t.contains("sAMOTA") && t.contains("HOTA"), "{t}");
    assert!(t.contains("100.00"), "{t}");
    assert!(t.contains("93.70"), "{t}");
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("eagermot_scene_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("label_02")).unwrap();
    d
}

fn text(objs: &[Obj]) -> String {
    objs.iter().map(|o| o.text() + "\n").collect()
}

#[test]
fn files_on_disk_missing_and_malformed() {
    let d = temp_dir("files");
    let res = d.join("results");
    std::fs::create_dir_all(&res).unwrap();
    std::fs::write(d.join("label_02/0000.txt"), text(&car_gt(50))).unwrap();
    std::fs::write(d.join("label_02/0001.txt"), text(&car_gt(50))).unwrap();
    let mut t = text(&perfect(50));
    t.push_str("0 5 Spaceship 0 0 0 1 2 3 4 1 1 1 0 0 0 0 1\n");
    std::fs::write(res.join("0000.txt"), &t).unwrap();
    let seqs = eagermot::dataset::kitti::split("0000,0001").unwrap();
    let r = evaluate_kitti(&d, &res, &seqs, &[Class::Car]).unwrap();
    assert_eq!(r.missing_results, vec!["0001".to_string()]);
    assert_eq!(r.skipped_unknown_type_lines, 1);
    let c = r.class(Class::Car).unwrap();
    assert!(c.kitti3d_note.as_ref().unwrap().contains("missing"));
    // Sequence 0000 perfect, 0001 empty.
    assert_eq!(c.kitti3d.as_ref().unwrap().fn_, 50);
    assert_eq!(c.kitti2d.as_ref().unwrap().clr_tp, 50);

    // A malformed line: an error naming the file and the line.
    t.push_str("3 1 Car 0 0 0 500 150 600\n");
    std::fs::write(res.join("0000.txt"), &t).unwrap();
    let e = evaluate_kitti(&d, &res, &seqs, &[Class::Car]).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("0000.txt:52:"), "{msg}");
    // A missing ground truth is an error.
    let seqs = eagermot::dataset::kitti::split("0002").unwrap();
    assert!(evaluate_kitti(&d, &res, &seqs, &[Class::Car]).is_err());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn implausible_frame_is_an_error() {
    let mut g = car_gt(2);
    g[1].frame = 4_000_000_000;
    let seq = SequenceInput::new("0000", "g.txt", lines(&g), "t", Some(Vec::new()));
    let e = evaluate_sequences(&[seq], &[Class::Car]).unwrap_err();
    assert!(e.to_string().starts_with("g.txt:2:"), "{e}");
}

#[test]
fn seventeen_field_tracker_lines_score_minus_one() {
    let t: Vec<Obj> = (0..50)
        .map(|f| {
            let mut o = trk(f, 1, 0.0, CAR_BOX, 1.0);
            o.score = None;
            o
        })
        .collect();
    let r = eval(&car_gt(50), &t);
    let x = a(&r);
    exact(x.mota, 1.0);
    assert_eq!(x.sweep[0].threshold, -1.0);
}

#[test]
fn final_pass_errors_are_the_boxes_behind_mota() {
    // The car is missed in frames 20..25; a false track (id 9) with a high score covers
    // frames 0..10; the threshold cannot remove it without the true track.
    let gts = car_gt(50);
    let mut trks: Vec<Obj> = (0..50)
        .filter(|f| !(20..25).contains(f))
        .map(|f| trk(f, 1, 0.0, CAR_BOX, 5.0))
        .collect();
    trks.extend((0..10).map(|f| trk(f, 9, 30.0, [1100.0, 150.0, 1200.0, 220.0], 9.0)));
    let seq = SequenceInput::new(
        "0000",
        "gt/0000.txt",
        lines(&gts),
        "res/0000.txt",
        Some(lines(&trks)),
    );
    let inputs = [seq];
    let errors = kitti3d::final_pass_errors(&inputs, Class::Car, 0.25)
        .unwrap()
        .unwrap();
    let r = evaluate_sequences(&inputs, &[Class::Car]).unwrap();
    let x = a(&r);
    assert_eq!(errors.threshold, x.best_threshold);
    assert_eq!(
        (
            errors.missed.len() as u64,
            errors.false_positives.len() as u64
        ),
        (x.fn_, x.fp)
    );
    let missed: Vec<u32> = errors
        .missed
        .iter()
        .map(|&(s, l)| inputs[s].gt[l].line.frame)
        .collect();
    assert_eq!(missed, vec![20, 21, 22, 23, 24]);
    let fp: Vec<(i64, u32)> = errors
        .false_positives
        .iter()
        .map(|&(s, l)| {
            (
                inputs[s].tracker[l].line.track_id,
                inputs[s].tracker[l].line.frame,
            )
        })
        .collect();
    assert_eq!(fp, (0..10).map(|f| (9, f)).collect::<Vec<_>>());
}
