//! Wire ↔ domain conversions, all in one place: messages (docs/wire.md) into the core's
//! detections, cameras and poses where they enter, and the core's tracks and cameras into
//! messages where they leave. Wire types stay plain arrays (`src/net/wire.rs`); nalgebra and the
//! core's types appear only here.

use crate::net::wire::{
    Box2DMsg, Box3DMsg, CameraCalib, Pose, SCHEMA_VERSION, TrackFrame, TrackMsg, UpdateMsg,
};
use crate::tracking::detection::{ClassId, Detection2D, Detection3D};
use crate::tracking::geometry::{Box2D, Box3D, Camera};
use crate::tracking::tracker::{OutputTrack, TrackReport, TrackSource, UpdateKind, valid_box2d};
use nalgebra::{Matrix3x4, Matrix4};

impl Pose {
    /// As a homogeneous 4×4 matrix (the quaternion is normalised).
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let [w, x, y, z] = self.rotation;
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let [tx, ty, tz] = self.translation;
        nalgebra::Isometry3::from_parts(nalgebra::Translation3::new(tx, ty, tz), q).to_homogeneous()
    }

    /// From a homogeneous matrix whose upper-left 3×3 is (close to) a rotation.
    pub fn from_matrix(m: &Matrix4<f64>) -> Pose {
        let r = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&r);
        Pose {
            translation: [m[(0, 3)], m[(1, 3)], m[(2, 3)]],
            rotation: [q.w, q.i, q.j, q.k],
        }
    }
}

/// A camera from its calibration message.
pub fn camera_from_calib(c: &CameraCalib) -> Camera {
    let p = Matrix3x4::from_row_slice(&c.projection);
    let t = Matrix4::from_row_slice(&c.cam_from_ego);
    let cam = Camera::new(
        c.sensor.clone(),
        p,
        t,
        f64::from(c.width),
        f64::from(c.height),
    );
    match c.ground_z {
        Some(z) => cam.with_ground(z),
        None => cam,
    }
}

/// The calibration message of a camera.
pub fn calib_from_camera(c: &Camera) -> CameraCalib {
    let mut projection = [0.0; 12];
    for r in 0..3 {
        for k in 0..4 {
            projection[r * 4 + k] = c.projection[(r, k)];
        }
    }
    let mut cam_from_ego = [0.0; 16];
    for r in 0..4 {
        for k in 0..4 {
            cam_from_ego[r * 4 + k] = c.cam_from_ego[(r, k)];
        }
    }
    CameraCalib {
        version: SCHEMA_VERSION,
        sensor: c.name.clone(),
        projection,
        cam_from_ego,
        width: c.width.round().max(1.0) as u32,
        height: c.height.round().max(1.0) as u32,
        ground_z: c.ground_z,
    }
}

/// A 3D box message as the core's detection of class index `class` (resolved by the caller
/// from the message's class name, once, where the message enters).
pub fn detection3d(m: &Box3DMsg, class: ClassId) -> Detection3D {
    Detection3D {
        bbox: Box3D::new(m.center, m.size, m.yaw),
        class,
        score: m.score,
        velocity: m.velocity.filter(|v| v.iter().all(|x| x.is_finite())),
    }
}

/// A 2D box message as the core's detection of class index `class`.
pub fn detection2d(m: &Box2DMsg, class: ClassId) -> Detection2D {
    let [x1, y1, x2, y2] = m.bbox;
    Detection2D {
        bbox: Box2D::new(x1, y1, x2, y2),
        class,
        score: m.score,
        mask: m.mask.clone(),
    }
}

/// A detection as a 3D box message; `None` when its class index has no name in `class_names`.
pub fn box3d_msg(d: &Detection3D, class_names: &[String]) -> Option<Box3DMsg> {
    Some(Box3DMsg {
        class: d.class.of(class_names)?.clone(),
        score: d.score,
        center: d.bbox.center,
        size: d.bbox.size,
        yaw: d.bbox.yaw,
        velocity: d.velocity,
    })
}

/// A detection as a 2D box message; `None` when its class index has no name in `class_names`.
pub fn box2d_msg(d: &Detection2D, class_names: &[String]) -> Option<Box2DMsg> {
    Some(Box2DMsg {
        class: d.class.of(class_names)?.clone(),
        score: d.score,
        bbox: [d.bbox.x1, d.bbox.y1, d.bbox.x2, d.bbox.y2],
        mask: d.mask.clone(),
    })
}

/// How a track was updated, on the wire.
pub fn update_msg(u: UpdateKind) -> UpdateMsg {
    match u {
        UpdateKind::Born => UpdateMsg::Born,
        UpdateKind::ThreeD => UpdateMsg::ThreeD,
        UpdateKind::TwoD { .. } => UpdateMsg::TwoD,
        UpdateKind::Predicted => UpdateMsg::Predicted,
        UpdateKind::Remote => UpdateMsg::Remote,
    }
}

/// A track report as a wire message. `class_names` are the tracker's classes (a report's class
/// index is always one of them); `camera_names` its cameras, by index.
pub fn track_msg(t: &TrackReport, class_names: &[String], camera_names: &[String]) -> TrackMsg {
    TrackMsg {
        id: t.id,
        class: t
            .class
            .of(class_names)
            .map_or_else(|| "unknown".into(), Clone::clone),
        score: t.score,
        confirmed: t.confirmed,
        center: t.world.center,
        size: t.world.size,
        yaw: t.world.yaw,
        velocity: t.velocity,
        hits: t.hits,
        age: t.age,
        time_since_update: t.time_since_update,
        time_since_2d_update: t.time_since_2d_update,
        update: update_msg(t.last_update),
        camera: t.matched2d.and_then(|(c, _)| camera_names.get(c).cloned()),
        bbox2d: t.matched2d.map(|(_, b)| [b.x1, b.y1, b.x2, b.y2]),
        source: (t.source != TrackSource::Lidar).then_some(t.source),
        position_sigma: Some(t.position_sigma),
    }
}

/// A received track's 2D match (camera name and a valid image box), if it has one.
fn matched_box(t: &TrackMsg) -> Option<(&str, Box2D)> {
    let [x1, y1, x2, y2] = t.bbox2d?;
    let b = Box2D::new(x1, y1, x2, y2);
    valid_box2d(&b).then_some((t.camera.as_deref()?, b))
}

/// The tracks of received track frames, in order; frames that no LiDAR sweep drove (no
/// sequence number) are left out.
///
/// Late tracks (a class with `backfill`) are given to the frames they belong to.
pub fn received_tracks(frames: &[TrackFrame]) -> impl Iterator<Item = OutputTrack<'_>> {
    let ego_from_world = |p: &Pose| {
        p.to_matrix()
            .try_inverse()
            .unwrap_or_else(Matrix4::identity)
    };
    frames.iter().flat_map(move |f| {
        let inv = ego_from_world(&f.ego_pose);
        let now = f.tracks.iter().map(move |t| (f.lidar_seq, inv, t));
        let late =
            (f.late.iter()).map(move |lt| (lt.lidar_seq, ego_from_world(&lt.ego_pose), &lt.track));
        now.chain(late).filter_map(|(seq, ego_from_world, t)| {
            Some(OutputTrack {
                frame: seq.and_then(|v| u32::try_from(v).ok())?,
                id: t.id,
                class: &t.class,
                ego: Box3D::new(t.center, t.size, t.yaw).transformed(&ego_from_world),
                score: t.score,
                matched2d: matched_box(t),
                source: t.source.unwrap_or_default(),
            })
        })
    })
}
