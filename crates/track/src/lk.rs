//! Pyramidal Lucas–Kanade point tracking (inverse compositional, translation model).
//!
//! For each point the template is the `window × window` patch of the previous image around the
//! point, sampled bilinearly at its sub-pixel position on every pyramid level; its Scharr
//! gradients and Gauss–Newton Hessian are computed once per level (inverse compositional), and
//! only the patch of the next image is resampled per iteration. Levels run coarsest first; a
//! level stops when the update is shorter than `epsilon` pixels (level 0; coarser levels, which
//! only seed the next, at 0.1 level pixels if that is looser), after `max_iterations`, or when
//! the update oscillates (then the last step is halved). Coordinates are pixels of level 0,
//! pixel centres at integers. A point is lost when its level-0 window does not lie wholly
//! inside both images (border pixels would bias it), when its template has too little texture,
//! or when its search leaves the image.

use markerless_image::{sample_grid, GrayF32Image, Pyramid};
use rayon::prelude::*;

/// Lucas–Kanade parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LkParams {
    /// Window side in pixels (odd, ≥ 3); default 21.
    pub window: usize,
    /// Pyramid levels used (1 = no pyramid); default 4 (OpenCV `maxLevel = 3`).
    pub levels: usize,
    /// Iteration cap per level; default 30.
    pub max_iterations: u32,
    /// Level 0 converges when the update is shorter than this, pixels; coarser levels at the
    /// looser of this and 0.1 level pixels. Default 0.01.
    pub epsilon: f32,
    /// Points whose template's mean minimum structure-tensor eigenvalue per window pixel,
    /// (intensity/pixel)², is below this are lost (texture-less); default 1e-3.
    pub min_eigen: f32,
    /// Points whose final window differs from the template by more than this mean absolute
    /// intensity, after removing the mean difference (so uniform brightness changes pass), are
    /// lost (occlusion, wrong match); default 15 (of 0–255). `f32::INFINITY` disables the check.
    pub max_residual: f32,
}

impl Default for LkParams {
    fn default() -> Self {
        Self { window: 21, levels: 4, max_iterations: 30, epsilon: 0.01, min_eigen: 1e-3, max_residual: 15.0 }
    }
}

/// Lucas–Kanade parameters that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LkParamsError {
    /// The window must be odd and at least 3 pixels.
    #[error("LK window must be odd and >= 3 pixels, got {0}")]
    Window(usize),
    /// At least one level and one iteration are needed.
    #[error("LK needs levels >= 1 and max_iterations >= 1, got {levels} levels, {iterations} iterations")]
    Counts {
        /// Levels given.
        levels: usize,
        /// Iterations given.
        iterations: u32,
    },
    /// `epsilon` and `min_eigen` must be finite and non-negative, `max_residual` non-negative.
    #[error("LK epsilon ({epsilon}) and min_eigen ({min_eigen}) must be finite and >= 0, max_residual ({max_residual}) >= 0")]
    Thresholds {
        /// Convergence threshold given.
        epsilon: f32,
        /// Eigenvalue threshold given.
        min_eigen: f32,
        /// Residual threshold given.
        max_residual: f32,
    },
}

impl LkParams {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), LkParamsError> {
        if self.window < 3 || self.window.is_multiple_of(2) {
            return Err(LkParamsError::Window(self.window));
        }
        if self.levels == 0 || self.max_iterations == 0 {
            return Err(LkParamsError::Counts { levels: self.levels, iterations: self.max_iterations });
        }
        let ok = |v: f32| v.is_finite() && v >= 0.0;
        if !ok(self.epsilon) || !ok(self.min_eigen) || self.max_residual.is_nan() || self.max_residual < 0.0 {
            return Err(LkParamsError::Thresholds {
                epsilon: self.epsilon,
                min_eigen: self.min_eigen,
                max_residual: self.max_residual,
            });
        }
        Ok(())
    }
}

/// Accumulator lanes: sums run over rows padded to a multiple of this, as independent lanes
/// the compiler keeps in SIMD registers (a single running sum would serialise the adds).
const LANES: usize = 8;

/// Per-thread buffers: the template with a one-pixel margin, and the template values, template
/// gradients and current patch of the next image, each `n` rows of `stride` values (`stride`
/// = `n` rounded up to [`LANES`]; padding is zero in the gradients, so it adds nothing).
struct Scratch {
    n: usize,
    stride: usize,
    ext: Vec<f32>,
    tpl: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    cur: Vec<f32>,
}

