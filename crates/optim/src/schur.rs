//! Normal equations JᵀJ δ = −Jᵀr in block form and their Schur complement on the points:
//! S = U − W V⁻¹ Wᵀ over the cameras, assembled in parallel row by row (no locks).

use crate::structure::{Structure, Var, POINT_CHUNK};
use rayon::prelude::*;

/// Block pieces of JᵀJ and Jᵀr at one linearisation point.
#[derive(Debug, Default)]
pub(crate) struct Normal {
    /// Point blocks Vₚ = Σ Eᵀ E, row-major, at `Structure::v_offset`.
    pub v: Vec<f64>,
    /// Link blocks W = Σ Fᵀ E (camera × point), at `Structure::w_offset`.
    pub w: Vec<f64>,
    /// Camera blocks U = Σ Fᵀ F on the pattern of S, at `Structure::s_val`.
    pub u: Vec<f64>,
    /// Gradient Jᵀr, camera part.
    pub gc: Vec<f64>,
    /// Gradient Jᵀr, point part.
    pub gp: Vec<f64>,
}

/// The damped Schur system and what back-substitution needs.
#[derive(Debug, Default)]
pub(crate) struct Reduced {
    /// S on its block pattern.
    pub s: Vec<f64>,
    /// Right-hand side −g_c + W V⁻¹ g_p.
    pub rhs: Vec<f64>,
    /// Y = V⁻¹ Wᵀ per link (point × camera).
    pub y: Vec<f64>,
    /// z = V⁻¹ g_p.
    pub z: Vec<f64>,
}

/// Splits `buf` into consecutive pieces ending at the increasing absolute `ends`.
pub(crate) fn split_at_ends(
    mut buf: &mut [f64],
    start: usize,
    ends: impl Iterator<Item = usize>,
) -> Vec<&mut [f64]> {
    let mut at = start;
    ends.map(|end| {
        let (a, b) = std::mem::take(&mut buf).split_at_mut(end - at);
        buf = b;
        at = end;
        a
    })
    .collect()
}

fn point_chunks(st: &Structure) -> Vec<(usize, usize)> {
    let np = st.num_points();
    (0..np.div_ceil(POINT_CHUNK)).map(|c| (c * POINT_CHUNK, ((c + 1) * POINT_CHUNK).min(np))).collect()
}

/// out (k×n) += aᵀ b for a (r×k) and b (r×n), row-major, trip counts fixed at compile time.
#[inline(always)]
fn add_atb_fixed<const R: usize, const K: usize, const N: usize>(a: &[f64], b: &[f64], out: &mut [f64]) {
    let (a, b, out) = (&a[..R * K], &b[..R * N], &mut out[..K * N]);
    for row in 0..R {
        for i in 0..K {
            let ai = a[row * K + i];
            for j in 0..N {
                out[i * N + j] += ai * b[row * N + j];
            }
        }
    }
}

/// out (k×n) += aᵀ b for a (r×k) and b (r×n), row-major; common shapes use fixed-size code.
fn add_atb(a: &[f64], b: &[f64], r: usize, k: usize, n: usize, out: &mut [f64]) {
    match (r, k, n) {
        (2, 9, 9) => add_atb_fixed::<2, 9, 9>(a, b, out),
        (2, 9, 3) => add_atb_fixed::<2, 9, 3>(a, b, out),
        (2, 9, 1) => add_atb_fixed::<2, 9, 1>(a, b, out),
        (2, 3, 3) => add_atb_fixed::<2, 3, 3>(a, b, out),
        (2, 3, 1) => add_atb_fixed::<2, 3, 1>(a, b, out),
        (2, 6, 6) => add_atb_fixed::<2, 6, 6>(a, b, out),
        (2, 6, 3) => add_atb_fixed::<2, 6, 3>(a, b, out),
        (2, 6, 1) => add_atb_fixed::<2, 6, 1>(a, b, out),
        _ => {
            for row in 0..r {
                let br = &b[row * n..(row + 1) * n];
                for (i, &ai) in a[row * k..(row + 1) * k].iter().enumerate() {
                    out[i * n..(i + 1) * n].iter_mut().zip(br).for_each(|(o, &bj)| *o += ai * bj);
                }
            }
        }
    }
}

