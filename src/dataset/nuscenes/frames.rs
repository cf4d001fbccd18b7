//! A nuScenes scene with detections, as the tracker takes it: the detection submission's 3D
//! boxes (global frame) moved into each sample's ego frame, the 2D boxes of `det2d.json` per
//! camera, the cameras from the scene's calibration, and the tracker's output back in the
//! global frame as tracking-submission boxes.
//!
//! The tracker's ego frame is nuScenes' ego frame (x forward, y left, z up, on the road) at
//! the sample's key-frame LIDAR_TOP sweep, and its world frame the global frame. A camera is
//! placed by its calibrated_sensor of the scene's first sample (calibration is constant within
//! a scene); its image's own ego pose (cameras fire up to some tens of ms away from the lidar)
//! is not used: a 2D box is compared with the 3D boxes of the lidar's time.

use super::NuClass;
use super::det2d::{Det2dFile, ImageBox};
use super::reader::{CameraChannel, NuCamera, NuSample, NuScene, Pose};
use super::submission::{BoxPlace, DetectionBox, Submission, TrackingBox};
use crate::dataset::Scene;
use crate::tracking::calibration::calibrate_own;
use crate::tracking::config::TrackerConfig;
use crate::tracking::detection::{Detection2D, Detection3D};
use crate::tracking::geometry::{Box2D, Box3D, Camera, yaw_of_rotation};
use crate::tracking::tracker::{FrameInput, OutputTrack, TrackReport, TrackSource};
use nalgebra::{Isometry3, Matrix3x4, Point3, UnitQuaternion};
use std::borrow::Cow;

/// What the detection files gave that the scenes could not use, counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Unused {
    /// Samples of the scenes without an entry in the 3D file (tracked with no 3D boxes).
    pub samples_without_3d: usize,
    /// 3D boxes of a detection-only class (barrier, traffic cone, construction vehicle).
    pub boxes_3d_other_class: usize,
    /// 2D boxes of a category the tracking classes do not include.
    pub boxes_2d_other_class: usize,
    /// 2D boxes of an image that is not a key-frame camera image of the scenes.
    pub boxes_2d_unknown_image: usize,
}

/// One detected 3D box of a sample, in its ego frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box3DDet {
    class: NuClass,
    bbox: Box3D,
    score: f64,
    /// Ego axes, m/s; `None` where the submission gives none (or NaN).
    velocity: Option<[f64; 2]>,
}

/// One detected 2D box of a sample's camera.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box2DDet {
    class: NuClass,
    bbox: Box2D,
    score: f64,
}

/// A scene ready to track.
#[derive(Debug, Clone)]
pub struct NuTrackScene<'a> {
    scene: &'a NuScene,
    cameras: Vec<Camera>,
    dets3d: Vec<Vec<Box3DDet>>,
    /// `dets2d[frame][camera]`.
    dets2d: Vec<Vec<Vec<Box2DDet>>>,
}

impl<'a> NuTrackScene<'a> {
    /// The scene with its detections (`det2d` `None`: no 2D input); what could not be used
    /// is added to `unused`.
    pub fn new(
        scene: &'a NuScene,
        det3d: &Submission<DetectionBox>,
        det2d: Option<&Det2dFile>,
        unused: &mut Unused,
    ) -> Self {
        let first = scene.samples.first();
        let channels: Vec<CameraChannel> = first
            .map(|s| s.cameras.iter().map(|c| c.channel).collect())
            .unwrap_or_default();
        let cameras = first
            .map(|s| s.cameras.iter().map(camera).collect())
            .unwrap_or_default();
        let dets3d = scene
            .samples
            .iter()
            .map(|s| sample_dets3d(s, det3d, unused))
            .collect();
        let dets2d = scene
            .samples
            .iter()
            .map(|s| sample_dets2d(s, &channels, det2d, unused))
            .collect();
        Self {
            scene,
            cameras,
            dets3d,
            dets2d,
        }
    }

