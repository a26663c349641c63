//! Essential matrix from bearings: 8-point, and decomposition to the relative pose with
//! cheirality (the 5-point solver is in `five_point`).

use crate::error::{check_finite, check_pairs};
use crate::lie::Se3;
use crate::linalg::{mat3_from_row_major, null_vector};
use crate::triangulate::ray_depths;
use crate::GeomError;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Linear essential matrix from ≥ 8 bearing correspondences, projected onto the essential
/// manifold (singular values 1, 1, 0).
pub fn essential_8point(b1: &[Vector3<f64>], b2: &[Vector3<f64>]) -> Result<Matrix3<f64>, GeomError> {
    const METHOD: &str = "essential_8point";
    check_pairs(METHOD, b1.len(), b2.len(), 8)?;
    check_finite(METHOD, b1.iter().chain(b2))?;
    let rows: Vec<[f64; 9]> = b1
        .iter()
        .zip(b2)
        .map(|(p, q)| {
            let (p, q) = (p.normalize(), q.normalize());
            std::array::from_fn(|k| q[k / 3] * p[k % 3])
        })
        .collect();
    let e = null_vector(&rows).ok_or(GeomError::Degenerate {
        method: METHOD,
        reason: "E is not unique (too few independent bearings)",
    })?;
    let svd = mat3_from_row_major(&e).svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(GeomError::Degenerate { method: METHOD, reason: "SVD failed" });
    };
    let mut s = Vector3::repeat(1.0);
    s[svd.singular_values.imin()] = 0.0;
    let e = u * Matrix3::from_diagonal(&s) * vt;
    Ok(e / e.norm())
}

/// The four relative poses `cam2_from_cam1` (unit translation) of an essential matrix:
/// `R ∈ {U W Vᵀ, U Wᵀ Vᵀ}`, `t = ±u₃`.
pub fn decompose_essential(e: &Matrix3<f64>) -> Result<[Se3; 4], GeomError> {
    const METHOD: &str = "decompose_essential";
    if !e.iter().all(|v| v.is_finite()) {
        return Err(GeomError::NonFinite { method: METHOD, index: 0 });
    }
    let svd = e.svd(true, true);
    let (Some(mut u), Some(mut vt)) = (svd.u, svd.v_t) else {
        return Err(GeomError::Degenerate { method: METHOD, reason: "SVD failed" });
    };
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    if svd.singular_values[order[1]] <= 1e-12 * svd.singular_values[order[0]].max(f64::MIN_POSITIVE) {
        return Err(GeomError::Degenerate { method: METHOD, reason: "essential matrix has rank < 2" });
    }
    // Reorder so singular values descend, then make U and V proper rotations.
    u = Matrix3::from_columns(&[u.column(order[0]), u.column(order[1]), u.column(order[2])]);
    vt = Matrix3::from_rows(&[vt.row(order[0]), vt.row(order[1]), vt.row(order[2])]);
    if u.determinant() < 0.0 {
        u.column_mut(2).neg_mut();
    }
    if vt.determinant() < 0.0 {
        vt.row_mut(2).neg_mut();
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let rot = |m: Matrix3<f64>| UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    let (ra, rb) = (rot(u * w * vt), rot(u * w.transpose() * vt));
    let t: Vector3<f64> = u.column(2).into_owned();
    Ok([Se3::new(ra, t), Se3::new(ra, -t), Se3::new(rb, t), Se3::new(rb, -t)])
}

/// The two rotations and the unit translation of an essential matrix known to be exact up to
/// scale (singular values σ, σ, 0, as the 5-point solutions are), without an SVD: `t` spans
/// the left null space, and for `E = [t]× R` scaled to `|E|_F = √2`, `R = cof(E) − [t]× E`;
/// the twisted rotation is `(2 t tᵀ − I) R`. The four poses pair each rotation with `±t`.
/// `None` when `E` has rank < 2.
pub(super) fn decompose_exact_essential(e: &Matrix3<f64>) -> Option<([Matrix3<f64>; 2], Vector3<f64>)> {
    let (c0, c1, c2) = (e.column(0), e.column(1), e.column(2));
    let t = [c0.cross(&c1), c1.cross(&c2), c2.cross(&c0)]
        .into_iter()
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))?;
    let (t_norm, e_norm) = (t.norm(), e.norm());
    if !(t_norm > 1e-12 * e_norm * e_norm && t_norm.is_finite()) {
        return None;
    }
    let t = t / t_norm;
    let e = e * (std::f64::consts::SQRT_2 / e_norm);
    let cofactor = Matrix3::from_columns(&[
        e.column(1).cross(&e.column(2)),
        e.column(2).cross(&e.column(0)),
        e.column(0).cross(&e.column(1)),
    ]);
    let ra = cofactor - crate::lie::hat(&t) * e;
    let rb = (t * t.transpose() * 2.0 - Matrix3::identity()) * ra;
    Some(([ra, rb], t))
}

/// Which of `±t` puts every correspondence in front of both cameras of `(r, ±t)`: `Some(1.0)`
/// for `t`, `Some(-1.0)` for `−t`, `None` for neither. The depths of [`ray_depths`] flip sign
/// with `t`, so one pass over the data decides both.
pub(super) fn front_sign(
    r: &Matrix3<f64>,
    t: &Vector3<f64>,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
) -> Option<f64> {
    let (mut plus, mut minus) = (true, true);
    for (p, q) in b1.iter().zip(b2) {
        // Least squares d1 u + t = d2 q (u = R p): numerators of d1 and d2 over a positive
        // determinant.
        let u = r * p;
        let (uu, qq, uq) = (u.norm_squared(), q.norm_squared(), u.dot(q));
        let det = uu * qq - uq * uq;
        if det <= 1e-14 * uu * qq {
            return None;
        }
        let (ut, qt) = (u.dot(t), q.dot(t));
        let (d1, d2) = (uq * qt - qq * ut, uu * qt - uq * ut);
        plus &= d1 > 0.0 && d2 > 0.0;
        minus &= d1 < 0.0 && d2 < 0.0;
        if !(plus || minus) {
            return None;
        }
    }
    Some(if plus { 1.0 } else { -1.0 })
}

/// Number of correspondences triangulating in front of both cameras of `rel = cam2_from_cam1`.
fn count_in_front(rel: &Se3, b1: &[Vector3<f64>], b2: &[Vector3<f64>]) -> usize {
    b1.iter()
        .zip(b2)
        .filter(|(p, q)| matches!(ray_depths(rel, p, q), Some((d1, d2)) if d1 > 0.0 && d2 > 0.0))
        .count()
}

/// The decomposition of `e` with the most correspondences in front of both cameras; fails when
/// none has any.
pub fn relative_pose_from_essential(
    e: &Matrix3<f64>,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
) -> Result<Se3, GeomError> {
    const METHOD: &str = "relative_pose_from_essential";
    check_pairs(METHOD, b1.len(), b2.len(), 1)?;
    let candidates = decompose_essential(e)?;
    let (best, count) = candidates
        .iter()
        .map(|c| (c, count_in_front(c, b1, b2)))
        .max_by_key(|&(_, n)| n)
        .expect("four candidates");
    if count == 0 {
        return Err(GeomError::NoSolution { method: METHOD });
    }
    Ok(*best)
}
