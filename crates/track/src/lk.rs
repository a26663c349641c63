//! Pyramidal Lucas–Kanade point tracking (inverse compositional, translation model).
//!
//! For each point the template is the `window × window` patch of the previous image around the
//! point, sampled bilinearly at its sub-pixel position on every pyramid level; its Scharr
//! gradients and Gauss–Newton Hessian are computed once per level (inverse compositional), and
//! only the patch of the next image is resampled per iteration. Levels run coarsest first; a
//! level stops when the update is shorter than `epsilon` pixels, after `max_iterations`, or when
//! the update oscillates (then the last step is halved). Coordinates are pixels of level 0,
//! pixel centres at integers. A point is lost when its level-0 window does not lie wholly
//! inside both images (border pixels would bias it), when its template has too little texture,
//! or when its search leaves the image.

use markerless_image::{sample_grid, Pyramid};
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
    /// A level converges when the update is shorter than this, pixels; default 0.01.
    pub epsilon: f32,
    /// Points whose template's mean minimum structure-tensor eigenvalue per window pixel,
    /// (intensity/pixel)², is below this are lost (texture-less); default 1e-3.
    pub min_eigen: f32,
}

impl Default for LkParams {
    fn default() -> Self {
        Self { window: 21, levels: 4, max_iterations: 30, epsilon: 0.01, min_eigen: 1e-3 }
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
    /// `epsilon` and `min_eigen` must be finite and non-negative.
    #[error("LK epsilon ({epsilon}) and min_eigen ({min_eigen}) must be finite and >= 0")]
    Thresholds {
        /// Convergence threshold given.
        epsilon: f32,
        /// Eigenvalue threshold given.
        min_eigen: f32,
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
        if !ok(self.epsilon) || !ok(self.min_eigen) {
            return Err(LkParamsError::Thresholds { epsilon: self.epsilon, min_eigen: self.min_eigen });
        }
        Ok(())
    }
}

/// Per-thread buffers: the template with a one-pixel margin, its values and gradients, and the
/// current patch of the next image.
struct Scratch {
    ext: Vec<f32>,
    tpl: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    cur: Vec<f32>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Self {
            ext: vec![0.0; (n + 2) * (n + 2)],
            tpl: vec![0.0; n * n],
            gx: vec![0.0; n * n],
            gy: vec![0.0; n * n],
            cur: vec![0.0; n * n],
        }
    }

    /// Fills template values and Scharr gradients (intensity/pixel) from `ext`; returns the
    /// Hessian entries `(Σgx², Σgx·gy, Σgy²)`.
    fn template_from_ext(&mut self, n: usize) -> (f32, f32, f32) {
        let m = n + 2;
        let (mut a, mut b, mut c) = (0.0f32, 0.0f32, 0.0f32);
        for j in 0..n {
            let up = &self.ext[j * m..(j + 1) * m];
            let mid = &self.ext[(j + 1) * m..(j + 2) * m];
            let down = &self.ext[(j + 2) * m..(j + 3) * m];
            let tpl = &mut self.tpl[j * n..(j + 1) * n];
            let gx = &mut self.gx[j * n..(j + 1) * n];
            let gy = &mut self.gy[j * n..(j + 1) * n];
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
            for i in 0..n {
                a += gx[i] * gx[i];
                b += gx[i] * gy[i];
                c += gy[i] * gy[i];
            }
        }
        (a, b, c)
    }

    /// `(Σ gx·e, Σ gy·e)` with `e = cur − tpl`.
    fn steepest_descent(&self) -> (f32, f32) {
        let (mut bx, mut by) = (0.0f32, 0.0f32);
        for (((&c, &t), &gx), &gy) in self.cur.iter().zip(&self.tpl).zip(&self.gx).zip(&self.gy) {
            let e = c - t;
            bx += gx * e;
            by += gy * e;
        }
        (bx, by)
    }
}

/// Tracks one point from `prev` to `next`, starting the search at `guess` (level-0 pixels).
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
            sample_grid(img_t, pl[0] - half - 1.0, pl[1] - half - 1.0, n + 2, n + 2, &mut s.ext);
        if level == 0 && !template_inside {
            // Border pixels would bias the fit; coarser levels only guide the search.
            return None;
        }
        let (a, b, c) = s.template_from_ext(n);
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
        let (wj, hj) = (img_j.width() as f32, img_j.height() as f32);
        let mut prev_delta = [0.0f32; 2];
        for iteration in 0..params.max_iterations {
            if !(q[0] > -half && q[1] > -half && q[0] < wj - 1.0 + half && q[1] < hj - 1.0 + half) {
                if level == 0 {
                    return None;
                }
                break;
            }
            sample_grid(img_j, q[0] - half, q[1] - half, n, n, &mut s.cur);
            let (bx, by) = s.steepest_descent();
            let delta = [-(c * bx - b * by) * inv_det, -(a * by - b * bx) * inv_det];
            q = [q[0] + delta[0], q[1] + delta[1]];
            if delta[0] * delta[0] + delta[1] * delta[1] < eps_sq {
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
    inside.then_some(q)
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
    points
        .par_iter()
        .enumerate()
        .map_init(
            || Scratch::new(params.window),
            |s, (i, &p)| {
                let guess = guesses.map_or(p, |g| g[i]);
                track_point(prev, next, p, guess, params, s)
            },
        )
        .collect()
}

/// Forward–backward tracking: tracks `points` from `prev` into `next`, then the results back
/// into `prev`, and keeps a point only when the round trip lands within `max_error` pixels of
/// where it started.
pub fn track_points_fb(
    prev: &Pyramid,
    next: &Pyramid,
    points: &[[f32; 2]],
    params: &LkParams,
    max_error: f32,
) -> Vec<Option<[f32; 2]>> {
    let forward = track_points(prev, next, points, None, params);
    let (idx, found): (Vec<usize>, Vec<[f32; 2]>) =
        forward.iter().enumerate().filter_map(|(i, q)| q.map(|q| (i, q))).unzip();
    let backward = track_points(next, prev, &found, None, params);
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
