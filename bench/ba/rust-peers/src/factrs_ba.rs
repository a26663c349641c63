//! The BAL problem expressed in factrs: a `VectorVar<9>` camera (angle-axis, translation, f,
//! k1, k2: the Ceres BAL layout, additive updates) and a `VectorVar3` point, one forward-mode
//! autodiff reprojection residual per observation, unit noise. factrs has no Schur complement:
//! its LM solves the full normal equations with faer's sparse Cholesky, on one thread (its
//! graph linearizes factors sequentially).

use crate::bal::{Bal, Loss};
use factrs::containers::{FactorBuilder, Graph, Values};
use factrs::linalg::{Const, ForwardProp, Numeric, VectorX};
use factrs::optimizers::{LevenMarquardt, OptError};
use factrs::robust::Huber;
use factrs::traits::Optimizer;
use factrs::variables::{VectorVar, VectorVar3};

/// A BAL camera block for factrs.
type VectorVar9 = VectorVar<9>;
factrs::assign_symbols!(C: VectorVar9; P: VectorVar3);

/// What one factrs run reports.
pub struct FactrsRun {
    /// Reference cost (`Bal::cost`) of factrs's final parameters.
    pub final_cost_reference: f64,
    /// factrs's own final error (½Σρ with its kernels).
    pub final_cost_own: f64,
    /// factrs's own initial error.
    pub initial_cost_own: f64,
    /// Why factrs stopped.
    pub status: String,
    /// Wall time of building the problem and solving it, seconds.
    pub wall_s: f64,
}

/// Reprojection residual of one observation (px), BAL model.
#[derive(Clone, Debug)]
struct Reprojection {
    pixel: [f64; 2],
}

#[factrs::mark]
impl factrs::residuals::Residual2 for Reprojection {
    type DimIn = Const<12>;
    type DimOut = Const<2>;
    type V1 = VectorVar9;
    type V2 = VectorVar3;
    type Differ = ForwardProp<Const<12>>;

    fn residual2<T: Numeric>(&self, cam: VectorVar<9, T>, point: VectorVar3<T>) -> VectorX<T> {
        let (c, x) = (cam.0, point.0);
        let w = [c[0], c[1], c[2]];
        let theta2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
        let cross = |a: [T; 3], b: [T; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let p = [x[0], x[1], x[2]];
        let r: [T; 3] = if theta2 > T::from(1e-20) {
            let theta = theta2.sqrt();
            let (s, co) = (theta.sin(), theta.cos());
            let k = [w[0] / theta, w[1] / theta, w[2] / theta];
            let kxp = cross(k, p);
            let kdp = k[0] * p[0] + k[1] * p[1] + k[2] * p[2];
            std::array::from_fn(|i| p[i] * co + kxp[i] * s + k[i] * kdp * (T::from(1.0) - co))
        } else {
            let wxp = cross(w, p);
            std::array::from_fn(|i| p[i] + wxp[i])
        };
        let pc: [T; 3] = std::array::from_fn(|i| r[i] + c[3 + i]);
        let (u, v) = (-pc[0] / pc[2], -pc[1] / pc[2]);
        let r2 = u * u + v * v;
        let scale = c[6] * (T::from(1.0) + c[7] * r2 + c[8] * r2 * r2);
        VectorX::from_vec(vec![scale * u - T::from(self.pixel[0]), scale * v - T::from(self.pixel[1])])
    }
}

/// Solves `bal` with factrs's LM (`iterations` steps at most, relative error tolerance 1e-6
/// as Ceres's function tolerance).
pub fn solve(bal: &Bal, loss: Loss, iterations: usize) -> Result<FactrsRun, String> {
    let start = std::time::Instant::now();
    let mut values = Values::new();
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
        values.insert(C(i as u32), VectorVar9::from(factrs::linalg::Vector::<9>::from_column_slice(&v)));
    }
    for (j, p) in bal.points.iter().enumerate() {
        values.insert(P(j as u32), VectorVar3::new(p.x, p.y, p.z));
    }
    let mut graph = Graph::new();
    for o in &bal.observations {
        let builder =
            FactorBuilder::new2(Reprojection { pixel: o.pixel }, C(o.camera as u32), P(o.point as u32));
        let factor = match loss {
            Loss::None => builder.build(),
            Loss::Huber(d) => builder.robust(Huber::new(d)).build(),
        };
        graph.add_factor(factor);
    }
    let initial_cost_own = graph.error(&values);
    let mut params = <LevenMarquardt as Optimizer>::Params::default();
    params.base.max_iterations = iterations;
    params.base.error_tol_relative = 1e-6;
    params.base.error_tol_absolute = 0.0;
    params.base.error_tol = 0.0;
    let mut optimizer = LevenMarquardt::new(params, graph.clone());
    let (result, status) = match optimizer.optimize(values) {
        Ok(v) => (v, "converged".to_string()),
        Err(OptError::MaxIterations(v)) => (v, "max_iterations".to_string()),
        Err(e) => return Err(format!("factrs optimize failed: {e:?}")),
    };
    let wall_s = start.elapsed().as_secs_f64();
    let mut solved = bal.clone();
    for (i, cam) in solved.cameras.iter_mut().enumerate() {
        let v: &VectorVar9 = result.get(C(i as u32)).ok_or(format!("factrs lost camera {i}"))?;
        let v = &v.0;
        cam.angle_axis = nalgebra::Vector3::new(v[0], v[1], v[2]);
        cam.translation = nalgebra::Vector3::new(v[3], v[4], v[5]);
        (cam.focal, cam.k1, cam.k2) = (v[6], v[7], v[8]);
    }
    for (j, p) in solved.points.iter_mut().enumerate() {
        let v: &VectorVar3 = result.get(P(j as u32)).ok_or(format!("factrs lost point {j}"))?;
        *p = nalgebra::Vector3::new(v.0[0], v.0[1], v.0[2]);
    }
    Ok(FactrsRun {
        final_cost_reference: solved.cost(loss),
        final_cost_own: graph.error(&result),
        initial_cost_own,
        status,
        wall_s,
    })
}
