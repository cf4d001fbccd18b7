//! A nuScenes version folder read into scenes of samples, each with its key-frame lidar and
//! camera readings (poses, calibration) and its annotations (docs/nuscenes.md §1).
//!
//! The reader derives what the devkit derives after loading: a sample's key-frame sample_data
//! per channel (`sample.data`), its annotations in table order (`sample.anns`), an annotation's
//! category name (instance → category), and a sample_data's channel (calibrated_sensor →
//! sensor). A scene's samples are its linked list from `first_sample_token` along `next` up to
//! and including `last_sample_token` (as the devkit's `create_tracks` walks it).

use super::class::NuClass;
use super::tables::{
    CalibratedSensorRecord, CategoryRecord, EgoPoseRecord, InstanceRecord, LogRecord,
    SampleAnnotationRecord, SampleDataRecord, SampleRecord, SceneRecord, SensorRecord, Table,
    TokenIndex, read_all, read_table,
};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// A rigid pose: a frame's origin and orientation in its parent frame (a sensor in the ego
/// frame, the ego frame in the global frame). A point maps to the parent as `R·p + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `[x, y, z]` m.
    pub translation: [f64; 3],
    /// Unit quaternion `[w, x, y, z]`, as in the tables (not renormalised).
    pub rotation: [f64; 4],
}

impl Pose {
    /// The pose as an isometry child → parent (the quaternion normalised).
    pub fn isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.translation;
        let [qw, qx, qy, qz] = self.rotation;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_quaternion(Quaternion::new(qw, qx, qy, qz)),
        )
    }
}

/// One of the six cameras. [`CameraChannel::ALL`] is the order of [`NuSample::cameras`]:
/// clockwise seen from above, starting at the front.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CameraChannel {
    Front,
    FrontRight,
    BackRight,
    Back,
    BackLeft,
    FrontLeft,
}

impl CameraChannel {
    /// CAM_FRONT, CAM_FRONT_RIGHT, CAM_BACK_RIGHT, CAM_BACK, CAM_BACK_LEFT, CAM_FRONT_LEFT.
    pub const ALL: [CameraChannel; 6] = [
        CameraChannel::Front,
        CameraChannel::FrontRight,
        CameraChannel::BackRight,
        CameraChannel::Back,
        CameraChannel::BackLeft,
        CameraChannel::FrontLeft,
    ];

    /// The sensor table's channel name (`CAM_FRONT`).
    pub fn name(self) -> &'static str {
        match self {
            CameraChannel::Front => "CAM_FRONT",
            CameraChannel::FrontRight => "CAM_FRONT_RIGHT",
            CameraChannel::BackRight => "CAM_BACK_RIGHT",
            CameraChannel::Back => "CAM_BACK",
            CameraChannel::BackLeft => "CAM_BACK_LEFT",
            CameraChannel::FrontLeft => "CAM_FRONT_LEFT",
        }
    }

    /// A camera by its channel name; `None` for any other channel.
    pub fn from_name(name: &str) -> Option<CameraChannel> {
        CameraChannel::ALL.into_iter().find(|c| c.name() == name)
    }
}

impl std::fmt::Display for CameraChannel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The channel of the lidar whose key frames define a sample's ego pose.
pub const LIDAR_CHANNEL: &str = "LIDAR_TOP";

/// A sample's key-frame LIDAR_TOP sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct NuLidar {
    /// The sample_data token.
    pub token: String,
    /// Unix µs.
    pub timestamp: i64,
    /// The `.pcd.bin` file, relative to the dataset root.
    pub filename: String,
    /// The ego frame in the global frame at the sweep's time.
    pub ego_pose: Pose,
    /// The lidar in the ego frame (calibrated_sensor).
    pub extrinsic: Pose,
}

