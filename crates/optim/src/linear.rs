//! Solvers for the reduced camera system S δc = rhs: dense Cholesky, sparse supernodal
//! Cholesky (faer) and preconditioned conjugate gradients with a Schur-Jacobi preconditioner.

use crate::schur::{small_cholesky, small_solve};
use crate::structure::Structure;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt as SparseLlt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

/// Which solver handles the reduced camera system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// Dense Cholesky for small systems, sparse Cholesky for medium, PCG for large.
    #[default]
    Auto,
    /// Dense Cholesky of S.
    DenseSchur,
    /// Sparse supernodal Cholesky of S (faer).
    SparseSchur,
    /// Conjugate gradients on S with the block diagonal of S as preconditioner.
    IterativeSchur,
}

/// Reduced dimensions up to which `Auto` uses dense Cholesky.
const DENSE_MAX_DIM: usize = 1200;
/// Reduced dimensions up to which `Auto` uses sparse Cholesky (above: PCG).
const SPARSE_MAX_DIM: usize = 30_000;

impl LinearSolver {
    /// Resolves `Auto` from the reduced dimension.
    pub fn resolve(self, reduced_dim: usize) -> Self {
        match self {
            LinearSolver::Auto if reduced_dim <= DENSE_MAX_DIM => LinearSolver::DenseSchur,
            LinearSolver::Auto if reduced_dim <= SPARSE_MAX_DIM => LinearSolver::SparseSchur,
            LinearSolver::Auto => LinearSolver::IterativeSchur,
            other => other,
        }
    }
}

/// Why the reduced camera system could not be solved.
#[derive(Clone, Copy, Debug, thiserror::Error)]
pub enum LinearSolveError {
    /// The sparse symbolic factorisation failed.
    #[error("symbolic Cholesky: {0:?}")]
    Symbolic(faer::sparse::FaerError),
    /// The small dense system is not positive definite.
    #[error("dense Cholesky of the camera system: not positive definite")]
    SmallDense,
    /// The dense factorisation failed.
    #[error("dense Cholesky of the camera system: {0:?}")]
    Dense(faer::linalg::cholesky::llt::factor::LltError),
    /// The sparse factorisation failed.
    #[error("sparse Cholesky of the camera system: {0:?}")]
    Sparse(faer::sparse::linalg::LltError),
    /// A point block is not constrained by its observations (singular Hessian block).
    #[error("point block {0} is not constrained by its observations")]
    UnconstrainedPoint(usize),
    /// Conjugate gradients met a non-positive curvature in the first iteration.
    #[error("conjugate gradients met a non-positive curvature")]
    NonPositiveCurvature,
    /// A diagonal block of the preconditioner is not positive definite.
    #[error("camera block {0} of the Schur complement is not positive definite")]
    Preconditioner(usize),
}

/// Upper-triangle CSC pattern of S and where each entry comes from in the block storage.
pub(crate) struct SparsePattern {
    symbolic: SymbolicSparseColMat<usize>,
    llt: SymbolicLlt<usize>,
    source: Vec<usize>,
    values: Vec<f64>,
}

impl SparsePattern {
    /// Builds the pattern and its symbolic factorisation (once per solve).
    pub(crate) fn new(st: &Structure) -> Result<Self, LinearSolveError> {
        let n = st.reduced_dim();
        let mut entries: Vec<(usize, usize, usize)> = Vec::new();
        for c in 0..st.num_cameras() {
            let rn = st.cam_offset[c + 1] - st.cam_offset[c];
            for k in st.s_row_start[c]..st.s_row_start[c + 1] {
                let c2 = st.s_col[k];
                let cn = st.cam_offset[c2 + 1] - st.cam_offset[c2];
                for i in 0..rn {
                    for j in 0..cn {
                        let (gi, gj) = (st.cam_offset[c] + i, st.cam_offset[c2] + j);
                        if gi <= gj {
                            entries.push((gj, gi, st.s_val[k] + i * cn + j));
                        }
                    }
                }
            }
        }
        entries.sort_unstable();
        let mut col_ptr = vec![0usize; n + 1];
        for e in &entries {
            col_ptr[e.0 + 1] += 1;
        }
        for j in 0..n {
            col_ptr[j + 1] += col_ptr[j];
        }
        let row_idx: Vec<usize> = entries.iter().map(|e| e.1).collect();
        let source: Vec<usize> = entries.iter().map(|e| e.2).collect();
        let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let llt = SymbolicLlt::try_new(symbolic.as_ref(), Side::Upper).map_err(LinearSolveError::Symbolic)?;
        Ok(Self { values: vec![0.0; source.len()], symbolic, llt, source })
    }
}

