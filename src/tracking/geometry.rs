//! Geometry: oriented 3D boxes (REP-103), 2D boxes, projection into a camera, IoUs and the
//! scaled distance of EagerMOT's first association stage.
//!
//! Frames: REP-103, x forward, y left, z up; yaw about +z; the centre of a box is its geometric
//! centre and its size is (length along the heading, width, height) in metres.
//! Parry (glam types) appears only in this module's tests, as an independent check of the
//! polygon intersection (see [`convex_intersection_area`]).

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3, Vector4};
use std::f64::consts::PI;

/// An axis-aligned rectangle, `[min x, min y]` to `[max x, max y]` (closed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

impl Rect {
    /// The square of half-side `r` around `(x, y)`.
    pub fn around(x: f64, y: f64, r: f64) -> Self {
        Self {
            min: [x - r, y - r],
            max: [x + r, y + r],
        }
    }

    /// Finite, not reversed.
    pub fn is_valid(&self) -> bool {
        (0..2).all(|k| {
            self.min[k].is_finite() && self.max[k].is_finite() && self.min[k] <= self.max[k]
        })
    }

    /// Closed intersection test (touching rectangles intersect).
    pub fn touches(&self, o: &Rect) -> bool {
        (0..2).all(|k| self.min[k] <= o.max[k] && o.min[k] <= self.max[k])
    }
}

/// An axis-aligned image box, pixels, `x1 <= x2`, `y1 <= y2`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Box2D {
    pub x1: f64,
    pub y1: f64,
    pub x2: f64,
    pub y2: f64,
}

impl Box2D {
    /// The box as a rectangle (for the spatial gate).
    pub fn rect(&self) -> Rect {
        Rect {
            min: [self.x1, self.y1],
            max: [self.x2, self.y2],
        }
    }

    pub fn new(x1: f64, y1: f64, x2: f64, y2: f64) -> Self {
        Self { x1, y1, x2, y2 }
    }

    pub fn width(&self) -> f64 {
        self.x2 - self.x1
    }

    pub fn height(&self) -> f64 {
        self.y2 - self.y1
    }

    /// Area; 0 for an empty or inverted box.
    pub fn area(&self) -> f64 {
        self.width().max(0.0) * self.height().max(0.0)
    }

    /// Area of the intersection with `o` (no "+1 pixel" convention).
    pub fn intersection(&self, o: &Box2D) -> f64 {
        let w = self.x2.min(o.x2) - self.x1.max(o.x1);
        let h = self.y2.min(o.y2) - self.y1.max(o.y1);
        if w <= 0.0 || h <= 0.0 { 0.0 } else { w * h }
    }

    /// IoU = |A ∩ B| / (|A| + |B| − |A ∩ B|); 0 when the union is empty.
    pub fn iou(&self, o: &Box2D) -> f64 {
        let i = self.intersection(o);
        let u = self.area() + o.area() - i;
        if u <= 0.0 { 0.0 } else { i / u }
    }
}

/// An oriented 3D box in REP-103: geometric centre, size (l, w, h), yaw about +z.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Box3D {
    pub center: [f64; 3],
    /// (length along the heading, width, height), metres.
    pub size: [f64; 3],
    pub yaw: f64,
}

impl Box3D {
    pub fn new(center: [f64; 3], size: [f64; 3], yaw: f64) -> Self {
        Self { center, size, yaw }
    }

