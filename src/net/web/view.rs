//! What the web page draws, as the JSON the server sends it (docs/wire.md §10): a track frame
//! cut to its bird's-eye view, and the cameras' fields of view from their calibrations.
//!
//! Track ids go out as text: they reach 2⁶⁰ (docs/wire.md §3.4) and a JavaScript number holds
//! integers exactly only up to 2⁵³. Lengths are rounded to the centimetre and angles to the
//! milliradian, which is finer than a screen pixel at any zoom the page offers and a third of
//! the bytes of full precision.

use crate::net::convert::camera_from_calib;
use crate::net::wire::{CameraCalib, Pose, TrackFrame, TrackMsg};
use crate::tracking::geometry::yaw_of_rotation;
use crate::tracking::tracker::TrackSource;
use serde::Serialize;

/// A track frame as the page draws it: the ego pose as (x, y, yaw) in the world frame and the
/// tracks' ground-plane boxes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewFrame {
    pub site: String,
    pub step: u64,
    pub capture_ns: u64,
    pub frame_id: String,
    /// Ego → world: x, y (m), yaw (rad, about +z).
    pub ego: [f64; 3],
    pub cameras: Vec<String>,
    pub tracks: Vec<ViewTrack>,
    /// The site's frames the monitor has received, this one included (live frames only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub received: Option<u64>,
}

/// One track's box on the ground plane, world frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewTrack {
    pub id: String,
    pub class: String,
    /// Centre x, y (m).
    pub x: f64,
    pub y: f64,
    /// Length (along the heading) and width (m).
    pub l: f64,
    pub w: f64,
    pub yaw: f64,
    /// Velocity (m/s).
    pub vx: f64,
    pub vy: f64,
    pub score: f64,
    /// `true` for an image-first track (its box is the monocular estimate).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub image: bool,
}

/// A camera's horizontal field of view on the ground plane, ego frame: the wedge from the
/// camera's centre along the rays through the image's left and right edges (at mid-height),
/// unit directions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraView {
    pub sensor: String,
    pub origin: [f64; 2],
    pub left: [f64; 2],
    pub right: [f64; 2],
}

