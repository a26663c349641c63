//! Bundle adjustment on synthetic scenes with known poses and points.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{perturb, rms_distance, Scene};
use markerless_optim::residuals::{BearingReprojection, PinholeReprojection};
use markerless_optim::{
    covariance, solve, BlockId, LinearSolver, Loss, OptimError, Problem, SolverOptions, Termination,
};

struct Built {
    problem: Problem,
    poses: Vec<BlockId>,
    points: Vec<BlockId>,
    intrinsics: BlockId,
}

/// Builds a pinhole BA with shared, constant intrinsics; pose 0 constant and the x translation
/// of pose 1 constant (gauge: pose + scale).
fn build(scene: &Scene, poses: &[[f64; 6]], points: &[[f64; 3]], loss: Loss) -> Built {
    let mut problem = Problem::new();
    let pose_ids: Vec<BlockId> = poses.iter().map(|p| problem.add_camera_block(p).unwrap()).collect();
    let intrinsics = problem.add_camera_block(&scene.intrinsics).unwrap();
    problem.set_constant(intrinsics, true).unwrap();
    let point_ids: Vec<BlockId> = points.iter().map(|p| problem.add_point_block(p).unwrap()).collect();
    for &(c, j, uv) in &scene.observations {
        problem
            .add_residual(
                PinholeReprojection::new(uv).unwrap(),
                &[pose_ids[c], intrinsics, point_ids[j]],
                loss,
            )
            .unwrap();
    }
    problem.set_constant(pose_ids[0], true).unwrap();
    problem.set_constant_components(pose_ids[1], &[3]).unwrap();
    Built { problem, poses: pose_ids, points: point_ids, intrinsics }
}

/// Starting poses: truth for the gauge-fixed pose 0 and pose 1's x translation, perturbed
/// elsewhere.
fn start_poses(scene: &Scene, seed: u64) -> Vec<[f64; 6]> {
    let mut poses = perturb(&scene.poses, 0.05, seed);
    poses[0] = scene.poses[0];
    poses[1][3] = scene.poses[1][3];
    poses
}

fn solved_points(b: &Built) -> Vec<[f64; 3]> {
    b.points.iter().map(|&p| b.problem.values(p).unwrap().try_into().unwrap()).collect()
}

/// With 0.5 px noise the recovered points are within a few millimetres of the truth (the
/// start is off by up to 0.2), and the final cost matches the χ² expectation ½σ²(2N − dof).
#[test]
fn recovers_scene_within_noise() {
    let sigma = 0.5;
    let scene = Scene::ring(8, 60, sigma, 1);
    let start_pts = perturb(&scene.points, 0.2, 2);
    let mut b = build(&scene, &start_poses(&scene, 3), &start_pts, Loss::Trivial);
    let summary = solve(&mut b.problem, &SolverOptions::default()).unwrap();
    assert!(summary.termination.converged(), "{:?}", summary.termination);
    let err = rms_distance(&solved_points(&b), &scene.points);
    assert!(err < 0.01, "point RMS error {err} m (start {})", rms_distance(&start_pts, &scene.points));
    let n_obs = scene.observations.len() as f64;
    let dof = (7 * 6 - 1 + 60 * 3) as f64;
    let expected = 0.5 * sigma * sigma * (2.0 * n_obs - dof);
    assert!(
        (summary.final_cost / expected - 1.0).abs() < 0.2,
        "cost {} vs χ² expectation {expected}",
        summary.final_cost
    );
    for (c, id) in b.poses.iter().enumerate() {
        let p = b.problem.values(*id).unwrap();
        let e: f64 = (0..6).map(|k| (p[k] - scene.poses[c][k]).powi(2)).sum::<f64>().sqrt();
        assert!(e < 0.03, "pose {c} error {e}");
    }
}

/// Dense Cholesky, sparse Cholesky and PCG reach the same minimum.
#[test]
fn linear_solvers_agree() {
    let scene = Scene::ring(10, 40, 0.5, 4);
    let mut costs = Vec::new();
    for solver in [LinearSolver::DenseSchur, LinearSolver::SparseSchur, LinearSolver::IterativeSchur] {
        let mut b = build(&scene, &start_poses(&scene, 5), &perturb(&scene.points, 0.2, 6), Loss::Trivial);
        let options = SolverOptions { linear_solver: solver, num_threads: 2, ..SolverOptions::default() };
        let s = solve(&mut b.problem, &options).unwrap();
        assert_eq!(s.linear_solver, solver);
        costs.push(s.final_cost);
    }
    for c in &costs[1..] {
        assert!((c / costs[0] - 1.0).abs() < 1e-6, "{costs:?}");
    }
}