    /// The footprint in the x-y plane, counter-clockwise.
    pub fn bev_corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.yaw.sin_cos();
        let (hl, hw) = (self.size[0] / 2.0, self.size[1] / 2.0);
        let [cx, cy, _] = self.center;
        let pt = |u: f64, v: f64| [cx + u * c - v * s, cy + u * s + v * c];
        [pt(hl, hw), pt(-hl, hw), pt(-hl, -hw), pt(hl, -hw)]
    }

    /// The 8 corners: the 4 footprint corners at the bottom, then the same 4 at the top.
    pub fn corners(&self) -> [[f64; 3]; 8] {
        let bev = self.bev_corners();
        let zb = self.center[2] - self.size[2] / 2.0;
        let zt = self.center[2] + self.size[2] / 2.0;
        let mut out = [[0.0; 3]; 8];
        for i in 0..4 {
            out[i] = [bev[i][0], bev[i][1], zb];
            out[i + 4] = [bev[i][0], bev[i][1], zt];
        }
        out
    }

    pub fn volume(&self) -> f64 {
        self.size[0] * self.size[1] * self.size[2]
    }

    /// The same box moved by a rigid transform (4×4, homogeneous); yaw follows the rotation's
    /// heading about z (the transforms used here are near-planar).
    pub fn transformed(&self, t: &Matrix4<f64>) -> Box3D {
        let c = t * Vector4::new(self.center[0], self.center[1], self.center[2], 1.0);
        let (s, co) = self.yaw.sin_cos();
        let d = t.fixed_view::<3, 3>(0, 0) * Vector3::new(co, s, 0.0);
        Box3D {
            center: [c[0], c[1], c[2]],
            size: self.size,
            yaw: d[1].atan2(d[0]),
        }
    }
}

/// A rigid transform for many boxes: [`Box3D::transformed`], with the rotation's heading
/// computed once when the rotation is about z alone (its third row and column are exactly
/// `(0, 0, 1)`; planar poses, as the simulator's and nuScenes' ego poses), so that a box's yaw
/// is its yaw plus that heading — the same angle up to rounding, without a sine, a cosine and
/// an arctangent per box. Other rotations take [`Box3D::transformed`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxMap {
    m: Matrix4<f64>,
    /// The heading of an upright rotation.
    heading: Option<f64>,
}

impl BoxMap {
    pub fn new(m: Matrix4<f64>) -> Self {
        let upright = m[(2, 0)] == 0.0 && m[(2, 1)] == 0.0 && m[(0, 2)] == 0.0 && m[(1, 2)] == 0.0;
        Self {
            m,
            heading: upright.then(|| m[(1, 0)].atan2(m[(0, 0)])),
        }
    }

    pub fn matrix(&self) -> &Matrix4<f64> {
        &self.m
    }

    /// The box moved by the transform.
    pub fn apply(&self, b: &Box3D) -> Box3D {
        let Some(h) = self.heading else {
            return b.transformed(&self.m);
        };
        let c = self.m * Vector4::new(b.center[0], b.center[1], b.center[2], 1.0);
        Box3D {
            center: [c[0], c[1], c[2]],
            size: b.size,
            yaw: wrap_angle(b.yaw + h),
        }
    }
}

/// Signed area of a polygon (positive when counter-clockwise).
pub fn polygon_signed_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for i in 0..n {
        let j = (i + 1) % n;
        a += p[i][0] * p[j][1] - p[j][0] * p[i][1];
    }
    a / 2.0
}

/// Area of the intersection of two convex polygons, in either winding.
///
/// Sutherland–Hodgman: `a` is clipped by each edge's half-plane of `b` (counter-clockwise,
/// points on an edge count as inside), then the shoelace area of what is left. Shared and
/// collinear edges are exact here: identical boxes give exactly their area. (parry 0.31's
/// `convex_polygons_intersection_points` returns the vertices twice for identical polygons,
/// doubling the area, so it is used only as an independent cross-check in the tests.)
pub fn convex_intersection_area(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    if a.len() < 3 || b.len() < 3 {
        return 0.0;
    }
    let ccw = polygon_signed_area(b) >= 0.0;
    let mut poly: Vec<[f64; 2]> = a.to_vec();
    let mut next: Vec<[f64; 2]> = Vec::with_capacity(a.len() + b.len());
    let n = b.len();
    for i in 0..n {
        let (p, q) = if ccw {
            (b[i], b[(i + 1) % n])
        } else {
            (b[(i + 1) % n], b[i])
        };
        // side > 0: left of p→q, inside for a counter-clockwise clipper.
        let side = |r: [f64; 2]| (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]);
        next.clear();
        let m = poly.len();
        for j in 0..m {
            let s = poly[j];
            let e = poly[(j + 1) % m];
            let (ds, de) = (side(s), side(e));
            if ds >= 0.0 {
                next.push(s);
                if de < 0.0 {
                    let t = ds / (ds - de);
                    next.push([s[0] + t * (e[0] - s[0]), s[1] + t * (e[1] - s[1])]);
                }
            } else if de >= 0.0 {
                let t = ds / (ds - de);
                next.push([s[0] + t * (e[0] - s[0]), s[1] + t * (e[1] - s[1])]);
            }
        }
        std::mem::swap(&mut poly, &mut next);
        if poly.len() < 3 {
            return 0.0;
        }
    }
    polygon_signed_area(&poly).abs()
}

