//! Covariance of selected parameter blocks at the current estimate, (JᵀJ)⁻¹ evaluated through
//! the Schur complement: with H = [U W; Wᵀ V] and S = U − W V⁻¹ Wᵀ,
//! Cov(c) = S⁻¹, Cov(c, p) = −S⁻¹ W V⁻¹, Cov(p, q) = δₚq V⁻¹ + V⁻¹ Wᵀ S⁻¹ W V⁻¹.

use crate::eval;
use crate::linear::{Factor, LinearSolveError, LinearSolver, SparsePattern};
use crate::problem::{BlockId, Problem};
use crate::schur::{small_cholesky, small_solve, Normal, Reduced};
use crate::structure::{Structure, Var};
use crate::OptimError;

/// Joint covariance of the requested blocks, in the units of the parameters (assuming unit
/// residual variance; scale by σ² of the measurements). Constant blocks and constant
/// components have zero rows and columns.
#[derive(Debug, Clone)]
pub struct Covariance {
    /// Requested blocks, in order.
    pub blocks: Vec<BlockId>,
    /// Row offset of each block in `matrix` (one extra entry: the dimension).
    pub offsets: Vec<usize>,
    /// Row-major joint covariance (dimension × dimension).
    pub matrix: Vec<f64>,
}

impl Covariance {
    /// Total dimension.
    pub fn dim(&self) -> usize {
        *self.offsets.last().unwrap_or(&0)
    }

    /// The cross-covariance block between requested blocks `a` and `b` (row-major), if both
    /// were requested.
    pub fn block(&self, a: BlockId, b: BlockId) -> Option<Vec<f64>> {
        let ia = self.blocks.iter().position(|x| *x == a)?;
        let ib = self.blocks.iter().position(|x| *x == b)?;
        let (r0, r1, c0, c1) =
            (self.offsets[ia], self.offsets[ia + 1], self.offsets[ib], self.offsets[ib + 1]);
        let n = self.dim();
        Some(
            (r0..r1)
                .flat_map(|i| (c0..c1).map(move |j| (i, j)))
                .map(|(i, j)| self.matrix[i * n + j])
                .collect(),
        )
    }
}

