//! Levenberg–Marquardt with trust-region control over the Schur-reduced normal equations.

use crate::eval;
use crate::linear::{pcg, Factor, LinearSolveError, LinearSolver, SparsePattern};
use crate::problem::{BlockId, Problem};
use crate::schur::{Normal, Reduced};
use crate::structure::Structure;
use crate::OptimError;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Solver settings; the defaults are those of Ceres Solver's Levenberg–Marquardt.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Maximum number of LM steps (successful and unsuccessful).
    pub max_iterations: usize,
    /// Stop when |Δcost| ≤ tol · cost.
    pub function_tolerance: f64,
    /// Stop when ‖Jᵀr‖∞ ≤ tol.
    pub gradient_tolerance: f64,
    /// Stop when ‖δ‖ ≤ tol · (‖x‖ + tol).
    pub parameter_tolerance: f64,
    /// Initial trust-region radius (inverse of the LM damping).
    pub initial_trust_region_radius: f64,
    /// Largest trust-region radius.
    pub max_trust_region_radius: f64,
    /// Stop when the radius falls below this.
    pub min_trust_region_radius: f64,
    /// Smallest ratio of actual to predicted decrease for accepting a step.
    pub min_relative_decrease: f64,
    /// Clamp of the JᵀJ diagonal used for damping (lower bound).
    pub min_lm_diagonal: f64,
    /// Clamp of the JᵀJ diagonal used for damping (upper bound).
    pub max_lm_diagonal: f64,
    /// Scale columns by 1/(1 + ‖Jⱼ‖) measured at the start (Jacobi scaling).
    pub jacobi_scaling: bool,
    /// Reduced camera system solver.
    pub linear_solver: LinearSolver,
    /// Forcing tolerance η of the iterative solver.
    pub eta: f64,
    /// Iteration cap of the iterative solver.
    pub max_linear_iterations: usize,
    /// Worker threads (0: all cores); more than the machine's cores are clamped to them.
    pub num_threads: usize,
    /// Refuse to start when a variable point is behind every camera observing it.
    pub check_cheirality: bool,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            function_tolerance: 1e-6,
            gradient_tolerance: 1e-10,
            parameter_tolerance: 1e-8,
            initial_trust_region_radius: 1e4,
            max_trust_region_radius: 1e16,
            min_trust_region_radius: 1e-32,
            min_relative_decrease: 1e-3,
            min_lm_diagonal: 1e-6,
            max_lm_diagonal: 1e32,
            jacobi_scaling: true,
            linear_solver: LinearSolver::Auto,
            eta: 0.1,
            max_linear_iterations: 500,
            num_threads: 0,
            check_cheirality: true,
        }
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// Relative cost change below `function_tolerance`.
    FunctionTolerance,
    /// Max-norm of the gradient below `gradient_tolerance`.
    GradientTolerance,
    /// Step below `parameter_tolerance`.
    ParameterTolerance,
    /// `max_iterations` steps were taken.
    MaxIterations,
    /// The trust region shrank below `min_trust_region_radius`.
    TrustRegionTooSmall,
    /// Nothing to optimise: every block is constant.
    NoVariables,
}

impl Termination {
    /// Whether this counts as convergence.
    pub fn converged(self) -> bool {
        matches!(
            self,
            Self::FunctionTolerance | Self::GradientTolerance | Self::ParameterTolerance | Self::NoVariables
        )
    }
}

/// Wall time per phase in seconds.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Structure analysis and checks.
    pub setup: f64,
    /// Residual + Jacobian evaluation.
    pub jacobian_evaluation: f64,
    /// Cost-only evaluation of candidate steps.
    pub residual_evaluation: f64,
    /// Assembly of JᵀJ blocks and the Schur complement.
    pub schur: f64,
    /// Factorisation/solve of the reduced camera system.
    pub linear_solve: f64,
    /// Everything, start to end.
    pub total: f64,
}