/// Shared intrinsics: one block for all images, principal point and distortion held constant
/// (a narrow field of view cannot separate them from camera tilt), focal lengths estimated from
/// a 3 % error.
#[test]
fn estimates_shared_intrinsics() {
    let scene = Scene::ring(8, 60, 0.3, 7);
    let mut b = build(&scene, &start_poses(&scene, 8), &perturb(&scene.points, 0.1, 9), Loss::Trivial);
    let mut k = scene.intrinsics;
    k[0] *= 1.03;
    k[1] *= 0.97;
    b.problem.set_values(b.intrinsics, &k).unwrap();
    b.problem.set_constant(b.intrinsics, false).unwrap();
    b.problem.set_constant_components(b.intrinsics, &[2, 3, 4, 5, 6, 7, 8]).unwrap();
    solve(&mut b.problem, &SolverOptions::default()).unwrap();
    let est = b.problem.values(b.intrinsics).unwrap();
    // Within 4σ of the truth, σ from the covariance scaled by the pixel noise variance.
    let cov = covariance(&b.problem, &[b.intrinsics]).unwrap();
    for i in 0..2 {
        let sd = 0.3 * cov.matrix[i * 9 + i].sqrt();
        let err = (est[i] - scene.intrinsics[i]).abs();
        let start_err = 0.03 * scene.intrinsics[i];
        assert!(sd < 0.5 * start_err && err < 4.0 * sd, "focal {i}: error {err} px, σ {sd} px");
    }
    assert_eq!(&est[2..], &scene.intrinsics[2..], "constant components must not move");
}

/// 15 % of the observations are gross outliers (±40 px): Cauchy still recovers the points,
/// plain least squares does not.
#[test]
fn robust_loss_rejects_outliers() {
    let mut scene = Scene::ring(8, 60, 0.5, 10);
    for (i, o) in scene.observations.iter_mut().enumerate() {
        if i % 7 == 3 {
            o.2[0] += if i % 2 == 0 { 40.0 } else { -40.0 };
            o.2[1] += 30.0;
        }
    }
    let start = perturb(&scene.points, 0.1, 11);
    let err = |loss| {
        let mut b = build(&scene, &start_poses(&scene, 12), &start, loss);
        solve(&mut b.problem, &SolverOptions::default()).unwrap();
        rms_distance(&solved_points(&b), &scene.points)
    };
    let (plain, cauchy, huber) = (err(Loss::Trivial), err(Loss::Cauchy(2.0)), err(Loss::Huber(2.0)));
    assert!(cauchy < 0.01, "Cauchy error {cauchy}");
    assert!(huber < 0.5 * plain, "Huber {huber} vs plain {plain}");
    assert!(plain > 3.0 * cauchy, "plain {plain} vs Cauchy {cauchy}");
}

/// Without a fixed gauge the covariance is singular; with it, the predicted point covariance
/// matches the spread of the estimates over independent noise draws.
#[test]
fn covariance_and_gauge() {
    let scene = Scene::ring(5, 25, 1.0, 13);
    let mut b = build(&scene, &scene.poses, &scene.points, Loss::Trivial);
    b.problem.set_constant(b.poses[0], false).unwrap();
    b.problem.set_constant_components(b.poses[1], &[]).unwrap();
    assert!(matches!(covariance(&b.problem, &[b.points[0]]), Err(OptimError::LinearSolve(_))));
    let b = build(&scene, &scene.poses, &scene.points, Loss::Trivial);
    let cov = covariance(&b.problem, &[b.poses[0], b.poses[1], b.points[0], b.points[1]]).unwrap();
    assert!(
        cov.block(b.poses[0], b.poses[0]).unwrap().iter().all(|v| *v == 0.0),
        "constant pose has zero covariance"
    );
    assert_eq!(
        cov.block(b.poses[1], b.poses[1]).unwrap()[3 * 6 + 3],
        0.0,
        "constant component has zero variance"
    );
    let predicted = cov.block(b.points[0], b.points[0]).unwrap();
    let mut samples = Vec::new();
    for trial in 0..40 {
        let noisy = Scene::ring(5, 25, 1.0, 13).with_noise(1.0, 1000 + trial);
        let mut nb = build(&noisy, &scene.poses, &scene.points, Loss::Trivial);
        solve(&mut nb.problem, &SolverOptions::default()).unwrap();
        samples.push(nb.problem.values(nb.points[0]).unwrap().to_vec());
    }
    for axis in 0..3 {
        let var: f64 = samples.iter().map(|s| (s[axis] - scene.points[0][axis]).powi(2)).sum::<f64>()
            / samples.len() as f64;
        let ratio = var / predicted[axis * 3 + axis];
        assert!(
            (0.4..2.5).contains(&ratio),
            "axis {axis}: empirical {var} vs predicted {}",
            predicted[axis * 3 + axis]
        );
    }
}