impl Normal {
    /// Assembles V, W, U and the gradient from the corrected Jacobian `jac` and residuals `res`.
    pub(crate) fn build(&mut self, st: &Structure, jac: &[f64], res: &[f64]) {
        let nc = st.num_cameras();
        let zeroed = |v: &mut Vec<f64>, n: usize| {
            v.clear();
            v.resize(n, 0.0);
        };
        zeroed(&mut self.v, *st.v_offset.last().unwrap_or(&0));
        zeroed(&mut self.w, *st.w_offset.last().unwrap_or(&0));
        zeroed(&mut self.u, *st.s_val.last().unwrap_or(&0));
        zeroed(&mut self.gc, st.reduced_dim());
        zeroed(&mut self.gp, st.point_dim());
        let chunks = point_chunks(st);
        let vs = split_at_ends(&mut self.v, 0, chunks.iter().map(|c| st.v_offset[c.1]));
        let ws = split_at_ends(&mut self.w, 0, chunks.iter().map(|c| st.w_offset[st.link_start[c.1]]));
        let gs = split_at_ends(&mut self.gp, 0, chunks.iter().map(|c| st.point_offset[c.1]));
        chunks.par_iter().zip(vs).zip(ws).zip(gs).for_each(|(((&(p0, p1), v), w), g)| {
            let (v0, w0, g0) = (st.v_offset[p0], st.w_offset[st.link_start[p0]], st.point_offset[p0]);
            for p in p0..p1 {
                let n = st.point_offset[p + 1] - st.point_offset[p];
                let vp = &mut v[st.v_offset[p] - v0..st.v_offset[p + 1] - v0];
                let gpp = &mut g[st.point_offset[p] - g0..st.point_offset[p + 1] - g0];
                let links = &st.link_cam[st.link_start[p]..st.link_start[p + 1]];
                for &r in &st.point_res[st.point_res_start[p]..st.point_res_start[p + 1]] {
                    let m = st.res_offset[r + 1] - st.res_offset[r];
                    let slots = st.slots(r);
                    let Some(e_slot) = slots.iter().find(|s| matches!(s.var, Var::Point(_))) else {
                        continue;
                    };
                    let e = &jac[e_slot.jac..e_slot.jac + m * n];
                    let rr = &res[st.res_offset[r]..st.res_offset[r + 1]];
                    add_atb(e, e, m, n, n, vp);
                    add_atb(e, rr, m, n, 1, gpp);
                    for slot in slots {
                        if let Var::Camera(c) = slot.var {
                            let l = st.link_start[p]
                                + links.iter().position(|&x| x == c).unwrap_or_else(|| unreachable!());
                            let wl = &mut w[st.w_offset[l] - w0..st.w_offset[l + 1] - w0];
                            add_atb(&jac[slot.jac..slot.jac + m * slot.size], e, m, slot.size, n, wl);
                        }
                    }
                }
            }
        });
        let us = split_at_ends(&mut self.u, 0, (0..nc).map(|c| st.s_val[st.s_row_start[c + 1]]));
        let gcs = split_at_ends(&mut self.gc, 0, (0..nc).map(|c| st.cam_offset[c + 1]));
        us.into_par_iter().zip(gcs).enumerate().for_each(|(c, (u, g))| {
            let u0 = st.s_val[st.s_row_start[c]];
            let diag = st.s_block(c, c);
            for &(r, slot) in &st.cam_res[st.cam_res_start[c]..st.cam_res_start[c + 1]] {
                let m = st.res_offset[r + 1] - st.res_offset[r];
                let slots = st.slots(r);
                let fs = slots[slot].size;
                let f = &jac[slots[slot].jac..slots[slot].jac + m * fs];
                add_atb(f, &res[st.res_offset[r]..st.res_offset[r + 1]], m, fs, 1, g);
                for other in slots {
                    if let Var::Camera(c2) = other.var {
                        if c2 >= c {
                            let k = if c2 == c { diag } else { st.s_block(c, c2) };
                            let gj = &jac[other.jac..other.jac + m * other.size];
                            add_atb(f, gj, m, fs, other.size, &mut u[st.s_val[k] - u0..st.s_val[k + 1] - u0]);
                        }
                    }
                }
            }
        });
    }

