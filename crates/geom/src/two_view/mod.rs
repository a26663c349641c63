//! Two-view geometry: fundamental (7/8-point), essential (5-point, 8-point on bearings) and
//! homography (DLT) estimation, decomposition to a relative pose with cheirality, and the
//! epipolar and transfer errors.
//!
//! Conventions: correspondences `x1[i] ↔ x2[i]`; `x2ᵀ F x1 = 0`, `b2ᵀ E b1 = 0` with
//! `E = [t]× R` for the relative pose `cam2_from_cam1 = (R, t)`; `x2 ~ H x1`.

mod essential;
mod five_point;
mod fundamental;
mod homography;
mod refine;

pub use essential::{decompose_essential, essential_8point, relative_pose_from_essential};
pub(crate) use five_point::for_each_pose_5point;
pub use five_point::{essential_5point, relative_pose_5point};
pub use fundamental::{fundamental_7point, fundamental_8point};
pub use homography::{homography_dlt, homography_transfer_error};
pub use refine::{refine_relative_pose, refine_relative_pose_truncated, spherical_sampson};

use nalgebra::{Matrix3, Vector2, Vector3};

/// Squared Sampson distance (first-order geometric error, units² of the points) of a pixel pair
/// to the epipolar geometry `F` (or of normalized coordinates to `E`).
pub fn sampson_error(f: &Matrix3<f64>, x1: &Vector2<f64>, x2: &Vector2<f64>) -> f64 {
    let (h1, h2) = (x1.push(1.0), x2.push(1.0));
    let fx1 = f * h1;
    let ftx2 = f.transpose() * h2;
    let c = h2.dot(&fx1);
    let denom = fx1.x * fx1.x + fx1.y * fx1.y + ftx2.x * ftx2.x + ftx2.y * ftx2.y;
    if denom == 0.0 {
        return if c == 0.0 { 0.0 } else { f64::INFINITY };
    }
    c * c / denom
}

/// Sum of squared distances (units² of the points) of each point to the epipolar line of the
/// other: `d(x2, F x1)² + d(x1, Fᵀ x2)²`.
pub fn symmetric_epipolar_error(f: &Matrix3<f64>, x1: &Vector2<f64>, x2: &Vector2<f64>) -> f64 {
    let (h1, h2) = (x1.push(1.0), x2.push(1.0));
    let fx1 = f * h1;
    let ftx2 = f.transpose() * h2;
    let c = h2.dot(&fx1);
    let l1 = fx1.x * fx1.x + fx1.y * fx1.y;
    let l2 = ftx2.x * ftx2.x + ftx2.y * ftx2.y;
    if l1 == 0.0 || l2 == 0.0 {
        return if c == 0.0 { 0.0 } else { f64::INFINITY };
    }
    c * c * (1.0 / l1 + 1.0 / l2)
}

/// Sum of the squared sines of the angles between each unit bearing and the epipolar plane of
/// the other (`E = [t]× R`): valid for any bearing, so for fisheye rays beyond 90°.
pub fn epipolar_angular_error(e: &Matrix3<f64>, b1: &Vector3<f64>, b2: &Vector3<f64>) -> f64 {
    let (b1, b2) = (b1.normalize(), b2.normalize());
    let n2 = e * b1;
    let n1 = e.transpose() * b2;
    let c = b2.dot(&n2);
    let (s1, s2) = (n1.norm_squared(), n2.norm_squared());
    if s1 == 0.0 || s2 == 0.0 {
        return if c == 0.0 { 0.0 } else { f64::INFINITY };
    }
    c * c * (1.0 / s1 + 1.0 / s2)
}
