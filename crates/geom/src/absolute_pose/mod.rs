//! Absolute pose from 2D–3D correspondences given as bearings (unit rays in the camera frame,
//! so any camera model works) and world points: P3P (Lambda Twist), EPnP and Levenberg–Marquardt
//! refinement, also on the viewing rays of posed cameras. Poses are `cam_from_world`: `λ b = R X + t` with `λ > 0`.

mod epnp;
mod p3p;
mod rays;
mod refine;

pub use epnp::epnp;
pub use p3p::p3p;
pub use rays::{ray_residual, refine_pose_with_rays, Ray};
pub use refine::refine_pose;
