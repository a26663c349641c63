//! Real roots of polynomials (used by the minimal solvers): closed forms up to degree 3, Sturm
//! sequences with bisection and bracketed Newton steps up to degree [`MAX_DEGREE`].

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

/// Highest degree [`real_roots`] handles.
pub(crate) const MAX_DEGREE: usize = 10;

/// Sturm chain of a monic polynomial of degree `n`, stored as the three-term recurrence of the
/// Euclidean remainder sequence: `s[k−1] = (q0[k] + q1[k]·x)·s[k] + m[k]·s[k+1]` (`m[k] < 0`),
/// ending in `s[n−1] = tail_lin[0] + tail_lin[1]·x` and the constant `s[n] = tail_const`.
struct SturmChain {
    n: usize,
    q0: [f64; MAX_DEGREE],
    q1: [f64; MAX_DEGREE],
    m: [f64; MAX_DEGREE],
    tail_lin: [f64; 2],
    tail_const: f64,
}

impl SturmChain {
    /// Chain of `p` (ascending coefficients, monic, degree `n ≥ 2`); `None` when a remainder
    /// loses more than one degree (repeated or numerically coincident roots).
    fn new(p: &[f64; MAX_DEGREE + 1], n: usize) -> Option<Self> {
        let mut prev = *p;
        // s1 = p′ / n, monic.
        let mut cur = [0.0; MAX_DEGREE + 1];
        for j in 0..n {
            cur[j] = p[j + 1] * (j + 1) as f64 / n as f64;
        }
        let mut chain = Self {
            n,
            q0: [0.0; MAX_DEGREE],
            q1: [0.0; MAX_DEGREE],
            m: [0.0; MAX_DEGREE],
            tail_lin: [0.0; 2],
            tail_const: 0.0,
        };
        for k in 1..n {
            // prev has degree d = n − k + 1, cur has degree d − 1.
            let d = n - k + 1;
            let lead = cur[d - 1];
            let q1 = prev[d] / lead;
            let q0 = (prev[d - 1] - q1 * cur[d - 2]) / lead;
            let mut rem = [0.0; MAX_DEGREE + 1];
            for j in 0..d - 1 {
                let shifted = if j == 0 { 0.0 } else { cur[j - 1] };
                rem[j] = prev[j] - q1 * shifted - q0 * cur[j];
            }
            let scale = rem[d - 2].abs();
            if !(scale.is_normal() && q0.is_finite() && q1.is_finite()) {
                return None;
            }
            // Next chain member: −rem / |lead(rem)|.
            let next: [f64; MAX_DEGREE + 1] = std::array::from_fn(|j| -rem[j] / scale);
            (chain.q0[k], chain.q1[k], chain.m[k]) = (q0, q1, -scale);
            prev = cur;
            cur = next;
        }
        // prev = s[n−1] (linear), cur = s[n] (constant).
        chain.tail_lin = [prev[0], prev[1]];
        chain.tail_const = cur[0];
        Some(chain)
    }

    /// Number of sign changes (zeros skipped) of the chain at `x`.
    fn sign_changes(&self, x: f64) -> usize {
        let mut changes = 0;
        let mut last = 0.0;
        let mut count = |v: f64| {
            if v != 0.0 {
                if last != 0.0 && (v < 0.0) != (last < 0.0) {
                    changes += 1;
                }
                last = v;
            }
        };
        let mut next = self.tail_const;
        let mut cur = self.tail_lin[0] + self.tail_lin[1] * x;
        count(next);
        count(cur);
        for k in (1..self.n).rev() {
            let prev = (self.q0[k] + self.q1[k] * x) * cur + self.m[k] * next;
            count(prev);
            (next, cur) = (cur, prev);
        }
        changes
    }
}

/// Value and derivative of the polynomial with ascending coefficients `p[..=n]` at `x`.
fn eval_with_derivative(p: &[f64; MAX_DEGREE + 1], n: usize, x: f64) -> (f64, f64) {
    let (mut f, mut df) = (p[n], 0.0);
    for &c in p[..n].iter().rev() {
        df = df * x + f;
        f = f * x + c;
    }
    (f, df)
}