/// A sample's key-frame image of one camera.
#[derive(Debug, Clone, PartialEq)]
pub struct NuCamera {
    pub channel: CameraChannel,
    /// The sample_data token.
    pub token: String,
    /// Unix µs (cameras of one sample fire at different times).
    pub timestamp: i64,
    /// The `.jpg` file, relative to the dataset root.
    pub filename: String,
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
    /// `K`, row-major: a camera point p projects to `K·p / (K·p)_z`.
    pub intrinsic: [[f64; 3]; 3],
    /// The camera in the ego frame (camera frame: x right, y down, z forward).
    pub extrinsic: Pose,
    /// The ego frame in the global frame at this image's own time (not the lidar's).
    pub ego_pose: Pose,
}

/// One annotated box of a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct NuAnnotation {
    /// The sample_annotation token.
    pub token: String,
    /// The object (unique within a scene; the GT tracking id).
    pub instance_token: String,
    /// The category name via instance → category (`vehicle.bus.rigid`).
    pub category: String,
    /// The tracking class of the category; `None` for the others (bicycle racks included).
    pub class: Option<NuClass>,
    /// Box centre `[x, y, z]` m, global frame.
    pub translation: [f64; 3],
    /// `[width, length, height]` m.
    pub size: [f64; 3],
    /// `[w, x, y, z]`, global frame.
    pub rotation: [f64; 4],
    pub num_lidar_pts: u32,
    pub num_radar_pts: u32,
}

/// A key frame (2 Hz) of a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct NuSample {
    /// The sample token (the key of submission results).
    pub token: String,
    /// Unix µs.
    pub timestamp: i64,
    /// The key-frame LIDAR_TOP sweep (its ego pose is the sample's ego pose for evaluation).
    pub lidar: NuLidar,
    /// The key-frame images present, in [`CameraChannel::ALL`] order (all six in nuScenes).
    pub cameras: Vec<NuCamera>,
    /// The annotations, in table order (`sample.anns`).
    pub annotations: Vec<NuAnnotation>,
}

impl NuSample {
    /// The key-frame image of `channel`, if the sample has one.
    pub fn camera(&self, channel: CameraChannel) -> Option<&NuCamera> {
        self.cameras.iter().find(|c| c.channel == channel)
    }
}

/// A scene: its samples in linked-list order.
#[derive(Debug, Clone, PartialEq)]
pub struct NuScene {
    /// The scene token.
    pub token: String,
    /// `scene-0103` (splits are lists of names).
    pub name: String,
    /// The log's location (`singapore-onenorth`), which names the map.
    pub location: String,
    pub samples: Vec<NuSample>,
}

/// A nuScenes version read by [`read_nuscenes`]: its scenes in scene-table order.
#[derive(Debug, Clone)]
pub struct NuScenes {
    root: PathBuf,
    version: String,
    scenes: Vec<NuScene>,
    /// Sample token → (scene, position in the scene).
    samples: HashMap<String, (usize, usize)>,
}

impl NuScenes {
    /// The dataset root (sample_data filenames are relative to it).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The version folder's name (`v1.0-trainval`).
    pub fn version(&self) -> &str {
        &self.version
    }

    /// The scenes, in scene-table order.
    pub fn scenes(&self) -> &[NuScene] {
        &self.scenes
    }

    /// The scene named `name` (`scene-0103`), if any.
    pub fn scene(&self, name: &str) -> Option<&NuScene> {
        self.scenes.iter().find(|s| s.name == name)
    }

    /// The sample with `token` and its scene, if any scene holds it.
    pub fn sample(&self, token: &str) -> Option<(&NuScene, &NuSample)> {
        let &(scene, frame) = self.samples.get(token)?;
        let scene = &self.scenes[scene];
        Some((scene, &scene.samples[frame]))
    }

    /// The number of samples over all scenes.
    pub fn num_samples(&self) -> usize {
        self.samples.len()
    }

    /// The scenes, by value.
    pub fn into_scenes(self) -> Vec<NuScene> {
        self.scenes
    }
}

