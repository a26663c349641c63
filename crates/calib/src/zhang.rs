//! Closed-form initialisation (Zhang, "A flexible new technique for camera calibration",
//! PAMI 2000): board-to-image homographies, the image of the absolute conic from their
//! orthonormality constraints, intrinsics from it, and each board pose from its homography.

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector2, Vector3, Vector6};

/// Pinhole intrinsics without distortion and skew, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }
}

/// Similarity that moves `points` to zero mean and √2 mean distance (Hartley normalisation).
fn normalizer(points: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector2<f64>>() / n;
    let spread = points.iter().map(|p| (p - mean).norm()).sum::<f64>() / n;
    let s = if spread > 0.0 { std::f64::consts::SQRT_2 / spread } else { 1.0 };
    Matrix3::new(s, 0.0, -s * mean.x, 0.0, s, -s * mean.y, 0.0, 0.0, 1.0)
}

fn apply(m: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    let q = m * Vector3::new(p.x, p.y, 1.0);
    Vector2::new(q.x / q.z, q.y / q.z)
}

/// Homography `H` with `pixel ~ H·[x, y, 1]` from ≥ 4 board points `(x, y)` and their pixels by
/// the normalised DLT; `None` for degenerate input. `H[(2, 2)]` is scaled to 1.
pub fn homography(board: &[Vector2<f64>], pixels: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if board.len() != pixels.len() || board.len() < 4 {
        return None;
    }
    let (tb, tp) = (normalizer(board), normalizer(pixels));
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (b, p) in board.iter().zip(pixels) {
        let (b, p) = (apply(&tb, b), apply(&tp, p));
        let rows = [
            [b.x, b.y, 1.0, 0.0, 0.0, 0.0, -p.x * b.x, -p.x * b.y, -p.x],
            [0.0, 0.0, 0.0, b.x, b.y, 1.0, -p.y * b.x, -p.y * b.y, -p.y],
        ];
        for r in rows {
            let v = SMatrix::<f64, 9, 1>::from_row_slice(&r);
            ata += v * v.transpose();
        }
    }
    let h = smallest_eigenvector(&DMatrix::from_column_slice(9, 9, ata.as_slice()));
    let hn = Matrix3::from_row_slice(h.as_slice());
    let h = tp.try_inverse()? * hn * tb;
    (h[(2, 2)].abs() > 1e-12 && h.iter().all(|v| v.is_finite())).then(|| h / h[(2, 2)])
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric matrix.
fn smallest_eigenvector(m: &DMatrix<f64>) -> nalgebra::DVector<f64> {
    let eig = m.clone().symmetric_eigen();
    let i = eig.eigenvalues.imin();
    eig.eigenvectors.column(i).into_owned()
}

/// Zhang's constraint row v_ij(H) such that h_iᵀ B h_j = v_ij · b, b = [B11, B12, B22, B13, B23, B33].
fn v(h: &Matrix3<f64>, i: usize, j: usize) -> Vector6<f64> {
    let (a, b) = (h.column(i), h.column(j));
    Vector6::new(
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[1] * b[1],
        a[2] * b[0] + a[0] * b[2],
        a[2] * b[1] + a[1] * b[2],
        a[2] * b[2],
    )
}

/// Intrinsics of a `width × height` camera from ≥ 3 homographies by Zhang's closed form
/// (skew dropped); `None` when the views are degenerate (e.g. all boards parallel) or the
/// result is not a valid camera (principal point off the image).
pub fn zhang_intrinsics(homographies: &[Matrix3<f64>], width: u32, height: u32) -> Option<Intrinsics> {
    if homographies.len() < 3 {
        return None;
    }
    // Condition: pixels centred and scaled to about ±1, solved, then mapped back.
    let s = 1.0 / width.max(height) as f64;
    let (ox, oy) = (0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0));
    let n = Matrix3::new(s, 0.0, -s * ox, 0.0, s, -s * oy, 0.0, 0.0, 1.0);
    let mut vtv = SMatrix::<f64, 6, 6>::zeros();
    for h in homographies {
        let h = n * h;
        let h = h / h.column(0).norm().max(h.column(1).norm());
        for row in [v(&h, 0, 1), v(&h, 0, 0) - v(&h, 1, 1)] {
            vtv += row * row.transpose();
        }
    }
    let mut b = smallest_eigenvector(&DMatrix::from_column_slice(6, 6, vtv.as_slice()));
    if b[0] < 0.0 {
        b = -b;
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let d = b11 * b22 - b12 * b12;
    if !(b11 > 0.0 && d > 0.0) {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / d;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let positive = lambda / b11 > 0.0;
    if !positive {
        return None;
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / d).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    let k = Intrinsics { fx: alpha / s, fy: beta / s, cx: u0 / s + ox, cy: v0 / s + oy };
    let inside = (0.0..width as f64).contains(&k.cx) && (0.0..height as f64).contains(&k.cy);
    (inside && k.fx.is_finite() && k.fy.is_finite()).then_some(k)
}

/// Intrinsics with the principal point fixed at the image centre (the initialisation OpenCV
/// uses): fx, fy from the two orthonormality constraints of every homography by linear least
/// squares in (1/fx², 1/fy²). Works from one view; `None` when degenerate.
pub fn centred_intrinsics(homographies: &[Matrix3<f64>], width: u32, height: u32) -> Option<Intrinsics> {
    let (cx, cy) = (0.5 * (width as f64 - 1.0), 0.5 * (height as f64 - 1.0));
    let shift = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut ata = nalgebra::Matrix2::zeros();
    let mut atb = Vector2::zeros();
    for h in homographies {
        let h = shift * h;
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let (a, b) = (h.column(0), h.column(1));
        let rows = [
            (Vector2::new(a[0] * b[0], a[1] * b[1]), -a[2] * b[2]),
            (
                Vector2::new(a[0] * a[0] - b[0] * b[0], a[1] * a[1] - b[1] * b[1]),
                -(a[2] * a[2] - b[2] * b[2]),
            ),
        ];
        for (r, rhs) in rows {
            ata += r * r.transpose();
            atb += r * rhs;
        }
    }
    let x = ata.try_inverse()? * atb;
    (x[0] > 0.0 && x[1] > 0.0).then(|| Intrinsics {
        fx: x[0].sqrt().recip(),
        fy: x[1].sqrt().recip(),
        cx,
        cy,
    })
}

/// Board pose `cam_from_board` as `(R, t)` from its homography and the intrinsics: the first two
/// columns of K⁻¹H scaled to unit length give r1, r2, the third t; R is the nearest rotation to
/// [r1 r2 r1×r2] and the sign puts the board in front of the camera.
pub fn pose_from_homography(h: &Matrix3<f64>, k: &Intrinsics) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let m = k.matrix().try_inverse()? * h;
    let scale = 2.0 / (m.column(0).norm() + m.column(1).norm());
    let sign = if m[(2, 2)] < 0.0 { -scale } else { scale };
    let (r1, r2, t) = (m.column(0) * sign, m.column(1) * sign, m.column(2) * sign);
    let r = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = r.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut rot = u * vt;
    if rot.determinant() < 0.0 {
        rot = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)) * vt;
    }
    rot.iter().chain(t.iter()).all(|v| v.is_finite()).then_some((rot, t.into_owned()))
}
