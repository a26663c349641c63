//! Small helpers on 3D direction vectors (bearings).

use nalgebra::{Matrix2x3, Vector2, Vector3};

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

/// `[b̂, e1, e2]`: the unit bearing and its [`tangent_basis`], what [`tangent_residual`] takes.
pub fn tangent_frame(b: &Vector3<f64>) -> [Vector3<f64>; 3] {
    let (e1, e2) = tangent_basis(b);
    [b.normalize(), e1, e2]
}

/// Tangent-plane residual of camera-frame point `p` against unit bearing `b` with tangent basis
/// `(e1, e2)`: the gnomonic coordinates `(e1·p, e2·p)/(b·p)` (≈ normalized-image error, radians
/// for small errors), and its Jacobian w.r.t. `p`; `None` when `p` is not in front of `b`.
pub fn tangent_residual(
    p: &Vector3<f64>,
    b: &Vector3<f64>,
    e1: &Vector3<f64>,
    e2: &Vector3<f64>,
) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
    let depth = p.dot(b);
    if depth <= 1e-12 * p.norm() {
        return None;
    }
    let r = Vector2::new(e1.dot(p), e2.dot(p)) / depth;
    let j = Matrix2x3::from_rows(&[
        (e1.transpose() - b.transpose() * r.x) / depth,
        (e2.transpose() - b.transpose() * r.y) / depth,
    ]);
    Some((r, j))
}
