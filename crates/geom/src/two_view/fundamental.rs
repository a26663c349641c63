//! Fundamental matrix from pixel correspondences: normalized 8-point and 7-point.

use crate::error::{check_finite, check_pairs};
use crate::linalg::{hartley_normalize, mat3_from_row_major, null_space, null_vector};
use crate::GeomError;
use nalgebra::{Matrix3, Vector2};

/// Epipolar constraint row: coefficients of `F` (row-major) in `x2ᵀ F x1`.
fn epipolar_row(x1: &Vector2<f64>, x2: &Vector2<f64>) -> [f64; 9] {
    [x2.x * x1.x, x2.x * x1.y, x2.x, x2.y * x1.x, x2.y * x1.y, x2.y, x1.x, x1.y, 1.0]
}

/// A normalizing similarity and the normalized points.
type Normalized = (Matrix3<f64>, Vec<Vector2<f64>>);

/// Normalizes both point sets; `Degenerate` when either collapses to a point.
fn normalize_pair(
    method: &'static str,
    x1: &[Vector2<f64>],
    x2: &[Vector2<f64>],
) -> Result<(Normalized, Normalized), GeomError> {
    let coincident = GeomError::Degenerate { method, reason: "all points coincide" };
    Ok((hartley_normalize(x1).ok_or(coincident.clone())?, hartley_normalize(x2).ok_or(coincident)?))
}

/// Projects onto rank 2 by zeroing the smallest singular value.
fn enforce_rank2(f: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = f.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { return *f };
    let mut s = svd.singular_values;
    let imin = s.imin();
    s[imin] = 0.0;
    u * Matrix3::from_diagonal(&s) * vt
}

/// Undoes the normalization and scales to unit Frobenius norm.
fn denormalize(f: &Matrix3<f64>, t1: &Matrix3<f64>, t2: &Matrix3<f64>) -> Matrix3<f64> {
    let f = t2.transpose() * f * t1;
    f / f.norm()
}

/// Normalized 8-point fundamental matrix (Hartley) from ≥ 8 pixel correspondences, rank 2,
/// unit Frobenius norm. Fails when the points do not determine `F` (e.g. all on a plane).
pub fn fundamental_8point(x1: &[Vector2<f64>], x2: &[Vector2<f64>]) -> Result<Matrix3<f64>, GeomError> {
    const METHOD: &str = "fundamental_8point";
    check_pairs(METHOD, x1.len(), x2.len(), 8)?;
    check_finite(METHOD, x1.iter().chain(x2))?;
    let ((t1, n1), (t2, n2)) = normalize_pair(METHOD, x1, x2)?;
    let rows: Vec<[f64; 9]> = n1.iter().zip(&n2).map(|(p, q)| epipolar_row(p, q)).collect();
    let f = null_vector(&rows).ok_or(GeomError::Degenerate {
        method: METHOD,
        reason: "F is not unique (planar or repeated points)",
    })?;
    Ok(denormalize(&enforce_rank2(&mat3_from_row_major(&f)), &t1, &t2))
}

/// 7-point fundamental matrices (up to three, rank 2, unit norm) from exactly 7 pixel
/// correspondences.
pub fn fundamental_7point(x1: &[Vector2<f64>], x2: &[Vector2<f64>]) -> Result<Vec<Matrix3<f64>>, GeomError> {
    const METHOD: &str = "fundamental_7point";
    check_pairs(METHOD, x1.len(), x2.len(), 7)?;
    if x1.len() != 7 {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "points",
            requirement: "exactly 7 correspondences",
        });
    }
    check_finite(METHOD, x1.iter().chain(x2))?;
    let ((t1, n1), (t2, n2)) = normalize_pair(METHOD, x1, x2)?;
    let rows: [[f64; 9]; 7] = std::array::from_fn(|i| epipolar_row(&n1[i], &n2[i]));
    let [a, b] = null_space::<7, 2>(rows)
        .ok_or(GeomError::Degenerate { method: METHOD, reason: "correspondences are linearly dependent" })?;
    let (f1, f2) = (mat3_from_row_major(&a), mat3_from_row_major(&b));
    // det(λ F1 + (1 − λ) F2) = c3 λ³ + c2 λ² + c1 λ + c0, fitted from four evaluations.
    let p = |l: f64| (f1 * l + f2 * (1.0 - l)).determinant();
    let (p0, p1, pm1, p2) = (p(0.0), p(1.0), p(-1.0), p(2.0));
    let c0 = p0;
    let c2 = 0.5 * (p1 + pm1) - c0;
    let s = 0.5 * (p1 - pm1);
    let c3 = (p2 - 4.0 * c2 - c0 - 2.0 * s) / 6.0;
    let c1 = s - c3;
    let (roots, n) = crate::poly::solve_cubic(c3, c2, c1, c0);
    Ok(roots[..n].iter().map(|&l| denormalize(&(f1 * l + f2 * (1.0 - l)), &t1, &t2)).collect())
}
