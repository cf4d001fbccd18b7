//! Geodetic coordinates on the WGS-84 ellipsoid, Earth-centred Earth-fixed (ECEF) coordinates,
//! and a local east-north-up (ENU) frame at a geodetic origin: the shared map frame of sites
//! that know where they are (issue 15; docs/algorithm.md §11).
//!
//! WGS-84: semi-major axis a = 6 378 137 m, flattening f = 1 / 298.257223563, first
//! eccentricity squared e² = f (2 − f). Geodetic → ECEF is closed-form; ECEF → geodetic iterates
//! the latitude from the spherical guess (five rounds reach 1e-12 rad at any altitude a vehicle
//! or an aircraft has). ENU is the tangent plane at the origin: x east, y north, z up (REP-103's
//! ENU convention); a point 1 km away is 8 cm below the plane, which is the frame, not an error.

use nalgebra::{Matrix3, Matrix4, Vector3};

/// WGS-84 semi-major axis, m.
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared.
const E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// The largest height above or below the ellipsoid a site's origin may have, m.
pub const MAX_HEIGHT_M: f64 = 100_000.0;

/// A point given by latitude and longitude (degrees) and height above the ellipsoid (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

/// The prime-vertical radius of curvature at latitude `lat` (rad).
fn prime_vertical(lat: f64) -> f64 {
    WGS84_A / (1.0 - E2 * lat.sin().powi(2)).sqrt()
}

impl Geodetic {
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Self {
        Self {
            lat_deg,
            lon_deg,
            alt_m,
        }
    }

    /// ECEF coordinates, m.
    /// A latitude within ±90°, a longitude within ±180° and a height within ±[`MAX_HEIGHT_M`]
    /// (false for any NaN): a place a site can be.
    pub fn is_plausible(&self) -> bool {
        self.lat_deg.abs() <= 90.0
            && self.lon_deg.abs() <= 180.0
            && self.alt_m.abs() <= MAX_HEIGHT_M
    }

    pub fn to_ecef(&self) -> Vector3<f64> {
        let (lat, lon) = (self.lat_deg.to_radians(), self.lon_deg.to_radians());
        let n = prime_vertical(lat);
        let r = (n + self.alt_m) * lat.cos();
        Vector3::new(
            r * lon.cos(),
            r * lon.sin(),
            (n * (1.0 - E2) + self.alt_m) * lat.sin(),
        )
    }

    /// The point of ECEF coordinates `p` (m).
    pub fn from_ecef(p: &Vector3<f64>) -> Self {
        let lon = p.y.atan2(p.x);
        let r = p.x.hypot(p.y);
        let mut lat = p.z.atan2(r * (1.0 - E2));
        for _ in 0..5 {
            let n = prime_vertical(lat);
            lat = p.z.atan2(r * (1.0 - E2 * n / (n + height(r, p.z, lat))));
        }
        Self::new(lat.to_degrees(), lon.to_degrees(), height(r, p.z, lat))
    }
}

/// The height above the ellipsoid of the point at distance `r` from the axis and `z` along it,
/// given its latitude `lat` (rad); from `z` near the poles, where cos φ vanishes.
fn height(r: f64, z: f64, lat: f64) -> f64 {
    let n = prime_vertical(lat);
    if lat.cos().abs() > 1e-9 {
        r / lat.cos() - n
    } else {
        z.abs() / lat.sin().abs() - n * (1.0 - E2)
    }
}

/// A local east-north-up frame at a geodetic origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnuFrame {
    pub origin: Geodetic,
    origin_ecef: Vector3<f64>,
    /// ENU ← ECEF rotation.
    enu_from_ecef: Matrix3<f64>,
}

impl EnuFrame {
    pub fn new(origin: Geodetic) -> Self {
        let (lat, lon) = (origin.lat_deg.to_radians(), origin.lon_deg.to_radians());
        let (sp, cp) = lat.sin_cos();
        let (sl, cl) = lon.sin_cos();
        #[rustfmt::skip]
        let enu_from_ecef = Matrix3::new(
            -sl, cl, 0.0,
            -sp * cl, -sp * sl, cp,
            cp * cl, cp * sl, sp,
        );
        Self {
            origin,
            origin_ecef: origin.to_ecef(),
            enu_from_ecef,
        }
    }

    /// The ENU coordinates (east, north, up; m) of a geodetic point.
    pub fn to_enu(&self, g: &Geodetic) -> Vector3<f64> {
        self.enu_from_ecef * (g.to_ecef() - self.origin_ecef)
    }

    /// The geodetic point at ENU coordinates `p` (m).
    pub fn to_geodetic(&self, p: &Vector3<f64>) -> Geodetic {
        Geodetic::from_ecef(&(self.enu_from_ecef.transpose() * p + self.origin_ecef))
    }

