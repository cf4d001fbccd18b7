//! Simulated scenes written in the nuScenes layout (docs/nuscenes.md §5.2): the glue between
//! the simulator ([`Sim`]) and the dataset writer ([`NuScenesWriter`]).
//!
//! - **Scenes**: one per (preset, seed), named after the chosen split's scenes in order.
//! - **Time**: the simulator runs at the key-frame rate, 2 Hz: a preset's `frame_period` is
//!   overridden by [`KEY_FRAME_PERIOD`] (so motion is integrated in 0.5 s steps, and the
//!   detector models draw once per key frame). The LiDAR also gets nine sweeps between two
//!   key frames (20 Hz) with the ego pose of their own time ([`Sim::ego_pose`]); each camera
//!   gets one image per key frame, at the key frame's time. Scene `i` starts at
//!   [`START_US`] plus `i` times the scene length and 10 s.
//! - **Frames**: global = the simulator's world shifted down by the rig's `ground_z`
//!   magnitude, so that the road is z = 0; the nuScenes ego frame is the simulator's ego frame
//!   moved to the road (`(0, 0, ground_z)` in the simulator's ego frame), so ego poses have
//!   z = 0. Sensor poses come from the rig; a camera's is that of its optical frame.
//! - **Boxes**: the project's [`Box3D`] is centre, (l, w, h), yaw; nuScenes' is centre,
//!   (w, l, h), quaternion `[cos(yaw/2), 0, 0, sin(yaw/2)]`.

use super::{GtObject, Sim, SimClass, SimConfig, SimDet3D, SimFrame};
use crate::dataset::nuscenes::det2d::ImageBox;
use crate::dataset::nuscenes::reader::{CameraChannel, LIDAR_CHANNEL, Pose};
use crate::dataset::nuscenes::splits;
use crate::dataset::nuscenes::submission::{BoxPlace, DetectionBox};
use crate::dataset::nuscenes::writer::{
    AnnotationInput, Intrinsics, LogInput, Modality, NuScenesWriter, Reading, SampleInput,
    SceneInput, SensorInput, Visibility, WriteSummary,
};
use crate::error::{Error, Result};
use crate::tracking::geometry::{Box3D, optical_from_body, rotate_ground};
use crate::tracking::rig::Rig;
use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion};
use std::path::Path;

/// The simulator's frame period for nuScenes scenes: the key-frame period, seconds.
pub const KEY_FRAME_PERIOD: f64 = 0.5;
/// The key-frame period, µs.
pub const KEY_FRAME_PERIOD_US: i64 = 500_000;
/// The LiDAR's sweep period (20 Hz), µs.
pub const LIDAR_PERIOD_US: i64 = 50_000;
/// The first scene's first timestamp: 2018-08-01 00:00:00 UTC, µs.
pub const START_US: i64 = 1_533_081_600_000_000;
/// The gap between one scene's last sample and the next scene's first, µs.
const SCENE_GAP_US: i64 = 10_000_000;
/// The point-count model: LiDAR points per steradian of visible object surface.
pub const POINTS_PER_SR: f64 = 1e4;
/// The logs' location (no real nuScenes map belongs to it).
pub const LOCATION: &str = "eagermot-sim";
/// The custom split of `splits.json` that lists the scenes.
pub const CUSTOM_SPLIT: &str = "sim";

/// One scene to simulate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneSpec {
    /// A shipped preset or a scene TOML file ([`SimConfig::load`]).
    pub preset: String,
    pub seed: u64,
}

/// How to write the scenes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NuSimOptions<'a> {
    /// The version folder (`v1.0-trainval`); must fit the split as the devkit checks it.
    pub version: &'a str,
    /// `val`, `mini_val` or `mini_train`: the scenes take its names in order.
    pub split: &'a str,
    /// Samples (key frames) per scene.
    pub samples: usize,
    /// A rig file instead of each preset's rig.
    pub rig_file: Option<&'a Path>,
}

