//! Kannala–Brandt fisheye mapping `θd = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`; the equidistant
//! model `r = f·θ` is the special case `k = 0`.

use std::f64::consts::PI;

/// Kannala–Brandt coefficients `[k1, k2, k3, k4]`.
pub(crate) type Kb = [f64; 4];

/// Distorted angle `θd(θ)` in radians.
pub(crate) fn theta_d(k: &Kb, theta: f64) -> f64 {
    let t2 = theta * theta;
    theta * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
}

/// Derivative `dθd/dθ`.
pub(crate) fn theta_d_slope(k: &Kb, theta: f64) -> f64 {
    let t2 = theta * theta;
    1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
}

/// Largest incidence angle (radians, ≤ π) up to which `θd` is increasing, i.e. invertible.
pub(crate) fn max_theta(k: &Kb) -> f64 {
    let first = super::radtan::first_root(|t| theta_d_slope(k, t), PI);
    first.min(PI)
}

/// Incidence angle `θ ∈ [0, theta_max]` with `θd(θ) = target`, by safeguarded Newton; `None`
/// when `target` lies beyond `θd(theta_max)`.
pub(crate) fn solve_theta(k: &Kb, target: f64, theta_max: f64) -> Option<f64> {
    let top = theta_d(k, theta_max);
    if !(0.0..=top).contains(&target) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, theta_max);
    let mut theta = target.min(theta_max);
    for _ in 0..100 {
        let f = theta_d(k, theta) - target;
        if f.abs() <= 1e-15 * (1.0 + target) {
            return Some(theta);
        }
        if f > 0.0 {
            hi = theta;
        } else {
            lo = theta;
        }
        let slope = theta_d_slope(k, theta);
        let newton = theta - f / slope;
        theta = if slope > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        if hi - lo <= 1e-16 {
            return Some(theta);
        }
    }
    Some(theta)
}
