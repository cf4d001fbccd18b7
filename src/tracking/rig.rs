//! Sensor rigs as configuration (`config/rigs/*.toml`): the cameras (name, pinhole intrinsics,
//! image size, pose in the ego frame) and the LiDAR's pose, turned into [`Camera`]s.
//!
//! Frames: the ego frame is REP-103 (x forward, y left, z up). A sensor's pose is the transform
//! from its *body* frame (also REP-103: x along the optical axis, y left, z up) to the ego frame:
//! a translation in metres and a rotation given either as `ypr_deg = [yaw, pitch, roll]` in
//! degrees (R = Rz(yaw)·Ry(pitch)·Rx(roll), rotations about the ego axes +z, +y, +x: yaw > 0
//! turns the sensor to the left, pitch > 0 tilts its axis down, roll > 0 turns it clockwise as
//! seen from behind) or as a unit `quaternion = [w, x, y, z]` with the same meaning; neither
//! means no rotation. A camera's image frame is then the optical frame (x right, y down,
//! z forward) of its body frame.

use crate::error::{ConfigError, Error, Result};
use crate::tracking::geometry::Camera;
use nalgebra::{Matrix3, Matrix3x4, Matrix4, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A sensor's pose in the ego frame: body → ego.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Position of the sensor in the ego frame, metres.
    #[serde(default)]
    pub translation: [f64; 3],
    /// Yaw, pitch, roll in degrees (see the module documentation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ypr_deg: Option<[f64; 3]>,
    /// Unit quaternion `[w, x, y, z]`, instead of `ypr_deg`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f64; 4]>,
}

impl Pose {
    /// A pose from a translation and yaw/pitch/roll in degrees.
    pub fn from_ypr_deg(translation: [f64; 3], ypr: [f64; 3]) -> Self {
        Self {
            translation,
            ypr_deg: Some(ypr),
            quaternion: None,
        }
    }

    /// The rotation body → ego.
    pub fn rotation(&self) -> Matrix3<f64> {
        if let Some([w, x, y, z]) = self.quaternion {
            return UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
                .to_rotation_matrix()
                .into_inner();
        }
        let [y, p, r] = self.ypr_deg.unwrap_or([0.0; 3]);
        let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), y.to_radians());
        let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), p.to_radians());
        let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), r.to_radians());
        (rz * ry * rx).into_inner()
    }

    /// The homogeneous transform body → ego.
    pub fn ego_from_body(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation());
        for k in 0..3 {
            m[(k, 3)] = self.translation[k];
        }
        m
    }

    /// The direction of the body's +x axis (the optical axis of a camera) in the ego frame.
    pub fn forward(&self) -> [f64; 3] {
        let d = self.rotation() * Vector3::x();
        [d[0], d[1], d[2]]
    }

    fn validate(&self, field: &str) -> std::result::Result<(), ConfigError> {
        if self.translation.iter().any(|v| !v.is_finite()) {
            return Err(ConfigError::invalid(
                format!("{field}.translation"),
                "must be finite numbers",
            ));
        }
        match (self.ypr_deg, self.quaternion) {
            (Some(_), Some(_)) => Err(ConfigError::invalid(
                field,
                "gives both ypr_deg and quaternion; give one",
            )),
            (Some(a), None) if a.iter().any(|v| !v.is_finite()) => Err(ConfigError::invalid(
                format!("{field}.ypr_deg"),
                "must be finite numbers",
            )),
            (None, Some(q)) => {
                let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                if !n.is_finite() || (n - 1.0).abs() > 1e-3 {
                    Err(ConfigError::invalid(
                        format!("{field}.quaternion"),
                        format!("must be a unit quaternion [w, x, y, z], norm is {n}"),
                    ))
                } else {
                    Ok(())
                }
            }
            _ => Ok(()),
        }
    }
}

/// One camera of a rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Unique name (also the folder name of its detections).
    pub name: String,
    /// Focal lengths in pixels.
    pub fx: f64,
    pub fy: f64,
    /// Principal point in pixels.
    pub cx: f64,
    pub cy: f64,
    /// Image size in pixels.
    pub width: f64,
    pub height: f64,
    /// Pose of the camera body in the ego frame.
    pub pose: Pose,
}

impl CameraSpec {
    /// The camera as the tracker uses it: `projection = K [I | 0]`,
    /// `cam_from_ego = optical_from_body · body_from_ego`.
    pub fn camera(&self) -> Camera {
        #[rustfmt::skip]
        let p = Matrix3x4::new(
            self.fx, 0.0, self.cx, 0.0,
            0.0, self.fy, self.cy, 0.0,
            0.0, 0.0, 1.0, 0.0,
        );
        let optical = crate::tracking::geometry::optical_from_body();
        let body_from_ego = self
            .pose
            .ego_from_body()
            .try_inverse()
            .unwrap_or_else(Matrix4::identity);
        Camera::new(
            self.name.clone(),
            p,
            optical * body_from_ego,
            self.width,
            self.height,
        )
    }