impl NuSimOptions<'static> {
    /// `samples` key frames per scene, the devkit's `val` split of `v1.0-trainval`, each
    /// preset's own rig.
    pub fn val(samples: usize) -> Self {
        Self {
            version: "v1.0-trainval",
            split: "val",
            samples,
            rig_file: None,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct NuSimSummary {
    /// (scene name, preset name, seed, rig name), in order.
    pub scenes: Vec<(String, String, u64, String)>,
    pub written: WriteSummary,
}

impl std::fmt::Display for NuSimSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (name, preset, seed, rig) in &self.scenes {
            writeln!(f, "{name}: preset {preset}, seed {seed}, rig {rig}")?;
        }
        let w = &self.written;
        writeln!(
            f,
            "{} scenes, {} samples, {} sample_data, {} annotations of {} instances ({} with LiDAR points)",
            w.scenes,
            w.samples,
            w.sample_data,
            w.annotations,
            w.instances,
            w.annotations_with_points
        )?;
        writeln!(
            f,
            "detections: {} 3D boxes (det3d.json), {} 2D boxes (det2d.json)",
            w.boxes_3d, w.boxes_2d
        )?;
        if w.dropped_3d + w.dropped_2d > 0 {
            writeln!(
                f,
                "left out beyond the 500 best-scoring boxes of a sample or an image: {} 3D, {} 2D",
                w.dropped_3d, w.dropped_2d
            )?;
        }
        Ok(())
    }
}

/// A dataroot of one scene: `preset` simulated from `seed`, written with `opts` (the fuzzer's
/// nuScenes seeds, the tracking bench and the network test use one).
pub fn write_one_scene(
    out: &Path,
    preset: &str,
    seed: u64,
    opts: &NuSimOptions,
) -> Result<NuSimSummary> {
    let spec = SceneSpec {
        preset: preset.into(),
        seed,
    };
    write_nuscenes(out, &[spec], opts)
}

/// Simulates every scene and writes them under `out` (docs/nuscenes.md §5.2).
pub fn write_nuscenes(
    out: &Path,
    scenes: &[SceneSpec],
    opts: &NuSimOptions,
) -> Result<NuSimSummary> {
    let names = scene_names(opts, scenes.len())?;
    let mut writer = NuScenesWriter::new(out, opts.version, CUSTOM_SPLIT);
    let mut listed = Vec::with_capacity(scenes.len());
    for (i, (spec, name)) in scenes.iter().zip(names).enumerate() {
        let sim = key_frame_sim(&spec.preset, opts.rig_file, spec.seed)?;
        let start = scene_start(i, opts.samples);
        writer.add_scene(&scene_input(&sim, name, start, opts.samples)?)?;
        listed.push((
            name.to_string(),
            sim.config.name.clone(),
            spec.seed,
            sim.rig.name.clone(),
        ));
    }
    Ok(NuSimSummary {
        scenes: listed,
        written: writer.finish()?,
    })
}

/// The first `n` scene names of the split, after checking the split, the version and the
/// sample count.
fn scene_names(opts: &NuSimOptions, n: usize) -> Result<&'static [&'static str]> {
    let Some(names) = splits::scene_names(opts.split) else {
        return Err(Error::Usage(format!(
            "split {:?}: simulated scenes take the names of one of {}",
            opts.split,
            splits::known().join(", ")
        )));
    };
    if !splits::version_fits(opts.split, opts.version) {
        return Err(Error::Usage(format!(
            "split {} is evaluated on {} (the devkit checks the version's name), not {}",
            opts.split,
            splits::version_of(opts.split).unwrap_or_default(),
            opts.version
        )));
    }
    if n > names.len() {
        return Err(Error::Usage(format!(
            "{n} scenes, but split {} has {} scene names",
            opts.split,
            names.len()
        )));
    }
    if n == 0 || opts.samples == 0 {
        return Err(Error::Usage(
            "at least one scene of at least one sample is needed".into(),
        ));
    }
    Ok(&names[..n])
}

/// The simulator of a preset at the key-frame rate (its `frame_period` replaced by
/// [`KEY_FRAME_PERIOD`]): what [`write_nuscenes`] simulates.
pub fn key_frame_sim(preset: &str, rig_file: Option<&Path>, seed: u64) -> Result<Sim> {
    let mut config = SimConfig::load(preset)?;
    let rig = config.rig(rig_file)?;
    config.frame_period = KEY_FRAME_PERIOD;
    Ok(Sim::new(config, rig, seed))
}

