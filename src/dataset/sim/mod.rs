//! A deterministic simulator of a sensor rig in traffic, with ground truth (no networking).
//!
//! A scene is a platform (the ego; static for a roadside unit) and objects of several classes
//! with class-typical sizes and motion models ([`Motion`]). Each frame the LiDAR detector model
//! produces 3D boxes in the ego frame and every camera's 2D detector model produces image boxes
//! (see [`LidarModel`], [`CameraModel`]); the ground truth is every object's world box and its
//! projection into each camera. The same seed gives the same scene and the same detections, bit
//! for bit: all randomness comes from [`rng::Rng`] streams keyed by (seed, frame, sensor), so a
//! frame does not depend on how many frames are simulated after it.
//!
//! Frames: the world frame is the ego's pose at frame 0 (REP-103); the ground is the plane
//! `z = rig.ground_z`; objects move on it. 3D detections are in the ego frame, as the tracker
//! takes them ([`SimFrame::to_input`]).

pub mod config;
pub mod io;
pub mod nuscenes;
pub mod rng;

pub use config::{CameraModel, EgoConfig, GroupConfig, LidarModel, Motion, SimClass, SimConfig};
pub use io::{Dataset, DatasetWriter, read_dataset};

use crate::error::Result;
use crate::tracking::config::TrackerConfig;
use crate::tracking::detection::{Detection2D, Detection3D};
use crate::tracking::geometry::{Box2D, Box3D, Camera, wrap_angle};
use crate::tracking::rig::Rig;
use crate::tracking::tracker::FrameInput;
use nalgebra::Matrix4;
use rng::Rng;
use std::f64::consts::PI;
use std::path::Path;

/// A simulated 3D detection (ego frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimDet3D {
    pub class: SimClass,
    pub score: f64,
    pub bbox: Box3D,
    /// The detector's velocity estimate over the ground, ego axes, m/s (written only in the
    /// nuScenes layout: KITTI's format has no velocity).
    pub velocity: [f64; 2],
}

/// A simulated 2D detection in one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimDet2D {
    pub class: SimClass,
    pub score: f64,
    pub bbox: Box2D,
}

/// One object's ground truth in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GtObject {
    pub id: u64,
    pub class: SimClass,
    /// World frame.
    pub world: Box3D,
    /// Its projection into each camera of the rig (`None`: not in the image).
    pub boxes2d: Vec<Option<Box2D>>,
    /// The fraction of its bird's-eye-view angular extent hidden by nearer objects, seen from
    /// the LiDAR (see [`occlusion`]); the LiDAR model uses it, the evaluation too.
    pub occluded: f64,
    /// The same seen from each camera of the rig (cameras sit elsewhere than the LiDAR, often
    /// lower); the camera models use it.
    pub occluded_cam: Vec<f64>,
}

impl GtObject {
    /// The occluded fraction seen from camera `c` (the LiDAR's for a camera the rig lacks).
    pub fn occluded_in(&self, c: usize) -> f64 {
        self.occluded_cam.get(c).copied().unwrap_or(self.occluded)
    }
}

/// One simulated frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SimFrame {
    pub index: usize,
    /// Capture time, seconds.
    pub time: f64,
    /// Ego → world.
    pub ego_pose: Matrix4<f64>,
    /// LiDAR detections, ego frame.
    pub dets3d: Vec<SimDet3D>,
    /// `dets2d[c]`: the detections of camera `c` of the rig.
    pub dets2d: Vec<Vec<SimDet2D>>,
    pub gt: Vec<GtObject>,
}

impl SimFrame {
    /// The tracker's input: classes mapped with [`SimClass::tracker_class`] (a truck becomes a
    /// car when the tracker has no truck class; detections of other unknown classes dropped).
    pub fn to_input(&self, cfg: &TrackerConfig) -> FrameInput {
        FrameInput {
            time: self.time,
            ego_pose: Some(self.ego_pose),
            dets3d: self
                .dets3d
                .iter()
                .filter_map(|d| {
                    Some(Detection3D {
                        bbox: d.bbox,
                        class: d.class.tracker_class(cfg)?,
                        score: d.score,
                        velocity: None,
                    })
                })
                .collect(),
            dets2d: self
                .dets2d
                .iter()
                .map(|v| {
                    v.iter()
                        .filter_map(|d| {
                            Some(Detection2D::new(
                                d.bbox,
                                d.class.tracker_class(cfg)?,
                                d.score,
                            ))
                        })
                        .collect()
                })
                .collect(),
            remote: Vec::new(),
        }
    }

