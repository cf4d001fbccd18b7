//! The constant-velocity Kalman filter of a track's 3D state.
//!
//! State `[x, y, z, θ, l, w, h, vx, vy, vz]` (velocity in m/s), measurement
//! `[x, y, z, θ, l, w, h]`, `H = [I₇ | 0]`. The reference's numbers are per frame
//! (`P0 = diag(10 ×7, 10 000 ×3)`, `Q = diag(1 ×7, 0.01 ×3)`, `R = 0.01 · I₇`); here they are
//! taken at the nominal frame period `T` and the filter uses the real time step `dt`:
//! `F = I + dt · E` (E moves velocity into position), `Q(dt) = Q_frame · dt/T` with the velocity
//! entries converted to (m/s)² (÷ T²), and `P0`'s velocity entries likewise. At `dt = T` this is
//! the frame-based filter with its velocity expressed per second.
//!
//! With diagonal `P0`, `Q` and `R` and this `F`, the covariance never couples more than a position
//! and its own velocity: it is block-diagonal, three 2×2 blocks `(x, vx)`, `(y, vy)`, `(z, vz)`
//! and four variances `θ, l, w, h`. The filter keeps those blocks only and runs seven small
//! filters instead of one 10×10 one; the result is the full filter's to rounding (a test below
//! runs the dense 10×10 equations beside it).

use crate::tracking::config::KalmanParams;
use crate::tracking::geometry::{Box3D, align_yaw, wrap_angle};
use nalgebra::{SMatrix, SVector};

pub type State = SVector<f64, 10>;
pub type Cov = SMatrix<f64, 10, 10>;
pub type Meas = SVector<f64, 7>;

/// The covariance of one position coordinate and its velocity: `[[xx, xv], [xv, vv]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisCov {
    xx: f64,
    xv: f64,
    vv: f64,
}

/// One track's filter: the state and its (block-diagonal) covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanFilter {
    pub x: State,
    /// Position/velocity blocks, x, y, z.
    axes: [AxisCov; 3],
    /// Variances of θ, l, w, h.
    shape: [f64; 4],
}

/// The filter's noise model, converted once from [`KalmanParams`] for a nominal period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanModel {
    p0_state: f64,
    p0_vel: f64,
    /// Per second.
    q_state_rate: f64,
    q_vel_rate: f64,
    r: f64,
}

impl KalmanModel {
    pub fn new(k: &KalmanParams, frame_period: f64) -> Self {
        let t = frame_period;
        Self {
            p0_state: k.p0_state,
            p0_vel: k.p0_velocity / (t * t),
            q_state_rate: k.q_state / t,
            q_vel_rate: k.q_velocity / (t * t) / t,
            r: k.r,
        }
    }
}

/// The measurement vector of a box.
pub fn measurement(b: &Box3D) -> Meas {
    Meas::from([
        b.center[0],
        b.center[1],
        b.center[2],
        b.yaw,
        b.size[0],
        b.size[1],
        b.size[2],
    ])
}

/// The gain of a scalar measurement of variance `p` with noise `r`; `None` when `p + r` is not
/// a positive finite number (the innovation covariance is not invertible).
fn gain(p: f64, r: f64) -> Option<f64> {
    let s = p + r;
    (s > 0.0 && s.is_finite()).then(|| p / s)
}

impl KalmanFilter {
    /// A new filter at a detected box, velocity 0, covariance `P0`.
    pub fn new(model: &KalmanModel, b: &Box3D) -> Self {
        Self::with_variances(model, b, &[model.p0_state; 7])
    }

    /// A new filter at a box, velocity 0 (variance `P0`'s), with the given variances of
    /// `x, y, z, θ, l, w, h` (a weak measurement: an estimate from the image alone).
    pub fn with_variances(model: &KalmanModel, b: &Box3D, var: &[f64; 7]) -> Self {
        let mut x = State::zeros();
        x.fixed_rows_mut::<7>(0).copy_from(&measurement(b));
        let axis = |xx: f64| AxisCov {
            xx,
            xv: 0.0,
            vv: model.p0_vel,
        };
        Self {
            x,
            axes: [axis(var[0]), axis(var[1]), axis(var[2])],
            shape: [var[3], var[4], var[5], var[6]],
        }
    }

