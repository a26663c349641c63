//! The BAL camera model reprojection residual (Agarwal et al., "Bundle Adjustment in the Large").

use super::{check_finite, transform_with_jacobian, Residual};

/// Reprojection error of a BAL camera: blocks `[ω(3), t(3), f, k1, k2]` and world point `X(3)`.
///
/// P = R(ω)X + t, p = −P/P.z (the camera looks down −z), prediction f·(1 + k1‖p‖² + k2‖p‖⁴)·p,
/// residual = prediction − observation, in pixels relative to the image centre with y up.
#[derive(Debug, Clone, Copy)]
pub struct BalReprojection {
    observed: [f64; 2],
}

const SIZES: [usize; 2] = [9, 3];

impl BalReprojection {
    /// Residual for an observation `(x, y)` in BAL pixel coordinates.
    pub fn new(observed: [f64; 2]) -> Result<Self, crate::OptimError> {
        check_finite("BAL observation", &observed)?;
        Ok(Self { observed })
    }
}

impl Residual for BalReprojection {
    fn dim(&self) -> usize {
        2
    }

    fn block_sizes(&self) -> &[usize] {
        &SIZES
    }

    fn evaluate(
        &self,
        params: &[&[f64]],
        residual: &mut [f64],
        jacobians: Option<&mut [&mut [f64]]>,
    ) -> bool {
        let (cam, x) = (params[0], params[1]);
        let (p3, dp_dpose, r) = transform_with_jacobian(&cam[..6], x);
        if p3[2] == 0.0 {
            return false;
        }
        let (f, k1, k2) = (cam[6], cam[7], cam[8]);
        let iz = 1.0 / p3[2];
        let p = [-p3[0] * iz, -p3[1] * iz];
        let r2 = p[0] * p[0] + p[1] * p[1];
        let d = 1.0 + r2 * (k1 + k2 * r2);
        residual[0] = f * d * p[0] - self.observed[0];
        residual[1] = f * d * p[1] - self.observed[1];
        let Some(jac) = jacobians else { return true };
        // ∂pred/∂p = f (d I + (2k1 + 4k2 r2) p pᵀ); ∂p/∂P = [−1/z, 0, x/z²; 0, −1/z, y/z²].
        let dd = 2.0 * k1 + 4.0 * k2 * r2;
        let m = [
            [f * (d + dd * p[0] * p[0]), f * dd * p[0] * p[1]],
            [f * dd * p[0] * p[1], f * (d + dd * p[1] * p[1])],
        ];
        let dp = [[-iz, 0.0, -p[0] * iz], [0.0, -iz, -p[1] * iz]];
        let mut a = [[0.0; 3]; 2];
        for i in 0..2 {
            for k in 0..3 {
                a[i][k] = m[i][0] * dp[0][k] + m[i][1] * dp[1][k];
            }
        }
        let (jc, jp) = jac.split_at_mut(1);
        let (jc, jp) = (&mut *jc[0], &mut *jp[0]);
        for i in 0..2 {
            for k in 0..6 {
                jc[i * 9 + k] =
                    a[i][0] * dp_dpose[0][k] + a[i][1] * dp_dpose[1][k] + a[i][2] * dp_dpose[2][k];
            }
            jc[i * 9 + 6] = d * p[i];
            jc[i * 9 + 7] = f * r2 * p[i];
            jc[i * 9 + 8] = f * r2 * r2 * p[i];
            for k in 0..3 {
                jp[i * 3 + k] = a[i][0] * r[0][k] + a[i][1] * r[1][k] + a[i][2] * r[2][k];
            }
        }
        true
    }

    fn in_front(&self, params: &[&[f64]]) -> bool {
        let p = crate::rotation::rotate(&params[0][..3], params[1]);
        p[2] + params[0][5] < 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences() {
        let res = BalReprojection::new([12.0, -7.0]).unwrap();
        let cam = vec![0.1, -0.3, 0.2, 0.5, -0.2, -4.0, 500.0, -0.1, 0.02];
        let x = vec![0.3, 0.4, -1.0];
        super::super::check::jacobians_match(&res, &[cam, x], 1e-6);
    }

    /// A point on the optical axis in front of the camera projects to the centre.
    #[test]
    fn axis_point_projects_to_centre() {
        let res = BalReprojection::new([0.0, 0.0]).unwrap();
        let cam = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0];
        let mut r = [1.0; 2];
        assert!(res.evaluate(&[&cam, &[0.0, 0.0, -5.0]], &mut r, None));
        assert_eq!(r, [0.0, 0.0]);
        assert!(res.in_front(&[&cam, &[0.0, 0.0, -5.0]]));
        assert!(!res.in_front(&[&cam, &[0.0, 0.0, 5.0]]));
        assert!(BalReprojection::new([f64::NAN, 0.0]).is_err());
    }
}