/// Computes the joint covariance of `blocks` at the problem's current values.
///
/// Errors with [`OptimError::LinearSolve`] when the information matrix is singular, e.g. when the
/// gauge (a pose and the scale) is not held fixed.
pub fn covariance(problem: &Problem, blocks: &[BlockId]) -> Result<Covariance, OptimError> {
    for b in blocks {
        problem.values(*b)?;
    }
    let st = Structure::new(problem)?;
    let mut res = vec![0.0; *st.res_offset.last().unwrap_or(&0)];
    let mut jac = vec![0.0; *st.jac_offset.last().unwrap_or(&0)];
    eval::linearize(problem, &st, &problem.values, &mut res, &mut jac)
        .map_err(|residual| OptimError::NonFiniteResidual { residual })?;
    let mut normal = Normal::default();
    normal.build(&st, &jac, &res);
    // Unit diagonal on constant components decouples them; their output is zeroed below.
    let fixed_diag = |blocks: &[usize], offsets: &[usize]| -> Vec<f64> {
        let mut d = vec![0.0; *offsets.last().unwrap_or(&0)];
        for (k, &b) in blocks.iter().enumerate() {
            for (i, f) in problem.blocks[b].fixed.iter().enumerate() {
                if *f {
                    d[offsets[k] + i] = 1.0;
                }
            }
        }
        d
    };
    let dc = fixed_diag(&st.cam_block, &st.cam_offset);
    let dp = fixed_diag(&st.point_block, &st.point_offset);
    let mut reduced = Reduced::default();
    reduced
        .eliminate(&st, &normal, &dc, &dp)
        .map_err(|p| LinearSolveError::UnconstrainedPoint(st.point_block[p]))?;
    let n_red = st.reduced_dim();
    let factor = if n_red == 0 {
        None
    } else if LinearSolver::Auto.resolve(n_red) == LinearSolver::DenseSchur {
        Some(Factor::dense(&st, &reduced.s)?)
    } else {
        let mut pattern = SparsePattern::new(&st)?;
        Some(Factor::sparse(&mut pattern, &reduced.s)?)
    };
    // Columns B (camera space) of every requested variable block, and their solves X = S⁻¹B.
    let mut offsets = vec![0];
    for b in blocks {
        offsets.push(offsets.last().copied().unwrap_or(0) + problem.blocks[b.0].size);
    }
    let dim = *offsets.last().unwrap_or(&0);
    let mut bcols = vec![vec![0.0; n_red]; dim];
    for (k, b) in blocks.iter().enumerate() {
        match st.var[b.0] {
            Var::Camera(c) => {
                for i in 0..problem.blocks[b.0].size {
                    bcols[offsets[k] + i][st.cam_offset[c] + i] = 1.0;
                }
            }
            Var::Point(p) => {
                let n = problem.blocks[b.0].size;
                for l in st.link_start[p]..st.link_start[p + 1] {
                    let c = st.link_cam[l];
                    let cn = st.cam_offset[c + 1] - st.cam_offset[c];
                    for i in 0..n {
                        for j in 0..cn {
                            bcols[offsets[k] + i][st.cam_offset[c] + j] =
                                reduced.y[st.w_offset[l] + i * cn + j];
                        }
                    }
                }
            }
            Var::Constant => {}
        }
    }
    let mut xcols = bcols.clone();
    if let Some(f) = &factor {
        xcols.iter_mut().for_each(|x| f.solve(x));
    }
    let mut matrix = vec![0.0; dim * dim];
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    for (ka, a) in blocks.iter().enumerate() {
        for (kb, b) in blocks.iter().enumerate() {
            let (na, nb) = (problem.blocks[a.0].size, problem.blocks[b.0].size);
            for i in 0..na {
                for j in 0..nb {
                    let (ri, cj) = (offsets[ka] + i, offsets[kb] + j);
                    let v = match (st.var[a.0], st.var[b.0]) {
                        (Var::Camera(c), Var::Camera(_)) => xcols[cj][st.cam_offset[c] + i],
                        (Var::Camera(c), Var::Point(_)) => -xcols[cj][st.cam_offset[c] + i],
                        (Var::Point(_), Var::Camera(c)) => -xcols[ri][st.cam_offset[c] + j],
                        (Var::Point(_), Var::Point(_)) => dot(&bcols[ri], &xcols[cj]),
                        _ => 0.0,
                    };
                    matrix[ri * dim + cj] = v;
                }
            }
            if let (Var::Point(p), true) = (st.var[a.0], a == b) {
                let vinv = point_inverse(&st, &normal, &dp, p)?;
                for i in 0..na {
                    for j in 0..na {
                        matrix[(offsets[ka] + i) * dim + offsets[ka] + j] += vinv[i * na + j];
                    }
                }
            }
        }
    }
    for (k, b) in blocks.iter().enumerate() {
        let blk = &problem.blocks[b.0];
        for i in 0..blk.size {
            if blk.constant || blk.fixed.get(i).copied().unwrap_or(false) {
                let r = offsets[k] + i;
                (0..dim).for_each(|j| {
                    matrix[r * dim + j] = 0.0;
                    matrix[j * dim + r] = 0.0;
                });
            }
        }
    }
    Ok(Covariance { blocks: blocks.to_vec(), offsets, matrix })
}

/// (Vₚ + fixed diagonal)⁻¹ of point `p`, row-major.
fn point_inverse(st: &Structure, normal: &Normal, dp: &[f64], p: usize) -> Result<Vec<f64>, OptimError> {
    let n = st.point_offset[p + 1] - st.point_offset[p];
    let mut v = normal.v[st.v_offset[p]..st.v_offset[p + 1]].to_vec();
    for i in 0..n {
        v[i * n + i] += dp[st.point_offset[p] + i];
    }
    if !small_cholesky(&mut v, n) {
        return Err(LinearSolveError::UnconstrainedPoint(st.point_block[p]).into());
    }
    let mut out = vec![0.0; n * n];
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        small_solve(&v, n, &mut e);
        for i in 0..n {
            out[i * n + j] = e[i];
        }
    }
    Ok(out)
}
