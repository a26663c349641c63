//! Residual kinds and the [`Residual`] trait through which new kinds (priors, IMU) plug in.

mod bal;
mod fisheye;
mod pinhole;
mod prior;

pub use bal::BalReprojection;
pub use fisheye::BearingReprojection;
pub use pinhole::PinholeReprojection;
pub use prior::Prior;

/// Largest residual dimension a block may have.
pub const MAX_RESIDUAL_DIM: usize = 16;
/// Largest number of parameter blocks one residual may read.
pub const MAX_BLOCKS_PER_RESIDUAL: usize = 8;

/// One residual block r(x₁, …, xₖ) ∈ ℝᵐ over k parameter blocks.
///
/// The solver minimises ½ Σ ρ(‖r‖²). Implementors give analytic Jacobians.
pub trait Residual: Send + Sync {
    /// Residual dimension m (at most [`MAX_RESIDUAL_DIM`]).
    fn dim(&self) -> usize;
    /// Sizes of the parameter blocks read, in the order they are passed to `evaluate`.
    fn block_sizes(&self) -> &[usize];
    /// Writes r into `residual` (length m). If `jacobians` is given, writes ∂r/∂xᵢ into
    /// `jacobians[i]`, row-major m × `block_sizes()[i]`. Returns `false` where r is undefined
    /// (e.g. a point on the camera plane); the solver then rejects the step.
    fn evaluate(&self, params: &[&[f64]], residual: &mut [f64], jacobians: Option<&mut [&mut [f64]]>)
        -> bool;
    /// Cheirality: whether the observed point lies in front of the camera at `params`.
    /// Used to reject points behind every camera before solving; non-geometric residuals keep the
    /// default `true`.
    fn in_front(&self, _params: &[&[f64]]) -> bool {
        true
    }
}

/// Checks that an observation is finite, naming it in the error.
pub(crate) fn check_finite(what: &str, values: &[f64]) -> Result<(), crate::OptimError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(crate::OptimError::InvalidObservation(format!("{what} {values:?} is not finite")))
    }
}

/// Transforms a world point by the pose block `[ω(3), t(3)]` (cam_from_world, angle-axis
/// radians, translation in world units) and returns `(P, ∂P/∂pose (3×6), R)`.
pub(crate) fn transform_with_jacobian(
    pose: &[f64],
    x: &[f64],
) -> ([f64; 3], [[f64; 6]; 3], crate::rotation::Mat3) {
    let (rx, d, r) = crate::rotation::rotate_with_jacobian(&pose[..3], x);
    let p = [rx[0] + pose[3], rx[1] + pose[4], rx[2] + pose[5]];
    let mut j = [[0.0; 6]; 3];
    for i in 0..3 {
        j[i][..3].copy_from_slice(&d[i]);
        j[i][3 + i] = 1.0;
    }
    (p, j, r)
}

#[cfg(test)]
pub(crate) mod check {
    //! Finite-difference check shared by the residual tests.
    use super::Residual;

    /// Asserts that the analytic Jacobians of `res` at `params` match central differences
    /// to `tol` relative to max(1, |J|).
    pub(crate) fn jacobians_match(res: &dyn Residual, params: &[Vec<f64>], tol: f64) {
        let m = res.dim();
        let sizes = res.block_sizes().to_vec();
        let refs: Vec<&[f64]> = params.iter().map(|p| p.as_slice()).collect();
        let mut r = vec![0.0; m];
        let mut jac: Vec<Vec<f64>> = sizes.iter().map(|s| vec![0.0; m * s]).collect();
        let mut jref: Vec<&mut [f64]> = jac.iter_mut().map(|j| j.as_mut_slice()).collect();
        assert!(res.evaluate(&refs, &mut r, Some(&mut jref)));
        for (b, &size) in sizes.iter().enumerate() {
            for k in 0..size {
                let h = 1e-6 * params[b][k].abs().max(1.0);
                let mut plus = params.to_vec();
                plus[b][k] += h;
                let mut minus = params.to_vec();
                minus[b][k] -= h;
                let (mut rp, mut rm) = (vec![0.0; m], vec![0.0; m]);
                let pr: Vec<&[f64]> = plus.iter().map(|p| p.as_slice()).collect();
                let mr: Vec<&[f64]> = minus.iter().map(|p| p.as_slice()).collect();
                assert!(res.evaluate(&pr, &mut rp, None) && res.evaluate(&mr, &mut rm, None));
                for i in 0..m {
                    let fd = (rp[i] - rm[i]) / (2.0 * h);
                    let an = jac[b][i * size + k];
                    assert!(
                        (fd - an).abs() <= tol * an.abs().max(1.0),
                        "block {b} col {k} row {i}: fd {fd} vs analytic {an}"
                    );
                }
            }
        }
    }
}