    /// The tracker's reports as tracking-submission boxes: sample token → boxes in the global
    /// frame (every sample present, an empty list where nothing was reported). A track id is
    /// its decimal number, unique in the scene across classes as the devkit requires.
    pub fn results(
        &self,
        frames: &[Vec<TrackReport>],
        class_names: &[String],
    ) -> Vec<(String, Vec<TrackingBox>)> {
        self.boxes_per_sample(|k| {
            frames
                .get(k)
                .map_or(&[][..], Vec::as_slice)
                .iter()
                .filter_map(|t| {
                    let name = t.class.of(class_names)?;
                    Some(Reported {
                        id: t.id,
                        class: name,
                        ego: t.ego,
                        score: t.score,
                        velocity: [t.velocity[0], t.velocity[1]],
                        source: t.source,
                    })
                })
                .collect()
        })
    }

    /// The same from tracks as a remote consumer received them ([`OutputTrack`]: frame =
    /// the sample's position in the scene). Received tracks carry no velocity: it is written
    /// as 0 (the tracking metrics do not use it).
    pub fn received_results<'t>(
        &self,
        tracks: impl IntoIterator<Item = OutputTrack<'t>>,
    ) -> Vec<(String, Vec<TrackingBox>)> {
        let mut per_frame: Vec<Vec<Reported>> = vec![Vec::new(); self.scene.samples.len()];
        for t in tracks {
            if let Some(f) = per_frame.get_mut(t.frame as usize) {
                f.push(Reported {
                    id: t.id,
                    class: t.class,
                    ego: t.ego,
                    score: t.score,
                    velocity: [0.0, 0.0],
                    source: t.source,
                });
            }
        }
        self.boxes_per_sample(|k| std::mem::take(&mut per_frame[k]))
    }

    /// Every sample's reported tracks (`reported(k)` for sample `k`) as submission boxes.
    fn boxes_per_sample<'n>(
        &self,
        mut reported: impl FnMut(usize) -> Vec<Reported<'n>>,
    ) -> Vec<(String, Vec<TrackingBox>)> {
        self.scene
            .samples
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let ego = s.lidar.ego_pose.isometry();
                let out = reported(k)
                    .iter()
                    .filter_map(|t| tracking_box(s, &ego, t))
                    .collect();
                (s.token.clone(), out)
            })
            .collect()
    }
}

/// A reported track at one sample, whatever reported it.
#[derive(Debug, Clone, Copy)]
struct Reported<'n> {
    id: u64,
    class: &'n str,
    /// In the sample's ego frame.
    ego: Box3D,
    score: f64,
    /// vx, vy in the global frame, m/s.
    velocity: [f64; 2],
    source: TrackSource,
}

impl Scene for NuTrackScene<'_> {
    fn name(&self) -> &str {
        &self.scene.name
    }

    fn cameras(&self) -> Vec<Camera> {
        self.cameras.clone()
    }

    fn inputs(&self, cfg: &TrackerConfig) -> Cow<'_, [FrameInput]> {
        let t0 = self.scene.samples.first().map_or(0, |s| s.timestamp);
        let mut frames: Vec<FrameInput> = self
            .scene
            .samples
            .iter()
            .zip(self.dets3d.iter().zip(&self.dets2d))
            .map(|(s, (d3, d2))| frame_input(s, t0, d3, d2, cfg))
            .collect();
        // Fitted on the scene's own detections (docs/algorithm.md §0.1).
        calibrate_own(&mut frames, cfg);
        Cow::Owned(frames)
    }
}

/// A sample's frame with `cfg`'s class indices (classes the configuration lacks dropped).
fn frame_input(
    s: &NuSample,
    t0: i64,
    d3: &[Box3DDet],
    d2: &[Vec<Box2DDet>],
    cfg: &TrackerConfig,
) -> FrameInput {
    FrameInput {
        time: (s.timestamp - t0) as f64 * 1e-6,
        ego_pose: Some(s.lidar.ego_pose.isometry().to_homogeneous()),
        dets3d: d3
            .iter()
            .filter_map(|d| {
                Some(Detection3D {
                    bbox: d.bbox,
                    class: cfg.class_id(d.class.name())?,
                    score: d.score,
                    velocity: d.velocity,
                })
            })
            .collect(),
        dets2d: d2
            .iter()
            .map(|cam| {
                cam.iter()
                    .filter_map(|d| {
                        Some(Detection2D::new(
                            d.bbox,
                            cfg.class_id(d.class.name())?,
                            d.score,
                        ))
                    })
                    .collect()
            })
            .collect(),
        remote: Vec::new(),
    }
}