    /// World → this frame's ego frame.
    pub fn ego_from_world(&self) -> Matrix4<f64> {
        self.ego_pose
            .try_inverse()
            .unwrap_or_else(Matrix4::identity)
    }

    /// The ground-truth box of an object in this frame's ego frame (for many objects, transform
    /// with [`SimFrame::ego_from_world`] once).
    pub fn gt_ego(&self, g: &GtObject) -> Box3D {
        g.world.transformed(&self.ego_from_world())
    }
}

/// One object of a scene, in its state at time 0 (world frame, on the ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimObject {
    pub id: u64,
    pub class: SimClass,
    /// (l, w, h), metres.
    pub size: [f64; 3],
    /// Position on the ground, heading, speed (m/s).
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub speed: f64,
    pub motion: Motion,
    /// rad/s, for [`Motion::Turning`].
    pub yaw_rate: f64,
    /// When a [`Motion::Stopping`] object starts braking, s, and how hard, m/s².
    pub stop_time: f64,
    pub decel: f64,
    /// The group's re-entry range ([`crate::dataset::sim::config::GroupConfig::wrap`]), if any.
    pub wrap: Option<[f64; 2]>,
}

impl SimObject {
    /// Advances the state from time `t` by `dt`.
    fn step(&mut self, t: f64, dt: f64) {
        match self.motion {
            Motion::Static => return,
            Motion::Stopping if t >= self.stop_time => {
                self.speed = (self.speed - self.decel * dt).max(0.0);
            }
            _ => {}
        }
        let w = if self.motion == Motion::Turning {
            self.yaw_rate
        } else {
            0.0
        };
        let (x, y, yaw) = arc(self.x, self.y, self.yaw, self.speed, w, dt);
        self.x = x;
        self.y = y;
        self.yaw = wrap_angle(yaw);
    }

    /// The object's box in the world frame, standing on the ground plane `z = ground_z`.
    pub fn world_box(&self, ground_z: f64) -> Box3D {
        Box3D::new(
            [self.x, self.y, ground_z + self.size[2] / 2.0],
            self.size,
            self.yaw,
        )
    }
}

/// Motion at constant speed `v` and yaw rate `w` for `dt` (exact circular arc).
fn arc(x: f64, y: f64, yaw: f64, v: f64, w: f64, dt: f64) -> (f64, f64, f64) {
    if w.abs() < 1e-9 {
        (x + v * dt * yaw.cos(), y + v * dt * yaw.sin(), yaw)
    } else {
        let y2 = yaw + w * dt;
        (
            x + v / w * (y2.sin() - yaw.sin()),
            y - v / w * (y2.cos() - yaw.cos()),
            y2,
        )
    }
}

/// A scene with its sensor models, ready to produce frames.
#[derive(Debug, Clone)]
pub struct Sim {
    pub config: SimConfig,
    pub rig: Rig,
    pub seed: u64,
    /// The objects at time 0.
    pub objects: Vec<SimObject>,
    cameras: Vec<Camera>,
}

impl Sim {
    /// The simulator of a preset or scene file ([`SimConfig::load`]) on its rig
    /// ([`SimConfig::rig`]: `rig_file`, or the one the scene names).
    pub fn from_preset(preset: &str, rig_file: Option<&Path>, seed: u64) -> Result<Self> {
        let config = SimConfig::load(preset)?;
        let rig = config.rig(rig_file)?;
        Ok(Self::new(config, rig, seed))
    }