/// What the solver did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// ½ Σ ρ(‖r‖²) at the start.
    pub initial_cost: f64,
    /// ½ Σ ρ(‖r‖²) at the end.
    pub final_cost: f64,
    /// LM steps taken (successful + unsuccessful).
    pub iterations: usize,
    /// Accepted steps.
    pub successful_steps: usize,
    /// Rejected steps.
    pub unsuccessful_steps: usize,
    /// Total PCG iterations (iterative solver only).
    pub linear_iterations: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// Solver used for the reduced system.
    pub linear_solver: LinearSolver,
    /// Variable camera blocks / point blocks, reduced system dimension, residual blocks.
    pub num_cameras: usize,
    /// Variable point blocks.
    pub num_points: usize,
    /// Dimension of the reduced camera system.
    pub reduced_dim: usize,
    /// Residual blocks.
    pub num_residuals: usize,
    /// Threads used.
    pub num_threads: usize,
    /// Time per phase.
    pub times: PhaseTimes,
}

fn validate(options: &SolverOptions) -> Result<(), OptimError> {
    let positive = [
        ("initial_trust_region_radius", options.initial_trust_region_radius),
        ("max_trust_region_radius", options.max_trust_region_radius),
        ("min_lm_diagonal", options.min_lm_diagonal),
        ("max_lm_diagonal", options.max_lm_diagonal),
        ("eta", options.eta),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(OptimError::InvalidOption {
                name,
                message: format!("{v} must be positive and finite"),
            });
        }
    }
    let nonneg = [
        ("function_tolerance", options.function_tolerance),
        ("gradient_tolerance", options.gradient_tolerance),
        ("parameter_tolerance", options.parameter_tolerance),
        ("min_trust_region_radius", options.min_trust_region_radius),
        ("min_relative_decrease", options.min_relative_decrease),
    ];
    for (name, v) in nonneg {
        if !(v.is_finite() && v >= 0.0) {
            return Err(OptimError::InvalidOption {
                name,
                message: format!("{v} must be non-negative and finite"),
            });
        }
    }
    Ok(())
}

/// Variable points that are behind every camera observing them (cheirality), at the current
/// values.
pub fn points_behind_cameras(problem: &Problem) -> Result<Vec<BlockId>, OptimError> {
    let st = Structure::new(problem)?;
    Ok(behind(problem, &st))
}

fn behind(problem: &Problem, st: &Structure) -> Vec<BlockId> {
    (0..st.num_points())
        .filter(|&p| {
            let res = &st.point_res[st.point_res_start[p]..st.point_res_start[p + 1]];
            !res.is_empty()
                && !res.iter().any(|&r| {
                    let (params, n) = problem.params(r, &problem.values);
                    problem.residuals[r].residual.in_front(&params[..n])
                })
        })
        .map(|p| BlockId(st.point_block[p]))
        .collect()
}

/// `requested` worker threads (0: all) bounded by the machine's cores.
pub fn usable_threads(requested: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if requested == 0 {
        cores
    } else {
        requested.min(cores)
    }
}

/// Minimises the problem in place with Levenberg–Marquardt and returns the summary.
pub fn solve(problem: &mut Problem, options: &SolverOptions) -> Result<Summary, OptimError> {
    validate(options)?;
    // A problem that fits one work item has nothing to split: solve it on this thread alone.
    let small = problem.residuals.len() <= crate::structure::RESIDUAL_CHUNK;
    let threads = if small { 1 } else { usable_threads(options.num_threads) };
    // The calling thread joins the pool (one spawn fewer) unless it already is a pool worker.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .use_current_thread()
        .build()
        .or_else(|_| rayon::ThreadPoolBuilder::new().num_threads(threads).build())
        .map_err(|e| OptimError::InvalidOption { name: "num_threads", message: e.to_string() })?;
    let threads = pool.current_num_threads();
    pool.install(|| Minimizer::run(problem, options, threads))
}

/// Variable indices of the global parameter vector, in (camera part, point part) order.
fn variable_indices(problem: &Problem, st: &Structure) -> Vec<usize> {
    let blocks = st.cam_block.iter().chain(&st.point_block);
    blocks
        .flat_map(|&b| problem.blocks[b].offset..problem.blocks[b].offset + problem.blocks[b].size)
        .collect()
}

struct Minimizer;

