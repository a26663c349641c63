//! Multi-view geometry core of markerless: camera models, rotations and rigid/similarity
//! transforms, two-view and absolute-pose solvers, triangulation and robust estimation.
//!
//! Conventions (see `DESIGN.md`): metres and radians; camera frame x right, y down, z forward;
//! poses are `cam_from_world` with `x_cam = R·X + t`; quaternions are Hamilton `[w, x, y, z]`;
//! pixel `(0, 0)` is the centre of the top-left pixel.

pub mod absolute_pose;
pub mod align;
pub mod bearing;
pub mod camera;
mod error;
pub mod lie;
mod linalg;
pub mod plane;
mod poly;
pub mod robust;
mod search;
pub mod triangulate;
pub mod two_view;

pub use align::{hand_eye_rotation, kabsch, umeyama};
pub use bearing::angle_between;
pub use camera::{Camera, CameraError, CameraFileError, CameraModel, ProjectionJacobians};
pub use error::GeomError;
pub use lie::{quat_from_wxyz, quat_to_wxyz, rotation_distance, so3_exp, so3_log, Se3, Sim3};
pub use plane::Plane;
pub use search::golden_section;
