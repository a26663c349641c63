//! The IMU–video time offset, from how fast the camera turns.
//!
//! The angle a camera turns between two frames does not depend on the axes it is measured in, so
//! the reconstruction's relative rotations can be compared with the gyroscope before the
//! camera–IMU rotation or the gyroscope bias are known. The offset minimises the squared
//! difference between the visual turn angle of each frame interval and the angle of the
//! gyroscope integrated over the same interval shifted by the offset (`t_imu = t_video + offset`):
//! a grid search over the admissible range, then golden-section refinement below a millisecond.
//! Once the camera–IMU rotation is known, [`refine_time_offset`] sharpens it by comparing the
//! whole rotation of each interval, axis included, with the gyroscope's, its bias solved for.

use markerless_geom::golden_section;
use markerless_geom::lie::so3_log;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::{ImuLog, Preintegrated, TimedPose};

/// The offset found and how well it explains the rotations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeOffset {
    /// Offset in seconds, `t_imu = t_video + offset`.
    pub offset_s: f64,
    /// RMS difference of turn angles at the optimum, rad.
    pub rms_rad: f64,
    /// Frame intervals compared at the optimum.
    pub intervals: usize,
}

/// Why no offset could be found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TimeOffsetError {
    /// Too few frames, or the IMU log never overlaps enough of the video.
    #[error("the IMU log and the {frames} reconstructed frames overlap in fewer than {needed} frame intervals for any offset in [{min:.3}, {max:.3}] s; check that the log belongs to this video")]
    NoOverlap {
        /// Reconstructed frames supplied.
        frames: usize,
        /// Intervals needed.
        needed: usize,
        /// Smallest offset tried, s.
        min: f64,
        /// Largest offset tried, s.
        max: f64,
    },
    /// The camera hardly turns, so rotation rates carry no timing information.
    #[error("the camera turns only {degrees:.2}° in total over the video; the IMU–video time offset cannot be measured from rotation (give frames.csv with IMU-clock timestamps)")]
    NoRotation {
        /// Total turn, degrees.
        degrees: f64,
    },
}

/// Angle of a rotation, rad, accurate near zero.
pub(crate) fn rotation_angle(r: &Rotation3<f64>) -> f64 {
    so3_log(&UnitQuaternion::from_rotation_matrix(r)).norm()
}

/// Grid step of the coarse search, s (the cost is smooth on the scale of a frame interval).
const GRID_STEP: f64 = 0.01;

/// Estimates the offset over the consecutive pose pairs of `poses` (video time, sorted).
/// `search` bounds the offset; `None` allows any offset that keeps half the video inside the log.
pub fn estimate_time_offset(
    poses: &[TimedPose],
    log: &ImuLog,
    search: Option<(f64, f64)>,
) -> Result<TimeOffset, TimeOffsetError> {
    let needed = (poses.len() / 2).max(5);
    let (log_start, log_end) = log.time_span();
    let (v_start, v_end) = match (poses.first(), poses.last()) {
        (Some(a), Some(b)) => (a.t, b.t),
        _ => (0.0, 0.0),
    };
    let half = 0.5 * (v_end - v_start);
    let (min, max) = search.unwrap_or((log_start - v_start - half, log_end - v_end + half));
    let turns: Vec<(f64, f64, f64)> = poses
        .windows(2)
        .map(|w| {
            let rel = w[0].cam_from_world.rotation * w[1].cam_from_world.rotation.inverse();
            (w[0].t, w[1].t, rotation_angle(&rel.to_rotation_matrix()))
        })
        .collect();
    let total: f64 = turns.iter().map(|t| t.2).sum();
    if turns.len() >= needed && total < 2f64.to_radians() {
        return Err(TimeOffsetError::NoRotation { degrees: total.to_degrees() });
    }
    let cost = |offset: f64| -> Option<(f64, usize)> {
        let mut sum = 0.0;
        let mut n = 0;
        for &(t0, t1, angle) in &turns {
            if let Some(pre) =
                Preintegrated::between(log, t0 + offset, t1 + offset, Vector3::zeros(), Vector3::zeros())
            {
                sum += (rotation_angle(&pre.delta_r) - angle).powi(2);
                n += 1;
            }
        }
        (n >= needed).then(|| (sum / n as f64, n))
    };
    let no_overlap = || TimeOffsetError::NoOverlap { frames: poses.len(), needed, min, max };
    let offset_s = minimise(|x| cost(x).map(|c| c.0), min, max, GRID_STEP).ok_or_else(no_overlap)?;
    let (c, n) = cost(offset_s).ok_or_else(no_overlap)?;
    Ok(TimeOffset { offset_s, rms_rad: c.sqrt(), intervals: n })
}