impl Minimizer {
    fn run(problem: &mut Problem, options: &SolverOptions, threads: usize) -> Result<Summary, OptimError> {
        let start = Instant::now();
        let mut times = PhaseTimes::default();
        let st = Structure::new(problem)?;
        if options.check_cheirality {
            if let Some(b) = behind(problem, &st).first() {
                return Err(OptimError::PointBehindAllCameras { block: b.0 });
            }
        }
        let nr = *st.res_offset.last().unwrap_or(&0);
        let mut res = vec![0.0; nr];
        let mut jac = vec![0.0; *st.jac_offset.last().unwrap_or(&0)];
        let solver = options.linear_solver.resolve(st.reduced_dim());
        let mut pattern = match solver {
            LinearSolver::SparseSchur if st.reduced_dim() > 0 => Some(SparsePattern::new(&st)?),
            _ => None,
        };
        let vars = variable_indices(problem, &st);
        let nc_dim = st.reduced_dim();
        times.setup = start.elapsed().as_secs_f64();

        let t = Instant::now();
        let mut cost = eval::linearize(problem, &st, &problem.values, &mut res, &mut jac)
            .map_err(|residual| OptimError::NonFiniteResidual { residual })?;
        times.jacobian_evaluation += t.elapsed().as_secs_f64();
        let mut summary = Summary {
            initial_cost: cost,
            final_cost: cost,
            iterations: 0,
            successful_steps: 0,
            unsuccessful_steps: 0,
            linear_iterations: 0,
            termination: Termination::MaxIterations,
            linear_solver: solver,
            num_cameras: st.num_cameras(),
            num_points: st.num_points(),
            reduced_dim: nc_dim,
            num_residuals: problem.residuals.len(),
            num_threads: threads,
            times: PhaseTimes::default(),
        };
        if vars.is_empty() {
            summary.termination = Termination::NoVariables;
            times.total = start.elapsed().as_secs_f64();
            summary.times = times;
            return Ok(summary);
        }
        let t = Instant::now();
        let mut normal = Normal::default();
        normal.build(&st, &jac, &res);
        times.schur += t.elapsed().as_secs_f64();
        let (d0c, d0p) = normal.diagonal(&st);
        // Squared Jacobi scales s² per variable (1 when scaling is off).
        let scale2 = |d: &f64| if options.jacobi_scaling { (1.0 / (1.0 + d.sqrt())).powi(2) } else { 1.0 };
        let s2c: Vec<f64> = d0c.iter().map(scale2).collect();
        let s2p: Vec<f64> = d0p.iter().map(scale2).collect();
        let grad_max = |n: &Normal| n.gc.iter().chain(&n.gp).fold(0.0f64, |m, g| m.max(g.abs()));
        if grad_max(&normal) <= options.gradient_tolerance {
            summary.termination = Termination::GradientTolerance;
            times.total = start.elapsed().as_secs_f64();
            summary.times = times;
            return Ok(summary);
        }
        let mut radius = options.initial_trust_region_radius;
        let mut decrease_factor = 2.0;
        let mut reduced = Reduced::default();
        let mut dc = vec![0.0; nc_dim];
        let mut dp = vec![0.0; st.point_dim()];
        let mut candidate = problem.values.clone();
        let (mut diag_c, mut diag_p) = normal.diagonal(&st);
        let damping = |diag: &[f64], s2: &[f64], radius: f64| -> Vec<f64> {
            diag.iter()
                .zip(s2)
                .map(|(d, s)| (d * s).clamp(options.min_lm_diagonal, options.max_lm_diagonal) / (radius * s))
                .collect()
        };
        loop {
            if summary.iterations >= options.max_iterations {
                summary.termination = Termination::MaxIterations;
                break;
            }
            summary.iterations += 1;
            let lc = damping(&diag_c, &s2c, radius);
            let lp = damping(&diag_p, &s2p, radius);
            let t = Instant::now();
            let eliminated = reduced.eliminate(&st, &normal, &lc, &lp);
            times.schur += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let solved = match eliminated {
                Err(p) => Err(LinearSolveError::UnconstrainedPoint(st.point_block[p])),
                Ok(()) => {
                    dc.copy_from_slice(&reduced.rhs);
                    match solver {
                        _ if nc_dim == 0 => Ok(()),
                        LinearSolver::IterativeSchur => pcg(
                            &st,
                            &reduced.s,
                            &reduced.rhs,
                            &mut dc,
                            options.eta,
                            options.max_linear_iterations,
                        )
                        .map(|it| summary.linear_iterations += it),
                        LinearSolver::SparseSchur => Factor::sparse(
                            pattern.as_mut().expect("pattern built for sparse solver"),
                            &reduced.s,
                        )
                        .map(|f| f.solve(&mut dc)),
                        _ => Factor::dense(&st, &reduced.s).map(|f| f.solve(&mut dc)),
                    }
                }
            };
            times.linear_solve += t.elapsed().as_secs_f64();
            let step_ok = solved.is_ok() && dc.iter().all(|v| v.is_finite());
            let mut new_cost = None;
            let mut model_change = 0.0;
            if step_ok {
                let t = Instant::now();
                reduced.back_substitute(&st, &dc, &mut dp);
                times.schur += t.elapsed().as_secs_f64();
                let g_dot: f64 =
                    normal.gc.iter().zip(&dc).chain(normal.gp.iter().zip(&dp)).map(|(g, d)| g * d).sum();
                model_change = -g_dot - 0.5 * eval::model_norm(problem, &st, &jac, &dc, &dp);
                let step_norm = dc.iter().chain(&dp).map(|v| v * v).sum::<f64>().sqrt();
                let x_norm = vars.iter().map(|&i| problem.values[i] * problem.values[i]).sum::<f64>().sqrt();
                if step_norm <= options.parameter_tolerance * (x_norm + options.parameter_tolerance) {
                    summary.termination = Termination::ParameterTolerance;
                    break;
                }
                for (&i, d) in vars.iter().zip(dc.iter().chain(&dp)) {
                    candidate[i] = problem.values[i] + d;
                }
                let t = Instant::now();
                new_cost = eval::cost(problem, &candidate);
                times.residual_evaluation += t.elapsed().as_secs_f64();
            }
            let accepted = match new_cost {
                Some(nc) if model_change > 0.0 => {
                    let rho = (cost - nc) / model_change;
                    if (cost - nc).abs() <= options.function_tolerance * cost {
                        if nc < cost {
                            std::mem::swap(&mut problem.values, &mut candidate);
                            cost = nc;
                            summary.successful_steps += 1;
                        } else {
                            summary.unsuccessful_steps += 1;
                        }
                        summary.termination = Termination::FunctionTolerance;
                        break;
                    }
                    (rho > options.min_relative_decrease).then_some((nc, rho))
                }
                _ => None,
            };
            match accepted {
                Some((nc, rho)) => {
                    summary.successful_steps += 1;
                    std::mem::swap(&mut problem.values, &mut candidate);
                    candidate.copy_from_slice(&problem.values);
                    debug_assert!(nc.is_finite());
                    radius = (radius / (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3)))
                        .min(options.max_trust_region_radius);
                    decrease_factor = 2.0;
                    let t = Instant::now();
                    let lin = eval::linearize(problem, &st, &problem.values, &mut res, &mut jac);
                    times.jacobian_evaluation += t.elapsed().as_secs_f64();
                    cost = lin.map_err(|residual| OptimError::NonFiniteResidual { residual })?;
                    let t = Instant::now();
                    normal.build(&st, &jac, &res);
                    times.schur += t.elapsed().as_secs_f64();
                    (diag_c, diag_p) = normal.diagonal(&st);
                    if grad_max(&normal) <= options.gradient_tolerance {
                        summary.termination = Termination::GradientTolerance;
                        break;
                    }
                }
                None => {
                    summary.unsuccessful_steps += 1;
                    radius /= decrease_factor;
                    decrease_factor *= 2.0;
                    if radius < options.min_trust_region_radius {
                        summary.termination = Termination::TrustRegionTooSmall;
                        break;
                    }
                }
            }
        }
        summary.final_cost = cost;
        times.total = start.elapsed().as_secs_f64();
        summary.times = times;
        Ok(summary)
    }
}
