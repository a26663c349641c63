//! `markerless ba`: bundle adjustment of a BAL problem.

use std::path::PathBuf;

use markerless_optim::{
    points_behind_cameras, solve, usable_threads, BalProblem, LinearSolver, Loss, SolverOptions, Summary,
};
use serde::Serialize;

use crate::output::Output;

/// Robust loss on the reprojection error.
#[derive(Clone, Copy, clap::ValueEnum)]
enum LossArg {
    /// Plain least squares.
    None,
    /// Huber: quadratic up to the scale, linear beyond.
    Huber,
    /// Cauchy: logarithmic beyond the scale.
    Cauchy,
    /// Soft-L1: smooth Huber-like.
    SoftL1,
}

/// Solver for the reduced camera system.
#[derive(Clone, Copy, clap::ValueEnum)]
enum SolverArg {
    /// Dense, sparse Cholesky or PCG by problem size.
    Auto,
    /// Dense Cholesky.
    Dense,
    /// Sparse Cholesky.
    Sparse,
    /// Preconditioned conjugate gradients.
    Iterative,
}

/// Arguments of `ba`.
#[derive(clap::Args)]
pub struct Args {
    /// BAL problem file ("Bundle Adjustment in the Large" text, plain or .bz2).
    #[arg(long)]
    bal: PathBuf,
    /// Robust loss on the reprojection error.
    #[arg(long, value_enum, default_value = "none")]
    loss: LossArg,
    /// Scale of the robust loss in pixels.
    #[arg(long, default_value_t = 1.0)]
    loss_scale: f64,
    /// Maximum number of Levenberg–Marquardt steps (a count).
    #[arg(long, default_value_t = 50)]
    max_iterations: usize,
    /// Worker threads (0: all cores); more than the machine's cores are clamped to them.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Solver for the reduced camera system.
    #[arg(long, value_enum, default_value = "auto")]
    linear_solver: SolverArg,
}

#[derive(Serialize)]
struct Report {
    file: String,
    cameras: usize,
    points: usize,
    observations: usize,
    points_behind_cameras: usize,
    initial_cost: f64,
    final_cost: f64,
    iterations: usize,
    termination: markerless_optim::Termination,
    time_s: f64,
    summary: Summary,
}

/// Reads the BAL file, solves it and prints costs, iterations, termination and time.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let bal = BalProblem::read(&args.bal)?;
    let threads = usable_threads(args.threads);
    if args.threads > threads {
        eprintln!(
            "note: --threads {} is more than the machine's {threads} cores; using {threads}",
            args.threads
        );
    }
    let start = std::time::Instant::now();
    let loss = match args.loss {
        LossArg::None => Loss::Trivial,
        LossArg::Huber => Loss::Huber(args.loss_scale),
        LossArg::Cauchy => Loss::Cauchy(args.loss_scale),
        LossArg::SoftL1 => Loss::SoftL1(args.loss_scale),
    };
    let mut setup = bal.to_problem(loss)?;
    let behind = points_behind_cameras(&setup.problem)?.len();
    let options = SolverOptions {
        max_iterations: args.max_iterations,
        num_threads: threads,
        linear_solver: match args.linear_solver {
            SolverArg::Auto => LinearSolver::Auto,
            SolverArg::Dense => LinearSolver::DenseSchur,
            SolverArg::Sparse => LinearSolver::SparseSchur,
            SolverArg::Iterative => LinearSolver::IterativeSchur,
        },
        // BAL problems contain a few points behind their cameras; solve them as given.
        check_cheirality: false,
        ..SolverOptions::default()
    };
    let summary = solve(&mut setup.problem, &options)?;
    let report = Report {
        file: args.bal.display().to_string(),
        cameras: bal.cameras.len(),
        points: bal.points.len(),
        observations: bal.observations.len(),
        points_behind_cameras: behind,
        initial_cost: summary.initial_cost,
        final_cost: summary.final_cost,
        iterations: summary.iterations,
        termination: summary.termination,
        time_s: start.elapsed().as_secs_f64(),
        summary: summary.clone(),
    };
    let mut human = format!(
        "{}: {} cameras, {} points, {} observations\ninitial cost {:.6e}, final cost {:.6e}\n{} iterations ({} successful), {:?}, {:.3} s ({:?}, {} threads)",
        report.file,
        report.cameras,
        report.points,
        report.observations,
        summary.initial_cost,
        summary.final_cost,
        summary.iterations,
        summary.successful_steps,
        summary.termination,
        report.time_s,
        summary.linear_solver,
        summary.num_threads
    );
    if behind > 0 {
        human.push_str(&format!("\nwarning: {behind} points start behind every camera observing them"));
    }
    out.emit(&report, &human)
}
