//! IMU logs and, built on them, the visual-inertial estimation of metric scale, gravity and the
//! IMU–video time offset.

pub mod check;
pub mod log;
pub mod preintegration;

pub use check::{check, LogCheck};
pub use log::{ImuLog, ImuLogError, ImuSample, LogFormat};
pub use preintegration::Preintegrated;
