//! Gaussian prior on a parameter block.

use super::{check_finite, Residual};

/// Prior r = (x − x₀)/σ on one parameter block (component-wise standard deviations σ, in the
/// block's units). Use it to anchor a gauge softly, or as a template for other factors.
#[derive(Debug, Clone)]
pub struct Prior {
    mean: Vec<f64>,
    inv_sigma: Vec<f64>,
    sizes: [usize; 1],
}

impl Prior {
    /// Prior with mean `mean` and standard deviations `sigma` (positive, same length).
    pub fn new(mean: &[f64], sigma: &[f64]) -> Result<Self, crate::OptimError> {
        check_finite("prior mean", mean)?;
        if mean.is_empty() || mean.len() != sigma.len() || mean.len() > super::MAX_RESIDUAL_DIM {
            return Err(crate::OptimError::InvalidObservation(format!(
                "prior mean ({}) and sigma ({}) must have the same length, 1..={}",
                mean.len(),
                sigma.len(),
                super::MAX_RESIDUAL_DIM
            )));
        }
        if !sigma.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(crate::OptimError::InvalidObservation(format!(
                "prior sigma {sigma:?} must be positive"
            )));
        }
        Ok(Self {
            mean: mean.to_vec(),
            inv_sigma: sigma.iter().map(|s| 1.0 / s).collect(),
            sizes: [mean.len()],
        })
    }
}

impl Residual for Prior {
    fn dim(&self) -> usize {
        self.mean.len()
    }

    fn block_sizes(&self) -> &[usize] {
        &self.sizes
    }

    fn evaluate(
        &self,
        params: &[&[f64]],
        residual: &mut [f64],
        jacobians: Option<&mut [&mut [f64]]>,
    ) -> bool {
        let n = self.mean.len();
        for i in 0..n {
            residual[i] = (params[0][i] - self.mean[i]) * self.inv_sigma[i];
        }
        if let Some(jac) = jacobians {
            jac[0].iter_mut().for_each(|v| *v = 0.0);
            for i in 0..n {
                jac[0][i * n + i] = self.inv_sigma[i];
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences() {
        let res = Prior::new(&[1.0, -2.0, 0.5], &[0.1, 2.0, 1.0]).unwrap();
        super::super::check::jacobians_match(&res, &[vec![0.3, 0.2, -1.0]], 1e-7);
        assert!(Prior::new(&[1.0], &[0.0]).is_err());
        assert!(Prior::new(&[1.0, 2.0], &[1.0]).is_err());
    }
}
