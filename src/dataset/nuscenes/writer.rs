//! Writes a dataset in the nuScenes layout (docs/nuscenes.md §1, §5.2): the 13 tables of a
//! version folder, `splits.json`, the map mask, and beside them a detection submission
//! (`det3d.json`, §2) and the 2D detections per camera image (`det2d.json`, §5.1).
//!
//! The writer knows the layout, not where the scenes come from: a caller describes each scene
//! in nuScenes terms ([`SceneInput`]: sensors with their calibration, samples with every
//! sensor reading's time and ego pose, annotations, detections) and the writer makes the
//! records, their tokens and their links (`prev`/`next` of samples, of one sensor's
//! sample_data and of one instance's annotations; instance and scene ends and counts).
//!
//! Tokens are 32 hex digits computed from the record's kind and its indices (scene, sample,
//! sensor, reading, object id), so the same input gives byte-identical files. Records are
//! written in input order. Point-cloud and image files are named (`samples/<CHANNEL>/…`,
//! `sweeps/<CHANNEL>/…`) but not written. A sample's (an image's) detections beyond the
//! devkit's limit of 500 are cut to the highest-scoring 500 and counted.

use super::det2d::{Det2dFile, ImageBox, MAX_BOXES_PER_IMAGE};
use super::reader::Pose;
use super::submission::{DetectionBox, MAX_BOXES_PER_SAMPLE, Meta, Submission};
use super::tables::{
    CalibratedSensorRecord, CategoryRecord, EgoPoseRecord, InstanceRecord, LogRecord,
    SampleAnnotationRecord, SampleDataRecord, SampleRecord, SceneRecord, SensorRecord, Table,
};
use crate::error::{Error, Result, write_json};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The attributes of nuScenes (devkit: eval/detection/constants.py), all written to
/// `attribute.json`; an annotation may name only these.
pub const ATTRIBUTES: [&str; 8] = [
    "vehicle.moving",
    "vehicle.stopped",
    "vehicle.parked",
    "cycle.with_rider",
    "cycle.without_rider",
    "pedestrian.sitting_lying_down",
    "pedestrian.standing",
    "pedestrian.moving",
];

/// The four visibility bins (`visibility.json`): the visible fraction of an object over all
/// cameras. Their tokens are `"1"` … `"4"`, as in nuScenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Visibility {
    /// 0–40 % visible.
    V0To40,
    /// 40–60 %.
    V40To60,
    /// 60–80 %.
    V60To80,
    /// 80–100 %.
    V80To100,
}

impl Visibility {
    /// All four, in token order.
    pub const ALL: [Visibility; 4] = [
        Visibility::V0To40,
        Visibility::V40To60,
        Visibility::V60To80,
        Visibility::V80To100,
    ];

    /// The bin of a visible fraction (0..1; bins closed below: 0.4 is `V40To60`).
    pub fn of_fraction(visible: f64) -> Visibility {
        if visible < 0.4 {
            Visibility::V0To40
        } else if visible < 0.6 {
            Visibility::V40To60
        } else if visible < 0.8 {
            Visibility::V60To80
        } else {
            Visibility::V80To100
        }
    }

    /// The token (`"1"` … `"4"`).
    pub fn token(self) -> &'static str {
        match self {
            Visibility::V0To40 => "1",
            Visibility::V40To60 => "2",
            Visibility::V60To80 => "3",
            Visibility::V80To100 => "4",
        }
    }

    /// The `description` field.
    fn description(self) -> String {
        let (lo, hi) = match self {
            Visibility::V0To40 => (0, 40),
            Visibility::V40To60 => (40, 60),
            Visibility::V60To80 => (60, 80),
            Visibility::V80To100 => (80, 100),
        };
        format!("visibility of whole object is between {lo} and {hi}%")
    }

    /// The `level` field (`v0-40`, …).
    fn level(self) -> &'static str {
        match self {
            Visibility::V0To40 => "v0-40",
            Visibility::V40To60 => "v40-60",
            Visibility::V60To80 => "v60-80",
            Visibility::V80To100 => "v80-100",
        }
    }
}

/// What a sensor measures (`sensor.modality`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Modality {
    Lidar,
    Camera,
}

