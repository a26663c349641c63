//! Pinhole + OpenCV radial/tangential distortion reprojection residual.

use super::{check_finite, transform_with_jacobian, Residual};

/// Reprojection error of a pinhole camera with OpenCV distortion.
///
/// Blocks: pose `[ω(3), t(3)]` (cam_from_world, x_cam = R·X + t, z forward), intrinsics
/// `[fx, fy, cx, cy, k1, k2, p1, p2, k3]` (pixels; OpenCV distortion order) and world point
/// `X(3)`. Residual = projection − observation in pixels, pixel (0,0) at the centre of the
/// top-left pixel. Share one intrinsics block among images to calibrate it jointly, or hold
/// it (or some of its components) constant.
#[derive(Debug, Clone, Copy)]
pub struct PinholeReprojection {
    observed: [f64; 2],
}

const SIZES: [usize; 3] = [6, 9, 3];

impl PinholeReprojection {
    /// Residual for pixel observation `(u, v)`.
    pub fn new(observed: [f64; 2]) -> Result<Self, crate::OptimError> {
        check_finite("pixel observation", &observed)?;
        Ok(Self { observed })
    }
}

impl Residual for PinholeReprojection {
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
        let (pose, k, xw) = (params[0], params[1], params[2]);
        let (pc, dpc_dpose, rot) = transform_with_jacobian(pose, xw);
        if pc[2] == 0.0 {
            return false;
        }
        let [fx, fy, _, _, k1, k2, p1, p2, k3] = [k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8]];
        let iz = 1.0 / pc[2];
        let (x, y) = (pc[0] * iz, pc[1] * iz);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        residual[0] = fx * xd + k[2] - self.observed[0];
        residual[1] = fy * yd + k[3] - self.observed[1];
        let Some(jac) = jacobians else { return true };
        let dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        // ∂(xd, yd)/∂(x, y), then ∂(u, v)/∂P through ∂(x, y)/∂P = [1/z, 0, −x/z; 0, 1/z, −y/z].
        let d = [
            [
                radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x,
                2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y,
            ],
            [
                2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y,
                radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x,
            ],
        ];
        let f = [fx, fy];
        let mut a = [[0.0; 3]; 2];
        for i in 0..2 {
            a[i][0] = f[i] * d[i][0] * iz;
            a[i][1] = f[i] * d[i][1] * iz;
            a[i][2] = -f[i] * (d[i][0] * x + d[i][1] * y) * iz;
        }
        let [jpose, jk, jx] = jac else { return false };
        for i in 0..2 {
            for c in 0..6 {
                jpose[i * 6 + c] = (0..3).map(|m| a[i][m] * dpc_dpose[m][c]).sum();
            }
            for c in 0..3 {
                jx[i * 3 + c] = (0..3).map(|m| a[i][m] * rot[m][c]).sum();
            }
        }
        let (u, v) = (x, y);
        let row_u = [
            xd,
            0.0,
            1.0,
            0.0,
            fx * u * r2,
            fx * u * r2 * r2,
            fx * 2.0 * u * v,
            fx * (r2 + 2.0 * u * u),
            fx * u * r2 * r2 * r2,
        ];
        let row_v = [
            0.0,
            yd,
            0.0,
            1.0,
            fy * v * r2,
            fy * v * r2 * r2,
            fy * (r2 + 2.0 * v * v),
            fy * 2.0 * u * v,
            fy * v * r2 * r2 * r2,
        ];
        jk[..9].copy_from_slice(&row_u);
        jk[9..18].copy_from_slice(&row_v);
        true
    }

    fn in_front(&self, params: &[&[f64]]) -> bool {
        let p = crate::rotation::rotate(&params[0][..3], params[2]);
        p[2] + params[0][5] > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobians_match_finite_differences() {
        let res = PinholeReprojection::new([700.0, 300.0]).unwrap();
        let pose = vec![0.2, -0.1, 0.3, 0.1, -0.2, 3.0];
        let k = vec![800.0, 790.0, 640.0, 360.0, -0.2, 0.05, 0.001, -0.002, 0.01];
        let x = vec![0.4, -0.3, 1.0];
        super::super::check::jacobians_match(&res, &[pose, k, x], 1e-6);
    }

    /// Without distortion a camera-frame point (x, y, z) lands at (fx x/z + cx, fy y/z + cy).
    #[test]
    fn undistorted_projection() {
        let res = PinholeReprojection::new([0.0, 0.0]).unwrap();
        let pose = [0.0; 6];
        let k = [500.0, 400.0, 320.0, 240.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut r = [0.0; 2];
        assert!(res.evaluate(&[&pose, &k, &[1.0, -2.0, 4.0]], &mut r, None));
        assert!((r[0] - 445.0).abs() < 1e-12 && (r[1] - 40.0).abs() < 1e-12);
    }
}
