//! A 3D box from one image box (docs/algorithm.md §10): the estimate of an image-first track,
//! a weak measurement for its Kalman filter.
//!
//! Two estimates of the depth of the box's centre (along the camera's optical axis), combined by
//! their variances:
//! - **from the box's height**: an object of height `h` at depth `z` in front of a pinhole camera
//!   of focal length `f_y` (pixels) is `f_y · h / z` pixels tall. The tallest part of a box is its
//!   nearest face, so that depth is the near face's; the centre lies about a quarter of `l + w`
//!   (half the mean horizontal extent) further. Its standard deviation is `depth_sigma` of the
//!   depth: the spread of the class's heights around the prior and the box's noise.
//! - **from the ground plane**, where the camera knows it (`Camera::ground_z`, from the rig): the
//!   ray through the middle of the box's bottom edge meets the ground where the object stands.
//!   This holds for any pitch of the camera and needs no size. A bottom edge off by `δv` pixels
//!   moves the point by `z² δv / (f_y H)` for a camera `H` above the ground; with `δv =
//!   edge_sigma · f_y h / z`, the standard deviation is `edge_sigma · h / H` of the depth.
//!
//! The bearing is the ray through the box's centre, followed to that depth (the centre's height
//! is `ground_z + h/2` where the ground is known). Size: the class's prior; yaw: along the ray
//! (unknown from one box: the tracker replaces it by the direction of motion once the track
//! moves). Both ground-plane axes get the depth's variance (the ray's direction in the world is
//! arbitrary); the height, the size and the yaw as the prior allows.
//!
//! A box cut by the image's bottom edge gives no estimate; one cut by the top has no height, and
//! only the ground estimate.

use crate::tracking::config::ImageTracks;
use crate::tracking::geometry::{Box2D, Box3D, Camera};
use nalgebra::{Matrix4, Vector3};

/// Closer to the image's top or bottom edge than this (pixels), a box is taken as cut by it.
const EDGE_PX: f64 = 1.0;
/// Boxes lower than this (pixels) give no estimate.
const MIN_HEIGHT_PX: f64 = 2.0;
/// Variance of the yaw along the ray, rad²: next to no information.
const YAW_VARIANCE: f64 = 1.0;
/// The size prior's relative standard deviation.
const SIZE_SIGMA: f64 = 0.1;
/// A camera less than this above the ground (metres) does not use it.
const MIN_CAMERA_HEIGHT: f64 = 0.2;

/// An estimate of the 3D box of an object seen in one camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonoEstimate {
    /// The box in the ego frame (the cameras' calibration frame).
    pub ego: Box3D,
    /// The centre's depth along the camera's optical axis, metres.
    pub depth: f64,
    /// Variances of `x, y, z, θ, l, w, h` as a measurement.
    pub variance: [f64; 7],
}

/// A depth and its variance.
type Depth = (f64, f64);

/// The estimate of the object in `b` (an image box of camera `cam`) for a class's prior;
/// `None` when the box is cut by the image's bottom, too small, or the geometry is degenerate.
pub fn estimate(cam: &Camera, b: &Box2D, prior: &ImageTracks) -> Option<MonoEstimate> {
    let h_px = b.height();
    if h_px.is_nan() || h_px < MIN_HEIGHT_PX || b.y2 >= cam.height - EDGE_PX {
        return None;
    }
    let [l, w, h] = prior.size;
    let ego_from_cam = cam.cam_from_ego.try_inverse()?;
    // The camera's centre in the ego frame.
    let origin: Vector3<f64> = ego_from_cam.fixed_view::<3, 1>(0, 3).into();
    let uc = (b.x1 + b.x2) / 2.0;
    let by_height = (b.y1 > EDGE_PX).then(|| {
        let z = cam.projection[(1, 1)].abs() * h / h_px + (l + w) / 4.0;
        (z, (prior.depth_sigma * z).powi(2))
    });
    let by_ground = ground_depth(cam, &ego_from_cam, &origin, [uc, b.y2], prior);
    let (depth, var) = combine(by_height, by_ground)?;
    let at = cam.point_at_depth([uc, (b.y1 + b.y2) / 2.0], depth)?;
    let mut centre = (ego_from_cam * at.push(1.0)).xyz();
    if let (Some(g), Some(_)) = (cam.ground_z, by_ground) {
        centre[2] = g + h / 2.0;
    }
    let yaw = (centre[1] - origin[1]).atan2(centre[0] - origin[0]);
    let size_var = |s: f64| (SIZE_SIGMA * s).powi(2);
    let est = MonoEstimate {
        ego: Box3D::new([centre[0], centre[1], centre[2]], prior.size, yaw),
        depth,
        variance: [
            var,
            var,
            0.01 * var + 0.01,
            YAW_VARIANCE,
            size_var(l),
            size_var(w),
            size_var(h),
        ],
    };
    (centre.iter().all(|v| v.is_finite()) && depth > 0.0 && var.is_finite()).then_some(est)
}