    /// The first `frames` frames as a dataset (what `eagermot sim` writes, in memory).
    pub fn dataset(&self, frames: usize) -> Dataset {
        Dataset {
            rig: self.rig.clone(),
            config: Some(self.config.clone()),
            frames: self.frames(frames).collect(),
        }
    }

    /// Spawns the configured groups with the seed.
    pub fn new(config: SimConfig, rig: Rig, seed: u64) -> Self {
        let mut rng = Rng::stream(seed, u64::MAX, 0);
        let mut objects = Vec::new();
        for g in &config.groups {
            for _ in 0..g.count {
                let base = g.size.unwrap_or(g.class.typical_size());
                let j = g.size_jitter;
                let size = base.map(|s| s * (1.0 + rng.range([-j, j])));
                let mut yaw = rng.range(g.heading_deg).to_radians();
                if g.motion == Motion::Crossing {
                    yaw += if rng.chance(0.5) { PI / 2.0 } else { -PI / 2.0 };
                } else if g.both_directions && rng.chance(0.5) {
                    yaw += PI;
                }
                let yaw_rate = rng.range(g.yaw_rate) * if rng.chance(0.5) { 1.0 } else { -1.0 };
                objects.push(SimObject {
                    id: objects.len() as u64 + 1,
                    class: g.class,
                    size,
                    x: rng.range(g.x),
                    y: rng.range(g.y),
                    yaw: wrap_angle(yaw),
                    speed: rng.range(g.speed),
                    motion: g.motion,
                    yaw_rate,
                    stop_time: rng.range(g.stop_time),
                    decel: g.decel,
                    wrap: g.wrap,
                });
            }
        }
        Self::from_objects(config, rig, seed, objects)
    }

    /// A scene of hand-placed objects (the configured groups are ignored).
    pub fn from_objects(config: SimConfig, rig: Rig, seed: u64, objects: Vec<SimObject>) -> Self {
        let cameras = rig.cameras();
        Self {
            config,
            rig,
            seed,
            objects,
            cameras,
        }
    }

    /// The scene's roadside unit (`[roadside]`), if it has one: the same objects seen by the
    /// unit's rig from its static position, with its own random streams (seed + 1 000 003).
    /// Objects stand on each rig's ground, so its world frame is this one shifted by the two
    /// grounds' heights ([`Sim::world_from_roadside`]).
    pub fn roadside(&self) -> Result<Option<Sim>> {
        let Some(r) = &self.config.roadside else {
            return Ok(None);
        };
        let rig = crate::tracking::rig::Rig::named(&r.rig)?;
        let mut config = self.config.clone();
        config.roadside = None;
        config.rig = Some(r.rig.clone());
        config.ego = EgoConfig {
            speed: 0.0,
            yaw_rate: 0.0,
            start: r.start,
        };
        let seed = self.seed.wrapping_add(1_000_003);
        Ok(Some(Sim::from_objects(
            config,
            rig,
            seed,
            self.objects.clone(),
        )))
    }

    /// The world of `other` (a platform of the same scene, e.g. [`Sim::roadside`]) → this
    /// one's: the shift between the two rigs' grounds.
    pub fn world_from_roadside(&self, other: &Sim) -> Matrix4<f64> {
        let dz = self.rig.ground_z - other.rig.ground_z;
        Matrix4::new_translation(&nalgebra::Vector3::new(0.0, 0.0, dz))
    }

