//! The BAL problem expressed in apex-solver: an SE3 `cam_from_world` pose and an RN(3)
//! intrinsics block (f, k1, k2) per camera, an eliminated RN(3) landmark per point, one
//! `ProjectionFactor<BALPinholeCameraStrict, SelfCalibration>` per observation. No block is
//! held fixed (Ceres's BAL setup and ours leave the gauge free too).

use crate::bal::{Bal, Loss};
use apex_camera_models::{BALPinholeCameraStrict, DistortionModel, PinholeParams};
use apex_manifolds::se3::SE3;
use apex_manifolds::so3::SO3;
use apex_manifolds::LieGroup;
use apex_solver::core::loss_functions::HuberLoss;
use apex_solver::core::problem::Problem;
use apex_solver::core::VarKey;
use apex_solver::factors::visual::ProjectionFactor;
use apex_solver::factors::SelfCalibration;
use apex_solver::linalg::{JacobianMode, LinearSolverType};
use apex_solver::optimizer::levenberg_marquardt::{LevenbergMarquardt, LevenbergMarquardtConfig};
use apex_solver::ManifoldType;
use nalgebra::{DVector, Matrix2xX, Quaternion, UnitQuaternion, Vector2, Vector3};

/// What one apex-solver run reports.
pub struct ApexRun {
    /// apex-solver's own initial cost ½Σρ (its model zeroes observations behind a camera).
    pub initial_cost: f64,
    /// apex-solver's own final cost.
    pub final_cost: f64,
    /// Reference cost (`Bal::cost`) of apex-solver's final parameters.
    pub final_cost_reference: f64,
    /// LM iterations apex-solver reports.
    pub iterations: usize,
    /// apex-solver's termination status, as Debug text.
    pub status: String,
    /// Wall time of building the problem and solving it, seconds.
    pub wall_s: f64,
}

/// Keys of the variables of one camera.
struct CameraKeys {
    pose: VarKey,
    intrinsics: VarKey,
}

/// Builds the apex-solver problem for `bal` and returns it with the camera and point keys.
fn build(bal: &Bal, loss: Loss) -> Result<(Problem, Vec<CameraKeys>, Vec<VarKey>), String> {
    let mut problem = Problem::new(JacobianMode::Sparse);
    let cameras: Vec<CameraKeys> = bal
        .cameras
        .iter()
        .map(|c| {
            let angle = c.angle_axis.norm();
            let rotation = if angle < 1e-12 {
                SO3::identity()
            } else {
                SO3::from_axis_angle(&(c.angle_axis / angle), angle)
            };
            let pose = SE3::from_translation_so3(c.translation, rotation);
            CameraKeys {
                pose: problem
                    .add_variable(ManifoldType::SE3, DVector::from_column_slice(pose.as_param_slice())),
                intrinsics: problem
                    .add_variable(ManifoldType::RN, DVector::from_vec(vec![c.focal, c.k1, c.k2])),
            }
        })
        .collect();
    let points: Vec<VarKey> = bal
        .points
        .iter()
        .map(|p| {
            let key = problem.add_variable(ManifoldType::RN, DVector::from_column_slice(p.as_slice()));
            problem.mark_for_elimination(key);
            key
        })
        .collect();
    for (k, o) in bal.observations.iter().enumerate() {
        let c = &bal.cameras[o.camera];
        let camera = BALPinholeCameraStrict::new(
            PinholeParams { fx: c.focal, fy: c.focal, cx: 0.0, cy: 0.0 },
            DistortionModel::Radial { k1: c.k1, k2: c.k2 },
        )
        .map_err(|e| format!("observation {k}, camera {}: apex-solver rejects it: {e}", o.camera))?;
        let factor: ProjectionFactor<BALPinholeCameraStrict, SelfCalibration> =
            ProjectionFactor::new(Matrix2xX::from_columns(&[Vector2::new(o.pixel[0], o.pixel[1])]), camera);
        let loss_box: Option<Box<dyn apex_solver::core::loss_functions::LossFunction + Send + Sync>> =
            match loss {
                Loss::None => None,
                Loss::Huber(d) => Some(Box::new(HuberLoss::new(d).map_err(|e| e.to_string())?)),
            };
        problem.add_residual_block(
            &[cameras[o.camera].pose, points[o.point], cameras[o.camera].intrinsics],
            Box::new(factor),
            loss_box,
        );
    }
    Ok((problem, cameras, points))
}

/// Solves `bal` with apex-solver's Levenberg–Marquardt (`iterations` steps at most) using
/// `solver` for the reduced camera system, Ceres's default tolerances and initial damping.
pub fn solve(bal: &Bal, loss: Loss, iterations: usize, solver: LinearSolverType) -> Result<ApexRun, String> {
    let start = std::time::Instant::now();
    let (mut problem, cameras, points) = build(bal, loss)?;
    let config = LevenbergMarquardtConfig::for_bundle_adjustment()
        .with_linear_solver_type(solver)
        .with_max_iterations(iterations)
        .with_damping(1e-4);
    let result = LevenbergMarquardt::with_config(config)
        .optimize(&mut problem)
        .map_err(|e| format!("apex-solver optimize failed: {e}"))?;
    let wall_s = start.elapsed().as_secs_f64();
    let mut solved = bal.clone();
    for (i, keys) in cameras.iter().enumerate() {
        let pose = result.parameters[keys.pose].as_param_slice();
        let q = UnitQuaternion::from_quaternion(Quaternion::new(pose[3], pose[4], pose[5], pose[6]));
        let w = q.scaled_axis();
        let intr = result.parameters[keys.intrinsics].as_param_slice();
        solved.cameras[i].set_block(&[w.x, w.y, w.z, pose[0], pose[1], pose[2], intr[0], intr[1], intr[2]]);
    }
    for (j, key) in points.iter().enumerate() {
        solved.points[j] = Vector3::from_column_slice(result.parameters[*key].as_param_slice());
    }
    Ok(ApexRun {
        initial_cost: result.initial_cost,
        final_cost: result.final_cost,
        final_cost_reference: solved.cost(loss),
        iterations: result.iterations,
        status: format!("{:?}", result.status),
        wall_s,
    })
}
