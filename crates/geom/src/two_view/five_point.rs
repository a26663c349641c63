//! Five-point essential matrix (Nistér 2004, hidden-variable form): the four-dimensional null
//! space of the epipolar constraints, the ten cubic constraints on it, Gauss–Jordan elimination
//! in Nistér's monomial order, the degree-10 polynomial `det B(z) = 0` and its real roots by
//! Sturm sequences. Fixed-size arrays throughout: no heap allocation per solve.

use super::essential::{decompose_exact_essential, front_sign};
use crate::error::{check_finite, check_pairs};
use crate::lie::Se3;
use crate::linalg::{mat3_from_row_major, max_abs, null_space};
use crate::poly::{real_roots, MAX_DEGREE};
use crate::GeomError;
use nalgebra::{Matrix3, Rotation3, SVector, UnitQuaternion, Vector3};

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

/// Columns of [`Cubic`] in Nistér's monomial order: the ten eliminated monomials
/// `[x³, y³, x²y, xy², x²z, x², y²z, y², xyz, xy]`, then the tail
/// `[xz², xz, x, yz², yz, y, z³, z², z, 1]`.
const NISTER_ORDER: [usize; 20] = [0, 6, 1, 3, 2, 10, 7, 13, 4, 11, 5, 12, 16, 8, 14, 17, 9, 15, 18, 19];

/// Gauss–Jordan elimination of the ten leading monomials (partial pivoting, `scale` = largest
/// absolute coefficient of `cubics`); returns the tails of the reduced rows 4..10
/// (`x²z, x², y²z, y², xyz, xy` + tail · coefficients = 0), or `None` when the leading block is
/// singular.
fn reduced_tails(cubics: &[Cubic; 10], scale: f64) -> Option<[[f64; 10]; 6]> {
    let mut m: [[f64; 20]; 10] = std::array::from_fn(|r| std::array::from_fn(|c| cubics[r][NISTER_ORDER[c]]));
    // Forward elimination to upper-triangular form.
    for c in 0..10 {
        let mut pivot = c;
        for r in c + 1..10 {
            if m[r][c].abs() > m[pivot][c].abs() {
                pivot = r;
            }
        }
        if m[pivot][c].abs() <= 1e-14 * scale || m[pivot][c].is_nan() {
            return None;
        }
        m.swap(c, pivot);
        let pivot_row = m[c];
        for row in m.iter_mut().skip(c + 1) {
            let f = row[c] / pivot_row[c];
            if f != 0.0 {
                for (v, p) in row[c..].iter_mut().zip(&pivot_row[c..]) {
                    *v -= f * p;
                }
            }
        }
    }
    // Back substitution for the six rows that are used.
    let mut tails = [[0.0; 10]; 6];
    for r in (4..10).rev() {
        let mut t: [f64; 10] = std::array::from_fn(|k| m[r][10 + k]);
        for c in r + 1..10 {
            let f = m[r][c];
            t.iter_mut().zip(&tails[c - 4]).for_each(|(v, below)| *v -= f * below);
        }
        let inv = 1.0 / m[r][r];
        tails[r - 4] = t.map(|v| v * inv);
    }
    Some(tails)
}

/// One row of `B(z)`: coefficients (ascending powers of z) of x, y and 1 in `B(z)·[x, y, 1]ᵀ = 0`.
#[derive(Clone, Copy)]
struct HiddenRow {
    x: [f64; 4],
    y: [f64; 4],
    one: [f64; 5],
}

impl HiddenRow {
    /// `row_a − z·row_b` for a reduced pair whose leading monomials differ by a factor z.
    fn from_pair(a: &[f64; 10], b: &[f64; 10]) -> Self {
        let cubic = |o: usize| [a[o + 2], a[o + 1] - b[o + 2], a[o] - b[o + 1], -b[o]];
        Self { x: cubic(0), y: cubic(3), one: [a[9], a[8] - b[9], a[7] - b[8], a[6] - b[7], -b[6]] }
    }