/// Lane-wise sums `Σ f(a, b, c, d)` over four equally long slices whose length is a multiple of
/// [`LANES`], returning three sums. Two interleaved accumulator sets halve the add latency chain.
#[inline(always)]
fn lane_sums3(
    a: &[f32],
    b: &[f32],
    c: &[f32],
    d: &[f32],
    f: impl Fn(f32, f32, f32, f32) -> (f32, f32, f32),
) -> (f32, f32, f32) {
    let mut acc = [[0.0f32; LANES]; 6];
    let mut add = |set: usize, a: &[f32], b: &[f32], c: &[f32], d: &[f32]| {
        for k in 0..LANES {
            let (v0, v1, v2) = f(a[k], b[k], c[k], d[k]);
            acc[set][k] += v0;
            acc[set + 1][k] += v1;
            acc[set + 2][k] += v2;
        }
    };
    let pairs = a.len() / (2 * LANES) * 2 * LANES;
    let mut i = 0;
    while i < pairs {
        let (j, k) = (i + LANES, i + 2 * LANES);
        add(0, &a[i..j], &b[i..j], &c[i..j], &d[i..j]);
        add(3, &a[j..k], &b[j..k], &c[j..k], &d[j..k]);
        i = k;
    }
    if i < a.len() {
        let j = i + LANES;
        add(0, &a[i..j], &b[i..j], &c[i..j], &d[i..j]);
    }
    let sum = |s: usize| acc[s].iter().sum::<f32>() + acc[s + 3].iter().sum::<f32>();
    (sum(0), sum(1), sum(2))
}

impl Scratch {
    fn new(n: usize) -> Self {
        let stride = n.div_ceil(LANES) * LANES;
        Self {
            n,
            stride,
            ext: vec![0.0; (n + 2) * (n + 2)],
            tpl: vec![0.0; n * stride],
            gx: vec![0.0; n * stride],
            gy: vec![0.0; n * stride],
            cur: vec![0.0; n * stride],
        }
    }

    /// Fills template values and Scharr gradients (intensity/pixel) from `ext`; returns the
    /// Hessian entries `(Σgx², Σgx·gy, Σgy²)`.
    #[inline(always)]
    fn template_from_ext(&mut self) -> (f32, f32, f32) {
        let (n, m, st) = (self.n, self.n + 2, self.stride);
        for j in 0..n {
            let up = &self.ext[j * m..(j + 1) * m];
            let mid = &self.ext[(j + 1) * m..(j + 2) * m];
            let down = &self.ext[(j + 2) * m..(j + 3) * m];
            let tpl = &mut self.tpl[j * st..j * st + n];
            let gx = &mut self.gx[j * st..j * st + n];
            let gy = &mut self.gy[j * st..j * st + n];
            for i in 0..n {
                tpl[i] = mid[i + 1];
                let dx =
                    3.0 * (up[i + 2] - up[i]) + 10.0 * (mid[i + 2] - mid[i]) + 3.0 * (down[i + 2] - down[i]);
                let dy = 3.0 * (down[i] - up[i])
                    + 10.0 * (down[i + 1] - up[i + 1])
                    + 3.0 * (down[i + 2] - up[i + 2]);
                gx[i] = dx * (1.0 / 32.0);
                gy[i] = dy * (1.0 / 32.0);
            }
        }
        lane_sums3(&self.gx, &self.gy, &self.gx, &self.gy, |gx, gy, _, _| (gx * gx, gx * gy, gy * gy))
    }

    /// `(Σ gx·e, Σ gy·e)` with `e = J − tpl` and `J` the next image sampled bilinearly on the
    /// window whose top-left sample is at `(x0, y0)` pixels.
    #[inline(always)]
    fn steepest_descent(&mut self, img: &GrayF32Image, x0: f32, y0: f32) -> (f32, f32) {
        match self.fused_steepest_descent(img, x0, y0) {
            Some(sums) => sums,
            None => {
                sample_grid(img, (x0, y0), (self.n, self.n), &mut self.cur, self.stride);
                self.sampled_steepest_descent()
            }
        }
    }

