//! Homography `x2 ~ H x1` by the normalized direct linear transform.

use crate::error::{check_finite, check_pairs};
use crate::linalg::{hartley_normalize, mat3_from_row_major, null_space, smallest_eigenvectors};
use crate::GeomError;
use nalgebra::{Matrix3, SVector, Vector2};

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
    let h = if x1.len() == 4 {
        if has_collinear_triple(&n1) || has_collinear_triple(&n2) {
            return Err(collinear);
        }
        let mut rows = [[0.0; 9]; 8];
        for i in 0..4 {
            let [r0, r1] = dlt_rows(&n1[i], &n2[i]);
            rows[2 * i] = r0;
            rows[2 * i + 1] = r1;
        }
        let [h] = null_space::<8, 1>(rows).ok_or(collinear)?;
        h
    } else {
        let mut ata = nalgebra::SMatrix::<f64, 9, 9>::zeros();
        for (p, q) in n1.iter().zip(&n2) {
            for row in dlt_rows(p, q) {
                let r = SVector::<f64, 9>::from(row);
                ata += r * r.transpose();
            }
        }
        let (_, ratios) = smallest_eigenvectors::<2>(&ata);
        if ratios[1] <= 1e-12 {
            return Err(GeomError::Degenerate { method: METHOD, reason: "points are collinear or repeated" });
        }
        smallest_eigenvectors::<1>(&ata).0[0]
    };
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
