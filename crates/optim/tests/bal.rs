//! The real BAL problems in ../shared/data/bal against Ceres Solver's results on the same
//! files (same initial values, loss and iteration budget; produced by bench/ba/ceres_ba).

mod common;

use markerless_optim::{points_behind_cameras, solve, BalProblem, LinearSolver, Loss, SolverOptions};

fn load(name: &str) -> BalProblem {
    BalProblem::read(common::shared_data(&format!("bal/{name}"))).unwrap()
}

fn solve_bal(bal: &BalProblem, loss: Loss, iterations: usize, solver: LinearSolver) -> f64 {
    let mut setup = bal.to_problem(loss).unwrap();
    let options = SolverOptions {
        max_iterations: iterations,
        linear_solver: solver,
        check_cheirality: false,
        ..Default::default()
    };
    let s = solve(&mut setup.problem, &options).unwrap();
    assert!(s.final_cost < s.initial_cost);
    s.final_cost
}

/// Dubrovnik 3-camera subset, 50 iterations: Ceres SPARSE_SCHUR ends at 0.01349025205.
#[test]
fn dubrovnik_matches_ceres() {
    let bal = load("dubrovnik-3-7-pre.txt");
    assert_eq!((bal.cameras.len(), bal.points.len(), bal.observations.len()), (3, 7, 19));
    let cost = solve_bal(&bal, Loss::Trivial, 50, LinearSolver::Auto);
    assert!((cost / 0.01349025205 - 1.0).abs() < 1e-3, "final cost {cost}");
}

/// Ladybug 49 cameras, first 5 iterations: Ceres SPARSE_SCHUR reaches 13388.76306 without a
/// loss and 7686.557328 with Huber(1); we must be within 0.1 % (or lower).
#[test]
fn ladybug_matches_ceres() {
    let bal = load("problem-49-7776-pre.txt");
    assert_eq!((bal.cameras.len(), bal.points.len(), bal.observations.len()), (49, 7776, 31843));
    let setup = bal.to_problem(Loss::Trivial).unwrap();
    let initial = setup.problem.cost().unwrap();
    assert!((initial / 850912.4607 - 1.0).abs() < 1e-8, "initial cost {initial}");
    assert_eq!(points_behind_cameras(&setup.problem).unwrap().len(), 10);
    for (loss, ceres) in [(Loss::Trivial, 13388.76306), (Loss::Huber(1.0), 7686.557328)] {
        let cost = solve_bal(&bal, loss, 5, LinearSolver::Auto);
        assert!(cost <= ceres * 1.001, "{loss:?}: {cost} vs Ceres {ceres}");
    }
}
