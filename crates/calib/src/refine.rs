//! Joint refinement of the intrinsics and every board pose by Levenberg–Marquardt on the
//! reprojection error, with `markerless-optim`'s solver.
//!
//! Structure: one intrinsics block shared by all residuals and one pose block per view, all
//! kept in the reduced system (the board points are known, so there is nothing to eliminate;
//! the reduced system has 6·views + 9 unknowns and is solved densely). Each residual reads a pose
//! and the intrinsics. The pinhole model uses `markerless-optim`'s analytic
//! [`PinholeReprojection`] with the board point held fixed; the fisheye models project through
//! `markerless-geom`'s camera model (whose construction checks the parameters, too slow per
//! evaluation for the pinhole model's 64-direction monotonicity search, cheap for fisheye).

use markerless_geom::{Camera, CameraModel};
use markerless_optim::residuals::{PinholeReprojection, Residual};
use markerless_optim::rotation::rotate_with_jacobian;
use markerless_optim::OptimError;
use nalgebra::{Vector2, Vector3};

/// Pixel reprojection error of a known board point.
///
/// Blocks: pose `[ω(3), t(3)]` (`cam_from_board`, angle-axis radians, metres) and the
/// intrinsics in [`Camera::params`] order. Residual = projection − observation, pixels.
pub struct BoardReprojection {
    projection: Projection,
    point: [f64; 3],
    observed: Vector2<f64>,
    sizes: [usize; 2],
}

/// How the residual projects.
enum Projection {
    /// OpenCV pinhole through the optimiser's residual (pose, intrinsics, fixed point).
    Pinhole(PinholeReprojection),
    /// Any model through a camera of this model and size.
    Camera(Camera),
}

impl BoardReprojection {
    /// Residual of board point `point` (board frame, metres) seen at pixel `observed` by a camera
    /// of `camera`'s model and size (its intrinsic values are ignored: they come from the block).
    /// Fails when the observation is not finite.
    pub fn new(camera: &Camera, point: Vector3<f64>, observed: Vector2<f64>) -> Result<Self, OptimError> {
        // Also checks that the observation is finite.
        let pinhole = PinholeReprojection::new([observed.x, observed.y])?;
        let projection = match camera.model() {
            CameraModel::Pinhole { .. } => Projection::Pinhole(pinhole),
            _ => Projection::Camera(camera.clone()),
        };
        Ok(Self { projection, point: [point.x, point.y, point.z], observed, sizes: [6, camera.num_params()] })
    }
}

impl Residual for BoardReprojection {
    fn dim(&self) -> usize {
        2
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
        let (pose, intrinsics) = (params[0], params[1]);
        let camera = match &self.projection {
            Projection::Pinhole(r) => return pinhole(r, pose, intrinsics, &self.point, residual, jacobians),
            Projection::Camera(c) => c,
        };
        let Ok(camera) = camera.with_params(intrinsics) else { return false };
        let (rx, d_rot, _) = rotate_with_jacobian(&pose[..3], &self.point);
        let p = Vector3::new(rx[0] + pose[3], rx[1] + pose[4], rx[2] + pose[5]);
        let Some(j) = camera.project_jacobians(&p) else { return false };
        residual[0] = j.pixel.x - self.observed.x;
        residual[1] = j.pixel.y - self.observed.y;
        let Some(jacobians) = jacobians else { return true };
        let [j_pose, j_intrinsics] = jacobians else { return false };
        let n = self.sizes[1];
        for row in 0..2 {
            for c in 0..3 {
                j_pose[row * 6 + c] = (0..3).map(|m| j.d_point[(row, m)] * d_rot[m][c]).sum();
                j_pose[row * 6 + 3 + c] = j.d_point[(row, c)];
            }
            for c in 0..n {
                j_intrinsics[row * n + c] = j.d_intrinsics[(row, c)];
            }
        }
        true
    }

    fn in_front(&self, params: &[&[f64]]) -> bool {
        let rx = markerless_optim::rotation::rotate(&params[0][..3], &self.point);
        rx[2] + params[0][5] > 0.0
    }
}

/// Evaluates the optimiser's pinhole residual with the board point as a fixed third block.
fn pinhole(
    r: &PinholeReprojection,
    pose: &[f64],
    intrinsics: &[f64],
    point: &[f64; 3],
    residual: &mut [f64],
    jacobians: Option<&mut [&mut [f64]]>,
) -> bool {
    let params = [pose, intrinsics, point.as_slice()];
    let Some(jacobians) = jacobians else { return r.evaluate(&params, residual, None) };
    let [j_pose, j_intrinsics] = jacobians else { return false };
    let mut j_point = [0.0; 6];
    let mut all: [&mut [f64]; 3] = [j_pose, j_intrinsics, &mut j_point];
    r.evaluate(&params, residual, Some(&mut all))
}