    /// [`Self::steepest_descent`] sampling and accumulating in one pass over full padded rows,
    /// when the padded window lies inside the image (`None` otherwise). Padding columns are
    /// sampled too, but their zero gradients drop them from the sums.
    #[inline(always)]
    fn fused_steepest_descent(&self, img: &GrayF32Image, x0: f32, y0: f32) -> Option<(f32, f32)> {
        let (n, st) = (self.n, self.stride);
        let (fx, fy) = (x0.floor(), y0.floor());
        let (w, h) = img.size();
        if !(fx >= 0.0 && fy >= 0.0 && fx + (st as f32) < w as f32 && fy + (n as f32) < h as f32) {
            return None;
        }
        let (ix, iy) = (fx as usize, fy as usize);
        let (ax, ay) = (x0 - fx, y0 - fy);
        let (w00, w01, w10, w11) = ((1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay);
        // One accumulator set per lane chunk of a row keeps the add chains short.
        const SETS: usize = 4;
        let (mut sx, mut sy) = ([[0.0f32; LANES]; SETS], [[0.0f32; LANES]; SETS]);
        for j in 0..n {
            let r0 = &img.row(iy + j)[ix..ix + st + 1];
            let r1 = &img.row(iy + j + 1)[ix..ix + st + 1];
            let row = j * st..(j + 1) * st;
            let (t, gx, gy) = (&self.tpl[row.clone()], &self.gx[row.clone()], &self.gy[row]);
            for (chunk, c) in (0..st).step_by(LANES).enumerate() {
                let (sx, sy) = (&mut sx[chunk % SETS], &mut sy[chunk % SETS]);
                let a0: &[f32; LANES] = r0[c..c + LANES].try_into().expect("lane chunk");
                let a1: &[f32; LANES] = r0[c + 1..c + 1 + LANES].try_into().expect("lane chunk");
                let b0: &[f32; LANES] = r1[c..c + LANES].try_into().expect("lane chunk");
                let b1: &[f32; LANES] = r1[c + 1..c + 1 + LANES].try_into().expect("lane chunk");
                let tc: &[f32; LANES] = t[c..c + LANES].try_into().expect("lane chunk");
                let gxc: &[f32; LANES] = gx[c..c + LANES].try_into().expect("lane chunk");
                let gyc: &[f32; LANES] = gy[c..c + LANES].try_into().expect("lane chunk");
                for k in 0..LANES {
                    let e = w00 * a0[k] + w01 * a1[k] + w10 * b0[k] + w11 * b1[k] - tc[k];
                    sx[k] += gxc[k] * e;
                    sy[k] += gyc[k] * e;
                }
            }
        }
        Some((sx.iter().flatten().sum(), sy.iter().flatten().sum()))
    }

    /// Mean of `|e − ē|` over the window, `e = cur − tpl`, `ē` its mean (intensity units).
    #[inline(always)]
    fn centred_mean_abs_residual(&self) -> f32 {
        let (n, st) = (self.n, self.stride);
        let rows =
            || self.cur.chunks_exact(st).zip(self.tpl.chunks_exact(st)).map(|(c, t)| (&c[..n], &t[..n]));
        let count = (n * n) as f32;
        let mean = rows().map(|(c, t)| c.iter().zip(t).map(|(c, t)| c - t).sum::<f32>()).sum::<f32>() / count;
        rows().map(|(c, t)| c.iter().zip(t).map(|(c, t)| (c - t - mean).abs()).sum::<f32>()).sum::<f32>()
            / count
    }

    /// `(Σ gx·e, Σ gy·e)` with `e = cur − tpl` (padding contributes nothing: its gradients are 0).
    #[inline(always)]
    fn sampled_steepest_descent(&self) -> (f32, f32) {
        let (bx, by, _) = lane_sums3(&self.cur, &self.tpl, &self.gx, &self.gy, |c, t, gx, gy| {
            ((c - t) * gx, (c - t) * gy, 0.0)
        });
        (bx, by)
    }
}

/// Squared update length (level pixels²) that ends a level above level 0: a coarse estimate
/// only seeds the next level, where 0.1 px doubles to 0.2 px, well inside its convergence basin.
const COARSE_EPS_SQ: f32 = 0.01;

/// Tracks one point from `prev` to `next`, starting the search at `guess` (level-0 pixels).
/// Compiled also for AVX2 + FMA and chosen at run time (same results: no fused multiply-adds
/// are formed implicitly, and the sums keep their lane order).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn track_point(
    prev: &Pyramid,
    next: &Pyramid,
    p: [f32; 2],
    guess: [f32; 2],
    params: &LkParams,
    s: &mut Scratch,
) -> Option<[f32; 2]> {
    let n = params.window;
    let half = (n / 2) as f32;
    let top = prev.len().min(next.len()).min(params.levels) - 1;
    let top_scale = 1.0 / (1u32 << top) as f32;
    let mut q = [guess[0] * top_scale, guess[1] * top_scale];
    let eps_sq = params.epsilon * params.epsilon;
    let npix = (n * n) as f32;
    for level in (0..=top).rev() {
        let scale = 1.0 / (1u32 << level) as f32;
        let pl = [p[0] * scale, p[1] * scale];
        let (img_t, img_j) = (prev.level(level), next.level(level));
        let template_inside =
            sample_grid(img_t, (pl[0] - half - 1.0, pl[1] - half - 1.0), (n + 2, n + 2), &mut s.ext, n + 2);
        if level == 0 && !template_inside {
            // Border pixels would bias the fit; coarser levels only guide the search.
            return None;
        }
        let (a, b, c) = s.template_from_ext();
        let det = a * c - b * b;
        let min_eig = 0.5 * ((a + c) - ((a - c) * (a - c) + 4.0 * b * b).sqrt()) / npix;
        if min_eig < params.min_eigen || det <= f32::EPSILON * (a * c).abs().max(1e-30) || !det.is_finite() {
            if level == 0 {
                return None;
            }
            q = [q[0] * 2.0, q[1] * 2.0];
            continue;
        }
        let inv_det = 1.0 / det;
        let stop_sq = if level == 0 { eps_sq } else { eps_sq.max(COARSE_EPS_SQ) };
        let (wj, hj) = (img_j.width() as f32, img_j.height() as f32);
        let mut prev_delta = [0.0f32; 2];
        for iteration in 0..params.max_iterations {
            if !(q[0] > -half && q[1] > -half && q[0] < wj - 1.0 + half && q[1] < hj - 1.0 + half) {
                if level == 0 {
                    return None;
                }
                break;
            }
            let (bx, by) = s.steepest_descent(img_j, q[0] - half, q[1] - half);
            let delta = [-(c * bx - b * by) * inv_det, -(a * by - b * bx) * inv_det];
            q = [q[0] + delta[0], q[1] + delta[1]];
            if delta[0] * delta[0] + delta[1] * delta[1] < stop_sq {
                break;
            }
            if iteration > 0
                && (delta[0] + prev_delta[0]).abs() < 0.01
                && (delta[1] + prev_delta[1]).abs() < 0.01
            {
                q = [q[0] - 0.5 * delta[0], q[1] - 0.5 * delta[1]];
                break;
            }
            prev_delta = delta;
        }
        if level > 0 {
            q = [q[0] * 2.0, q[1] * 2.0];
        }
    }
    let (w0, h0) = next.level(0).size();
    let inside = q[0] - half >= 0.0
        && q[1] - half >= 0.0
        && q[0] + half < (w0 - 1) as f32
        && q[1] + half < (h0 - 1) as f32;
    if !inside {
        return None;
    }
    if params.max_residual.is_finite() {
        // The level-0 template is still in the scratch buffers.
        sample_grid(next.level(0), (q[0] - half, q[1] - half), (n, n), &mut s.cur, s.stride);
        if s.centred_mean_abs_residual() > params.max_residual {
            return None;
        }
    }
    Some(q)
}