/// Dense systems up to this size use the in-crate Cholesky (faer's setup costs more there).
const SMALL_DENSE_DIM: usize = 96;

/// A Cholesky factorisation of S, dense or sparse.
pub(crate) enum Factor {
    /// Row-major lower factor of a small system.
    Small(Vec<f64>),
    Dense(faer::linalg::solvers::Llt<f64>),
    Sparse(SparseLlt<usize, f64>),
}

impl Factor {
    /// Factorises S (block storage `s`) densely.
    pub(crate) fn dense(st: &Structure, s: &[f64]) -> Result<Self, LinearSolveError> {
        let n = st.reduced_dim();
        if n <= SMALL_DENSE_DIM {
            let mut m = vec![0.0; n * n];
            scatter_dense(st, s, |i, j, v| m[i * n + j] = v);
            return if small_cholesky(&mut m, n) {
                Ok(Factor::Small(m))
            } else {
                Err(LinearSolveError::SmallDense)
            };
        }
        let mut m = Mat::<f64>::zeros(n, n);
        scatter_dense(st, s, |i, j, v| m[(i, j)] = v);
        m.llt(Side::Lower).map(Factor::Dense).map_err(LinearSolveError::Dense)
    }

    /// Factorises S (block storage `s`) with the sparse pattern's symbolic factorisation.
    pub(crate) fn sparse(pattern: &mut SparsePattern, s: &[f64]) -> Result<Self, LinearSolveError> {
        for (v, &src) in pattern.values.iter_mut().zip(&pattern.source) {
            *v = s[src];
        }
        let mat = SparseColMatRef::new(pattern.symbolic.as_ref(), &pattern.values);
        SparseLlt::try_new_with_symbolic(pattern.llt.clone(), mat, Side::Upper)
            .map(Factor::Sparse)
            .map_err(LinearSolveError::Sparse)
    }

    /// Solves S x = b in place.
    pub(crate) fn solve(&self, b: &mut [f64]) {
        let n = b.len();
        if let Factor::Small(l) = self {
            small_solve(l, n, b);
            return;
        }
        let mut rhs = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
        match self {
            Factor::Dense(f) => f.solve_in_place(rhs.as_mut()),
            Factor::Sparse(f) => f.solve_in_place(rhs.as_mut()),
            Factor::Small(_) => unreachable!("handled above"),
        }
        for (i, v) in b.iter_mut().enumerate() {
            *v = rhs[(i, 0)];
        }
    }
}

/// Calls `set(i, j, v)` for every entry of the symmetric S (both triangles).
fn scatter_dense(st: &Structure, s: &[f64], mut set: impl FnMut(usize, usize, f64)) {
    for c in 0..st.num_cameras() {
        let rn = st.cam_offset[c + 1] - st.cam_offset[c];
        for k in st.s_row_start[c]..st.s_row_start[c + 1] {
            let c2 = st.s_col[k];
            let cn = st.cam_offset[c2 + 1] - st.cam_offset[c2];
            for i in 0..rn {
                for j in 0..cn {
                    let v = s[st.s_val[k] + i * cn + j];
                    let (gi, gj) = (st.cam_offset[c] + i, st.cam_offset[c2] + j);
                    set(gi, gj, v);
                    set(gj, gi, v);
                }
            }
        }
    }
}

/// Row blocks per parallel work item in the S·x product (fixed for reproducibility).
const ROWS_PER_TASK: usize = 64;