    /// The rig's cameras (the tracker's camera indices).
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// The first `n` frames.
    pub fn frames(&self, n: usize) -> Frames<'_> {
        Frames {
            sim: self,
            objects: self.objects.clone(),
            next: 0,
            n,
            next_id: self.objects.iter().map(|o| o.id).max().unwrap_or(0) + 1,
        }
    }

    /// The ego pose at time `t`: the platform starts at its `start` (default: the origin).
    pub fn ego_pose(&self, t: f64) -> Matrix4<f64> {
        let [x0, y0, yaw0] = self.config.ego.start;
        let (x, y, yaw) = arc(
            x0,
            y0,
            yaw0.to_radians(),
            self.config.ego.speed,
            self.config.ego.yaw_rate,
            t,
        );
        let (s, c) = yaw.sin_cos();
        #[rustfmt::skip]
        let m = Matrix4::new(
            c, -s, 0.0, x,
            s, c, 0.0, y,
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
        );
        m
    }

    /// Simulates frame `index` from the objects' states at its time.
    fn make_frame(&self, index: usize, objects: &[SimObject]) -> SimFrame {
        let time = index as f64 * self.config.frame_period;
        let ego_pose = self.ego_pose(time);
        let ego_from_world = ego_pose.try_inverse().unwrap_or_else(Matrix4::identity);
        let ground_z = self.rig.ground_z;
        let world: Vec<Box3D> = objects.iter().map(|o| o.world_box(ground_z)).collect();
        let ego: Vec<Box3D> = world
            .iter()
            .map(|b| b.transformed(&ego_from_world))
            .collect();
        let lidar_t = self.rig.lidar.pose.translation;
        // Occlusion seen from each sensor position, computed once per distinct position; the
        // LiDAR's is `eyes[0]`, `occ_cam[c]` indexes camera c's.
        let mut eyes: Vec<([f64; 3], Vec<f64>)> = vec![(lidar_t, occlusion(&ego, lidar_t))];
        let occ_cam: Vec<usize> = self
            .rig
            .cameras
            .iter()
            .map(|spec| {
                let eye = spec.pose.translation;
                eyes.iter().position(|(e, _)| *e == eye).unwrap_or_else(|| {
                    eyes.push((eye, occlusion(&ego, eye)));
                    eyes.len() - 1
                })
            })
            .collect();
        let occ = &eyes[0].1;
        let gt: Vec<GtObject> = objects
            .iter()
            .zip(&world)
            .zip(&ego)
            .zip(occ)
            .enumerate()
            .map(|(i, (((o, w), e), &occluded))| {
                let boxes2d: Vec<Option<Box2D>> =
                    self.cameras.iter().map(|c| c.project_box(e)).collect();
                // Out of a camera's image its occlusion does not matter: the LiDAR's (which
                // is what a dataset folder gives back for it).
                let occluded_cam = occ_cam
                    .iter()
                    .zip(&boxes2d)
                    .map(|(&k, b)| if b.is_some() { eyes[k].1[i] } else { occluded })
                    .collect();
                GtObject {
                    id: o.id,
                    class: o.class,
                    world: *w,
                    boxes2d,
                    occluded,
                    occluded_cam,
                }
            })
            .collect();
        let classes = self.fp_classes();
        let seed = self.seed;
        let dets3d = lidar_detections(
            &self.config.lidar,
            [
                &mut Rng::stream(seed, index as u64, 0),
                &mut Rng::stream(seed, index as u64, VELOCITY_STREAM),
            ],
            objects,
            &ego,
            occ,
            lidar_t,
            ground_z,
            &classes,
        );
        let dets2d = self
            .cameras
            .iter()
            .enumerate()
            .map(|(c, cam)| {
                camera_detections(
                    &self.config.camera,
                    &mut Rng::stream(seed, index as u64, 1 + c as u64),
                    cam,
                    self.rig.cameras[c].pose.translation,
                    objects,
                    &ego,
                    &gt,
                    c,
                    &eyes[occ_cam[c]].1,
                    &classes,
                )
            })
            .collect();
        SimFrame {
            index,
            time,
            ego_pose,
            dets3d,
            dets2d,
            gt,
        }
    }

    /// Classes of the false positives: those of the scene (car when it has none).
    fn fp_classes(&self) -> Vec<SimClass> {
        let mut v: Vec<SimClass> = self.objects.iter().map(|o| o.class).collect();
        v.sort();
        v.dedup();
        if v.is_empty() {
            v.push(SimClass::Car);
        }
        v
    }
}

/// The frames of a [`Sim`], in order.
pub struct Frames<'a> {
    sim: &'a Sim,
    objects: Vec<SimObject>,
    next: usize,
    n: usize,
    /// The id of the next object that re-enters ([`SimObject::wrap`]).
    next_id: u64,
}