    /// Horizontal field of view, degrees.
    pub fn hfov_deg(&self) -> f64 {
        ((self.width - self.cx) / self.fx).atan().to_degrees()
            + (self.cx / self.fx).atan().to_degrees()
    }
}

/// The LiDAR of a rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarSpec {
    /// Name of the LiDAR.
    #[serde(default = "default_lidar_name")]
    pub name: String,
    /// Pose of the LiDAR in the ego frame (identity when the ego frame is the LiDAR's).
    #[serde(default)]
    pub pose: Pose,
}

fn default_lidar_name() -> String {
    "lidar".into()
}

/// A sensor rig: a LiDAR and any number of cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// Name of the rig.
    pub name: String,
    /// z of the ground plane in the ego frame, metres (where the simulator puts objects).
    pub ground_z: f64,
    pub lidar: LidarSpec,
    #[serde(default)]
    pub cameras: Vec<CameraSpec>,
    /// The TOML text this rig was read from (empty when built in code).
    #[serde(skip)]
    pub source: String,
}

impl Rig {
    /// Reads and checks a rig file; the error names the file and the field.
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::error::read_config(path, Self::from_toml)
    }

    /// Parses and checks TOML text; the error names the field.
    pub fn from_toml(text: &str) -> std::result::Result<Self, ConfigError> {
        let mut rig: Rig = toml::from_str(text).map_err(ConfigError::syntax)?;
        rig.validate()?;
        rig.source = text.to_string();
        Ok(rig)
    }

    /// The shipped KITTI rig (`config/rigs/kitti.toml`).
    pub fn kitti() -> Self {
        Self::builtin(include_str!("../../config/rigs/kitti.toml"), "kitti")
    }

    /// The shipped six-camera surround rig (`config/rigs/surround.toml`).
    pub fn surround() -> Self {
        Self::builtin(include_str!("../../config/rigs/surround.toml"), "surround")
    }

    /// The shipped roadside-pole rig (`config/rigs/pole.toml`): LiDAR and six cameras 5 m up.
    pub fn pole() -> Self {
        Self::builtin(include_str!("../../config/rigs/pole.toml"), "pole")
    }

    /// A shipped rig by name: `kitti`, `surround` or `pole`.
    pub fn named(name: &str) -> Result<Self> {
        match name {
            "kitti" => Ok(Self::kitti()),
            "surround" => Ok(Self::surround()),
            "pole" => Ok(Self::pole()),
            _ => Err(Error::Config(format!(
                "unknown rig {name:?}; shipped: kitti, surround, pole"
            ))),
        }
    }

    fn builtin(text: &str, name: &str) -> Self {
        match Self::from_toml(text) {
            Ok(r) => r,
            Err(e) => panic!("config/rigs/{name}.toml shipped with the crate is invalid: {e}"),
        }
    }

    /// The TOML text of the rig: the source text when read from one, else serialised.
    pub fn to_toml(&self) -> String {
        if self.source.is_empty() {
            toml::to_string(self).unwrap_or_default()
        } else {
            self.source.clone()
        }
    }

    /// The LiDAR pose in the ego frame (body → ego).
    pub fn lidar_pose(&self) -> Matrix4<f64> {
        self.lidar.pose.ego_from_body()
    }

    /// The cameras, in rig order (the tracker's camera indices), with the rig's ground plane.
    pub fn cameras(&self) -> Vec<Camera> {
        (self.cameras.iter())
            .map(|c| c.camera().with_ground(self.ground_z))
            .collect()
    }

    /// Index of a camera by name.
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        if !self.ground_z.is_finite() {
            return Err(ConfigError::invalid("ground_z", "must be finite"));
        }
        self.lidar.pose.validate("lidar.pose")?;
        for (i, c) in self.cameras.iter().enumerate() {
            let f = format!("cameras[{i}] ({:?})", c.name);
            if c.name.is_empty() || c.name.contains(['/', '\\', ' ']) {
                return Err(ConfigError::invalid(
                    format!("{f}.name"),
                    "must be a non-empty name without spaces or slashes",
                ));
            }
            if self.cameras[..i].iter().any(|o| o.name == c.name) {
                return Err(ConfigError::invalid(format!("{f}.name"), "is used twice"));
            }
            for (field, v) in [
                ("fx", c.fx),
                ("fy", c.fy),
                ("width", c.width),
                ("height", c.height),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ConfigError::invalid(
                        format!("{f}.{field}"),
                        format!("must be positive and finite, is {v}"),
                    ));
                }
            }
            for (field, v) in [("cx", c.cx), ("cy", c.cy)] {
                if !v.is_finite() {
                    return Err(ConfigError::invalid(
                        format!("{f}.{field}"),
                        format!("must be finite, is {v}"),
                    ));
                }
            }
            c.pose.validate(&format!("{f}.pose"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::tracking::geometry::close;

    /// A point 20 m along each camera's optical axis projects onto its principal point.
    #[test]
    fn point_ahead_projects_to_image_centre() {
        for rig in [Rig::kitti(), Rig::surround(), Rig::pole()] {
            assert!(!rig.cameras.is_empty());
            for spec in &rig.cameras {
                let cam = spec.camera();
                let f = spec.pose.forward();
                let t = spec.pose.translation;
                let p = [t[0] + 20.0 * f[0], t[1] + 20.0 * f[1], t[2] + 20.0 * f[2]];
                let [u, v] = cam.project_point(p).unwrap();
                assert!(close(u, spec.cx, 1e-6), "{}: u = {u}", spec.name);
                assert!(close(v, spec.cy, 1e-6), "{}: v = {v}", spec.name);
                // And a point behind it does not project.
                let b = [t[0] - 20.0 * f[0], t[1] - 20.0 * f[1], t[2] - 20.0 * f[2]];
                assert!(cam.project_point(b).is_none());
            }
        }
    }

    #[test]
    fn kitti_rig_matches_the_kitti_calibration() {
        let rig = Rig::kitti();
        assert_eq!(rig.cameras.len(), 1);
        let c = &rig.cameras[0];
        assert_eq!(c.name, "image_02");
        assert_eq!((c.width, c.height), (1242.0, 375.0));
        let cam = c.camera();
        // A point 10 m ahead of the LiDAR, 1 m to the left: left of the principal point, and
        // above it since the camera is 8 cm lower than the LiDAR.
        let [u, v] = cam.project_point([10.0, 1.0, 0.0]).unwrap();
        assert!(close(u, c.cx - c.fx * 1.0 / 9.73, 1e-6), "{u}");
        assert!(close(v, c.cy - c.fy * 0.08 / 9.73, 1e-6), "{v}");
    }

    /// Six cameras of about 65–70° that together see every bearing at 20 m, 1 m above the
    /// ground (the surround rig on a roof, the pole rig tilted down from 5 m).
    #[test]
    fn surround_and_pole_rigs_cover_every_bearing() {
        for rig in [Rig::surround(), Rig::pole()] {
            assert_eq!(rig.cameras.len(), 6);
            for s in &rig.cameras {
                let fov = s.hfov_deg();
                assert!((65.0..=70.0).contains(&fov), "{}: {fov}", s.name);
                assert_eq!((s.width, s.height), (1600.0, 900.0));
            }
            let cams = rig.cameras();
            let z = rig.ground_z + 1.0;
            for tenth in 0..3600 {
                let a = (f64::from(tenth) / 10.0).to_radians();
                let p = [20.0 * a.cos(), 20.0 * a.sin(), z];
                let seen = cams.iter().filter(|c| {
                    c.project_point(p)
                        .is_some_and(|[u, v]| u >= 0.0 && u < c.width && v >= 0.0 && v < c.height)
                });
                assert!(
                    seen.count() >= 1,
                    "{}: bearing {} deg not seen",
                    rig.name,
                    a.to_degrees()
                );
            }
        }
        // The pole's cameras look 8° down: the horizon is fy·tan 8° above the centre.
        let pole = Rig::pole();
        let c = &pole.cameras[0];
        let z = c.pose.translation[2];
        let [_, v] = c.camera().project_point([1e6, 0.0, z]).unwrap();
        let expect = c.cy - c.fy * 8f64.to_radians().tan();
        assert!(close(v, expect, 0.01), "{v} vs {expect}");
    }

    #[test]
    fn quaternion_and_ypr_agree() {
        let a = Pose::from_ypr_deg([0.0; 3], [90.0, 0.0, 0.0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let b = Pose {
            translation: [0.0; 3],
            ypr_deg: None,
            quaternion: Some([h, 0.0, 0.0, h]),
        };
        assert!((a.rotation() - b.rotation()).abs().max() < 1e-12);
        let f = a.forward();
        assert!(close(f[1], 1.0, 1e-12));
    }

    #[test]
    fn errors_name_the_field() {
        let text = include_str!("../../config/rigs/surround.toml");
        let e = Rig::from_toml(&text.replacen("width = 1600", "width = -1600", 1)).unwrap_err();
        assert!(
            matches!(&e, ConfigError::Invalid { field, .. } if field.ends_with(".width")),
            "{e}"
        );
        let e = Rig::from_toml(&text.replacen("\nfx = ", "\nfxx = ", 1)).unwrap_err();
        assert!(e.to_string().contains("fxx"), "{e}");
        let e = Rig::from_toml(&text.replacen("ground_z = ", "ground_z = nan #", 1)).unwrap_err();
        assert!(e.to_string().contains("ground_z"), "{e}");
        let e = Rig::from_toml(&text.replacen("ypr_deg = [0.0", "ypr_deg = [inf", 1)).unwrap_err();
        assert!(e.to_string().contains("ypr_deg"), "{e}");
    }
}