    /// The same filter with the velocity `v` (x, y, m/s) of standard deviation `sigma` (m/s)
    /// instead of its own.
    pub fn with_velocity(mut self, v: [f64; 2], sigma: f64) -> Self {
        for (k, vk) in v.into_iter().enumerate() {
            self.x[7 + k] = vk;
            self.axes[k].vv = sigma * sigma;
        }
        self
    }

    /// The box of the current state.
    pub fn state_box(&self) -> Box3D {
        let x = &self.x;
        Box3D::new([x[0], x[1], x[2]], [x[4], x[5], x[6]], x[3])
    }

    /// The variances of the position (x, y, z; m²).
    pub fn position_variance(&self) -> [f64; 3] {
        [self.axes[0].xx, self.axes[1].xx, self.axes[2].xx]
    }

    /// Velocity, m/s.
    pub fn velocity(&self) -> [f64; 3] {
        [self.x[7], self.x[8], self.x[9]]
    }

    /// The full 10×10 covariance `P`.
    pub fn covariance(&self) -> Cov {
        let mut p = Cov::zeros();
        for (k, a) in self.axes.iter().enumerate() {
            p[(k, k)] = a.xx;
            p[(k, 7 + k)] = a.xv;
            p[(7 + k, k)] = a.xv;
            p[(7 + k, 7 + k)] = a.vv;
        }
        for (i, v) in self.shape.iter().enumerate() {
            p[(3 + i, 3 + i)] = *v;
        }
        p
    }

    /// Predicts `dt` seconds ahead: `x ← F x`, `P ← F P Fᵀ + Q(dt)`.
    pub fn predict(&mut self, model: &KalmanModel, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        for (k, a) in self.axes.iter_mut().enumerate() {
            self.x[k] += dt * self.x[7 + k];
            // F = [[1, dt], [0, 1]] on (position, velocity).
            a.xx += dt * (2.0 * a.xv + dt * a.vv) + model.q_state_rate * dt;
            a.xv += dt * a.vv;
            a.vv += model.q_vel_rate * dt;
        }
        for v in &mut self.shape {
            *v += model.q_state_rate * dt;
        }
        self.x[3] = wrap_angle(self.x[3]);
    }

    /// Updates with a measured box. The box's yaw is first brought to within π/2 of the
    /// state's (allowing the π flip); the covariance update is in Joseph form,
    /// `P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ`. Returns false (and leaves the filter as it was)
    /// when the innovation covariance is not invertible.
    pub fn update(&mut self, model: &KalmanModel, b: &Box3D) -> bool {
        self.update_with_noise(b, &[model.r; 7])
    }