    /// The row evaluated at `z`: `[bx, by, b1]`.
    fn at(&self, z: f64) -> Vector3<f64> {
        let horner = |p: &[f64]| p.iter().rev().fold(0.0, |acc, c| acc * z + c);
        Vector3::new(horner(&self.x), horner(&self.y), horner(&self.one))
    }
}

/// Product of two polynomials (ascending coefficients); `C` must equal `A + B − 1`.
fn poly_mul<const A: usize, const B: usize, const C: usize>(a: &[f64; A], b: &[f64; B]) -> [f64; C] {
    debug_assert_eq!(C, A + B - 1);
    let mut out = [0.0; C];
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
    out
}

fn poly_sub<const N: usize>(a: &[f64; N], b: &[f64; N]) -> [f64; N] {
    std::array::from_fn(|i| a[i] - b[i])
}

/// `det B(z)` (degree 10, ascending) by cofactor expansion along the first row.
fn hidden_determinant(rows: &[HiddenRow; 3]) -> [f64; 11] {
    let [r0, r1, r2] = rows;
    let m_x: [f64; 8] = poly_sub(&poly_mul(&r1.y, &r2.one), &poly_mul(&r2.y, &r1.one));
    let m_y: [f64; 8] = poly_sub(&poly_mul(&r1.x, &r2.one), &poly_mul(&r2.x, &r1.one));
    let m_1: [f64; 7] = poly_sub(&poly_mul(&r1.x, &r2.y), &poly_mul(&r2.x, &r1.y));
    let (a, b, c): ([f64; 11], [f64; 11], [f64; 11]) =
        (poly_mul(&r0.x, &m_x), poly_mul(&r0.y, &m_y), poly_mul(&r0.one, &m_1));
    std::array::from_fn(|i| a[i] - b[i] + c[i])
}

/// `[x, y]` with `B(z)·[x, y, 1]ᵀ = 0`: the null vector of the 3×3 matrix as the largest cross
/// product of two of its rows; `None` when it has no finite dehomogenization.
fn hidden_null_xy(rows: &[HiddenRow; 3], z: f64) -> Option<(f64, f64)> {
    let [a, b, c] = rows.map(|r| r.at(z));
    let v = [a.cross(&b), b.cross(&c), c.cross(&a)]
        .into_iter()
        .max_by(|p, q| p.norm_squared().total_cmp(&q.norm_squared()))?;
    (v.z.abs() > 1e-12 * v.norm() && v.iter().all(|e| e.is_finite())).then(|| (v.x / v.z, v.y / v.z))
}

/// The monomials of [`Cubic`] at `(x, y, z)`.
fn cubic_monomials(v: &Vector3<f64>) -> Cubic {
    let (x, y, z) = (v.x, v.y, v.z);
    let q = [x * x, x * y, x * z, y * y, y * z, z * z];
    [
        x * q[0],
        y * q[0],
        z * q[0],
        x * q[3],
        x * q[4],
        x * q[5],
        y * q[3],
        z * q[3],
        y * q[5],
        z * q[5],
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        q[5],
        x,
        y,
        z,
        1.0,
    ]
}

/// Partial derivatives `[∂/∂x, ∂/∂y, ∂/∂z]` of the monomials of [`Cubic`] at `(x, y, z)`.
fn cubic_monomial_gradients(v: &Vector3<f64>) -> [Cubic; 3] {
    let (x, y, z) = (v.x, v.y, v.z);
    let d_x = [
        3.0 * x * x,
        2.0 * x * y,
        2.0 * x * z,
        y * y,
        y * z,
        z * z,
        0.0,
        0.0,
        0.0,
        0.0,
        2.0 * x,
        y,
        z,
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        0.0,
    ];
    let d_y = [
        0.0,
        x * x,
        0.0,
        2.0 * x * y,
        x * z,
        0.0,
        3.0 * y * y,
        2.0 * y * z,
        z * z,
        0.0,
        0.0,
        x,
        0.0,
        2.0 * y,
        z,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
    ];
    let d_z = [
        0.0,
        0.0,
        x * x,
        0.0,
        x * y,
        2.0 * x * z,
        0.0,
        y * y,
        2.0 * y * z,
        3.0 * z * z,
        0.0,
        0.0,
        x,
        0.0,
        y,
        2.0 * z,
        0.0,
        0.0,
        1.0,
        0.0,
    ];
    [d_x, d_y, d_z]
}