/// The minimiser of `cost` on `[min, max]`: the best point of a grid of `step`, then
/// golden-section search within one step either side; `None` when `cost` is undefined on the
/// whole grid.
fn minimise(cost: impl Fn(f64) -> Option<f64>, min: f64, max: f64, step: f64) -> Option<f64> {
    let steps = ((max - min) / step).ceil().max(0.0) as usize;
    let best = (0..=steps)
        .filter_map(|i| {
            let x = min + i as f64 * step;
            cost(x).map(|c| (x, c))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(golden_section(|x| cost(x).unwrap_or(f64::INFINITY), best.0 - step, best.0 + step, 1e-5))
}

/// Grid step of [`refine_time_offset`]'s search, s.
const FINE_STEP: f64 = 0.001;

/// Refines `coarse_s` within `± half_window_s` with the camera–IMU rotation `cam_from_imu`
/// known: each consecutive pose pair's body rotation (`R_cam_imuᵀ · (R₁R₀ᵀ)ᵀ · R_cam_imu`)
/// is compared as a rotation vector with the gyroscope integrated over the shifted interval,
/// after removing the constant gyroscope bias that fits best (first order, rad/s). The three
/// axes carry more timing information than the turn angle alone. Fails like
/// [`estimate_time_offset`] when too few intervals overlap the log.
pub fn refine_time_offset(
    poses: &[TimedPose],
    log: &ImuLog,
    cam_from_imu: &Rotation3<f64>,
    coarse_s: f64,
    half_window_s: f64,
) -> Result<TimeOffset, TimeOffsetError> {
    let needed = (poses.len() / 2).max(5);
    let x = UnitQuaternion::from_rotation_matrix(cam_from_imu);
    let body: Vec<(f64, f64, UnitQuaternion<f64>)> = poses
        .windows(2)
        .map(|w| {
            let a = w[1].cam_from_world.rotation * w[0].cam_from_world.rotation.inverse();
            (w[0].t, w[1].t, x.inverse() * a.inverse() * x)
        })
        .collect();
    let cost = |offset: f64| -> Option<(f64, usize)> {
        let residuals: Vec<(f64, Vector3<f64>)> = body
            .iter()
            .filter_map(|&(t0, t1, visual)| {
                let pre = Preintegrated::between(
                    log,
                    t0 + offset,
                    t1 + offset,
                    Vector3::zeros(),
                    Vector3::zeros(),
                )?;
                let gyro = UnitQuaternion::from_rotation_matrix(&pre.delta_r);
                Some((t1 - t0, so3_log(&(gyro.inverse() * visual))))
            })
            .collect();
        if residuals.len() < needed {
            return None;
        }
        // r(b) ≈ r(0) + dt·b, so the best bias is −Σ dt·r / Σ dt².
        let (sum_dr, sum_dd) =
            residuals.iter().fold((Vector3::zeros(), 0.0), |(v, d), (dt, r)| (v + r * *dt, d + dt * dt));
        let bias = -sum_dr / sum_dd.max(f64::MIN_POSITIVE);
        let sum: f64 = residuals.iter().map(|(dt, r)| (r + bias * *dt).norm_squared()).sum();
        Some((sum / residuals.len() as f64, residuals.len()))
    };
    let (min, max) = (coarse_s - half_window_s, coarse_s + half_window_s);
    let no_overlap = || TimeOffsetError::NoOverlap { frames: poses.len(), needed, min, max };
    let offset_s = minimise(|x| cost(x).map(|c| c.0), min, max, FINE_STEP).ok_or_else(no_overlap)?;
    let (c, n) = cost(offset_s).ok_or_else(no_overlap)?;
    Ok(TimeOffset { offset_s, rms_rad: c.sqrt(), intervals: n })
}