/// A camera of the tracker from a key-frame image's calibration.
fn camera(c: &NuCamera) -> Camera {
    let k = c.intrinsic;
    let projection = Matrix3x4::new(
        k[0][0], k[0][1], k[0][2], 0.0, //
        k[1][0], k[1][1], k[1][2], 0.0, //
        k[2][0], k[2][1], k[2][2], 0.0,
    );
    let cam_from_ego = c.extrinsic.isometry().inverse().to_homogeneous();
    Camera::new(
        c.channel.name(),
        projection,
        cam_from_ego,
        f64::from(c.width),
        f64::from(c.height),
    )
}

/// The sample's 3D detections in its ego frame.
fn sample_dets3d(
    s: &NuSample,
    det3d: &Submission<DetectionBox>,
    unused: &mut Unused,
) -> Vec<Box3DDet> {
    let Some(boxes) = det3d.results.get(&s.token) else {
        unused.samples_without_3d += 1;
        return Vec::new();
    };
    let ego_from_global = s.lidar.ego_pose.isometry().inverse();
    boxes
        .iter()
        .filter_map(|b| {
            let Some(class) = NuClass::from_name(&b.detection_name) else {
                unused.boxes_3d_other_class += 1;
                return None;
            };
            Some(Box3DDet {
                class,
                bbox: ego_box(&b.place, &ego_from_global),
                score: b.detection_score,
                velocity: ego_velocity(b.place.velocity, &ego_from_global),
            })
        })
        .collect()
}

/// The sample's 2D detections per channel of the rig.
fn sample_dets2d(
    s: &NuSample,
    channels: &[CameraChannel],
    det2d: Option<&Det2dFile>,
    unused: &mut Unused,
) -> Vec<Vec<Box2DDet>> {
    let Some(det2d) = det2d else {
        return vec![Vec::new(); channels.len()];
    };
    channels
        .iter()
        .map(|&ch| {
            let Some(boxes) = s.camera(ch).and_then(|c| det2d.results.get(&c.token)) else {
                return Vec::new();
            };
            boxes.iter().filter_map(|b| image_det(b, unused)).collect()
        })
        .collect()
}

fn image_det(b: &ImageBox, unused: &mut Unused) -> Option<Box2DDet> {
    let Some(class) = b.class() else {
        unused.boxes_2d_other_class += 1;
        return None;
    };
    Some(Box2DDet {
        class,
        bbox: b.box2d(),
        score: b.score,
    })
}

/// Counts the 2D boxes of images that are not key-frame camera images of `scenes`.
pub fn count_unknown_images(scenes: &[&NuScene], det2d: &Det2dFile) -> usize {
    let known: std::collections::HashSet<&str> = scenes
        .iter()
        .flat_map(|sc| &sc.samples)
        .flat_map(|s| &s.cameras)
        .map(|c| c.token.as_str())
        .collect();
    det2d
        .results
        .iter()
        .filter(|(t, _)| !known.contains(t.as_str()))
        .map(|(_, b)| b.len())
        .sum()
}

/// A global submission box in an ego frame (size [w, l, h] → [l, w, h]).
/// A global-frame velocity over the ground in the ego's axes; `None` when it is not finite (a
/// detector without velocities writes NaN, or nothing).
fn ego_velocity(v: [f64; 2], ego_from_global: &Isometry3<f64>) -> Option<[f64; 2]> {
    let e = ego_from_global.rotation * nalgebra::Vector3::new(v[0], v[1], 0.0);
    (e.x.is_finite() && e.y.is_finite()).then_some([e.x, e.y])
}

fn ego_box(p: &BoxPlace, ego_from_global: &Isometry3<f64>) -> Box3D {
    let box_pose = Pose {
        translation: p.translation,
        rotation: p.rotation,
    }
    .isometry();
    let in_ego = ego_from_global * box_pose;
    let c = in_ego.translation.vector;
    let [w, l, h] = p.size;
    Box3D::new(
        [c.x, c.y, c.z],
        [l, w, h],
        yaw_of_rotation(&in_ego.rotation),
    )
}

