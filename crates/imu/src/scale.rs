//! The scale stage as one call: time offset, IMU-to-camera rotation and metric alignment.

use nalgebra::Rotation3;

use crate::{
    align, estimate_cam_from_imu, estimate_time_offset, integrate_scale, refine_time_offset, AlignError,
    Alignment, AlignmentConfig, BaselineError, ExtrinsicsError, ImuLog, ImuToCamera, RatioEstimate,
    TimeOffsetError, TimedPose,
};

/// How the metric scale is found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ScaleMethod {
    /// Visual–inertial alignment with biases and the scale's covariance (the default).
    #[default]
    VisualInertial,
    /// The published baseline: double integration over the first keyframes (no σ).
    Integrate,
}

/// Options of the scale stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleOptions {
    /// Method.
    pub method: ScaleMethod,
    /// IMU-to-camera rotation, or how to get it.
    pub imu_to_camera: ImuToCamera,
    /// A known offset (`t_imu = t_video + offset`, s), e.g. 0 when the frame times are already on
    /// the IMU clock; `None` estimates it.
    pub time_offset_s: Option<f64>,
    /// Gravity's magnitude, m/s².
    pub gravity: f64,
}

impl Default for ScaleOptions {
    fn default() -> Self {
        Self {
            method: ScaleMethod::default(),
            imu_to_camera: ImuToCamera::Android,
            time_offset_s: None,
            gravity: 9.81,
        }
    }
}

/// The result of the scale stage.
#[derive(Clone, Debug)]
pub struct MetricScale {
    /// Metres per reconstruction unit.
    pub metres_per_unit: f64,
    /// Its standard deviation (None for the baseline, which has no error model).
    pub std: Option<f64>,
    /// `t_imu = t_video + offset`, s.
    pub time_offset_s: f64,
    /// `x_cam = R_cam_imu·x_imu`.
    pub cam_from_imu: Rotation3<f64>,
    /// The full alignment (visual–inertial method only).
    pub alignment: Option<Alignment>,
}

/// Why the scale stage failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScaleError {
    /// The time offset could not be found.
    #[error(transparent)]
    TimeOffset(#[from] TimeOffsetError),
    /// The IMU-to-camera rotation could not be estimated.
    #[error(transparent)]
    Extrinsics(#[from] ExtrinsicsError),
    /// The visual–inertial alignment failed.
    #[error(transparent)]
    Align(#[from] AlignError),
    /// The baseline failed.
    #[error(transparent)]
    Baseline(#[from] BaselineError),
}

/// How far the axis-aware refinement may move the turn-angle offset, s.
const REFINE_WINDOW_S: f64 = 0.02;

/// Runs the scale stage on reconstructed keyframe poses (video time, sorted) and the IMU log.
pub fn estimate_scale(
    poses: &[TimedPose],
    log: &ImuLog,
    options: &ScaleOptions,
) -> Result<MetricScale, ScaleError> {
    let coarse_offset_s = match options.time_offset_s {
        Some(offset) => offset,
        None => estimate_time_offset(poses, log, None)?.offset_s,
    };
    let cam_from_imu = match options.imu_to_camera.fixed() {
        Some(r) => r,
        None => estimate_cam_from_imu(poses, log, coarse_offset_s, 0.2)?,
    };
    let time_offset_s = match options.time_offset_s {
        Some(offset) => offset,
        None => refine_time_offset(poses, log, &cam_from_imu, coarse_offset_s, REFINE_WINDOW_S)?.offset_s,
    };
    tracing::info!(coarse_offset_s, time_offset_s, "IMU–video time offset");
    match options.method {
        ScaleMethod::Integrate => {
            // As published: the still first second and the first 100 keyframes.
            let s = integrate_scale(poses, log, time_offset_s, 1.0, 100, RatioEstimate::MeanRatio)?;
            Ok(MetricScale { metres_per_unit: s, std: None, time_offset_s, cam_from_imu, alignment: None })
        }
        ScaleMethod::VisualInertial => {
            let config = AlignmentConfig {
                cam_from_imu,
                time_offset_s,
                gravity: options.gravity,
                ..Default::default()
            };
            let a = align(poses, log, &config)?;
            Ok(MetricScale {
                metres_per_unit: a.scale,
                std: Some(a.scale_std),
                time_offset_s,
                cam_from_imu,
                alignment: Some(a),
            })
        }
    }
}