/// Bird's-eye-view IoU of two oriented boxes: footprint intersection / footprint union.
pub fn iou_bev(a: &Box3D, b: &Box3D) -> f64 {
    let i = convex_intersection_area(&a.bev_corners(), &b.bev_corners());
    let u = a.size[0] * a.size[1] + b.size[0] * b.size[1] - i;
    if u <= 0.0 { 0.0 } else { i / u }
}

/// 3D IoU: footprint intersection × height overlap / union of the volumes.
pub fn iou_3d(a: &Box3D, b: &Box3D) -> f64 {
    let h_ov = ((a.center[2] + a.size[2] / 2.0).min(b.center[2] + b.size[2] / 2.0)
        - (a.center[2] - a.size[2] / 2.0).max(b.center[2] - b.size[2] / 2.0))
    .max(0.0);
    if h_ov <= 0.0 {
        return 0.0;
    }
    let i = convex_intersection_area(&a.bev_corners(), &b.bev_corners()) * h_ov;
    let u = a.volume() + b.volume() - i;
    if u <= 0.0 { 0.0 } else { i / u }
}

/// The yaw of a rotation: the angle of its x axis in the xy plane.
pub fn yaw_of_rotation(q: &nalgebra::UnitQuaternion<f64>) -> f64 {
    let x = q * Vector3::x();
    x.y.atan2(x.x)
}

/// A vector on the ground plane (x, y) turned by the rotation of the transform `m` (about +z:
/// its upper-left 2×2 block), e.g. an ego-frame velocity into the world frame.
pub fn rotate_ground(m: &Matrix4<f64>, v: [f64; 2]) -> [f64; 2] {
    [
        m[(0, 0)] * v[0] + m[(0, 1)] * v[1],
        m[(1, 0)] * v[0] + m[(1, 1)] * v[1],
    ]
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = a.rem_euclid(2.0 * PI);
    if r > PI {
        r -= 2.0 * PI;
    }
    r
}

/// The yaw difference taken modulo π, in [−π/2, π/2]: a box flipped by π is the same box.
pub fn yaw_diff_mod_pi(a: f64, b: f64) -> f64 {
    let mut d = (a - b).rem_euclid(PI);
    if d > PI / 2.0 {
        d -= PI;
    }
    d
}

/// Brings `yaw` to within π/2 of `reference`, allowing the π flip, through a properly wrapped
/// difference: the result is `reference + yaw_diff_mod_pi(yaw, reference)`.
pub fn align_yaw(yaw: f64, reference: f64) -> f64 {
    reference + yaw_diff_mod_pi(yaw, reference)
}

/// EagerMOT's scaled distance: `d = ‖ρ_i − ρ_j‖ · (2 − cos Δθ)`, with `ρ = [x, y, z, l, w, h]`
/// and Δθ the yaw difference modulo π (so the factor lies in [1, 2]).
pub fn scaled_distance(a: &Box3D, b: &Box3D) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        s += (a.center[k] - b.center[k]).powi(2) + (a.size[k] - b.size[k]).powi(2);
    }
    s.sqrt() * (2.0 - yaw_diff_mod_pi(a.yaw, b.yaw).cos())
}

