//! On-manifold IMU preintegration between two times (Forster et al., "On-Manifold
//! Preintegration for Real-Time Visual-Inertial Odometry", TRO 2017), with the Jacobians of the
//! preintegrated terms w.r.t. the gyroscope and accelerometer biases so that a bias update can be
//! applied to first order without integrating again.
//!
//! Frames: `b` is the IMU body (sensor) frame at the start time `t0`. With `R_wb`, `v`, `p` the
//! body's orientation, velocity and position in a world frame where gravity is `g`:
//! `R_wb(t1) = R_wb(t0)·ΔR`, `v(t1) = v(t0) + g·Δt + R_wb(t0)·Δv`,
//! `p(t1) = p(t0) + v(t0)·Δt + ½·g·Δt² + R_wb(t0)·Δp`.

use markerless_geom::lie::{hat, so3_left_jacobian, so3_log};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::ImuLog;

/// Right Jacobian of SO(3) at the rotation vector `phi`:
/// `Exp(φ + δ) ≈ Exp(φ)·Exp(Jr(φ)·δ)`; it equals the left Jacobian at `−φ`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    so3_left_jacobian(&-phi)
}

/// Preintegrated IMU motion over `[t0, t0 + dt]`, linearised at the biases it was integrated with.
#[derive(Clone, Debug)]
pub struct Preintegrated {
    /// Integrated time, s.
    pub dt: f64,
    /// Rotation from the body at `t1` to the body at `t0`.
    pub delta_r: Rotation3<f64>,
    /// Velocity change in the `t0` body frame, gravity excluded, m/s.
    pub delta_v: Vector3<f64>,
    /// Position change in the `t0` body frame, gravity and initial velocity excluded, m.
    pub delta_p: Vector3<f64>,
    /// Gyroscope bias used, rad/s.
    pub bias_gyro: Vector3<f64>,
    /// Accelerometer bias used, m/s².
    pub bias_accel: Vector3<f64>,
    /// ∂(Log ΔR)/∂b_g.
    pub dr_dbg: Matrix3<f64>,
    /// ∂Δv/∂b_g.
    pub dv_dbg: Matrix3<f64>,
    /// ∂Δv/∂b_a.
    pub dv_dba: Matrix3<f64>,
    /// ∂Δp/∂b_g.
    pub dp_dbg: Matrix3<f64>,
    /// ∂Δp/∂b_a.
    pub dp_dba: Matrix3<f64>,
}

impl Preintegrated {
    /// Nothing integrated yet, at the given biases.
    pub fn new(bias_gyro: Vector3<f64>, bias_accel: Vector3<f64>) -> Self {
        Self {
            dt: 0.0,
            delta_r: Rotation3::identity(),
            delta_v: Vector3::zeros(),
            delta_p: Vector3::zeros(),
            bias_gyro,
            bias_accel,
            dr_dbg: Matrix3::zeros(),
            dv_dbg: Matrix3::zeros(),
            dv_dba: Matrix3::zeros(),
            dp_dbg: Matrix3::zeros(),
            dp_dba: Matrix3::zeros(),
        }
    }

    /// Adds one interval of `dt` seconds with constant measured rate `gyro` (rad/s) and specific
    /// force `accel` (m/s²).
    pub fn integrate(&mut self, gyro: &Vector3<f64>, accel: &Vector3<f64>, dt: f64) {
        let w = gyro - self.bias_gyro;
        let a = accel - self.bias_accel;
        let r = *self.delta_r.matrix();
        let ra_skew = r * hat(&a);
        // The specific force is rotated by the attitude at mid-interval (second-order accurate);
        // the bias Jacobians keep Forster's first-order form.
        let a_mid = self.delta_r * Rotation3::from_scaled_axis(0.5 * w * dt) * a;
        self.delta_p += self.delta_v * dt + 0.5 * a_mid * dt * dt;
        self.dp_dba += self.dv_dba * dt - 0.5 * r * dt * dt;
        self.dp_dbg += self.dv_dbg * dt - 0.5 * ra_skew * self.dr_dbg * dt * dt;
        self.delta_v += a_mid * dt;
        self.dv_dba -= r * dt;
        self.dv_dbg -= ra_skew * self.dr_dbg * dt;
        let step = Rotation3::from_scaled_axis(w * dt);
        self.dr_dbg = step.matrix().transpose() * self.dr_dbg - right_jacobian(&(w * dt)) * dt;
        self.delta_r *= step;
        self.dt += dt;
    }

