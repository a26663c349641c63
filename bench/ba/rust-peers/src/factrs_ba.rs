//! The BAL problem expressed in factrs: a `VectorVar<9>` camera (angle-axis, translation, f,
//! k1, k2: the Ceres BAL layout, additive updates) and a `VectorVar3` point, one forward-mode
//! autodiff [`reprojection`] residual per observation, unit noise. factrs has no Schur
//! complement: its LM solves the full normal equations with faer's sparse Cholesky, on one
//! thread (its graph linearizes factors sequentially).

use crate::bal::{reprojection, Bal, Loss};
use factrs::assign_symbols;
use factrs::containers::{FactorBuilder, Graph, Values};
use factrs::linalg::{Const, ForwardProp, Numeric, Vector, VectorX};
use factrs::optimizers::{LevenMarquardt, LevenParams};
use factrs::robust::Huber;
use factrs::traits::Optimizer;
use factrs::variables::{VectorVar, VectorVar3};

/// A BAL camera block for factrs.
type VectorVar9 = VectorVar<9>;
assign_symbols!(C: VectorVar9; P: VectorVar3);

/// What one factrs run reports.
pub struct FactrsRun {
    /// factrs's own initial error (½Σρ with its kernels).
    pub initial_cost_own: f64,
    /// factrs's own final error.
    pub final_cost_own: f64,
    /// Reference cost (`Bal::cost`) of factrs's final parameters.
    pub final_cost_reference: f64,
    /// LM steps taken.
    pub iterations: usize,
    /// Why the run stopped.
    pub status: String,
    /// Wall time of building the problem and solving it, seconds.
    pub wall_s: f64,
}

/// Reprojection residual of one observation at `pixel` (px, BAL centred coordinates).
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
        let [rx, ry] = reprojection(cam.0.as_slice(), point.0.as_slice(), self.pixel);
        VectorX::from_column_slice(&[rx, ry])
    }
}

/// factrs's LM run one `step` at a time (at most `iterations`), stopping when an accepted step
/// lowers the error by ≤ 1e-6 relative (Ceres's function tolerance). factrs's own `optimize`
/// discards the values when a step fails (no decrease before its damping limit); here such a
/// failure ends the run with the last accepted values, as Ceres does. Returns the values, the
/// steps taken and why it stopped.
fn run_lm(lm: &mut LevenMarquardt, mut values: Values, iterations: usize) -> (Values, usize, String) {
    lm.init(&values);
    let mut error = lm.error(&values);
    for i in 1..=iterations {
        values = match lm.step(values.clone(), i) {
            Ok((next, _)) => next,
            Err(e) => return (values, i - 1, format!("{e:?}")),
        };
        let (previous, decrease) = (error, error - lm.error(&values));
        error = previous - decrease;
        if (0.0..=1e-6 * previous).contains(&decrease) {
            return (values, i, "function_tolerance".to_string());
        }
    }
    (values, iterations, "max_iterations".to_string())
}

/// Solves `bal` with factrs's LM ([`run_lm`], its default damping schedule and limits).
pub fn solve(bal: &Bal, loss: Loss, iterations: usize) -> Result<FactrsRun, String> {
    let start = std::time::Instant::now();
    let mut values = Values::new();
    for (i, c) in bal.cameras.iter().enumerate() {
        values.insert(C(i as u32), VectorVar9::from(Vector::<9>::from_column_slice(&c.block())));
    }
    for (j, p) in bal.points.iter().enumerate() {
        values.insert(P(j as u32), VectorVar3::new(p.x, p.y, p.z));
    }
    let mut graph = Graph::with_capacity(bal.observations.len());
    for o in &bal.observations {
        let builder =
            FactorBuilder::new2(Reprojection { pixel: o.pixel }, C(o.camera as u32), P(o.point as u32));
        graph.add_factor(match loss {
            Loss::None => builder.build(),
            Loss::Huber(d) => builder.robust(Huber::new(d)).build(),
        });
    }
    let initial_cost_own = graph.error(&values);
    let mut lm = LevenMarquardt::new(LevenParams::default(), graph);
    let (result, steps, status) = run_lm(&mut lm, values, iterations);
    let wall_s = start.elapsed().as_secs_f64();
    let mut solved = bal.clone();
    for (i, cam) in solved.cameras.iter_mut().enumerate() {
        let v: &VectorVar9 = result.get(C(i as u32)).ok_or(format!("factrs lost camera {i}"))?;
        cam.set_block(v.0.as_slice());
    }
    for (j, p) in solved.points.iter_mut().enumerate() {
        let v: &VectorVar3 = result.get(P(j as u32)).ok_or(format!("factrs lost point {j}"))?;
        *p = nalgebra::Vector3::from_column_slice(v.0.as_slice());
    }
    Ok(FactrsRun {
        initial_cost_own,
        final_cost_own: lm.graph().error(&result),
        final_cost_reference: solved.cost(loss),
        iterations: steps,
        status,
        wall_s,
    })
}
