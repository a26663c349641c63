//! Sub-pixel corner refinement by gradient orthogonality (the criterion of OpenCV's
//! `cornerSubPix`): at the true corner q every image gradient g(p) in the window is orthogonal
//! to p − q, so q solves Σ w·g gᵀ q = Σ w·g gᵀ p.

use markerless_image::{sample_bilinear_clamped, GrayF32Image};
use nalgebra::{Matrix2, Vector2};

/// Refinement settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubpixParams {
    /// Half window in pixels: the window is (2·half + 1)² samples.
    pub half_window: usize,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Stop when the update is below this many pixels.
    pub epsilon: f64,
}

impl Default for SubpixParams {
    fn default() -> Self {
        Self { half_window: 5, max_iterations: 30, epsilon: 1e-3 }
    }
}

/// Refines `start` (pixels) on `img`; `None` when the gradient structure is degenerate (flat or
/// a single edge) or the estimate leaves the window around `start`.
pub fn refine_corner(
    img: &GrayF32Image,
    start: &Vector2<f64>,
    params: &SubpixParams,
) -> Option<Vector2<f64>> {
    let h = params.half_window as i64;
    // Gaussian weight with σ = half window / 2, as a flat table over the window.
    let sigma2 = (0.5 * h.max(1) as f64).powi(2);
    let weight = |d: i64| (-(d * d) as f64 / (2.0 * sigma2)).exp();
    let mut q = *start;
    for _ in 0..params.max_iterations {
        let mut a = Matrix2::zeros();
        let mut b = Vector2::zeros();
        for dy in -h..=h {
            for dx in -h..=h {
                let (x, y) = (q.x + dx as f64, q.y + dy as f64);
                let (xf, yf) = (x as f32, y as f32);
                let gx = 0.5
                    * (sample_bilinear_clamped(img, xf + 1.0, yf)
                        - sample_bilinear_clamped(img, xf - 1.0, yf));
                let gy = 0.5
                    * (sample_bilinear_clamped(img, xf, yf + 1.0)
                        - sample_bilinear_clamped(img, xf, yf - 1.0));
                let w = weight(dx) * weight(dy);
                let (gx, gy) = (gx as f64, gy as f64);
                let m = Matrix2::new(gx * gx, gx * gy, gx * gy, gy * gy) * w;
                a += m;
                b += m * Vector2::new(x, y);
            }
        }
        let det = a.determinant();
        let conditioned = det.abs() > 1e-9 * a.trace().powi(2);
        if !conditioned {
            return None;
        }
        let next = a.try_inverse()? * b;
        let step = (next - q).norm();
        q = next;
        if (q - start).abs().max() > h as f64 {
            return None;
        }
        if step < params.epsilon {
            break;
        }
    }
    q.iter().all(|v| v.is_finite()).then_some(q)
}
