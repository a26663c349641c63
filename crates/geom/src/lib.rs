//! Multi-view geometry core of markerless: camera models, rotations and rigid/similarity
//! transforms, two-view and absolute-pose solvers, triangulation and robust estimation.
//!
//! Conventions (see `DESIGN.md`): metres and radians; camera frame x right, y down, z forward;
//! poses are `cam_from_world` with `x_cam = R·X + t`; quaternions are Hamilton `[w, x, y, z]`;
//! pixel `(0, 0)` is the centre of the top-left pixel.

pub mod bearing;
pub mod camera;

pub use bearing::angle_between;
pub use camera::{Camera, CameraError, CameraFileError, CameraModel, ProjectionJacobians};
