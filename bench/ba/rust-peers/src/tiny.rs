//! The BAL problem expressed in tiny-solver: a 9-vector camera block (angle-axis, translation,
//! f, k1, k2: the Ceres BAL layout, additive updates) and a 3-vector point block per point,
//! one autodiff reprojection factor per observation. tiny-solver has no Schur complement: its
//! LM solves the full normal equations JᵀJ with faer's sparse Cholesky.

use crate::bal::{Bal, Loss};
use std::collections::HashMap;
use tiny_solver::loss_functions::HuberLoss;
use tiny_solver::na;
use tiny_solver::optimizer::{Optimizer, OptimizerOptions};
use tiny_solver::{LevenbergMarquardtOptimizer, Problem};

/// What one tiny-solver run reports.
pub struct TinyRun {
    /// Reference cost (`Bal::cost`) of tiny-solver's final parameters.
    pub final_cost_reference: f64,
    /// Wall time of building the problem and solving it, seconds.
    pub wall_s: f64,
}

/// Reprojection residual of one observation (px), BAL model, generic over tiny-solver's
/// scalar (f64 or dual numbers).
struct Reprojection {
    pixel: [f64; 2],
}

/// Rotates `p` by the angle-axis `w` (Rodrigues; first order below 1e-20 rad²).
fn rotate<T: na::RealField>(w: &[T; 3], p: &[T; 3]) -> [T; 3] {
    let cross = |a: &[T; 3], b: &[T; 3]| {
        [
            a[1].clone() * b[2].clone() - a[2].clone() * b[1].clone(),
            a[2].clone() * b[0].clone() - a[0].clone() * b[2].clone(),
            a[0].clone() * b[1].clone() - a[1].clone() * b[0].clone(),
        ]
    };
    let theta2 = w[0].clone() * w[0].clone() + w[1].clone() * w[1].clone() + w[2].clone() * w[2].clone();
    if theta2 > T::from_f64(1e-20).unwrap() {
        let theta = theta2.sqrt();
        let (s, c) = (theta.clone().sin(), theta.clone().cos());
        let k = [w[0].clone() / theta.clone(), w[1].clone() / theta.clone(), w[2].clone() / theta];
        let kxp = cross(&k, p);
        let kdp = k[0].clone() * p[0].clone() + k[1].clone() * p[1].clone() + k[2].clone() * p[2].clone();
        let one_c = T::one() - c.clone();
        std::array::from_fn(|i| {
            p[i].clone() * c.clone() + kxp[i].clone() * s.clone() + k[i].clone() * kdp.clone() * one_c.clone()
        })
    } else {
        let wxp = cross(w, p);
        std::array::from_fn(|i| p[i].clone() + wxp[i].clone())
    }
}

impl<T: na::RealField> tiny_solver::factors::Factor<T> for Reprojection {
    fn residual_func(&self, params: &[na::DVector<T>]) -> na::DVector<T> {
        let (cam, point) = (&params[0], &params[1]);
        let w = [cam[0].clone(), cam[1].clone(), cam[2].clone()];
        let x = [point[0].clone(), point[1].clone(), point[2].clone()];
        let r = rotate(&w, &x);
        let pc: [T; 3] = std::array::from_fn(|i| r[i].clone() + cam[3 + i].clone());
        let u = -pc[0].clone() / pc[2].clone();
        let v = -pc[1].clone() / pc[2].clone();
        let r2 = u.clone() * u.clone() + v.clone() * v.clone();
        let scale =
            cam[6].clone() * (T::one() + cam[7].clone() * r2.clone() + cam[8].clone() * r2.clone() * r2);
        na::dvector![
            scale.clone() * u - T::from_f64(self.pixel[0]).unwrap(),
            scale * v - T::from_f64(self.pixel[1]).unwrap()
        ]
    }
}

/// Solves `bal` with tiny-solver's LM (`iterations` steps at most, Ceres's initial trust
/// region 1e4 and LM diagonal bounds 1e-6..1e32).
pub fn solve(bal: &Bal, loss: Loss, iterations: usize) -> Result<TinyRun, String> {
    let start = std::time::Instant::now();
    let mut problem = Problem::new();
    let mut initial: HashMap<String, na::DVector<f64>> = HashMap::new();
    for (i, c) in bal.cameras.iter().enumerate() {
        let v = [
            c.angle_axis.x,
            c.angle_axis.y,
            c.angle_axis.z,
            c.translation.x,
            c.translation.y,
            c.translation.z,
            c.focal,
            c.k1,
            c.k2,
        ];
        initial.insert(format!("c{i}"), na::DVector::from_column_slice(&v));
    }
    for (j, p) in bal.points.iter().enumerate() {
        initial.insert(format!("p{j}"), na::DVector::from_column_slice(&[p.x, p.y, p.z]));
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
        .ok_or("tiny-solver returned no solution")?;
    let wall_s = start.elapsed().as_secs_f64();
    let mut solved = bal.clone();
    for (i, cam) in solved.cameras.iter_mut().enumerate() {
        let v = &result[&format!("c{i}")];
        cam.angle_axis = nalgebra::Vector3::new(v[0], v[1], v[2]);
        cam.translation = nalgebra::Vector3::new(v[3], v[4], v[5]);
        (cam.focal, cam.k1, cam.k2) = (v[6], v[7], v[8]);
    }
    for (j, p) in solved.points.iter_mut().enumerate() {
        let v = &result[&format!("p{j}")];
        *p = nalgebra::Vector3::new(v[0], v[1], v[2]);
    }
    Ok(TinyRun { final_cost_reference: solved.cost(loss), wall_s })
}