/// The first timestamp of scene `i` of scenes of `samples` samples, µs.
pub fn scene_start(i: usize, samples: usize) -> i64 {
    let length = samples as i64 * KEY_FRAME_PERIOD_US + SCENE_GAP_US;
    START_US + i as i64 * length
}

/// A simulated scene in nuScenes terms: its first `samples` frames from `start` (µs).
pub fn scene_input(sim: &Sim, name: &str, start: i64, samples: usize) -> Result<SceneInput> {
    let sensors = sensors(&sim.rig)?;
    let config = &sim.config;
    let mut out = Vec::with_capacity(samples);
    for f in sim.frames(samples) {
        let timestamp = start + f.index as i64 * KEY_FRAME_PERIOD_US;
        let key = Reading {
            timestamp,
            ego_pose: ego_pose(&f.ego_pose, sim.rig.ground_z),
        };
        let mut images = vec![Vec::new()];
        images.extend(f.dets2d.iter().map(|d| {
            d.iter()
                .map(|d| ImageBox::from_box2d(&d.bbox, category(d.class), d.score))
                .collect()
        }));
        out.push(SampleInput {
            timestamp,
            key_frames: vec![key; sensors.len()],
            sweeps: lidar_sweeps(sim, start, f.index),
            annotations: annotations(sim, &f),
            detections: f
                .dets3d
                .iter()
                .map(|d| detection(&f, d, sim.rig.ground_z))
                .collect(),
            images,
        });
    }
    Ok(SceneInput {
        name: name.to_string(),
        description: format!(
            "eagermot sim: preset {}, seed {}, rig {}: {}",
            config.name, sim.seed, sim.rig.name, config.description
        ),
        log: LogInput {
            logfile: format!("eagermot-sim-{}-seed{}", file_safe(&config.name), sim.seed),
            vehicle: sim.rig.name.clone(),
            location: LOCATION.to_string(),
        },
        sensors,
        samples: out,
    })
}

/// `LIDAR_TOP` (sensor 0), then the rig's cameras in rig order, each named after its channel
/// (`cam_front` → `CAM_FRONT`); a camera named otherwise is an error naming it.
pub fn sensors(rig: &Rig) -> Result<Vec<SensorInput>> {
    let to_nu_ego = road_shift(rig.ground_z);
    let mut out = vec![SensorInput {
        channel: LIDAR_CHANNEL.to_string(),
        modality: Modality::Lidar,
        pose: pose_of(&(to_nu_ego * rig.lidar_pose())),
        intrinsics: None,
    }];
    for c in &rig.cameras {
        let channel = c.name.to_uppercase();
        if CameraChannel::from_name(&channel).is_none() {
            let names: Vec<String> = CameraChannel::ALL
                .iter()
                .map(|c| c.name().to_lowercase())
                .collect();
            return Err(Error::Config(format!(
                "rig {}: camera {:?} is not named after a nuScenes camera channel ({})",
                rig.name,
                c.name,
                names.join(", ")
            )));
        }
        let body_from_optical = optical_from_body().transpose();
        out.push(SensorInput {
            channel,
            modality: Modality::Camera,
            pose: pose_of(&(to_nu_ego * c.pose.ego_from_body() * body_from_optical)),
            intrinsics: Some(Intrinsics {
                matrix: [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]],
                width: c.width.round() as u32,
                height: c.height.round() as u32,
            }),
        });
    }
    Ok(out)
}

/// The LiDAR's nine sweeps between key frame `k − 1` and key frame `k` (none before the
/// first), each with the ego pose of its time.
fn lidar_sweeps(sim: &Sim, start: i64, k: usize) -> Vec<(usize, Reading)> {
    if k == 0 {
        return Vec::new();
    }
    let previous = start + (k as i64 - 1) * KEY_FRAME_PERIOD_US;
    (1..KEY_FRAME_PERIOD_US / LIDAR_PERIOD_US)
        .map(|j| {
            let timestamp = previous + j * LIDAR_PERIOD_US;
            let t = (timestamp - start) as f64 / 1e6;
            let ego_pose = ego_pose(&sim.ego_pose(t), sim.rig.ground_z);
            (
                0,
                Reading {
                    timestamp,
                    ego_pose,
                },
            )
        })
        .collect()
}

