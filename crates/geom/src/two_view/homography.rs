//! Homography `x2 ~ H x1` by the normalized direct linear transform.

use crate::error::{check_finite, check_pairs};
use crate::linalg::{hartley_normalize, mat3_from_row_major, null_vector};
use crate::GeomError;
use nalgebra::{Matrix3, Vector2};

/// The two DLT rows of one correspondence (coefficients of `H` row-major).
fn dlt_rows(p: &Vector2<f64>, q: &Vector2<f64>) -> [[f64; 9]; 2] {
    let (x, y) = (p.x, p.y);
    [
        [0.0, 0.0, 0.0, -x, -y, -1.0, q.y * x, q.y * y, q.y],
        [x, y, 1.0, 0.0, 0.0, 0.0, -q.x * x, -q.x * y, -q.x],
    ]
}

/// True when some three of the points are (nearly) collinear, relative to the spread.
fn has_collinear_triple(points: &[Vector2<f64>]) -> bool {
    let n = points.len();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let (a, b) = (points[j] - points[i], points[k] - points[i]);
                let area = a.perp(&b).abs();
                if area <= 1e-9 * a.norm_squared().max(b.norm_squared()) {
                    return true;
                }
            }
        }
    }
    false
}

/// Homography `H` (unit Frobenius norm) mapping `x1` to `x2` from ≥ 4 correspondences.
/// With four, no three points may be collinear in either image.
pub fn homography_dlt(x1: &[Vector2<f64>], x2: &[Vector2<f64>]) -> Result<Matrix3<f64>, GeomError> {
    const METHOD: &str = "homography_dlt";
    check_pairs(METHOD, x1.len(), x2.len(), 4)?;
    check_finite(METHOD, x1.iter().chain(x2))?;
    let collinear = GeomError::Degenerate { method: METHOD, reason: "three of four points are collinear" };
    let (t1, n1) = hartley_normalize(x1).ok_or(collinear.clone())?;
    let (t2, n2) = hartley_normalize(x2).ok_or(collinear.clone())?;
    if x1.len() == 4 && (has_collinear_triple(&n1) || has_collinear_triple(&n2)) {
        return Err(collinear);
    }
    let rows: Vec<[f64; 9]> = n1.iter().zip(&n2).flat_map(|(p, q)| dlt_rows(p, q)).collect();
    let h = null_vector(&rows)
        .ok_or(GeomError::Degenerate { method: METHOD, reason: "points are collinear or repeated" })?;
    let h = t2.try_inverse().ok_or(GeomError::Degenerate { method: METHOD, reason: "normalization" })?
        * mat3_from_row_major(&h)
        * t1;
    let norm = h.norm();
    if !(norm.is_finite() && norm > 0.0) || h.determinant().abs() <= 1e-14 * norm.powi(3) {
        return Err(GeomError::Degenerate { method: METHOD, reason: "singular homography" });
    }
    Ok(h / norm)
}

/// Squared transfer error `|x2 − H x1|²` (units² of the points); infinite when `H x1` is at
/// infinity.
pub fn homography_transfer_error(h: &Matrix3<f64>, x1: &Vector2<f64>, x2: &Vector2<f64>) -> f64 {
    let p = h * x1.push(1.0);
    if p.z.abs() <= f64::EPSILON * p.xy().norm() {
        return f64::INFINITY;
    }
    (p.xy() / p.z - x2).norm_squared()
}
