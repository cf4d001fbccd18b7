//! `eagermot render` on the real KITTI sequence 0014: the ground truth written as the results
//! draws no error; a result spoiled in one frame (a car's box taken out, a false box put in)
//! draws exactly those two errors, ringed where they are; the files are what the formats say;
//! and each command-line setting changes the pictures.

mod common;

use eagermot::app::render::bev::{C_FALSE, C_MISSED, View};
use eagermot::app::render::{Layout, RenderOptions, render_sequence};
use eagermot::dataset::kitti::label::{TrackingLine, read_tracking_file};
use eagermot::eval::SequenceInput;
use std::path::{Path, PathBuf};

const SEQ: &str = "0014";

/// The ground truth's cars, pedestrians and cyclists, as tracker lines of score 1.
fn gt_as_results(data: &Path) -> Vec<TrackingLine> {
    let gt = read_tracking_file(&data.join("label_02").join(format!("{SEQ}.txt"))).unwrap();
    gt.into_iter()
        .filter(|l| ["Car", "Pedestrian", "Cyclist"].contains(&l.kind.as_str()))
        .map(|mut l| {
            l.score = Some(1.0);
            l.n_fields = 18;
            l
        })
        .collect()
}

fn sequence(data: &Path, results: Vec<TrackingLine>) -> SequenceInput {
    let gt = read_tracking_file(&data.join("label_02").join(format!("{SEQ}.txt"))).unwrap();
    SequenceInput::from_lines(
        SEQ,
        (PathBuf::from("gt"), gt),
        (PathBuf::from("results"), Some(results)),
    )
}

/// An indexed PNG: (width, height, palette indices).
fn read_png(path: &Path) -> (usize, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    assert_eq!(reader.info().color_type, png::ColorType::Indexed);
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

/// Whether colour `c` is within 2 pixels of `(x, y)`.
fn colour_near(png: &(usize, usize, Vec<u8>), [x, y]: [f64; 2], c: u8) -> bool {
    let (w, h, px) = png;
    (-2i64..=2).any(|dy| {
        (-2i64..=2).any(|dx| {
            let (u, v) = (x.round() as i64 + dx, y.round() as i64 + dy);
            u >= 0
                && v >= 0
                && (u as usize) < *w
                && (v as usize) < *h
                && px[v as usize * w + u as usize] == c
        })
    })
}

#[test]
fn the_ground_truth_draws_no_error_and_a_spoiled_frame_draws_its_two() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let out = common::temp_dir("render");
    let truth = gt_as_results(&data);
    let opts = RenderOptions {
        png_dir: Some(out.join("truth")),
        gif: Some(out.join("truth.gif")),
        ..RenderOptions::default()
    };
    let s = render_sequence(&sequence(&data, truth.clone()), Layout::Forward, &opts).unwrap();
    assert_eq!(s.frames, 106);
    assert_eq!((s.false_positives, s.missed), (0, 0));
    assert_eq!(s.track_boxes, truth.len());
    assert_eq!(s.png_files.len(), 106);
    let first = read_png(&s.png_files[0]);
    assert_eq!((first.0, first.1), (720, 792));
    let gif = gif::DecodeOptions::new()
        .read_info(std::fs::File::open(out.join("truth.gif")).unwrap())
        .unwrap();
    let frames = gif.into_iter().count();
    assert_eq!(frames, 106);

    // Frame 30: the nearest car within 40 m taken out (a miss) and a false car put 12 m to the
    // side of everything (a false positive).
    let frame = 30;
    let dist = |l: &TrackingLine| l.xyz[0].hypot(l.xyz[2]);
    let (k, car) = (truth.iter().enumerate())
        .filter(|(_, l)| l.frame == frame && l.kind == "Car" && dist(l) < 40.0)
        .min_by(|a, b| dist(a.1).total_cmp(&dist(b.1)))
        .map(|(k, l)| (k, l.clone()))
        .expect("a car in frame 30");
    let mut spoiled = truth.clone();
    spoiled.remove(k);
    let mut ghost = car.clone();
    ghost.track_id = 9999;
    ghost.xyz[0] = if car.xyz[0] > 0.0 { -15.0 } else { 15.0 };
    ghost.xyz[2] = 35.0;
    assert!(
        truth
            .iter()
            .filter(|l| l.frame == frame)
            .all(|l| (l.xyz[0] - ghost.xyz[0]).hypot(l.xyz[2] - ghost.xyz[2]) > 6.0),
        "the false car must be away from every object"
    );
    spoiled.push(ghost.clone());
    let opts = RenderOptions {
        png_dir: Some(out.join("spoiled")),
        frames: Some((frame, frame + 1)),
        ..RenderOptions::default()
    };
    let s = render_sequence(&sequence(&data, spoiled), Layout::Forward, &opts).unwrap();
    assert_eq!((s.frames, s.false_positives, s.missed), (1, 1, 1));
    let png = read_png(&s.png_files[0]);
    let view = View::new(30.0, 60.0, 6.0, 720);
    // Each error is ringed: a circle through the point above its centre.
    let ring_top = |l: &TrackingLine| {
        let r = (0.5 * l.hwl[2].hypot(l.hwl[1]) * view.px_per_m + 4.0).max(12.0);
        let [x, y] = view.pixel([l.xyz[0], l.xyz[2]]);
        [x, y - r]
    };
    assert!(
        colour_near(&png, ring_top(&car), C_MISSED),
        "no miss ring at {:?}",
        ring_top(&car)
    );
    assert!(
        colour_near(&png, ring_top(&ghost), C_FALSE),
        "no FP ring at {:?}",
        ring_top(&ghost)
    );
    // The truth's picture of the same frame has neither.
    let truth_png = read_png(&out.join("truth").join(format!("{frame:06}.png")));
    assert!(!colour_near(&truth_png, ring_top(&car), C_MISSED));
    assert!(!colour_near(&truth_png, ring_top(&ghost), C_FALSE));
}