/// Every object of the frame as an annotation in the global frame.
fn annotations(sim: &Sim, f: &SimFrame) -> Vec<AnnotationInput> {
    let ego_from_world = f.ego_from_world();
    let ground_z = sim.rig.ground_z;
    let eye = sim.rig.lidar.pose.translation;
    f.gt.iter()
        .map(|g| {
            let b = global_box(&g.world, ground_z);
            AnnotationInput {
                object: g.id,
                category: category(g.class).to_string(),
                attributes: attributes(g.class),
                visibility: visibility(g),
                translation: b.center,
                size: nu_size(b.size),
                rotation: yaw_quaternion(b.yaw),
                num_lidar_pts: lidar_points(
                    &g.world.transformed(&ego_from_world),
                    eye,
                    sim.config.lidar.range,
                    g.occluded,
                ),
                num_radar_pts: 0,
            }
        })
        .collect()
}

/// A 3D detection (ego frame) as a detection-submission box in the global frame.
fn detection(f: &SimFrame, d: &SimDet3D, ground_z: f64) -> DetectionBox {
    let b = global_box(&d.bbox.transformed(&f.ego_pose), ground_z);
    DetectionBox {
        place: BoxPlace {
            sample_token: String::new(),
            translation: b.center,
            size: nu_size(b.size),
            rotation: yaw_quaternion(b.yaw),
            // The simulator's world is the global frame up to a height.
            velocity: rotate_ground(&f.ego_pose, d.velocity),
        },
        detection_name: detection_name(d.class).to_string(),
        detection_score: d.score,
        attribute_name: String::new(),
    }
}

/// The nuScenes (and nuImages) category of a simulated class.
pub fn category(c: SimClass) -> &'static str {
    match c {
        SimClass::Car => "vehicle.car",
        SimClass::Truck => "vehicle.truck",
        SimClass::Pedestrian => "human.pedestrian.adult",
        SimClass::Cyclist => "vehicle.bicycle",
    }
}

/// The detection class of a simulated class.
pub fn detection_name(c: SimClass) -> &'static str {
    match c {
        SimClass::Car => "car",
        SimClass::Truck => "truck",
        SimClass::Pedestrian => "pedestrian",
        SimClass::Cyclist => "bicycle",
    }
}

/// A simulated class's attributes: a cyclist's bicycle has a rider.
fn attributes(c: SimClass) -> Vec<&'static str> {
    match c {
        SimClass::Cyclist => vec!["cycle.with_rider"],
        _ => Vec::new(),
    }
}

/// The visibility bin of the least occluded camera whose image holds the object (an object
/// in no image is 0 % visible).
fn visibility(g: &GtObject) -> Visibility {
    let visible = (0..g.boxes2d.len())
        .filter(|&c| g.boxes2d[c].is_some())
        .map(|c| 1.0 - g.occluded_in(c))
        .fold(0.0, f64::max);
    Visibility::of_fraction(visible)
}

/// The point-count model (docs/nuscenes.md §5.2): 0 beyond the LiDAR's range (BEV distance
/// from `eye`, as the detector model measures it), else [`POINTS_PER_SR`] times the solid
/// angle of the box's visible silhouette (its side facing the LiDAR, width across the line
/// of sight times height, times the visible fraction `1 − occluded`), rounded. `b` is in the
/// ego frame.
pub fn lidar_points(b: &Box3D, eye: [f64; 3], range: f64, occluded: f64) -> u32 {
    let d = [0, 1, 2].map(|i| b.center[i] - eye[i]);
    if d[0].hypot(d[1]) > range {
        return 0;
    }
    let rel = b.yaw - d[1].atan2(d[0]);
    let across = (b.size[0] * rel.sin()).abs() + (b.size[1] * rel.cos()).abs();
    let visible = across * b.size[2] * (1.0 - occluded).clamp(0.0, 1.0);
    let distance2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).max(1.0);
    (POINTS_PER_SR * visible / distance2).round() as u32
}

