//! Affine refinement of a track against the patch of its first observation.
//!
//! Translation-only Lucas–Kanade from frame to frame follows the structure-tensor-weighted
//! centre of its window rather than the window's centre: when the surface deforms in the image
//! (perspective, scale, rotation), each step moves the point by `(A − I)(c − p)`, `c − p` being
//! that weighted centre's offset, and the steps add up to pixels over a long track. Aligning the
//! first-frame patch to the current frame with an affine warp (plus gain and bias) removes the
//! deformation from the fit, so the refined position is the image of the first observation's
//! surface point again.
//!
//! The alignment is inverse compositional (Baker & Matthews): the steepest-descent images and
//! the 8×8 Gauss–Newton matrix of the template are computed once per track. Coordinates are
//! level-0 pixels with pixel centres at integers.

use markerless_image::{sample_grid, GrayF32Image};
use nalgebra::{SMatrix, SVector};

/// Number of parameters: four affine entries, two translations, gain, bias.
const P: usize = 8;

/// The first-frame patch of a track with everything the alignment reuses.
#[derive(Clone, Debug)]
pub(crate) struct Anchor {
    /// Window side (odd).
    n: usize,
    /// Template intensities, row-major `n × n`, centred on the first observation.
    tpl: Vec<f32>,
    /// Template Scharr gradients (intensity/pixel), same layout.
    gx: Vec<f32>,
    gy: Vec<f32>,
    /// Inverse of the Gauss–Newton matrix of the steepest-descent images.
    h_inv: SMatrix<f64, P, P>,
    /// Current warp: template offset `x` (from the first observation) ↦ `a·x + t` (pixels).
    a: [[f32; 2]; 2],
}

/// Limits of [`Anchor::refine`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RefineLimits {
    /// Gauss–Newton iterations at most.
    pub max_iterations: u32,
    /// Stop when the centre moves less than this, pixels.
    pub epsilon: f32,
    /// Give up when the refined centre is farther than this from the starting guess, pixels.
    pub max_shift: f32,
    /// Give up when the warped window's mean absolute residual (after gain and bias) exceeds
    /// this, intensity units.
    pub max_residual: f32,
}

impl Anchor {
    /// The anchor of a track first seen at `p` (pixels) in `img` with an `n × n` window
    /// (`n` odd); `None` when the window (plus a one-pixel margin) leaves the image or its
    /// template has no texture in some direction.
    pub fn new(img: &GrayF32Image, p: [f32; 2], n: usize) -> Option<Self> {
        let half = (n / 2) as f32;
        let m = n + 2;
        let mut ext = vec![0.0f32; m * m];
        if !sample_grid(img, (p[0] - half - 1.0, p[1] - half - 1.0), (m, m), &mut ext, m) {
            return None;
        }
        let (mut tpl, mut gx, mut gy) = (vec![0.0; n * n], vec![0.0; n * n], vec![0.0; n * n]);
        for j in 0..n {
            let (up, mid, down) = (&ext[j * m..], &ext[(j + 1) * m..], &ext[(j + 2) * m..]);
            for i in 0..n {
                let k = j * n + i;
                tpl[k] = mid[i + 1];
                gx[k] = (3.0 * (up[i + 2] - up[i])
                    + 10.0 * (mid[i + 2] - mid[i])
                    + 3.0 * (down[i + 2] - down[i]))
                    / 32.0;
                gy[k] = (3.0 * (down[i] - up[i])
                    + 10.0 * (down[i + 1] - up[i + 1])
                    + 3.0 * (down[i + 2] - up[i + 2]))
                    / 32.0;
            }
        }
        let mut h = SMatrix::<f64, P, P>::zeros();
        for j in 0..n {
            for i in 0..n {
                let k = j * n + i;
                let sd = steepest(gx[k], gy[k], tpl[k], i as f32 - half, j as f32 - half);
                let sd = SVector::<f64, P>::from_fn(|r, _| sd[r] as f64);
                h += sd * sd.transpose();
            }
        }
        let h_inv = h.try_inverse().filter(|m| m.iter().all(|v| v.is_finite()))?;
        Some(Self { n, tpl, gx, gy, h_inv, a: [[1.0, 0.0], [0.0, 1.0]] })
    }

