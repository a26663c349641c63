//! IMU logs and, built on them, the visual-inertial estimation of metric scale, gravity and the
//! IMU–video time offset.

pub mod alignment;
pub mod baseline;
pub mod check;
pub mod extrinsics;
pub mod log;
mod normal;
pub mod preintegration;
pub mod scale;
pub mod time_offset;

pub use alignment::{align, AlignError, Alignment, AlignmentConfig, ImuNoise};
pub use baseline::{integrate_scale, BaselineError, RatioEstimate};
pub use check::{check, check_overlap, read_checked, validate, Implausible, LogCheck};
pub use extrinsics::{estimate_cam_from_imu, ExtrinsicsError, ImuToCamera, ImuToCameraError};
pub use log::{ImuLog, ImuLogError, ImuSample, LogFormat};
pub use preintegration::Preintegrated;
pub use scale::{estimate_scale, MetricScale, ScaleError, ScaleMethod, ScaleOptions};
pub use time_offset::{estimate_time_offset, refine_time_offset, TimeOffset, TimeOffsetError};

use markerless_geom::Se3;

/// A reconstructed camera pose at a video time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimedPose {
    /// Video time of the frame, s (container or `frames.csv` time).
    pub t: f64,
    /// `x_cam = R·X + t` in the reconstruction's (up-to-scale) world frame.
    pub cam_from_world: Se3,
}