/// A world-frame box in the global frame (the road at z = 0).
fn global_box(b: &Box3D, ground_z: f64) -> Box3D {
    Box3D::new(
        [b.center[0], b.center[1], b.center[2] - ground_z],
        b.size,
        b.yaw,
    )
}

/// (l, w, h) → nuScenes' (w, l, h).
fn nu_size(s: [f64; 3]) -> [f64; 3] {
    [s[1], s[0], s[2]]
}

/// The quaternion `[w, x, y, z]` of a rotation by `yaw` about +z.
fn yaw_quaternion(yaw: f64) -> [f64; 4] {
    let (s, c) = (yaw / 2.0).sin_cos();
    [c, 0.0, 0.0, s]
}

/// From the simulator's frames (world, ego) to nuScenes' (global, ego on the road): a
/// translation by `−ground_z` along z.
fn road_shift(ground_z: f64) -> Matrix4<f64> {
    Matrix4::new_translation(&nalgebra::Vector3::new(0.0, 0.0, -ground_z))
}

/// The nuScenes ego pose (ego on the road → global) of a simulator ego pose (ego → world).
fn ego_pose(world_from_ego: &Matrix4<f64>, ground_z: f64) -> Pose {
    let shift = road_shift(ground_z);
    let unshift = road_shift(-ground_z);
    pose_of(&(shift * world_from_ego * unshift))
}

/// A rigid transform as translation and unit quaternion (`w ≥ 0`).
fn pose_of(m: &Matrix4<f64>) -> Pose {
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    Pose {
        translation: [m[(0, 3)], m[(1, 3)], m[(2, 3)]],
        rotation: [q.w, q.i, q.j, q.k].map(|v| sign * v + 0.0),
    }
}

/// A name usable in a file name: anything but ASCII letters, digits, `-` and `_` becomes `-`.
fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_looking_ahead_has_the_optical_axis_along_ego_x() {
        let rig = Rig::surround();
        let s = sensors(&rig).unwrap();
        assert_eq!(s[0].channel, "LIDAR_TOP");
        assert!((s[0].pose.translation[2] + rig.ground_z).abs() < 1e-12);
        let front = s.iter().find(|s| s.channel == "CAM_FRONT").unwrap();
        let [w, x, y, z] = front.pose.rotation;
        let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let axis = r * nalgebra::Vector3::z();
        let down = r * nalgebra::Vector3::y();
        assert!((axis - nalgebra::Vector3::x()).norm() < 1e-12, "{axis}");
        assert!((down + nalgebra::Vector3::z()).norm() < 1e-12, "{down}");
    }

    #[test]
    fn point_counts_fall_with_distance_and_occlusion_and_stop_at_the_range() {
        let car = |x: f64| Box3D::new([x, 0.0, 0.0], [4.5, 1.9, 1.6], 0.0);
        let eye = [0.0; 3];
        // Seen from behind: 1.9 m × 1.6 m at 10 m, 30 m; from the side at 10 m.
        assert_eq!(lidar_points(&car(10.0), eye, 40.0, 0.0), 304);
        assert_eq!(lidar_points(&car(30.0), eye, 40.0, 0.0), 34);
        let side = Box3D::new(
            [10.0, 0.0, 0.0],
            [4.5, 1.9, 1.6],
            std::f64::consts::FRAC_PI_2,
        );
        assert_eq!(lidar_points(&side, eye, 40.0, 0.0), 720);
        assert_eq!(lidar_points(&car(10.0), eye, 40.0, 0.5), 152);
        assert_eq!(lidar_points(&car(10.0), eye, 40.0, 1.0), 0);
        assert_eq!(lidar_points(&car(41.0), eye, 40.0, 0.0), 0);
    }

    #[test]
    fn the_ego_pose_is_on_the_road() {
        let sim = key_frame_sim("highway", None, 3).unwrap();
        let p = ego_pose(&sim.ego_pose(2.0), sim.rig.ground_z);
        assert_eq!(p.translation, [50.0, 0.0, 0.0]);
        assert_eq!(p.rotation, [1.0, 0.0, 0.0, 0.0]);
    }
}