    /// Aligns the template to `img` starting with its centre at `guess` and the previous affine
    /// part; returns the refined centre (pixels), keeping the warp for the next frame, or `None`
    /// (warp unchanged) when the window leaves the image, the fit diverges or fails `limits`.
    /// `cur` is scratch space.
    pub fn refine(
        &mut self,
        img: &GrayF32Image,
        guess: [f32; 2],
        limits: &RefineLimits,
        cur: &mut Vec<f32>,
    ) -> Option<[f32; 2]> {
        let (mut a, mut t) = (self.a, guess);
        cur.resize(self.n * self.n, 0.0);
        for _ in 0..limits.max_iterations {
            let b = self.sample_and_sum(img, &a, t, cur)?;
            let d = self.h_inv * SVector::<f64, P>::from_fn(|r, _| b[r] as f64);
            // Inverse composition: W ← W ∘ W(Δ)⁻¹ with W(Δ): x ↦ M·x + δ, M = I + [Δ₀₀ Δ₀₁; Δ₁₀ Δ₁₁].
            let m = [[1.0 + d[0] as f32, d[2] as f32], [d[1] as f32, 1.0 + d[3] as f32]];
            let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
            if !(det.is_finite() && det.abs() > 1e-3) {
                return None;
            }
            let inv = [[m[1][1] / det, -m[0][1] / det], [-m[1][0] / det, m[0][0] / det]];
            let (dx, dy) = (d[4] as f32, d[5] as f32);
            let shift = [-(inv[0][0] * dx + inv[0][1] * dy), -(inv[1][0] * dx + inv[1][1] * dy)];
            let step = [a[0][0] * shift[0] + a[0][1] * shift[1], a[1][0] * shift[0] + a[1][1] * shift[1]];
            a = [
                [a[0][0] * inv[0][0] + a[0][1] * inv[1][0], a[0][0] * inv[0][1] + a[0][1] * inv[1][1]],
                [a[1][0] * inv[0][0] + a[1][1] * inv[1][0], a[1][0] * inv[0][1] + a[1][1] * inv[1][1]],
            ];
            t = [t[0] + step[0], t[1] + step[1]];
            let det_a = a[0][0] * a[1][1] - a[0][1] * a[1][0];
            let moved = (t[0] - guess[0]).hypot(t[1] - guess[1]);
            if !(moved <= limits.max_shift && (0.25..=4.0).contains(&det_a)) {
                return None;
            }
            if step[0].hypot(step[1]) < limits.epsilon {
                // `cur` holds the window one (tiny) step before the final warp.
                if self.residual(cur) > limits.max_residual {
                    return None;
                }
                self.a = a;
                return Some(t);
            }
        }
        None
    }

