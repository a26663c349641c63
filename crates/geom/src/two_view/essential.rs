//! Essential matrix from bearings: 5-point (Stewénius' action-matrix form of Nistér's
//! constraints), 8-point, and decomposition to the relative pose with cheirality.

use crate::error::{check_finite, check_pairs};
use crate::lie::Se3;
use crate::linalg::{mat3_from_row_major, null_space, null_vector};
use crate::triangulate::ray_depths;
use crate::GeomError;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Polynomial in (x, y, z) of degree ≤ 1: coefficients of `[x, y, z, 1]`.
type Linear = [f64; 4];
/// Degree ≤ 2: `[x², xy, xz, y², yz, z², x, y, z, 1]`.
type Quadratic = [f64; 10];
/// Degree ≤ 3: `[x³, x²y, x²z, xy², xyz, xz², y³, y²z, yz², z³, x², xy, xz, y², yz, z², x, y, z, 1]`.
type Cubic = [f64; 20];

/// Monomial index of (linear i) × (linear j) in [`Quadratic`].
const LIN_LIN: [[usize; 4]; 4] = [[0, 1, 2, 6], [1, 3, 4, 7], [2, 4, 5, 8], [6, 7, 8, 9]];
/// Monomial index of (quadratic i) × (linear j) in [`Cubic`].
const QUAD_LIN: [[usize; 4]; 10] = [
    [0, 1, 2, 10],
    [1, 3, 4, 11],
    [2, 4, 5, 12],
    [3, 6, 7, 13],
    [4, 7, 8, 14],
    [5, 8, 9, 15],
    [10, 11, 12, 16],
    [11, 13, 14, 17],
    [12, 14, 15, 18],
    [16, 17, 18, 19],
];

fn mul_ll(a: &Linear, b: &Linear) -> Quadratic {
    let mut out = [0.0; 10];
    for i in 0..4 {
        for j in 0..4 {
            out[LIN_LIN[i][j]] += a[i] * b[j];
        }
    }
    out
}

fn mul_ql(a: &Quadratic, b: &Linear) -> Cubic {
    let mut out = [0.0; 20];
    for i in 0..10 {
        for j in 0..4 {
            out[QUAD_LIN[i][j]] += a[i] * b[j];
        }
    }
    out
}

/// The ten cubic constraints `det E = 0` and `2 E Eᵀ E − tr(E Eᵀ) E = 0` on
/// `E = x X + y Y + z Z + W`.
fn constraints(basis: &[SVector<f64, 9>; 4]) -> [Cubic; 10] {
    let e: [Linear; 9] = std::array::from_fn(|k| [basis[0][k], basis[1][k], basis[2][k], basis[3][k]]);
    let at = |i: usize, j: usize| &e[3 * i + j];
    let mut eet = [[[0.0; 10]; 3]; 3];
    for (i, row) in eet.iter_mut().enumerate() {
        for (j, q) in row.iter_mut().enumerate() {
            for k in 0..3 {
                let p = mul_ll(at(i, k), at(j, k));
                q.iter_mut().zip(&p).for_each(|(a, b)| *a += b);
            }
        }
    }
    let trace: Quadratic = std::array::from_fn(|m| eet[0][0][m] + eet[1][1][m] + eet[2][2][m]);
    let mut out = [[0.0; 20]; 10];
    for i in 0..3 {
        for j in 0..3 {
            let row = &mut out[1 + 3 * i + j];
            for (k, q) in eet[i].iter().enumerate() {
                let p = mul_ql(q, at(k, j));
                row.iter_mut().zip(&p).for_each(|(a, b)| *a += 2.0 * b);
            }
            let p = mul_ql(&trace, at(i, j));
            row.iter_mut().zip(&p).for_each(|(a, b)| *a -= b);
        }
    }
    let minor = |a: (usize, usize), b: (usize, usize), c: (usize, usize), d: (usize, usize)| {
        let p = mul_ll(at(a.0, a.1), at(b.0, b.1));
        let q = mul_ll(at(c.0, c.1), at(d.0, d.1));
        let r: Quadratic = std::array::from_fn(|m| p[m] - q[m]);
        r
    };
    let terms = [
        (mul_ql(&minor((1, 1), (2, 2), (1, 2), (2, 1)), at(0, 0)), 1.0),
        (mul_ql(&minor((1, 0), (2, 2), (1, 2), (2, 0)), at(0, 1)), -1.0),
        (mul_ql(&minor((1, 0), (2, 1), (1, 1), (2, 0)), at(0, 2)), 1.0),
    ];
    for (p, sign) in terms {
        out[0].iter_mut().zip(&p).for_each(|(a, b)| *a += sign * b);
    }
    out
}