    /// Diagonal of JᵀJ: (camera part, point part).
    pub(crate) fn diagonal(&self, st: &Structure) -> (Vec<f64>, Vec<f64>) {
        let mut dc = vec![0.0; st.reduced_dim()];
        for c in 0..st.num_cameras() {
            let k = st.s_block(c, c);
            let n = st.cam_offset[c + 1] - st.cam_offset[c];
            for i in 0..n {
                dc[st.cam_offset[c] + i] = self.u[st.s_val[k] + i * n + i];
            }
        }
        let mut dp = vec![0.0; st.point_dim()];
        for p in 0..st.num_points() {
            let n = st.point_offset[p + 1] - st.point_offset[p];
            for i in 0..n {
                dp[st.point_offset[p] + i] = self.v[st.v_offset[p] + i * n + i];
            }
        }
        (dc, dp)
    }
}

/// In-place Cholesky of a small SPD matrix (row-major n×n, lower factor); false if not PD.
pub(crate) fn small_cholesky(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    true
}

/// Solves L Lᵀ x = b in place with the factor from [`small_cholesky`].
pub(crate) fn small_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// y (n×c) = V⁻¹ (n×n) · Wᵀ for W (c×n), row-major.
#[inline]
fn vinv_wt(vinv: &[f64], w: &[f64], y: &mut [f64], n: usize, c: usize) {
    if n == 3 && c == 9 {
        let (vinv, w, y) = (&vinv[..9], &w[..27], &mut y[..27]);
        for i in 0..3 {
            for j in 0..9 {
                y[i * 9 + j] =
                    vinv[i * 3] * w[j * 3] + vinv[i * 3 + 1] * w[j * 3 + 1] + vinv[i * 3 + 2] * w[j * 3 + 2];
            }
        }
        return;
    }
    for i in 0..n {
        for j in 0..c {
            y[i * c + j] = (0..n).map(|k| vinv[i * n + k] * w[j * n + k]).sum();
        }
    }
}

/// out −= a (r×n) · b (n×c), all row-major, with the trip counts fixed at compile time so the
/// loops unroll and vectorise.
#[inline(always)]
fn sub_product_fixed<const R: usize, const N: usize, const C: usize>(a: &[f64], b: &[f64], out: &mut [f64]) {
    let (a, b, out) = (&a[..R * N], &b[..N * C], &mut out[..R * C]);
    for i in 0..R {
        let row = &mut out[i * C..(i + 1) * C];
        for k in 0..N {
            let aik = a[i * N + k];
            let br = &b[k * C..(k + 1) * C];
            for j in 0..C {
                row[j] -= aik * br[j];
            }
        }
    }
}

/// out −= a (r×n) · b (n×c), dispatching the common bundle-adjustment shapes to fixed-size code.
fn sub_product(a: &[f64], b: &[f64], out: &mut [f64], r: usize, n: usize, c: usize) {
    match (r, n, c) {
        (9, 3, 9) => sub_product_fixed::<9, 3, 9>(a, b, out),
        (6, 3, 6) => sub_product_fixed::<6, 3, 6>(a, b, out),
        (6, 3, 9) => sub_product_fixed::<6, 3, 9>(a, b, out),
        (9, 3, 6) => sub_product_fixed::<9, 3, 6>(a, b, out),
        _ => {
            for i in 0..r {
                let row = &mut out[i * c..(i + 1) * c];
                for k in 0..n {
                    let aik = a[i * n + k];
                    row.iter_mut().zip(&b[k * c..(k + 1) * c]).for_each(|(o, &bj)| *o -= aik * bj);
                }
            }
        }
    }
}