/// The depth of the box's centre from where the ray through its bottom edge `uv` meets the
/// ground, and its variance; `None` without a ground, with a camera (its centre `origin`, ego
/// frame) below or on it, or a ray that does not go down.
fn ground_depth(
    cam: &Camera,
    ego_from_cam: &Matrix4<f64>,
    origin: &Vector3<f64>,
    uv: [f64; 2],
    prior: &ImageTracks,
) -> Option<Depth> {
    let ground = cam.ground_z?;
    let above = origin[2] - ground;
    if above < MIN_CAMERA_HEIGHT {
        return None;
    }
    // The point of the ray at depth 1: the ray meets the ground at depth t.
    let unit = (ego_from_cam * cam.point_at_depth(uv, 1.0)?.push(1.0)).xyz();
    let down = origin[2] - unit[2];
    if down.is_nan() || down <= 0.0 {
        return None;
    }
    let [l, w, h] = prior.size;
    let z = above / down + (l + w) / 4.0;
    let sd = prior.edge_sigma * h / above * z;
    z.is_finite().then_some((z, sd * sd))
}

/// The inverse-variance combination of the depths there are.
fn combine(a: Option<Depth>, b: Option<Depth>) -> Option<Depth> {
    match (a, b) {
        (Some((za, va)), Some((zb, vb))) if va > 0.0 && vb > 0.0 => {
            let v = 1.0 / (1.0 / va + 1.0 / vb);
            Some((v * (za / va + zb / vb), v))
        }
        (Some(d), None) | (None, Some(d)) => Some(d),
        (Some(d), Some(_)) => Some(d),
        (None, None) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::geometry::{close, test_camera};

    fn car() -> ImageTracks {
        ImageTracks {
            size: [4.5, 1.9, 1.6],
            min_hits: 3,
            depth_sigma: 0.1,
            edge_sigma: 0.05,
            min_depth: 0.0,
            handover_sigmas: 0.0,
        }
    }

    /// A box's own projection gives back its centre to a tenth of its distance or better, and
    /// the variances grow with it.
    #[test]
    fn the_projection_of_a_box_gives_back_its_place() {
        let prior = car();
        let mut last_var = 0.0;
        for (cam, yaw_cam) in [
            (test_camera("front", 0.0), 0.0),
            (test_camera("left", 1.0), 1.0),
        ] {
            for dist in [10.0, 30.0, 60.0, 90.0] {
                for bearing in [-0.3, 0.0, 0.25] {
                    let a = yaw_cam + bearing;
                    let truth =
                        Box3D::new([dist * f64::cos(a), dist * f64::sin(a), 0.0], prior.size, a);
                    let Some(b) = cam.project_box(&truth) else {
                        continue;
                    };
                    let e = estimate(&cam, &b, &prior).unwrap();
                    let err = ((e.ego.center[0] - truth.center[0]).powi(2)
                        + (e.ego.center[1] - truth.center[1]).powi(2))
                    .sqrt();
                    assert!(err < 0.1 * dist, "{dist} m, {bearing}: {e:?} vs {truth:?}");
                    assert!(close(e.ego.yaw.sin(), a.sin(), 0.05), "{e:?}");
                    if bearing == 0.0 && yaw_cam == 0.0 {
                        assert!(e.variance[0] > last_var);
                        last_var = e.variance[0];
                    }
                }
            }
        }
    }

    /// Where the rig gives the ground, the depth no longer follows a wrong height prior: an
    /// object taller than the prior is placed too near from its height alone, about right from
    /// the ground; a larger `edge_sigma` weighs the ground less.
    #[test]
    fn the_ground_plane_corrects_a_wrong_height_prior() {
        let prior = car();
        // The camera 2 m above the road, the object standing on it.
        let tall = Box3D::new([60.0, 0.0, -1.0], [4.5, 1.9, 2.0], 0.0);
        let without = test_camera("front", 0.0);
        let with = without.clone().with_ground(-2.0);
        let b = without.project_box(&tall).unwrap();
        let err = |e: &MonoEstimate| (e.ego.center[0] - tall.center[0]).abs();
        let alone = estimate(&without, &b, &prior).unwrap();
        let grounded = estimate(&with, &b, &prior).unwrap();
        assert!(err(&alone) > 8.0, "{alone:?}");
        assert!(
            err(&grounded) < 0.5 * err(&alone),
            "{grounded:?} vs {alone:?}"
        );
        assert!(grounded.variance[0] < alone.variance[0]);
        assert!(close(
            grounded.ego.center[2],
            -2.0 + prior.size[2] / 2.0,
            1e-9
        ));
        let loose = ImageTracks {
            edge_sigma: 0.5,
            ..prior
        };
        let weak = estimate(&with, &b, &loose).unwrap();
        assert!(err(&weak) > err(&grounded), "{weak:?} vs {grounded:?}");
        // Cut by the top, the ground alone still places it.
        let cut = Box2D { y1: 0.0, ..b };
        assert!(estimate(&with, &cut, &prior).is_some());
    }

    #[test]
    fn boxes_cut_by_the_image_or_too_small_give_none() {
        let cam = test_camera("front", 0.0);
        let prior = car();
        // Cut by the top, without a ground: no height, no estimate.
        assert!(estimate(&cam, &Box2D::new(100.0, 0.0, 200.0, 80.0), &prior).is_none());
        let bottom = cam.height;
        assert!(estimate(&cam, &Box2D::new(100.0, 50.0, 200.0, bottom), &prior).is_none());
        assert!(estimate(&cam, &Box2D::new(100.0, 50.0, 200.0, 51.0), &prior).is_none());
        assert!(estimate(&cam, &Box2D::new(100.0, 50.0, 200.0, 90.0), &prior).is_some());
    }
}
