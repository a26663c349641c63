//! OpenCV radial-tangential lens distortion `[k1, k2, p1, p2, k3]` on normalized image coordinates.

use nalgebra::{Matrix2, SMatrix, Vector2};

/// Distortion coefficients in OpenCV order `[k1, k2, p1, p2, k3]`.
pub(crate) type RadTan = [f64; 5];

/// Radial factor `1 + k1 r² + k2 r⁴ + k3 r⁶` for squared radius `r2`.
fn radial(k: &RadTan, r2: f64) -> f64 {
    1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[4]))
}

/// Distorts undistorted normalized coordinates `p = (X/Z, Y/Z)`.
pub(crate) fn distort(k: &RadTan, p: &Vector2<f64>) -> Vector2<f64> {
    let (x, y) = (p.x, p.y);
    let r2 = x * x + y * y;
    let rad = radial(k, r2);
    let (p1, p2) = (k[2], k[3]);
    Vector2::new(
        x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// Distorted coordinates with their Jacobians w.r.t. `p` (2×2) and the coefficients (2×5).
pub(crate) fn distort_with_jacobians(
    k: &RadTan,
    p: &Vector2<f64>,
) -> (Vector2<f64>, Matrix2<f64>, SMatrix<f64, 2, 5>) {
    let (x, y) = (p.x, p.y);
    let r2 = x * x + y * y;
    let rad = radial(k, r2);
    let (p1, p2) = (k[2], k[3]);
    // d(radial)/d(r²)
    let q = k[0] + r2 * (2.0 * k[1] + 3.0 * r2 * k[4]);
    let d_point = Matrix2::new(
        rad + 2.0 * x * x * q + 2.0 * p1 * y + 6.0 * p2 * x,
        2.0 * x * y * q + 2.0 * p1 * x + 2.0 * p2 * y,
        2.0 * x * y * q + 2.0 * p1 * x + 2.0 * p2 * y,
        rad + 2.0 * y * y * q + 6.0 * p1 * y + 2.0 * p2 * x,
    );
    let r4 = r2 * r2;
    let d_coeffs = SMatrix::<f64, 2, 5>::new(
        x * r2,
        x * r4,
        2.0 * x * y,
        r2 + 2.0 * x * x,
        x * r4 * r2,
        y * r2,
        y * r4,
        r2 + 2.0 * y * y,
        2.0 * x * y,
        y * r4 * r2,
    );
    (distort(k, p), d_point, d_coeffs)
}

/// Largest squared undistorted radius up to which the distortion map stays orientation
/// preserving (Jacobian determinant > 0 in every direction), `f64::INFINITY` when it never folds
/// back. Beyond it distortion is not invertible.
pub(crate) fn max_radius_squared(k: &RadTan) -> f64 {
    if k.iter().all(|&c| c == 0.0) {
        return f64::INFINITY;
    }
    const DIRECTIONS: usize = 64;
    let min_det = |s: f64| {
        let r = s.sqrt();
        (0..DIRECTIONS)
            .map(|i| {
                let phi = std::f64::consts::TAU * i as f64 / DIRECTIONS as f64;
                let p = Vector2::new(r * phi.cos(), r * phi.sin());
                distort_with_jacobians(k, &p).1.determinant()
            })
            .fold(f64::INFINITY, f64::min)
    };
    first_root(min_det, 1e4)
}

/// Smallest `s > 0` with `f(s) <= 0` for an `f` positive at 0, searched on a geometric grid up to
/// `s_end` and refined by bisection; `f64::INFINITY` when there is none.
pub(crate) fn first_root(f: impl Fn(f64) -> f64, s_end: f64) -> f64 {
    let mut lo = 0.0;
    let mut hi = 1e-4;
    while hi <= s_end {
        if f(hi) <= 0.0 {
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if f(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return lo;
        }
        lo = hi;
        hi *= 1.05;
    }
    f64::INFINITY
}

/// Inverts [`distort`] by Newton's method, staying inside squared radius `r2_max`; `None` when the
/// point has no preimage there or the iteration does not converge.
pub(crate) fn undistort(k: &RadTan, target: &Vector2<f64>, r2_max: f64) -> Option<Vector2<f64>> {
    let mut p = *target;
    for _ in 0..100 {
        let (d, jac, _) = distort_with_jacobians(k, &p);
        let residual = d - target;
        if residual.norm() <= 1e-14 * (1.0 + target.norm()) {
            return (p.norm_squared() <= r2_max).then_some(p);
        }
        let step = jac.lu().solve(&residual)?;
        // Newton's step, pulled back into the invertible disc if it overshoots it and halved
        // while it does not bring the distorted point closer (near the disc's rim, where the
        // distortion flattens, full steps oscillate).
        let mut scale = 1.0;
        let next = loop {
            let mut q = p - step * scale;
            let r2 = q.norm_squared();
            if r2 > r2_max {
                q *= (0.99 * r2_max / r2).sqrt();
            }
            if (distort(k, &q) - target).norm() < residual.norm() || scale < 1e-6 {
                break q;
            }
            scale *= 0.5;
        };
        p = next;
        if !p.x.is_finite() || !p.y.is_finite() {
            return None;
        }
    }
    let residual = distort(k, &p) - target;
    (residual.norm() <= 1e-9 * (1.0 + target.norm()) && p.norm_squared() <= r2_max).then_some(p)
}