    /// Preintegrates `log` over `[t0, t1]` (IMU clock, s), interpolating the samples linearly at
    /// both ends. Returns `None` when the log does not cover the interval.
    pub fn between(
        log: &ImuLog,
        t0: f64,
        t1: f64,
        bias_gyro: Vector3<f64>,
        bias_accel: Vector3<f64>,
    ) -> Option<Self> {
        let s = &log.samples;
        let (first, last) = log.time_span();
        if !(t0 >= first && t1 <= last && t1 > t0) {
            return None;
        }
        let mut pre = Self::new(bias_gyro, bias_accel);
        // The sample at or before t0.
        let mut k = s.partition_point(|m| m.t <= t0).saturating_sub(1);
        let mut t = t0;
        while t < t1 && k + 1 < s.len() {
            let end = s[k + 1].t.min(t1);
            // Midpoint rule over [t, end] on the linear interpolation between samples k and k+1.
            let u = ((t + end) * 0.5 - s[k].t) / (s[k + 1].t - s[k].t);
            let gyro = s[k].gyro.lerp(&s[k + 1].gyro, u);
            let accel = s[k].accel.lerp(&s[k + 1].accel, u);
            pre.integrate(&gyro, &accel, end - t);
            t = end;
            k += 1;
        }
        Some(pre)
    }

    /// ΔR corrected to first order for new gyroscope bias `bg`.
    pub fn delta_r_at(&self, bg: &Vector3<f64>) -> Rotation3<f64> {
        self.delta_r * Rotation3::from_scaled_axis(self.dr_dbg * (bg - self.bias_gyro))
    }

    /// Δv corrected to first order for new biases.
    pub fn delta_v_at(&self, bg: &Vector3<f64>, ba: &Vector3<f64>) -> Vector3<f64> {
        self.delta_v + self.dv_dbg * (bg - self.bias_gyro) + self.dv_dba * (ba - self.bias_accel)
    }

    /// Δp corrected to first order for new biases.
    pub fn delta_p_at(&self, bg: &Vector3<f64>, ba: &Vector3<f64>) -> Vector3<f64> {
        self.delta_p + self.dp_dbg * (bg - self.bias_gyro) + self.dp_dba * (ba - self.bias_accel)
    }
}

/// Gyroscope bias, rad/s, that best explains visual relative body rotations `R_bi_bj` by the
/// preintegrated ones (one Gauss–Newton step from the bias they were integrated at, which must be
/// the same for all).
pub fn gyro_bias_from_rotations<'a>(
    pairs: impl Iterator<Item = (&'a Preintegrated, Rotation3<f64>)>,
) -> Vector3<f64> {
    let mut h = Matrix3::zeros();
    let mut b = Vector3::zeros();
    let mut bias = Vector3::zeros();
    for (pre, r_ij) in pairs {
        let r = so3_log(&UnitQuaternion::from_rotation_matrix(&(pre.delta_r.inverse() * r_ij)));
        let j = pre.dr_dbg;
        h += j.transpose() * j;
        b += j.transpose() * r;
        bias = pre.bias_gyro;
    }
    bias + h.cholesky().map(|c| c.solve(&b)).unwrap_or_else(Vector3::zeros)
}

#[cfg(test)]
mod tests {
    use markerless_geom::lie::rotation_distance;

    use super::*;
    use crate::{ImuSample, LogFormat};

    /// Angle of `a⁻¹·b`, rad.
    fn angle(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
        rotation_distance(&UnitQuaternion::from_rotation_matrix(a), &UnitQuaternion::from_rotation_matrix(b))
    }

    /// A body spinning at constant rate `w` (body frame) and accelerating at constant `a_world`
    /// in a world with gravity `g`, starting with identity attitude at rest.
    fn log_of(w: Vector3<f64>, a_world: Vector3<f64>, g: Vector3<f64>, rate: f64, seconds: f64) -> ImuLog {
        let n = (rate * seconds) as usize + 1;
        let samples = (0..n)
            .map(|i| {
                let t = i as f64 / rate;
                let r = Rotation3::from_scaled_axis(w * t);
                ImuSample { t, gyro: w, accel: r.inverse() * (a_world - g) }
            })
            .collect();
        ImuLog { samples, format: LogFormat::Markerless }
    }

