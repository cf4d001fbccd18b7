//! Results in memory and results on disk are the same thing: a dataset's result files, written
//! and read back, hold exactly the lines its in-memory results hold, and evaluating either
//! gives the same report to the last bit. KITTI sequences and simulated scenes alike.

mod common;

use eagermot::app::offline::kitti::{TrackOptions, sequence_input, track_kitti};
use eagermot::app::offline::sim::{SimScene, evaluate_scenes, scene_inputs, track_scene};
use eagermot::dataset::SceneResults;
use eagermot::dataset::kitti::label::ResultFile;
use eagermot::dataset::kitti::{Sources, load_sequence, track_sequence};
use eagermot::dataset::sim::{Sim, SimConfig};
use eagermot::eval::{Class, Report, evaluate_kitti, evaluate_sequences};
use eagermot::tracking::config::TrackerConfig;
use eagermot::tracking::rig::Rig;
use eagermot::tracking::tracker::output_tracks;

/// Every number of the report, exactly.
fn numbers(r: &Report) -> String {
    serde_json::to_string(&r.classes).unwrap()
}

/// Same lines (numbers and line numbers), whatever the paths.
fn assert_same_lines(memory: &[ResultFile], read: &[ResultFile]) {
    assert_eq!(memory.len(), read.len());
    for (m, r) in memory.iter().zip(read) {
        let (m_lines, r_lines) = (m.lines.as_ref().unwrap(), r.lines.as_ref().unwrap());
        assert!(!m_lines.is_empty(), "{}: no lines", m.path.display());
        assert_eq!(m_lines, r_lines, "{}", r.path.display());
    }
}

#[test]
fn kitti_results_read_back_and_evaluate_as_in_memory() {
    let Some(data) = common::kitti_data() else {
        return;
    };
    let cfg = TrackerConfig::kitti();
    let src = Sources::kitti(&data);
    let seqs: Vec<String> = ["0006", "0013", "0016"].map(String::from).into();
    let out = common::temp_dir("results-kitti");
    track_kitti(&TrackOptions {
        sources: src.clone(),
        sequences: seqs.clone(),
        config: cfg.clone(),
        out: out.clone(),
        progress: false,
        min_score: Vec::new(),
    })
    .unwrap();
    let names = cfg.class_names();
    let mut inputs = Vec::new();
    for name in &seqs {
        let s = load_sequence(&src, name, &cfg).unwrap();
        let cams = eagermot::dataset::camera_names(&s);
        let memory = s.results(output_tracks(
            &track_sequence(&s, &cfg).frames,
            &names,
            &cams,
        ));
        assert_same_lines(
            std::slice::from_ref(&memory),
            &[s.read_results(&out).unwrap()],
        );
        inputs.push(sequence_input(&s, &data, memory).unwrap());
    }
    let from_memory = evaluate_sequences(&inputs, &Class::ALL).unwrap();
    let from_files = evaluate_kitti(&data, &out, &seqs, &Class::ALL).unwrap();
    assert!(from_memory.class(Class::Car).unwrap().kitti3d.is_some());
    assert_eq!(numbers(&from_memory), numbers(&from_files));
}

#[test]
fn sim_results_read_back_and_evaluate_as_in_memory() {
    let config = SimConfig::preset("urban-intersection").unwrap();
    let sim = Sim::new(config.clone(), Rig::surround(), 7);
    let ds = eagermot::dataset::sim::Dataset {
        rig: sim.rig.clone(),
        config: Some(config),
        frames: sim.frames(40).collect(),
    };
    let scene = SimScene::new("urban-7", &ds).unwrap();
    let cfg = TrackerConfig::kitti();
    let (frames, _) = track_scene(&scene, &cfg, &[]);
    let cams = eagermot::dataset::camera_names(&scene);
    let memory = scene.results(output_tracks(&frames, &cfg.class_names(), &cams));
    let out = common::temp_dir("results-sim");
    let written = scene.write_results(&out, &memory).unwrap();
    assert_eq!(written.len(), 1 + ds.rig.cameras.len());
    assert!(written.iter().all(|p| p.is_file()));
    let read = scene.read_results(&out).unwrap();
    assert_same_lines(&memory, &read);
    let eval = |files: &[ResultFile]| {
        evaluate_scenes(vec![scene_inputs(&scene, files).unwrap()], &Class::ALL).unwrap()
    };
    assert_eq!(numbers(&eval(&memory)), numbers(&eval(&read)));
    // A folder without the files is an empty result, not an error.
    let empty = scene
        .read_results(&common::temp_dir("results-none"))
        .unwrap();
    assert!(empty.iter().all(|f| f.lines.is_none()));
    let none = eval(&empty);
    assert_eq!(none.missing_results.len(), 1 + ds.rig.cameras.len());
}