/// Euclidean distance between the centres in the ground plane (x, y).
pub fn ground_distance(a: &Box3D, b: &Box3D) -> f64 {
    ((a.center[0] - b.center[0]).powi(2) + (a.center[1] - b.center[1]).powi(2)).sqrt()
}

/// A pinhole camera (built by [`Camera::new`], which precomputes from the public fields: they
/// are not to be changed afterwards): a 3×4 projection of camera-frame points (x right, y down, z forward,
/// as KITTI's rectified frame), the transform from the ego/LiDAR frame to that frame, and the
/// image size.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    pub name: String,
    /// 3×4 projection applied to homogeneous camera-frame points.
    pub projection: Matrix3x4<f64>,
    /// Ego (REP-103) → camera frame, homogeneous.
    pub cam_from_ego: Matrix4<f64>,
    pub width: f64,
    pub height: f64,
    /// The height of the ground plane in the ego frame (`z = ground_z`), where the rig tells it:
    /// the monocular estimate of image tracks uses it (docs/algorithm.md §10).
    pub ground_z: Option<f64>,
    /// projection · cam_from_ego, precomputed.
    full: Matrix3x4<f64>,
    /// The frustum planes of [`Camera::may_see`] and their normals' squared lengths,
    /// precomputed.
    planes: [(Vector4<f64>, f64); 5],
}

impl Camera {
    pub fn new(
        name: impl Into<String>,
        projection: Matrix3x4<f64>,
        cam_from_ego: Matrix4<f64>,
        width: f64,
        height: f64,
    ) -> Self {
        let full = projection * cam_from_ego;
        let row = |k: usize| full.row(k).transpose();
        let (q0, q1, q2) = (row(0), row(1), row(2));
        let planes = [q2, q0, q2 * width - q0, q1, q2 * height - q1]
            .map(|p| (p, p[0] * p[0] + p[1] * p[1] + p[2] * p[2]));
        Self {
            name: name.into(),
            projection,
            cam_from_ego,
            width,
            height,
            ground_z: None,
            full,
            planes,
        }
    }

    /// The same camera with the ground plane at `z = ground_z` in the ego frame.
    pub fn with_ground(mut self, ground_z: f64) -> Self {
        self.ground_z = ground_z.is_finite().then_some(ground_z);
        self
    }

    /// The same camera for points in another frame: `ego_from_other` maps them into the ego
    /// frame (the tracker projects its world-frame tracks with `ego_from_world`, once per
    /// camera and frame, instead of moving every box into the ego frame first).
    pub fn seen_from(&self, ego_from_other: &Matrix4<f64>) -> Camera {
        Camera::new(
            self.name.clone(),
            self.projection,
            self.cam_from_ego * ego_from_other,
            self.width,
            self.height,
        )
    }

    /// A cheap, conservative frustum test: `false` only when [`Camera::project_box`] is
    /// certainly `None`, i.e. the box's bounding sphere lies wholly behind the camera or beyond
    /// one image edge. Each test is a plane of the 3×4 matrix: depth `q₂ > 0`, `u ≥ 0` as
    /// `q₀ ≥ 0`, `u ≤ W` as `W q₂ − q₀ ≥ 0`, and the same for v; a sphere on the wrong side
    /// of one of them has every corner either behind the camera or outside that edge. The
    /// centre's signed distance `a = p·c / |n|` is compared with the radius `r` squared
    /// (`a < 0` and `a² |n|² > r² |n|²`), with a margin that only ever lets more boxes through.
    pub fn may_see(&self, b: &Box3D) -> bool {
        let c = Vector4::new(b.center[0], b.center[1], b.center[2], 1.0);
        let r2 = 0.25 * (b.size[0].powi(2) + b.size[1].powi(2) + b.size[2].powi(2));
        if !r2.is_finite() {
            return true;
        }
        self.planes.iter().all(|(p, n2)| {
            let a = p.dot(&c);
            a >= 0.0 || a * a <= r2 * n2 * (1.0 + 1e-6) + 1e-9
        })
    }

