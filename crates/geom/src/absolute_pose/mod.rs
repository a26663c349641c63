//! Absolute pose from 2D–3D correspondences given as bearings (unit rays in the camera frame,
//! so any camera model works) and world points: P3P (Lambda Twist), EPnP and Levenberg–Marquardt
//! refinement. Poses are `cam_from_world`: `λ b = R X + t` with `λ > 0`.

mod epnp;
mod p3p;
mod refine;

pub use epnp::epnp;
pub use p3p::p3p;
pub use refine::refine_pose;
