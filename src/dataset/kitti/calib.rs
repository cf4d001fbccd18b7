//! KITTI tracking calibration (`calib/NNNN.txt`), image sizes, and the frames.
//!
//! The tracker's ego frame is the Velodyne's (REP-103: x forward, y left, z up). KITTI boxes are
//! in the rectified camera-0 frame (x right, y down, z forward) with `x y z` the bottom-face
//! centre and the length along `(cos ry, 0, −sin ry)`.

use crate::error::{ParseError, Result};
use crate::tracking::geometry::{Box3D, Camera};
use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3, Vector4};
use std::collections::HashMap;
use std::path::Path;

/// The road's height in the Velodyne frame: the recording car's Velodyne is mounted 1.73 m above
/// it (Geiger, Lenz, Stiller, Urtasun, "Vision meets Robotics: The KITTI Dataset", IJRR 2013,
/// the sensor setup). Image-first tracks use it (docs/algorithm.md §10).
pub const VELODYNE_GROUND_Z: f64 = -1.73;

/// One sequence's calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calib {
    /// Projection of rectified camera-0 coordinates into image_02.
    pub p2: Matrix3x4<f64>,
    /// Rectification, as 4×4.
    pub r_rect: Matrix4<f64>,
    /// Velodyne → camera-0 (unrectified), as 4×4.
    pub tr_velo_cam: Matrix4<f64>,
    /// IMU → Velodyne, as 4×4.
    pub tr_imu_velo: Matrix4<f64>,
    /// Velodyne → rectified camera: `R_rect · Tr_velo_cam`.
    pub cam_from_velo: Matrix4<f64>,
    /// Its inverse.
    pub velo_from_cam: Matrix4<f64>,
}

fn rows_to_4x4(v: &[f64]) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    let rows = v.len() / 4;
    for r in 0..rows.min(3) {
        for c in 0..4 {
            m[(r, c)] = v[r * 4 + c];
        }
    }
    m
}

impl Calib {
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = crate::error::read_to_string(path)?;
        Ok(Self::parse(&text, path)?)
    }

    /// Parses `KEY: v v v ...` or `KEY v v v ...` lines (the tracking calibration writes
    /// `R_rect` and `Tr_velo_cam` without a colon).
    pub fn parse(text: &str, path: &Path) -> std::result::Result<Self, ParseError> {
        let mut vals: HashMap<String, (usize, Vec<f64>)> = HashMap::new();
        for (i, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            let Some(key) = it.next() else { continue };
            let key = key.trim_end_matches(':').to_string();
            let mut v = Vec::new();
            for tok in it {
                let x: f64 = tok.parse().map_err(|_| {
                    ParseError::new(path, i + 1, format!("{key}: not a number: {tok:?}"))
                })?;
                if !x.is_finite() {
                    return Err(ParseError::new(path, i + 1, format!("{key}: not finite")));
                }
                v.push(x);
            }
            vals.insert(key, (i + 1, v));
        }
        let get = |names: &[&str], n: usize| -> std::result::Result<Vec<f64>, ParseError> {
            for name in names {
                if let Some((line, v)) = vals.get(*name) {
                    if v.len() != n {
                        return Err(ParseError::new(
                            path,
                            *line,
                            format!("{name}: expected {n} numbers, found {}", v.len()),
                        ));
                    }
                    return Ok(v.clone());
                }
            }
            Err(ParseError::new(path, 0, format!("missing {}", names[0])))
        };
        let p2v = get(&["P2"], 12)?;
        let rr = get(&["R_rect", "R0_rect"], 9)?;
        let tv = get(&["Tr_velo_cam", "Tr_velo_to_cam"], 12)?;
        let ti = get(&["Tr_imu_velo", "Tr_imu_to_velo"], 12)?;
        let p2 = Matrix3x4::from_row_slice(&p2v);
        let mut r_rect = Matrix4::identity();
        r_rect
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::from_row_slice(&rr));
        let tr_velo_cam = rows_to_4x4(&tv);
        let tr_imu_velo = rows_to_4x4(&ti);
        let cam_from_velo = r_rect * tr_velo_cam;
        let velo_from_cam = cam_from_velo
            .try_inverse()
            .ok_or_else(|| ParseError::new(path, 0, "R_rect · Tr_velo_cam is not invertible"))?;
        Ok(Self {
            p2,
            r_rect,
            tr_velo_cam,
            tr_imu_velo,
            cam_from_velo,
            velo_from_cam,
        })
    }

    /// The image_02 camera against the Velodyne (ego) frame, the road at
    /// [`VELODYNE_GROUND_Z`].
    pub fn camera(&self, width: f64, height: f64) -> Camera {
        Camera::new("image_02", self.p2, self.cam_from_velo, width, height)
            .with_ground(VELODYNE_GROUND_Z)
    }

    /// A KITTI camera-frame box (bottom centre, h w l, ry) in the ego frame.
    pub fn cam_box_to_ego(&self, xyz: [f64; 3], hwl: [f64; 3], ry: f64) -> Box3D {
        let [h, w, l] = hwl;
        let c = self.velo_from_cam * Vector4::new(xyz[0], xyz[1] - h / 2.0, xyz[2], 1.0);
        let rot = self.velo_from_cam.fixed_view::<3, 3>(0, 0);
        let d = rot * Vector3::new(ry.cos(), 0.0, -ry.sin());
        Box3D::new([c[0], c[1], c[2]], [l, w, h], d[1].atan2(d[0]))
    }

    /// An ego-frame box as KITTI camera-frame values: bottom centre, (h, w, l), ry.
    pub fn ego_box_to_cam(&self, b: &Box3D) -> ([f64; 3], [f64; 3], f64) {
        let [l, w, h] = b.size;
        let c = self.cam_from_velo * Vector4::new(b.center[0], b.center[1], b.center[2], 1.0);
        let rot = self.cam_from_velo.fixed_view::<3, 3>(0, 0);
        let d = rot * Vector3::new(b.yaw.cos(), b.yaw.sin(), 0.0);
        ([c[0], c[1] + h / 2.0, c[2]], [h, w, l], (-d[2]).atan2(d[0]))
    }
}

/// `image_sizes.txt`: `NNNN width height` per sequence.
pub fn read_image_sizes(path: &Path) -> Result<HashMap<String, (f64, f64)>> {
    let text = crate::error::read_to_string(path)?;
    let mut out = HashMap::new();
    for (i, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        let bad = || ParseError::new(path, i + 1, "expected `NNNN width height`");
        if f.len() != 3 {
            return Err(bad().into());
        }
        let w: f64 = f[1].parse().map_err(|_| bad())?;
        let h: f64 = f[2].parse().map_err(|_| bad())?;
        if !(w > 0.0 && h > 0.0 && w.is_finite() && h.is_finite()) {
            return Err(bad().into());
        }
        out.insert(f[0].to_string(), (w, h));
    }
    Ok(out)
}