/// Reads `<root>/<version>/*.json` (the ten tables of [`super::tables`]) into scenes of
/// samples.
///
/// Errors: a missing table file is an I/O error naming its path; a file that does not parse is
/// a parse error naming the file, line and column; a foreign key pointing nowhere, a duplicate
/// token, a scene's sample list that dangles, loops or leaves the scene, a sample without a
/// key-frame LIDAR_TOP sweep, two key frames of one channel in a sample, or a camera without a
/// 3×3 intrinsic is an [`Error::Data`] naming the table file, the record's token and the
/// missing or offending token.
///
/// Only what the result uses is checked: non-key-frame sample_data, ego poses no key frame
/// references, and samples of no scene are read past without checking their keys.
///
/// Cost: time and memory are linear in the table sizes; every lookup goes through a token hash
/// index, there is no search over a table. Only key-frame sample_data (about 1/6 of
/// `sample_data.json`) and the ego poses they reference are kept while reading; the other
/// records are dropped as they are parsed. For v1.0-trainval (≈ 2.6 M sample_data and ego
/// poses, ≈ 1.2 M annotations, well over 1 GB of JSON) the estimate (not a measurement) is a
/// peak of roughly 0.5–1 GiB, mostly the annotations (≈ 300 B each, records and result
/// together), and a run time dominated by JSON parsing, of the order of 10–30 s on one core in
/// an optimised build.
pub fn read_nuscenes(root: &Path, version: &str) -> Result<NuScenes> {
    let dir = root.join(version);
    let tables = Tables::read(&dir)?;
    let annotations = read_all::<SampleAnnotationRecord>(&dir)?;
    let ix = Indexes::new(&tables)?;
    let channels = sensor_channels(&tables, &ix)?;
    let key_frames = key_frames_by_sample(&tables, &ix)?;
    let mut anns = annotations_by_sample(&tables, &ix, annotations)?;
    let mut seen = vec![false; tables.sample.len()];
    let mut scenes = Vec::with_capacity(tables.scene.len());
    for scene in &tables.scene {
        let order = sample_order(&tables, &ix, scene, &mut seen)?;
        let samples = order
            .into_iter()
            .map(|i| {
                let (lidar, cameras) = sensors(&tables, &ix, &channels, i, &key_frames[i])?;
                let s = &tables.sample[i];
                Ok(NuSample {
                    token: s.token.clone(),
                    timestamp: s.timestamp,
                    lidar,
                    cameras,
                    annotations: std::mem::take(&mut anns[i]),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let log = ix.resolve::<SceneRecord, LogRecord>(
            &tables.dir,
            &scene.token,
            "log_token",
            &scene.log_token,
        )?;
        scenes.push(NuScene {
            token: scene.token.clone(),
            name: scene.name.clone(),
            location: tables.log[log].location.clone(),
            samples,
        });
    }
    let samples = sample_positions(&scenes);
    Ok(NuScenes {
        root: root.to_path_buf(),
        version: version.to_string(),
        scenes,
        samples,
    })
}

/// The tables the reader keeps in memory while it assembles the scenes (the annotations are
/// read apart, to be consumed into the result).
struct Tables {
    dir: PathBuf,
    scene: Vec<SceneRecord>,
    sample: Vec<SampleRecord>,
    /// Key frames only.
    sample_data: Vec<SampleDataRecord>,
    /// Only the poses of the key frames.
    ego_pose: Vec<EgoPoseRecord>,
    calibrated_sensor: Vec<CalibratedSensorRecord>,
    sensor: Vec<SensorRecord>,
    instance: Vec<InstanceRecord>,
    category: Vec<CategoryRecord>,
    log: Vec<LogRecord>,
}

impl Tables {
    /// Reads the tables from `dir`: key-frame sample_data, then the ego poses they reference.
    /// The small tables come first, so that a missing one fails before the large ones are
    /// parsed.
    fn read(dir: &Path) -> Result<Self> {
        let scene = read_all(dir)?;
        let sample = read_all(dir)?;
        let calibrated_sensor = read_all(dir)?;
        let sensor = read_all(dir)?;
        let instance = read_all(dir)?;
        let category = read_all(dir)?;
        let log = read_all(dir)?;
        let sample_data = read_table(dir, |d: &SampleDataRecord| d.is_key_frame)?;
        let needed: HashSet<&str> = sample_data
            .iter()
            .map(|d| d.ego_pose_token.as_str())
            .collect();
        let ego_pose = read_table(dir, |p: &EgoPoseRecord| needed.contains(p.token.as_str()))?;
        drop(needed);
        Ok(Self {
            dir: dir.to_path_buf(),
            scene,
            sample,
            sample_data,
            ego_pose,
            calibrated_sensor,
            sensor,
            instance,
            category,
            log,
        })
    }
}

/// Token indexes of the tables that foreign keys point into.
struct Indexes<'a> {
    sample: TokenIndex<'a>,
    ego_pose: TokenIndex<'a>,
    calibrated_sensor: TokenIndex<'a>,
    sensor: TokenIndex<'a>,
    instance: TokenIndex<'a>,
    category: TokenIndex<'a>,
    log: TokenIndex<'a>,
}

/// A table that foreign keys point into, with its index in [`Indexes`].
trait Target: Table {
    fn index<'i, 'a>(ix: &'i Indexes<'a>) -> &'i TokenIndex<'a>;
}

macro_rules! target {
    ($ty:ty, $field:ident) => {
        impl Target for $ty {
            fn index<'i, 'a>(ix: &'i Indexes<'a>) -> &'i TokenIndex<'a> {
                &ix.$field
            }
        }
    };
}
target!(SampleRecord, sample);
target!(EgoPoseRecord, ego_pose);
target!(CalibratedSensorRecord, calibrated_sensor);
target!(SensorRecord, sensor);
target!(InstanceRecord, instance);
target!(CategoryRecord, category);
target!(LogRecord, log);

impl<'a> Indexes<'a> {
    /// Indexes the tables by token (the scene table is checked for duplicates too).
    fn new(t: &'a Tables) -> Result<Self> {
        let dir = &t.dir;
        TokenIndex::new(dir, &t.scene)?;
        TokenIndex::new(dir, &t.sample_data)?;
        Ok(Self {
            sample: TokenIndex::new(dir, &t.sample)?,
            ego_pose: TokenIndex::new(dir, &t.ego_pose)?,
            calibrated_sensor: TokenIndex::new(dir, &t.calibrated_sensor)?,
            sensor: TokenIndex::new(dir, &t.sensor)?,
            instance: TokenIndex::new(dir, &t.instance)?,
            category: TokenIndex::new(dir, &t.category)?,
            log: TokenIndex::new(dir, &t.log)?,
        })
    }

    /// Resolves the foreign key `field = key` of the `From` record `token` into the `To`
    /// table; pointing nowhere is an [`Error::Data`] naming the `From` file, the record, the
    /// field and the missing token.
    fn resolve<From: Table, To: Target>(
        &self,
        dir: &Path,
        token: &str,
        field: &str,
        key: &str,
    ) -> Result<usize> {
        To::index(self).get(key).ok_or_else(|| {
            Error::Data(format!(
                "{}: {} {token}: {field} {key:?} is not in {}",
                dir.join(From::FILE).display(),
                From::NAME,
                To::FILE
            ))
        })
    }
}

/// What a calibrated sensor is, from its sensor's channel.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Channel {
    Lidar,
    Camera(CameraChannel),
    /// Radars and any other channel: not read.
    Other,
}

/// The channel of every calibrated_sensor record (calibrated_sensor → sensor).
fn sensor_channels(t: &Tables, ix: &Indexes) -> Result<Vec<Channel>> {
    t.calibrated_sensor
        .iter()
        .map(|cs| {
            let s = ix.resolve::<CalibratedSensorRecord, SensorRecord>(
                &t.dir,
                &cs.token,
                "sensor_token",
                &cs.sensor_token,
            )?;
            let name = t.sensor[s].channel.as_str();
            Ok(match CameraChannel::from_name(name) {
                Some(c) => Channel::Camera(c),
                None if name == LIDAR_CHANNEL => Channel::Lidar,
                None => Channel::Other,
            })
        })
        .collect()
}

/// The key-frame sample_data of every sample (positions in `t.sample_data`, table order).
fn key_frames_by_sample(t: &Tables, ix: &Indexes) -> Result<Vec<Vec<usize>>> {
    let mut by_sample = vec![Vec::new(); t.sample.len()];
    for (i, d) in t.sample_data.iter().enumerate() {
        let s = ix.resolve::<SampleDataRecord, SampleRecord>(
            &t.dir,
            &d.token,
            "sample_token",
            &d.sample_token,
        )?;
        by_sample[s].push(i);
    }
    Ok(by_sample)
}

/// The annotations of every sample, in table order, with their category (instance →
/// category); consumes the records.
fn annotations_by_sample(
    t: &Tables,
    ix: &Indexes,
    records: Vec<SampleAnnotationRecord>,
) -> Result<Vec<Vec<NuAnnotation>>> {
    let category_of_instance = t
        .instance
        .iter()
        .map(|inst| {
            ix.resolve::<InstanceRecord, CategoryRecord>(
                &t.dir,
                &inst.token,
                "category_token",
                &inst.category_token,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let classes: Vec<Option<NuClass>> = t
        .category
        .iter()
        .map(|c| NuClass::from_category(&c.name))
        .collect();
    let mut by_sample: Vec<Vec<NuAnnotation>> = vec![Vec::new(); t.sample.len()];
    for a in records {
        let s = ix.resolve::<SampleAnnotationRecord, SampleRecord>(
            &t.dir,
            &a.token,
            "sample_token",
            &a.sample_token,
        )?;
        let inst = ix.resolve::<SampleAnnotationRecord, InstanceRecord>(
            &t.dir,
            &a.token,
            "instance_token",
            &a.instance_token,
        )?;
        let c = category_of_instance[inst];
        by_sample[s].push(NuAnnotation {
            token: a.token,
            instance_token: a.instance_token,
            category: t.category[c].name.clone(),
            class: classes[c],
            translation: a.translation,
            size: a.size,
            rotation: a.rotation,
            num_lidar_pts: a.num_lidar_pts,
            num_radar_pts: a.num_radar_pts,
        });
    }
    Ok(by_sample)
}

/// A scene's samples (positions in `t.sample`) from `first_sample_token` along `next` to
/// `last_sample_token`. `seen` marks the samples already placed in a scene: meeting one again
/// is a loop. Every sample must belong to the scene (`scene_token`).
fn sample_order(
    t: &Tables,
    ix: &Indexes,
    scene: &SceneRecord,
    seen: &mut [bool],
) -> Result<Vec<usize>> {
    let sample_file = t.dir.join(SampleRecord::FILE);
    let of_scene = format!("of scene {} ({})", scene.token, scene.name);
    let mut i = ix.resolve::<SceneRecord, SampleRecord>(
        &t.dir,
        &scene.token,
        "first_sample_token",
        &scene.first_sample_token,
    )?;
    let mut order = Vec::new();
    loop {
        let s = &t.sample[i];
        let fail = |what: String| {
            Error::Data(format!(
                "{}: sample {} {of_scene}: {what}",
                sample_file.display(),
                s.token
            ))
        };
        if s.scene_token != scene.token {
            return Err(fail(format!("belongs to scene {:?}", s.scene_token)));
        }
        if seen[i] {
            return Err(fail("is reached twice: the next links loop".into()));
        }
        seen[i] = true;
        order.push(i);
        if s.token == scene.last_sample_token {
            return Ok(order);
        }
        if s.next.is_empty() {
            return Err(fail(format!(
                "next is empty before the scene's last_sample_token {:?}",
                scene.last_sample_token
            )));
        }
        i = ix
            .sample
            .get(&s.next)
            .ok_or_else(|| fail(format!("next {:?} is not in sample.json", s.next)))?;
    }
}

/// The key-frame lidar sweep and camera images of sample `i` from its key-frame sample_data.
fn sensors(
    t: &Tables,
    ix: &Indexes,
    channels: &[Channel],
    i: usize,
    key_frames: &[usize],
) -> Result<(NuLidar, Vec<NuCamera>)> {
    let sample = &t.sample[i];
    let data_file = t.dir.join(SampleDataRecord::FILE);
    let mut lidar: Option<NuLidar> = None;
    let mut cameras: Vec<NuCamera> = Vec::new();
    for &k in key_frames {
        let d = &t.sample_data[k];
        let cs_i = ix.resolve::<SampleDataRecord, CalibratedSensorRecord>(
            &t.dir,
            &d.token,
            "calibrated_sensor_token",
            &d.calibrated_sensor_token,
        )?;
        let cs = &t.calibrated_sensor[cs_i];
        let channel = channels[cs_i];
        if channel == Channel::Other {
            continue;
        }
        let pose = ix.resolve::<SampleDataRecord, EgoPoseRecord>(
            &t.dir,
            &d.token,
            "ego_pose_token",
            &d.ego_pose_token,
        )?;
        let ego_pose = Pose {
            translation: t.ego_pose[pose].translation,
            rotation: t.ego_pose[pose].rotation,
        };
        let extrinsic = Pose {
            translation: cs.translation,
            rotation: cs.rotation,
        };
        let twice = |name: &str, first: &str| {
            Error::Data(format!(
                "{}: sample {}: two key-frame {name} sample_data, {first} and {}",
                data_file.display(),
                sample.token,
                d.token
            ))
        };
        match channel {
            Channel::Lidar => {
                if let Some(first) = &lidar {
                    return Err(twice(LIDAR_CHANNEL, &first.token));
                }
                lidar = Some(NuLidar {
                    token: d.token.clone(),
                    timestamp: d.timestamp,
                    filename: d.filename.clone(),
                    ego_pose,
                    extrinsic,
                });
            }
            Channel::Camera(c) => {
                if let Some(first) = cameras.iter().find(|cam| cam.channel == c) {
                    return Err(twice(c.name(), &first.token));
                }
                cameras.push(NuCamera {
                    channel: c,
                    token: d.token.clone(),
                    timestamp: d.timestamp,
                    filename: d.filename.clone(),
                    width: d.width,
                    height: d.height,
                    intrinsic: intrinsic(&t.dir, cs, c)?,
                    extrinsic,
                    ego_pose,
                });
            }
            Channel::Other => {}
        }
    }
    cameras.sort_by_key(|c| c.channel);
    let lidar = lidar.ok_or_else(|| {
        Error::Data(format!(
            "{}: sample {}: no key-frame {LIDAR_CHANNEL} sample_data",
            data_file.display(),
            sample.token
        ))
    })?;
    Ok((lidar, cameras))
}

/// A camera's 3×3 intrinsic from its calibrated_sensor record.
fn intrinsic(dir: &Path, cs: &CalibratedSensorRecord, c: CameraChannel) -> Result<[[f64; 3]; 3]> {
    <[[f64; 3]; 3]>::try_from(cs.camera_intrinsic.as_slice()).map_err(|_| {
        Error::Data(format!(
            "{}: calibrated_sensor {} ({c}): camera_intrinsic has {} rows, expected 3",
            dir.join(CalibratedSensorRecord::FILE).display(),
            cs.token,
            cs.camera_intrinsic.len()
        ))
    })
}

/// Sample token → (scene, position in the scene).
fn sample_positions(scenes: &[NuScene]) -> HashMap<String, (usize, usize)> {
    scenes
        .iter()
        .enumerate()
        .flat_map(|(i, scene)| {
            scene
                .samples
                .iter()
                .enumerate()
                .map(move |(k, s)| (s.token.clone(), (i, k)))
        })
        .collect()
}