impl Modality {
    fn name(self) -> &'static str {
        match self {
            Modality::Lidar => "lidar",
            Modality::Camera => "camera",
        }
    }

    /// The `fileformat` of its sample_data.
    fn file_format(self) -> &'static str {
        match self {
            Modality::Lidar => "pcd",
            Modality::Camera => "jpg",
        }
    }

    /// The file name ending of its readings.
    fn extension(self) -> &'static str {
        match self {
            Modality::Lidar => "pcd.bin",
            Modality::Camera => "jpg",
        }
    }
}

/// A camera's undistorted pinhole image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// `K`, row-major.
    pub matrix: [[f64; 3]; 3],
    /// Pixels.
    pub width: u32,
    /// Pixels.
    pub height: u32,
}

/// One sensor of a scene and its calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorInput {
    /// `LIDAR_TOP`, `CAM_FRONT`, … (unique within a scene).
    pub channel: String,
    pub modality: Modality,
    /// The sensor frame in the ego frame (for a camera its optical frame: x right, y down,
    /// z forward).
    pub pose: Pose,
    /// Cameras only (required for them).
    pub intrinsics: Option<Intrinsics>,
}

/// The log a scene was recorded in (`log.json`; one log per scene here).
#[derive(Debug, Clone, PartialEq)]
pub struct LogInput {
    /// Names the readings' files too.
    pub logfile: String,
    pub vehicle: String,
    /// Names the map.
    pub location: String,
}

/// One sensor reading: when and where the ego frame was.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Unix µs.
    pub timestamp: i64,
    /// The ego frame in the global frame at `timestamp`.
    pub ego_pose: Pose,
}

/// One annotated box (global frame).
#[derive(Debug, Clone, PartialEq)]
pub struct AnnotationInput {
    /// The object, unique within the scene: its boxes in all samples form one instance.
    pub object: u64,
    /// The category name (`vehicle.car`); one category per object.
    pub category: String,
    /// Names from [`ATTRIBUTES`].
    pub attributes: Vec<&'static str>,
    pub visibility: Visibility,
    /// Box centre `[x, y, z]` m.
    pub translation: [f64; 3],
    /// `[width, length, height]` m.
    pub size: [f64; 3],
    /// `[w, x, y, z]`.
    pub rotation: [f64; 4],
    pub num_lidar_pts: u32,
    pub num_radar_pts: u32,
}

/// One key frame of a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleInput {
    /// Unix µs (the key-frame LiDAR's, as in nuScenes).
    pub timestamp: i64,
    /// `key_frames[i]`: the key-frame reading of sensor `i` of the scene.
    pub key_frames: Vec<Reading>,
    /// The non-key-frame readings since the previous sample, as (sensor index, reading) in
    /// time order; they belong to this sample (the one that follows them).
    pub sweeps: Vec<(usize, Reading)>,
    pub annotations: Vec<AnnotationInput>,
    /// The 3D detections (`sample_token` is set by the writer).
    pub detections: Vec<DetectionBox>,
    /// `images[i]`: the 2D detections in the key-frame image of sensor `i` (empty for a
    /// LiDAR; missing entries count as empty).
    pub images: Vec<Vec<ImageBox>>,
}

/// A scene described in nuScenes terms.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneInput {
    /// `scene-0003`.
    pub name: String,
    pub description: String,
    pub log: LogInput,
    pub sensors: Vec<SensorInput>,
    /// In time order.
    pub samples: Vec<SampleInput>,
}

/// What [`NuScenesWriter::finish`] wrote, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriteSummary {
    pub scenes: usize,
    pub samples: usize,
    pub sample_data: usize,
    pub annotations: usize,
    /// Annotations with at least one LiDAR point (those the evaluation keeps).
    pub annotations_with_points: usize,
    pub instances: usize,
    /// Boxes in `det3d.json`.
    pub boxes_3d: usize,
    /// Boxes in `det2d.json`.
    pub boxes_2d: usize,
    /// 3D detections left out: beyond the highest-scoring 500 of a sample.
    pub dropped_3d: usize,
    /// 2D detections left out: beyond the highest-scoring 500 of an image.
    pub dropped_2d: usize,
}