    /// The rigid transform (4×4) from `other`'s ENU coordinates to this frame's, through ECEF:
    /// `p = R (Rₒᵀ pₒ + oₒ − o)`, exact (the turn between the two frames' north, the meridians'
    /// convergence, included).
    pub fn from_enu_of(&self, other: &EnuFrame) -> Matrix4<f64> {
        let r = self.enu_from_ecef * other.enu_from_ecef.transpose();
        let t = self.enu_from_ecef * (other.origin_ecef - self.origin_ecef);
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&t);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_equator_and_the_pole_sit_where_wgs84_puts_them() {
        let p = Geodetic::new(0.0, 0.0, 0.0).to_ecef();
        assert!((p - Vector3::new(WGS84_A, 0.0, 0.0)).norm() < 1e-6, "{p}");
        let p = Geodetic::new(0.0, 90.0, 100.0).to_ecef();
        assert!(
            (p - Vector3::new(0.0, WGS84_A + 100.0, 0.0)).norm() < 1e-6,
            "{p}"
        );
        // The semi-minor axis b = a (1 − f) = 6 356 752.314 245 m.
        let p = Geodetic::new(90.0, 0.0, 0.0).to_ecef();
        assert!((p.z - 6_356_752.314_245).abs() < 1e-5, "{p}");
    }

    #[test]
    fn geodetic_to_ecef_and_back_is_exact_to_the_millimetre() {
        for (lat, lon, alt) in [
            (49.011, 8.4235, 112.9),
            (-33.87, 151.21, 5.0),
            (89.999, -120.0, 3000.0),
            (-89.5, 10.0, -50.0),
            (0.0, 179.9, 10_000.0),
            (45.0, -0.001, 0.0),
        ] {
            let g = Geodetic::new(lat, lon, alt);
            let back = Geodetic::from_ecef(&g.to_ecef());
            assert!((back.lat_deg - lat).abs() < 1e-10, "{g:?} {back:?}");
            assert!((back.lon_deg - lon).abs() < 1e-10, "{g:?} {back:?}");
            assert!((back.alt_m - alt).abs() < 1e-3, "{g:?} {back:?}");
        }
    }

    #[test]
    fn one_enu_frame_into_another_agrees_with_the_geodetic_round_trip() {
        let map = EnuFrame::new(Geodetic::new(49.011, 8.4235, 112.9));
        let site = EnuFrame::new(Geodetic::new(49.0312, 8.4011, 118.0));
        let m = map.from_enu_of(&site);
        for p in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(120.0, -40.0, 1.5),
            Vector3::new(-800.0, 950.0, -3.0),
        ] {
            let via_geodetic = map.to_enu(&site.to_geodetic(&p));
            let via_matrix = (m * p.push(1.0)).xyz();
            assert!((via_geodetic - via_matrix).norm() < 1e-6, "{p}");
        }
        // The site's origin sits about 2.25 km north and 1.64 km west of the map's; the two
        // frames' north differ by the meridians' convergence, Δλ sin φ ≈ 3.0e-4 rad.
        let o = (m * Vector3::zeros().push(1.0)).xyz();
        assert!(
            (o.y - 2_246.0).abs() < 5.0 && (o.x + 1_637.0).abs() < 5.0,
            "{o}"
        );
        let turn = m[(1, 0)].atan2(m[(0, 0)]);
        let expected = (8.4011f64 - 8.4235).to_radians() * 49.02f64.to_radians().sin();
        assert!((turn - expected).abs() < 1e-5, "{turn} {expected}");
        assert!((m.fixed_view::<3, 3>(0, 0).determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn enu_axes_point_east_north_and_up() {
        let o = Geodetic::new(49.011, 8.4235, 112.9);
        let f = EnuFrame::new(o);
        assert!(f.to_enu(&o).norm() < 1e-6);
        let up = f.to_enu(&Geodetic::new(o.lat_deg, o.lon_deg, o.alt_m + 10.0));
        assert!((up - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-6, "{up}");
        // 0.001° north: the arc of the meridian's radius of curvature M = a (1 − e²) /
        // (1 − e² sin² φ)^1.5, plus the height (the chord is shorter by far less than 1 mm).
        let phi = o.lat_deg.to_radians();
        let m = WGS84_A * (1.0 - E2) / (1.0 - E2 * phi.sin().powi(2)).powf(1.5);
        let n = f.to_enu(&Geodetic::new(o.lat_deg + 0.001, o.lon_deg, o.alt_m));
        assert!(
            (n.y - (m + o.alt_m) * 0.001f64.to_radians()).abs() < 1e-3,
            "{n}"
        );
        assert!(n.x.abs() < 1e-6 && n.z.abs() < 0.01, "{n}");
        // 0.001° east: the parallel's radius (N + h) cos φ.
        let e = f.to_enu(&Geodetic::new(o.lat_deg, o.lon_deg + 0.001, o.alt_m));
        let east = (prime_vertical(phi) + o.alt_m) * phi.cos() * 0.001f64.to_radians();
        assert!((e.x - east).abs() < 1e-3 && e.y.abs() < 0.01, "{e}");
        // And back.
        let p = Vector3::new(-350.0, 1200.0, 4.0);
        let back = f.to_enu(&f.to_geodetic(&p));
        assert!((back - p).norm() < 1e-6, "{back}");
    }
}