/// Motion-only: all points constant, one perturbed pose is recovered (tracking).
#[test]
fn motion_only() {
    let scene = Scene::ring(4, 50, 0.3, 14);
    let mut start = scene.poses.clone();
    start[2] = perturb(&scene.poses[2..3], 0.05, 15)[0];
    let mut b = build(&scene, &start, &scene.points, Loss::Trivial);
    for &p in &b.points {
        b.problem.set_constant(p, true).unwrap();
    }
    for &c in &b.poses {
        b.problem.set_constant(c, c != b.poses[2]).unwrap();
    }
    let s = solve(&mut b.problem, &SolverOptions::default()).unwrap();
    assert_eq!((s.num_points, s.reduced_dim), (0, 6));
    let p = b.problem.values(b.poses[2]).unwrap();
    let e: f64 = (0..6).map(|k| (p[k] - scene.poses[2][k]).powi(2)).sum::<f64>().sqrt();
    assert!(e < 2e-3, "pose error {e}");
}

/// Structure-only: all cameras constant, perturbed points are triangulated back.
#[test]
fn structure_only() {
    let scene = Scene::ring(4, 50, 0.3, 16);
    let start = perturb(&scene.points, 0.3, 17);
    let mut b = build(&scene, &scene.poses, &start, Loss::Trivial);
    for &c in &b.poses {
        b.problem.set_constant(c, true).unwrap();
    }
    let s = solve(&mut b.problem, &SolverOptions::default()).unwrap();
    assert_eq!(s.reduced_dim, 0);
    let err = rms_distance(&solved_points(&b), &scene.points);
    assert!(err < 5e-3, "point error {err}");
}

/// Bearing residuals handle points far outside a 180° field of view (behind the image plane).
#[test]
fn fisheye_bearing_all_around() {
    let scene = Scene::ring(3, 1, 0.0, 18);
    let mut problem = Problem::new();
    let truth_pose = [0.1, -0.2, 0.05, 0.2, 0.1, -0.1];
    let mut start = truth_pose;
    start.iter_mut().for_each(|v| *v += 0.03);
    let pose = problem.add_camera_block(&start).unwrap();
    let _ = scene;
    let mut n = 0;
    for i in 0..12 {
        for j in 0..6 {
            let (az, el) = (i as f64 * 0.52, -1.2 + j as f64 * 0.45);
            let x = [3.0 * el.cos() * az.cos(), 3.0 * el.cos() * az.sin(), 3.0 * el.sin()];
            let b = common::to_camera(&truth_pose, &x);
            let id = problem.add_point_block(&x).unwrap();
            problem.set_constant(id, true).unwrap();
            problem
                .add_residual(BearingReprojection::new(b, 300.0).unwrap(), &[pose, id], Loss::Trivial)
                .unwrap();
            n += usize::from(b[2] < 0.0);
        }
    }
    assert!(n > 10, "scene must include rays behind the camera plane");
    solve(&mut problem, &SolverOptions::default()).unwrap();
    let p = problem.values(pose).unwrap();
    assert!((0..6).all(|k| (p[k] - truth_pose[k]).abs() < 1e-8), "{p:?}");
}

/// Degenerate inputs give clear errors.
#[test]
fn degenerate_inputs() {
    let mut empty = Problem::new();
    empty.add_camera_block(&[0.0; 6]).unwrap();
    assert!(matches!(solve(&mut empty, &SolverOptions::default()), Err(OptimError::NoResiduals)));
    let mut p = Problem::new();
    assert!(matches!(
        p.add_point_block(&[0.0, f64::NAN, 1.0]),
        Err(OptimError::NonFiniteParameter { component: 1, .. })
    ));
    assert!(PinholeReprojection::new([f64::INFINITY, 0.0]).is_err());
    let scene = Scene::ring(3, 5, 0.0, 19);
    let mut behind = scene.points.clone();
    behind[2] = [0.0, 0.0, 100.0]; // high above: behind every camera of the ring
    let mut b = build(&scene, &scene.poses, &behind, Loss::Trivial);
    let err = solve(&mut b.problem, &SolverOptions::default()).unwrap_err();
    assert!(
        matches!(err, OptimError::PointBehindAllCameras { block } if BlockId(block) == b.points[2]),
        "{err}"
    );
    let two = b.problem.add_residual(
        PinholeReprojection::new([0.0, 0.0]).unwrap(),
        &[b.poses[0], b.intrinsics, b.intrinsics],
        Loss::Trivial,
    );
    assert!(two.is_err(), "size mismatch / duplicate block must be rejected");
    let opts = SolverOptions { initial_trust_region_radius: -1.0, ..SolverOptions::default() };
    assert!(matches!(solve(&mut b.problem, &opts), Err(OptimError::InvalidOption { .. })));
    let mut all_constant = build(&scene, &scene.poses, &scene.points, Loss::Trivial);
    for id in all_constant.poses.iter().chain(&all_constant.points) {
        all_constant.problem.set_constant(*id, true).unwrap();
    }
    assert_eq!(
        solve(&mut all_constant.problem, &SolverOptions::default()).unwrap().termination,
        Termination::NoVariables
    );
}