impl Reduced {
    /// Forms the damped Schur complement with diagonal damping `dc` (cameras) and `dp`
    /// (points). Errors with the index of a point whose damped block is not positive definite.
    pub(crate) fn eliminate(
        &mut self,
        st: &Structure,
        normal: &Normal,
        dc: &[f64],
        dp: &[f64],
    ) -> Result<(), usize> {
        let nc = st.num_cameras();
        let ny = *st.w_offset.last().unwrap_or(&0);
        // Every entry of y and z is overwritten below: resize without clearing.
        self.y.resize(ny, 0.0);
        self.z.resize(st.point_dim(), 0.0);
        let chunks = point_chunks(st);
        let ys = split_at_ends(&mut self.y, 0, chunks.iter().map(|c| st.w_offset[st.link_start[c.1]]));
        let zs = split_at_ends(&mut self.z, 0, chunks.iter().map(|c| st.point_offset[c.1]));
        const M: usize = crate::problem::MAX_POINT_SIZE;
        let bad: Vec<Option<usize>> = chunks
            .par_iter()
            .zip(ys)
            .zip(zs)
            .map(|((&(p0, p1), y), z)| {
                let (y0, z0) = (st.w_offset[st.link_start[p0]], st.point_offset[p0]);
                let (mut vl, mut vinv) = ([0.0; M * M], [0.0; M * M]);
                for p in p0..p1 {
                    let n = st.point_offset[p + 1] - st.point_offset[p];
                    let vl = &mut vl[..n * n];
                    vl.copy_from_slice(&normal.v[st.v_offset[p]..st.v_offset[p + 1]]);
                    for i in 0..n {
                        vl[i * n + i] += dp[st.point_offset[p] + i];
                    }
                    if !small_cholesky(vl, n) {
                        return Some(p);
                    }
                    let vinv = &mut vinv[..n * n];
                    for j in 0..n {
                        let mut e = [0.0; M];
                        e[j] = 1.0;
                        small_solve(vl, n, &mut e[..n]);
                        for i in 0..n {
                            vinv[i * n + j] = e[i];
                        }
                    }
                    let zp = &mut z[st.point_offset[p] - z0..st.point_offset[p + 1] - z0];
                    let gp = &normal.gp[st.point_offset[p]..st.point_offset[p + 1]];
                    for i in 0..n {
                        zp[i] = (0..n).map(|k| vinv[i * n + k] * gp[k]).sum();
                    }
                    for l in st.link_start[p]..st.link_start[p + 1] {
                        let w = &normal.w[st.w_offset[l]..st.w_offset[l + 1]];
                        let yl = &mut y[st.w_offset[l] - y0..st.w_offset[l + 1] - y0];
                        vinv_wt(vinv, w, yl, n, w.len() / n);
                    }
                }
                None
            })
            .collect();
        if let Some(p) = bad.into_iter().flatten().next() {
            return Err(p);
        }
        self.s.clear();
        self.s.extend_from_slice(&normal.u);
        self.rhs.clear();
        self.rhs.extend(normal.gc.iter().map(|g| -g));
        let ss = split_at_ends(&mut self.s, 0, (0..nc).map(|c| st.s_val[st.s_row_start[c + 1]]));
        let rs = split_at_ends(&mut self.rhs, 0, (0..nc).map(|c| st.cam_offset[c + 1]));
        let (y, z) = (&self.y, &self.z);
        ss.into_par_iter().zip(rs).enumerate().for_each(|(c, (s, rhs))| {
            let s0 = st.s_val[st.s_row_start[c]];
            let rn = st.cam_offset[c + 1] - st.cam_offset[c];
            let kd = st.s_block(c, c) - st.s_row_start[c];
            let d0 = st.s_val[st.s_row_start[c] + kd] - s0;
            for i in 0..rn {
                s[d0 + i * rn + i] += dc[st.cam_offset[c] + i];
            }
            for e in st.cam_link_start[c]..st.cam_link_start[c + 1] {
                let (p, l) = st.cam_links[e];
                let n = st.point_offset[p + 1] - st.point_offset[p];
                let w = &normal.w[st.w_offset[l]..st.w_offset[l + 1]];
                // rhs += W z
                let zp = &z[st.point_offset[p]..st.point_offset[p + 1]];
                for i in 0..rn {
                    rhs[i] += (0..n).map(|k| w[i * n + k] * zp[k]).sum::<f64>();
                }
                for &(l2, k) in &st.pairs[st.pair_start[e]..st.pair_start[e + 1]] {
                    let yl = &y[st.w_offset[l2]..st.w_offset[l2 + 1]];
                    let cn = yl.len() / n;
                    let blk = &mut s[st.s_val[k] - s0..st.s_val[k + 1] - s0];
                    sub_product(w, yl, blk, rn, n, cn);
                }
            }
        });
        Ok(())
    }