impl Frames<'_> {
    /// Objects made so far: the scene's and every re-entry ([`SimObject::wrap`]) since.
    pub fn objects_made(&self) -> u64 {
        self.next_id - 1
    }
}

impl Iterator for Frames<'_> {
    type Item = SimFrame;

    fn next(&mut self) -> Option<SimFrame> {
        if self.next >= self.n {
            return None;
        }
        let f = self.sim.make_frame(self.next, &self.objects);
        let dt = self.sim.config.frame_period;
        let t = self.next as f64 * dt;
        let ego_x = self.sim.ego_pose(t + dt)[(0, 3)];
        for o in &mut self.objects {
            o.step(t, dt);
            if let Some([lo, hi]) = o.wrap {
                let rel = o.x - ego_x;
                let shift = if rel < lo {
                    hi - lo
                } else if rel > hi {
                    lo - hi
                } else {
                    continue;
                };
                o.x += shift;
                o.id = self.next_id;
                self.next_id += 1;
            }
        }
        self.next += 1;
        Some(f)
    }
}

/// Angular bins of the occlusion test (0.1°).
const OCC_BINS: usize = 3600;

/// Each box's occluded fraction seen from `eye` (a point in the boxes' frame, z up): boxes are
/// visited nearest first; in every 0.1° bearing bin a nearer box casts a shadow, the line from
/// the eye over its top edge (at its nearest corner), and a farther box is hidden in that bin
/// below the highest shadow. The fraction is the hidden share of the box's height, averaged
/// over its bins: a truck hides a car behind it, a car hides a pedestrian's legs, not a sensor
/// mounted above it the far truck behind.
pub fn occlusion(boxes: &[Box3D], eye: [f64; 3]) -> Vec<f64> {
    let near = |b: &Box3D| {
        b.bev_corners()
            .iter()
            .map(|p| (p[0] - eye[0]).hypot(p[1] - eye[1]))
            .fold(f64::INFINITY, f64::min)
            .max(0.1)
    };
    let mut order: Vec<(f64, usize)> = boxes
        .iter()
        .enumerate()
        .map(|(i, b)| {
            (
                ((b.center[0] - eye[0]).powi(2) + (b.center[1] - eye[1]).powi(2)),
                i,
            )
        })
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // Per bin: the highest shadow slope (height above the eye per metre) cast so far.
    let mut shadow = vec![f64::NEG_INFINITY; OCC_BINS];
    let mut out = vec![0.0; boxes.len()];
    let bin_width = 2.0 * PI / OCC_BINS as f64;
    for (_, i) in order {
        let b = &boxes[i];
        let c = (b.center[1] - eye[1]).atan2(b.center[0] - eye[0]);
        let (mut lo, mut hi) = (0.0f64, 0.0f64);
        for p in b.bev_corners() {
            let a = wrap_angle((p[1] - eye[1]).atan2(p[0] - eye[0]) - c);
            lo = lo.min(a);
            hi = hi.max(a);
        }
        let (lo, hi) = (c + lo.max(-PI / 2.0), c + hi.min(PI / 2.0));
        let first = (lo / bin_width).floor() as i64;
        let last = ((hi / bin_width).ceil() as i64).max(first + 1);
        let r = near(b);
        let h = b.size[2].max(1e-6);
        let (bottom, top) = (
            b.center[2] - h / 2.0 - eye[2],
            b.center[2] + h / 2.0 - eye[2],
        );
        let slope = top / r;
        let (mut n, mut hidden) = (0usize, 0.0f64);
        for k in first..last {
            let idx = k.rem_euclid(OCC_BINS as i64) as usize;
            n += 1;
            let line = shadow[idx] * r;
            hidden += ((line.min(top) - bottom) / h).clamp(0.0, 1.0);
            shadow[idx] = shadow[idx].max(slope);
        }
        out[i] = hidden / n.max(1) as f64;
    }
    out
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t.clamp(0.0, 1.0)
}

fn clamp_score(s: f64) -> f64 {
    s.clamp(0.01, 1.0)
}

