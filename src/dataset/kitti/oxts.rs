//! KITTI oxts (GPS/IMU) → ego poses in a world frame fixed at the first frame.

use crate::error::{ParseError, Result};
use crate::tracking::geodesy::{EnuFrame, Geodetic};
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3};
use std::path::Path;

const EARTH_RADIUS: f64 = 6_378_137.0;

/// One oxts record: position (lat, lon in degrees, alt in metres) and attitude (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oxts {
    pub lat: f64,
    pub lon: f64,
    pub alt: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

/// Reads `oxts/NNNN.txt` (30 fields a line; the first 6 are used).
pub fn read_oxts(path: &Path) -> Result<Vec<Oxts>> {
    parse_oxts(&crate::error::read_to_string(path)?, path)
}

/// Parses the text of an oxts file; errors name `path` and the line.
pub fn parse_oxts(text: &str, path: &Path) -> Result<Vec<Oxts>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.is_empty() {
            continue;
        }
        if f.len() < 6 {
            return Err(ParseError::new(
                path,
                i + 1,
                format!("expected 30 fields, found {}", f.len()),
            )
            .into());
        }
        let mut v = [0.0; 6];
        for (k, x) in v.iter_mut().enumerate() {
            *x = f[k]
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| {
                    ParseError::new(
                        path,
                        i + 1,
                        format!("field {} is not a finite number", k + 1),
                    )
                })?;
        }
        out.push(Oxts {
            lat: v[0],
            lon: v[1],
            alt: v[2],
            roll: v[3],
            pitch: v[4],
            yaw: v[5],
        });
    }
    Ok(out)
}

/// IMU poses in a local Mercator frame (the KITTI devkit's convention): scale from the first
/// latitude, `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn imu_poses(oxts: &[Oxts]) -> Vec<Matrix4<f64>> {
    let Some(first) = oxts.first() else {
        return Vec::new();
    };
    let scale = (first.lat.to_radians()).cos();
    oxts.iter()
        .map(|o| {
            let tx = scale * o.lon.to_radians() * EARTH_RADIUS;
            let ty =
                scale * EARTH_RADIUS * ((90.0 + o.lat) * std::f64::consts::PI / 360.0).tan().ln();
            let r: Matrix3<f64> = *Rotation3::from_euler_angles(o.roll, o.pitch, o.yaw).matrix();
            let mut m = Matrix4::identity();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            m.fixed_view_mut::<3, 1>(0, 3)
                .copy_from(&Vector3::new(tx, ty, o.alt));
            m
        })
        .collect()
}

/// IMU poses in the east-north-up frame at `map` (docs/algorithm.md §11): the position from
/// the ellipsoid (the devkit's Mercator above takes a sphere of radius a, 0.1–0.2 % off in
/// distances at KITTI's latitude), the same `R = Rz(yaw) Ry(pitch) Rx(roll)` (oxts' yaw is the
/// heading from east, counter-clockwise: ENU's). Within a few km of the origin the turn between
/// the local east and the map's (the meridians' convergence, about 1e-4 rad per km) is left out.
pub fn enu_imu_poses(oxts: &[Oxts], map: &EnuFrame) -> Vec<Matrix4<f64>> {
    oxts.iter()
        .map(|o| {
            let p = map.to_enu(&Geodetic::new(o.lat, o.lon, o.alt));
            let r: Matrix3<f64> = *Rotation3::from_euler_angles(o.roll, o.pitch, o.yaw).matrix();
            let mut m = Matrix4::identity();
            m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            m.fixed_view_mut::<3, 1>(0, 3).copy_from(&p);
            m
        })
        .collect()
}

/// Where a sequence's world frame (the first record's Velodyne frame) lies on the Earth: its
/// origin, and its attitude (roll, pitch, yaw, rad; `R = Rz Ry Rx`) in the east-north-up frame
/// at that origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldAnchor {
    pub origin: Geodetic,
    pub rpy: [f64; 3],
}

/// Geo-referenced ego poses: the Velodyne's poses from the ellipsoid (the ENU frame at the first
/// record's IMU position, [`enu_imu_poses`]) in the world frame of the first Velodyne pose, and
/// that world's [`WorldAnchor`], so that `map_from_world(anchor) · pose(t)` is the Velodyne in
/// any map frame (docs/wire.md §3.7). (The devkit's Mercator poses of [`velo_poses`] differ from
/// these by up to 0.19 % of the distance driven; offline tracking keeps the devkit's.)
pub fn geo_velo_poses(
    oxts: &[Oxts],
    tr_imu_velo: &Matrix4<f64>,
) -> Option<(Vec<Matrix4<f64>>, WorldAnchor)> {
    let first = oxts.first()?;
    let at_imu0 = EnuFrame::new(Geodetic::new(first.lat, first.lon, first.alt));
    let imu_from_velo = tr_imu_velo.try_inverse()?;
    let velo: Vec<Matrix4<f64>> = (enu_imu_poses(oxts, &at_imu0).iter())
        .map(|t| t * imu_from_velo)
        .collect();
    let t0 = *velo.first()?;
    let world_from_enu = t0.try_inverse()?;
    let origin = at_imu0.to_geodetic(&t0.fixed_view::<3, 1>(0, 3).into_owned());
    // The attitude in the ENU frame at the world's own origin (a hair turned from the IMU's).
    let turn = EnuFrame::new(origin).from_enu_of(&at_imu0);
    let attitude: Matrix3<f64> = turn.fixed_view::<3, 3>(0, 0) * t0.fixed_view::<3, 3>(0, 0);
    let (roll, pitch, yaw) = Rotation3::from_matrix(&attitude).euler_angles();
    let poses = velo.iter().map(|t| world_from_enu * t).collect();
    Some((
        poses,
        WorldAnchor {
            origin,
            rpy: [roll, pitch, yaw],
        },
    ))
}

/// Ego (Velodyne) poses in a world frame equal to the Velodyne frame of the first record:
/// `world_from_velo(t) = (T_imu(0) · imu_from_velo)⁻¹ · T_imu(t) · imu_from_velo`.
pub fn velo_poses(oxts: &[Oxts], tr_imu_velo: &Matrix4<f64>) -> Vec<Matrix4<f64>> {
    let imu = imu_poses(oxts);
    let imu_from_velo = tr_imu_velo.try_inverse().unwrap_or_else(Matrix4::identity);
    let Some(first) = imu.first() else {
        return Vec::new();
    };
    let w0 = (first * imu_from_velo)
        .try_inverse()
        .unwrap_or_else(Matrix4::identity);
    imu.iter().map(|t| w0 * t * imu_from_velo).collect()
}