/// A record's token: 32 hex digits from its kind and indices (a splitmix64 chain over an
/// FNV-1a hash of the kind).
pub fn token(kind: &str, ids: &[u64]) -> String {
    let mut h = fnv1a(kind.as_bytes());
    for &id in ids {
        h = splitmix64(h ^ id);
    }
    format!(
        "{:016x}{:016x}",
        splitmix64(h ^ 0x5eed_0001),
        splitmix64(h ^ 0x5eed_0002)
    )
}

/// The token of a named record (category, attribute, sensor).
fn named_token(kind: &str, name: &str) -> String {
    token(kind, &[fnv1a(name.as_bytes())])
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

// The records as written: every field of the devkit's schema (docs/nuscenes.md §1), in the
// order of the dataset's files.

#[derive(Serialize)]
struct CategoryOut {
    token: String,
    name: String,
    description: String,
}

#[derive(Serialize)]
struct AttributeOut {
    token: String,
    name: &'static str,
    description: String,
}

#[derive(Serialize)]
struct VisibilityOut {
    description: String,
    token: &'static str,
    level: &'static str,
}

#[derive(Serialize)]
struct InstanceOut {
    token: String,
    category_token: String,
    nbr_annotations: usize,
    first_annotation_token: String,
    last_annotation_token: String,
}

#[derive(Serialize)]
struct SensorOut {
    token: String,
    channel: String,
    modality: &'static str,
}

#[derive(Serialize)]
struct CalibratedSensorOut {
    token: String,
    sensor_token: String,
    translation: [f64; 3],
    rotation: [f64; 4],
    camera_intrinsic: Vec<[f64; 3]>,
}

#[derive(Serialize)]
struct EgoPoseOut {
    token: String,
    timestamp: i64,
    rotation: [f64; 4],
    translation: [f64; 3],
}

#[derive(Serialize)]
struct LogOut {
    token: String,
    logfile: String,
    vehicle: String,
    date_captured: String,
    location: String,
}

#[derive(Serialize)]
struct SceneOut {
    token: String,
    log_token: String,
    nbr_samples: usize,
    first_sample_token: String,
    last_sample_token: String,
    name: String,
    description: String,
}

#[derive(Serialize)]
struct SampleOut {
    token: String,
    timestamp: i64,
    prev: String,
    next: String,
    scene_token: String,
}

#[derive(Serialize)]
struct SampleDataOut {
    token: String,
    sample_token: String,
    ego_pose_token: String,
    calibrated_sensor_token: String,
    timestamp: i64,
    fileformat: &'static str,
    is_key_frame: bool,
    height: u32,
    width: u32,
    filename: String,
    prev: String,
    next: String,
}

#[derive(Serialize)]
struct SampleAnnotationOut {
    token: String,
    sample_token: String,
    instance_token: String,
    visibility_token: &'static str,
    attribute_tokens: Vec<String>,
    translation: [f64; 3],
    size: [f64; 3],
    rotation: [f64; 4],
    prev: String,
    next: String,
    num_lidar_pts: u32,
    num_radar_pts: u32,
}

#[derive(Serialize)]
struct MapOut {
    category: &'static str,
    token: String,
    filename: String,
    log_tokens: Vec<String>,
}

/// The map mask's side, pixels (all white: everything is on the map).
const MAP_SIDE: u32 = 64;

/// Collects scenes and writes them as one nuScenes dataroot.
#[derive(Default)]
pub struct NuScenesWriter {
    root: PathBuf,
    version: String,
    custom_split: String,
    category: Vec<CategoryOut>,
    sensor: Vec<SensorOut>,
    /// Channel → modality of the sensors written.
    modality: HashMap<String, Modality>,
    instance: Vec<InstanceOut>,
    calibrated_sensor: Vec<CalibratedSensorOut>,
    ego_pose: Vec<EgoPoseOut>,
    log: Vec<LogOut>,
    scene: Vec<SceneOut>,
    sample: Vec<SampleOut>,
    sample_data: Vec<SampleDataOut>,
    sample_annotation: Vec<SampleAnnotationOut>,
    det3d: BTreeMap<String, Vec<DetectionBox>>,
    det2d: BTreeMap<String, Vec<ImageBox>>,
    /// Detections left out by the per-sample and per-image limits.
    dropped_3d: usize,
    dropped_2d: usize,
}

impl NuScenesWriter {
    /// A writer of `<root>/<version>/`; the scenes are also listed in `splits.json` under
    /// `custom_split`.
    pub fn new(root: &Path, version: &str, custom_split: &str) -> Self {
        Self {
            root: root.to_path_buf(),
            version: version.to_string(),
            custom_split: custom_split.to_string(),
            ..Self::default()
        }
    }

    /// Adds a scene: checks it, then makes its records.
    pub fn add_scene(&mut self, s: &SceneInput) -> Result<()> {
        check_scene(s)?;
        let si = self.scene.len() as u64;
        self.add_sensors(s)?;
        let calib: Vec<String> = (0..s.sensors.len() as u64)
            .map(|i| token("calibrated_sensor", &[si, i]))
            .collect();
        self.add_calibration(s, &calib);
        let samples: Vec<String> = (0..s.samples.len() as u64)
            .map(|k| token("sample", &[si, k]))
            .collect();
        let scene_token = token("scene", &[si]);
        self.add_samples(&samples, &scene_token, s);
        let key_frames = self.add_sample_data(si, s, &samples, &calib);
        self.add_annotations(si, s, &samples);
        self.add_detections(s, &samples, &key_frames);
        let log_token = token("log", &[si]);
        self.log.push(LogOut {
            token: log_token.clone(),
            logfile: s.log.logfile.clone(),
            vehicle: s.log.vehicle.clone(),
            date_captured: date_of(s.samples.first().map_or(0, |x| x.timestamp)),
            location: s.log.location.clone(),
        });
        self.scene.push(SceneOut {
            token: scene_token,
            log_token,
            nbr_samples: samples.len(),
            first_sample_token: samples.first().cloned().unwrap_or_default(),
            last_sample_token: samples.last().cloned().unwrap_or_default(),
            name: s.name.clone(),
            description: s.description.clone(),
        });
        Ok(())
    }

    /// Adds the sensor records of channels not seen before; a channel seen with another
    /// modality is an error (and nothing is added).
    fn add_sensors(&mut self, s: &SceneInput) -> Result<()> {
        for sensor in &s.sensors {
            match self.modality.get(&sensor.channel) {
                Some(&m) if m != sensor.modality => {
                    return Err(Error::Usage(format!(
                        "scene {}: sensor {} is a {}, an earlier scene's is a {}",
                        s.name,
                        sensor.channel,
                        sensor.modality.name(),
                        m.name()
                    )));
                }
                _ => {}
            }
        }
        for sensor in &s.sensors {
            if self.modality.contains_key(&sensor.channel) {
                continue;
            }
            self.modality
                .insert(sensor.channel.clone(), sensor.modality);
            self.sensor.push(SensorOut {
                token: named_token("sensor", &sensor.channel),
                channel: sensor.channel.clone(),
                modality: sensor.modality.name(),
            });
        }
        Ok(())
    }

    /// One calibrated_sensor record per sensor of the scene.
    fn add_calibration(&mut self, s: &SceneInput, calib: &[String]) {
        for (sensor, tok) in s.sensors.iter().zip(calib) {
            self.calibrated_sensor.push(CalibratedSensorOut {
                token: tok.clone(),
                sensor_token: named_token("sensor", &sensor.channel),
                translation: sensor.pose.translation,
                rotation: sensor.pose.rotation,
                camera_intrinsic: sensor
                    .intrinsics
                    .map_or_else(Vec::new, |k| k.matrix.to_vec()),
            });
        }
    }

    /// The sample records, linked in order.
    fn add_samples(&mut self, samples: &[String], scene_token: &str, s: &SceneInput) {
        for (k, (tok, sample)) in samples.iter().zip(&s.samples).enumerate() {
            let (prev, next) = neighbours(samples, k);
            self.sample.push(SampleOut {
                token: tok.clone(),
                timestamp: sample.timestamp,
                prev,
                next,
                scene_token: scene_token.to_string(),
            });
        }
    }

    /// The sample_data of every reading, each with its own ego pose, linked per sensor in
    /// time order: a sample's sweeps, then its key frames in sensor order. Returns the tokens
    /// of the key frames, `[sample][sensor]`.
    fn add_sample_data(
        &mut self,
        si: u64,
        s: &SceneInput,
        samples: &[String],
        calib: &[String],
    ) -> Vec<Vec<String>> {
        let mut total = vec![0usize; s.sensors.len()];
        for sample in &s.samples {
            for &(i, _) in &sample.sweeps {
                total[i] += 1;
            }
            for t in &mut total {
                *t += 1;
            }
        }
        let data_token = |i: usize, n: usize| token("sample_data", &[si, i as u64, n as u64]);
        let mut count = vec![0usize; s.sensors.len()];
        let mut key_tokens = Vec::with_capacity(s.samples.len());
        for (sample, sample_token) in s.samples.iter().zip(samples) {
            let readings = sample.sweeps.iter().map(|&(i, r)| (i, r, false)).chain(
                sample
                    .key_frames
                    .iter()
                    .enumerate()
                    .map(|(i, &r)| (i, r, true)),
            );
            let mut keys = Vec::with_capacity(s.sensors.len());
            for (i, r, is_key) in readings {
                let sensor = &s.sensors[i];
                let n = count[i];
                count[i] += 1;
                let tok = data_token(i, n);
                let pose_token = token("ego_pose", &[si, i as u64, n as u64]);
                self.ego_pose.push(EgoPoseOut {
                    token: pose_token.clone(),
                    timestamp: r.timestamp,
                    rotation: r.ego_pose.rotation,
                    translation: r.ego_pose.translation,
                });
                let (width, height) = sensor.intrinsics.map_or((0, 0), |c| (c.width, c.height));
                self.sample_data.push(SampleDataOut {
                    token: tok.clone(),
                    sample_token: sample_token.clone(),
                    ego_pose_token: pose_token,
                    calibrated_sensor_token: calib[i].clone(),
                    timestamp: r.timestamp,
                    fileformat: sensor.modality.file_format(),
                    is_key_frame: is_key,
                    height,
                    width,
                    filename: reading_file(&s.log.logfile, sensor, r.timestamp, is_key),
                    prev: if n > 0 {
                        data_token(i, n - 1)
                    } else {
                        String::new()
                    },
                    next: if n + 1 < total[i] {
                        data_token(i, n + 1)
                    } else {
                        String::new()
                    },
                });
                if is_key {
                    keys.push(tok);
                }
            }
            key_tokens.push(keys);
        }
        key_tokens
    }

    /// The annotations, linked per object, their instances, and the categories not seen
    /// before.
    fn add_annotations(&mut self, si: u64, s: &SceneInput, samples: &[String]) {
        // Object → (category, annotation tokens in sample order), in order of appearance.
        let mut objects: Vec<(u64, &str, Vec<String>)> = Vec::new();
        let mut slot: HashMap<u64, usize> = HashMap::new();
        for (k, sample) in s.samples.iter().enumerate() {
            for a in &sample.annotations {
                let i = *slot.entry(a.object).or_insert_with(|| {
                    objects.push((a.object, &a.category, Vec::new()));
                    objects.len() - 1
                });
                objects[i]
                    .2
                    .push(token("sample_annotation", &[si, k as u64, a.object]));
            }
        }
        let mut position = vec![0usize; objects.len()];
        for (k, sample) in s.samples.iter().enumerate() {
            for a in &sample.annotations {
                let i = slot[&a.object];
                let n = position[i];
                position[i] += 1;
                let (prev, next) = neighbours(&objects[i].2, n);
                self.sample_annotation.push(SampleAnnotationOut {
                    token: objects[i].2[n].clone(),
                    sample_token: samples[k].clone(),
                    instance_token: token("instance", &[si, a.object]),
                    visibility_token: a.visibility.token(),
                    attribute_tokens: a
                        .attributes
                        .iter()
                        .map(|n| named_token("attribute", n))
                        .collect(),
                    translation: a.translation,
                    size: a.size,
                    rotation: a.rotation,
                    prev,
                    next,
                    num_lidar_pts: a.num_lidar_pts,
                    num_radar_pts: a.num_radar_pts,
                });
            }
        }
        for (object, category, anns) in objects {
            if !self.category.iter().any(|c| c.name == category) {
                self.category.push(CategoryOut {
                    token: named_token("category", category),
                    name: category.to_string(),
                    description: String::new(),
                });
            }
            self.instance.push(InstanceOut {
                token: token("instance", &[si, object]),
                category_token: named_token("category", category),
                nbr_annotations: anns.len(),
                first_annotation_token: anns.first().cloned().unwrap_or_default(),
                last_annotation_token: anns.last().cloned().unwrap_or_default(),
            });
        }
    }

    /// The 3D detections by sample (an entry for every sample) and the 2D detections by
    /// camera key-frame image (an entry for every image), each list cut to the highest-scoring
    /// [`MAX_BOXES_PER_SAMPLE`] (the devkit's limit, §2) or [`MAX_BOXES_PER_IMAGE`];
    /// `key_frames[k][i]` is the token of sensor `i`'s key frame in sample `k`.
    fn add_detections(&mut self, s: &SceneInput, samples: &[String], key_frames: &[Vec<String>]) {
        for ((sample, tok), keys) in s.samples.iter().zip(samples).zip(key_frames) {
            let scores: Vec<f64> = sample
                .detections
                .iter()
                .map(|d| d.detection_score)
                .collect();
            let kept = best(&scores, MAX_BOXES_PER_SAMPLE);
            self.dropped_3d += sample.detections.len() - kept.len();
            let boxes = kept
                .into_iter()
                .map(|i| {
                    let mut d = sample.detections[i].clone();
                    d.place.sample_token = tok.clone();
                    d
                })
                .collect();
            self.det3d.insert(tok.clone(), boxes);
            for (i, (sensor, image)) in s.sensors.iter().zip(keys).enumerate() {
                if sensor.modality != Modality::Camera {
                    continue;
                }
                let all = sample.images.get(i).map_or(&[][..], Vec::as_slice);
                let scores: Vec<f64> = all.iter().map(|b| b.score).collect();
                let kept = best(&scores, MAX_BOXES_PER_IMAGE);
                self.dropped_2d += all.len() - kept.len();
                let boxes = kept.into_iter().map(|k| all[k].clone()).collect();
                self.det2d.insert(image.clone(), boxes);
            }
        }
    }

    /// Writes every file; returns what was written.
    pub fn finish(self) -> Result<WriteSummary> {
        let dir = self.root.join(&self.version);
        mkdir(&dir)?;
        mkdir(&self.root.join("maps"))?;
        let map_token = token("map", &[0]);
        let map_file = format!("maps/{map_token}.png");
        write_map_png(&self.root.join(&map_file))?;
        let summary = self.summary();
        let attributes: Vec<AttributeOut> = ATTRIBUTES
            .iter()
            .map(|&name| AttributeOut {
                token: named_token("attribute", name),
                name,
                description: String::new(),
            })
            .collect();
        let visibility: Vec<VisibilityOut> = Visibility::ALL
            .iter()
            .map(|v| VisibilityOut {
                description: v.description(),
                token: v.token(),
                level: v.level(),
            })
            .collect();
        let map = [MapOut {
            category: "semantic_prior",
            token: map_token,
            filename: map_file,
            log_tokens: self.log.iter().map(|l| l.token.clone()).collect(),
        }];
        write_json(&dir.join(CategoryRecord::FILE), &self.category)?;
        write_json(&dir.join("attribute.json"), &attributes)?;
        write_json(&dir.join("visibility.json"), &visibility)?;
        write_json(&dir.join(InstanceRecord::FILE), &self.instance)?;
        write_json(&dir.join(SensorRecord::FILE), &self.sensor)?;
        write_json(
            &dir.join(CalibratedSensorRecord::FILE),
            &self.calibrated_sensor,
        )?;
        write_json(&dir.join(EgoPoseRecord::FILE), &self.ego_pose)?;
        write_json(&dir.join(LogRecord::FILE), &self.log)?;
        write_json(&dir.join(SceneRecord::FILE), &self.scene)?;
        write_json(&dir.join(SampleRecord::FILE), &self.sample)?;
        write_json(&dir.join(SampleDataRecord::FILE), &self.sample_data)?;
        write_json(
            &dir.join(SampleAnnotationRecord::FILE),
            &self.sample_annotation,
        )?;
        write_json(&dir.join("map.json"), &map)?;
        let names: Vec<&str> = self.scene.iter().map(|s| s.name.as_str()).collect();
        write_json(
            &dir.join("splits.json"),
            &BTreeMap::from([(self.custom_split.as_str(), names)]),
        )?;
        let det3d = Submission {
            meta: Meta {
                use_lidar: true,
                ..Meta::default()
            },
            results: self.det3d,
        };
        det3d.write(&self.root.join("det3d.json"))?;
        let mut meta = serde_json::Map::new();
        meta.insert(
            "detector".into(),
            "eagermot sim: the simulated camera detector".into(),
        );
        let det2d = Det2dFile {
            meta,
            results: self.det2d,
        };
        det2d.write(&self.root.join("det2d.json"))?;
        Ok(summary)
    }

    /// The counts of what [`NuScenesWriter::finish`] writes.
    fn summary(&self) -> WriteSummary {
        WriteSummary {
            scenes: self.scene.len(),
            samples: self.sample.len(),
            sample_data: self.sample_data.len(),
            annotations: self.sample_annotation.len(),
            annotations_with_points: self
                .sample_annotation
                .iter()
                .filter(|a| a.num_lidar_pts > 0)
                .count(),
            instances: self.instance.len(),
            boxes_3d: self.det3d.values().map(Vec::len).sum(),
            boxes_2d: self.det2d.values().map(Vec::len).sum(),
            dropped_3d: self.dropped_3d,
            dropped_2d: self.dropped_2d,
        }
    }
}

/// Checks what the records need: samples, one key frame per sensor in every sample, sweeps of
/// known sensors, sample times and per-sensor times strictly increasing, a camera's intrinsics, unique channels, one
/// annotation per object and sample, one category per object, known attributes.
fn check_scene(s: &SceneInput) -> Result<()> {
    let fail = |what: String| Err(Error::Usage(format!("scene {}: {what}", s.name)));
    if s.samples.is_empty() {
        return fail("has no sample".into());
    }
    for (i, sensor) in s.sensors.iter().enumerate() {
        if s.sensors[..i].iter().any(|o| o.channel == sensor.channel) {
            return fail(format!("sensor {} appears twice", sensor.channel));
        }
        if (sensor.modality == Modality::Camera) != sensor.intrinsics.is_some() {
            return fail(format!(
                "sensor {}: intrinsics are given for cameras and only for them",
                sensor.channel
            ));
        }
    }
    let mut last: Vec<Option<i64>> = vec![None; s.sensors.len()];
    let mut category: HashMap<u64, &str> = HashMap::new();
    for (k, sample) in s.samples.iter().enumerate() {
        if k > 0 && s.samples[k - 1].timestamp >= sample.timestamp {
            return fail(format!("sample {k} is not later than sample {}", k - 1));
        }
        if sample.key_frames.len() != s.sensors.len() {
            return fail(format!(
                "sample {k} has {} key frames for {} sensors",
                sample.key_frames.len(),
                s.sensors.len()
            ));
        }
        let readings = sample
            .sweeps
            .iter()
            .copied()
            .chain(sample.key_frames.iter().copied().enumerate());
        for (i, r) in readings {
            let Some(prev) = last.get_mut(i) else {
                return fail(format!(
                    "sample {k}: a sweep of sensor {i}, which is not one"
                ));
            };
            if prev.is_some_and(|p| p >= r.timestamp) {
                return fail(format!(
                    "sample {k}: sensor {} readings are not in time order",
                    s.sensors[i].channel
                ));
            }
            *prev = Some(r.timestamp);
        }
        let mut seen: Vec<u64> = Vec::with_capacity(sample.annotations.len());
        for a in &sample.annotations {
            if seen.contains(&a.object) {
                return fail(format!("sample {k}: object {} annotated twice", a.object));
            }
            seen.push(a.object);
            if *category.entry(a.object).or_insert(&a.category) != a.category {
                return fail(format!("object {} changes its category", a.object));
            }
            if let Some(n) = a.attributes.iter().find(|n| !ATTRIBUTES.contains(n)) {
                return fail(format!("object {}: unknown attribute {n:?}", a.object));
            }
        }
    }
    Ok(())
}

/// The positions of the `n` highest scores (all when there are at most `n`), in their
/// original order; ties keep the earlier.
fn best(scores: &[f64], n: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    if order.len() > n {
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
        order.truncate(n);
        order.sort_unstable();
    }
    order
}

/// The tokens before and after position `n` of a linked list (`""` at the ends).
fn neighbours(tokens: &[String], n: usize) -> (String, String) {
    let at = |i: Option<usize>| i.and_then(|i| tokens.get(i)).cloned().unwrap_or_default();
    (at(n.checked_sub(1)), at(n.checked_add(1)))
}

/// A reading's file name, as nuScenes names them:
/// `samples/<CHANNEL>/<logfile>__<CHANNEL>__<timestamp>.<ext>` (`sweeps/` for non-key frames).
fn reading_file(logfile: &str, sensor: &SensorInput, timestamp: i64, key_frame: bool) -> String {
    let folder = if key_frame { "samples" } else { "sweeps" };
    let ch = &sensor.channel;
    format!(
        "{folder}/{ch}/{logfile}__{ch}__{timestamp}.{}",
        sensor.modality.extension()
    )
}

/// The UTC date `YYYY-MM-DD` of a Unix time in µs (`log.date_captured`).
fn date_of(timestamp_us: i64) -> String {
    let days = timestamp_us.div_euclid(86_400_000_000);
    // Days since 1970-01-01 to the civil date (proleptic Gregorian), by 400-year eras.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

fn mkdir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

/// Writes the map mask: a small all-white 8-bit grayscale PNG.
fn write_map_png(path: &Path) -> Result<()> {
    let png_error = |e: png::EncodingError| match e {
        png::EncodingError::IoError(e) => Error::io(path, e),
        other => Error::io(path, std::io::Error::other(other)),
    };
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(file);
    let mut encoder = png::Encoder::new(&mut w, MAP_SIDE, MAP_SIDE);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let mut png = encoder.write_header().map_err(png_error)?;
    png.write_image_data(&[255u8; (MAP_SIDE * MAP_SIDE) as usize])
        .map_err(png_error)?;
    png.finish().map_err(png_error)?;
    w.flush().map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_32_hex_digits_and_differ_by_kind_and_index() {
        let a = token("sample", &[0, 1]);
        assert_eq!(a.len(), 32);
        assert!(a.bytes().all(|b| b.is_ascii_hexdigit()));
        assert_eq!(a, token("sample", &[0, 1]));
        assert_ne!(a, token("sample", &[1, 0]));
        assert_ne!(a, token("instance", &[0, 1]));
        assert_ne!(
            named_token("category", "vehicle.car"),
            named_token("category", "vehicle.truck")
        );
    }

    #[test]
    fn dates_and_visibility_bins() {
        assert_eq!(date_of(0), "1970-01-01");
        assert_eq!(date_of(1_533_081_600_000_000), "2018-08-01");
        assert_eq!(date_of(951_782_400_000_000), "2000-02-29");
        assert_eq!(date_of(-1), "1969-12-31");
        assert_eq!(Visibility::of_fraction(0.0), Visibility::V0To40);
        assert_eq!(Visibility::of_fraction(0.4), Visibility::V40To60);
        assert_eq!(Visibility::of_fraction(0.79), Visibility::V60To80);
        assert_eq!(Visibility::of_fraction(1.0), Visibility::V80To100);
    }

    #[test]
    fn the_best_boxes_keep_their_order() {
        assert_eq!(best(&[0.1, 0.9, 0.5, 0.9], 2), [1, 3]);
        assert_eq!(best(&[0.1, 0.9, 0.5], 3), [0, 1, 2]);
        assert_eq!(best(&[0.3, 0.3, 0.3], 2), [0, 1]);
    }

    #[test]
    fn links_have_empty_ends() {
        let t: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        assert_eq!(neighbours(&t, 0), (String::new(), "b".into()));
        assert_eq!(neighbours(&t, 2), ("b".into(), String::new()));
        assert_eq!(neighbours(&t[..1], 0), (String::new(), String::new()));
    }
}