/// Detection probability at relative range `t` (0..1) and occluded fraction `occ`.
fn p_detect(p_near: f64, p_far: f64, t: f64, occ: f64, max_occ: f64) -> f64 {
    if occ > max_occ {
        0.0
    } else {
        lerp(p_near, p_far, t) * (1.0 - occ)
    }
}

/// The random stream of the detections' velocity noise (apart from the LiDAR's stream 0 and
/// the cameras' 1, 2, ...: adding velocities left every other number as it was).
const VELOCITY_STREAM: u64 = 1 << 32;

/// The LiDAR detector model of one frame (see [`LidarModel`]): `rng` draws the boxes,
/// `vel_rng` their velocities' noise.
#[allow(clippy::too_many_arguments)]
fn lidar_detections(
    m: &LidarModel,
    [rng, vel_rng]: [&mut Rng; 2],
    objects: &[SimObject],
    ego: &[Box3D],
    occ: &[f64],
    eye: [f64; 3],
    ground_z: f64,
    fp_classes: &[SimClass],
) -> Vec<SimDet3D> {
    let mut out = Vec::new();
    for (k, (o, b)) in objects.iter().zip(ego).enumerate() {
        let r = ((b.center[0] - eye[0]).powi(2) + (b.center[1] - eye[1]).powi(2)).sqrt();
        if r > m.range {
            continue;
        }
        let t = r / m.range;
        if !rng.chance(p_detect(m.p_near, m.p_far, t, occ[k], m.max_occlusion)) {
            continue;
        }
        let sigma = m.pos_sigma * (1.0 + t);
        let center = [
            b.center[0] + rng.gauss(sigma),
            b.center[1] + rng.gauss(sigma),
            b.center[2] + rng.gauss(sigma / 2.0),
        ];
        let size = b
            .size
            .map(|s| (s * (1.0 + rng.gauss(m.size_sigma))).max(0.1));
        let mut yaw = b.yaw + rng.gauss(m.yaw_sigma);
        if rng.chance(m.flip_prob) {
            yaw += PI;
        }
        let score = lerp(m.score_near, m.score_far, t) * (1.0 - 0.3 * occ[k]);
        let vs = m.velocity_sigma * (1.0 + t);
        out.push(SimDet3D {
            class: o.class,
            score: clamp_score(score + rng.gauss(m.score_sigma)),
            bbox: Box3D::new(center, size, wrap_angle(yaw)),
            velocity: [
                o.speed * b.yaw.cos() + vel_rng.gauss(vs),
                o.speed * b.yaw.sin() + vel_rng.gauss(vs),
            ],
        });
    }
    for _ in 0..rng.poisson(m.false_positives) {
        let class = fp_classes[rng.below(fp_classes.len())];
        let r = m.range * rng.uniform().sqrt();
        let a = rng.range([-PI, PI]);
        let size = class.typical_size().map(|s| s * rng.range([0.8, 1.2]));
        out.push(SimDet3D {
            class,
            score: clamp_score(m.score_fp + rng.gauss(m.score_sigma)),
            bbox: Box3D::new(
                [
                    eye[0] + r * a.cos(),
                    eye[1] + r * a.sin(),
                    ground_z + size[2] / 2.0,
                ],
                size,
                rng.range([-PI, PI]),
            ),
            velocity: [
                vel_rng.gauss(m.velocity_sigma),
                vel_rng.gauss(m.velocity_sigma),
            ],
        });
    }
    out
}