/// The KITTI data, a fresh output folder `name` and in it `results/`, the ground truth of
/// [`SEQ`] written as a result file; `None` without the data.
fn truth_on_disk(name: &str) -> Option<(PathBuf, PathBuf, PathBuf)> {
    let data = common::kitti_data()?;
    let out = common::temp_dir(name);
    let results = out.join("results");
    eagermot::dataset::kitti::label::ResultFile::new(format!("{SEQ}.txt"), gt_as_results(&data))
        .write(&results)
        .unwrap();
    Some((data, out, results))
}

#[test]
fn each_command_line_setting_changes_the_pictures() {
    let Some((data, out, results)) = truth_on_disk("render-cli") else {
        return;
    };
    let run = |name: &str, extra: &[&str]| -> (String, PathBuf) {
        let dir = out.join(name);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_eagermot"))
            .args(["render", "kitti", "--seq", SEQ, "--data"])
            .arg(&data)
            .arg("--results")
            .arg(&results)
            .arg("--out")
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (String::from_utf8_lossy(&o.stdout).into_owned(), dir)
    };
    let pngs = |d: &Path| std::fs::read_dir(d).unwrap().count();
    let (base, d) = run("base", &["--frames", "10:14"]);
    assert_eq!(pngs(&d), 4);
    assert!(base.contains("4 frames drawn"), "{base}");
    let (_, d) = run("width", &["--frames", "10:11", "--width", "400"]);
    assert_eq!(read_png(&d.join("000010.png")).0, 400);
    // A shorter range draws the same boxes larger: more box pixels.
    let ink = |p: &Path| read_png(p).2.iter().filter(|&&c| c >= 4).count();
    let (_, far) = run("far", &["--frames", "10:11", "--range", "80"]);
    let (_, near) = run("near", &["--frames", "10:11", "--range", "40"]);
    assert!(ink(&near.join("000010.png")) > ink(&far.join("000010.png")));
    let (cars, _) = run("cars", &["--frames", "10:14", "--classes", "car"]);
    assert_ne!(cars, base, "--classes changes what is drawn");
    let (no_gt, _) = run("nogt", &["--frames", "10:14", "--no-gt"]);
    assert!(no_gt.contains(" 0 ground-truth boxes"), "{no_gt}");
    let gif = out.join("a.gif");
    let (_, _) = run(
        "gif",
        &[
            "--frames",
            "10:12",
            "--gif",
            gif.to_str().unwrap(),
            "--frame-time",
            "0.5",
        ],
    );
    let mut dec = gif::DecodeOptions::new()
        .read_info(std::fs::File::open(&gif).unwrap())
        .unwrap();
    let f = dec.read_next_frame().unwrap().unwrap();
    assert_eq!(f.delay, 50);
}

#[test]
fn eval_plot_draws_each_class_sweep() {
    let Some((data, out, results)) = truth_on_disk("render-plot") else {
        return;
    };
    let plot = out.join("sweep.png");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_eagermot"))
        .args([
            "eval",
            "kitti",
            "--split",
            SEQ,
            "--classes",
            "car,pedestrian",
            "--data",
        ])
        .arg(&data)
        .arg("--results")
        .arg(&results)
        .arg("--plot")
        .arg(&plot)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, h, px) = read_png(&plot);
    assert_eq!((w, h), (720, 480));
    // The ground truth as results: sMOTA 1 at every threshold, both classes drawn.
    use eagermot::app::render::plot::curve_colour;
    for k in 0..2 {
        assert!(px.contains(&curve_colour(k)), "class {k} not drawn");
    }
    assert!(!px.contains(&curve_colour(2)));
}
