//! Small helpers on 3D direction vectors (bearings).

use nalgebra::Vector3;

/// Angle in radians between two non-zero vectors, accurate for tiny and near-π angles
/// (`atan2(|a×b|, a·b)` rather than `acos`).
pub fn angle_between(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Two unit vectors orthogonal to `b` and to each other (a tangent basis of the sphere at `b`).
pub fn tangent_basis(b: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let n = b.normalize();
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = n.cross(&helper).normalize();
    (e1, n.cross(&e1))
}
