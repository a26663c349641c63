//! `ba-rust-peers FILE none|huber MAX_ITERATIONS THREADS SOLVER`: solves a BAL problem with a
//! Rust least-squares crate and prints one JSON line with the reference cost ½Σρ(‖r‖²) (BAL
//! model, no cheirality test: `bal::Bal::cost`) before and after, the crate's own costs where
//! it reports them, and the wall time of building + solving (file reading excluded).
//!
//! SOLVER: `apex_explicit` (apex-solver, explicit sparse Schur + Cholesky), `apex_implicit`
//! (apex-solver, implicit Schur + PCG), `tiny` (tiny-solver, sparse Cholesky of JᵀJ; build
//! with `--features tiny`), `factrs` (factrs, sparse Cholesky of JᵀJ; `--features factrs`).

#[cfg(feature = "apex")]
mod apex;
mod bal;
#[cfg(feature = "factrs")]
mod factrs_ba;
#[cfg(feature = "tiny")]
mod tiny;

use bal::{Bal, Loss};
use std::path::Path;

const USAGE: &str =
    "usage: ba-rust-peers FILE none|huber MAX_ITERATIONS THREADS apex_explicit|apex_implicit|tiny|factrs";

/// Costs and time of one solve; `None` where the crate does not report the number.
struct Outcome {
    initial_cost_own: Option<f64>,
    final_cost_own: Option<f64>,
    final_cost: f64,
    iterations: Option<usize>,
    status: String,
    wall_s: f64,
}

fn solve(bal: &Bal, loss: Loss, iterations: usize, solver: &str) -> Result<Outcome, String> {
    match solver {
        #[cfg(feature = "apex")]
        "apex_explicit" | "apex_implicit" => {
            use apex_solver::linalg::LinearSolverType;
            let kind = if solver == "apex_explicit" {
                LinearSolverType::ExplicitSparseSchur
            } else {
                LinearSolverType::ImplicitSparseSchur
            };
            let r = apex::solve(bal, loss, iterations, kind)?;
            Ok(Outcome {
                initial_cost_own: Some(r.initial_cost),
                final_cost_own: Some(r.final_cost),
                final_cost: r.final_cost_reference,
                iterations: Some(r.iterations),
                status: r.status,
                wall_s: r.wall_s,
            })
        }
        #[cfg(feature = "tiny")]
        "tiny" => {
            let r = tiny::solve(bal, loss, iterations)?;
            Ok(Outcome {
                initial_cost_own: Some(r.initial_cost_own),
                final_cost_own: Some(r.final_cost_own),
                final_cost: r.final_cost_reference,
                iterations: None,
                status: "returned".to_string(),
                wall_s: r.wall_s,
            })
        }
        #[cfg(feature = "factrs")]
        "factrs" => {
            let r = factrs_ba::solve(bal, loss, iterations)?;
            Ok(Outcome {
                initial_cost_own: Some(r.initial_cost_own),
                final_cost_own: Some(r.final_cost_own),
                final_cost: r.final_cost_reference,
                iterations: Some(r.iterations),
                status: r.status,
                wall_s: r.wall_s,
            })
        }
        other => {
            Err(format!("solver {other:?} is unknown or not compiled in (features: apex, tiny, factrs)"))
        }
    }
}

fn json_opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(|| "null".to_string(), |v| v.to_string())
}

fn run(args: &[String]) -> Result<String, String> {
    let [file, loss_name, iterations, threads, solver] = args else {
        return Err(USAGE.to_string());
    };
    let loss = match loss_name.as_str() {
        "none" => Loss::None,
        "huber" => Loss::Huber(1.0),
        other => return Err(format!("loss {other:?}: expected none or huber")),
    };
    let iterations: usize =
        iterations.parse().map_err(|_| format!("MAX_ITERATIONS {iterations:?} is not a count"))?;
    let threads: usize = threads.parse().map_err(|_| format!("THREADS {threads:?} is not a count"))?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| format!("rayon pool of {threads} threads: {e}"))?;
    let bal = Bal::read(Path::new(file))?;
    let initial_cost = bal.cost(loss);
    let o = solve(&bal, loss, iterations, solver)?;
    Ok(format!(
        "{{\"solver\":\"{solver}\",\"file\":{file:?},\"loss\":\"{loss_name}\",\"initial_cost\":{initial_cost},\"final_cost\":{},\"initial_cost_own\":{},\"final_cost_own\":{},\"iterations\":{},\"status\":{:?},\"wall_s\":{}}}",
        o.final_cost,
        json_opt(o.initial_cost_own),
        json_opt(o.final_cost_own),
        json_opt(o.iterations),
        o.status,
        o.wall_s
    ))
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(line) => println!("{line}"),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