/// The root of `p` in `(lo, hi)` where `p` changes sign: Newton steps while they stay inside the
/// bracket and at least halve the previous step, bisection otherwise (so the bracket shrinks
/// geometrically even far from the root).
fn refine_bracketed(p: &[f64; MAX_DEGREE + 1], n: usize, mut lo: f64, mut hi: f64) -> Option<f64> {
    let f_lo = eval_with_derivative(p, n, lo).0;
    let f_hi = eval_with_derivative(p, n, hi).0;
    if (f_lo < 0.0) == (f_hi < 0.0) {
        // The Sturm count puts a root here but p keeps its sign: the root sits on an endpoint
        // within rounding. Newton from the nearer end, accepted only if it stays at that end.
        let mut x = if f_lo.abs() <= f_hi.abs() { lo } else { hi };
        let start = x;
        for _ in 0..8 {
            let (f, df) = eval_with_derivative(p, n, x);
            let step = f / df;
            if f == 0.0 || !step.is_finite() {
                break;
            }
            x -= step;
            if step.abs() <= 1e-12 * x.abs().max(1e-300) {
                break;
            }
        }
        let near = (x - start).abs() <= 1e-9 * (1.0 + start.abs());
        return (near && eval_with_derivative(p, n, x).0.is_finite()).then_some(x);
    }
    // Orient so that p(lo) < 0 < p(hi).
    if f_lo > 0.0 {
        std::mem::swap(&mut lo, &mut hi);
    }
    let mut x = 0.5 * (lo + hi);
    let mut last_step = (hi - lo).abs();
    for _ in 0..100 {
        let (f, df) = eval_with_derivative(p, n, x);
        if f == 0.0 {
            return Some(x);
        }
        if f < 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - f / df;
        let inside = newton.is_finite() && (newton - lo) * (newton - hi) <= 0.0;
        // Converged: Newton converges quadratically, so after a step of relative size 1e-8 the
        // error is at the rounding-noise floor of the evaluation.
        if inside && (newton - x).abs() <= 1e-8 * x.abs().max(1e-300) {
            return Some(newton);
        }
        if (hi - lo).abs() <= 4.0 * f64::EPSILON * x.abs().max(1e-300) {
            return Some(x);
        }
        let next = if inside && 2.0 * (newton - x).abs() <= last_step { newton } else { 0.5 * (lo + hi) };
        last_step = (next - x).abs();
        x = next;
    }
    Some(x)
}

/// Power of two above every root's modulus of the monic `p` of degree `n`: Fujiwara's bound
/// `2·max_k |p[n−k]|^(1/k)`, with each `|c|^(1/k)` rounded up to a power of two from the binary
/// exponent of `c` (no `powf`).
fn root_bound(p: &[f64; MAX_DEGREE + 1], n: usize) -> f64 {
    let mut exponent = i32::MIN;
    for k in 1..=n {
        let c = p[n - k].abs();
        if c > 0.0 {
            // c < 2^(e + 1) with e = ⌊log2 c⌋ (subnormals only make the bound looser).
            let e = ((c.to_bits() >> 52) & 0x7ff) as i32 - 1023;
            exponent =
                exponent.max((e + 1).div_euclid(k as i32) + i32::from((e + 1).rem_euclid(k as i32) != 0));
        }
    }
    if exponent == i32::MIN {
        return 1.0;
    }
    2.0 * 2f64.powi(exponent.clamp(-1020, 1020))
}