    /// The camera-frame point on the ray through pixel `uv` at depth `z` (its camera-frame z).
    /// With the projection `[M | p]`, the point `X` satisfies `M X + p = λ (u, v, 1)`; with `X_z`
    /// fixed that is three linear equations in `X_x`, `X_y` and `λ`.
    pub fn point_at_depth(&self, uv: [f64; 2], z: f64) -> Option<Vector3<f64>> {
        let m = self.projection.fixed_view::<3, 3>(0, 0);
        let p = self.projection.column(3);
        let ray = Vector3::new(uv[0], uv[1], 1.0);
        let a = Matrix3::from_columns(&[m.column(0).into(), m.column(1).into(), -ray]);
        let rhs = -p - m.column(2) * z;
        let s = a.try_inverse()? * rhs;
        Some(Vector3::new(s[0], s[1], z))
    }

    /// Projects an ego-frame point; `None` when it is not in front of the camera (depth ≤ 0).
    pub fn project_point(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let q = self.full * Vector4::new(p[0], p[1], p[2], 1.0);
        if q[2] <= 0.0 {
            return None;
        }
        Some([q[0] / q[2], q[1] / q[2]])
    }

    /// The projection of a 3D box (ego frame) into the image: min/max of the corners in front
    /// of the camera, clipped to the image. Not visible (`None`) with fewer than 4 corners in
    /// front or when the clipped box is empty.
    pub fn project_box(&self, b: &Box3D) -> Option<Box2D> {
        if !self.may_see(b) {
            return None;
        }
        self.project_corners(b)
    }

    /// [`Camera::project_box`] without the frustum test.
    fn project_corners(&self, b: &Box3D) -> Option<Box2D> {
        let (mut x1, mut y1, mut x2, mut y2) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        let mut n = 0;
        for c in b.corners() {
            if let Some([u, v]) = self.project_point(c) {
                n += 1;
                x1 = x1.min(u);
                y1 = y1.min(v);
                x2 = x2.max(u);
                y2 = y2.max(v);
            }
        }
        if n < 4 {
            return None;
        }
        self.clip(&Box2D::new(x1, y1, x2, y2))
    }

    /// The part of an image box inside the image, if any.
    pub fn clip(&self, b: &Box2D) -> Option<Box2D> {
        let bx = Box2D::new(
            b.x1.max(0.0),
            b.y1.max(0.0),
            b.x2.min(self.width),
            b.y2.min(self.height),
        );
        if !(bx.x2 > bx.x1 && bx.y2 > bx.y1) {
            return None;
        }
        Some(bx)
    }

    /// Whether an image box is near the image's left or right border (less than its own
    /// width, at least a pixel, from it): the object is leaving or entering this camera's view
    /// on the side where a neighbour's begins (a detector's box of a cut object may stop short
    /// of the border).
    pub fn near_side_border(&self, b: &Box2D) -> bool {
        let margin = b.width().max(1.0);
        b.x1 <= margin || b.x2 >= self.width - margin
    }
}