/// Gauss–Jordan elimination of the ten cubic monomials; returns `B` with
/// `cubic_i = −B_i · [x², xy, xz, y², yz, z², x, y, z, 1]`.
fn eliminate(mut m: [Cubic; 10]) -> Option<[[f64; 10]; 10]> {
    for c in 0..10 {
        let pivot = (c..10).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))?;
        if m[pivot][c].abs() < 1e-14 {
            return None;
        }
        m.swap(c, pivot);
        let inv = 1.0 / m[c][c];
        m[c].iter_mut().for_each(|v| *v *= inv);
        let pivot_row = m[c];
        for (r, row) in m.iter_mut().enumerate() {
            if r != c && row[c] != 0.0 {
                let f = row[c];
                row.iter_mut().zip(&pivot_row).for_each(|(v, p)| *v -= f * p);
            }
        }
    }
    Some(std::array::from_fn(|i| std::array::from_fn(|j| m[i][10 + j])))
}

/// Essential matrices (unit Frobenius norm, up to ten) consistent with exactly five bearing
/// correspondences `b2ᵀ E b1 = 0`.
pub fn essential_5point(b1: &[Vector3<f64>], b2: &[Vector3<f64>]) -> Result<Vec<Matrix3<f64>>, GeomError> {
    const METHOD: &str = "essential_5point";
    check_pairs(METHOD, b1.len(), b2.len(), 5)?;
    if b1.len() != 5 {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "bearings",
            requirement: "exactly 5 correspondences",
        });
    }
    check_finite(METHOD, b1.iter().chain(b2))?;
    let rows: [[f64; 9]; 5] = std::array::from_fn(|i| {
        let (p, q) = (b1[i].normalize(), b2[i].normalize());
        std::array::from_fn(|k| q[k / 3] * p[k % 3])
    });
    let basis = null_space::<5, 4>(rows)
        .ok_or(GeomError::Degenerate { method: METHOD, reason: "bearings are linearly dependent" })?;
    let Some(b) = eliminate(constraints(&basis)) else { return Ok(Vec::new()) };
    // Action matrix of multiplication by x on the monomial basis.
    let mut action = SMatrix::<f64, 10, 10>::zeros();
    for i in 0..6 {
        for j in 0..10 {
            action[(i, j)] = -b[i][j];
        }
    }
    for (row, col) in [(6, 0), (7, 1), (8, 2), (9, 6)] {
        action[(row, col)] = 1.0;
    }
    let mut out = Vec::new();
    if !action.iter().all(|v| v.is_finite()) {
        return Ok(out);
    }
    // Bounded Schur iterations: a badly conditioned (outlier) sample must not stall the solver.
    let Some(schur) = nalgebra::Schur::try_new(action, 4.0 * f64::EPSILON, 400) else { return Ok(out) };
    for lambda in schur.complex_eigenvalues().iter() {
        if lambda.im.abs() > 1e-8 * (1.0 + lambda.re.abs()) {
            continue;
        }
        let Some(v) = eigenvector(&action, lambda.re) else { continue };
        if v[9].abs() < 1e-12 {
            continue;
        }
        let (x, y, z) = (v[6] / v[9], v[7] / v[9], v[8] / v[9]);
        let e = basis[0] * x + basis[1] * y + basis[2] * z + basis[3];
        let e = mat3_from_row_major(&e);
        out.push(e / e.norm());
    }
    Ok(out)
}

/// Eigenvector of `a` for the real eigenvalue `lambda`, by two steps of inverse iteration.
fn eigenvector(a: &SMatrix<f64, 10, 10>, lambda: f64) -> Option<SVector<f64, 10>> {
    let shift = lambda + 1e-10 * (1.0 + lambda.abs());
    let lu = (a - SMatrix::<f64, 10, 10>::identity() * shift).lu();
    let mut v = SVector::<f64, 10>::repeat(1.0);
    for _ in 0..2 {
        v = lu.solve(&v)?;
        let n = v.norm();
        if !n.is_finite() || n == 0.0 {
            return None;
        }
        v /= n;
    }
    Some(v)
}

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

/// Relative poses `cam2_from_cam1` (unit translation) from exactly five bearing correspondences:
/// every 5-point essential matrix's decompositions that put all five points in front.
pub fn relative_pose_5point(b1: &[Vector3<f64>], b2: &[Vector3<f64>]) -> Result<Vec<Se3>, GeomError> {
    let mut poses = Vec::new();
    for e in essential_5point(b1, b2)? {
        let Ok(candidates) = decompose_essential(&e) else { continue };
        poses.extend(candidates.into_iter().filter(|c| count_in_front(c, b1, b2) == b1.len()));
    }
    Ok(poses)
}
