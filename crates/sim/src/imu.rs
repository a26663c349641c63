//! A phone IMU on the walk: exact body rate and specific force plus constant bias and white noise,
//! in Android sensor axes.
//!
//! The IMU sits at the camera centre. Android axes relate to the camera by
//! `R_cam_imu = diag(1, −1, −1)` (x_cam = R_cam_imu · x_imu), as in DESIGN.md.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::walk::Walk;

/// Gravity magnitude (m/s²); world gravity is (0, 0, −G).
pub const G: f64 = 9.81;

/// IMU error model. Defaults are typical of a phone MEMS unit (e.g. Bosch BMI160 class):
/// gyro noise 1.5e-4 rad/s/√Hz (0.0086 °/s/√Hz), accelerometer noise 2e-3 m/s²/√Hz (≈200 µg/√Hz),
/// bias standard deviations 0.004 rad/s (0.23 °/s) and 0.05 m/s² per axis, 100 Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImuModel {
    /// Sample rate (Hz).
    pub rate_hz: f64,
    /// Gyroscope white-noise density (rad/s/√Hz); per-sample σ = density·√rate.
    pub gyro_noise_density: f64,
    /// Accelerometer white-noise density (m/s²/√Hz).
    pub accel_noise_density: f64,
    /// Standard deviation per axis of the constant gyroscope bias (rad/s).
    pub gyro_bias_sigma: f64,
    /// Standard deviation per axis of the constant accelerometer bias (m/s²).
    pub accel_bias_sigma: f64,
}

impl Default for ImuModel {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            gyro_noise_density: 1.5e-4,
            accel_noise_density: 2e-3,
            gyro_bias_sigma: 0.004,
            accel_bias_sigma: 0.05,
        }
    }
}

impl ImuModel {
    /// The same rate with no noise and no bias (for exact-integration tests).
    pub fn ideal() -> Self {
        Self {
            gyro_noise_density: 0.0,
            accel_noise_density: 0.0,
            gyro_bias_sigma: 0.0,
            accel_bias_sigma: 0.0,
            ..Self::default()
        }
    }
}

/// One IMU reading in sensor axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Time on the IMU clock (s).
    pub t: f64,
    /// Angular rate (rad/s).
    pub gyro: Vector3<f64>,
    /// Specific force (m/s²); reads +G upwards at rest.
    pub accel: Vector3<f64>,
}

/// A simulated log with its hidden constants.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuLog {
    /// Readings at `rate_hz`, the first at IMU time 0.
    pub samples: Vec<ImuSample>,
    /// Constant gyroscope bias, sensor axes (rad/s).
    pub gyro_bias: Vector3<f64>,
    /// Constant accelerometer bias, sensor axes (m/s²).
    pub accel_bias: Vector3<f64>,
}

/// Android rear camera: x_cam = R_cam_imu · x_imu.
pub fn r_cam_imu() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

fn gaussian3(rng: &mut ChaCha8Rng, sigma: f64) -> Vector3<f64> {
    if sigma <= 0.0 {
        return Vector3::zeros();
    }
    let n = Normal::new(0.0, sigma).expect("sigma is positive and finite");
    Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng))
}

/// Simulates the IMU over IMU times `[0, duration]`; `offset` is the IMU time of video time 0
/// (t_imu = t_video + offset).
pub fn simulate(walk: &Walk, model: &ImuModel, offset: f64, duration: f64, rng: &mut ChaCha8Rng) -> ImuLog {
    let gyro_bias = gaussian3(rng, model.gyro_bias_sigma);
    let accel_bias = gaussian3(rng, model.accel_bias_sigma);
    let (gyro_sigma, accel_sigma) =
        (model.gyro_noise_density * model.rate_hz.sqrt(), model.accel_noise_density * model.rate_hz.sqrt());
    let imu_from_cam = r_cam_imu().transpose();
    let gravity = Vector3::new(0.0, 0.0, -G);
    let count = (duration * model.rate_hz).floor() as usize + 1;
    let samples = (0..count)
        .map(|k| {
            let t = k as f64 / model.rate_hz;
            let s = walk.state(t - offset);
            let specific_force_cam = s.cam_from_world.rotation * (s.acceleration - gravity);
            ImuSample {
                t,
                gyro: imu_from_cam * s.angular_velocity + gyro_bias + gaussian3(rng, gyro_sigma),
                accel: imu_from_cam * specific_force_cam + accel_bias + gaussian3(rng, accel_sigma),
            }
        })
        .collect();
    ImuLog { samples, gyro_bias, accel_bias }
}

/// Draws the IMU lead: the log starts this long (s) before the first frame.
pub fn random_lead(rng: &mut ChaCha8Rng) -> f64 {
    rng.gen_range(0.3..1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use rand::SeedableRng;

    #[test]
    fn integrating_the_ideal_imu_reproduces_the_trajectory() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let walk = Walk::random(&mut rng, [0.0, 0.0], 2.5, 1.4, 6.0);
        let offset = 0.6;
        let log = simulate(&walk, &ImuModel::ideal(), offset, 6.0 + offset, &mut rng);
        let cam_from_imu = r_cam_imu();
        let first = walk.state(-offset);
        // State in the world: orientation world_from_cam, position, velocity.
        let mut r = first.cam_from_world.rotation.inverse();
        let mut p = first.cam_from_world.inverse().translation.vector;
        let mut v = first.velocity;
        let g = Vector3::new(0.0, 0.0, -G);
        let dt = 1.0 / 100.0;
        let mut worst: (f64, f64) = (0.0, 0.0);
        for pair in log.samples.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            // Midpoint rotation increment, then trapezoid on world acceleration.
            let w = cam_from_imu * (a.gyro + b.gyro) * 0.5;
            let r_next = r * UnitQuaternion::from_scaled_axis(w * dt);
            let acc = |rot: &UnitQuaternion<f64>, f: &Vector3<f64>| rot * (cam_from_imu * f) + g;
            let (a0, a1) = (acc(&r, &a.accel), acc(&r_next, &b.accel));
            p += v * dt + (a0 * 2.0 + a1) * (dt * dt / 6.0);
            v += (a0 + a1) * (dt * 0.5);
            r = r_next;
            let truth = walk.state(b.t - offset);
            let pos_err = (p - truth.cam_from_world.inverse().translation.vector).norm();
            let rot_err = (r * truth.cam_from_world.rotation).angle();
            worst = (worst.0.max(pos_err), worst.1.max(rot_err));
        }
        assert!(worst.0 < 0.01, "position drift {} m", worst.0);
        assert!(worst.1 < 1e-4, "rotation drift {} rad", worst.1);
    }

    #[test]
    fn noisy_imu_at_rest_reads_gravity_up_plus_bias() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let walk = Walk::random(&mut rng, [0.0, 0.0], 2.5, 1.4, 20.0);
        let log = simulate(&walk, &ImuModel::default(), 0.5, 1.0, &mut rng);
        // Standing still (only hand jitter): |accel - bias| ≈ G, mean gyro ≈ bias.
        let n = log.samples.len() as f64;
        let mean_acc = log.samples.iter().map(|s| s.accel - log.accel_bias).sum::<Vector3<f64>>() / n;
        assert!((mean_acc.norm() - G).abs() < 0.05, "{}", mean_acc.norm());
        // Looking slightly down in Android axes: +y is (mostly) up.
        assert!(mean_acc.y > 9.0, "{mean_acc}");
        assert!(log.gyro_bias.norm() > 0.0 && log.accel_bias.norm() > 0.0);
    }
}