    #[test]
    fn reproduces_constant_acceleration_and_rotation() {
        let g = Vector3::new(0.0, 0.0, -9.81);
        let w = Vector3::new(0.2, -0.1, 0.3);
        let a = Vector3::new(0.5, -0.2, 0.1);
        let log = log_of(w, a, g, 1000.0, 2.0);
        let (t0, t1) = (0.25, 1.75);
        let pre = Preintegrated::between(&log, t0, t1, Vector3::zeros(), Vector3::zeros()).unwrap();
        let r0 = Rotation3::from_scaled_axis(w * t0);
        // Exact: rotation Exp(w·Δt); v0 = a·t0; p1 − p0 = v0·Δt + ½aΔt².
        let dt = t1 - t0;
        assert!((pre.dt - dt).abs() < 1e-12);
        assert!(angle(&pre.delta_r, &Rotation3::from_scaled_axis(w * dt)) < 1e-9);
        let v0 = a * t0;
        let v1 = v0 + g * dt + r0 * pre.delta_v;
        assert!((v1 - a * t1).norm() < 1e-4, "v1 {v1} vs {}", a * t1);
        let p1 = 0.5 * a * t0 * t0 + v0 * dt + 0.5 * g * dt * dt + r0 * pre.delta_p;
        assert!((p1 - 0.5 * a * t1 * t1).norm() < 1e-4);
    }

    #[test]
    fn bias_jacobians_match_reintegration() {
        let g = Vector3::new(0.0, 0.0, -9.81);
        let log = log_of(Vector3::new(0.5, 0.3, -0.4), Vector3::new(1.0, 0.5, -0.3), g, 200.0, 1.5);
        let (bg0, ba0) = (Vector3::new(0.01, -0.02, 0.005), Vector3::new(0.1, -0.05, 0.2));
        let pre = Preintegrated::between(&log, 0.1, 1.3, bg0, ba0).unwrap();
        let (dbg, dba) = (Vector3::new(1e-3, -2e-3, 1.5e-3), Vector3::new(2e-2, 1e-2, -1e-2));
        let exact = Preintegrated::between(&log, 0.1, 1.3, bg0 + dbg, ba0 + dba).unwrap();
        let (bg, ba) = (bg0 + dbg, ba0 + dba);
        // First-order updates are far closer to the re-integrated values than ignoring the change.
        let err_r = angle(&pre.delta_r_at(&bg), &exact.delta_r);
        assert!(err_r < 0.02 * angle(&pre.delta_r, &exact.delta_r), "{err_r}");
        let err_v = (pre.delta_v_at(&bg, &ba) - exact.delta_v).norm();
        assert!(err_v < 0.02 * (pre.delta_v - exact.delta_v).norm(), "{err_v}");
        let err_p = (pre.delta_p_at(&bg, &ba) - exact.delta_p).norm();
        assert!(err_p < 0.02 * (pre.delta_p - exact.delta_p).norm(), "{err_p}");
    }

    #[test]
    fn refuses_intervals_outside_the_log() {
        let log = log_of(Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), 100.0, 1.0);
        assert!(Preintegrated::between(&log, -0.1, 0.5, Vector3::zeros(), Vector3::zeros()).is_none());
        assert!(Preintegrated::between(&log, 0.5, 1.5, Vector3::zeros(), Vector3::zeros()).is_none());
        assert!(Preintegrated::between(&log, 0.5, 0.5, Vector3::zeros(), Vector3::zeros()).is_none());
    }

    #[test]
    fn right_jacobian_matches_finite_differences() {
        let phi = Vector3::new(0.3, -0.7, 0.4);
        let jr = right_jacobian(&phi);
        let log = |r: Rotation3<f64>| so3_log(&UnitQuaternion::from_rotation_matrix(&r));
        let h = 1e-5;
        for i in 0..3 {
            let mut d = Vector3::zeros();
            d[i] = h;
            let at = |d: Vector3<f64>| {
                log(Rotation3::from_scaled_axis(phi).inverse() * Rotation3::from_scaled_axis(phi + d))
            };
            let col = (at(d) - at(-d)) / (2.0 * h);
            assert!((col - jr.column(i)).norm() < 1e-7, "{col} vs {}", jr.column(i));
        }
    }
}
