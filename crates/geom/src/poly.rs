//! Real roots of low-degree polynomials (used by the minimal solvers).

/// Real roots of `a x³ + b x² + c x + d` (falls back to lower degree when leading coefficients
/// vanish); returns the roots and their count, each polished by Newton steps.
pub(crate) fn solve_cubic(a: f64, b: f64, c: f64, d: f64) -> ([f64; 3], usize) {
    let mut roots = [0.0; 3];
    let scale = a.abs().max(b.abs()).max(c.abs()).max(d.abs());
    if scale == 0.0 || !scale.is_finite() {
        return (roots, 0);
    }
    if a.abs() <= 1e-14 * scale {
        let (q, n) = solve_quadratic(b, c, d);
        roots[..n].copy_from_slice(&q[..n]);
        return (roots, n);
    }
    // Depressed cubic t³ + p t + q with x = t − b/(3a).
    let (b, c, d) = (b / a, c / a, d / a);
    let shift = b / 3.0;
    let p = c - b * shift;
    let q = 2.0 * shift * shift * shift - shift * c + d;
    let disc = (q / 2.0).powi(2) + (p / 3.0).powi(3);
    let n = if disc > 0.0 {
        let s = disc.sqrt();
        roots[0] = (-q / 2.0 + s).cbrt() + (-q / 2.0 - s).cbrt();
        1
    } else {
        // Three real roots: trigonometric form.
        let r = (-p / 3.0).max(0.0).sqrt();
        let cos_arg = if r == 0.0 { 0.0 } else { (-q / (2.0 * r * r * r)).clamp(-1.0, 1.0) };
        let phi = cos_arg.acos() / 3.0;
        for (k, root) in roots.iter_mut().enumerate() {
            *root = 2.0 * r * (phi - 2.0 * std::f64::consts::PI * k as f64 / 3.0).cos();
        }
        3
    };
    for root in &mut roots[..n] {
        let mut x = *root - shift;
        for _ in 0..2 {
            let f = ((x + b) * x + c) * x + d;
            let df = (3.0 * x + 2.0 * b) * x + c;
            if df != 0.0 {
                x -= f / df;
            }
        }
        *root = x;
    }
    (roots, n)
}

/// Real roots of `a x² + b x + c` (linear when `a` vanishes), in numerically stable form.
pub(crate) fn solve_quadratic(a: f64, b: f64, c: f64) -> ([f64; 2], usize) {
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 {
        return ([0.0; 2], 0);
    }
    if a.abs() <= 1e-14 * scale {
        return if b == 0.0 { ([0.0; 2], 0) } else { ([-c / b, 0.0], 1) };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return ([0.0; 2], 0);
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    if q == 0.0 {
        return ([0.0, 0.0], 2);
    }
    ([q / a, c / q], 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_roots_are_exact() {
        for roots in [[1.0, 2.0, 3.0], [-5.0, 0.1, 0.1000001], [0.0, 1e3, -1e-3]] {
            let [r0, r1, r2] = roots;
            let (b, c, d) = (-(r0 + r1 + r2), r0 * r1 + r1 * r2 + r0 * r2, -(r0 * r1 * r2));
            let (found, n) = solve_cubic(2.0, 2.0 * b, 2.0 * c, 2.0 * d);
            assert_eq!(n, 3, "{roots:?}");
            for r in roots {
                assert!(
                    found[..n].iter().any(|f| (f - r).abs() < 1e-6 * (1.0 + r.abs())),
                    "{r} in {found:?}"
                );
            }
        }
        // x³ + x + 1 has one real root near −0.6823.
        let (found, n) = solve_cubic(1.0, 0.0, 1.0, 1.0);
        assert_eq!(n, 1);
        assert!((found[0] + 0.682_327_803_828_019_3).abs() < 1e-14);
        assert_eq!(solve_quadratic(1.0, 0.0, 1.0).1, 0);
        assert_eq!(solve_cubic(0.0, 1.0, -3.0, 2.0).1, 2);
    }
}