    /// As [`KalmanFilter::update`] with the measurement noise of each of `x, y, z, θ, l, w, h`
    /// given (`R` diagonal): a weak measurement has large ones.
    pub fn update_with_noise(&mut self, b: &Box3D, noise: &[f64; 7]) -> bool {
        let mut z = measurement(b);
        z[3] = align_yaw(z[3], self.x[3]);
        let (mut ka, mut ks) = ([0.0; 3], [0.0; 4]);
        for (k, (g, a)) in ka.iter_mut().zip(&self.axes).enumerate() {
            let Some(v) = gain(a.xx, noise[k]) else {
                return false;
            };
            *g = v;
        }
        for (k, (g, v)) in ks.iter_mut().zip(&self.shape).enumerate() {
            let Some(v) = gain(*v, noise[3 + k]) else {
                return false;
            };
            *g = v;
        }
        for (k, (a, k1)) in self.axes.iter_mut().zip(ka).enumerate() {
            let r = noise[k];
            // K = [k1, k2] = [xx, xv] / (xx + r).
            let k2 = a.xv / (a.xx + r);
            let y = z[k] - self.x[k];
            self.x[k] += k1 * y;
            self.x[7 + k] += k2 * y;
            // Joseph form with I − KH = [[1 − k1, 0], [−k2, 1]].
            let g = 1.0 - k1;
            let AxisCov { xx, xv, vv } = *a;
            a.xx = g * g * xx + k1 * k1 * r;
            a.xv = g * (xv - k2 * xx) + k1 * k2 * r;
            a.vv = vv - 2.0 * k2 * xv + k2 * k2 * (xx + r);
        }
        for (i, (v, k)) in self.shape.iter_mut().zip(ks).enumerate() {
            self.x[3 + i] += k * (z[3 + i] - self.x[3 + i]);
            let g = 1.0 - k;
            *v = g * g * *v + k * k * noise[3 + i];
        }
        self.x[3] = wrap_angle(self.x[3]);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> KalmanModel {
        KalmanModel::new(&KalmanParams::default(), 0.1)
    }

    /// A measurement's own noise weighs it: with the model's `r` it is the ordinary update; a
    /// large noise moves the state little; the initial variances are the ones given.
    #[test]
    fn per_measurement_noise_and_initial_variances() {
        let m = model();
        let b = Box3D::new([1.0, 2.0, 0.5], [4.0, 2.0, 1.5], 0.3);
        let z = Box3D::new([3.0, 2.0, 0.5], [4.0, 2.0, 1.5], 0.3);
        let mut a = KalmanFilter::new(&m, &b);
        let mut same = a.clone();
        a.update(&m, &z);
        same.update_with_noise(&z, &[m.r; 7]);
        assert_eq!(a, same);
        let mut weak = KalmanFilter::new(&m, &b);
        weak.update_with_noise(&z, &[1e6; 7]);
        assert!(
            weak.x[0] - 1.0 < 1e-3 && a.x[0] > 2.9,
            "{} {}",
            weak.x[0],
            a.x[0]
        );
        let v = KalmanFilter::with_variances(&m, &b, &[4.0, 5.0, 6.0, 0.1, 0.2, 0.3, 0.4]);
        let p = v.covariance();
        assert_eq!(
            [p[(0, 0)], p[(1, 1)], p[(2, 2)], p[(6, 6)]],
            [4.0, 5.0, 6.0, 0.4]
        );
        assert_eq!(p[(7, 7)], KalmanFilter::new(&m, &b).covariance()[(7, 7)]);
    }

    #[test]
    fn predict_and_update_match_hand_computation() {
        let m = model();
        let b = Box3D::new([1.0, 2.0, 0.5], [4.0, 2.0, 1.5], 0.3);
        let mut kf = KalmanFilter::new(&m, &b);
        // Velocity variance in (m/s)²: 10 000 / 0.1².
        assert!((kf.covariance()[(7, 7)] - 1.0e6).abs() < 1e-6);
        kf.predict(&m, 0.1);
        // P[x,x] = 10 + dt²·1e6 + 1 = 10 + 10 000 + 1; P[x,vx] = dt·1e6 = 1e5.
        assert!((kf.covariance()[(0, 0)] - 10_011.0).abs() < 1e-6);
        assert!((kf.covariance()[(0, 7)] - 1.0e5).abs() < 1e-6);
        // P[vx,vx] = 1e6 + 0.01/0.01 = 1e6 + 1.
        assert!((kf.covariance()[(7, 7)] - 1_000_001.0).abs() < 1e-6);
        // P[θ,θ] = 10 + 1.
        assert!((kf.covariance()[(3, 3)] - 11.0).abs() < 1e-9);
        // Update with x measured 1 m ahead: gain on x = Pxx / (Pxx + r).
        let mut z = b;
        z.center[0] += 1.0;
        assert!(kf.update(&m, &z));
        let g = 10_011.0 / (10_011.0 + 0.01);
        assert!((kf.x[0] - (1.0 + g)).abs() < 1e-9);
        // Velocity gain: P[vx,x] / S = 1e5 / 10 011.01 per metre of innovation.
        assert!((kf.x[7] - 1.0e5 / 10_011.01).abs() < 1e-6);
        // Posterior variance of x: Pxx·r/(Pxx + r) (Joseph form gives the same).
        assert!((kf.covariance()[(0, 0)] - 10_011.0 * 0.01 / 10_011.01).abs() < 1e-9);
    }

    #[test]
    fn real_time_step_equals_frame_based_filter() {
        // Two predictions of dt = T/2 move the mean like one of dt = T.
        let m = model();
        let b = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        let mut a = KalmanFilter::new(&m, &b);
        a.x[7] = 10.0;
        let mut c = a.clone();
        a.predict(&m, 0.1);
        c.predict(&m, 0.05);
        c.predict(&m, 0.05);
        assert!((a.x[0] - 1.0).abs() < 1e-12 && (c.x[0] - 1.0).abs() < 1e-12);
        // A dropped frame: dt = 2T moves twice as far.
        let mut d = KalmanFilter::new(&m, &b);
        d.x[7] = 10.0;
        d.predict(&m, 0.2);
        assert!((d.x[0] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn yaw_flip_is_absorbed() {
        let m = model();
        let b = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 3.1);
        let mut kf = KalmanFilter::new(&m, &b);
        kf.predict(&m, 0.1);
        // The same box measured flipped by π and across the ±π seam.
        let z = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 3.1 - std::f64::consts::PI);
        kf.update(&m, &z);
        assert!((kf.x[3] - 3.1).abs() < 1e-9, "{}", kf.x[3]);
        let z = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], -3.1);
        kf.update(&m, &z);
        let d = crate::tracking::geometry::wrap_angle(kf.x[3] - 3.15);
        assert!(d.abs() < 0.05, "{}", kf.x[3]);
    }