/// Gauss–Newton polish of a root `(x, y, z)` on the ten original cubic constraints, which are
/// better conditioned than the degree-10 polynomial when roots cluster; at most three steps,
/// each kept only when it lowers the residual. `None` when the result still violates the
/// constraints (a spurious root of an ill-conditioned polynomial).
/// `coefficient_scale` is the largest absolute coefficient of `cubics`.
fn polish_root(cubics: &[Cubic; 10], coefficient_scale: f64, mut v: Vector3<f64>) -> Option<Vector3<f64>> {
    let residuals = |v: &Vector3<f64>| -> ([f64; 10], f64, f64) {
        let m = cubic_monomials(v);
        let scale = max_abs(&m);
        let f: [f64; 10] = std::array::from_fn(|i| cubics[i].iter().zip(&m).map(|(c, x)| c * x).sum());
        (f, f.iter().map(|r| r * r).sum(), scale)
    };
    let (mut f, mut cost, mut scale) = residuals(&v);
    for _ in 0..3 {
        if cost.sqrt() <= 1e-13 * coefficient_scale * scale {
            break;
        }
        let grads = cubic_monomial_gradients(&v);
        let mut jtj = Matrix3::zeros();
        let mut jtf = Vector3::zeros();
        for (row, fi) in cubics.iter().zip(&f) {
            let j = Vector3::from_fn(|k, _| row.iter().zip(&grads[k]).map(|(c, d)| c * d).sum());
            jtj += j * j.transpose();
            jtf += j * *fi;
        }
        let Some(step) = jtj.lu().solve(&-jtf) else { break };
        let candidate = v + step;
        let (f_new, cost_new, scale_new) = residuals(&candidate);
        if cost_new >= cost || cost_new.is_nan() {
            break;
        }
        (v, f, cost, scale) = (candidate, f_new, cost_new, scale_new);
    }
    (cost.sqrt() <= 1e-9 * coefficient_scale * scale).then_some(v)
}

/// Modified Gram–Schmidt: an orthonormal basis of the same span, which keeps the cubic
/// constraints (and so the degree-10 polynomial) well conditioned.
fn orthonormalized(mut basis: [SVector<f64, 9>; 4]) -> [SVector<f64, 9>; 4] {
    for i in 0..4 {
        for j in 0..i {
            let d = basis[i].dot(&basis[j]);
            basis[i] -= basis[j] * d;
        }
        basis[i].normalize_mut();
    }
    basis
}

/// Up to ten essential matrices (unit Frobenius norm), stored inline.
pub(crate) struct Essentials {
    matrices: [Matrix3<f64>; MAX_DEGREE],
    len: usize,
}

impl Essentials {
    /// The solutions found.
    pub(crate) fn as_slice(&self) -> &[Matrix3<f64>] {
        &self.matrices[..self.len]
    }
}