/// Distinct real roots of the polynomial with ascending coefficients `coeffs` (degree
/// `coeffs.len() − 1 ≤ MAX_DEGREE`, leading coefficient non-zero), written to `roots` in
/// ascending order; returns their count. Roots are isolated by Sturm sequences and bisection on
/// Fujiwara's bound, then polished by bracketed Newton steps. Returns 0 for a non-finite or
/// degenerate (repeated-root) polynomial.
pub(crate) fn real_roots(coeffs: &[f64], roots: &mut [f64; MAX_DEGREE]) -> usize {
    let n = coeffs.len().saturating_sub(1);
    debug_assert!(n <= MAX_DEGREE);
    let lead = coeffs[n];
    if n == 0 || lead == 0.0 || !coeffs.iter().all(|c| c.is_finite()) {
        return 0;
    }
    let mut p = [0.0; MAX_DEGREE + 1];
    for (dst, c) in p.iter_mut().zip(coeffs) {
        *dst = c / lead;
    }
    if n == 1 {
        roots[0] = -p[0];
        return 1;
    }
    let Some(chain) = SturmChain::new(&p, n) else { return 0 };
    let bound = root_bound(&p, n);
    let mut count = 0;
    // Depth-first bisection on intervals (lo, hi] holding at least one root, with the chain's
    // sign changes at both ends; disjoint, so at most `n` are pending. Lower halves first.
    let mut stack = [(0.0, 0.0, 0usize, 0usize); MAX_DEGREE + 1];
    let (s_lo, s_hi) = (chain.sign_changes(-bound), chain.sign_changes(bound));
    if s_lo <= s_hi {
        return 0;
    }
    stack[0] = (-bound, bound, s_lo, s_hi);
    let mut top = 1;
    while top > 0 && count < n {
        top -= 1;
        let (lo, hi, s_lo, s_hi) = stack[top];
        let mid = 0.5 * (lo + hi);
        if s_lo - s_hi == 1 || mid <= lo || mid >= hi {
            if let Some(root) = refine_bracketed(&p, n, lo, hi) {
                roots[count] = root;
                count += 1;
            }
            continue;
        }
        let s_mid = chain.sign_changes(mid).clamp(s_hi, s_lo);
        for half in [(mid, hi, s_mid, s_hi), (lo, mid, s_lo, s_mid)] {
            if half.2 > half.3 && top < stack.len() {
                stack[top] = half;
                top += 1;
            }
        }
    }
    count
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

    /// Ascending coefficients of `lead · Π (x − r)`.
    fn from_roots(lead: f64, roots: &[f64]) -> Vec<f64> {
        let mut c = vec![lead];
        for r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (i, v) in c.iter().enumerate() {
                next[i + 1] += v;
                next[i] -= r * v;
            }
            c = next;
        }
        c
    }

    #[test]
    fn sturm_roots_match_known_roots() {
        let cases: [(&[f64], &[f64]); 4] = [
            // Ten real roots, spread over four decades, one pair 1e-4 apart.
            (&[-300.0, -2.5, -1.0, -0.3, 0.01, 0.0101, 0.7, 2.0, 9.0, 45.0], &[]),
            // Four real roots and three complex pairs (x² + 1)(x² + 4x + 5)(x² − 2x + 10).
            (&[-3.0, 0.5, 1.5, 4.0], &[1.0, 0.0, 1.0, 5.0, 4.0, 1.0, 10.0, -2.0, 1.0]),
            // No real root: (x² + 1)(x² + 9).
            (&[], &[1.0, 0.0, 1.0, 9.0, 0.0, 1.0]),
            // Degree 1.
            (&[0.25], &[]),
        ];
        for (real, complex_quadratics) in cases {
            let mut c = from_roots(-2.0, real);
            for q in complex_quadratics.chunks(3) {
                let mut next = vec![0.0; c.len() + 2];
                for (i, v) in c.iter().enumerate() {
                    for (j, qj) in q.iter().enumerate() {
                        next[i + j] += v * qj;
                    }
                }
                c = next;
            }
            let mut found = [0.0; MAX_DEGREE];
            let n = real_roots(&c, &mut found);
            assert_eq!(n, real.len(), "{real:?}: {:?}", &found[..n]);
            for (f, r) in found[..n].iter().zip(real) {
                assert!((f - r).abs() <= 1e-9 * (1.0 + r.abs()), "{f} vs {r}");
            }
        }
        // Non-finite or zero leading coefficients give no roots instead of garbage.
        let mut found = [0.0; MAX_DEGREE];
        assert_eq!(real_roots(&[1.0, f64::NAN, 1.0], &mut found), 0);
        assert_eq!(real_roots(&[1.0, 2.0, 0.0], &mut found), 0);
    }
}
