//! Point-set and rotation alignment: Umeyama/Horn similarity, Kabsch rotation and the hand–eye
//! rotation of two rigidly coupled cameras.

use crate::error::{check_finite, check_pairs};
use crate::lie::{nearest_rotation, so3_log, Sim3};
use crate::GeomError;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Rotation `R` minimizing `Σ wᵢ |bᵢ − R aᵢ|²` (Kabsch) for direction or centred-point pairs;
/// `weights` may be empty (all 1). Needs two non-parallel pairs.
pub fn kabsch(
    a: &[Vector3<f64>],
    b: &[Vector3<f64>],
    weights: &[f64],
) -> Result<UnitQuaternion<f64>, GeomError> {
    const METHOD: &str = "kabsch";
    check_pairs(METHOD, a.len(), b.len(), 2)?;
    check_finite(METHOD, a.iter().chain(b))?;
    if !weights.is_empty() && weights.len() != a.len() {
        return Err(GeomError::LengthMismatch { method: METHOD, left: a.len(), right: weights.len() });
    }
    if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "weights",
            requirement: "finite and ≥ 0",
        });
    }
    let weight = |i: usize| if weights.is_empty() { 1.0 } else { weights[i] };
    let mut cov = Matrix3::zeros();
    for (i, (p, q)) in a.iter().zip(b).enumerate() {
        cov += q * p.transpose() * weight(i);
    }
    nearest_rotation(&cov)
        .map_err(|_| GeomError::Degenerate { method: METHOD, reason: "all pairs are parallel or zero" })
}

/// Similarity `S` minimizing `Σ |dstᵢ − S(srcᵢ)|²` (Umeyama 1991; Horn's closed form); with
/// `with_scale = false` the scale is fixed to 1 (rigid). Needs three non-collinear points.
pub fn umeyama(src: &[Vector3<f64>], dst: &[Vector3<f64>], with_scale: bool) -> Result<Sim3, GeomError> {
    const METHOD: &str = "umeyama";
    check_pairs(METHOD, src.len(), dst.len(), 3)?;
    check_finite(METHOD, src.iter().chain(dst))?;
    let n = src.len() as f64;
    let mean_src = src.iter().sum::<Vector3<f64>>() / n;
    let mean_dst = dst.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    let mut var_src = 0.0;
    for (p, q) in src.iter().zip(dst) {
        let (p, q) = (p - mean_src, q - mean_dst);
        cov += q * p.transpose();
        var_src += p.norm_squared();
    }
    // A rank < 2 covariance means coincident or collinear source or destination points.
    let svd = cov.svd(false, false);
    let mut sv = [svd.singular_values[0], svd.singular_values[1], svd.singular_values[2]];
    sv.sort_by(|x, y| y.total_cmp(x));
    if sv[1] <= 1e-10 * sv[0] || sv[0] == 0.0 {
        return Err(GeomError::Degenerate { method: METHOD, reason: "points are coincident or collinear" });
    }
    let rotation = nearest_rotation(&cov)?;
    let r = rotation.to_rotation_matrix().into_inner();
    let scale = if with_scale { (r.transpose() * cov).trace() / var_src } else { 1.0 };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(GeomError::Degenerate {
            method: METHOD,
            reason: "non-positive scale (reflected point sets)",
        });
    }
    let translation = mean_dst - rotation * mean_src * scale;
    Ok(Sim3 { rotation, translation, scale })
}

/// Hand–eye rotation `X = R_a_from_b` of two rigidly coupled cameras from their paired relative
/// rotations `Aᵢ = R_a(j) R_a(i)ᵀ`, `Bᵢ = R_b(j) R_b(i)ᵀ` (each `cam_from_world`), which satisfy
/// `Aᵢ X = X Bᵢ`. Aligns the rotation axes (Park & Martin); needs two motions with non-parallel axes.
pub fn hand_eye_rotation(
    rel_a: &[UnitQuaternion<f64>],
    rel_b: &[UnitQuaternion<f64>],
) -> Result<UnitQuaternion<f64>, GeomError> {
    const METHOD: &str = "hand_eye_rotation";
    check_pairs(METHOD, rel_a.len(), rel_b.len(), 2)?;
    let axes_a: Vec<Vector3<f64>> = rel_a.iter().map(so3_log).collect();
    let axes_b: Vec<Vector3<f64>> = rel_b.iter().map(so3_log).collect();
    kabsch(&axes_b, &axes_a, &[]).map_err(|e| match e {
        GeomError::Degenerate { .. } => GeomError::Degenerate {
            method: METHOD,
            reason: "all relative rotations share one axis (or are zero)",
        },
        GeomError::NonFinite { index, .. } => GeomError::NonFinite { method: METHOD, index },
        other => other,
    })
}
