//! A site's frames (`[frames]` of the tracker node's configuration; docs/wire.md §3.7): the ego
//! frame its LiDAR's boxes are in, the world frame its ego poses map into, and, where the site
//! knows where it is, a shared map frame — east-north-up at a geodetic origin that every site
//! of a deployment is given — with the site's world placed in it.

use crate::net::wire::{MapFrame, Pose};
use crate::tracking::geodesy::{EnuFrame, Geodetic};
use nalgebra::{Matrix4, Rotation3};
use serde::Deserialize;

/// `[frames]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FramesConfig {
    /// The `frame_id` a LiDAR batch must carry (its boxes' frame); another is rejected,
    /// counted `wrong_frame`.
    pub ego: String,
    /// The site's world frame: the track frames' `frame_id`, and the `pose_frame` a LiDAR
    /// batch must carry where it names one.
    pub world: String,
    /// The shared map frame; absent: the tracks are in the site's world frame only.
    pub map: Option<MapConfig>,
}

impl Default for FramesConfig {
    fn default() -> Self {
        Self {
            ego: "base_link".into(),
            world: "world".into(),
            map: None,
        }
    }
}

/// `[frames.map]`: the map frame's origin and where the site's world frame lies in it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapConfig {
    /// The map frame's name.
    #[serde(default = "map_name")]
    pub name: String,
    /// The map's origin: latitude (°), longitude (°), height above the WGS-84 ellipsoid (m).
    pub origin: [f64; 3],
    /// The origin of the site's world frame, the same way.
    pub world_origin: [f64; 3],
    /// The world frame's attitude in the east-north-up frame at its origin: roll, pitch, yaw
    /// (°; `R = Rz(yaw)·Ry(pitch)·Rx(roll)`, yaw counter-clockwise from east, as KITTI's oxts).
    #[serde(default)]
    pub world_rpy_deg: [f64; 3],
}

fn map_name() -> String {
    "map".into()
}

/// The largest distance between the map's origin and a site's world origin, m: a local
/// tangent frame is for one region (a city, a corridor), not a continent.
pub const MAX_MAP_DISTANCE_M: f64 = 200_000.0;

impl FramesConfig {
    /// Names not empty; the map's numbers finite and on the Earth, the site within
    /// [`MAX_MAP_DISTANCE_M`] of the map's origin.
    pub fn validate(&self) -> Result<(), String> {
        for (what, name) in [("ego", &self.ego), ("world", &self.world)] {
            if name.is_empty() {
                return Err(format!("[frames] {what} is empty"));
            }
        }
        let Some(m) = &self.map else { return Ok(()) };
        if m.name.is_empty() {
            return Err("[frames.map] name is empty".into());
        }
        for (what, g) in [("origin", m.origin), ("world_origin", m.world_origin)] {
            check_geodetic(what, g)?;
        }
        if !m.world_rpy_deg.iter().all(|v| v.is_finite()) {
            return Err(format!(
                "[frames.map] world_rpy_deg {:?} is not finite",
                m.world_rpy_deg
            ));
        }
        let d = m.map_from_world().fixed_view::<3, 1>(0, 3).norm();
        if d > MAX_MAP_DISTANCE_M {
            return Err(format!(
                "[frames.map] the world origin is {:.0} km from the map's, over {:.0} km",
                d / 1e3,
                MAX_MAP_DISTANCE_M / 1e3
            ));
        }
        Ok(())
    }

    /// The map frame as the track frames carry it, if there is one.
    pub fn map_frame(&self) -> Option<MapFrame> {
        self.map.as_ref().map(|m| MapFrame {
            frame_id: m.name.clone(),
            origin: m.origin,
            from_world: Pose::from_matrix(&m.map_from_world()),
        })
    }
}

/// A place a site can be ([`Geodetic::is_plausible`]).
fn check_geodetic(what: &str, [lat, lon, alt]: [f64; 3]) -> Result<(), String> {
    if !Geodetic::new(lat, lon, alt).is_plausible() {
        return Err(format!(
            "[frames.map] {what} [{lat}, {lon}, {alt}] is not a latitude, longitude and height"
        ));
    }
    Ok(())
}