fn cm(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

fn mrad(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The yaw (about +z) of a pose's rotation, `[w, x, y, z]`; a quaternion that is not
/// normalised gives the same angle.
pub fn yaw_of(p: &Pose) -> f64 {
    let [w, x, y, z] = p.rotation;
    let q = nalgebra::Quaternion::new(w, x, y, z);
    yaw_of_rotation(&nalgebra::UnitQuaternion::from_quaternion(q))
}

impl ViewFrame {
    pub fn from_frame(f: &TrackFrame) -> Self {
        let [x, y, _] = f.ego_pose.translation;
        Self {
            site: f.site.clone(),
            step: f.step,
            capture_ns: f.capture_ns,
            frame_id: f.frame_id.clone(),
            ego: [cm(x), cm(y), mrad(yaw_of(&f.ego_pose))],
            cameras: f.cameras.clone(),
            tracks: f.tracks.iter().map(ViewTrack::from_track).collect(),
            received: None,
        }
    }
}

impl ViewTrack {
    pub fn from_track(t: &TrackMsg) -> Self {
        Self {
            id: t.id.to_string(),
            class: t.class.clone(),
            x: cm(t.center[0]),
            y: cm(t.center[1]),
            l: cm(t.size[0]),
            w: cm(t.size[1]),
            yaw: mrad(t.yaw),
            vx: cm(t.velocity[0]),
            vy: cm(t.velocity[1]),
            score: mrad(t.score),
            image: t.source == Some(TrackSource::Image),
        }
    }
}

impl CameraView {
    /// The field of view of a calibrated camera; `None` when the calibration's geometry is
    /// degenerate (no inverse, or an image edge whose ray does not leave the camera forward).
    pub fn from_calib(c: &CameraCalib) -> Option<Self> {
        let cam = camera_from_calib(c);
        let ego_from_cam = cam.cam_from_ego.try_inverse()?;
        let to_ego = |p: nalgebra::Vector3<f64>| (ego_from_cam * p.push(1.0)).xyz();
        let v = cam.height / 2.0;
        let near = to_ego(cam.point_at_depth([0.0, v], 0.0)?);
        let dir = |u: f64| -> Option<[f64; 2]> {
            let far = to_ego(cam.point_at_depth([u, v], 1.0)?);
            let (dx, dy) = (far[0] - near[0], far[1] - near[1]);
            let n = dx.hypot(dy);
            (n.is_finite() && n > 1e-9).then(|| [mrad(dx / n), mrad(dy / n)])
        };
        let view = Self {
            sensor: c.sensor.clone(),
            origin: [cm(near[0]), cm(near[1])],
            left: dir(0.0)?,
            right: dir(cam.width)?,
        };
        view.origin.iter().all(|v| v.is_finite()).then_some(view)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::convert::calib_from_camera;
    use crate::tracking::geometry::test_camera;

    #[test]
    fn the_yaw_of_a_pose_is_its_rotation_about_z() {
        for yaw in [-3.0, -1.2, 0.0, 0.4, 2.9] {
            let (s, c) = (yaw / 2.0f64).sin_cos();
            let p = Pose {
                translation: [1.0, 2.0, 3.0],
                rotation: [c, 0.0, 0.0, s],
            };
            assert!((yaw_of(&p) - yaw).abs() < 1e-12, "{yaw}");
            // −q is the same rotation; a scaled quaternion too.
            let neg = Pose {
                rotation: [-2.0 * c, 0.0, 0.0, -2.0 * s],
                ..p
            };
            assert!((yaw_of(&neg) - yaw).abs() < 1e-12, "{yaw}");
        }
    }

    #[test]
    fn a_forward_camera_sees_a_wedge_ahead() {
        // The test camera looks along +x of the ego frame, ±50° horizontally.
        let cam = test_camera("front", 0.0);
        let v = CameraView::from_calib(&calib_from_camera(&cam)).expect("a view");
        let half = 50f64.to_radians();
        assert!((v.left[0] - half.cos()).abs() < 0.01, "{v:?}");
        assert!((v.left[1] - half.sin()).abs() < 0.01, "{v:?}");
        assert!((v.right[1] + half.sin()).abs() < 0.01, "{v:?}");
        assert_eq!(v.origin, [0.0, 0.0]);
        // The image's left edge is on the ego's left (+y), the right edge on its right.
        assert!(v.left[1] > 0.1 && v.right[1] < -0.1, "{v:?}");
        // Both rays are unit vectors.
        for d in [v.left, v.right] {
            assert!((d[0].hypot(d[1]) - 1.0).abs() < 2e-3, "{d:?}");
        }
    }

    #[test]
    fn ids_are_text_and_lengths_centimetres() {
        let t = TrackMsg {
            id: (1u64 << 60) + 3,
            class: "car".into(),
            score: 0.123456,
            confirmed: true,
            center: [1.23456, -7.891, 0.5],
            size: [4.5, 1.8, 1.5],
            yaw: 0.1234567,
            velocity: [10.004, 0.0, 0.0],
            hits: 3,
            age: 3,
            time_since_update: 0,
            time_since_2d_update: 0,
            update: crate::net::wire::UpdateMsg::ThreeD,
            source: Some(TrackSource::Image),
            ..crate::net::wire::test_track()
        };
        let v = ViewTrack::from_track(&t);
        assert_eq!(v.id, "1152921504606846979");
        assert_eq!((v.x, v.y, v.yaw, v.vx), (1.23, -7.89, 0.123, 10.0));
        assert!(v.image);
        let json = serde_json::to_string(&v).expect("json");
        assert!(json.contains("\"id\":\"1152921504606846979\""), "{json}");
    }
}