    /// Back-substitutes the point step δp = −z − Σ Y δc from the camera step `dc`.
    pub(crate) fn back_substitute(&self, st: &Structure, dc: &[f64], dp: &mut [f64]) {
        let chunks = point_chunks(st);
        let ds = split_at_ends(dp, 0, chunks.iter().map(|c| st.point_offset[c.1]));
        chunks.par_iter().zip(ds).for_each(|(&(p0, p1), d)| {
            let d0 = st.point_offset[p0];
            for p in p0..p1 {
                let n = st.point_offset[p + 1] - st.point_offset[p];
                let out = &mut d[st.point_offset[p] - d0..st.point_offset[p + 1] - d0];
                for i in 0..n {
                    out[i] = -self.z[st.point_offset[p] + i];
                }
                for l in st.link_start[p]..st.link_start[p + 1] {
                    let c = st.link_cam[l];
                    let cn = st.cam_offset[c + 1] - st.cam_offset[c];
                    let yl = &self.y[st.w_offset[l]..st.w_offset[l + 1]];
                    let x = &dc[st.cam_offset[c]..st.cam_offset[c + 1]];
                    for i in 0..n {
                        out[i] -= (0..cn).map(|j| yl[i * cn + j] * x[j]).sum::<f64>();
                    }
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::residuals::{BalReprojection, Prior};
    use crate::structure::Structure;
    use crate::{eval, Loss, Problem};

    /// The assembled gradient Jᵀr (after the robust correction, with a constant component
    /// and a constant block) equals central differences of the total cost ½Σρ(‖r‖²).
    #[test]
    fn gradient_matches_finite_differences_of_cost() {
        let mut p = Problem::new();
        let c0 = p.add_camera_block(&[0.01, -0.02, 0.03, 0.1, -0.1, -5.0, 500.0, -0.05, 0.01]).unwrap();
        let c1 = p.add_camera_block(&[0.2, 0.1, -0.05, -0.4, 0.2, -6.0, 520.0, 0.02, 0.0]).unwrap();
        let pts: Vec<_> = [[0.3, 0.2, 0.5], [-0.4, 0.1, -0.2], [0.1, -0.3, 0.3]]
            .iter()
            .map(|x| p.add_point_block(x).unwrap())
            .collect();
        let obs = [[30.0, 25.0], [-40.0, 9.0], [10.0, -30.0], [-20.0, 40.0], [5.0, 5.0], [60.0, -2.0]];
        for (k, o) in obs.iter().enumerate() {
            let cam = if k % 2 == 0 { c0 } else { c1 };
            p.add_residual(BalReprojection::new(*o).unwrap(), &[cam, pts[k / 2]], Loss::Cauchy(3.0)).unwrap();
        }
        p.add_residual(Prior::new(&[0.0, 0.0, 0.0], &[0.5, 0.5, 0.5]).unwrap(), &[pts[0]], Loss::Huber(0.1))
            .unwrap();
        p.set_constant_components(c1, &[6]).unwrap();
        p.set_constant(pts[2], true).unwrap();
        let st = Structure::new(&p).unwrap();
        let mut res = vec![0.0; *st.res_offset.last().unwrap()];
        let mut jac = vec![0.0; *st.jac_offset.last().unwrap()];
        eval::linearize(&p, &st, &p.values, &mut res, &mut jac).unwrap();
        let mut normal = Normal::default();
        normal.build(&st, &jac, &res);
        let blocks = st.cam_block.iter().chain(&st.point_block);
        let grads = normal.gc.iter().chain(&normal.gp);
        let vars: Vec<(usize, usize)> =
            blocks.flat_map(|&b| (0..p.blocks[b].size).map(move |i| (b, i))).collect();
        for ((b, i), g) in vars.iter().zip(grads) {
            let idx = p.blocks[*b].offset + i;
            let h = 1e-6 * p.values[idx].abs().max(1.0);
            let mut plus = p.values.clone();
            plus[idx] += h;
            let mut minus = p.values.clone();
            minus[idx] -= h;
            let fd = (eval::cost(&p, &plus).unwrap() - eval::cost(&p, &minus).unwrap()) / (2.0 * h);
            let fixed = p.blocks[*b].fixed.get(*i).copied().unwrap_or(false);
            let expected = if fixed { 0.0 } else { fd };
            assert!(
                (g - expected).abs() <= 1e-5 * expected.abs().max(1.0),
                "block {b} value {i}: {g} vs {expected}"
            );
        }
    }
}
