//! A simulated surround-rig scene through the networked system: one LiDAR process and one
//! camera process per camera of the rig (six), a tracker process, on loopback, in lock-step.
//! The evaluation of the received track frames equals the offline run's on every metric.

mod common;

use common::assert_same;
use common::net::*;
use eagermot::config::TrackerConfig;
use eagermot::eval::Class;
use eagermot::net::Keys;
use eagermot::net::monitor::Recorder;
use eagermot::rig::Rig;
use eagermot::sim::eval::{
    SimScene, evaluate_scenes, format_track_frames, scene_inputs, text_inputs,
    track_and_evaluate_scene,
};
use eagermot::sim::{DatasetWriter, Sim, SimConfig, read_dataset};
use std::time::Duration;

#[test]
fn six_camera_nodes_give_the_offline_numbers() {
    let out = common::temp_dir("net-sim");
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).unwrap();
    // The scene, written as `eagermot sim` writes it.
    let config = SimConfig::preset("urban-intersection").unwrap();
    let sim = Sim::new(config.clone(), Rig::surround(), 101);
    let dir = out.join("urban");
    let mut w =
        DatasetWriter::create(&dir, &sim.rig, Some(&toml::to_string(&config).unwrap())).unwrap();
    for f in sim.frames(80) {
        w.write_frame(&f).unwrap();
    }
    w.finish().unwrap();
    let ds = read_dataset(&dir).unwrap();
    let cams: Vec<String> = ds.rig.cameras.iter().map(|c| c.name.clone()).collect();
    assert_eq!(cams.len(), 6);

    let rt = runtime();
    let site = "simnet";
    let (tracker, port) = lockstep_tracker(site, &logs.join("tracker.log"));
    let (session, rec) = rt.block_on(async {
        let s = session(site, port).await;
        let r = Recorder::start(&s, &Keys::new("eagermot", site))
            .await
            .expect("recorder");
        (s, r)
    });
    let mut common = zenoh_flags(site, None, &[port]);
    common.extend(strings(&[
        "--sim",
        dir.to_str().unwrap(),
        "--lockstep",
        "--timeout-s",
        "60",
    ]));
    let cameras: Vec<Proc> = cams
        .iter()
        .map(|c| {
            let mut a = common.clone();
            a.extend(strings(&["--camera", c]));
            Proc::spawn(CAMERA, &a, &logs.join(format!("{c}.log")))
        })
        .collect();
    let mut largs = common.clone();
    largs.extend(strings(&["--wait-cameras", "6"]));
    let lidar = Proc::spawn(LIDAR, &largs, &logs.join("lidar.log"));
    let (rc, _) = lidar.wait(Duration::from_secs(180));
    assert_eq!(rc, 0, "lidar replay failed, see {}", logs.display());
    for (c, p) in cams.iter().zip(cameras) {
        let (rc, _) = p.wait(Duration::from_secs(30));
        assert_eq!(rc, 0, "camera {c} failed, see {}", logs.display());
    }
    let frames = rec.frames();
    drop(tracker);
    rt.block_on(async {
        let _ = session.close().await;
    });

    assert_eq!(frames.len(), 80, "one track frame per sweep");
    let mut sorted = cams.clone();
    sorted.sort();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.lidar_seq, Some(i as u64), "frames in order");
        let mut fused = f.cameras.clone();
        fused.sort();
        assert_eq!(fused, sorted, "step {i}: every camera's batch fused");
    }
    let scene = SimScene::new("urban", &ds).unwrap();
    let net = evaluate_scenes(
        vec![
            scene_inputs(
                &scene,
                &text_inputs(&scene, format_track_frames(&scene, &frames)),
            )
            .unwrap(),
        ],
        &Class::ALL,
    )
    .unwrap();
    let (off, sum) = track_and_evaluate_scene(&scene, &TrackerConfig::kitti(), &[]).unwrap();
    eprintln!("network:\n{}\noffline:\n{}", net.table(), off.table());
    assert!(sum.from_2d_only > 50, "{sum:?}");
    let car = off.class(Class::Car).unwrap().kitti3d.as_ref().unwrap();
    assert!(car.tp > 200, "car matches {}", car.tp);
    assert_same(&net, &off);
}
