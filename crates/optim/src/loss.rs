//! Robust losses ρ(s) of the squared residual norm s = ‖r‖² and the Triggs correction that folds
//! them into a Gauss–Newton step (the convention of Ceres: cost = ½ Σ ρ(‖r‖²)).

use serde::{Deserialize, Serialize};

/// A robust loss applied to one residual block; `scale` is in residual units (e.g. pixels).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Loss {
    /// Plain least squares, ρ(s) = s.
    #[default]
    Trivial,
    /// Huber: quadratic up to `|r| = a`, linear beyond.
    Huber(f64),
    /// Cauchy: ρ(s) = a² log(1 + s/a²).
    Cauchy(f64),
    /// Soft-L1: ρ(s) = 2a² (√(1 + s/a²) − 1).
    SoftL1(f64),
}

impl Loss {
    /// Returns `[ρ(s), ρ'(s), ρ''(s)]` for the squared norm `s ≥ 0`.
    pub fn evaluate(&self, s: f64) -> [f64; 3] {
        match *self {
            Loss::Trivial => [s, 1.0, 0.0],
            Loss::Huber(a) => {
                let b = a * a;
                if s > b {
                    let r = s.sqrt();
                    let d1 = a / r;
                    [2.0 * a * r - b, d1, -d1 / (2.0 * s)]
                } else {
                    [s, 1.0, 0.0]
                }
            }
            Loss::Cauchy(a) => {
                let b = a * a;
                let c = 1.0 / b;
                let sum = 1.0 + s * c;
                let inv = 1.0 / sum;
                [b * sum.ln(), inv, -c * inv * inv]
            }
            Loss::SoftL1(a) => {
                let b = a * a;
                let c = 1.0 / b;
                let sum = 1.0 + s * c;
                let tmp = sum.sqrt();
                let d1 = 1.0 / tmp;
                [2.0 * b * (tmp - 1.0), d1, -(c / 2.0) * d1 * d1 * d1]
            }
        }
    }

    /// Checks that the scale is positive and finite.
    pub fn validate(&self) -> Result<(), crate::OptimError> {
        match *self {
            Loss::Trivial => Ok(()),
            Loss::Huber(a) | Loss::Cauchy(a) | Loss::SoftL1(a) if a.is_finite() && a > 0.0 => Ok(()),
            other => Err(crate::OptimError::InvalidOption {
                name: "loss",
                message: format!("{other:?}: the scale must be positive and finite"),
            }),
        }
    }
}

/// The Triggs correction of one residual block: rescales `r` and `J` in place so that
/// ½‖J̃δ + r̃‖² is the second-order model of ½ρ(‖r + Jδ‖²) (Triggs et al., "Bundle adjustment — a
/// modern synthesis", §4.3). As in Ceres, the rank-one curvature term is only used where
/// ρ'' > 0, which keeps J̃ᵀJ̃ positive semi-definite in the outlier region.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Corrector {
    sqrt_rho1: f64,
    residual_scaling: f64,
    alpha_sq_norm: f64,
}

impl Corrector {
    /// Builds the correction for squared norm `s` and loss derivatives `rho`.
    pub(crate) fn new(s: f64, rho: [f64; 3]) -> Self {
        let sqrt_rho1 = rho[1].sqrt();
        if s == 0.0 || rho[2] <= 0.0 {
            return Self { sqrt_rho1, residual_scaling: sqrt_rho1, alpha_sq_norm: 0.0 };
        }
        let d = 1.0 + 2.0 * s * rho[2] / rho[1];
        let alpha = 1.0 - d.sqrt();
        Self { sqrt_rho1, residual_scaling: sqrt_rho1 / (1.0 - alpha), alpha_sq_norm: alpha / s }
    }

    /// Corrects a row-major `r.len() × cols` Jacobian block; call before [`Self::residual`].
    pub(crate) fn jacobian(&self, r: &[f64], jac: &mut [f64], cols: usize) {
        if self.alpha_sq_norm == 0.0 {
            jac.iter_mut().for_each(|v| *v *= self.sqrt_rho1);
            return;
        }
        for c in 0..cols {
            let rtj: f64 = r.iter().enumerate().map(|(i, ri)| ri * jac[i * cols + c]).sum();
            for (i, ri) in r.iter().enumerate() {
                let v = &mut jac[i * cols + c];
                *v = self.sqrt_rho1 * (*v - self.alpha_sq_norm * ri * rtj);
            }
        }
    }

    /// Corrects the residual in place.
    pub(crate) fn residual(&self, r: &mut [f64]) {
        r.iter_mut().for_each(|v| *v *= self.residual_scaling);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ρ' and ρ'' agree with central differences of ρ for every loss, inside and outside the
    /// inlier region.
    #[test]
    fn derivatives_match_finite_differences() {
        for loss in [Loss::Trivial, Loss::Huber(1.5), Loss::Cauchy(0.7), Loss::SoftL1(2.0)] {
            for s in [0.01f64, 0.5, 1.9, 4.0, 30.0] {
                let h = 1e-5 * s.max(1.0);
                let [_, d1, d2] = loss.evaluate(s);
                let fp = loss.evaluate(s + h);
                let fm = loss.evaluate(s - h);
                assert!(((fp[0] - fm[0]) / (2.0 * h) - d1).abs() < 1e-6, "{loss:?} ρ' at {s}");
                assert!(((fp[1] - fm[1]) / (2.0 * h) - d2).abs() < 1e-6, "{loss:?} ρ'' at {s}");
            }
        }
    }

    /// Robust losses equal s near zero and grow sub-quadratically for outliers.
    #[test]
    fn losses_are_robust() {
        for loss in [Loss::Huber(1.0), Loss::Cauchy(1.0), Loss::SoftL1(1.0)] {
            let [r0, d0, _] = loss.evaluate(1e-8);
            assert!((r0 - 1e-8).abs() < 1e-12 && (d0 - 1.0).abs() < 1e-6);
            assert!(loss.evaluate(100.0)[0] < 25.0, "{loss:?} must down-weight outliers");
        }
        assert!(Loss::Huber(-1.0).validate().is_err());
        assert!(Loss::Cauchy(f64::NAN).validate().is_err());
    }

    /// The corrected model ½‖J̃δ + r̃‖² − ½‖r̃‖² matches the second-order expansion of
    /// ½ρ(‖r + Jδ‖²) − ½ρ(‖r‖²) when ρ'' > 0 is absent (outlier region: first-order match).
    #[test]
    fn corrector_matches_gradient_of_robust_cost() {
        let loss = Loss::Cauchy(1.0);
        let r = [1.5, -0.8];
        let j = [0.3, -1.2, 0.7, 0.4]; // 2×2
        let s = r[0] * r[0] + r[1] * r[1];
        let rho = loss.evaluate(s);
        let corr = Corrector::new(s, rho);
        let mut jc = j;
        corr.jacobian(&r, &mut jc, 2);
        let mut rc = r;
        corr.residual(&mut rc);
        // Gradient of ½ρ(‖r(x)‖²) is ρ' Jᵀ r; corrected gradient is J̃ᵀ r̃.
        for c in 0..2 {
            let exact = rho[1] * (j[c] * r[0] + j[2 + c] * r[1]);
            let corrected = jc[c] * rc[0] + jc[2 + c] * rc[1];
            assert!((exact - corrected).abs() < 1e-12);
        }
    }
}
