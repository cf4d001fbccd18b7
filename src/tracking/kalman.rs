//! The constant-velocity Kalman filter of a track's 3D state.
//!
//! State `[x, y, z, θ, l, w, h, vx, vy, vz]` (velocity in m/s), measurement
//! `[x, y, z, θ, l, w, h]`, `H = [I₇ | 0]`. The reference's numbers are per frame
//! (`P0 = diag(10 ×7, 10 000 ×3)`, `Q = diag(1 ×7, 0.01 ×3)`, `R = 0.01 · I₇`); here they are
//! taken at the nominal frame period `T` and the filter uses the real time step `dt`:
//! `F = I + dt · E` (E moves velocity into position), `Q(dt) = Q_frame · dt/T` with the velocity
//! entries converted to (m/s)² (÷ T²), and `P0`'s velocity entries likewise. At `dt = T` this is
//! the frame-based filter with its velocity expressed per second.

use crate::tracking::config::KalmanParams;
use crate::tracking::geometry::{Box3D, align_yaw, wrap_angle};
use nalgebra::{SMatrix, SVector};

pub type State = SVector<f64, 10>;
pub type Cov = SMatrix<f64, 10, 10>;
pub type Meas = SVector<f64, 7>;

/// One track's filter.
#[derive(Debug, Clone, PartialEq)]
pub struct KalmanFilter {
    pub x: State,
    pub p: Cov,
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

impl KalmanFilter {
    /// A new filter at a detected box, velocity 0, covariance `P0`.
    pub fn new(model: &KalmanModel, b: &Box3D) -> Self {
        let mut x = State::zeros();
        x.fixed_rows_mut::<7>(0).copy_from(&measurement(b));
        let mut p = Cov::zeros();
        for i in 0..7 {
            p[(i, i)] = model.p0_state;
        }
        for i in 7..10 {
            p[(i, i)] = model.p0_vel;
        }
        Self { x, p }
    }

    /// The box of the current state.
    pub fn state_box(&self) -> Box3D {
        let x = &self.x;
        Box3D::new([x[0], x[1], x[2]], [x[4], x[5], x[6]], x[3])
    }

    /// Velocity, m/s.
    pub fn velocity(&self) -> [f64; 3] {
        [self.x[7], self.x[8], self.x[9]]
    }

    /// Predicts `dt` seconds ahead: `x ← F x`, `P ← F P Fᵀ + Q(dt)`.
    pub fn predict(&mut self, model: &KalmanModel, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        for k in 0..3 {
            self.x[k] += dt * self.x[7 + k];
        }
        // F P Fᵀ with F = I + dt·E, E[k, 7+k] = 1 (k < 3), written out to avoid 10×10 products:
        // rows k < 3 of F P are P[k,:] + dt·P[7+k,:], then the same on the columns.
        let p = &mut self.p;
        for k in 0..3 {
            for j in 0..10 {
                let v = p[(7 + k, j)];
                p[(k, j)] += dt * v;
            }
        }
        for k in 0..3 {
            for i in 0..10 {
                let v = p[(i, 7 + k)];
                p[(i, k)] += dt * v;
            }
        }
        for i in 0..7 {
            p[(i, i)] += model.q_state_rate * dt;
        }
        for i in 7..10 {
            p[(i, i)] += model.q_vel_rate * dt;
        }
        self.x[3] = wrap_angle(self.x[3]);
    }

    /// Updates with a measured box. The box's yaw is first brought to within π/2 of the
    /// state's (allowing the π flip); the covariance update is in Joseph form,
    /// `P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ`. Returns false (and leaves the filter as it was)
    /// when the innovation covariance is not invertible.
    pub fn update(&mut self, model: &KalmanModel, b: &Box3D) -> bool {
        let mut z = measurement(b);
        z[3] = align_yaw(z[3], self.x[3]);
        let hx = self.x.fixed_rows::<7>(0).into_owned();
        let y = z - hx;
        // S = H P Hᵀ + R = P[0..7, 0..7] + R.
        let mut s = self.p.fixed_view::<7, 7>(0, 0).into_owned();
        for i in 0..7 {
            s[(i, i)] += model.r;
        }
        let Some(s_inv) = s.cholesky().map(|c| c.inverse()) else {
            return false;
        };
        // K = P Hᵀ S⁻¹ = P[:, 0..7] S⁻¹.
        let pht = self.p.fixed_view::<10, 7>(0, 0).into_owned();
        let k = pht * s_inv;
        self.x += k * y;
        // I − KH: identity with −K in the first 7 columns.
        let mut ikh = Cov::identity();
        for i in 0..10 {
            for j in 0..7 {
                ikh[(i, j)] -= k[(i, j)];
            }
        }
        let krk = (k * k.transpose()) * model.r;
        self.p = ikh * self.p * ikh.transpose() + krk;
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

    #[test]
    fn predict_and_update_match_hand_computation() {
        let m = model();
        let b = Box3D::new([1.0, 2.0, 0.5], [4.0, 2.0, 1.5], 0.3);
        let mut kf = KalmanFilter::new(&m, &b);
        // Velocity variance in (m/s)²: 10 000 / 0.1².
        assert!((kf.p[(7, 7)] - 1.0e6).abs() < 1e-6);
        kf.predict(&m, 0.1);
        // P[x,x] = 10 + dt²·1e6 + 1 = 10 + 10 000 + 1; P[x,vx] = dt·1e6 = 1e5.
        assert!((kf.p[(0, 0)] - 10_011.0).abs() < 1e-6);
        assert!((kf.p[(0, 7)] - 1.0e5).abs() < 1e-6);
        // P[vx,vx] = 1e6 + 0.01/0.01 = 1e6 + 1.
        assert!((kf.p[(7, 7)] - 1_000_001.0).abs() < 1e-6);
        // P[θ,θ] = 10 + 1.
        assert!((kf.p[(3, 3)] - 11.0).abs() < 1e-9);
        // Update with x measured 1 m ahead: gain on x = Pxx / (Pxx + r).
        let mut z = b;
        z.center[0] += 1.0;
        assert!(kf.update(&m, &z));
        let g = 10_011.0 / (10_011.0 + 0.01);
        assert!((kf.x[0] - (1.0 + g)).abs() < 1e-9);
        // Velocity gain: P[vx,x] / S = 1e5 / 10 011.01 per metre of innovation.
        assert!((kf.x[7] - 1.0e5 / 10_011.01).abs() < 1e-6);
        // Posterior variance of x: Pxx·r/(Pxx + r) (Joseph form gives the same).
        assert!((kf.p[(0, 0)] - 10_011.0 * 0.01 / 10_011.01).abs() < 1e-9);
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
}