/// Tracks `points` (level-0 pixels of `prev`) into `next`; `guesses` (same length) seed the
/// search, `None` seeds each point at its own position. `None` in the output marks a lost point.
/// Points are processed in parallel with rayon. `params` must be valid ([`LkParams::validate`]).
pub fn track_points(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[[f32; 2]],
    guesses: Option<&[[f32; 2]]>,
    params: &LkParams,
) -> Vec<Option<[f32; 2]>> {
    debug_assert!(params.validate().is_ok());
    debug_assert!(guesses.is_none_or(|g| g.len() == points.len()));
    // Work in raster order of the points so neighbouring windows share cached image rows.
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_unstable_by(|&i, &j| {
        points[i][1].total_cmp(&points[j][1]).then(points[i][0].total_cmp(&points[j][0]))
    });
    let found: Vec<Option<[f32; 2]>> = order
        .par_iter()
        .map_init(
            || Scratch::new(params.window),
            |s, &i| {
                let guess = guesses.map_or(points[i], |g| g[i]);
                track_point(prev, next, points[i], guess, params, s)
            },
        )
        .collect();
    let mut out = vec![None; points.len()];
    for (&i, q) in order.iter().zip(found) {
        out[i] = q;
    }
    out
}

/// Forward–backward tracking: tracks `points` from `prev` into `next` (seeded at `guesses`
/// when given, as in [`track_points`]), then the results back into `prev` (seeded at their own
/// position, or at the start point when `guesses` were given), and keeps a point only when the
/// round trip lands within `max_error` pixels of where it started.
pub fn track_points_fb(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[[f32; 2]],
    guesses: Option<&[[f32; 2]]>,
    params: &LkParams,
    max_error: f32,
) -> Vec<Option<[f32; 2]>> {
    round_trip(prev, next, points, guesses, params, params, max_error)
}

