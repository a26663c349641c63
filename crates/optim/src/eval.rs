//! Parallel evaluation of residuals, robust-corrected Jacobians and costs.

use crate::loss::Corrector;
use crate::problem::Problem;
use crate::residuals::{MAX_BLOCKS_PER_RESIDUAL, MAX_RESIDUAL_DIM};
use crate::structure::{Structure, Var, RESIDUAL_CHUNK};
use rayon::prelude::*;

/// ½ρ(‖r‖²) of residual `r` at `values`, or `None` if it is undefined or not finite.
fn residual_cost(problem: &Problem, r: usize, values: &[f64]) -> Option<f64> {
    let rb = &problem.residuals[r];
    let (params, n) = problem.params(r, values);
    let mut buf = [0.0; MAX_RESIDUAL_DIM];
    let m = rb.residual.dim();
    if !rb.residual.evaluate(&params[..n], &mut buf[..m], None) {
        return None;
    }
    let s: f64 = buf[..m].iter().map(|v| v * v).sum();
    let c = 0.5 * rb.loss.evaluate(s)[0];
    c.is_finite().then_some(c)
}

/// Total cost ½ Σ ρ(‖r‖²) at `values` (deterministic chunked sum), `None` if any residual fails.
pub(crate) fn cost(problem: &Problem, values: &[f64]) -> Option<f64> {
    let n = problem.residuals.len();
    let chunks: Vec<Option<f64>> = (0..n.div_ceil(RESIDUAL_CHUNK))
        .into_par_iter()
        .map(|c| {
            (c * RESIDUAL_CHUNK..((c + 1) * RESIDUAL_CHUNK).min(n))
                .map(|r| residual_cost(problem, r, values))
                .sum()
        })
        .collect();
    chunks.into_iter().sum()
}

/// Evaluates every residual and its Jacobians at `values`, applies the robust correction and
/// zeroes the columns of constant components. Returns the cost, or `Err(r)` with the first
/// residual that is undefined or not finite.
pub(crate) fn linearize(
    problem: &Problem,
    st: &Structure,
    values: &[f64],
    res: &mut [f64],
    jac: &mut [f64],
) -> Result<f64, usize> {
    let n = problem.residuals.len();
    let mut work = Vec::with_capacity(n.div_ceil(RESIDUAL_CHUNK));
    let (mut res_rest, mut jac_rest) = (res, jac);
    for c in 0..n.div_ceil(RESIDUAL_CHUNK) {
        let (r0, r1) = (c * RESIDUAL_CHUNK, ((c + 1) * RESIDUAL_CHUNK).min(n));
        let (a, b) = std::mem::take(&mut res_rest).split_at_mut(st.res_offset[r1] - st.res_offset[r0]);
        let (ja, jb) = std::mem::take(&mut jac_rest).split_at_mut(st.jac_offset[r1] - st.jac_offset[r0]);
        work.push((r0, r1, a, ja));
        res_rest = b;
        jac_rest = jb;
    }
    let chunks: Vec<Result<f64, usize>> = work
        .into_par_iter()
        .map(|(r0, r1, res, jac)| {
            let mut total = 0.0;
            for r in r0..r1 {
                let ro = st.res_offset[r] - st.res_offset[r0];
                let jo = st.jac_offset[r] - st.jac_offset[r0];
                let m = st.res_offset[r + 1] - st.res_offset[r];
                let rv = &mut res[ro..ro + m];
                let jv = &mut jac[jo..jo + st.jac_offset[r + 1] - st.jac_offset[r]];
                total += linearize_one(problem, st, r, values, rv, jv).ok_or(r)?;
            }
            Ok(total)
        })
        .collect();
    chunks.into_iter().sum()
}

fn linearize_one(
    problem: &Problem,
    st: &Structure,
    r: usize,
    values: &[f64],
    res: &mut [f64],
    jac: &mut [f64],
) -> Option<f64> {
    let rb = &problem.residuals[r];
    let (params, n) = problem.params(r, values);
    let m = res.len();
    let mut slices: [&mut [f64]; MAX_BLOCKS_PER_RESIDUAL] = Default::default();
    let mut rest = jac;
    for (slot, &b) in rb.blocks.iter().enumerate() {
        let (a, tail) = std::mem::take(&mut rest).split_at_mut(m * problem.blocks[b].size);
        slices[slot] = a;
        rest = tail;
    }
    if !rb.residual.evaluate(&params[..n], res, Some(&mut slices[..n])) {
        return None;
    }
    let s: f64 = res.iter().map(|v| v * v).sum();
    let rho = rb.loss.evaluate(s);
    let corrector = Corrector::new(s, rho);
    for (slot, &b) in rb.blocks.iter().enumerate() {
        let block = &problem.blocks[b];
        if st.var[b] == Var::Constant {
            continue;
        }
        let j = &mut *slices[slot];
        corrector.jacobian(res, j, block.size);
        for (c, _) in block.fixed.iter().enumerate().filter(|(_, f)| **f) {
            (0..m).for_each(|i| j[i * block.size + c] = 0.0);
        }
        if !j.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    corrector.residual(res);
    let c = 0.5 * rho[0];
    (c.is_finite() && res.iter().all(|v| v.is_finite())).then_some(c)
}

/// ‖J δ‖² for the step δ = (camera part, point part), summed deterministically.
pub(crate) fn model_norm(problem: &Problem, st: &Structure, jac: &[f64], dc: &[f64], dp: &[f64]) -> f64 {
    let n = problem.residuals.len();
    let chunks: Vec<f64> = (0..n.div_ceil(RESIDUAL_CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut total = 0.0;
            for r in c * RESIDUAL_CHUNK..((c + 1) * RESIDUAL_CHUNK).min(n) {
                let rb = &problem.residuals[r];
                let m = rb.residual.dim();
                let mut jd = [0.0; MAX_RESIDUAL_DIM];
                let mut off = st.jac_offset[r];
                for &b in &rb.blocks {
                    let size = problem.blocks[b].size;
                    let delta = match st.var[b] {
                        Var::Camera(k) => &dc[st.cam_offset[k]..st.cam_offset[k] + size],
                        Var::Point(k) => &dp[st.point_offset[k]..st.point_offset[k] + size],
                        Var::Constant => {
                            off += m * size;
                            continue;
                        }
                    };
                    for (i, v) in jd[..m].iter_mut().enumerate() {
                        let row = &jac[off + i * size..off + (i + 1) * size];
                        *v += row.iter().zip(delta).map(|(a, b)| a * b).sum::<f64>();
                    }
                    off += m * size;
                }
                total += jd[..m].iter().map(|v| v * v).sum::<f64>();
            }
            total
        })
        .collect();
    chunks.into_iter().sum()
}