    /// The dense 10×10 filter (the reference's equations as written).
    fn dense_predict(x: &mut State, p: &mut Cov, m: &KalmanModel, dt: f64) {
        let mut f = Cov::identity();
        let mut q = Cov::zeros();
        for k in 0..3 {
            f[(k, 7 + k)] = dt;
            q[(7 + k, 7 + k)] = m.q_vel_rate * dt;
        }
        for i in 0..7 {
            q[(i, i)] = m.q_state_rate * dt;
        }
        *x = f * *x;
        *p = f * *p * f.transpose() + q;
    }

    fn dense_update(x: &mut State, p: &mut Cov, m: &KalmanModel, z: &Meas) {
        let mut h = SMatrix::<f64, 7, 10>::zeros();
        for i in 0..7 {
            h[(i, i)] = 1.0;
        }
        let r = SMatrix::<f64, 7, 7>::identity() * m.r;
        let s = h * *p * h.transpose() + r;
        let k = *p * h.transpose() * s.try_inverse().unwrap();
        *x += k * (z - h * *x);
        let ikh = Cov::identity() - k * h;
        *p = ikh * *p * ikh.transpose() + k * r * k.transpose();
    }

    #[test]
    fn block_filter_equals_the_dense_one() {
        let params = KalmanParams {
            p0_state: 3.0,
            p0_velocity: 50.0,
            q_state: 0.7,
            q_velocity: 0.2,
            r: 0.4,
            detection_velocity_sigma: None,
        };
        let m = KalmanModel::new(&params, 0.5);
        let b = Box3D::new([1.0, -2.0, 0.5], [4.0, 2.0, 1.5], 0.3);
        let mut kf = KalmanFilter::new(&m, &b);
        let (mut x, mut p) = (kf.x, kf.covariance());
        for step in 0..12 {
            let dt = 0.25 + 0.1 * f64::from(step % 4);
            kf.predict(&m, dt);
            dense_predict(&mut x, &mut p, &m, dt);
            if step % 3 != 2 {
                let t = f64::from(step);
                let z = Box3D::new(
                    [1.0 + 2.0 * t, -2.0 + 0.5 * t, 0.5 + 0.01 * t],
                    [4.0 + 0.1 * t.sin(), 2.0, 1.5],
                    0.3 + 0.02 * t,
                );
                assert!(kf.update(&m, &z));
                dense_update(&mut x, &mut p, &m, &measurement(&z));
            }
            let dp = (kf.covariance() - p).abs().max() / p.abs().max();
            let dx = (kf.x - x).abs().max();
            assert!(dp < 1e-12 && dx < 1e-9, "step {step}: dP {dp:e}, dx {dx:e}");
        }
    }

    #[test]
    fn a_filter_started_with_a_velocity_predicts_along_it() {
        let m = model();
        let b = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        let mut kf = KalmanFilter::new(&m, &b).with_velocity([30.0, -2.0], 0.5);
        assert_eq!(kf.covariance()[(7, 7)], 0.25);
        kf.predict(&m, 0.5);
        let c = kf.state_box().center;
        assert!(
            (c[0] - 15.0).abs() < 1e-9 && (c[1] + 1.0).abs() < 1e-9,
            "{c:?}"
        );
    }

    #[test]
    fn a_non_invertible_innovation_leaves_the_filter_unchanged() {
        let params = KalmanParams {
            r: -10.0,
            ..KalmanParams::default()
        };
        let m = KalmanModel::new(&params, 0.1);
        let b = Box3D::new([0.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        let mut kf = KalmanFilter::new(&m, &b);
        let before = kf.clone();
        let z = Box3D::new([1.0, 0.0, 0.0], [4.0, 2.0, 1.5], 0.0);
        assert!(!kf.update(&m, &z));
        assert_eq!(kf, before);
    }
}
