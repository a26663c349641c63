//! Normal equations `H·x = g` of a chain: per-keyframe unknowns that couple only with the next
//! keyframe's (a band), plus a few global unknowns coupled with everything (a dense border).
//! Solved by a banded Cholesky and a Schur complement on the globals, in O(n·bw²) instead of the
//! O(n³) of a dense solve.
//!
//! Unknowns are numbered locals first (`0..locals`), then globals (`locals..locals + globals`).

use nalgebra::{DMatrix, DVector};

/// Banded-plus-border symmetric normal equations.
pub(crate) struct NormalEquations {
    locals: usize,
    globals: usize,
    /// Half bandwidth of the local block.
    bw: usize,
    /// `band[i * (bw + 1) + d] = H(i, i − d)`.
    band: Vec<f64>,
    /// `cross[i * globals + j] = H(i, locals + j)`.
    cross: Vec<f64>,
    /// Global block.
    global: DMatrix<f64>,
    rhs: DVector<f64>,
}

/// The solution and the marginal variances of chosen global unknowns.
pub(crate) struct Solution {
    /// All unknowns, locals first.
    pub x: DVector<f64>,
    /// Inverse of the global Schur complement: the globals' covariance (before scaling).
    pub global_covariance: DMatrix<f64>,
}

impl NormalEquations {
    /// Zero equations with `locals` band unknowns of half bandwidth `bw` and `globals` border unknowns.
    pub fn new(locals: usize, bw: usize, globals: usize) -> Self {
        Self {
            locals,
            globals,
            bw,
            band: vec![0.0; locals * (bw + 1)],
            cross: vec![0.0; locals * globals],
            global: DMatrix::zeros(globals, globals),
            rhs: DVector::zeros(locals + globals),
        }
    }

    /// Adds `v` to `H(i, j)`; call for both orders of an off-diagonal pair (the lower one is kept).
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { return };
        match (i < self.locals, j < self.locals) {
            (true, true) => {
                debug_assert!(i - j <= self.bw, "entry ({i}, {j}) outside the band");
                self.band[i * (self.bw + 1) + (i - j)] += v;
            }
            (false, true) => self.cross[j * self.globals + (i - self.locals)] += v,
            (false, false) => {
                let (a, b) = (i - self.locals, j - self.locals);
                self.global[(a, b)] += v;
                if a != b {
                    self.global[(b, a)] += v;
                }
            }
            (true, false) => unreachable!("globals are numbered after locals"),
        }
    }

    /// Adds `v` to `g(i)`.
    pub fn add_rhs(&mut self, i: usize, v: f64) {
        self.rhs[i] += v;
    }

    fn l(&self, i: usize, j: usize) -> f64 {
        self.band[i * (self.bw + 1) + (i - j)]
    }

    /// Solves the system; `None` when it is not positive definite.
    pub fn solve(mut self) -> Option<Solution> {
        let (n, m, bw) = (self.locals, self.globals, self.bw);
        // Banded Cholesky in place: band becomes L.
        for i in 0..n {
            let lo = i.saturating_sub(bw);
            for j in lo..=i {
                let mut sum = self.l(i, j);
                for k in lo.max(j.saturating_sub(bw))..j {
                    sum -= self.l(i, k) * self.l(j, k);
                }
                let value = if i == j {
                    if sum <= 0.0 || !sum.is_finite() {
                        return None;
                    }
                    sum.sqrt()
                } else {
                    sum / self.l(j, j)
                };
                self.band[i * (bw + 1) + (i - j)] = value;
            }
        }
        let forward = |this: &Self, b: &mut [f64]| {
            for i in 0..n {
                let lo = i.saturating_sub(bw);
                let s: f64 = b[lo..i].iter().enumerate().map(|(d, bk)| this.l(i, lo + d) * bk).sum();
                b[i] = (b[i] - s) / this.l(i, i);
            }
        };
        let backward = |this: &Self, y: &mut [f64]| {
            for i in (0..n).rev() {
                let hi = (i + bw + 1).min(n);
                let s: f64 = y[i + 1..hi].iter().enumerate().map(|(d, yk)| this.l(i + 1 + d, i) * yk).sum();
                y[i] = (y[i] - s) / this.l(i, i);
            }
        };
        // Y = L⁻¹·B column by column, z = L⁻¹·g_local.
        let mut y = vec![vec![0.0; n]; m];
        for (c, col) in y.iter_mut().enumerate() {
            for (i, v) in col.iter_mut().enumerate() {
                *v = self.cross[i * m + c];
            }
            forward(&self, col);
        }
        let mut z: Vec<f64> = self.rhs.as_slice()[..n].to_vec();
        forward(&self, &mut z);
        let mut schur = self.global.clone();
        let mut rhs_g = DVector::from_fn(m, |a, _| self.rhs[n + a]);
        for a in 0..m {
            for b in 0..m {
                schur[(a, b)] -= y[a].iter().zip(&y[b]).map(|(p, q)| p * q).sum::<f64>();
            }
            rhs_g[a] -= y[a].iter().zip(&z).map(|(p, q)| p * q).sum::<f64>();
        }
        let chol = schur.cholesky()?;
        let xg = chol.solve(&rhs_g);
        for (i, zi) in z.iter_mut().enumerate() {
            *zi -= (0..m).map(|a| y[a][i] * xg[a]).sum::<f64>();
        }
        backward(&self, &mut z);
        let x = DVector::from_iterator(n + m, z.into_iter().chain(xg.iter().copied()));
        Some(Solution { x, global_covariance: chol.inverse() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_dense_solve() {
        // A random SPD matrix with the band-plus-border pattern.
        let (n, bw, m) = (23, 5, 4);
        let dim = n + m;
        let mut a = DMatrix::<f64>::zeros(dim, dim);
        let mut seed = 1u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as f64 / (1u64 << 31) as f64) - 0.5
        };
        for i in 0..dim {
            for j in 0..=i {
                let inside = i >= n || j >= n || i - j <= bw;
                if inside {
                    let v = rand();
                    a[(i, j)] = v;
                    a[(j, i)] = v;
                }
            }
            a[(i, i)] += 10.0;
        }
        let g = DVector::from_fn(dim, |_, _| rand());
        let mut ne = NormalEquations::new(n, bw, m);
        for i in 0..dim {
            for j in 0..dim {
                if a[(i, j)] != 0.0 {
                    ne.add(i, j, a[(i, j)]);
                }
            }
            ne.add_rhs(i, g[i]);
        }
        let s = ne.solve().unwrap();
        let dense = a.clone().cholesky().unwrap();
        assert!((s.x - dense.solve(&g)).norm() < 1e-10);
        let inv = dense.inverse();
        assert!((s.global_covariance - inv.view((n, n), (m, m))).norm() < 1e-10);
    }

    #[test]
    fn refuses_a_singular_system() {
        let mut ne = NormalEquations::new(3, 1, 1);
        ne.add(0, 0, 1.0);
        assert!(ne.solve().is_none());
    }
}
