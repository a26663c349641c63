//! Calibration from detected board corners: Zhang initialisation, then joint refinement of the
//! intrinsics and board poses, with RMS and per-view errors, standard deviations of the
//! intrinsics and outlier views.

use crate::refine::BoardReprojection;
use crate::zhang::{centred_intrinsics, homography, pose_from_homography, zhang_intrinsics};
use crate::{BoardSize, CalibError};
use markerless_geom::{Camera, CameraModel, Se3};
use markerless_optim::{covariance, solve, BlockId, Loss, Problem, SolverOptions};
use nalgebra::{Rotation3, UnitQuaternion, Vector2, Vector3};

/// Lens model to calibrate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lens {
    /// Pinhole with OpenCV distortion `[k1, k2, p1, p2, k3]`.
    Pinhole,
    /// Kannala–Brandt fisheye `[k1, k2, k3, k4]` (OpenCV's `cv::fisheye` model).
    KannalaBrandt,
}

/// Fewest views with a detected board that a calibration accepts.
pub const MIN_VIEWS: usize = 3;

/// A view counts as an outlier when its RMS error exceeds this multiple of the median view RMS.
pub const OUTLIER_FACTOR: f64 = 3.0;

/// Result for one view.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewResult {
    /// Board pose `cam_from_board` (metres).
    pub cam_from_board: Se3,
    /// RMS reprojection error of the view's corners, pixels (√(Σ‖e‖²/n)).
    pub rms_px: f64,
    /// Whether the view's RMS exceeds [`OUTLIER_FACTOR`] × the median view RMS.
    pub outlier: bool,
}

/// A calibrated camera with its quality measures.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: Camera,
    /// RMS reprojection error over all corners, pixels (√(Σ‖e‖²/n), as OpenCV reports it).
    pub rms_px: f64,
    /// Per-view results, in input order.
    pub views: Vec<ViewResult>,
    /// One-sigma standard deviations of the intrinsics in [`Camera::params`] order, from the
    /// inverse Gauss–Newton information scaled by the residual variance Σr²/(2n − parameters).
    pub intrinsics_std: Vec<f64>,
    /// Levenberg–Marquardt steps taken.
    pub iterations: usize,
    /// Whether the solver converged.
    pub converged: bool,
}

/// Board corner positions in the board frame (metres): corner (c, r) at `(c·s, r·s, 0)`,
/// row-major, the order of [`crate::detect_chessboard`].
pub fn board_points(board: BoardSize, square: f64) -> Vec<Vector3<f64>> {
    (0..board.rows)
        .flat_map(|r| (0..board.cols).map(move |c| Vector3::new(c as f64 * square, r as f64 * square, 0.0)))
        .collect()
}

