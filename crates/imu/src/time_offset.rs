//! The IMU–video time offset, from how fast the camera turns.
//!
//! The angle a camera turns between two frames does not depend on the axes it is measured in, so
//! the reconstruction's relative rotations can be compared with the gyroscope before the
//! camera–IMU rotation or the gyroscope bias are known. The offset minimises the squared
//! difference between the visual turn angle of each frame interval and the angle of the
//! gyroscope integrated over the same interval shifted by the offset (`t_imu = t_video + offset`):
//! a grid search over the admissible range, then golden-section refinement below a millisecond.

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
    let steps = ((max - min) / GRID_STEP).ceil().max(0.0) as usize;
    let best = (0..=steps)
        .filter_map(|i| {
            let offset = min + i as f64 * GRID_STEP;
            cost(offset).map(|(c, _)| (offset, c))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or(TimeOffsetError::NoOverlap { frames: poses.len(), needed, min, max })?;
    // Golden-section search within one grid step either side.
    let f = |x: f64| cost(x).map_or(f64::INFINITY, |c| c.0);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (best.0 - GRID_STEP, best.0 + GRID_STEP);
    let (mut c, mut d) = (b - phi * (b - a), a + phi * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > 1e-5 {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - phi * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + phi * (b - a);
            fd = f(d);
        }
    }
    let offset_s = 0.5 * (a + b);
    let (c, n) = cost(offset_s).unwrap_or((best.1, 0));
    Ok(TimeOffset { offset_s, rms_rad: c.sqrt(), intervals: n })
}
