//! Sparse nonlinear least squares for markerless: bundle adjustment by Levenberg–Marquardt
//! over the Schur complement on the points, robust losses, analytic Jacobians, covariance of
//! selected blocks, and a reader for BAL problems.
//!
//! Conventions: poses are cam_from_world `[ω(3), t(3)]` (angle-axis radians, x_cam = R·X + t,
//! camera x right, y down, z forward); the cost is ½ Σ ρ(‖r‖²) as Ceres reports it.

// Numeric kernels index several parallel arrays with one loop variable.
#![allow(clippy::needless_range_loop)]

mod bal;
mod covariance;
mod error;
mod eval;
mod linear;
mod loss;
mod problem;
pub mod residuals;
pub mod rotation;
mod schur;
mod solver;
mod structure;

pub use bal::{BalObservation, BalProblem, BalSetup};
pub use covariance::{covariance, Covariance};
pub use error::OptimError;
pub use linear::{LinearSolveError, LinearSolver};
pub use loss::Loss;
pub use problem::{BlockId, Problem, MAX_POINT_SIZE};
pub use solver::{
    points_behind_cameras, solve, usable_threads, PhaseTimes, SolverOptions, Summary, Termination,
};
