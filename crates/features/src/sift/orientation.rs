//! Dominant gradient orientations: a 36-bin histogram of Gaussian-weighted gradient directions
//! around the keypoint, smoothed, with every peak of at least 80 % of the highest kept and
//! interpolated by a parabola.

use crate::fast_math;
use markerless_image::GrayF32Image;
use std::f32::consts::TAU;

/// Histogram bins over 2π.
const BINS: usize = 36;
/// Gaussian window σ in units of the keypoint scale.
const WINDOW_FACTOR: f32 = 1.5;
/// Window radius in window σ.
const RADIUS_FACTOR: f32 = 3.0;
/// Secondary peaks at least this fraction of the highest become extra keypoints.
const PEAK_RATIO: f32 = 0.8;

/// Orientation histogram around `(x, y)` (octave pixels) of `img` at keypoint scale `sigma`
/// (octave pixels), smoothed by a circular `[1 4 6 4 1]/16` filter.
#[inline(always)]
fn histogram(img: &GrayF32Image, x: f32, y: f32, sigma: f32) -> [f32; BINS] {
    let (w, h) = img.size();
    let win = WINDOW_FACTOR * sigma;
    let radius = (RADIUS_FACTOR * win).round() as isize;
    let inv = -1.0 / (2.0 * win * win);
    let (cx, cy) = (x.round() as isize, y.round() as isize);
    let mut raw = [0.0f32; BINS];
    let (x_lo, x_hi) = ((cx - radius).max(1), (cx + radius).min(w as isize - 2));
    // exp(−(dx² + dy²)/2σ²) factors into per-column and per-row weights.
    let col_weight: Vec<f32> = (x_lo..=x_hi).map(|px| ((px as f32 - x).powi(2) * inv).exp()).collect();
    let n = col_weight.len();
    if n == 0 {
        return raw;
    }
    let (mut gx, mut gy, mut ori) = (vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]);
    let (a, b) = (x_lo as usize, x_hi as usize + 1);
    for py in (cy - radius).max(1)..=(cy + radius).min(h as isize - 2) {
        let (up, row, down) = (img.row(py as usize - 1), img.row(py as usize), img.row(py as usize + 1));
        let row_weight = ((py as f32 - y).powi(2) * inv).exp();
        // Gradients and their directions over the row, vectorised; then the votes.
        for (((g, &r), &l), (v, (&d, &u))) in gx
            .iter_mut()
            .zip(&row[a + 1..b + 1])
            .zip(&row[a - 1..b - 1])
            .zip(gy.iter_mut().zip(down[a..b].iter().zip(&up[a..b])))
        {
            *g = r - l;
            *v = d - u;
        }
        fast_math::atan2_slice(&gy, &gx, &mut ori);
        for (((&o, &p), &q), &cw) in ori.iter().zip(&gx).zip(&gy).zip(&col_weight) {
            let angle = if o < 0.0 { o + TAU } else { o };
            let bin = ((angle * BINS as f32 / TAU).round() as usize) % BINS;
            raw[bin] += row_weight * cw * (p * p + q * q).sqrt();
        }
    }
    let at = |i: isize| raw[i.rem_euclid(BINS as isize) as usize];
    std::array::from_fn(|i| {
        let i = i as isize;
        (at(i - 2) + at(i + 2)) / 16.0 + (at(i - 1) + at(i + 1)) * (4.0 / 16.0) + at(i) * (6.0 / 16.0)
    })
}

/// Dominant orientations (radians in `[0, 2π)`, +x towards +y) at `(x, y)` of `img`, keypoint
/// scale `sigma`, all in octave pixels. Empty on a flat neighbourhood.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
pub(crate) fn dominant_orientations(img: &GrayF32Image, x: f32, y: f32, sigma: f32) -> Vec<f32> {
    let hist = histogram(img, x, y, sigma);
    let max = hist.iter().copied().fold(0.0f32, f32::max);
    if max <= 0.0 {
        return Vec::new();
    }
    (0..BINS)
        .filter_map(|i| {
            let (l, c, r) = (hist[(i + BINS - 1) % BINS], hist[i], hist[(i + 1) % BINS]);
            if !(c > l && c > r && c >= PEAK_RATIO * max) {
                return None;
            }
            let shift = 0.5 * (l - r) / (l - 2.0 * c + r);
            let bin = (i as f32 + shift).rem_euclid(BINS as f32);
            Some((bin * TAU / BINS as f32).rem_euclid(TAU))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use markerless_image::Image;

    #[test]
    fn ramp_orientation_is_its_gradient_direction() {
        // I = cos(a)·x + sin(a)·y has gradient direction a everywhere: all votes land in the
        // bin nearest a, so the peak is a to within half a bin (exact on a bin centre).
        for (a, tol) in [(0.3f32, TAU / 72.0), (2.0, TAU / 72.0), (4.5, TAU / 72.0), (TAU * 7.0 / 36.0, 1e-4)]
        {
            let img = Image::from_fn(41, 41, |x, y| a.cos() * x as f32 + a.sin() * y as f32);
            let o = dominant_orientations(&img, 20.0, 20.0, 2.0);
            assert_eq!(o.len(), 1, "{o:?}");
            let d = (o[0] - a).abs().min(TAU - (o[0] - a).abs());
            assert!(d <= tol + 1e-4, "angle {} vs {a}", o[0]);
        }
        assert!(dominant_orientations(&Image::filled(20, 20, 3.0), 10.0, 10.0, 2.0).is_empty());
    }
}