    /// Samples `img` on the template grid warped by `x ↦ a·x + t` into `cur` and returns
    /// `Σ SD·(I(W(x)) − T(x))` over the window; `None` when the warped window is not inside the
    /// image with a two-pixel margin on the far sides (one for interpolation, one for the
    /// rounding of the incremental sample positions).
    fn sample_and_sum(
        &self,
        img: &GrayF32Image,
        a: &[[f32; 2]; 2],
        t: [f32; 2],
        cur: &mut [f32],
    ) -> Option<[f32; P]> {
        let n = self.n;
        let half = (n / 2) as f32;
        let (w, h) = img.size();
        let inside = [(-half, -half), (half, -half), (-half, half), (half, half)].iter().all(|&(x, y)| {
            let u = a[0][0] * x + a[0][1] * y + t[0];
            let v = a[1][0] * x + a[1][1] * y + t[1];
            u >= 0.0 && v >= 0.0 && u < w as f32 - 2.0 && v < h as f32 - 2.0
        });
        if !inside {
            return None;
        }
        let data = img.as_slice();
        let mut b = [0.0f32; P];
        for j in 0..n {
            let y = j as f32 - half;
            let (mut u, mut v) = (a[0][1] * y - a[0][0] * half + t[0], a[1][1] * y - a[1][0] * half + t[1]);
            // Row sums of gx·e, gy·e, their x-moments, T·e and e; the y-moments follow per row.
            let (mut gxe, mut gye, mut gxex, mut gyex, mut te, mut es) =
                (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
            let row = j * n..(j + 1) * n;
            let (tpl, gx, gy, out) =
                (&self.tpl[row.clone()], &self.gx[row.clone()], &self.gy[row.clone()], &mut cur[row]);
            for i in 0..n {
                // Inside the image with a one-pixel margin (checked at the window's corners).
                // Truncation is the floor here: u, v ≥ 0 (checked at the window's corners).
                let (iu, iv) = (u as usize, v as usize);
                let (ax, ay) = (u - iu as f32, v - iv as f32);
                let k = iv * w + iu;
                let top = data[k] + ax * (data[k + 1] - data[k]);
                let bottom = data[k + w] + ax * (data[k + w + 1] - data[k + w]);
                let val = top + ay * (bottom - top);
                out[i] = val;
                let e = val - tpl[i];
                let x = i as f32 - half;
                let (ex, ey) = (gx[i] * e, gy[i] * e);
                gxe += ex;
                gye += ey;
                gxex += ex * x;
                gyex += ey * x;
                te += tpl[i] * e;
                es += e;
                u += a[0][0];
                v += a[1][0];
            }
            b[0] += gxex;
            b[1] += gyex;
            b[2] += gxe * y;
            b[3] += gye * y;
            b[4] += gxe;
            b[5] += gye;
            b[6] += te;
            b[7] += es;
        }
        Some(b)
    }

    /// Mean absolute difference between the window `cur` and the template after the best gain
    /// and bias (least squares), intensity units.
    fn residual(&self, cur: &[f32]) -> f32 {
        let count = cur.len() as f32;
        let (mt, mc) = (self.tpl.iter().sum::<f32>() / count, cur.iter().sum::<f32>() / count);
        let (mut stc, mut stt) = (0.0f32, 0.0f32);
        for (c, tv) in cur.iter().zip(&self.tpl) {
            stc += (tv - mt) * (c - mc);
            stt += (tv - mt) * (tv - mt);
        }
        let gain = if stt > 0.0 { stc / stt } else { 1.0 };
        cur.iter().zip(&self.tpl).map(|(c, tv)| (c - mc - gain * (tv - mt)).abs()).sum::<f32>() / count
    }
}

/// Steepest-descent values of one template pixel at offset `(x, y)` from the centre: the
/// derivatives of `T(W(x; Δ))·(1 + g) + b` by (Δ₀₀, Δ₁₀, Δ₀₁, Δ₁₁, δx, δy, g, b).
#[inline]
fn steepest(gx: f32, gy: f32, t: f32, x: f32, y: f32) -> [f32; P] {
    [gx * x, gy * x, gx * y, gy * y, gx, gy, t, 1.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    /// A smooth random-looking texture, intensities about 40–220.
    fn texture(u: f32, v: f32) -> f32 {
        let waves = [
            (0.21, 0.05, 0.3, 30.0),
            (-0.07, 0.17, 1.1, 25.0),
            (0.11, -0.13, 2.0, 20.0),
            (0.31, 0.29, 0.7, 12.0),
        ];
        128.0 + waves.iter().map(|&(kx, ky, ph, amp)| amp * (kx * u + ky * v + ph).sin()).sum::<f32>()
    }

    #[test]
    fn windows_warped_against_the_border_never_sample_outside() {
        // Rotated, scaled windows placed so that their far corner lies a hair inside the last
        // row and column: the incremental sample positions, rounded in f32, must not step past.
        let (w, h) = (960usize, 540usize);
        let img = Image::from_fn(w, h, |x, y| texture(x as f32, y as f32));
        let anchor = Anchor::new(&img, [480.0, 270.0], 21).unwrap();
        let mut cur = vec![0.0; 21 * 21];
        let half = 10.0f32;
        for k in 0..2000 {
            let (r, s) = (0.0004 * k as f32, 1.0 + 0.00007 * k as f32);
            let a = [[s * r.cos(), -s * r.sin()], [s * r.sin(), s * r.cos()]];
            let far =
                |row: usize| (a[row][0] * half + a[row][1] * half).max(a[row][0] * half - a[row][1] * half);
            for limit in [w as f32 - 1.0, w as f32 - 2.0] {
                let t = [limit - 1e-4 - far(0), h as f32 - (w as f32 - limit) - 1e-4 - far(1)];
                let _ = anchor.sample_and_sum(&img, &a, t, &mut cur);
            }
        }
    }

    #[test]
    fn affine_motion_is_recovered_from_a_translation_guess() {
        let img0 = Image::from_fn(120, 100, |x, y| texture(x as f32, y as f32));
        // Frame 1 sees texture point A⁻¹(q − c) + c at pixel q: scaled 8 %, rotated 0.1 rad about
        // c, shifted, with a brightness change.
        let (s, r, c, shift) = (1.08f32, 0.1f32, [60.0f32, 50.0], [3.3f32, -1.7]);
        let a = [[s * r.cos(), -s * r.sin()], [s * r.sin(), s * r.cos()]];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let img1 = Image::from_fn(120, 100, |x, y| {
            let (dx, dy) = (x as f32 - c[0] - shift[0], y as f32 - c[1] - shift[1]);
            let u = (a[1][1] * dx - a[0][1] * dy) / det + c[0];
            let v = (-a[1][0] * dx + a[0][0] * dy) / det + c[1];
            0.9 * texture(u, v) + 12.0
        });
        let p = [52.0f32, 47.0];
        let truth = [
            a[0][0] * (p[0] - c[0]) + a[0][1] * (p[1] - c[1]) + c[0] + shift[0],
            a[1][0] * (p[0] - c[0]) + a[1][1] * (p[1] - c[1]) + c[1] + shift[1],
        ];
        let mut anchor = Anchor::new(&img0, p, 21).unwrap();
        let limits = RefineLimits { max_iterations: 50, epsilon: 1e-3, max_shift: 3.0, max_residual: 15.0 };
        let guess = [truth[0] + 0.8, truth[1] - 0.6];
        let mut cur = Vec::new();
        let q = anchor.refine(&img1, guess, &limits, &mut cur).unwrap();
        let err = (q[0] - truth[0]).hypot(q[1] - truth[1]);
        assert!(err < 0.02, "refined {q:?}, truth {truth:?}");
        assert!((anchor.a[0][0] - a[0][0]).abs() < 5e-3 && (anchor.a[1][0] - a[1][0]).abs() < 5e-3);
        // A guess farther than max_shift from where the fit ends is refused, warp unchanged.
        let tight = RefineLimits { max_shift: 0.2, ..limits };
        let mut fresh = Anchor::new(&img0, p, 21).unwrap();
        assert!(fresh.refine(&img1, guess, &tight, &mut cur).is_none());
        assert_eq!(fresh.a, [[1.0, 0.0], [0.0, 1.0]]);
    }
}
