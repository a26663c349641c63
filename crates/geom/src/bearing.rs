//! Small helpers on 3D direction vectors (bearings).

use nalgebra::Vector3;

/// Angle in radians between two non-zero vectors, accurate for tiny and near-π angles
/// (`atan2(|a×b|, a·b)` rather than `acos`).
pub fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}