/// [`track_points_fb`] for `guesses` that already put each point near its match (a predicted
/// motion): the way back is searched on the finest level only, from the start point, so the
/// check costs one level instead of all; a forward result more than about half a window off
/// does not come back and is dropped.
pub fn track_points_fb_predicted(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[[f32; 2]],
    guesses: &[[f32; 2]],
    params: &LkParams,
    max_error: f32,
) -> Vec<Option<[f32; 2]>> {
    let back = LkParams { levels: 1, ..*params };
    round_trip(prev, next, points, Some(guesses), params, &back, max_error)
}

/// The forward search with `params`, the way back with `back`.
fn round_trip(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[[f32; 2]],
    guesses: Option<&[[f32; 2]]>,
    params: &LkParams,
    back: &LkParams,
    max_error: f32,
) -> Vec<Option<[f32; 2]>> {
    let forward = track_points(prev, next, points, guesses, params);
    let (idx, found): (Vec<usize>, Vec<[f32; 2]>) =
        forward.iter().enumerate().filter_map(|(i, q)| q.map(|q| (i, q))).unzip();
    let back_guesses: Option<Vec<[f32; 2]>> = guesses.map(|_| idx.iter().map(|&i| points[i]).collect());
    let backward = track_points(next, prev, &found, back_guesses.as_deref(), back);
    let mut out = vec![None; points.len()];
    for ((&i, &q), back) in idx.iter().zip(&found).zip(backward) {
        if let Some(b) = back {
            let p = points[i];
            if (b[0] - p[0]).hypot(b[1] - p[1]) <= max_error {
                out[i] = Some(q);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    #[test]
    fn fused_and_sampled_steepest_descent_agree() {
        let img = Image::from_fn(64, 48, |x, y| ((x * 37 + y * 91 + x * y * 7) % 251) as f32);
        let mut s = Scratch::new(21);
        sample_grid(&img, (10.3, 8.6), (23, 23), &mut s.ext, 23);
        s.template_from_ext();
        let (x0, y0) = (12.7, 9.2);
        let fused = s.fused_steepest_descent(&img, x0, y0).expect("window inside");
        sample_grid(&img, (x0, y0), (21, 21), &mut s.cur, s.stride);
        let sampled = s.sampled_steepest_descent();
        assert!((fused.0 - sampled.0).abs() <= 1e-3 * sampled.0.abs().max(1.0), "{fused:?} vs {sampled:?}");
        assert!((fused.1 - sampled.1).abs() <= 1e-3 * sampled.1.abs().max(1.0), "{fused:?} vs {sampled:?}");
        // Too close to the right border for the padded rows: the fused path declines.
        assert!(s.fused_steepest_descent(&img, 40.5, 9.0).is_none());
    }

    #[test]
    fn bad_params_are_rejected() {
        assert!(LkParams { window: 4, ..Default::default() }.validate().is_err());
        assert!(LkParams { levels: 0, ..Default::default() }.validate().is_err());
        assert!(LkParams { epsilon: f32::NAN, ..Default::default() }.validate().is_err());
        assert!(LkParams::default().validate().is_ok());
    }
}