/// Calibrates a `width × height` camera of model `lens` from `views`, each the `board`'s corners
/// in pixels in [`crate::detect_chessboard`] order, with squares of `square` metres.
pub fn calibrate(
    views: &[Vec<Vector2<f64>>],
    board: BoardSize,
    square: f64,
    (width, height): (u32, u32),
    lens: Lens,
) -> Result<Calibration, CalibError> {
    if !(square.is_finite() && square > 0.0) {
        return Err(CalibError::InvalidSquare(square));
    }
    if views.len() < MIN_VIEWS {
        return Err(CalibError::TooFewViews { found: views.len(), needed: MIN_VIEWS });
    }
    for (view, corners) in views.iter().enumerate() {
        if corners.len() != board.count() {
            return Err(CalibError::CornerCount { view, got: corners.len(), expected: board.count() });
        }
    }
    let object = board_points(board, square);
    let planar: Vec<Vector2<f64>> = object.iter().map(|p| p.xy()).collect();
    let homographies = views
        .iter()
        .enumerate()
        .map(|(view, c)| homography(&planar, c).ok_or(CalibError::Degenerate { view: Some(view) }))
        .collect::<Result<Vec<_>, _>>()?;
    let k = zhang_intrinsics(&homographies, width, height)
        .or_else(|| centred_intrinsics(&homographies, width, height))
        .ok_or(CalibError::Degenerate { view: None })?;
    let model = match lens {
        Lens::Pinhole => CameraModel::Pinhole { distortion: [0.0; 5] },
        Lens::KannalaBrandt => CameraModel::KannalaBrandt { distortion: [0.0; 4] },
    };
    let camera = Camera::new(width, height, k.fx, k.fy, k.cx, k.cy, model)
        .map_err(|_| CalibError::Degenerate { view: None })?;

    let mut problem = Problem::new();
    let intrinsics = problem.add_camera_block(&camera.params())?;
    let mut poses = Vec::with_capacity(views.len());
    for (view, (h, corners)) in homographies.iter().zip(views).enumerate() {
        let (r, t) = pose_from_homography(h, &k).ok_or(CalibError::Degenerate { view: Some(view) })?;
        let w = Rotation3::from_matrix_unchecked(r).scaled_axis();
        let pose = problem.add_camera_block(&[w.x, w.y, w.z, t.x, t.y, t.z])?;
        for (x, u) in object.iter().zip(corners) {
            problem.add_residual(
                BoardReprojection::new(&camera, *x, *u)?,
                &[pose, intrinsics],
                Loss::Trivial,
            )?;
        }
        poses.push(pose);
    }
    let options = SolverOptions {
        max_iterations: 100,
        function_tolerance: 1e-12,
        parameter_tolerance: 1e-12,
        num_threads: 1,
        ..SolverOptions::default()
    };
    let summary = solve(&mut problem, &options)?;
    let camera =
        camera.with_params(problem.values(intrinsics)?).map_err(|_| CalibError::Degenerate { view: None })?;
    finish(
        &problem,
        camera,
        &object,
        views,
        intrinsics,
        &poses,
        summary.iterations,
        summary.termination.converged(),
    )
}

/// Errors, standard deviations and outlier flags at the solution.
#[allow(clippy::too_many_arguments)]
fn finish(
    problem: &Problem,
    camera: Camera,
    object: &[Vector3<f64>],
    views: &[Vec<Vector2<f64>>],
    intrinsics: BlockId,
    poses: &[BlockId],
    iterations: usize,
    converged: bool,
) -> Result<Calibration, CalibError> {
    let mut total = 0.0;
    let mut results = Vec::with_capacity(views.len());
    for (view, (&pose, corners)) in poses.iter().zip(views).enumerate() {
        let v = problem.values(pose)?;
        let w = Vector3::new(v[0], v[1], v[2]);
        let cam_from_board = Se3::new(UnitQuaternion::from_scaled_axis(w), Vector3::new(v[3], v[4], v[5]));
        let mut sum = 0.0;
        for (x, u) in object.iter().zip(corners) {
            let p =
                camera.project(&cam_from_board.act(x)).ok_or(CalibError::Degenerate { view: Some(view) })?;
            sum += (p - u).norm_squared();
        }
        total += sum;
        results.push(ViewResult {
            cam_from_board,
            rms_px: (sum / corners.len() as f64).sqrt(),
            outlier: false,
        });
    }
    let mut sorted: Vec<f64> = results.iter().map(|r| r.rms_px).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    results.iter_mut().for_each(|r| r.outlier = r.rms_px > OUTLIER_FACTOR * median);
    let n: usize = views.iter().map(Vec::len).sum();
    let unknowns = camera.num_params() + 6 * views.len();
    let dof = (2 * n).saturating_sub(unknowns).max(1);
    let variance = total / dof as f64;
    let cov = covariance(problem, &[intrinsics])?;
    let d = cov.dim();
    let intrinsics_std = (0..d).map(|i| (cov.matrix[i * d + i] * variance).max(0.0).sqrt()).collect();
    Ok(Calibration {
        camera,
        rms_px: (total / n as f64).sqrt(),
        views: results,
        intrinsics_std,
        iterations,
        converged,
    })
}
