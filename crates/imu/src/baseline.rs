//! The published baseline: scale by double-integrating the accelerometer from the still start.
//!
//! Kept to show what the default method improves on (`--scale-method integrate`). Steps: the
//! gyroscope bias and the gravity direction from the still start; quaternion integration of the
//! bias-corrected gyroscope from the gravity-aligned start attitude; the specific force rotated to
//! the world, gravity added back; double integration from zero velocity; the scale as the mean
//! ratio of IMU to camera displacement magnitudes over the first keyframes (or their
//! least-squares ratio). Accelerometer bias is not modelled, so errors grow with time squared.

use nalgebra::{Rotation3, Vector3};

use crate::{ImuLog, TimedPose};

/// How the displacement ratios are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RatioEstimate {
    /// Mean of `|Δp_imu| / |ΔC|` over the keyframes.
    MeanRatio,
    /// Least squares `argmin_s Σ (s·|ΔC| − |Δp_imu|)²`.
    LeastSquares,
}

/// Why the baseline could not run.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BaselineError {
    /// Not enough IMU samples inside the still start.
    #[error("the IMU log has {samples} samples in the first {still_s} s of video; the baseline needs a still start inside the log")]
    NoStillStart {
        /// Samples found.
        samples: usize,
        /// Still period assumed, s.
        still_s: f64,
    },
    /// No keyframe moved.
    #[error("no keyframe moved away from the first one; the camera displacements are all zero")]
    NoMotion,
}

/// Scale (metres per reconstruction unit) by the published double-integration method, using the
/// first `keyframes` poses after the first (`poses` in video time; `t_imu = t_video + offset_s`).
pub fn integrate_scale(
    poses: &[TimedPose],
    log: &ImuLog,
    offset_s: f64,
    still_s: f64,
    keyframes: usize,
    estimate: RatioEstimate,
) -> Result<f64, BaselineError> {
    let t_start = poses.first().map_or(0.0, |p| p.t) + offset_s;
    let still: Vec<_> = log.samples.iter().filter(|s| s.t >= t_start && s.t < t_start + still_s).collect();
    if still.len() < 10 {
        return Err(BaselineError::NoStillStart { samples: still.len(), still_s });
    }
    let n = still.len() as f64;
    let bias_gyro = still.iter().map(|s| s.gyro).sum::<Vector3<f64>>() / n;
    let up_body = still.iter().map(|s| s.accel).sum::<Vector3<f64>>() / n;
    let gravity = up_body.norm();
    let mut r_wb = Rotation3::rotation_between(&up_body, &Vector3::z()).unwrap_or_else(Rotation3::identity);
    let (mut v, mut p) = (Vector3::zeros(), Vector3::zeros());
    // Positions at each keyframe time, integrating sample by sample from the first pose's time.
    let targets: Vec<f64> = poses.iter().take(keyframes + 1).map(|q| q.t + offset_s).collect();
    let mut imu_positions = Vec::with_capacity(targets.len());
    let mut next = 0;
    for w in log.samples.windows(2) {
        if next == targets.len() {
            break;
        }
        let (a, b) = (&w[0], &w[1]);
        if b.t <= t_start {
            continue;
        }
        let t0 = a.t.max(t_start);
        let mut t = t0;
        while next < targets.len() && targets[next] <= b.t {
            step(&mut r_wb, &mut v, &mut p, a, bias_gyro, gravity, targets[next] - t);
            t = targets[next];
            imu_positions.push(p);
            next += 1;
        }
        step(&mut r_wb, &mut v, &mut p, a, bias_gyro, gravity, b.t - t);
    }
    let centre = |q: &TimedPose| q.cam_from_world.centre();
    let c0 = centre(&poses[0]);
    let pairs: Vec<(f64, f64)> = poses
        .iter()
        .zip(&imu_positions)
        .skip(1)
        .map(|(q, pi)| ((centre(q) - c0).norm(), (pi - imu_positions[0]).norm()))
        .filter(|&(dc, _)| dc > 0.0)
        .collect();
    if pairs.is_empty() {
        return Err(BaselineError::NoMotion);
    }
    Ok(match estimate {
        RatioEstimate::MeanRatio => pairs.iter().map(|(dc, dp)| dp / dc).sum::<f64>() / pairs.len() as f64,
        RatioEstimate::LeastSquares => {
            pairs.iter().map(|(dc, dp)| dc * dp).sum::<f64>()
                / pairs.iter().map(|(dc, _)| dc * dc).sum::<f64>()
        }
    })
}

/// One Euler step of `dt` seconds with sample `s`.
fn step(
    r_wb: &mut Rotation3<f64>,
    v: &mut Vector3<f64>,
    p: &mut Vector3<f64>,
    s: &crate::ImuSample,
    bias_gyro: Vector3<f64>,
    gravity: f64,
    dt: f64,
) {
    if dt <= 0.0 {
        return;
    }
    let a = *r_wb * s.accel - Vector3::new(0.0, 0.0, gravity);
    *p += *v * dt + 0.5 * a * dt * dt;
    *v += a * dt;
    *r_wb *= Rotation3::from_scaled_axis((s.gyro - bias_gyro) * dt);
}
