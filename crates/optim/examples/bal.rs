//! Solves a BAL file and prints the summary as JSON: `bal FILE [none|huber|cauchy|soft_l1]
//! [max_iterations] [threads] [auto|dense_schur|sparse_schur|iterative_schur]`. The wall
//! time covers building the problem and solving it, not reading the file.

use markerless_optim::{solve, BalProblem, Loss, SolverOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).ok_or("usage: bal FILE [loss] [max_iterations] [threads] [solver]")?;
    let loss = match args.get(2).map(String::as_str).unwrap_or("none") {
        "none" => Loss::Trivial,
        "huber" => Loss::Huber(1.0),
        "cauchy" => Loss::Cauchy(1.0),
        "soft_l1" => Loss::SoftL1(1.0),
        other => return Err(format!("unknown loss {other}").into()),
    };
    // BAL files contain a few points behind their cameras; solve them as Ceres does.
    let mut options = SolverOptions { check_cheirality: false, ..SolverOptions::default() };
    if let Some(n) = args.get(3) {
        options.max_iterations = n.parse()?;
    }
    if let Some(n) = args.get(4) {
        options.num_threads = n.parse()?;
    }
    if let Some(s) = args.get(5) {
        options.linear_solver = serde_json::from_str(&format!("\"{s}\""))?;
    }
    let bal = BalProblem::read(path)?;
    let t = std::time::Instant::now();
    let mut setup = bal.to_problem(loss)?;
    let summary = solve(&mut setup.problem, &options)?;
    let wall = t.elapsed().as_secs_f64();
    println!("{}", serde_json::json!({"file": path, "wall_s": wall, "summary": summary}));
    Ok(())
}