/// y = S x for the symmetric S stored as its upper block pattern.
fn multiply(st: &Structure, s: &[f64], x: &[f64], y: &mut [f64]) {
    use rayon::prelude::*;
    let nc = st.num_cameras();
    let n = st.reduced_dim();
    let parts: Vec<Vec<f64>> = (0..nc.div_ceil(ROWS_PER_TASK))
        .into_par_iter()
        .map(|t| {
            let mut out = vec![0.0; n];
            for c in t * ROWS_PER_TASK..((t + 1) * ROWS_PER_TASK).min(nc) {
                let (r0, rn) = (st.cam_offset[c], st.cam_offset[c + 1] - st.cam_offset[c]);
                for k in st.s_row_start[c]..st.s_row_start[c + 1] {
                    let c2 = st.s_col[k];
                    let (q0, cn) = (st.cam_offset[c2], st.cam_offset[c2 + 1] - st.cam_offset[c2]);
                    let b = &s[st.s_val[k]..st.s_val[k + 1]];
                    for i in 0..rn {
                        let row = &b[i * cn..(i + 1) * cn];
                        out[r0 + i] += row.iter().zip(&x[q0..q0 + cn]).map(|(a, v)| a * v).sum::<f64>();
                        if c2 != c {
                            let xi = x[r0 + i];
                            out[q0..q0 + cn].iter_mut().zip(row).for_each(|(o, a)| *o += a * xi);
                        }
                    }
                }
            }
            out
        })
        .collect();
    y.iter_mut().for_each(|v| *v = 0.0);
    for part in parts {
        y.iter_mut().zip(part).for_each(|(a, b)| *a += b);
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Preconditioned conjugate gradients on S x = b from x = 0 with the Cholesky factors of the
/// diagonal blocks of S as preconditioner. Stops when the quadratic model's relative decrease
/// per iteration falls below `eta` (the Nash–Sofer rule Ceres uses) or after `max_iterations`.
/// Returns the number of iterations.
pub(crate) fn pcg(
    st: &Structure,
    s: &[f64],
    b: &[f64],
    x: &mut [f64],
    eta: f64,
    max_iterations: usize,
) -> Result<usize, LinearSolveError> {
    let n = b.len();
    // Block-diagonal preconditioner factors.
    let mut pre = Vec::with_capacity(st.num_cameras());
    for c in 0..st.num_cameras() {
        let k = st.s_block(c, c);
        let rn = st.cam_offset[c + 1] - st.cam_offset[c];
        let mut blk = s[st.s_val[k]..st.s_val[k + 1]].to_vec();
        if !small_cholesky(&mut blk, rn) {
            return Err(LinearSolveError::Preconditioner(c));
        }
        pre.push(blk);
    }
    let apply_pre = |r: &[f64], z: &mut [f64]| {
        z.copy_from_slice(r);
        for (c, blk) in pre.iter().enumerate() {
            let (o, rn) = (st.cam_offset[c], st.cam_offset[c + 1] - st.cam_offset[c]);
            small_solve(blk, rn, &mut z[o..o + rn]);
        }
    };
    x.iter_mut().for_each(|v| *v = 0.0);
    let mut r = b.to_vec();
    let mut z = vec![0.0; n];
    let mut q = vec![0.0; n];
    apply_pre(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let b_norm = dot(b, b).sqrt();
    if b_norm == 0.0 {
        return Ok(0);
    }
    let mut q_prev = 0.0;
    for it in 1..=max_iterations {
        multiply(st, s, &p, &mut q);
        let pq = dot(&p, &q);
        if pq.is_nan() || pq <= 0.0 {
            return if it == 1 { Err(LinearSolveError::NonPositiveCurvature) } else { Ok(it - 1) };
        }
        let alpha = rz / pq;
        x.iter_mut().zip(&p).for_each(|(xi, pi)| *xi += alpha * pi);
        r.iter_mut().zip(&q).for_each(|(ri, qi)| *ri -= alpha * qi);
        // Q(x) = ½xᵀSx − bᵀx = −½ xᵀ(b + r).
        let q_now = -0.5 * x.iter().zip(b.iter().zip(&r)).map(|(xi, (bi, ri))| xi * (bi + ri)).sum::<f64>();
        if dot(&r, &r).sqrt() <= 1e-12 * b_norm || (it as f64) * (q_now - q_prev) / q_now < eta {
            return Ok(it);
        }
        q_prev = q_now;
        apply_pre(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        p.iter_mut().zip(&z).for_each(|(pi, zi)| *pi = zi + beta * *pi);
    }
    Ok(max_iterations)
}