/// A reported track as a tracking-submission box of sample `s` (ego pose `ego`); `None` for a
/// class the tracking challenge does not have.
fn tracking_box(s: &NuSample, ego: &Isometry3<f64>, t: &Reported) -> Option<TrackingBox> {
    NuClass::from_name(t.class)?;
    let b = t.ego;
    let centre = ego * Point3::new(b.center[0], b.center[1], b.center[2]);
    let rotation = ego.rotation * UnitQuaternion::from_euler_angles(0.0, 0.0, b.yaw);
    let q = rotation.quaternion();
    let [l, w, h] = b.size;
    Some(TrackingBox {
        place: BoxPlace {
            sample_token: s.token.clone(),
            translation: [centre.x, centre.y, centre.z],
            size: [w, l, h],
            rotation: [q.w, q.i, q.j, q.k],
            velocity: t.velocity,
        },
        tracking_id: t.id.to_string(),
        tracking_name: t.class.to_string(),
        tracking_score: t.score,
        num_pts: None,
        tracking_source: Some(t.source.name().to_string()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn place(t: [f64; 3], yaw: f64) -> BoxPlace {
        BoxPlace {
            sample_token: "s".into(),
            translation: t,
            size: [1.9, 4.5, 1.6],
            rotation: [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()],
            velocity: [0.0, 0.0],
        }
    }

    #[test]
    fn a_global_box_lands_in_the_ego_frame_with_kitti_size_order() {
        // Ego at (100, 50) facing +y (yaw 90°): a box 10 m ahead of it, facing the same way.
        let ego = Pose {
            translation: [100.0, 50.0, 0.0],
            rotation: [(FRAC_PI_2 / 2.0).cos(), 0.0, 0.0, (FRAC_PI_2 / 2.0).sin()],
        }
        .isometry();
        let b = ego_box(&place([100.0, 60.0, 0.8], FRAC_PI_2), &ego.inverse());
        for (a, e) in b.center.iter().zip([10.0, 0.0, 0.8]) {
            assert!((a - e).abs() < 1e-9, "{:?}", b.center);
        }
        assert!(b.yaw.abs() < 1e-12);
        assert_eq!(b.size, [4.5, 1.9, 1.6]);
    }

    #[test]
    fn a_reported_track_goes_back_to_the_global_box_it_came_from() {
        use crate::tracking::detection::ClassId;
        use crate::tracking::tracker::UpdateKind;
        let pose = Pose {
            translation: [812.5, -301.25, 0.0],
            rotation: [0.8, 0.0, 0.0, 0.6],
        };
        let ego = pose.isometry();
        let original = place([820.0, -290.0, 1.1], 2.5);
        let bbox = ego_box(&original, &ego.inverse());
        let report = TrackReport {
            id: 17,
            class: ClassId::from_index(1),
            world: bbox,
            ego: bbox,
            velocity: [1.5, -0.5, 0.0],
            position_sigma: [0.1; 3],
            score: 0.75,
            confirmed: true,
            hits: 3,
            age: 3,
            time_since_update: 0,
            time_since_2d_update: 0,
            last_update: UpdateKind::ThreeD,
            matched2d: None,
            source: TrackSource::Image,
        };
        let sample = NuSample {
            token: "s".into(),
            timestamp: 0,
            lidar: super::super::reader::NuLidar {
                token: "l".into(),
                timestamp: 0,
                filename: String::new(),
                ego_pose: pose,
                extrinsic: pose,
            },
            cameras: vec![],
            annotations: vec![],
        };
        let reported = |class| Reported {
            id: report.id,
            class,
            ego: report.ego,
            score: report.score,
            velocity: [report.velocity[0], report.velocity[1]],
            source: report.source,
        };
        let b = tracking_box(&sample, &ego, &reported("car")).unwrap();
        assert_eq!(
            (b.tracking_id.as_str(), b.tracking_name.as_str()),
            ("17", "car")
        );
        // The source, which the devkit's format has no key for, under a key of its own.
        assert_eq!(b.tracking_source.as_deref(), Some("image"));
        assert_eq!(b.place.size, original.size);
        for (a, e) in b.place.translation.iter().zip(original.translation) {
            assert!((a - e).abs() < 1e-9, "{:?}", b.place.translation);
        }
        // The same rotation (a quaternion and its negation are the same rotation).
        let dot: f64 = b
            .place
            .rotation
            .iter()
            .zip(original.rotation)
            .map(|(a, e)| a * e)
            .sum();
        assert!((dot.abs() - 1.0).abs() < 1e-12, "{:?}", b.place.rotation);
        // A class the tracker has but the tracking challenge does not is not written.
        assert!(tracking_box(&sample, &ego, &reported("barrier")).is_none());
    }
}