/// The five-point solutions for unit-normalizable bearing pairs; `Degenerate` when the epipolar
/// constraints are rank deficient, `NonFinite` for NaN/∞ input.
pub(crate) fn solve_5point(b1: &[Vector3<f64>; 5], b2: &[Vector3<f64>; 5]) -> Result<Essentials, GeomError> {
    const METHOD: &str = "essential_5point";
    check_finite(METHOD, b1.iter().chain(b2))?;
    let rows: [[f64; 9]; 5] = std::array::from_fn(|i| {
        let (p, q) = (b1[i].normalize(), b2[i].normalize());
        std::array::from_fn(|k| q[k / 3] * p[k % 3])
    });
    let basis = null_space::<5, 4>(rows)
        .ok_or(GeomError::Degenerate { method: METHOD, reason: "bearings are linearly dependent" })?;
    let basis = orthonormalized(basis);
    let mut out = Essentials { matrices: [Matrix3::zeros(); MAX_DEGREE], len: 0 };
    let cubics = constraints(&basis);
    let scale = max_abs(cubics.iter().flatten());
    if !(scale.is_finite() && scale > 0.0) {
        return Ok(out);
    }
    let Some(t) = reduced_tails(&cubics, scale) else { return Ok(out) };
    let rows = [
        HiddenRow::from_pair(&t[0], &t[1]),
        HiddenRow::from_pair(&t[2], &t[3]),
        HiddenRow::from_pair(&t[4], &t[5]),
    ];
    let mut zs = [0.0; MAX_DEGREE];
    let det = hidden_determinant(&rows);
    // Drop vanishing leading coefficients (roots at infinity).
    let det_scale = max_abs(&det);
    let degree = (1..=10).rev().find(|&d| det[d].abs() > 1e-14 * det_scale).unwrap_or(0);
    let count = real_roots(&det[..=degree], &mut zs);
    for &z in &zs[..count] {
        let Some((x, y)) = hidden_null_xy(&rows, z) else { continue };
        let Some(v) = polish_root(&cubics, scale, Vector3::new(x, y, z)) else { continue };
        let e: SVector<f64, 9> = basis[0] * v.x + basis[1] * v.y + basis[2] * v.z + basis[3];
        let e = mat3_from_row_major(&e);
        let norm = e.norm();
        if norm.is_finite() && norm > 0.0 {
            out.matrices[out.len] = e / norm;
            out.len += 1;
        }
    }
    Ok(out)
}

/// Exactly five bearings.
type FiveBearings = [Vector3<f64>; 5];

/// The paired slices as arrays of exactly five; typed errors for other lengths.
fn five(
    method: &'static str,
    b1: &[Vector3<f64>],
    b2: &[Vector3<f64>],
) -> Result<(FiveBearings, FiveBearings), GeomError> {
    check_pairs(method, b1.len(), b2.len(), 5)?;
    match (<[Vector3<f64>; 5]>::try_from(b1), <[Vector3<f64>; 5]>::try_from(b2)) {
        (Ok(a), Ok(b)) => Ok((a, b)),
        _ => Err(GeomError::InvalidParameter {
            method,
            name: "bearings",
            requirement: "exactly 5 correspondences",
        }),
    }
}

/// Essential matrices (unit Frobenius norm, up to ten) consistent with exactly five bearing
/// correspondences `b2ᵀ E b1 = 0`.
pub fn essential_5point(b1: &[Vector3<f64>], b2: &[Vector3<f64>]) -> Result<Vec<Matrix3<f64>>, GeomError> {
    let (b1, b2) = five("essential_5point", b1, b2)?;
    Ok(solve_5point(&b1, &b2)?.as_slice().to_vec())
}

/// Calls `found` with every relative pose `cam2_from_cam1` (unit translation) of the five-point
/// essential matrices that puts all five points in front of both cameras.
pub(crate) fn for_each_pose_5point(
    b1: &[Vector3<f64>; 5],
    b2: &[Vector3<f64>; 5],
    mut found: impl FnMut(Se3),
) -> Result<(), GeomError> {
    for e in solve_5point(b1, b2)?.as_slice() {
        let Some((rotations, t)) = decompose_exact_essential(e) else { continue };
        for r in &rotations {
            if let Some(sign) = front_sign(r, &t, b1, b2) {
                let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
                found(Se3::new(q, t * sign));
            }
        }
    }
    Ok(())
}

/// Relative poses `cam2_from_cam1` (unit translation) from exactly five bearing correspondences:
/// every 5-point essential matrix's decompositions that put all five points in front.
pub fn relative_pose_5point(b1: &[Vector3<f64>], b2: &[Vector3<f64>]) -> Result<Vec<Se3>, GeomError> {
    let (b1, b2) = five("relative_pose_5point", b1, b2)?;
    let mut poses = Vec::new();
    for_each_pose_5point(&b1, &b2, |p| poses.push(p))?;
    Ok(poses)
}