impl MapConfig {
    /// The site's world frame → the map frame: the world's attitude in the east-north-up frame
    /// at its origin, then that frame into the map's (docs/wire.md §3.7).
    pub fn map_from_world(&self) -> Matrix4<f64> {
        let geo = |[lat, lon, alt]: [f64; 3]| EnuFrame::new(Geodetic::new(lat, lon, alt));
        let [roll, pitch, yaw] = self.world_rpy_deg.map(f64::to_radians);
        let attitude = Rotation3::from_euler_angles(roll, pitch, yaw).to_homogeneous();
        geo(self.origin).from_enu_of(&geo(self.world_origin)) * attitude
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector4;

    fn map(world_origin: [f64; 3], world_rpy_deg: [f64; 3]) -> MapConfig {
        MapConfig {
            name: "map".into(),
            origin: [49.011, 8.4235, 112.9],
            world_origin,
            world_rpy_deg,
        }
    }

    /// A world at the map's origin, turned by 90° (its +x points north): a point 10 m along the
    /// world's x is 10 m north in the map.
    #[test]
    fn a_world_turned_at_the_maps_origin() {
        let m = map([49.011, 8.4235, 112.9], [0.0, 0.0, 90.0]).map_from_world();
        let p = m * Vector4::new(10.0, 0.0, 0.0, 1.0);
        assert!(
            (p.xyz() - nalgebra::Vector3::new(0.0, 10.0, 0.0)).norm() < 1e-9,
            "{p}"
        );
    }

    /// The same world point placed by two sites whose world frames differ comes out at the same
    /// map point: what lets sites share tracks.
    #[test]
    fn two_sites_see_one_point_at_one_map_point() {
        let target = Geodetic::new(49.0131, 8.4262, 114.0);
        let mut seen = Vec::new();
        for (origin, rpy) in [
            ([49.0125, 8.4250, 113.5], [0.0, 0.0, 35.0]),
            ([49.0140, 8.4270, 115.0], [1.0, -2.0, -120.0]),
        ] {
            let cfg = map(origin, rpy);
            // The target in this site's world frame: ENU at its origin, then the attitude undone.
            let enu = EnuFrame::new(Geodetic::new(origin[0], origin[1], origin[2])).to_enu(&target);
            let [r, p, y] = rpy.map(f64::to_radians);
            let world = Rotation3::from_euler_angles(r, p, y).inverse() * enu;
            seen.push((cfg.map_from_world() * world.push(1.0)).xyz());
        }
        let direct = EnuFrame::new(Geodetic::new(49.011, 8.4235, 112.9)).to_enu(&target);
        for s in &seen {
            assert!((s - direct).norm() < 1e-6, "{s} vs {direct}");
        }
    }

    /// docs/wire.md §3.7's worked example, number for number.
    #[test]
    fn the_worked_example_of_the_wire_docs() {
        let m = map([49.0125, 8.4250, 113.5], [0.0, 0.0, 35.0]);
        let f = FramesConfig {
            map: Some(m),
            ..FramesConfig::default()
        };
        let frame = f.map_frame().expect("a map frame");
        let close =
            |a: &[f64], b: &[f64], tol: f64| a.iter().zip(b).all(|(x, y)| (x - y).abs() < tol);
        let t = frame.from_world.translation;
        assert!(close(&t, &[109.732, 166.819, 0.597], 1e-3), "{t:?}");
        let q = frame.from_world.rotation;
        assert!(
            close(&q, &[0.953714, -0.00001, 0.000012, 0.300715], 1e-6),
            "{q:?}"
        );
        let m = frame.from_world.to_matrix();
        let p = m * Vector4::new(20.0, 5.0, 0.0, 1.0);
        assert!(close(p.as_slice(), &[123.247, 182.387, 0.596], 1e-3), "{p}");
        let heading =
            m.fixed_view::<3, 3>(0, 0) * nalgebra::Vector3::new(0.3f64.cos(), 0.3f64.sin(), 0.0);
        let yaw = heading.y.atan2(heading.x);
        assert!((yaw - 0.910885).abs() < 1e-6, "{yaw}");
        let v = m.fixed_view::<3, 3>(0, 0) * nalgebra::Vector3::new(4.0, 0.0, 0.0);
        assert!(close(v.as_slice(), &[3.277, 2.294, 0.0], 1e-3), "{v}");
    }

    #[test]
    fn bad_map_settings_are_errors() {
        let ok = FramesConfig {
            map: Some(map([49.02, 8.43, 110.0], [0.0, 0.0, 10.0])),
            ..FramesConfig::default()
        };
        assert!(ok.validate().is_ok());
        let with = |f: &dyn Fn(&mut MapConfig)| {
            let mut c = ok.clone();
            if let Some(m) = c.map.as_mut() {
                f(m);
            }
            c.validate()
        };
        assert!(with(&|m| m.origin[0] = 91.0).is_err());
        assert!(with(&|m| m.world_origin[1] = f64::NAN).is_err());
        assert!(with(&|m| m.world_origin[2] = 2e5).is_err());
        assert!(with(&|m| m.world_rpy_deg[2] = f64::INFINITY).is_err());
        assert!(
            with(&|m| m.world_origin = [52.52, 13.40, 40.0]).is_err(),
            "Berlin"
        );
        assert!(with(&|m| m.name.clear()).is_err());
        let empty = FramesConfig {
            ego: String::new(),
            ..FramesConfig::default()
        };
        assert!(empty.validate().is_err());
    }
}
