//! The BAL problem expressed in tiny-solver: a 9-vector camera block (angle-axis, translation,
//! f, k1, k2: the Ceres BAL layout, additive updates) and a 3-vector point block per point,
//! one autodiff [`reprojection`] factor per observation. tiny-solver has no Schur complement:
//! its LM solves the full normal equations JᵀJ with faer's sparse Cholesky.

use crate::bal::{reprojection, Bal, Loss};
use std::collections::HashMap;
use tiny_solver::loss_functions::HuberLoss;
use tiny_solver::na;
use tiny_solver::optimizer::{Optimizer, OptimizerOptions};
use tiny_solver::{LevenbergMarquardtOptimizer, Problem};

/// What one tiny-solver run reports.
pub struct TinyRun {
    /// tiny-solver's own cost of the initial values, halved to ½Σρ (it sums ρ(‖r‖²)).
    pub initial_cost_own: f64,
    /// tiny-solver's own cost of its final parameters, ½Σρ.
    pub final_cost_own: f64,
    /// Reference cost (`Bal::cost`) of tiny-solver's final parameters.
    pub final_cost_reference: f64,
    /// Wall time of building the problem and solving it, seconds.
    pub wall_s: f64,
}

/// Reprojection factor of one observation at `pixel` (px, BAL centred coordinates).
struct Reprojection {
    pixel: [f64; 2],
}

impl<T: na::RealField> tiny_solver::factors::Factor<T> for Reprojection {
    fn residual_func(&self, params: &[na::DVector<T>]) -> na::DVector<T> {
        let [rx, ry] = reprojection(params[0].as_slice(), params[1].as_slice(), self.pixel);
        na::DVector::from_vec(vec![rx, ry])
    }
}

/// tiny-solver's cost Σρ(‖r‖²) of `values`, halved to ½Σρ.
fn own_cost(problem: &Problem, values: &HashMap<String, na::DVector<f64>>) -> f64 {
    0.5 * problem.compute_cost(&problem.initialize_parameter_blocks(values))
}

/// Solves `bal` with tiny-solver's LM (`iterations` steps at most, Ceres's initial trust
/// region 1e4 and LM diagonal bounds 1e-6..1e32, Ceres's function tolerance 1e-6).
pub fn solve(bal: &Bal, loss: Loss, iterations: usize) -> Result<TinyRun, String> {
    let start = std::time::Instant::now();
    let mut problem = Problem::new();
    let mut initial: HashMap<String, na::DVector<f64>> = HashMap::new();
    for (i, c) in bal.cameras.iter().enumerate() {
        initial.insert(format!("c{i}"), na::DVector::from_column_slice(&c.block()));
    }
    for (j, p) in bal.points.iter().enumerate() {
        initial.insert(format!("p{j}"), na::DVector::from_column_slice(p.as_slice()));
    }
    for o in &bal.observations {
        let loss_box: Option<Box<dyn tiny_solver::loss_functions::Loss + Send>> = match loss {
            Loss::None => None,
            Loss::Huber(d) => Some(Box::new(HuberLoss::new(d))),
        };
        problem.add_residual_block(
            2,
            &[&format!("c{}", o.camera), &format!("p{}", o.point)],
            Box::new(Reprojection { pixel: o.pixel }),
            loss_box,
        );
    }
    // Ceres's function tolerance: stop when an accepted step lowers the cost by < 1e-6 relative.
    let options = OptimizerOptions {
        max_iteration: iterations,
        min_abs_error_decrease_threshold: 0.0,
        min_rel_error_decrease_threshold: 1e-6,
        min_error_threshold: 0.0,
        ..OptimizerOptions::default()
    };
    let result = LevenbergMarquardtOptimizer::new(1e-6, 1e32, 1e4)
        .optimize(&problem, &initial, Some(options))
        .ok_or("tiny-solver returned no solution (its cost became NaN)")?;
    let wall_s = start.elapsed().as_secs_f64();
    let block = |key: String| result.get(&key).ok_or(format!("tiny-solver lost block {key}"));
    let mut solved = bal.clone();
    for (i, cam) in solved.cameras.iter_mut().enumerate() {
        cam.set_block(block(format!("c{i}"))?.as_slice());
    }
    for (j, p) in solved.points.iter_mut().enumerate() {
        *p = nalgebra::Vector3::from_column_slice(block(format!("p{j}"))?.as_slice());
    }
    Ok(TinyRun {
        initial_cost_own: own_cost(&problem, &initial),
        final_cost_own: own_cost(&problem, &result),
        final_cost_reference: solved.cost(loss),
        wall_s,
    })
}