/// One camera's 2D detector model of one frame (see [`CameraModel`]).
#[allow(clippy::too_many_arguments)]
fn camera_detections(
    m: &CameraModel,
    rng: &mut Rng,
    cam: &Camera,
    cam_pos: [f64; 3],
    objects: &[SimObject],
    ego: &[Box3D],
    gt: &[GtObject],
    c: usize,
    occ: &[f64],
    fp_classes: &[SimClass],
) -> Vec<SimDet2D> {
    let mut out = Vec::new();
    let clip = |b: Box2D| {
        let b = Box2D::new(
            b.x1.max(0.0),
            b.y1.max(0.0),
            b.x2.min(cam.width),
            b.y2.min(cam.height),
        );
        (b.x2 > b.x1 && b.y2 > b.y1).then_some(b)
    };
    for (k, (o, b)) in objects.iter().zip(ego).enumerate() {
        let Some(g) = gt[k].boxes2d.get(c).copied().flatten() else {
            continue;
        };
        let r = (0..3)
            .map(|i| (b.center[i] - cam_pos[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        if r > m.range || g.height() < m.min_height_px {
            continue;
        }
        let t = r / m.range;
        if !rng.chance(p_detect(m.p_near, m.p_far, t, occ[k], m.max_occlusion)) {
            continue;
        }
        let (sx, sy) = (m.box_sigma * g.width(), m.box_sigma * g.height());
        let (x1, x2) = (g.x1 + rng.gauss(sx), g.x2 + rng.gauss(sx));
        let (y1, y2) = (g.y1 + rng.gauss(sy), g.y2 + rng.gauss(sy));
        let score = lerp(m.score_near, m.score_far, t) * (1.0 - 0.3 * occ[k]);
        let score = clamp_score(score + rng.gauss(m.score_sigma));
        if let Some(bbox) = clip(Box2D::new(x1.min(x2), y1.min(y2), x1.max(x2), y1.max(y2))) {
            out.push(SimDet2D {
                class: o.class,
                score,
                bbox,
            });
        }
    }
    for _ in 0..rng.poisson(m.false_positives) {
        let class = fp_classes[rng.below(fp_classes.len())];
        let w = rng.range([15.0, 250.0]);
        let h = w * match class {
            SimClass::Pedestrian => 2.5,
            SimClass::Cyclist => 1.5,
            SimClass::Car => 0.7,
            SimClass::Truck => 0.9,
        };
        let x = rng.range([0.0, cam.width]);
        let y = rng.range([0.0, cam.height]);
        let score = clamp_score(m.score_fp + rng.gauss(m.score_sigma));
        if let Some(bbox) = clip(Box2D::new(
            x - w / 2.0,
            y - h / 2.0,
            x + w / 2.0,
            y + h / 2.0,
        )) {
            out.push(SimDet2D { class, score, bbox });
        }
    }
    out
}

/// Counts of a simulated run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimSummary {
    pub frames: usize,
    pub objects: usize,
    /// Ground-truth boxes within the LiDAR range, summed over frames.
    pub gt_in_lidar_range: usize,
    pub dets3d: usize,
    /// (camera name, ground-truth boxes in its image, detections), summed over frames.
    pub cameras: Vec<(String, usize, usize)>,
}

impl SimSummary {
    pub fn new(rig: &Rig, objects: usize) -> Self {
        Self {
            objects,
            cameras: rig.cameras.iter().map(|c| (c.name.clone(), 0, 0)).collect(),
            ..Self::default()
        }
    }

    /// Adds one frame; `lidar_range` in metres from the ego origin.
    pub fn add(&mut self, f: &SimFrame, lidar_range: f64) {
        self.frames += 1;
        self.dets3d += f.dets3d.len();
        let ego_from_world = f.ego_from_world();
        self.gt_in_lidar_range +=
            f.gt.iter()
                .filter(|g| {
                    let e = g.world.transformed(&ego_from_world);
                    e.center[0].hypot(e.center[1]) <= lidar_range
                })
                .count();
        for (c, slot) in self.cameras.iter_mut().enumerate() {
            slot.1 +=
                f.gt.iter()
                    .filter(|g| g.boxes2d.get(c).copied().flatten().is_some())
                    .count();
            slot.2 += f.dets2d.get(c).map_or(0, Vec::len);
        }
    }
}

impl std::fmt::Display for SimSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{} frames, {} objects", self.frames, self.objects)?;
        writeln!(
            f,
            "lidar: {} detections, {} ground-truth boxes within range",
            self.dets3d, self.gt_in_lidar_range
        )?;
        for (name, gt, det) in &self.cameras {
            writeln!(
                f,
                "{name}: {det} detections, {gt} ground-truth boxes in the image (any range)"
            )?;
        }
        Ok(())
    }
}
