//! Small dense linear-algebra helpers for the solvers: null spaces of short wide systems,
//! least-squares null vectors, Hartley normalization and Levenberg–Marquardt damping.

use nalgebra::{Matrix3, SMatrix, SVector, Vector2};

/// Basis of the null space of an `R × 9` system (`R + K = 9`, full row rank) by Gauss–Jordan
/// elimination with full pivoting; `None` when the rows are rank deficient.
pub(crate) fn null_space<const R: usize, const K: usize>(
    mut a: [[f64; 9]; R],
) -> Option<[SVector<f64, 9>; K]> {
    debug_assert_eq!(R + K, 9);
    let mut cols: [usize; 9] = std::array::from_fn(|i| i);
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return None;
    }
    for r in 0..R {
        // Full pivot over the remaining block.
        let (mut pr, mut pc, mut best) = (r, r, 0.0);
        for (i, row) in a.iter().enumerate().skip(r) {
            for (j, &col) in cols.iter().enumerate().skip(r) {
                if row[col].abs() > best {
                    (pr, pc, best) = (i, j, row[col].abs());
                }
            }
        }
        if best <= 1e-13 * scale {
            return None;
        }
        a.swap(r, pr);
        cols.swap(r, pc);
        let pivot_col = cols[r];
        let inv = 1.0 / a[r][pivot_col];
        for v in a[r].iter_mut() {
            *v *= inv;
        }
        let pivot_row = a[r];
        for (i, row) in a.iter_mut().enumerate() {
            if i != r {
                let f = row[pivot_col];
                if f != 0.0 {
                    for (v, p) in row.iter_mut().zip(&pivot_row) {
                        *v -= f * p;
                    }
                }
            }
        }
    }
    // Free variable k set to 1: pivot variables are −(row entry of that free column).
    Some(std::array::from_fn(|k| {
        let free = cols[R + k];
        let mut v = SVector::<f64, 9>::zeros();
        v[free] = 1.0;
        for (r, row) in a.iter().enumerate() {
            v[cols[r]] = -row[free];
        }
        v.normalize()
    }))
}

/// Unit least-squares null vector of an `m × 9` system (`m ≥ 8`): exact elimination for eight
/// rows, otherwise the smallest eigenvector of `AᵀA`; `None` when the null space has dimension
/// above one (degenerate data).
pub(crate) fn null_vector(rows: &[[f64; 9]]) -> Option<SVector<f64, 9>> {
    if let Ok(exact) = <[[f64; 9]; 8]>::try_from(rows) {
        return null_space::<8, 1>(exact).map(|[v]| v);
    }
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for row in rows {
        let r = SVector::<f64, 9>::from_column_slice(row);
        ata.syger(1.0, &r, &r, 1.0);
    }
    let eig = ata.symmetric_eigen();
    let mut order: [usize; 9] = std::array::from_fn(|i| i);
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let top = eig.eigenvalues[order[8]].abs().max(f64::MIN_POSITIVE);
    (eig.eigenvalues[order[1]] / top > 1e-12).then(|| eig.eigenvectors.column(order[0]).into_owned())
}

/// Largest absolute value (0 for none; NaNs are skipped, so check finiteness separately).
pub(crate) fn max_abs<'a>(values: impl IntoIterator<Item = &'a f64>) -> f64 {
    let mut m = 0.0;
    for v in values {
        if v.abs() > m {
            m = v.abs();
        }
    }
    m
}

/// A 9-vector read row-major into a 3×3 matrix.
pub(crate) fn mat3_from_row_major(v: &SVector<f64, 9>) -> Matrix3<f64> {
    Matrix3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8])
}

/// Hartley normalization: similarity `T` moving the centroid to 0 and the mean distance to √2,
/// and the transformed points; `None` when all points coincide.
pub(crate) fn hartley_normalize(points: &[Vector2<f64>]) -> Option<(Matrix3<f64>, Vec<Vector2<f64>>)> {
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector2<f64>>() / n;
    let dist = points.iter().map(|p| (p - mean).norm()).sum::<f64>() / n;
    if !(dist > 1e-300 && dist.is_finite()) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / dist;
    let t = Matrix3::new(s, 0.0, -s * mean.x, 0.0, s, -s * mean.y, 0.0, 0.0, 1.0);
    Some((t, points.iter().map(|p| (p - mean) * s).collect()))
}

/// Levenberg–Marquardt damping of a small dense least-squares problem: steps solve
/// `(H + λ·diag(H)) δ = −g`; λ shrinks tenfold after an accepted step and grows tenfold after a
/// rejected one, and the search gives up once λ passes 1e8.
pub(crate) struct Damping {
    lambda: f64,
}

impl Damping {
    pub(crate) fn new() -> Self {
        Self { lambda: 1e-4 }
    }

    /// The damped Gauss–Newton step of normal equations `h`, `g`; `None` if singular.
    pub(crate) fn step<const N: usize>(
        &self,
        h: &SMatrix<f64, N, N>,
        g: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        let mut damped = *h;
        for i in 0..N {
            damped[(i, i)] += self.lambda * h[(i, i)].max(1e-12);
        }
        damped.cholesky().map(|c| c.solve(&-g))
    }

    /// The step was taken.
    pub(crate) fn accepted(&mut self) {
        self.lambda = (self.lambda * 0.1).max(1e-10);
    }

    /// The step was refused; false once the search should stop.
    pub(crate) fn rejected(&mut self) -> bool {
        self.lambda *= 10.0;
        self.lambda <= 1e8
    }
}
