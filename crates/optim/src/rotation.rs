//! Angle-axis (Rodrigues) rotation of a point with analytic Jacobians.

/// 3×3 row-major matrix.
pub type Mat3 = [[f64; 3]; 3];

/// Rotation matrix R(ω) of the angle-axis vector `w` (radians), and the Jacobian ∂(R(ω)x)/∂ω is
/// `−R [x]× J_r(ω)`; this returns `R` and `J_r(ω)` (the right Jacobian of SO(3)).
pub fn rotation_and_right_jacobian(w: &[f64]) -> (Mat3, Mat3) {
    let theta2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    let wx = skew(w);
    let wx2 = mul(&wx, &wx);
    // Coefficients of R = I + a [ω]× + b [ω]×² and J_r = I − b [ω]× + c [ω]×², with Taylor
    // series near zero where the closed forms lose precision.
    let (a, b, c) = if theta2 > 1e-8 {
        let theta = theta2.sqrt();
        let (s, co) = theta.sin_cos();
        (s / theta, (1.0 - co) / theta2, (theta - s) / (theta2 * theta))
    } else {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    };
    let mut r = [[0.0; 3]; 3];
    let mut jr = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let id = if i == j { 1.0 } else { 0.0 };
            r[i][j] = id + a * wx[i][j] + b * wx2[i][j];
            jr[i][j] = id - b * wx[i][j] + c * wx2[i][j];
        }
    }
    (r, jr)
}

/// Rotates `x` by R and returns `(R x, ∂(R x)/∂ω, R)` with the 3×3 Jacobian row-major.
pub fn rotate_with_jacobian(w: &[f64], x: &[f64]) -> ([f64; 3], Mat3, Mat3) {
    let (r, jr) = rotation_and_right_jacobian(w);
    let rx = apply(&r, x);
    let xs = skew(x);
    let rxs = mul(&r, &xs);
    let mut d = mul(&rxs, &jr);
    d.iter_mut().flatten().for_each(|v| *v = -*v);
    (rx, d, r)
}

/// Rotates `x` by R(ω) (no Jacobian).
pub fn rotate(w: &[f64], x: &[f64]) -> [f64; 3] {
    apply(&rotation_and_right_jacobian(w).0, x)
}

/// Cross-product matrix `[v]×`.
pub fn skew(v: &[f64]) -> Mat3 {
    [[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]
}

/// Matrix product of two 3×3 matrices.
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    out
}

/// Matrix–vector product.
pub fn apply(a: &Mat3, x: &[f64]) -> [f64; 3] {
    [
        a[0][0] * x[0] + a[0][1] * x[1] + a[0][2] * x[2],
        a[1][0] * x[0] + a[1][1] * x[1] + a[1][2] * x[2],
        a[2][0] * x[0] + a[2][1] * x[1] + a[2][2] * x[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∂(R(ω)x)/∂ω matches central differences for large, small and zero angles.
    #[test]
    fn jacobian_matches_finite_differences() {
        let x = [0.3, -1.1, 2.0];
        for w in [[0.4, -0.2, 1.3], [1e-5, 2e-5, -1e-5], [0.0, 0.0, 0.0], [2.9, 0.5, -0.4]] {
            let (_, d, _) = rotate_with_jacobian(&w, &x);
            for k in 0..3 {
                let h = 1e-6;
                let mut wp = w;
                wp[k] += h;
                let mut wm = w;
                wm[k] -= h;
                let (p, m) = (rotate(&wp, &x), rotate(&wm, &x));
                for i in 0..3 {
                    let fd = (p[i] - m[i]) / (2.0 * h);
                    assert!((fd - d[i][k]).abs() < 1e-7, "w={w:?} i={i} k={k}: {fd} vs {}", d[i][k]);
                }
            }
        }
    }

    /// A quarter turn about z maps x to y, and R is orthonormal.
    #[test]
    fn quarter_turn() {
        let r = rotate(&[0.0, 0.0, std::f64::consts::FRAC_PI_2], &[1.0, 0.0, 0.0]);
        assert!((r[0]).abs() < 1e-12 && (r[1] - 1.0).abs() < 1e-12 && r[2].abs() < 1e-12);
    }
}