/// A deterministic uniform generator in [0, 1) for tests (xorshift64).
#[cfg(test)]
pub(crate) fn test_uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// From a sensor body frame (REP-103: x forward, y left, z up) to a camera's optical frame
/// (x right, y down, z forward).
pub fn optical_from_body() -> Matrix4<f64> {
    #[rustfmt::skip]
    let m = Matrix4::new(
        0.0, -1.0, 0.0, 0.0,
        0.0, 0.0, -1.0, 0.0,
        1.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    m
}

/// `|a − b| ≤ tol` (tests).
#[cfg(test)]
pub(crate) fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// A test camera at the ego origin, turned by `yaw` about z and looking along its +x:
/// focal length 500 px, principal point (600, 200), 1200×400 px (±50° horizontally).
#[cfg(test)]
pub(crate) fn test_camera(name: &str, yaw: f64) -> Camera {
    let (s, c) = yaw.sin_cos();
    // ego → camera body (rotation by −yaw), then body (x fwd, y left, z up) → optical.
    #[rustfmt::skip]
    let body = Matrix4::new(
        c, s, 0.0, 0.0,
        -s, c, 0.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
    );
    let optical = optical_from_body();
    #[rustfmt::skip]
    let p = Matrix3x4::new(
        500.0, 0.0, 600.0, 0.0,
        0.0, 500.0, 200.0, 0.0,
        0.0, 0.0, 1.0, 0.0,
    );
    Camera::new(name, p, optical * body, 1200.0, 400.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box is near a side border when less than its own width (at least a pixel) from it.
    #[test]
    fn boxes_near_the_side_borders() {
        let cam = test_camera("front", 0.0);
        let w = cam.width;
        for (b, near) in [
            (Box2D::new(0.0, 10.0, 30.0, 40.0), true),
            (Box2D::new(25.0, 10.0, 55.0, 40.0), true),
            (Box2D::new(35.0, 10.0, 55.0, 40.0), false),
            (Box2D::new(w - 50.0, 10.0, w - 25.0, 40.0), true),
            (Box2D::new(w - 80.0, 10.0, w - 50.0, 40.0), false),
            (Box2D::new(0.5, 10.0, 0.9, 40.0), true),
            (Box2D::new(500.0, 0.0, 520.0, 400.0), false),
        ] {
            assert_eq!(cam.near_side_border(&b), near, "{b:?}");
        }
    }

    #[test]
    fn iou2d_cases() {
        let a = Box2D::new(0.0, 0.0, 100.0, 70.0);
        assert_eq!(a.iou(&a), 1.0);
        // Shifted 25 px: 75/125.
        let b = Box2D::new(25.0, 0.0, 125.0, 70.0);
        assert!(close(a.iou(&b), 0.6, 1e-12));
        // Disjoint and touching: 0.
        assert_eq!(a.iou(&Box2D::new(200.0, 0.0, 300.0, 70.0)), 0.0);
        assert_eq!(a.iou(&Box2D::new(100.0, 0.0, 200.0, 70.0)), 0.0);
        // Nested: area ratio.
        let n = Box2D::new(10.0, 10.0, 60.0, 45.0);
        assert!(close(a.iou(&n), 50.0 * 35.0 / 7000.0, 1e-12));
    }

    #[test]
    fn iou3d_cases() {
        let a = Box3D::new([10.0, 0.0, 0.75], [3.9, 1.6, 1.5], 0.0);
        assert!(close(iou_3d(&a, &a), 1.0, 1e-12));
        // Identical rotated boxes (collinear edges everywhere).
        let r = Box3D::new([10.0, 3.0, 0.75], [3.9, 1.6, 1.5], 0.3);
        assert!(close(iou_3d(&r, &r), 1.0, 1e-12));
        assert!(close(iou_bev(&r, &r), 1.0, 1e-12));
        // Offset by (0.03, 0.04).
        let b = Box3D::new([10.03, 0.04, 0.75], [3.9, 1.6, 1.5], 0.0);
        assert!(close(iou_3d(&a, &b), 0.937046, 1e-6));
        // 4 × 2 box and the same rotated by 90°: 4 / (8 + 8 − 4) = 1/3.
        let c = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        let d = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], PI / 2.0);
        assert!(close(iou_3d(&c, &d), 1.0 / 3.0, 1e-12));
        // Height shifted by half.
        let e = Box3D::new([0.0, 0.0, 0.5], [4.0, 2.0, 1.5], 0.0);
        assert!(close(iou_3d(&c, &e), 0.5, 1e-12));
        // Disjoint, touching, nested.
        let f = Box3D::new([4.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        assert_eq!(iou_3d(&c, &f), 0.0);
        let g = Box3D::new([10.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        assert_eq!(iou_3d(&c, &g), 0.0);
        let h = Box3D::new([0.2, 0.1, 0.0], [2.0, 1.0, 1.5], 0.4);
        // Nested: the small box's volume over the large one's.
        assert!(close(iou_3d(&c, &h), 3.0 / 12.0, 1e-12));
        assert!(close(iou_3d(&h, &c), 3.0 / 12.0, 1e-12));
    }

    #[test]
    fn scaled_distance_and_flips() {
        let a = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], PI - 0.01);
        let b = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], -PI + 0.01);
        let c = Box3D::new([3.0, 4.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        // Same centre/size: distance 0 whatever the angle.
        assert_eq!(scaled_distance(&a, &b), 0.0);
        // Near ±π the yaw difference is 0.02, not 2π − 0.02.
        assert!(close(yaw_diff_mod_pi(a.yaw, b.yaw).abs(), 0.02, 1e-12));
        // Flipped by π: factor 1.
        let cf = Box3D { yaw: PI, ..c };
        let c0 = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        assert!(close(scaled_distance(&c0, &cf), 5.0, 1e-12));
        // 90°: factor 2.
        let c90 = Box3D { yaw: PI / 2.0, ..c };
        assert!(close(scaled_distance(&c0, &c90), 10.0, 1e-12));
        // align_yaw never returns an angle 2π away.
        assert!(close(align_yaw(-PI + 0.01, PI - 0.01), PI + 0.01, 1e-12));
        assert!(close(align_yaw(0.1 + PI, 0.0), 0.1, 1e-12));
        assert!(close(wrap_angle(3.0 * PI + 0.5), -PI + 0.5, 1e-12));
    }

    #[test]
    fn projection_depth_check_and_clipping() {
        // Camera looking along +x of the ego frame: cam x = −ego y, cam y = −ego z, cam z = ego x.
        let cam = test_camera("c", 0.0);
        let front = Box3D::new([10.0, 0.0, 0.0], [2.0, 2.0, 2.0], 0.0);
        let b = cam.project_box(&front).unwrap();
        // Nearest face at depth 9: ±1 m → ±500/9 px around the principal point.
        assert!(close(b.x1, 600.0 - 500.0 / 9.0, 1e-9));
        assert!(close(b.y2, 200.0 + 500.0 / 9.0, 1e-9));
        let behind = Box3D::new([-10.0, 0.0, 0.0], [2.0, 2.0, 2.0], 0.0);
        assert!(cam.project_box(&behind).is_none());
        // Straddling the image plane: only 4 corners in front, clipped to the image.
        let near = Box3D::new([0.0, 0.0, 0.0], [2.0, 2.0, 2.0], 0.0);
        let nb = cam.project_box(&near).unwrap();
        assert!(nb.x1 >= 0.0 && nb.x2 <= 1200.0 && nb.y1 >= 0.0 && nb.y2 <= 400.0);
        // Far to the side: outside the image.
        let side = Box3D::new([10.0, 100.0, 0.0], [2.0, 2.0, 2.0], 0.0);
        assert!(cam.project_box(&side).is_none());
    }

    /// A box map equals `Box3D::transformed` (up to rounding, yaw modulo 2π) for upright
    /// rotations, which take the heading shortcut, and for tilted ones, which do not.
    #[test]
    fn box_map_equals_transformed() {
        let mut rnd = test_uniform(0x6a09e667f3bcc909);
        let (mut upright, mut tilted) = (0, 0);
        for k in 0..400 {
            let tilt = if k % 2 == 0 {
                0.0
            } else {
                0.05 * (rnd() - 0.5)
            };
            let r = nalgebra::Rotation3::from_euler_angles(tilt, -tilt, (rnd() - 0.5) * 8.0);
            let t = nalgebra::Translation3::new(rnd() * 100.0, rnd() * 100.0, rnd());
            let m = nalgebra::Isometry3::from_parts(t, r.into()).to_homogeneous();
            let map = BoxMap::new(m);
            if map.heading.is_some() {
                upright += 1;
            } else {
                tilted += 1;
            }
            let b = Box3D::new(
                [rnd() * 50.0, rnd() * 50.0, rnd()],
                [4.0, 2.0, 1.5],
                (rnd() - 0.5) * 9.0,
            );
            let (a, e) = (map.apply(&b), b.transformed(&m));
            for i in 0..3 {
                assert!(close(a.center[i], e.center[i], 1e-9), "{a:?} {e:?}");
            }
            assert_eq!(a.size, e.size);
            assert!(wrap_angle(a.yaw - e.yaw).abs() < 1e-12, "{a:?} {e:?}");
            assert!(a.yaw > -PI - 1e-12 && a.yaw <= PI);
        }
        assert!(
            upright == 200 && tilted == 200,
            "{upright} upright, {tilted} tilted"
        );
    }

    /// The frustum test never hides a box that projects, and does hide most that do not.
    #[test]
    fn frustum_test_is_conservative() {
        let mut rnd = test_uniform(0x2545f4914f6cdd1d);
        for cam in [test_camera("a", 0.0), test_camera("b", 2.0)] {
            let (mut culled, mut invisible) = (0, 0);
            for _ in 0..20_000 {
                let b = Box3D::new(
                    [rnd() * 80.0 - 40.0, rnd() * 80.0 - 40.0, rnd() * 10.0 - 5.0],
                    [0.3 + 8.0 * rnd(), 0.3 + 3.0 * rnd(), 0.3 + 3.0 * rnd()],
                    rnd() * 7.0 - 3.5,
                );
                let full = cam.project_corners(&b);
                if !cam.may_see(&b) {
                    assert!(full.is_none(), "{b:?} culled but projects to {full:?}");
                    culled += 1;
                }
                invisible += usize::from(full.is_none());
            }
            assert!(
                culled * 10 >= invisible * 8,
                "{culled} culled of {invisible}"
            );
        }
    }
}

#[cfg(test)]
mod parry_cross_check {
    use super::*;
    use parry2d_f64::math::Vector2 as PVec2;
    use parry2d_f64::transformation::convex_polygons_intersection_points;

    /// Our clipping agrees with parry's on generic (non-collinear) pairs of boxes.
    #[test]
    fn agrees_with_parry_on_generic_boxes() {
        let mut rnd = test_uniform(0x9e3779b97f4a7c15);
        let mut compared = 0;
        for _ in 0..2000 {
            let a = Box3D::new(
                [rnd() * 4.0, rnd() * 4.0, 0.0],
                [1.0 + 4.0 * rnd(), 0.5 + 2.0 * rnd(), 1.0],
                (rnd() - 0.5) * 2.0 * PI,
            );
            let b = Box3D::new(
                [rnd() * 4.0, rnd() * 4.0, 0.0],
                [1.0 + 4.0 * rnd(), 0.5 + 2.0 * rnd(), 1.0],
                (rnd() - 0.5) * 2.0 * PI,
            );
            let ours = convex_intersection_area(&a.bev_corners(), &b.bev_corners());
            let pa: Vec<PVec2> = a
                .bev_corners()
                .iter()
                .map(|p| PVec2::new(p[0], p[1]))
                .collect();
            let pb: Vec<PVec2> = b
                .bev_corners()
                .iter()
                .map(|p| PVec2::new(p[0], p[1]))
                .collect();
            let mut out = Vec::new();
            convex_polygons_intersection_points(&pa, &pb, &mut out);
            let theirs = if out.len() < 3 {
                0.0
            } else {
                polygon_signed_area(&out.iter().map(|v| [v.x, v.y]).collect::<Vec<_>>()).abs()
            };
            assert!(
                (ours - theirs).abs() < 1e-9,
                "{a:?} {b:?}: {ours} vs {theirs}"
            );
            if ours > 0.0 {
                compared += 1;
            }
        }
        assert!(compared > 500, "too few overlapping pairs: {compared}");
    }
}
