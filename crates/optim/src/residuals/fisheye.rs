//! Bearing (angular) reprojection residual for fisheye and omnidirectional cameras.

use super::{check_finite, transform_with_jacobian, Residual};

/// Angular error between the predicted ray and an observed unit bearing, valid over the whole
/// sphere (so 180°+ fisheye cameras work).
///
/// Blocks: pose `[ω(3), t(3)]` (cam_from_world) and world point `X(3)`. The observed bearing `b`
/// (camera frame, z forward) comes from unprojecting the pixel with the calibrated camera model.
/// Residual = σ·Bᵀ(P/‖P‖) with B an orthonormal basis of the tangent plane at b, i.e. σ·sin of
/// the angular error split in two directions; choose σ = focal length in pixels for
/// pixel-like units.
#[derive(Debug, Clone, Copy)]
pub struct BearingReprojection {
    observed: [f64; 3],
    basis: [[f64; 3]; 2],
    scale: f64,
}

const SIZES: [usize; 2] = [6, 3];

impl BearingReprojection {
    /// Residual for observed bearing `b` (any non-zero length; normalised here) and scale σ.
    pub fn new(bearing: [f64; 3], scale: f64) -> Result<Self, crate::OptimError> {
        check_finite("bearing", &bearing)?;
        let n = (bearing[0].powi(2) + bearing[1].powi(2) + bearing[2].powi(2)).sqrt();
        if n == 0.0 || !(scale.is_finite() && scale > 0.0) {
            return Err(crate::OptimError::InvalidObservation(format!(
                "bearing {bearing:?} must be non-zero and scale {scale} positive"
            )));
        }
        let b = [bearing[0] / n, bearing[1] / n, bearing[2] / n];
        // First tangent vector: b × (the axis least aligned with b), normalised.
        let axis = if b[0].abs() < 0.6 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
        let e1 = normalize(cross(&b, &axis));
        let e2 = cross(&b, &e1);
        Ok(Self { observed: b, basis: [e1, e2], scale })
    }
}

fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

impl Residual for BearingReprojection {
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
        let (p, dp_dpose, rot) = transform_with_jacobian(params[0], params[1]);
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        if n == 0.0 {
            return false;
        }
        let u = [p[0] / n, p[1] / n, p[2] / n];
        for (i, e) in self.basis.iter().enumerate() {
            residual[i] = self.scale * (e[0] * u[0] + e[1] * u[1] + e[2] * u[2]);
        }
        let Some(jac) = jacobians else { return true };
        // ∂u/∂P = (I − u uᵀ)/‖P‖, so ∂r_i/∂P = σ (e_i − (e_i·u) u)/‖P‖.
        let mut a = [[0.0; 3]; 2];
        for (i, e) in self.basis.iter().enumerate() {
            let eu = e[0] * u[0] + e[1] * u[1] + e[2] * u[2];
            for k in 0..3 {
                a[i][k] = self.scale * (e[k] - eu * u[k]) / n;
            }
        }
        let [jpose, jx] = jac else { return false };
        for i in 0..2 {
            for c in 0..6 {
                jpose[i * 6 + c] = (0..3).map(|m| a[i][m] * dp_dpose[m][c]).sum();
            }
            for c in 0..3 {
                jx[i * 3 + c] = (0..3).map(|m| a[i][m] * rot[m][c]).sum();
            }
        }
        true
    }

    fn in_front(&self, params: &[&[f64]]) -> bool {
        let p = crate::rotation::rotate(&params[0][..3], params[1]);
        let p = [p[0] + params[0][3], p[1] + params[0][4], p[2] + params[0][5]];
        p[0] * self.observed[0] + p[1] * self.observed[1] + p[2] * self.observed[2] > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences() {
        // A ray 100° off the optical axis, beyond a 180° field of view's edge.
        let t = 100f64.to_radians();
        let res = BearingReprojection::new([t.sin(), 0.1, t.cos()], 300.0).unwrap();
        let pose = vec![0.1, 0.2, -0.1, 0.3, 0.0, -0.2];
        let x = vec![2.0, 0.5, -0.4];
        super::super::check::jacobians_match(&res, &[pose, x], 1e-6);
    }

    /// The residual vanishes on the observed ray and measures σ·sin(angle) off it.
    #[test]
    fn zero_on_ray_and_angular_off_ray() {
        let res = BearingReprojection::new([0.0, -1.0, 0.0], 100.0).unwrap();
        let pose = [0.0; 6];
        let mut r = [1.0; 2];
        assert!(res.evaluate(&[&pose, &[0.0, -3.0, 0.0]], &mut r, None));
        assert!(r[0].abs() < 1e-12 && r[1].abs() < 1e-12);
        let a = 0.1f64;
        assert!(res.evaluate(&[&pose, &[a.sin(), -a.cos(), 0.0]], &mut r, None));
        assert!(((r[0] * r[0] + r[1] * r[1]).sqrt() - 100.0 * a.sin()).abs() < 1e-9);
        assert!(BearingReprojection::new([0.0; 3], 1.0).is_err());
    }
}
